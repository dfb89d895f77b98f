"""One counterfactual question as solver terms: the free variables, the cost of a change
under each metric (z3 terms, and the same cost computed exactly in Python), and the
checks that find states and prove bounds."""
from __future__ import annotations

import itertools
import math
from fractions import Fraction

import z3

from .context import Context, Deadline, check

TOL_ABS, TOL_REL = Fraction(1, 10 ** 6), Fraction(1, 10 ** 4)
DEFAULT_TIMEOUT = 5.0


def tolerance(cost) -> Fraction:
    """How far above the proved lower bound an `optimal` cost may be (docs/spec.md)."""
    return TOL_ABS + TOL_REL * abs(Fraction(cost))


def rv(f: Fraction) -> z3.ArithRef:
    """An exact z3 real."""
    f = Fraction(f)
    return z3.RealVal(f"{f.numerator}/{f.denominator}")


class Problem:
    """One counterfactual question: the variables that may move and the cost as z3 terms."""

    def __init__(self, ctx: Context, state: dict, target: str, metric: str):
        self.ctx, self.state, self.target, self.metric = ctx, state, target, metric
        spec, enc = ctx.spec, ctx.enc
        self.requirements = ctx.requirements(target)
        reads = ctx.reads(self.requirements)
        self.free = [v for v in reads if spec.variables[v].actionable]
        self.pinned = [v for v in reads if not spec.variables[v].actionable]
        self.numeric = [v for v in self.free if spec.variables[v].type.numeric]
        self.discrete = [v for v in self.free if not spec.variables[v].type.numeric]
        self.weight = {v: Fraction(spec.variables[v].cost) for v in self.free}
        self.x0 = {v: (Fraction(state[v]) if v in self.numeric else state[v]) for v in self.free}
        self.changed = {v: enc.vars[v] != enc.value(v, state[v]) for v in self.free}
        self.defs: list[z3.BoolRef] = []
        terms = {}
        for v in self.numeric:
            x = enc.vars[v]
            x = z3.ToReal(x) if z3.is_int(x) else x
            dv = z3.Real(f"cf!d!{v}")
            self.defs += [dv >= x - rv(self.x0[v]), dv >= rv(self.x0[v]) - x]
            terms[v] = rv(self.weight[v]) * dv
        for v in self.discrete:
            terms[v] = z3.If(self.changed[v], rv(self.weight[v]), z3.RealVal(0))
        self.count = z3.Sum([z3.If(self.changed[v], 1, 0) for v in self.free])
        if metric == "linf":
            t = z3.Real("cf!linf")
            self.defs += [t >= w for w in terms.values()] + [t >= 0]
            self.objective = t
        elif metric == "l2":
            e = z3.Real("cf!l2")
            sq = z3.Sum([(rv(self.weight[v]) * (z3.ToReal(enc.vars[v]) if z3.is_int(enc.vars[v])
                          else enc.vars[v]) - rv(self.weight[v] * self.x0[v])) ** 2
                         for v in self.numeric]) if self.numeric else z3.RealVal(0)
            self.defs += [e >= 0, e * e == sq]
            self.objective = e + z3.Sum([terms[v] for v in self.discrete] or [z3.RealVal(0)])
        else:
            self.objective = z3.Sum(list(terms.values()) or [z3.RealVal(0)])

    # exact costs of assignments to the free variables --------------------------------
    def cost(self, vals: dict) -> Fraction:
        """The metric's cost (for l0 the l1 tie-break; see count_of)."""
        num = {v: self.weight[v] * abs(Fraction(vals[v]) - self.x0[v]) for v in self.numeric}
        disc = {v: self.weight[v] if vals[v] != self.x0[v] else Fraction(0) for v in self.discrete}
        if self.metric == "linf":
            return max(list(num.values()) + list(disc.values()) + [Fraction(0)])
        if self.metric == "l2":
            sq = sum((x * x for x in num.values()), Fraction(0))
            return _sqrt_up(sq) + sum(disc.values(), Fraction(0))
        return sum(num.values(), Fraction(0)) + sum(disc.values(), Fraction(0))

    def count_of(self, vals: dict) -> int:
        return sum(1 for v in self.free if (Fraction(vals[v]) if v in self.numeric else vals[v]) != self.x0[v])

    def read(self, model) -> dict:
        return {v: self.ctx.enc.read(model, v) for v in self.free}


def _sqrt_up(q: Fraction) -> Fraction:
    """A rational >= sqrt(q), within 1e-12 relative (costs are reported, not compared exactly)."""
    if q == 0:
        return Fraction(0)
    r = Fraction(math.sqrt(q))
    while r * r < q:
        r = Fraction(math.nextafter(float(r), math.inf))
    return r


