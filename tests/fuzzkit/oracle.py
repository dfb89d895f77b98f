"""An independent, hand-written oracle of envelope semantics (no certexplain code): it reads
the spec's TOML with tomllib, parses expressions with Python's `ast`, and evaluates them on
a state in Python's own arithmetic, following the documented rules:

- a reading that is missing, of the wrong type, NaN or outside its range makes every
  constraint that mentions it (directly or through a definition) violated;
- an expression that cannot be evaluated (division by zero, square root of a negative,
  overflow) or whose evaluation passes through a non-finite number is violated;
- `a if c else b` evaluates the condition, then the branch taken; every other operator
  evaluates all its operands;
- permitted(b) iff every requirement of b holds; the decision is the first permitted
  behaviour along the candidate's fallback chain, else the terminal one;
- a collection's members are listed under its name (a list of tables, `id` optional); a
  list that is not one, holds more than `max` members or repeats an id makes every
  constraint that reads the collection violated, and a present member's bad field every
  constraint that reads that field; `all / any / count / sum / min / max (E for w in C)`
  are evaluated over the members present (over none: True, False, 0, 0, +inf, -inf).

Comparisons within 1e-9 (relative) of their boundary are *unsure* (float rounding may differ
in the order of operations), so a verdict is True, False or None (unsure). `unsafe(...)`
is the campaign's test: the controller chose a non-terminal behaviour that the oracle
proves is not permitted."""
from __future__ import annotations

import ast
import math
import re
import tomllib

TOL = 1e-9


class Undefined(Exception):
    """Evaluation fails here (violated, fail-safe)."""


class NonFinite(Undefined):
    """Evaluation passes through inf or NaN (violated, fail-safe)."""


class Unsure(Exception):
    """Too close to a boundary (or to 0 under sqrt / a division) to decide independently."""


