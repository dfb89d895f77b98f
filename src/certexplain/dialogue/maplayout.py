"""What a top-down map of one state shows, from the lexicon's `[lexicon.map]` (no drawing here).

    [lexicon.map]
    robot   = { x = "robot.x", y = "robot.y", heading = 0, label = "robot" }   # heading: degrees
                                                # counter-clockwise from +x, or a variable
    points  = { worker = { x = "human.x", y = "human.y", label = "worker" } }
    zones   = [ { radius = "P.d_min", label = "minimum separation" },        # a circle
                { radius = "P.guide_radius", from = -180, to = 0, label = "guidance zone" } ]
                                                # a sector, degrees relative to the heading
    caption = ["env.visibility", "env.occluder"]
    occluder = { present = "env.occluder", ahead = 4, left = 1, label = "occluder" }
                                                # drawn while `present` is set (a bool that is
                                                # true, an enum not "none"): at x, y, or `ahead`
                                                # / `left` metres in the robot's frame

A coordinate, heading or radius is a number, a variable, a definition or `P.name`. A point may
name a collection (`{ collection = "workers", x = "x", y = "y" }`): one marker per member
present in the state (keys `workers[ID].x`). Without `[lexicon.map]`, every group with `.x`
and `.y` variables is a point and the robot is the anchor of the lexicon's move actions."""
from __future__ import annotations

import math
import re
from dataclasses import dataclass


@dataclass(frozen=True)
class Point:
    name: str
    label: str
    x: object                      # a variable / definition name, or a number
    y: object
    collection: str | None = None  # one marker per member of this collection


@dataclass(frozen=True)
class Zone:
    label: str
    radius: object
    start: float | None = None     # degrees relative to the heading; None: a full circle
    end: float | None = None
    around: str = "robot"


@dataclass(frozen=True)
class Occluder:
    """What blocks the robot's view, drawn while the `present` reading says it is there."""
    present: str                   # a bool or enum variable
    label: str
    x: object = None               # absolute position, or
    y: object = None
    ahead: float = 0.0             # metres along the heading (used when x, y are not given)
    left: float = 0.0              # metres to the robot's left

    def there(self, values: dict) -> bool:
        v = values.get(self.present)
        return v is True or (isinstance(v, str) and v != "none")


@dataclass(frozen=True)
class MapLayout:
    robot: Point
    heading: object = 0.0
    points: tuple[Point, ...] = ()
    zones: tuple[Zone, ...] = ()
    caption: tuple[str, ...] = ()
    occluder: Occluder | None = None

    def resolve(self, values: dict, item) -> float | None:
        """A number for a coordinate, heading or radius in this state (None: unusable)."""
        v = item if isinstance(item, (int, float)) and not isinstance(item, bool) else values.get(item)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            return None
        return float(v)

    def positions(self, values: dict) -> list[tuple[str, float | None, float | None]]:
        """(label, x, y) of the robot and every point (collection members expanded)."""
        out = [(self.robot.label, self.resolve(values, self.robot.x), self.resolve(values, self.robot.y))]
        for p in self.points:
            if p.collection is None:
                out.append((p.label, self.resolve(values, p.x), self.resolve(values, p.y)))
                continue
            ids = sorted({m.group(1) for k in values for m in [_MEMBER.match(k)]
                          if m and m.group(0).startswith(p.collection + "[")})
            for i in ids:
                base = f"{p.collection}[{i}]."
                out.append((f"{p.label} {i}", self.resolve(values, base + p.x), self.resolve(values, base + p.y)))
        return out

    def variables(self) -> set[str]:
        """The position variables the map reads (to find a counterfactual's moved points)."""
        items = [self.robot.x, self.robot.y] + [c for p in self.points if p.collection is None for c in (p.x, p.y)]
        return {i for i in items if isinstance(i, str)}


_MEMBER = re.compile(r"^[A-Za-z_]\w*\[([^\]]+)\]\.")
_ROBOT_KEYS = {"x", "y", "heading", "label"}
_POINT_KEYS = {"x", "y", "label", "collection"}
_ZONE_KEYS = {"radius", "from", "to", "label", "around"}
_OCCLUDER_KEYS = {"present", "x", "y", "ahead", "left", "label"}
_MAP_KEYS = {"robot", "points", "zones", "caption", "occluder"}


