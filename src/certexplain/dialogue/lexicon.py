"""The spec's optional `[lexicon]`: the words a dialogue understands and speaks.

Format (all sections optional; documented in docs/dialogue.md):

    [lexicon.behaviours]   id = ["phrase", ...]  or  { words = [...], name = "manual-follow",
                                                        verb = "switch to manual-follow", said = "switched ..." }
    [lexicon.entities]     id = { name = "the forklift", words = [...], facts = { "env.occluder" = "forklift" } }
    [lexicon.variables]    "env.visibility" = ["visibility", "sight"]        (variables or [define] names)
                           "human.side" = { words = [...], owner = "you", unit = "m", says = "you are on my {value}",
                                            true = "...", false = "...", asks = ["how far"] }
    [lexicon.groups]       human = "you"   robot = "me"   cell = "the"     (whose a group's readings are)
    [lexicon.says]         constraint = "instruction" | "statement" | "condition"   ("*" for all)
    [lexicon.actions]      id = { words = [...], set = { var = value }, target = "behaviour" }
                           id = { words = [...], move = "human", away_from = "robot" | toward = [0, 0],
                                  amount = 1.0, unit = "m", target = "behaviour" }
    [lexicon.causes]       constraint = "template naming {var} values (enums read as entity names)"
    [lexicon.map]          robot = { x, y, heading }, points = { name = { x, y } }, zones = [...]

Generic fallbacks make an envelope without a lexicon usable: behaviour ids ("full_speed" ->
"full speed", and a last word such as "stop" no other behaviour claims), variable names
("human.x", "x", "human x"), and every enum value as an entity ("forklift" -> env.occluder ==
'forklift'). Everything here is validated on load: a SpecError names `[lexicon.section] key`."""
from __future__ import annotations

from dataclasses import dataclass, field

from ..errors import SpecError
from ..ir.walk import iter_nodes
from ..state import reading_problem
from ..template import placeholders
from .maplayout import MapLayout, parse_map
from .words import stems

OWNERS = ("you", "me", "the")
STYLES = ("instruction", "statement", "condition")
# The contract's S_t = <H_t, R_t, E_t, P>: without [lexicon.groups], `human` readings are the
# listener's and `robot` readings the speaker's; every other group is spoken of neutrally.
DEFAULT_OWNERS = {"human": "you", "robot": "me"}


@dataclass(frozen=True)
class Entity:
    id: str
    name: str
    facts: dict
    words: tuple[str, ...] = ()

    @property
    def generic(self) -> bool:
        return "=" in self.id


@dataclass(frozen=True)
class Action:
    id: str
    words: tuple[str, ...]
    set: dict = field(default_factory=dict)
    move: tuple[str, str] | None = None        # the point that moves: (x var, y var)
    anchor: tuple | None = None                # the point it moves relative to: vars or numbers
    sign: float = 1.0                          # +1 away from the anchor, -1 toward it
    amount: float | None = None
    unit: str | None = None
    target: str | None = None


@dataclass(frozen=True)
class Phrase:
    stems: tuple[str, ...]
    kind: str          # behaviour | entity | variable | action
    key: str
    generic: bool = False


@dataclass(frozen=True)
class VariableWords:
    """How to speak of one variable or definition (every field optional)."""
    words: tuple[str, ...] = ()
    owner: str | None = None
    unit: str | None = None
    says: str | None = None          # "you are on my {value}"
    true: str | None = None          # a bool's value in words
    false: str | None = None
    asks: tuple[str, ...] = ()       # status questions about it ("how far")


_BEHAVIOUR_KEYS = {"words", "said", "name", "verb"}
_ENTITY_KEYS = {"name", "words", "facts"}
_VARIABLE_KEYS = {"words", "owner", "unit", "says", "true", "false", "asks"}
_ACTION_KEYS = {"words", "set", "move", "away_from", "toward", "amount", "unit", "target"}
_SECTIONS = {"behaviours", "entities", "variables", "groups", "says", "actions", "causes", "map"}


