"""Unit inference over the IR: find sums and comparisons of quantities in different units,
and give each constraint's margin its unit.

Units multiply through `*`, `/` and `**` (and halve through `sqrt`); a bare numeric
literal takes whatever unit its context needs (it is a scale factor in `*` and `/`).
`1`, `""` and `%` are dimensionless. A variable or parameter without a declared unit is
unknown, and never reported."""
from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
import re

from .ir import Node, Walker, iter_nodes

_TOKEN = re.compile(r"\s*([*/])?\s*([A-Za-z_%°][A-Za-z0-9_%°]*|1)\s*(?:(?:\^|\*\*)\s*(-?\d+))?\s*")


@dataclass(frozen=True)
class Unit:
    """A product of base units with rational exponents; the empty product is dimensionless."""
    powers: tuple[tuple[str, Fraction], ...] = ()

    @staticmethod
    def of(items: dict) -> "Unit":
        return Unit(tuple(sorted((k, Fraction(v)) for k, v in items.items() if v != 0)))

    def __mul__(self, other: "Unit") -> "Unit":
        d = dict(self.powers)
        for k, v in other.powers:
            d[k] = d.get(k, 0) + v
        return Unit.of(d)

    def __pow__(self, k) -> "Unit":
        return Unit.of({b: v * Fraction(k) for b, v in self.powers})

    def __truediv__(self, other: "Unit") -> "Unit":
        return self * other ** -1

    def __str__(self) -> str:
        if not self.powers:
            return "dimensionless"
        num = [b if v == 1 else f"{b}^{v}" for b, v in self.powers if v > 0]
        den = [b if v == -1 else f"{b}^{-v}" for b, v in self.powers if v < 0]
        text = "*".join(num) or "1"
        return text + ("/" + "/".join(den) if den else "")


DIMENSIONLESS = Unit()
LITERAL = "literal"          # a bare number: adopts the unit its context needs


def parse_unit(text: str | None) -> Unit | None:
    """'m', 'm/s', 'm/s^2', 'kg*m/s**2', '1', '%' -> Unit; None (undeclared) stays None."""
    if text is None:
        return None
    text = text.strip()
    if text in ("", "1", "-", "%"):
        return DIMENSIONLESS
    pos, out, first = 0, {}, True
    while pos < len(text):
        m = _TOKEN.match(text, pos)
        if not m or m.end() == pos:
            return Unit.of({text: 1})             # an opaque unit name: equal only to itself
        op, base, exp = m.groups()
        if first and op == "*":
            return Unit.of({text: 1})
        k = Fraction(int(exp) if exp else 1) * (-1 if op == "/" else 1)
        if base != "1":
            out[base] = out.get(base, 0) + k
        pos, first = m.end(), False
    return Unit.of(out)


@dataclass
class Mismatch:
    node: Node
    message: str


def _show(u) -> str:
    return "a bare number" if u is LITERAL else str(u)


class UnitWalker(Walker):
    """Infers each numeric node's unit (Unit, LITERAL or None = unknown), recording mismatches."""
    name = "units"

    def __init__(self, spec):
        super().__init__()
        self.spec = spec
        self.names = {node: name for name, node in spec.defines.items()}
        self.mismatches: list[Mismatch] = []

    def _same(self, n: Node, a, b, verb: str):
        """Unify two operands that must share a unit; report and return unknown if they differ."""
        if a is None or b is None:
            return a if b is None else b if a is None else None
        if a is LITERAL:
            return b
        if b is LITERAL or a == b:
            return a
        x, y = n.args[-2], n.args[-1]
        left, right = f"{_text(x)} [{_show(a)}]", f"{_text(y)} [{_show(b)}]"
        what = {"adds": f"adds {right} to {left}", "subtracts": f"subtracts {right} from {left}",
                "compares": f"compares {left} with {right}"}.get(verb, f"{verb} {left} and {right}")
        self.mismatches.append(Mismatch(n, f"`{self.names.get(n) or _text(x)}` {what}: different units"))
        return None

    def walk_const(self, n):
        return LITERAL if n.type.numeric else None

    def walk_var(self, n):
        v = self.spec.variables.get(n.value)
        return parse_unit(v.unit) if v is not None and v.type.numeric else None

    def walk_field(self, n):
        c = getattr(self.spec, "collections", {}).get(n.value[1])
        v = c.fields.get(n.value[2]) if c is not None else None
        return parse_unit(v.unit) if v is not None and v.type.numeric else None

    def walk_count(self, n, a):
        return LITERAL

    def walk_sum(self, n, a):
        return a

    walk_qmin = walk_qmax = walk_sum

    def walk_all(self, n, a):
        return None

    walk_any = walk_all

    def walk_param(self, n):
        p = self.spec.parameters[n.value]
        return parse_unit(p.unit) if p.type.numeric else None

    def walk_add(self, n, a, b):
        return self._same(n, a, b, "adds")

    def walk_sub(self, n, a, b):
        return self._same(n, a, b, "subtracts")

    def _nary(self, n, args, verb):
        out = args[0]
        for i, b in enumerate(args[1:], 1):
            sub = Node(n.op, (n.args[i - 1], n.args[i]), None, n.type)
            out = self._same(sub, out, b, verb)
        return out

    def walk_min(self, n, *a):
        return self._nary(n, a, "takes the minimum of")

    def walk_max(self, n, *a):
        return self._nary(n, a, "takes the maximum of")

    def walk_mul(self, n, a, b):
        if a is None or b is None:
            return None
        if a is LITERAL and b is LITERAL:
            return LITERAL
        return (DIMENSIONLESS if a is LITERAL else a) * (DIMENSIONLESS if b is LITERAL else b)

    def walk_div(self, n, a, b):
        if a is None or b is None:
            return None
        if a is LITERAL and b is LITERAL:
            return LITERAL
        return (DIMENSIONLESS if a is LITERAL else a) / (DIMENSIONLESS if b is LITERAL else b)

    def walk_pow(self, n, a):
        return a if a is None or a is LITERAL else a ** n.value

    def walk_sqrt(self, n, a):
        return a if a is None or a is LITERAL else a ** Fraction(1, 2)

    def walk_neg(self, n, a):
        return a

    walk_abs = walk_to_real = walk_neg          # an int read as a real keeps its unit

    def walk_ite(self, n, c, a, b):
        if not n.type.numeric:
            return None
        sub = Node("ite", (n.args[1], n.args[2]), None, n.type)
        return self._same(sub, a, b, "chooses between")

    def _cmp(self, n, a, b):
        if n.args[0].type.numeric:
            self._same(n, a, b, "compares")
        return None

    walk_lt = walk_le = walk_gt = walk_ge = walk_eq = walk_ne = _cmp

    def walk_and(self, n, *a):
        return None

    walk_or = walk_and

    def walk_not(self, n, a):
        return None

    def walk_implies(self, n, a, b):
        return None

    def walk_guard(self, n, c, a):
        return a

    def walk_rate(self, n, a):
        return a if a is None else (DIMENSIONLESS if a is LITERAL else a) / parse_unit("s")

    walk_held_for = walk_within = walk_earlier = walk_implies


