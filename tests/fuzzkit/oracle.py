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
  behaviour along the candidate's fallback chain, else the terminal one.

Comparisons within 1e-9 (relative) of their boundary are *unsure* (float rounding may differ
in the order of operations), so a verdict is True, False or None (unsure). `unsafe(...)`
is the campaign's test: the controller chose a non-terminal behaviour that the oracle
proves is not permitted."""
from __future__ import annotations

import ast
import math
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
        self.behaviours = data["behaviours"]
        self.terminal = next(b for b, x in self.behaviours.items() if x.get("terminal"))
        self.nominal = data["policy"]["nominal"]
        self._mentions = {}

    # readings -------------------------------------------------------------------
    def bad(self, name: str, value) -> bool:
        spec = self.vars[name]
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

    def mentions(self, node) -> set[str]:
        """State variables an expression mentions, through definitions too."""
        key = id(node)
        if key not in self._mentions:
            out = set()
            for n in ast.walk(node):
                if isinstance(n, ast.Attribute) and isinstance(n.value, ast.Name) and n.value.id != "P":
                    out.add(f"{n.value.id}.{n.attr}")
                elif isinstance(n, ast.Name) and n.id in self.defines:
                    out |= self.mentions(self.defines[n.id])
            self._mentions[key] = out
        return self._mentions[key]

    # evaluation ---------------------------------------------------------------------
    def holds(self, cid: str, state: dict) -> bool | None:
        """Whether constraint cid holds in state: True, False, or None (unsure)."""
        node = self.constraints[cid]
        if any(self.bad(v, state.get(v)) for v in self.mentions(node)):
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
        if any(self.bad(v, state.get(v)) for v in self.mentions(node)):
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
        if isinstance(v, float) and not math.isfinite(v):
            raise NonFinite()
        return v

    def _value(self, n, s, extra):
        if isinstance(n, ast.Constant):
            return n.value
        if isinstance(n, ast.Name):
            if n.id in extra:
                return extra[n.id]
            if n.id in self.defines:
                node = self.defines[n.id]
                if any(self.bad(v, s.get(v)) for v in self.mentions(node)):
                    raise Undefined()
                return self._any(node, s, extra)
            if n.id in ("True", "False"):
                return n.id == "True"
            raise TypeError(f"unknown name {n.id}")
        if isinstance(n, ast.Attribute):
            if n.value.id == "P":
                return self.params[n.attr]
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
            if fn in ("implies", "held_for", "within"):
                return self._bool(n, s, extra)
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
