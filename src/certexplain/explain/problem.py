"""One counterfactual question as IR: the free variables, the requirements over them (the
pinned readings substituted and folded away), and the cost (ir/passes/cost.py) — plus the
z3 checks that find states and prove bounds on it."""
from __future__ import annotations

import itertools
from fractions import Fraction

from ..backends.exact import value as exact_value
from ..ir import Node, conj, const, iter_nodes, substitute
from ..ir.passes.cost import Cost
from ..solve import SAT, UNKNOWN, UNSAT, Deadline, Session
from .cores import reads, requirements

TOL_ABS, TOL_REL = Fraction(1, 10 ** 6), Fraction(1, 10 ** 4)
LINEAR_ABS, LINEAR_REL = Fraction(1, 10 ** 12), Fraction(1, 10 ** 9)
DEFAULT_TIMEOUT = 5.0


def tolerance(cost) -> Fraction:
    """How far above the proved lower bound a nonlinear `optimal` cost may be."""
    return TOL_ABS + TOL_REL * abs(Fraction(cost))


def linear_tolerance(cost) -> Fraction:
    """How far above the proved lower bound a linear `optimal` cost may be (exact
    arithmetic decides linear questions quickly: 1e-9 relative)."""
    return LINEAR_ABS + LINEAR_REL * abs(Fraction(cost))


def is_linear(root: Node, free: set[str]) -> bool:
    """Whether root is linear (piecewise: abs/min/max/ite allowed) in the free variables."""
    touches: dict[Node, bool] = {}

    def has(n) -> bool:
        if n not in touches:
            touches[n] = any(m.op == "var" and m.value in free for m in iter_nodes(n))
        return touches[n]

    for n in iter_nodes(root):
        if n.op == "mul" and has(n.args[0]) and has(n.args[1]):
            return False
        if n.op == "div" and has(n.args[1]):
            return False
        if n.op == "sqrt" and has(n.args[0]):
            return False
    return True


class Problem:
    """The variables that may move, what must hold, and what moving costs."""

    def __init__(self, env, state: dict, target: str, metric: str):
        spec = env.spec
        self.env, self.spec, self.state, self.target, self.metric = env, spec, state, target, metric
        self.low = low = env.lowering("exact")
        self.requirements = requirements(spec, target)
        rd = reads(spec, self.requirements)
        self.free = [v for v in rd if spec.variables[v].actionable]
        self.pinned = [v for v in rd if not spec.variables[v].actionable]
        self.numeric = [v for v in self.free if spec.variables[v].type.numeric]
        self.discrete = [v for v in self.free if not spec.variables[v].type.numeric]
        self.cost = Cost(spec, state, self.free, metric)
        body = conj([low.holds(c) for c in self.requirements])
        self.formula = self.fix(body, {v: state[v] for v in self.pinned})
        self.linear = metric != "l2" and is_linear(self.formula, set(self.free))
        self.tolerance = linear_tolerance if self.linear else tolerance

    def fix(self, node: Node, values: dict) -> Node:
        """node with the given variables replaced by values, folded."""
        if not values:
            return node
        low = self.low
        return low.prepare(substitute(node, {low.var(v): const(x, self.spec.variables[v].type)
                                             for v, x in values.items()}))

    # exact costs ----------------------------------------------------------------------
    def cost_of(self, vals: dict) -> Fraction:
        """The metric's cost of an assignment of the free variables (for l0 the l1
        tie-break; for l2 an upper bound within 2^-128 relative)."""
        return exact_value(self.cost.objective, self._values(vals))[1]

    @property
    def float_cost(self):
        """The cost in float64 (the runtime's code generator), to discard candidates that
        are far over a limit before computing their exact cost; None if it cannot run."""
        if not hasattr(self, "_float_cost"):
            from ..backends.runtime import compile_expr
            try:
                f = compile_expr(self.cost.objective, self.spec, lowering=self.low)
            except Exception:                 # an optimisation only: exact costs still decide
                f = None
            self._float_cost = None if f is None else \
                (lambda vals, f=f: f({v: (float(x) if isinstance(x, Fraction) else x)
                                      for v, x in self._values(vals).items()}))
        return self._float_cost

    def count_of(self, vals: dict) -> int:
        return sum(1 for v in self.free if _differs(vals[v], self.state[v]))

    def changed(self, vals: dict) -> tuple[str, ...]:
        return tuple(v for v in self.free if _differs(vals[v], self.state[v]))

    def _values(self, vals: dict) -> dict:
        return {v: vals.get(v, self.state[v]) for v in self.free}

    def full(self, vals: dict) -> dict:
        out = dict(self.state)
        out.update(vals)
        return out


def _differs(a, b) -> bool:
    if isinstance(a, (bool, str)) or isinstance(b, (bool, str)):
        return a != b
    return Fraction(a) != Fraction(b)