def _text(n: Node) -> str:
    return str(n)


def unit_mismatches(spec) -> list[tuple[str, str]]:
    """(subject, message) for every unit mismatch, each reported once where it first occurs:
    definitions, then constraints, properties and assumptions."""
    w = UnitWalker(spec)
    out: list[tuple[str, str]] = []
    roots = [(name, node) for name, node in spec.defines.items()]
    roots += [(cid, c.holds) for cid, c in spec.constraints.items()]
    roots += [(p.id, p.claim) for p in spec.properties]
    roots += [(a.id, a.holds) for a in spec.assumptions]
    for subject, node in roots:
        before = len(w.mismatches)
        w.walk(node)
        out += [(subject, m.message) for m in w.mismatches[before:]]
    return out


_ATOM = "atom"               # an enum or bool condition: its margin is +-1, without a unit


def margin_units(spec) -> dict[str, str | None]:
    """The unit of each constraint's margin: the unit of the quantities its comparisons
    compare (an `and`/`or` only if all its parts agree); None where it is unknown, mixed,
    or the condition is about enums or bools. Written as the condition's variables and
    parameters declare it when all of those that have this unit spell it the same way
    ("m/s", "%"), else in canonical form ("m^2", "1")."""
    w = UnitWalker(spec)
    return {cid: _display(spec, c.holds, _condition_unit(c.holds, w))
            for cid, c in spec.constraints.items()}


def _condition_unit(root: Node, w: UnitWalker):
    """The margin unit of a condition, over its and/or/not structure (iterative, memoised:
    a definition used twice is one subterm)."""
    memo: dict[Node, object] = {}
    stack = [(root, False)]
    while stack:
        n, ready = stack.pop()
        if n in memo:
            continue
        if n.op in ("and", "or", "implies", "not", "all", "any"):
            if not ready:
                stack.append((n, True))
                stack.extend((a, False) for a in n.args if a not in memo)
                continue
            units = {memo[a] for a in n.args}
            memo[n] = units.pop() if len(units) == 1 else None
        else:
            memo[n] = _atom_unit(n, w)
    return memo[root]


def _atom_unit(n: Node, w: UnitWalker):
    if n.op in ("lt", "le", "gt", "ge", "eq", "ne") and n.args[0].type.numeric:
        a, b = w.walk(n.args[0]), w.walk(n.args[1])
        if a is None or b is None:
            u = a if b is None else b
        elif a is LITERAL or b is LITERAL or a == b:
            u = b if a is LITERAL else a
        else:
            u = None                                  # a unit mismatch: check reports it
        return None if u is LITERAL else u
    return _ATOM


def _field_var(spec, n: Node):
    c = getattr(spec, "collections", {}).get(n.value[1])
    return c.fields.get(n.value[2]) if c is not None else None


def _display(spec, node: Node, unit) -> str | None:
    if unit is None or unit is _ATOM:
        return None
    texts = []
    for n in iter_nodes(node):
        x = (spec.variables.get(n.value) if n.op == "var" else
             spec.parameters.get(n.value) if n.op == "param" else
             _field_var(spec, n) if n.op == "field" else None)
        if x is not None and x.unit is not None and parse_unit(x.unit) == unit:
            texts.append(x.unit.strip())
    if len(set(texts)) == 1:
        return texts[0]
    return "1" if unit == DIMENSIONLESS else str(unit)