def parse_map(spec, raw) -> MapLayout:
    """Validate `[lexicon.map]`; ValueError("key: what is wrong") on a bad entry."""
    _keys(raw, _MAP_KEYS, "map")
    if "robot" not in raw:
        raise ValueError("needs robot = { x = ..., y = ... } (the point the map centres on)")
    r = raw["robot"]
    _keys(r, _ROBOT_KEYS, "robot")
    robot = Point("robot", _label(r, "robot"), _coord(spec, r, "x", "robot"), _coord(spec, r, "y", "robot"))
    heading = _coord(spec, r, "heading", "robot", default=0.0)
    points = []
    table = raw.get("points", {})
    if not isinstance(table, dict):
        raise ValueError("points must be a table of name = { x = ..., y = ... }")
    for name, p in table.items():
        _keys(p, _POINT_KEYS, f"points.{name}")
        coll = p.get("collection")
        if coll is not None:
            if coll not in (getattr(spec, "collections", None) or {}):
                raise ValueError(f"points.{name}: {coll!r} is not a collection of {spec.id}")
            for k in ("x", "y"):
                if not isinstance(p.get(k), str):
                    raise ValueError(f"points.{name}: {k} must name the members' field")
            points.append(Point(name, _label(p, name), p["x"], p["y"], coll))
        else:
            points.append(Point(name, _label(p, name), _coord(spec, p, "x", f"points.{name}"),
                                _coord(spec, p, "y", f"points.{name}")))
    zones = []
    zs = raw.get("zones", [])
    if not isinstance(zs, list):
        raise ValueError("zones must be a list of { radius = ..., label = ... }")
    names = {"robot"} | {p.name for p in points}
    for i, z in enumerate(zs):
        where = f"zones[{i}]"
        _keys(z, _ZONE_KEYS, where)
        if ("from" in z) != ("to" in z):
            raise ValueError(f"{where}: a sector needs both from and to (degrees relative to the heading)")
        ends = [_number(z[k], f"{where}.{k}") for k in ("from", "to") if k in z]
        around = z.get("around", "robot")
        if around not in names:
            raise ValueError(f"{where}.around: {around!r} is not a point of the map ({', '.join(sorted(names))})")
        zones.append(Zone(_label(z, f"zone {i + 1}"), _coord(spec, z, "radius", where),
                          *(ends or (None, None)), around=around))
    caption = raw.get("caption", [])
    if not isinstance(caption, list) or not all(isinstance(c, str) for c in caption):
        raise ValueError("caption must be a list of variable or definition names")
    for c in caption:
        if c not in spec.variables and c not in spec.defines:
            raise ValueError(f"caption: {c!r} is not a variable or definition of {spec.id}")
    occluder = _occluder(spec, raw["occluder"]) if "occluder" in raw else None
    return MapLayout(robot, heading, tuple(points), tuple(zones), tuple(caption), occluder)


def _occluder(spec, o) -> Occluder:
    _keys(o, _OCCLUDER_KEYS, "occluder")
    present = o.get("present")
    var = spec.variables.get(present) if isinstance(present, str) else None
    if var is None or var.type.kind not in ("bool", "enum"):
        raise ValueError("occluder.present: name a bool or enum variable (the occluder is drawn "
                         "while it is true, or not \"none\")")
    if ("x" in o) != ("y" in o):
        raise ValueError("occluder: give both x and y, or neither (then ahead / left place it)")
    if "x" in o and ({"ahead", "left"} & set(o)):
        raise ValueError("occluder: x, y and ahead / left exclude each other")
    x = _coord(spec, o, "x", "occluder") if "x" in o else None
    y = _coord(spec, o, "y", "occluder") if "y" in o else None
    ahead = _number(o.get("ahead", 0.0), "occluder.ahead")
    left = _number(o.get("left", 0.0), "occluder.left")
    return Occluder(present, _label(o, "occluder"), x, y, ahead, left)


def default_map(spec, anchor_group: str | None = None) -> MapLayout | None:
    """Every group with .x and .y as a point; the robot is `anchor_group` (or the first
    group that is not actionable). None when the spec has no positions."""
    groups = [g for g in dict.fromkeys(v.group for v in spec.variables.values())
              if f"{g}.x" in spec.variables and f"{g}.y" in spec.variables]
    if not groups:
        return None
    if anchor_group not in groups:
        anchor_group = next((g for g in groups if not spec.variables[f"{g}.x"].actionable), groups[0])
    robot = Point(anchor_group, anchor_group, f"{anchor_group}.x", f"{anchor_group}.y")
    points = tuple(Point(g, g, f"{g}.x", f"{g}.y") for g in groups if g != anchor_group)
    return MapLayout(robot, 0.0, points)


def _keys(t, allowed: set, where: str) -> None:
    if not isinstance(t, dict):
        raise ValueError(f"{where} must be a table")
    extra = sorted(set(t) - allowed)
    if extra:
        raise ValueError(f"{where}: unknown key {extra[0]!r} (expected: {', '.join(sorted(allowed))})")


def _label(t: dict, default: str) -> str:
    label = t.get("label", default)
    if not isinstance(label, str) or not label.strip():
        raise ValueError(f"{default}: label must be a non-empty string")
    return label


def _number(v, where: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ValueError(f"{where}: expected a number, got {v!r}")
    return float(v)


def _coord(spec, t: dict, key: str, where: str, default=None):
    if key not in t:
        if default is not None:
            return default
        raise ValueError(f"{where}: needs {key}")
    v = t[key]
    if isinstance(v, str):
        name = v
        if name.startswith("P."):
            p = spec.parameters.get(name[2:])
            if p is None or not p.type.numeric:
                raise ValueError(f"{where}.{key}: {name!r} is not a numeric parameter of {spec.id}")
            return p.value
        var = spec.variables.get(name)
        if var is None and name not in spec.defines:
            raise ValueError(f"{where}.{key}: {name!r} is not a variable or definition of {spec.id}")
        if var is not None and not var.type.numeric:
            raise ValueError(f"{where}.{key}: {name} is {var.type.kind}, not a number")
        return name
    return _number(v, f"{where}.{key}")
