"""The spec's optional `[lexicon]`: the words a dialogue understands and speaks.

Format (all sections optional; documented in docs/dialogue.md):

    [lexicon.behaviours]   id = ["phrase", ...]  or  { words = [...], said = "paused", name = "pause" }
    [lexicon.entities]     id = { name = "the forklift", words = [...], facts = { "env.occluder" = "forklift" } }
    [lexicon.variables]    "env.visibility" = ["visibility", "sight"]        (variables or [define] names)
    [lexicon.actions]      id = { words = [...], set = { var = value }, target = "behaviour" }
                           id = { words = [...], move = "human", away_from = "robot" | toward = "robot",
                                  amount = 1.0, unit = "m", target = "behaviour" }
    [lexicon.causes]       constraint = "template naming {var} values (enums read as entity names)"

Generic fallbacks make an envelope without a lexicon usable: behaviour ids ("full_speed" ->
"full speed", and a last word such as "stop" no other behaviour claims), variable names
("human.x", "x", "human x"), and every enum value as an entity ("forklift" -> env.occluder ==
'forklift')."""
from __future__ import annotations

from dataclasses import dataclass, field

from ..errors import SpecError
from ..state import reading_problem
from ..template import placeholders
from .words import stems


@dataclass(frozen=True)
class Entity:
    id: str
    name: str
    facts: dict
    words: tuple[str, ...] = ()


@dataclass(frozen=True)
class Action:
    id: str
    words: tuple[str, ...]
    set: dict = field(default_factory=dict)
    move: tuple[str, str] | None = None        # the point that moves: (x var, y var)
    anchor: tuple[str, str] | None = None      # the point it moves relative to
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


_BEHAVIOUR_KEYS = {"words", "said", "name"}
_ENTITY_KEYS = {"name", "words", "facts"}
_ACTION_KEYS = {"words", "set", "move", "away_from", "toward", "amount", "unit", "target"}
_SECTIONS = {"behaviours", "entities", "variables", "actions", "causes"}


