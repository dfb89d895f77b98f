"""z3 backend: exact real arithmetic, faithful enums (EnumSort) and bools.

`sqrt(x)` becomes an auxiliary y with the axiom x >= 0 -> (y >= 0 and y*y == x); a
constraint holds only where its expression is defined (ir.rewrite.defined), which is
exactly where the runtime evaluator computes it without an exception."""
from __future__ import annotations

from fractions import Fraction

import z3

from ..ir import Node, Walker, defined, defined_lazy, margin, nnf

_SORTS: dict[tuple, tuple] = {}


def exact(value) -> Fraction:
    """The exact rational value of a float64 / int (what the runtime evaluator computes on)."""
    return Fraction(value)


def _real(value) -> z3.ArithRef:
    f = exact(value)
    return z3.RealVal(f"{f.numerator}/{f.denominator}")


def enum_sort(name: str, values: tuple[str, ...]):
    key = (name, values)
    if key not in _SORTS:
        sort, consts = z3.EnumSort("E_" + name.replace(".", "_") + f"_{len(_SORTS)}",
                                   [f"{name}:{v}" for v in values])
        _SORTS[key] = (sort, dict(zip(values, consts)))
    return _SORTS[key]


_U = z3.RealVal("1/9007199254740992")          # unit roundoff of binary64
_ETA = z3.RealVal(f"1/{2 ** 1074}")              # smallest subnormal


