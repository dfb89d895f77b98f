"""The drawing model of a map: what is where in one state, as a flat list of entities.

`plot --map` renders it with matplotlib and `view` renders it as SVG in the page; both draw
exactly these entities, so the two pictures cannot disagree. Entity names are stable hooks
(`robot`, `human`, `<collection>[<id>]`, `occluder`, a zone by its label; a counterfactual
position is `counterfactual:<name>`, a what-if one `what-if:<name>`)."""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

from ..errors import QueryError
from ..dialogue.maplayout import MapLayout, Point, default_map

ROBOT = "#37474f"
POINT = ["#1e88e5", "#8e24aa", "#00897b", "#f4511e"]
MEMBER = ["#d81b60", "#6d4c41", "#3949ab", "#7cb342", "#fb8c00", "#00acc1"]
ZONE = ["#e53935", "#ffb300", "#5e35b1", "#43a047", "#039be5"]
OCCLUDER = "#795548"
COUNTERFACTUAL = "#2e7d32"
WHAT_IF = "#ab47bc"


@dataclass
class Entity:
    """One drawn thing. Zones have `radius` (and `start`/`end`: absolute degrees for a
    sector); moved positions (`counterfactual`, `what-if`) have `from_x`/`from_y`."""
    entity: str
    kind: str                  # robot | point | member | occluder | zone | counterfactual | what-if
    label: str
    x: float
    y: float
    colour: str
    distance: float | None = None
    radius: float | None = None
    start: float | None = None
    end: float | None = None
    collection: str | None = None
    from_x: float | None = None
    from_y: float | None = None
    around: str | None = None


@dataclass
class Scene:
    """A map of one state: centred on the robot, `bounds` = (xmin, xmax, ymin, ymax)."""
    t: float
    behaviour: str
    heading: float
    entities: list[Entity]
    bounds: tuple[float, float, float, float]
    caption: list[str] = field(default_factory=list)
    missing: list[str] = field(default_factory=list)
    counterfactual: dict | None = None

    def names(self) -> list[str]:
        return [e.entity for e in self.entities]

    def get(self, name: str) -> Entity | None:
        return next((e for e in self.entities if e.entity == name), None)

    def to_json(self) -> dict:
        out = {"t": self.t, "behaviour": self.behaviour, "heading": self.heading,
               "bounds": list(self.bounds), "caption": self.caption, "missing": self.missing,
               "entities": [{k: v for k, v in asdict(e).items() if v is not None} for e in self.entities]}
        if self.counterfactual is not None:
            out["counterfactual"] = self.counterfactual
        return out


def layout_of(env) -> MapLayout:
    """The spec's `[lexicon.map]`, else every group with .x and .y (the robot: the anchor of
    the lexicon's move actions). A QueryError when the spec has no positions."""
    from ..dialogue.lexicon import lexicon_of
    lex = lexicon_of(env)
    if lex.map is not None:
        return lex.map
    anchor = next((a.anchor[0].split(".")[0] for a in lex.actions.values()
                   if a.move is not None and isinstance(a.anchor[0], str)), None)
    layout = default_map(env.spec, anchor)
    if layout is None:
        raise QueryError(f"a map needs positions: {env.id} declares none (add [lexicon.map] with the "
                         "robot's x, y and heading, see docs/dialogue.md)")
    return layout


def scene(env, rec: dict, *, target: str | None = None, what_if: dict | None = None,
          reached: dict | None = None, layout: MapLayout | None = None) -> Scene:
    """The map of the recorded state `rec`; with `target`, the certified counterfactual
    positions for that behaviour; with `what_if` ({var: value}), the hypothetical positions,
    and with `reached` the counterfactual ones found from there (as a what-if answer gives)."""
    layout = layout or layout_of(env)
    values = env.values(rec["state"])
    rx, ry = layout.resolve(values, layout.robot.x), layout.resolve(values, layout.robot.y)
    if rx is None or ry is None:
        raise QueryError(f"no map of t = {rec['t']:g}: the robot's position is unusable "
                         f"({layout.robot.x}, {layout.robot.y})")
    heading = layout.resolve(values, layout.heading)
    heading = 0.0 if heading is None else heading
    points, missing = _points(env, layout, values)
    ents: list[Entity] = []
    centres = {"robot": (rx, ry)} | {p.name: (p.x, p.y) for p in points if p.kind == "point"}
    for i, z in enumerate(layout.zones):
        r = layout.resolve(values, z.radius)
        cx, cy = centres.get(z.around, (None, None))
        if r is None or cx is None:
            missing.append(z.label)
            continue
        ents.append(Entity(z.label, "zone", z.label, cx, cy, ZONE[i % len(ZONE)], radius=r,
                           start=None if z.start is None else heading + z.start,
                           end=None if z.end is None else heading + z.end, around=z.around))
    ents.append(Entity("robot", "robot", layout.robot.label, rx, ry, ROBOT))
    occ = layout.occluder
    if occ is not None and occ.there(values):
        ox, oy = _occluder_at(layout, occ, values, rx, ry, heading)
        if ox is None:
            missing.append(occ.label)
        else:
            what = values.get(occ.present)
            label = occ.label if what is True else f"{occ.label}: {what}"
            ents.append(Entity("occluder", "occluder", label, ox, oy, OCCLUDER, math.hypot(ox - rx, oy - ry)))
    for p in points:
        ents.append(Entity(p.entity, p.kind, p.label, p.x, p.y, p.colour, math.hypot(p.x - rx, p.y - ry),
                           collection=p.collection))
    info = None
    if target is not None:
        env.check_behaviour(target, "target")
        cf = env.counterfactual(rec["state"], target)
        info = {"target": target, "status": cf.status, "changes": cf.changes}
        if cf.state:
            ents += _moved(env, layout, points, env.values(cf.state), "counterfactual", COUNTERFACTUAL,
                           f"for {target} ({cf.status})", rx, ry)
    if what_if:
        ents += _moved(env, layout, points, {**values, **what_if}, "what-if", WHAT_IF, "what if", rx, ry)
        drawn = next((e for e in ents if e.kind == "occluder"), None)
        if drawn is not None and not occ.there({**values, **what_if}):
            ents.append(Entity("what-if:occluder", "what-if", f"{drawn.label} gone (what if)", drawn.x, drawn.y,
                               WHAT_IF, from_x=drawn.x, from_y=drawn.y))
    if reached:
        ents += _moved(env, layout, points, {**values, **(what_if or {}), **reached}, "counterfactual",
                       COUNTERFACTUAL, "counterfactual", rx, ry)
    caption = [f"t = {rec['t']:g} s  decision: {rec['behaviour']}"]
    shown = [c for c in layout.caption if values.get(c) not in (None, "none")]
    if shown:
        caption.append(", ".join(f"{c.split('.')[-1]}: {_show(values[c])}" for c in shown))
    reach = [math.hypot(e.x - rx, e.y - ry) + 1.0 for e in ents if e.kind != "zone"]
    reach += [math.hypot(e.from_x - rx, e.from_y - ry) + 1.0 for e in ents if e.from_x is not None]
    reach += [math.hypot(e.x - rx, e.y - ry) + e.radius + 0.5 for e in ents if e.kind == "zone"]
    r = max([3.0] + reach)
    return Scene(rec["t"], rec["behaviour"], heading, ents, (rx - r, rx + r, ry - r, ry + r),
                 caption, missing, info)