class Lexicon:
    """The vocabulary of one envelope: phrases to behaviours, entities, variables, actions."""

    def __init__(self, env, raw: dict | None = None):
        self.env = env
        spec = env.spec
        self.file = spec.file
        raw = spec.lexicon if raw is None else raw
        self._check_table(raw, "[lexicon]", _SECTIONS)
        self.said: dict[str, str] = {}
        self.names: dict[str, str] = {}
        self.entities: dict[str, Entity] = {}
        self.actions: dict[str, Action] = {}
        self.variable_words: dict[str, list[str]] = {}
        self.causes: dict[str, str] = {}
        phrases: list[Phrase] = []

        words_for: dict[str, list[str]] = {}
        for bid, entry in self._table(raw, "behaviours").items():
            where = f"[lexicon.behaviours] {bid}"
            self._known(bid, spec.behaviours, where, "behaviour")
            if isinstance(entry, list):
                entry = {"words": entry}
            self._check_table(entry, where, _BEHAVIOUR_KEYS)
            words_for[bid] = self._words(entry.get("words", []), where)
            for k in ("said", "name"):
                if k in entry:
                    if not isinstance(entry[k], str):
                        raise self._error(f"{k} must be a string", where)
                    (self.said if k == "said" else self.names)[bid] = entry[k]
        for bid in spec.behaviours:
            for w in words_for.get(bid, []):
                phrases.append(Phrase(stems(w), "behaviour", bid))
            phrases.append(Phrase(stems(bid.replace("_", " ")), "behaviour", bid, True))
        parts: dict[str, set] = {}
        for bid in spec.behaviours:
            for p in bid.split("_"):
                parts.setdefault(p, set()).add(bid)
        for p, owners in parts.items():
            if len(owners) == 1 and len(p) > 2 and not any(words_for.get(b) for b in owners):
                phrases.append(Phrase(stems(p), "behaviour", next(iter(owners)), True))

        for vname, entry in self._table(raw, "variables").items():
            where = f"[lexicon.variables] {vname}"
            if vname not in spec.variables and vname not in spec.defines:
                raise self._error(f"{vname!r} is not a variable or definition of {spec.id}", where)
            self.variable_words[vname] = self._words(entry, where)
        for vname in list(spec.variables) + list(spec.defines):
            for w in self.variable_words.get(vname, []):
                phrases.append(Phrase(stems(w), "variable", vname))
            short = vname.split(".")[-1]
            for w in {vname, short.replace("_", " "), vname.replace(".", " ").replace("_", " ")}:
                phrases.append(Phrase(stems(w), "variable", vname, True))

        for eid, entry in self._table(raw, "entities").items():
            where = f"[lexicon.entities] {eid}"
            self._check_table(entry, where, _ENTITY_KEYS)
            facts = self._facts(entry.get("facts", {}), where + " facts")
            if not facts:
                raise self._error("an entity needs facts = { variable = value }", where)
            words = self._words(entry.get("words", []), where)
            name = entry.get("name", eid.replace("_", " "))
            self.entities[eid] = Entity(eid, name, facts, tuple(words))
            for w in words + [eid.replace("_", " "), name]:
                phrases.append(Phrase(stems(w), "entity", eid))
        covered = {(k, v) for e in self.entities.values() for k, v in e.facts.items() if len(e.facts) == 1}
        for vname, var in spec.variables.items():
            if var.type.kind != "enum":
                continue
            for value in var.type.values:
                if value == "none" or (vname, value) in covered:
                    continue
                eid = f"{vname}={value}"
                self.entities[eid] = Entity(eid, value.replace("_", " "), {vname: value})
                phrases.append(Phrase(stems(value.replace("_", " ")), "entity", eid, True))

        for aid, entry in self._table(raw, "actions").items():
            where = f"[lexicon.actions] {aid}"
            self.actions[aid] = self._action(aid, entry, where)
            for w in self.actions[aid].words:
                phrases.append(Phrase(stems(w), "action", aid))

        for cid, text in self._table(raw, "causes").items():
            where = f"[lexicon.causes] {cid}"
            self._known(cid, spec.constraints, where, "constraint")
            if not isinstance(text, str):
                raise self._error("a cause is a template string", where)
            try:
                names = placeholders(text)
            except ValueError as e:
                raise self._error(str(e), where) from None
            for n, _ in names:
                if n not in spec.variables and n not in spec.defines and n.removeprefix("P.") not in spec.parameters:
                    raise self._error(f"{{{n}}} names no variable, definition or parameter", where)
            self.causes[cid] = text

        phrases = [p for p in phrases if p.stems]
        phrases.sort(key=lambda p: (-len(p.stems), p.generic))
        self.phrases = phrases

    # words for speaking -------------------------------------------------------
    def behaviour_name(self, b: str) -> str:
        return self.names.get(b, b.replace("_", "-"))

    def behaviour_said(self, b: str) -> str:
        return self.said.get(b, f"chose to {self.behaviour_name(b)}")

    def variable_name(self, v: str) -> str:
        words = self.variable_words.get(v)
        return words[0] if words else v.split(".")[-1].replace("_", " ")

    def value_name(self, var: str, value) -> str:
        """An enum value in words: the entity naming exactly that fact, else the value."""
        for e in self.entities.values():
            if e.facts == {var: value}:
                return e.name
        return str(value).replace("_", " ")

    def entities_in(self, facts: dict) -> list[Entity]:
        """Entities all of whose facts hold in `facts` (lexicon entities first)."""
        return [e for e in self.entities.values()
                if all(facts.get(k, object()) == v for k, v in e.facts.items())]

    # validation helpers -------------------------------------------------------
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

    def _words(self, words, where: str) -> list[str]:
        if not isinstance(words, list) or not all(isinstance(w, str) and w.strip() for w in words):
            raise self._error("words must be a list of non-empty strings", where)
        return list(words)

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

    def _point(self, group, where: str) -> tuple[str, str]:
        if not isinstance(group, str):
            raise self._error("a point is a state group name such as \"human\"", where)
        xy = (f"{group}.x", f"{group}.y")
        for v in xy:
            if v not in self.env.spec.variables:
                raise self._error(f"{group!r} has no position: {v} is not a variable", where)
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
            anchor = self._point(entry.get("away_from", entry.get("toward")), where)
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


_CACHE: dict[str, Lexicon] = {}


def lexicon_of(env) -> Lexicon:
    """The envelope's lexicon, built once per spec digest."""
    lex = _CACHE.get(env.digest)
    if lex is None or lex.env is not env:
        lex = _CACHE[env.digest] = Lexicon(env)
    return lex
