"""SMT-LIB2 text backend: the same encoding as the z3 backend, as solver-neutral text.

Reals are exact rationals; enums are datatypes with one constructor per value; sqrt is an
auxiliary constant with the same guarded axiom as in z3."""
from __future__ import annotations

from fractions import Fraction

from ..ir import Node, Walker, defined, defined_lazy, margin, nnf


def sym(name: str) -> str:
    return f"|{name}|"


def rational(value) -> str:
    f = Fraction(value)
    num = f"(- {abs(f.numerator)}.0)" if f.numerator < 0 else f"{f.numerator}.0"
    return num if f.denominator == 1 else f"(/ {num} {f.denominator}.0)"


def integer(value: int) -> str:
    return f"(- {abs(value)})" if value < 0 else str(value)


# unit roundoff of binary64 round-to-nearest, and the smallest subnormal (absolute error
# of a result that underflows)
UNIT_ROUNDOFF = "(/ 1.0 9007199254740992.0)"
SUBNORMAL = "(/ 1.0 " + str(2 ** 1074) + ".0)"


class SmtLibWriter(Walker):
    """IR -> SMT-LIB2 terms; collects the declarations and axioms the terms need.

    With `float_model=True` the terms describe what the float64 runtime computes rather
    than exact reals: every rounding operation (+ - * / sqrt, and each multiplication of a
    power) on real values becomes an auxiliary `f` with |f - r| <= u*|r| + eta, where r is
    the exact result on the operands' own float values (the standard model of IEEE
    round-to-nearest), and f has the sign of r. Comparisons, min/max, abs and negation are exact in float64. A proof
    under this model holds for the controller the robot runs, rounding included."""
    name = "smtlib"

    def __init__(self, spec, *, float_model: bool = False):
        super().__init__()
        self.spec = spec
        self.float_model = float_model
        self._rounded: dict[tuple[str, int], str] = {}
        self.aux: list[str] = []
        self.axioms: list[str] = []
        self.sorts: dict[str, tuple[str, tuple[str, ...]]] = {}
        for var in spec.variables.values():
            if var.type.kind == "enum":
                self._sort(var.type)

    def _sort(self, t) -> str:
        name = "E_" + t.name.replace(".", "_")
        self.sorts.setdefault(name, (t.name, t.values))
        return name

    def sort_of(self, t) -> str:
        return {"real": "Real", "int": "Int", "bool": "Bool"}.get(t.kind) or self._sort(t)

    def ctor(self, t, value: str) -> str:
        return sym(f"{t.name}:{value}")

    def declarations(self, extras: dict[str, object] | None = None) -> list[str]:
        out = []
        for sname, (tname, values) in self.sorts.items():
            ctors = " ".join(f"({sym(f'{tname}:{v}')})" for v in values)
            out.append(f"(declare-datatypes (({sname} 0)) (({ctors})))")
        for var in self.spec.variables.values():
            out.append(f"(declare-const {sym(var.name)} {self.sort_of(var.type)})")
        for name, t in (extras or {}).items():
            out.append(f"(declare-const {sym(name)} {self.sort_of(t)})")
        out += [f"(declare-const {a} Real)" for a in self.aux]
        return out

    def domain(self) -> list[str]:
        out = []
        for var in self.spec.variables.values():
            if var.range is not None:
                lo, hi = var.range
                f = integer if var.type.kind == "int" else rational
                lo_s, hi_s = (f(int(lo)), f(int(hi))) if var.type.kind == "int" else (f(lo), f(hi))
                out.append(f"(and (<= {lo_s} {sym(var.name)}) (<= {sym(var.name)} {hi_s}))")
        return out

    def formula(self, node: Node, *, lazy: bool = False) -> str:
        """A condition with the same definedness guard as the z3 backend."""
        d = defined_lazy(node) if lazy else defined(margin(node))
        body = self.walk(nnf(node))
        return body if d.op == "const" and d.value is True else f"(and {self.walk(d)} {body})"

    def holds(self, cid: str) -> str:
        return self.formula(self.spec.constraints[cid].holds)

    # the decision function (mirrors Z3Encoder.permitted / decision_of / decision) -----
    @property
    def behaviour_type(self):
        """The enum type of behaviour names, as the loader gives `decision` and `candidate`."""
        from ..ir import enum
        return enum("behaviour", list(self.spec.behaviours))

    def extras(self) -> dict:
        """Declarations for the `decision` and `candidate` constants of properties."""
        t = self.behaviour_type
        self._sort(t)
        return {"decision": t, "candidate": t}

    def behaviour(self, b: str) -> str:
        t = self.behaviour_type
        self._sort(t)
        return self.ctor(t, b)

    def permitted(self, b: str) -> str:
        req = self.spec.behaviours[b].requires
        if not req:
            return "true"
        parts = [self.holds(c) for c in req]
        return parts[0] if len(parts) == 1 else f"(and {' '.join(parts)})"

    def decision_of(self, candidate: str) -> str:
        """First permitted behaviour along the candidate's chain, else the terminal."""
        term = self.behaviour(self.spec.terminal)
        for b in reversed(self.spec.chain(candidate)):
            term = f"(ite {self.permitted(b)} {self.behaviour(b)} {term})"
        return term

    def decision(self, candidate: str | None = None) -> str:
        """The decision as a function of a candidate term (default: the `candidate` const)."""
        cand = sym("candidate") if candidate is None else candidate
        names = list(self.spec.behaviours)
        term = self.decision_of(names[-1])
        for b in reversed(names[:-1]):
            term = f"(ite (= {cand} {self.behaviour(b)}) {self.decision_of(b)} {term})"
        return term

    # handlers ----------------------------------------------------------------
    def walk_const(self, n):
        k = n.type.kind
        if k == "bool":
            return "true" if n.value else "false"
        if k == "enum":
            self._sort(n.type)
            return self.ctor(n.type, n.value)
        if k == "int":
            return integer(n.value)
        return rational(n.value)

    def walk_var(self, n):
        return sym(n.value)

    def walk_param(self, n):
        p = self.spec.parameters[n.value]
        if p.type.kind == "bool":
            return "true" if p.value else "false"
        return integer(p.value) if p.type.kind == "int" else rational(p.value)

    def _real(self, node: Node, text: str) -> str:
        return f"(to_real {text})" if node.type.kind == "int" else text

    def _arith(self, n, op, args):
        if n.type.kind == "real":
            args = [self._real(a, t) for a, t in zip(n.args, args)]
        return f"({op} {' '.join(args)})"

    def rounded(self, n, exact: str, ulps: int = 1) -> str:
        """In the float model, the float64 result of an operation whose exact value is
        `exact` (on float operands); otherwise `exact` itself. Int arithmetic is exact."""
        if not self.float_model or n.type.kind == "int":
            return exact
        key = (exact, ulps)
        if key in self._rounded:      # float64 is deterministic: the same operation on the
            return self._rounded[key] # same float operands gives the same result
        f = sym(f"fl!{len(self.aux) + 1}")
        self._rounded[key] = f
        self.aux.append(f)
        r, bound = exact, f"(+ (* {ulps}.0 {UNIT_ROUNDOFF} (ite (>= {exact} 0.0) {exact} (- {exact}))) {SUBNORMAL})"
        # rounding is within the bound, and keeps the sign (round-to-nearest maps 0 to 0
        # and is monotone, so a non-negative exact result never rounds below zero)
        self.axioms.append(f"(and (<= (- {f} {r}) {bound}) (<= (- {r} {f}) {bound}) "
                           f"(=> (>= {r} 0.0) (>= {f} 0.0)) (=> (<= {r} 0.0) (<= {f} 0.0)))")
        return f

    walk_add = lambda self, n, a, b: self.rounded(n, self._arith(n, "+", [a, b]))
    walk_sub = lambda self, n, a, b: self.rounded(n, self._arith(n, "-", [a, b]))
    walk_mul = lambda self, n, a, b: self.rounded(n, self._arith(n, "*", [a, b]))
    walk_neg = lambda self, n, a: f"(- {a})"

    def walk_div(self, n, a, b):
        return self.rounded(n, f"(/ {self._real(n.args[0], a)} {self._real(n.args[1], b)})")

    def _cmp(self, n, a, b, op):
        x, y = n.args
        if x.type.numeric and (x.type.kind != y.type.kind):
            a, b = self._real(x, a), self._real(y, b)
        return f"({op} {a} {b})"

    walk_lt = lambda self, n, a, b: self._cmp(n, a, b, "<")
    walk_le = lambda self, n, a, b: self._cmp(n, a, b, "<=")
    walk_gt = lambda self, n, a, b: self._cmp(n, a, b, ">")
    walk_ge = lambda self, n, a, b: self._cmp(n, a, b, ">=")
    walk_eq = lambda self, n, a, b: self._cmp(n, a, b, "=")
    walk_ne = lambda self, n, a, b: f"(not {self._cmp(n, a, b, '=')})"
    walk_not = lambda self, n, a: f"(not {a})"
    walk_implies = lambda self, n, a, b: f"(=> {a} {b})"
    walk_and = lambda self, n, *a: f"(and {' '.join(a)})"
    walk_or = lambda self, n, *a: f"(or {' '.join(a)})"

    def walk_ite(self, n, c, a, b):
        if n.type.kind == "real":
            a, b = self._real(n.args[1], a), self._real(n.args[2], b)
        return f"(ite {c} {a} {b})"

    def walk_pow(self, n, a):
        k = n.value
        if k == 0:
            return "1" if n.type.kind == "int" else "1.0"
        if k == 1:
            return a
        if k <= 3:                    # the runtime multiplies: x*x, (x*x)*x, each rounded
            out = a
            for _ in range(k - 1):
                out = self.rounded(n, f"(* {out} {a})")
            return out
        return self.rounded(n, f"(* {' '.join([a] * k)})", ulps=2)   # libm pow: < 1 ulp

    def walk_abs(self, n, a):
        zero = "0" if n.type.kind == "int" else "0.0"
        return f"(ite (>= {a} {zero}) {a} (- {a}))"

    def walk_sqrt(self, n, a):
        y = sym(f"sqrt!{len(self.aux) + 1}")
        self.aux.append(y)
        x = self._real(n.args[0], a)
        self.axioms.append(f"(=> (>= {x} 0.0) (and (>= {y} 0.0) (= (* {y} {y}) {x})))")
        return self.rounded(n, y)     # math.sqrt is correctly rounded

    def _minmax(self, n, args, op):
        if n.type.kind == "real":
            args = [self._real(x, t) for x, t in zip(n.args, args)]
        out = args[0]
        for b in args[1:]:
            out = f"(ite ({op} {out} {b}) {out} {b})"
        return out

    walk_min = lambda self, n, *a: self._minmax(n, a, "<=")
    walk_max = lambda self, n, *a: self._minmax(n, a, ">=")

    def walk_strict(self, n, a):
        return f"(ite (= {a} 0.0) {rational(-5e-324)} {a})"


def script(writer: SmtLibWriter, assertions: list[str], *, logic: str = "ALL",
           extras: dict | None = None, comment: str = "", definitions: tuple = ()) -> str:
    """A complete SMT-LIB2 script: declarations, definitions (define-fun), axioms,
    assertions, (check-sat)."""
    lines = [f"; {line}" for line in comment.splitlines()] if comment else []
    lines += [f"(set-logic {logic})"] + writer.declarations(extras) + list(definitions)
    lines += [f"(assert {a})" for a in writer.axioms]
    lines += [f"(assert {a})" for a in assertions]
    lines.append("(check-sat)")
    return "\n".join(lines) + "\n"