def _is_num(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


QUANTIFIERS = ("all", "any", "count", "sum", "min", "max")
ID = re.compile(r"[A-Za-z_:-][A-Za-z0-9_:-]{0,63}")      # a letter first: never a number


class Empty(float):
    """min / max over no members (+-inf): compared exactly, never computed with."""


class Member:
    """One present member bound to a quantifier's name."""

    def __init__(self, collection: str, fields: dict):
        self.collection, self.fields = collection, fields


def _quantifier(n) -> bool:
    return (isinstance(n, ast.Call) and isinstance(n.func, ast.Name) and n.func.id in QUANTIFIERS
            and len(n.args) == 1 and isinstance(n.args[0], ast.GeneratorExp))


def _bad_value(spec: dict, value) -> bool:
    kind = spec["type"]
    value = _item(value)
    if value is None:
        return True
    if kind in ("real", "int"):
        if not _is_num(value):
            return True
        try:
            f = float(value)
        except OverflowError:
            return True
        if f != f:
            return True
        if kind == "int" and not (isinstance(value, int) or f.is_integer()):
            return True
        lo, hi = spec["range"]
        return not lo <= value <= hi
    if kind == "bool":
        return not isinstance(value, bool)
    return not (isinstance(value, str) and value in spec["values"])


def _item(v):
    return v.item() if hasattr(v, "item") and type(v).__module__ == "numpy" else v


class Oracle:
    def __init__(self, toml_text: str):
        data = tomllib.loads(toml_text)
        self.params = {k: (v["value"] if isinstance(v, dict) else v)
                       for k, v in data.get("parameters", {}).items()}
        self.vars = {}
        for group, table in data.get("state", {}).items():
            for name, spec in table.items():
                self.vars[f"{group}.{name}"] = spec
        self.defines = {k: ast.parse(v, mode="eval").body for k, v in data.get("define", {}).items()}
        self.constraints = {k: ast.parse(v["holds"], mode="eval").body
                            for k, v in data.get("constraints", {}).items()}
        self.collections = {
            name: {"max": c["max"], "absent": c.get("absent", "missing"), "vars": c.get("vars", {}),
                   "define": {k: ast.parse(v, mode="eval").body for k, v in c.get("define", {}).items()}}
            for name, c in data.get("collections", {}).items()}
        self.behaviours = data["behaviours"]
        self.terminal = next(b for b, x in self.behaviours.items() if x.get("terminal"))
        self.nominal = data["policy"]["nominal"]
        self._mentions = {}

    # readings -------------------------------------------------------------------
    def bad(self, name: str, value) -> bool:
        return _bad_value(self.vars[name], value)

    def members(self, name: str, state: dict) -> list[dict] | None:
        """The present members of collection `name`, or None when the list is a bad reading."""
        c = self.collections[name]
        value = state.get(name)
        if value is None:
            return [] if c["absent"] == "empty" else None
        if not isinstance(value, list) or len(value) > c["max"]:
            return None
        ids = []
        for m in value:
            if not isinstance(m, dict):
                return None
            if "id" in m:
                if not (isinstance(m["id"], str) and ID.fullmatch(m["id"])) or m["id"] in ids:
                    return None
                ids.append(m["id"])
        return value

    def bad_readings(self, state: dict) -> set[str]:
        """Every bad reading of state by name: `group.var`, a collection, `C[id or i].field`."""
        out = {n for n in self.vars if self.bad(n, state.get(n))}
        for name, c in self.collections.items():
            ms = self.members(name, state)
            if ms is None:
                out.add(name)
                continue
            for i, m in enumerate(ms):
                for f, spec in c["vars"].items():
                    if _bad_value(spec, m.get(f)):
                        out.add(f"{name}[{m.get('id', i)}].{f}")
        return out

    def _unreadable(self, mentioned: set, state: dict) -> bool:
        """Some reading an expression mentions is bad (fail-safe: the expression is violated)."""
        for v in mentioned:
            if v in self.collections:
                if self.members(v, state) is None:
                    return True
            elif v in self.vars:
                if self.bad(v, state.get(v)):
                    return True
            else:                                   # "C.field" of every present member
                name, f = v.split(".", 1)
                ms = self.members(name, state) or []
                if any(_bad_value(self.collections[name]["vars"][f], m.get(f)) for m in ms):
                    return True
        return False

    def mentions(self, node, scope: dict | None = None) -> set[str]:
        """Readings an expression mentions, through definitions too: `group.var`, a
        collection's name for each quantifier over it, and `C.field` for member fields.
        `scope` maps quantified names (and `self`) to their collection."""
        key = (id(node), tuple(sorted((scope or {}).items())))
        if key in self._mentions:
            return self._mentions[key]
        scope = scope or {}
        out: set[str] = set()

        def walk(n, sc):
            if _quantifier(n):
                g = n.args[0].generators[0]
                out.add(g.iter.id)
                walk(n.args[0].elt, {**sc, g.target.id: g.iter.id})
                return
            if isinstance(n, ast.Attribute) and isinstance(n.value, ast.Name):
                base = n.value.id
                if base in sc:
                    c = self.collections[sc[base]]
                    if n.attr in c["vars"]:
                        out.add(f"{sc[base]}.{n.attr}")
                    else:
                        out.update(self.mentions(c["define"][n.attr], {"self": sc[base]}))
                elif base != "P":
                    out.add(f"{base}.{n.attr}")
                return
            if isinstance(n, ast.Name) and n.id in self.defines:
                out.update(self.mentions(self.defines[n.id]))
                return
            for child in ast.iter_child_nodes(n):
                walk(child, sc)

        walk(node, scope)
        self._mentions[key] = out
        return out

    # evaluation ---------------------------------------------------------------------
    def holds(self, cid: str, state: dict) -> bool | None:
        """Whether constraint cid holds in state: True, False, or None (unsure)."""
        node = self.constraints[cid]
        if self._unreadable(self.mentions(node), state):
            return False
        try:
            return self._bool(node, {k: _item(v) for k, v in state.items()}, {})
        except Undefined:
            return False
        except Unsure:
            return None

    def permitted(self, behaviour: str, state: dict) -> bool | None:
        verdicts = [self.holds(c, state) for c in self.behaviours[behaviour].get("requires", [])]
        if any(v is False for v in verdicts):
            return False
        return None if any(v is None for v in verdicts) else True

    def chain(self, candidate: str) -> list[str]:
        out, b = [], candidate
        while b is not None and b not in out:
            out.append(b)
            b = self.behaviours[b].get("fallback")
        return out

    def unsafe(self, decided: str, state: dict) -> bool:
        """The controller's decision is a non-terminal behaviour the oracle proves blocked."""
        return decided != self.terminal and self.permitted(decided, state) is False

    def claim(self, text: str, state: dict, decision: str, candidate: str) -> bool | None:
        """A property's claim in a state, given the controller's decision there."""
        node = ast.parse(text, mode="eval").body
        env = {k: _item(v) for k, v in state.items()}
        if self._unreadable(self.mentions(node), state):
            return None                       # claims are about valid states only
        try:
            return self._bool(node, env, {"decision": decision, "candidate": candidate})
        except (Undefined, Unsure):
            return None

    def _bool(self, n, s, extra):
        if isinstance(n, ast.BoolOp):
            vals = [self._bool(v, s, extra) for v in n.values]      # all evaluated
            if isinstance(n.op, ast.And):
                return False if False in vals else (None if None in vals else True)
            return True if True in vals else (None if None in vals else False)
        if isinstance(n, ast.UnaryOp) and isinstance(n.op, ast.Not):
            v = self._bool(n.operand, s, extra)
            return None if v is None else not v
        if _quantifier(n) and n.func.id in ("all", "any"):
            vals = [self._bool(n.args[0].elt, s, {**extra, name: m}) for name, m in self._bind(n, s)]
            if n.func.id == "all":
                return False if False in vals else (None if None in vals else True)
            return True if True in vals else (None if None in vals else False)
        if isinstance(n, ast.Call) and n.func.id in ("held_for", "within"):
            # a single state is a first tick (docs/time.md): nothing has held yet, so
            # held_for(C, T > 0) is false, and within(C, T) is C now
            c = self._bool(n.args[0], s, extra)
            if n.func.id == "within":
                return c
            t = self._value(n.args[1], s, extra)
            return c if t == 0 else False
        if isinstance(n, ast.Call) and n.func.id == "implies":
            a, b = (self._bool(x, s, extra) for x in n.args)
            if a is False or b is True:
                return True
            return None if a is None or b is None else False
        if isinstance(n, ast.Compare):
            items = [n.left, *n.comparators]
            vals = [self._value(x, s, extra) for x in items]
            out = True
            for op, a, b in zip(n.ops, vals, vals[1:]):
                v = self._compare(op, a, b)
                if v is False:
                    out = False
                elif v is None and out is True:
                    out = None
            return out
        if isinstance(n, ast.IfExp):
            c = self._bool(n.test, s, extra)
            if c is None:
                a, b = self._bool(n.body, s, extra), self._bool(n.orelse, s, extra)
                return a if a == b else None
            return self._bool(n.body if c else n.orelse, s, extra)
        v = self._value(n, s, extra)
        if isinstance(v, bool):
            return v
        raise TypeError(f"not a condition: {ast.dump(n)}")

    def _compare(self, op, a, b):
        if isinstance(a, Empty) or isinstance(b, Empty):
            return {ast.Lt: a < b, ast.LtE: a <= b, ast.Gt: a > b, ast.GtE: a >= b,
                    ast.Eq: a == b, ast.NotEq: a != b}[type(op)]
        if _is_num(a) and _is_num(b):
            d = a - b
            tol = TOL * max(1.0, abs(a), abs(b))
            if isinstance(op, (ast.Eq, ast.NotEq)):
                if a == b and isinstance(a, int) and isinstance(b, int):
                    eq = True
                elif abs(d) <= tol:
                    return None
                else:
                    eq = False
                return eq if isinstance(op, ast.Eq) else not eq
            if abs(d) <= tol:
                return None
            return {ast.Lt: d < 0, ast.LtE: d < 0, ast.Gt: d > 0, ast.GtE: d > 0}[type(op)]
        if isinstance(op, ast.Eq):
            return a == b
        if isinstance(op, ast.NotEq):
            return a != b
        raise TypeError("only numbers are ordered")

    def _num(self, v):
        if isinstance(v, Empty):
            raise Unsure()                    # arithmetic on min / max over no members
        if isinstance(v, float) and not math.isfinite(v):
            raise NonFinite()
        return v

    def _bind(self, n, s):
        """(name, Member) for each present member a quantifier ranges over."""
        g = n.args[0].generators[0]
        name = g.target.id
        return [(name, Member(g.iter.id, m)) for m in self.members(g.iter.id, s)]

    def _field(self, m: Member, attr: str, s, extra):
        c = self.collections[m.collection]
        if attr in c["vars"]:
            return _item(m.fields[attr])
        return self._any(c["define"][attr], s, {**extra, "self": m})

    def _value(self, n, s, extra):
        if isinstance(n, ast.Constant):
            return n.value
        if isinstance(n, ast.Name):
            if n.id in extra:
                return extra[n.id]
            if n.id in self.defines:
                node = self.defines[n.id]
                if self._unreadable(self.mentions(node), s):
                    raise Undefined()
                return self._any(node, s, extra)
            if n.id in ("True", "False"):
                return n.id == "True"
            raise TypeError(f"unknown name {n.id}")
        if isinstance(n, ast.Attribute):
            if n.value.id == "P":
                return self.params[n.attr]
            if isinstance(extra.get(n.value.id), Member):
                return self._field(extra[n.value.id], n.attr, s, extra)
            return s[f"{n.value.id}.{n.attr}"]
        if isinstance(n, ast.UnaryOp):
            if isinstance(n.op, ast.USub):
                return self._num(-self._value(n.operand, s, extra))
            if isinstance(n.op, ast.UAdd):
                return self._value(n.operand, s, extra)
            return self._bool(n, s, extra)
        if isinstance(n, ast.BinOp):
            a = self._value(n.left, s, extra)
            if isinstance(n.op, ast.Pow):
                k = n.right.value if isinstance(n.right, ast.Constant) else -n.right.operand.value
                try:
                    if k < 0:
                        p = self._pow(a, -k)
                        if p == 0:
                            raise Undefined()
                        if abs(p) <= TOL * TOL:
                            raise Unsure()
                        return self._num(1.0 / p)
                    return self._pow(a, k)
                except (OverflowError, ZeroDivisionError):
                    raise Undefined() from None
            b = self._value(n.right, s, extra)
            try:
                if isinstance(n.op, ast.Add):
                    return self._num(a + b)
                if isinstance(n.op, ast.Sub):
                    return self._num(a - b)
                if isinstance(n.op, ast.Mult):
                    return self._num(a * b)
                if isinstance(n.op, ast.Div):
                    if b == 0:
                        raise Undefined()
                    q = a / b
                    if abs(b) <= TOL * max(1.0, abs(a)) * 1e-3 and math.isfinite(q):
                        raise Unsure()
                    return self._num(q)
            except (OverflowError, ZeroDivisionError):
                raise Undefined() from None
            raise TypeError(f"operator {type(n.op).__name__}")
        if isinstance(n, ast.Call):
            fn = n.func.id
            if fn in ("implies", "held_for", "within") or (_quantifier(n) and fn in ("all", "any")):
                return self._bool(n, s, extra)
            if _quantifier(n):
                bound = self._bind(n, s)
                if fn == "count":
                    vals = [self._bool(n.args[0].elt, s, {**extra, k: m}) for k, m in bound]
                    if None in vals:
                        raise Unsure()
                    return sum(vals)
                vals = [self._any(n.args[0].elt, s, {**extra, k: m}) for k, m in bound]
                if fn == "sum":
                    total = 0
                    for v in vals:
                        total = self._num(total + v)
                    return total
                if not vals:
                    return Empty(math.inf if fn == "min" else -math.inf)
                return min(vals) if fn == "min" else max(vals)
            if fn == "rate":              # undefined at a first tick (docs/time.md)
                raise Undefined()
            args = [self._value(a, s, extra) for a in n.args]
            if fn == "abs":
                return abs(args[0])
            if fn == "sqrt":
                x = args[0]
                if x < 0:
                    if x >= -TOL:
                        raise Unsure()
                    raise Undefined()
                return math.sqrt(x)
            if fn == "min":
                return min(args)
            if fn == "max":
                return max(args)
            raise TypeError(f"function {fn}")
        if isinstance(n, ast.IfExp):
            c = self._bool(n.test, s, extra)
            if c is None:
                a, b = self._any(n.body, s, extra), self._any(n.orelse, s, extra)
                if a == b:
                    return a
                raise Unsure()
            return self._any(n.body if c else n.orelse, s, extra)
        return self._bool(n, s, extra)

    def _any(self, n, s, extra):
        v = self._value(n, s, extra)
        return self._num(v) if _is_num(v) else v

    def _pow(self, a, k):
        if k == 0:
            return 1
        r = a
        for _ in range(k - 1):
            r = self._num(r * a)
        return r