class Search:
    """z3 checks of one question: `check(...)` decides requirements (with `held` variables
    at their values and the `extra` IR conditions) and the bounds on the cost.

    Linear questions use one session over the envelope's cached terms, the readings
    pinned by equalities, bounds asked under fresh assumption literals. Nonlinear ones are
    split into one case per assignment of the free bool/enum variables (substituted and
    folded, most cases vanish at once), each checked by a real-arithmetic solver: z3's
    nlsat decides those in milliseconds where the mixed problem takes seconds."""

    MAX_CASES = 64

    def __init__(self, prob: Problem, deadline: Deadline, *, held=(), extra: list[Node] = ()):
        self.prob, self.deadline = prob, deadline
        self.held = tuple(held)
        self.extra = list(extra)
        self.enc = prob.env.encoding("exact")
        self.pins = {v: prob.state[v] for v in (*prob.pinned, *self.held)}
        self.model_vals: dict | None = None
        self.checks = 0
        cost = prob.cost
        objective = cost.linear() if prob.metric != "l2" else None   # |.| and max as slacks
        self._objective_node = objective.body if objective is not None else cost.objective
        self._objective_side = objective.side if objective is not None else ()
        self.free = [v for v in prob.free if v not in self.held]
        self._body = None
        self._bounds = 0
        # per case and side question (count bound, facts): the largest objective value X
        # with "no state of this case has objective < X" proved; a later, lower bound on
        # the same case is then unsatisfiable without asking the solver again
        self._refuted: dict[tuple, Fraction] = {}
        if prob.linear or not prob.discrete:
            self.cases = [({}, None)]
        else:
            disc = [v for v in prob.discrete if v not in self.held]
            combos = list(itertools.islice(itertools.product(
                *(prob.spec.variables[v].domain for v in disc)), self.MAX_CASES + 1))
            if len(combos) > self.MAX_CASES:
                combos, disc = [()], []
            self.cases = []
            for combo in combos:
                vals = dict(zip(disc, combo))
                b = prob.fix(self.body, vals)
                if not (b.op == "const" and not b.value):
                    self.cases.append((vals, None))

    @property
    def body(self) -> Node:
        """The requirements with the pinned and held readings substituted and folded."""
        if self._body is None:
            self._body = self.prob.fix(conj([self.prob.formula, *self.extra]), self.pins)
        return self._body

    def _session(self, vals: dict) -> Session:
        import z3
        prob = self.prob
        free = [v for v in self.free if v not in vals]
        if prob.linear:
            reals = all(prob.spec.variables[v].type.kind == "real" for v in free + list(self.pins))
            s = Session(self.enc, self.deadline, names=free,
                        solver=z3.SolverFor("QF_LRA") if reals else z3.SimpleSolver())
            s.add(*self.enc.pin(self.pins, list(self.pins)))
            for c in prob.requirements:
                s.add(s.use(self.enc.holds(c)))
            for x in self.extra:
                s.add(s.prepared(x))
        else:
            reals = all(prob.spec.variables[v].type.kind == "real" for v in free)
            s = Session(self.enc, self.deadline, names=free,
                        solver=z3.SolverFor("QF_NRA") if reals else None)
            s.add(s.prepared(prob.fix(self.body, vals)))
        for side in self._objective_side:
            s.add(s.prepared(prob.fix(side, {**vals, **{v: prob.state[v] for v in self.held}})))
        return s

    def _below(self, s: Session, vals: dict, c, strict: bool):
        """objective < c (or <= c) in the session.  For l2 the root is squared away:
        sqrt(q) + D < c  iff  c - D > 0 and q < (c - D)^2, a polynomial question with no
        auxiliary, which z3's nonlinear engine decides far faster."""
        import z3
        if self.prob.metric != "l2":
            t = self._term(s, self._objective_node, vals)
            return t < c if strict else t <= c
        q = self._term(s, self.prob.cost.squares, vals)
        room = c - self._term(s, self.prob.cost.discrete_sum, vals)
        if strict:
            return z3.And(room > 0, q < room * room)
        return z3.And(room >= 0, q <= room * room)

    def _term(self, s: Session, node: Node, vals: dict):
        return s.prepared(self.prob.fix(node, {**vals, **{v: self.prob.state[v] for v in self.held}}))

    def check(self, objective_below=None, objective_at_most=None, count_at_most=None,
              facts: list[Node] = ()) -> str:
        """Is there a state meeting the requirements with the given bounds on the cost (and
        the extra IR facts)?"""
        unknown = False
        below = None
        if objective_below is not None:
            below = Fraction(objective_below)
        if objective_at_most is not None:
            at_most = Fraction(objective_at_most)
            below = at_most if below is None else min(below, at_most)
        for i, (vals, s) in enumerate(self.cases):
            if self.deadline.expired():
                return UNKNOWN
            key = (i, count_at_most, tuple(facts))
            known = self._refuted.get(key)
            if known is not None and below is not None and (
                    below < known or (below == known and objective_at_most is None)):
                continue
            if s is None or not self.prob.linear:
                # nonlinear: a fresh solver per check, everything asserted (no assumptions,
                # no push), so that z3 runs its nonlinear engine (nlsat): milliseconds
                # where its incremental core takes seconds
                s = self._session(vals)
                if self.prob.linear:
                    self.cases[i] = (vals, s)
            bounds = []
            for bound, strict in ((objective_below, True), (objective_at_most, False)):
                if bound is not None:
                    bounds.append(self._below(s, vals, _rv(bound), strict))
            if count_at_most is not None:
                bounds.append(self._term(s, self.prob.cost.count, vals) <= count_at_most)
            bounds += [self._term(s, f, vals) for f in facts]
            self.checks += 1
            if self.prob.linear:
                self._bounds += 1
                lits = [s.literal(("bound", self._bounds, k), b) for k, b in enumerate(bounds)]
                r = s.check(*lits)
            else:
                s.add(*bounds)
                r = s.check()
            if r == SAT:
                got = s.values(self.free)
                got.update(vals)
                got.update({v: self.prob.state[v] for v in self.held})
                self.model_vals = got
                return SAT
            unknown |= r == UNKNOWN
            if r == UNSAT and below is not None and (objective_at_most is None
                                                    or objective_below is not None):
                # "nothing below `below`" (strict) proved for this case
                if known is None or below > known:
                    self._refuted[key] = below
        self.model_vals = None
        return UNKNOWN if unknown else UNSAT


def _rv(f):
    import z3
    f = Fraction(f)
    return z3.RealVal(f"{f.numerator}/{f.denominator}")
