"""z3 backend: lowered IR -> z3 terms (exact rationals, EnumSort enums, bools), and back.

Pure translation: every operator is one table entry; definedness, the decision function,
the float model and sqrt auxiliaries are IR passes (ir/passes) that run before. `decode`
reads a model back into the values of state variables."""
from __future__ import annotations

from fractions import Fraction

import z3

from ..ir import Node, Walker
from ..ir.passes.intervals import MAXF

_SORTS: dict[tuple, tuple] = {}


def enum_sort(name: str, values: tuple[str, ...]):
    """One z3 EnumSort per (declaring name, values); constructors are named by index, so
    any value text (and any variable name) is safe."""
    key = (name, tuple(values))
    if key not in _SORTS:
        k = len(_SORTS)
        sort, consts = z3.EnumSort(f"E{k}", [f"E{k}!{i}" for i in range(len(values))])
        _SORTS[key] = (sort, dict(zip(values, consts)), {str(c): v for v, c in zip(values, consts)})
    return _SORTS[key]


def real(value) -> z3.ArithRef:
    """The exact rational value of a float64 / int / Fraction."""
    f = Fraction(value)
    return z3.RealVal(f"{f.numerator}/{f.denominator}")


_MAXF = real(MAXF)
_TINY = real(-5e-324)


def _min(*a):
    out = a[0]
    for b in a[1:]:
        out = z3.If(out <= b, out, b)
    return out


def _max(*a):
    out = a[0]
    for b in a[1:]:
        out = z3.If(out >= b, out, b)
    return out


class Z3Translator(Walker):
    """IR -> z3 terms for one spec; keep one per (spec, mode) and reuse it (terms are
    memoised on the hash-consed nodes, so the memo holds each subexpression once)."""
    name = "z3"
    TABLE = {
        "add": lambda a, b: a + b, "sub": lambda a, b: a - b, "mul": lambda a, b: a * b,
        "div": lambda a, b: a / b, "neg": lambda a: -a, "to_real": z3.ToReal,
        "abs": lambda a: z3.If(a >= 0, a, -a), "min": _min, "max": _max,
        "strict": lambda a: z3.If(a != 0, a, _TINY),
        "finite": lambda a: z3.And(a >= -_MAXF, a <= _MAXF),
        "lt": lambda a, b: a < b, "le": lambda a, b: a <= b, "gt": lambda a, b: a > b,
        "ge": lambda a, b: a >= b, "eq": lambda a, b: a == b, "ne": lambda a, b: a != b,
        "not": z3.Not, "implies": z3.Implies, "ite": z3.If,
        "and": lambda *a: z3.And(*a), "or": lambda *a: z3.Or(*a),
        "guard": lambda c, a: a,
    }

    def __init__(self, spec):
        super().__init__()
        self.spec = spec
        self.vars: dict[str, z3.ExprRef] = {}

    def sort(self, t):
        if t.kind == "real":
            return z3.RealSort()
        if t.kind == "int":
            return z3.IntSort()
        if t.kind == "bool":
            return z3.BoolSort()
        return enum_sort(t.name, t.values)[0]

    def walk_const(self, n):
        k = n.type.kind
        if k == "bool":
            return z3.BoolVal(n.value)
        if k == "enum":
            return enum_sort(n.type.name, n.type.values)[1][n.value]
        if k == "int":
            return z3.IntVal(n.value)
        return real(n.value)

    def walk_var(self, n):
        if n.value not in self.vars:
            self.vars[n.value] = z3.Const(n.value, self.sort(n.type))
        return self.vars[n.value]

    def walk_aux(self, n):
        return z3.Const(n.value, self.sort(n.type))

    def term(self, node: Node):
        return self.walk(node)

    # values and models ---------------------------------------------------------
    def value(self, name: str, v) -> z3.ExprRef:
        """A state value as a z3 constant of the variable's sort."""
        t = self.spec.variables[name].type
        if t.kind == "real":
            return real(v)
        if t.kind == "int":
            return z3.IntVal(int(v))
        if t.kind == "bool":
            return z3.BoolVal(bool(v))
        return enum_sort(t.name, t.values)[1][v]

    def variable(self, name: str) -> z3.ExprRef:
        v = self.spec.variables[name]
        return self.walk(Node("var", (), name, v.type))

    def pin(self, state: dict, names) -> list[z3.BoolRef]:
        """Equalities fixing the given variables to their values in state."""
        return [self.variable(n) == self.value(n, state[n]) for n in names]

    def read(self, model: z3.ModelRef, term, t):
        """A term's value in a model: Fraction (real), int, bool or the enum value."""
        v = model.eval(term, model_completion=True)
        if t.kind == "bool":
            return z3.is_true(v)
        if t.kind == "enum":
            return enum_sort(t.name, t.values)[2][str(v)]
        if t.kind == "int":
            return v.as_long()
        if z3.is_rational_value(v):
            return Fraction(v.numerator_as_long(), v.denominator_as_long())
        return Fraction(v.approx(20).as_fraction())      # an algebraic number (from sqrt)

    def decode(self, model: z3.ModelRef, names) -> dict:
        """{variable: value} for the named state variables in a model."""
        return {n: self.read(model, self.variable(n), self.spec.variables[n].type) for n in names}