class Z3Encoder(Walker):
    """IR -> z3 terms for one spec. Keep one encoder per spec and reuse it (terms are cached).

    `float_model=True`: the terms describe the float64 runtime instead of exact reals, as in
    `SmtLibWriter(float_model=True)` — each rounding operation is an auxiliary within one
    unit roundoff (plus the smallest subnormal) of the exact result on float operands,
    with its sign, shared by identical operations (float64 is deterministic)."""
    name = "z3"

    def __init__(self, spec, prefix: str = "", *, float_model: bool = False):
        super().__init__()
        self.spec, self.prefix = spec, prefix
        self.float_model = float_model
        self._rounded: dict[tuple[int, int], z3.ArithRef] = {}
        self.vars: dict[str, z3.ExprRef] = {}
        self.axioms: list[z3.BoolRef] = []
        self._aux = 0
        for name, var in spec.variables.items():
            self.vars[name] = self._declare(prefix + name, var.type)
        btype = ("behaviour", tuple(spec.behaviours))
        self.behaviour_sort, self.behaviour_consts = enum_sort(spec.id + ".behaviour", btype[1])
        self.extras = {"decision": z3.Const(prefix + "decision", self.behaviour_sort),
                       "candidate": z3.Const(prefix + "candidate", self.behaviour_sort)}
        self._holds: dict[str, z3.BoolRef] = {}

    def _declare(self, name: str, t):
        if t.kind == "real":
            return z3.Real(name)
        if t.kind == "int":
            return z3.Int(name)
        if t.kind == "bool":
            return z3.Bool(name)
        sort, _ = enum_sort(t.name, t.values)
        return z3.Const(name, sort)

    # values ----------------------------------------------------------------
    def value(self, name: str, v) -> z3.ExprRef:
        """A state value as a z3 constant of the variable's sort."""
        t = self.spec.variables[name].type
        if t.kind == "real":
            return _real(v)
        if t.kind == "int":
            return z3.IntVal(int(v))
        if t.kind == "bool":
            return z3.BoolVal(bool(v))
        return enum_sort(t.name, t.values)[1][v]

    def pin(self, state: dict, names=None) -> list[z3.BoolRef]:
        """Equalities fixing the given variables (default: all in state) to their values."""
        names = state.keys() if names is None else names
        return [self.vars[n] == self.value(n, state[n]) for n in names]

    def domain(self, names=None) -> list[z3.BoolRef]:
        """Range constraints of the variables (enum/bool domains are their sorts)."""
        out = []
        for name in (self.spec.variables if names is None else names):
            var = self.spec.variables[name]
            if var.range is not None:
                x = self.vars[name]
                lo, hi = var.range
                if var.type.kind == "int":
                    out += [x >= int(lo), x <= int(hi)]
                else:
                    out += [x >= _real(lo), x <= _real(hi)]
        return out

    def read(self, model: z3.ModelRef, name: str):
        """A variable's value in a model: Fraction (real), int, bool or the enum string."""
        t = self.spec.variables[name].type
        v = model.eval(self.vars[name], model_completion=True)
        if t.kind == "bool":
            return z3.is_true(v)
        if t.kind == "enum":
            s = str(v)
            return s.split(":", 1)[1]
        if t.kind == "int":
            return v.as_long()
        if z3.is_rational_value(v):
            return Fraction(v.numerator_as_long(), v.denominator_as_long())
        return Fraction(v.approx(20).as_fraction())      # algebraic number (from sqrt)

    # constraints -----------------------------------------------------------
    def holds(self, cid: str) -> z3.BoolRef:
        """The z3 formula for 'constraint cid holds' (defined and true)."""
        if cid not in self._holds:
            node = self.spec.constraints[cid].holds
            self._holds[cid] = self.formula(node)
        return self._holds[cid]

    def formula(self, node: Node, *, lazy: bool = False) -> z3.BoolRef:
        """Encode a condition with the definedness guard the runtime enforces (strict for
        constraints; `lazy` = short-circuit, as the runtime evaluates a property's claim)."""
        d = defined_lazy(node) if lazy else defined(margin(node))
        body = self.walk(nnf(node))
        return body if d.op == "const" and d.value is True else z3.And(self.walk(d), body)

    def margin(self, node: Node) -> z3.ArithRef:
        return self.walk(margin(node))

    def permitted(self, behaviour: str) -> z3.BoolRef:
        return z3.And(*[self.holds(c) for c in self.spec.behaviours[behaviour].requires]) \
            if self.spec.behaviours[behaviour].requires else z3.BoolVal(True)

    def decision_of(self, candidate: str) -> z3.ExprRef:
        """The controller's decision for a fixed candidate: the first permitted behaviour
        along its chain, else the terminal behaviour (the controller's fail-safe)."""
        term = self.behaviour_consts[self.spec.terminal]
        for b in reversed(self.spec.chain(candidate)):
            term = z3.If(self.permitted(b), self.behaviour_consts[b], term)
        return term

    def decision(self, candidate: z3.ExprRef | None = None) -> z3.ExprRef:
        """The decision as a function of the candidate term (default: the `candidate` const)."""
        cand = self.extras["candidate"] if candidate is None else candidate
        names = list(self.spec.behaviours)
        term = self.decision_of(names[-1])
        for b in reversed(names[:-1]):
            term = z3.If(cand == self.behaviour_consts[b], self.decision_of(b), term)
        return term

    # walker handlers -------------------------------------------------------
    def walk_const(self, n):
        k = n.type.kind
        if k == "bool":
            return z3.BoolVal(n.value)
        if k == "enum":
            if n.type.name == "behaviour":
                return self.behaviour_consts[n.value]
            return enum_sort(n.type.name, n.type.values)[1][n.value]
        if k == "int":
            return z3.IntVal(n.value)
        return _real(n.value)

    def walk_var(self, n):
        if n.value in self.extras:
            return self.extras[n.value]
        return self.vars[n.value]

    def walk_param(self, n):
        p = self.spec.parameters[n.value]
        if p.type.kind == "bool":
            return z3.BoolVal(p.value)
        if p.type.kind == "int":
            return z3.IntVal(p.value)
        return _real(p.value)

    def rounded(self, n, exact, ulps: int = 1):
        """The float64 result of an operation with this exact value (float model only)."""
        if not self.float_model or n.type.kind == "int":
            return exact
        if z3.is_int(exact):
            exact = z3.ToReal(exact)
        key = (exact.get_id(), ulps)
        if key not in self._rounded:
            self._aux += 1
            f = z3.Real(f"{self.prefix}fl!{self._aux}")
            bound = ulps * _U * z3.If(exact >= 0, exact, -exact) + _ETA
            self.axioms.append(z3.And(f - exact <= bound, exact - f <= bound,
                                      z3.Implies(exact >= 0, f >= 0), z3.Implies(exact <= 0, f <= 0)))
            self._rounded[key] = f
        return self._rounded[key]

    walk_add = lambda self, n, a, b: self.rounded(n, a + b)
    walk_sub = lambda self, n, a, b: self.rounded(n, a - b)
    walk_mul = lambda self, n, a, b: self.rounded(n, a * b)
    walk_neg = lambda self, n, a: -a
    walk_lt = lambda self, n, a, b: a < b
    walk_le = lambda self, n, a, b: a <= b
    walk_gt = lambda self, n, a, b: a > b
    walk_ge = lambda self, n, a, b: a >= b
    walk_eq = lambda self, n, a, b: a == b
    walk_ne = lambda self, n, a, b: a != b
    walk_not = lambda self, n, a: z3.Not(a)
    walk_implies = lambda self, n, a, b: z3.Implies(a, b)
    walk_ite = lambda self, n, c, a, b: z3.If(c, a, b)
    walk_and = lambda self, n, *a: z3.And(*a)
    walk_or = lambda self, n, *a: z3.Or(*a)

    def walk_div(self, n, a, b):
        if z3.is_int(a):
            a = z3.ToReal(a)
        return self.rounded(n, a / b)

    def walk_pow(self, n, a):
        k = n.value
        if k == 0:
            return z3.IntVal(1) if z3.is_int(a) else z3.RealVal(1)
        out = a
        for _ in range(k - 1):                 # the runtime multiplies for k <= 3
            out = self.rounded(n, out * a) if k <= 3 else out * a
        return out if k <= 3 else self.rounded(n, out, ulps=2)   # libm pow: < 1 ulp

    def walk_abs(self, n, a):
        return z3.If(a >= 0, a, -a)

    def walk_sqrt(self, n, a):
        self._aux += 1
        y = z3.Real(f"{self.prefix}sqrt!{self._aux}")
        x = z3.ToReal(a) if z3.is_int(a) else a
        self.axioms.append(z3.Implies(x >= 0, z3.And(y >= 0, y * y == x)))
        return self.rounded(n, y)              # math.sqrt is correctly rounded

    def walk_min(self, n, *a):
        out = a[0]
        for b in a[1:]:
            out = z3.If(out <= b, out, b)
        return out

    def walk_max(self, n, *a):
        out = a[0]
        for b in a[1:]:
            out = z3.If(out >= b, out, b)
        return out

    def walk_strict(self, n, a):
        return z3.If(a != 0, a, _real(-5e-324))


def evaluate_holds(spec, encoder: Z3Encoder, state: dict, cid: str) -> bool:
    """Does cid hold in state, decided by z3 on the exact values (used to cross-check)."""
    f = encoder.holds(cid)
    s = z3.Solver()
    s.add(*encoder.axioms)
    s.add(*encoder.pin(state, encoder.spec.constraints[cid].variables))
    s.add(z3.Not(f))
    r = s.check()
    if r == z3.unknown:
        raise RuntimeError("z3 returned unknown")
    return r == z3.unsat