class Lexicon:
    """The vocabulary of one envelope: phrases to behaviours, entities, variables, actions,
    and the declared ways of saying things (behaviour forms, owners, units, says styles)."""

    def __init__(self, env, raw: dict | None = None):
        self.env = env
        spec = env.spec
        self.file = spec.file
        raw = spec.lexicon if raw is None else raw
        self._check_table(raw, "[lexicon]", _SECTIONS)
        self.forms: dict[str, dict[str, str]] = {}           # behaviour -> {name, verb, said}
        self.entities: dict[str, Entity] = {}
        self.actions: dict[str, Action] = {}
        self.variables: dict[str, VariableWords] = {}
        self.causes: dict[str, str] = {}
        self.styles: dict[str, str] = {}
        phrases: list[Phrase] = []
        phrases += self._behaviours(self._table(raw, "behaviours"))
        phrases += self._variables(self._table(raw, "variables"))
        phrases += self._entities(self._table(raw, "entities"))
        for aid, entry in self._table(raw, "actions").items():
            self.actions[aid] = self._action(aid, entry, f"[lexicon.actions] {aid}")
            phrases += [Phrase(stems(w), "action", aid) for w in self.actions[aid].words]
        self.groups = self._groups(self._table(raw, "groups"))
        self._causes(self._table(raw, "causes"))
        self._styles(self._table(raw, "says"))
        try:
            self.map: MapLayout | None = parse_map(spec, raw["map"]) if "map" in raw else None
        except ValueError as e:
            raise self._error(str(e), "[lexicon.map]") from None
        phrases = [p for p in phrases if p.stems]
        phrases.sort(key=lambda p: (-len(p.stems), p.generic))
        self.phrases = phrases
        self.by_first: dict[str, list[Phrase]] = {}
        for p in phrases:
            self.by_first.setdefault(p.stems[0], []).append(p)

    # what the rest of the dialogue reads -------------------------------------------
    def variable_name(self, v: str) -> str:
        w = self.variables.get(v)
        return w.words[0] if w and w.words else v.split(".")[-1].replace("_", " ")

    def owner(self, v: str) -> str:
        """Whose reading `v` is: "you", "me" or "the" (neutral). A definition belongs to the
        owner of everything it reads, if that is one owner."""
        w = self.variables.get(v)
        if w and w.owner:
            return w.owner
        spec = self.env.spec
        if v in spec.variables:
            return self.groups.get(spec.variables[v].group, "the")
        member = _member(v)
        if member is not None:                      # a collection member's field: "workers[w1].x"
            return "the"
        if v in spec.defines:
            owners = {self.owner(x.value) for x in iter_nodes(spec.defines[v]) if x.op == "var"}
            return owners.pop() if len(owners) == 1 else "the"
        return "the"

    def value_name(self, var: str, value) -> str:
        """An enum value in words: the entity naming exactly that fact, else the value."""
        for e in self.entities.values():
            if e.facts == {var: value}:
                return e.name
        return str(value).replace("_", " ")

    def entities_in(self, facts: dict) -> list[Entity]:
        """Entities all of whose facts hold in `facts` (lexicon entities first)."""
        return [e for e in self.entities.values()
                if all(k in facts and same_value(facts[k], v) for k, v in e.facts.items())]

    def style(self, cid: str) -> str | None:
        """The declared style of a constraint's `says` (None: detect it from the words)."""
        return self.styles.get(cid, self.styles.get("*"))

    # sections ------------------------------------------------------------------------
    def _behaviours(self, table: dict) -> list[Phrase]:
        spec = self.env.spec
        words_for: dict[str, list[str]] = {}
        for bid, entry in table.items():
            where = f"[lexicon.behaviours] {bid}"
            self._known(bid, spec.behaviours, where, "behaviour")
            if isinstance(entry, list):
                entry = {"words": entry}
            self._check_table(entry, where, _BEHAVIOUR_KEYS)
            words_for[bid] = self._words(entry.get("words", []), where)
            self.forms[bid] = {k: self._text(entry[k], f"{where} {k}") for k in ("said", "name", "verb") if k in entry}
        out = []
        for bid in spec.behaviours:
            out += [Phrase(stems(w), "behaviour", bid) for w in words_for.get(bid, [])]
            out.append(Phrase(stems(bid.replace("_", " ")), "behaviour", bid, True))
            for k in ("name", "verb"):
                if k in self.forms.get(bid, {}):
                    out.append(Phrase(stems(self.forms[bid][k]), "behaviour", bid, True))
        parts: dict[str, set] = {}
        for bid in spec.behaviours:
            for p in bid.split("_"):
                parts.setdefault(p, set()).add(bid)
        for p, owners in parts.items():
            if len(owners) == 1 and len(p) > 2 and not any(words_for.get(b) for b in owners):
                out.append(Phrase(stems(p), "behaviour", next(iter(owners)), True))
        return out

    def _variables(self, table: dict) -> list[Phrase]:
        spec = self.env.spec
        for vname, entry in table.items():
            where = f"[lexicon.variables] {vname}"
            if vname not in spec.variables and vname not in spec.defines:
                raise self._error(f"{vname!r} is not a variable or definition of {spec.id}", where)
            if isinstance(entry, list):
                entry = {"words": entry}
            self._check_table(entry, where, _VARIABLE_KEYS)
            owner = entry.get("owner")
            if owner is not None and owner not in OWNERS:
                raise self._error(f"owner must be one of {', '.join(OWNERS)}, got {owner!r}", where)
            kind = spec.variables[vname].type.kind if vname in spec.variables else "real"
            if ("true" in entry or "false" in entry) and kind != "bool":
                raise self._error("true/false phrases belong to a bool variable", where)
            says = entry.get("says")
            if says is not None:
                self._template(says, where + " says", allowed={"value"})
            self.variables[vname] = VariableWords(
                tuple(self._words(entry.get("words", []), where)), owner,
                self._text(entry["unit"], where + " unit") if "unit" in entry else None, says,
                *(self._text(entry[k], f"{where} {k}") if k in entry else None for k in ("true", "false")),
                tuple(self._words(entry.get("asks", []), where + " asks")))
        out = []
        for vname in list(spec.variables) + list(spec.defines):
            w = self.variables.get(vname)
            for p in (w.words + w.asks) if w else ():
                out.append(Phrase(stems(p), "variable", vname))
            short = vname.split(".")[-1]
            for p in {vname, short.replace("_", " "), vname.replace(".", " ").replace("_", " ")}:
                out.append(Phrase(stems(p), "variable", vname, True))
        return out

    def _groups(self, table: dict) -> dict[str, str]:
        """Whose each group's readings are: declared, else the group a move action moves is
        the listener's ("you") and its anchor the speaker's ("me"), else DEFAULT_OWNERS."""
        spec = self.env.spec
        known = {v.group for v in spec.variables.values()}
        out = {g: o for g, o in DEFAULT_OWNERS.items() if g in known}
        for a in self.actions.values():
            if a.move is not None:
                out.setdefault(a.move[0].split(".")[0], "you")
                if isinstance(a.anchor[0], str):
                    out.setdefault(a.anchor[0].split(".")[0], "me")
        for g, owner in table.items():
            where = f"[lexicon.groups] {g}"
            if g not in known:
                raise self._error(f"{g!r} is not a state group of {spec.id} (groups: {', '.join(sorted(known))})", where)
            if owner not in OWNERS:
                raise self._error(f"a group's owner is one of {', '.join(OWNERS)}, got {owner!r}", where)
            out[g] = owner
        return out

    def _entities(self, table: dict) -> list[Phrase]:
        spec = self.env.spec
        out = []
        for eid, entry in table.items():
            where = f"[lexicon.entities] {eid}"
            self._check_table(entry, where, _ENTITY_KEYS)
            facts = self._facts(entry.get("facts", {}), where + " facts")
            if not facts:
                raise self._error("an entity needs facts = { variable = value }", where)
            words = self._words(entry.get("words", []), where)
            name = self._text(entry.get("name", eid.replace("_", " ")), where + " name")
            self.entities[eid] = Entity(eid, name, facts, tuple(words))
            out += [Phrase(stems(w), "entity", eid) for w in words + [eid.replace("_", " "), name]]
        covered = {(k, v) for e in self.entities.values() for k, v in e.facts.items() if len(e.facts) == 1}
        for vname, var in spec.variables.items():
            if var.type.kind != "enum":
                continue
            for value in var.type.values:
                if value == "none" or (vname, value) in covered:
                    continue
                eid = f"{vname}={value}"
                self.entities[eid] = Entity(eid, value.replace("_", " "), {vname: value})
                out.append(Phrase(stems(value.replace("_", " ")), "entity", eid, True))
        return out

    def _causes(self, table: dict) -> None:
        for cid, text in table.items():
            where = f"[lexicon.causes] {cid}"
            self._known(cid, self.env.spec.constraints, where, "constraint")
            self._template(text, where)
            self.causes[cid] = text

    def _styles(self, table: dict) -> None:
        for cid, style in table.items():
            where = f"[lexicon.says] {cid}"
            if cid != "*":
                self._known(cid, self.env.spec.constraints, where, "constraint")
            if style not in STYLES:
                raise self._error(f"a says style is one of {', '.join(STYLES)}, got {style!r}", where)
            self.styles[cid] = style

    # validation helpers ----------------------------------------------------------------
    def _error(self, message: str, where: str) -> SpecError:
        return SpecError(message, file=self.file, where=where)

    def _table(self, raw: dict, name: str) -> dict:
        t = raw.get(name, {})
        if not isinstance(t, dict):
            raise self._error("must be a table", f"[lexicon.{name}]")
        return t

    def _check_table(self, t, where: str, keys: set) -> None:
        if not isinstance(t, dict):
            raise self._error("must be a table", where)
        extra = sorted(set(t) - keys)
        if extra:
            raise self._error(f"unknown key {extra[0]!r} (expected: {', '.join(sorted(keys))})", where)

    def _known(self, name: str, table: dict, where: str, what: str) -> None:
        if name not in table:
            raise self._error(f"{name!r} is not a {what} of {self.env.id} "
                              f"({what}s: {', '.join(table)})", where)

    def _text(self, v, where: str) -> str:
        if not isinstance(v, str) or not v.strip():
            raise self._error("must be a non-empty string", where)
        return v.strip()

    def _words(self, words, where: str) -> list[str]:
        if not isinstance(words, list) or not all(isinstance(w, str) and w.strip() for w in words):
            raise self._error("words must be a list of non-empty strings", where)
        return list(words)

    def _template(self, text, where: str, allowed: set = frozenset()) -> None:
        spec = self.env.spec
        if not isinstance(text, str):
            raise self._error("must be a template string", where)
        try:
            names = placeholders(text)
        except ValueError as e:
            raise self._error(str(e), where) from None
        for n, _ in names:
            if n not in allowed and n not in spec.variables and n not in spec.defines \
                    and n.removeprefix("P.") not in spec.parameters:
                raise self._error(f"{{{n}}} names no variable, definition or parameter", where)

    def _facts(self, facts, where: str) -> dict:
        if not isinstance(facts, dict):
            raise self._error("must be a table of variable = value", where)
        for k, v in facts.items():
            if k not in self.env.spec.variables:
                raise self._error(f"{k!r} names no variable of {self.env.id}", where)
            problem = reading_problem(self.env.spec.variables[k], v)
            if problem:
                raise self._error(f"{k}: {problem}", where)
        return dict(facts)

    def _point(self, where_to, where: str, fixed_ok: bool = False) -> tuple:
        """A group with .x/.y variables, or (with fixed_ok) a fixed [x, y] point."""
        if fixed_ok and isinstance(where_to, list) and len(where_to) == 2 and all(
                isinstance(c, (int, float)) and not isinstance(c, bool) for c in where_to):
            return (float(where_to[0]), float(where_to[1]))
        if not isinstance(where_to, str):
            raise self._error("a point is a state group name such as \"human\""
                              + (" or a fixed [x, y]" if fixed_ok else ""), where)
        colls = getattr(self.env.spec, "collections", None) or {}
        if where_to in colls and {"x", "y"} <= set(colls[where_to].fields):
            return (f"{where_to}[*].x", f"{where_to}[*].y")    # a member, chosen per question
        xy = (f"{where_to}.x", f"{where_to}.y")
        for v in xy:
            if v not in self.env.spec.variables:
                raise self._error(f"{where_to!r} has no position: {v} is not a variable", where)
        return xy

    def _action(self, aid: str, entry, where: str) -> Action:
        self._check_table(entry, where, _ACTION_KEYS)
        words = self._words(entry.get("words", []), where)
        if not words:
            raise self._error("an action needs words", where)
        target = entry.get("target")
        if target is not None:
            self._known(target, self.env.spec.behaviours, where + " target", "behaviour")
        sets = self._facts(entry.get("set", {}), where + " set")
        move = anchor = None
        sign = 1.0
        if "move" in entry:
            move = self._point(entry["move"], where + " move")
            if ("away_from" in entry) == ("toward" in entry):
                raise self._error("a move needs exactly one of away_from or toward", where)
            sign = 1.0 if "away_from" in entry else -1.0
            anchor = self._point(entry.get("away_from", entry.get("toward")), where, fixed_ok=True)
        elif any(k in entry for k in ("away_from", "toward", "amount")):
            raise self._error("away_from/toward/amount belong to a move (add move = \"group\")", where)
        if not sets and move is None:
            raise self._error("an action needs set = {...} or move = \"group\"", where)
        amount = entry.get("amount")
        if amount is not None and (isinstance(amount, bool) or not isinstance(amount, (int, float)) or amount <= 0):
            raise self._error(f"amount must be a positive number, got {amount!r}", where)
        return Action(aid, tuple(words), sets, move, anchor, sign,
                      float(amount) if amount is not None else (1.0 if move else None),
                      entry.get("unit"), target)


def same_value(a, b) -> bool:
    """Equal readings, where a bool is never equal to a number (True is not 1 here)."""
    return a == b and isinstance(a, bool) == isinstance(b, bool)


def _member(name: str) -> tuple[str, str, str] | None:
    """("workers", "w1", "x") for a collection member's key "workers[w1].x", else None."""
    head, sep, fld = name.partition("].")
    if not sep or "[" not in head:
        return None
    coll, _, member = head.partition("[")
    return coll, member, fld


_CACHE: dict[str, Lexicon] = {}


def lexicon_of(env) -> Lexicon:
    """The envelope's lexicon, built once per spec digest."""
    lex = _CACHE.get(env.digest)
    if lex is None or lex.env is not env:
        lex = _CACHE[env.digest] = Lexicon(env)
    return lex