class Prover:
    """The checks of one counterfactual: `check(bound)` decides `requirements and bound`,
    and `read()` gives the free variables' values in the model found.

    Linear problems use the envelope's incremental solver (facts pushed once, bounds as
    assumptions). Nonlinear ones get the requirements with the pinned readings substituted,
    split into one case per assignment of the free bool/enum variables (substituted too,
    most cases simplify to false at once), each checked by a fresh real-arithmetic solver:
    z3's nlsat decides those in milliseconds where the mixed problem in the incremental
    core takes seconds (measured on the construction envelope's manual_follow)."""

    MAX_CASES = 64

    def __init__(self, prob: Problem, extra: list, linear: bool, deadline: Deadline, stats):
        self.prob, self.linear, self.deadline, self.stats = prob, linear, deadline, stats
        ctx = prob.ctx
        self.assume = [ctx.req[c] for c in prob.requirements]
        self.facts: list = []
        self.model = None
        self._values: dict = {}
        if linear:
            s = ctx.solver
            s.push()
            s.add(*ctx.pin(prob.state, prob.pinned))
            s.add(*prob.defs)
            s.add(*extra)
            return
        enc = ctx.enc
        sub = [(enc.vars[v], enc.value(v, prob.state[v])) for v in prob.pinned]
        body = [ctx.holds[c] for c in prob.requirements] + list(enc.axioms)
        self.facts = [z3.substitute(f, *sub) if sub else f for f in body]
        self.facts += prob.defs + list(extra) + enc.domain(prob.free)
        self.logic = "QF_NRA" if all(ctx.spec.variables[v].type.kind == "real"
                                     for v in prob.numeric) else None
        self._set_cases([()])

    def _set_cases(self, holds) -> None:
        """Cases: (variables held at their values) x (assignments of the free discrete ones)."""
        prob = self.prob
        spec = prob.ctx.spec
        cases = []
        for hold in holds:
            domains = [(prob.state[v],) if v in hold else spec.variables[v].domain
                       for v in prob.discrete]
            for combo in itertools.islice(itertools.product(*domains), self.MAX_CASES + 1):
                vals = dict(zip(prob.discrete, combo))
                vals.update({v: prob.state[v] for v in hold if v in prob.numeric})
                cases.append(vals)
        if len(cases) > self.MAX_CASES:                 # too many: no split on discrete values
            cases = [{v: prob.state[v] for v in hold} for hold in holds]
        self.cases = [[vals, None] for vals in cases]

    def add(self, fact) -> None:
        if self.linear:
            self.prob.ctx.solver.add(fact)
        else:
            self.facts.append(fact)
            for case in self.cases:
                case[1] = None

    def limit_changes(self, count: int) -> None:
        """At most `count` free variables change (l0): one case per set held unchanged."""
        prob = self.prob
        held = len(prob.free) - count
        if self.linear or held <= 0:
            self.add(prob.count <= count)
            return
        self._set_cases(list(itertools.combinations(prob.free, held)))

    def _case_facts(self, case):
        vals, facts = case
        if facts is None:
            sub = self._sub(vals)
            facts = [z3.simplify(z3.substitute(f, *sub)) if sub else f for f in self.facts]
            facts = [f for f in facts if not z3.is_true(f)]
            if any(z3.is_false(f) for f in facts):
                facts = False
            case[1] = facts
        return facts

    def _sub(self, vals: dict):
        enc = self.prob.ctx.enc
        return [(enc.vars[v], enc.value(v, x)) for v, x in vals.items()]

    def check(self, *bounds):
        self.stats.checks += 1
        if self.linear:
            s = self.prob.ctx.solver
            r = check(s, self.deadline, *self.assume, *bounds)
            self.model = s.model() if r == z3.sat else None
            self._values = {}
            return r
        unknown = False
        for case in self.cases:
            facts = self._case_facts(case)
            if facts is False:
                continue
            if self.deadline.expired():
                return z3.unknown
            sub = self._sub(case[0])
            extra = [z3.substitute(b, *sub) if sub else b for b in bounds]
            s = z3.SolverFor(self.logic) if self.logic and len(case[0]) >= len(self.prob.discrete) \
                else z3.Solver()
            if self.deadline.end is not None:
                s.set("timeout", self.deadline.ms())
            s.add(*facts, *extra)
            r = s.check()
            if r == z3.sat:
                self.model, self._values = s.model(), dict(case[0])
                return r
            unknown |= r == z3.unknown
        self.model = None
        return z3.unknown if unknown else z3.unsat

    def read(self) -> dict:
        """The free variables in the last model (substituted ones from their case)."""
        out = self.prob.read(self.model)
        out.update(self._values)
        return {v: (Fraction(x) if v in self.prob.numeric else x) for v, x in out.items()}

    def close(self) -> None:
        if self.linear:
            self.prob.ctx.solver.pop()