@dataclass
class _At:
    entity: str
    kind: str
    label: str
    x: float
    y: float
    colour: str
    collection: str | None
    name: str                  # the map's name for it (a zone's `around`)


def _entity_name(p: Point) -> str:
    """`human` for a point at human.x / human.y; else the map's own name for it."""
    if isinstance(p.x, str) and isinstance(p.y, str) and p.x.endswith(".x") and p.y.endswith(".y") \
            and p.x[:-2] == p.y[:-2] and "." not in p.x[:-2]:
        return p.x[:-2]
    return p.name


def _members(values: dict, coll: str) -> list[str]:
    listed = values.get(coll)
    if isinstance(listed, list):
        ids = [str(m.get("id")) for m in listed if isinstance(m, dict) and m.get("id") is not None]
        return list(dict.fromkeys(ids))
    return []


def _points(env, layout: MapLayout, values: dict) -> tuple[list[_At], list[str]]:
    """The points and the members of every collection with positions (those the map names
    with its fields, the others with their x and y fields)."""
    out, missing = [], []
    fields = {p.collection: p for p in layout.points if p.collection is not None}
    colls = getattr(env.spec, "collections", None) or {}
    for c in colls:
        if c not in fields and "x" in colls[c].fields and "y" in colls[c].fields:
            fields[c] = Point(c, c, "x", "y", c)
    for j, p in enumerate(q for q in layout.points if q.collection is None):
        x, y = layout.resolve(values, p.x), layout.resolve(values, p.y)
        name = _entity_name(p)
        if x is None or y is None:
            missing.append(p.label)
            continue
        out.append(_At(name, "point", p.label, x, y, POINT[j % len(POINT)], None, p.name))
    for k, (c, p) in enumerate(fields.items()):
        for i in _members(values, c):
            base = f"{c}[{i}]."
            x, y = layout.resolve(values, base + p.x), layout.resolve(values, base + p.y)
            label = i if p.label == c else f"{p.label} {i}"
            if x is None or y is None:
                missing.append(f"{c}[{i}]")
                continue
            out.append(_At(f"{c}[{i}]", "member", label, x, y, MEMBER[k % len(MEMBER)], c, f"{c}[{i}]"))
    return out, missing


def _moved(env, layout, points: list[_At], after: dict, kind: str, colour: str, why: str,
           rx: float, ry: float) -> list[Entity]:
    """The points (and the robot) that stand elsewhere in the state `after`."""
    later, _ = _points(env, layout, after)
    where = {p.entity: p for p in later}
    moved = []
    bx, by = layout.resolve(after, layout.robot.x), layout.resolve(after, layout.robot.y)
    if bx is not None and by is not None and (bx, by) != (rx, ry):
        moved.append(Entity(f"{kind}:robot", kind, f"{layout.robot.label} {why}", bx, by, colour,
                            from_x=rx, from_y=ry))
    for p in points:
        q = where.get(p.entity)
        if q is None or (q.x, q.y) == (p.x, p.y):
            continue
        moved.append(Entity(f"{kind}:{p.entity}", kind, f"{p.label} {why}", q.x, q.y, colour,
                            math.hypot(q.x - (bx if bx is not None else rx), q.y - (by if by is not None else ry)),
                            collection=p.collection, from_x=p.x, from_y=p.y))
    return moved


def _occluder_at(layout, occ, values, rx, ry, heading):
    if occ.x is not None:
        return layout.resolve(values, occ.x), layout.resolve(values, occ.y)
    a = math.radians(heading)
    return (rx + occ.ahead * math.cos(a) - occ.left * math.sin(a),
            ry + occ.ahead * math.sin(a) + occ.left * math.cos(a))


def _show(v) -> str:
    if isinstance(v, float):
        return f"{v:.2f}"
    return str(v).lower() if isinstance(v, bool) else str(v)
