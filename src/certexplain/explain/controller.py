"""Counterfactuals about the controller as it computes (float64), where the exact-real search
finds no state (or none that prints and re-checks).

Exact reals and float64 disagree at boundaries: `-0.3*x >= 3` has no exact solution with
x >= -10, yet the runtime computes -0.3*-10 == 3.0 and permits it. The controller is what
the answers are about, so an exact `infeasible` is only a candidate verdict:
  search   one z3 session over the float model of the runtime (ir/passes/float_model: every
           rounding an auxiliary with conservative side conditions); unsat there proves that
           no float64 state permits the target
  witness  each model is read back as float64 states (the nearest float of each number and
           a few ulps either side; the ends of the ranges) and kept only if the runtime's own
           margins permit the target
  bound    `exact cost < mid` unsat over the float model is a lower bound for every state
           the controller permits (the cost itself is computed exactly)
A witness is a float64 state, printed as it is (repr round-trips), with its exact cost."""
from __future__ import annotations

import itertools
import math
from fractions import Fraction

from ..solve import SAT, UNSAT, Deadline, Session
from .problem import Problem

ULPS = (0, 1, -1, 2, -2, 3, -3, 8, -8)
MAX_COMBO_VARS = 3


def controller_permits(prob: Problem, full: dict) -> bool:
    """The runtime's margins (float64, as the controller decides) permit the target."""
    m = prob.env.margins(full)
    return all(m[c] >= 0 for c in prob.requirements)


class FloatSearch:
    """z3 checks over the float model, with the pinned and held readings fixed."""

    def __init__(self, prob: Problem, deadline: Deadline, held=()):
        self.prob, self.deadline = prob, deadline
        self.held = tuple(held)
        self.free = [v for v in prob.free if v not in self.held]
        enc = prob.env.encoding("float")
        self.exact = prob.env.encoding("exact")
        self.s = s = Session(enc, deadline, names=self.free)
        pins = {v: prob.state[v] for v in (*prob.pinned, *self.held)}
        s.add(*enc.pin(pins, list(pins)))
        for c in prob.requirements:
            s.add(s.use(enc.holds(c)))
        self._objective()

    def _objective(self) -> None:
        prob, s = self.prob, self.s
        fixed = {v: prob.state[v] for v in self.held}
        self._cost = s.use(self.exact.term(prob.fix(prob.cost.objective, fixed)))
        self._count = s.use(self.exact.term(prob.fix(prob.cost.count, fixed)))
        self._bounds = 0
        self.checks = 0

    def check(self, below=None, count_at_most=None) -> str:
        """sat / unsat / unknown: a float-model state with exact cost < below (and at most
        count_at_most changed variables)."""
        import z3
        lits = []
        self._bounds += 1
        if below is not None:
            f = Fraction(below)
            bound = self._cost < z3.RealVal(f"{f.numerator}/{f.denominator}")
            lits.append(self.s.literal(("fb", self._bounds), bound))
        if count_at_most is not None:
            lits.append(self.s.literal(("fc", self._bounds), self._count <= count_at_most))
        self.checks += 1
        return self.s.check(*lits)

    def model_vals(self) -> dict:
        got = self.s.values(self.free)
        got.update({v: self.prob.state[v] for v in self.held})
        return got


class RelaxedSearch(FloatSearch):
    """z3 checks in exact reals of the requirements with each margin relaxed by a bound on
    its float64 rounding error (explain/rounding_error.py): every state the controller
    permits is in it, so unsat and lower bounds hold for the controller. None from `of`
    where some margin has no error bound."""

    @classmethod
    def of(cls, prob: Problem, deadline: Deadline, held=()):
        low = prob.low
        pins = {v: prob.state[v] for v in (*prob.pinned, *held)}
        conds = []
        for c in prob.requirements:
            cond = relaxed(prob.env, c, pins)
            if cond is None:
                return None
            conds.append(cond)
        self = cls.__new__(cls)
        self.prob, self.deadline = prob, deadline
        self.held = tuple(held)
        self.free = [v for v in prob.free if v not in self.held]
        self.exact = prob.env.encoding("exact")
        self.s = s = Session(self.exact, deadline, names=self.free)
        for cond in conds:
            s.add(s.prepared(cond))
        self._objective()
        return self


def relaxed(env, cid: str, pins: dict):
    """`margin(c) >= -E` in exact reals (the pinned readings substituted), E a bound on the
    float64 rounding error of c's margin over the ranges: it holds wherever the controller
    finds c to hold. None where there is no such bound."""
    from ..ir import cmp, const, substitute
    from .rounding_error import error_bound
    low = env.lowering("exact")
    m = low.margin(env.spec.constraints[cid].holds)
    if pins:
        m = low.prepare(substitute(m, {low.var(v): const(x, env.spec.variables[v].type)
                                       for v, x in pins.items()}))
    e = error_bound(m, low.intervals)
    if e is None:
        return None
    x = float(e)
    if Fraction(x) < e:
        x = math.nextafter(x, math.inf)
    return low.prepare(cmp("ge", m, const(-x)))


def _near(x: float, lo: float, hi: float) -> list[float]:
    out = []
    for k in ULPS:
        y = x
        step = math.inf if k > 0 else -math.inf
        for _ in range(abs(k)):
            y = math.nextafter(y, step)
        y = min(max(y, lo), hi)
        if y not in out:
            out.append(y)
    return out


def witnesses(prob: Problem, vals: dict, count: int | None = None):
    """Float64 states near an exact assignment (cheapest first) that the controller
    permits: each moved number at its nearest float and a few ulps either side, the ends
    of its range among them. (full state, exact cost) pairs."""
    spec = prob.spec
    moved, options = [], []
    base = {}
    for v in prob.free:
        var = spec.variables[v]
        x = vals.get(v, prob.state[v])
        if not var.type.numeric:
            base[v] = x
            continue
        if Fraction(x) == Fraction(prob.state[v]):
            base[v] = prob.state[v]
            continue
        lo, hi = (float(r) for r in var.range) if var.range is not None else (-math.inf, math.inf)
        if var.type.kind == "int":
            r = round(Fraction(x))
            opts = [int(y) for y in (r, r - 1, r + 1) if lo <= y <= hi]
        else:
            opts = _near(float(Fraction(x)), lo, hi)
            opts += [e for e in (lo, hi) if math.isfinite(e) and e not in opts]
        moved.append(v)
        options.append(opts)
    if len(moved) <= MAX_COMBO_VARS:
        combos = itertools.product(*options)
    else:
        n = max(len(o) for o in options) if options else 0
        combos = (tuple(o[min(i, len(o) - 1)] for o in options) for i in range(n))
    found = []
    for combo in combos:
        trial = dict(base)
        trial.update(zip(moved, combo))
        if count is not None and prob.count_of(trial) > count:
            continue
        full = prob.full(trial)
        if controller_permits(prob, full):
            found.append((prob.cost_of(trial), len(found), full))
    found.sort(key=lambda t: (t[0], t[1]))
    return [(full, c) for c, _, full in found]


def ends(prob: Problem, held=()) -> list[tuple[dict, Fraction]]:
    """States with the free numbers at the ends of their ranges (few free numbers: every
    corner; else each number alone), cheapest first, that the controller permits."""
    free = [v for v in prob.numeric if v not in held and prob.spec.variables[v].range is not None]
    pts = []
    if len(free) <= 4:
        for corner in itertools.product(*[(None, *prob.spec.variables[v].range) for v in free]):
            pts.append({v: c for v, c in zip(free, corner) if c is not None})
    else:
        pts = [{v: e} for v in free for e in prob.spec.variables[v].range]
    found = []
    for p in pts:
        trial = {v: prob.state[v] for v in prob.free}
        for v, e in p.items():
            trial[v] = int(e) if prob.spec.variables[v].type.kind == "int" else float(e)
        full = prob.full(trial)
        if controller_permits(prob, full):
            found.append((prob.cost_of(trial), len(found), full))
    found.sort(key=lambda t: (t[0], t[1]))
    return [(full, c) for c, _, full in found]


def float_solve(prob: Problem, held, deadline: Deadline, seeds=()):
    """The cheapest state the controller permits, searched in the float model: (status,
    full state or None, exact cost, proved lower bound or None, l0 count, checks).
    status: optimal / feasible / infeasible (proved over the float model) / unknown (the
    budget ran out) / undecided (the float model admits a state, no float64 one re-checks)."""
    used = []
    best = None
    for seed in seeds:
        got = witnesses(prob, seed)
        if got and (best is None or got[0][1] < best[1]):
            best = got[0]
    relaxed = RelaxedSearch.of(prob, deadline, held)
    for fs in ([relaxed] if relaxed is not None else []) + [None]:
        if fs is None:                    # the float model: slower, but it decides more
            fs = FloatSearch(prob, deadline, held)
        used.append(fs)
        r = fs.check()
        if r == UNSAT:
            return "infeasible", None, None, None, None, sum(f.checks for f in used)
        if r == SAT:
            got = witnesses(prob, fs.model_vals())
            if got and (best is None or got[0][1] < best[1]):
                best = got[0]
        if best is None:
            got = ends(prob, held)
            best = got[0] if got else None
        if best is not None or r != SAT:
            break
    if best is None:
        return ("unknown" if r != SAT else "undecided"), None, None, None, None, \
            sum(f.checks for f in used)
    full, cost = best
    count, count_proved = None, True
    if prob.metric == "l0":
        count = prob.count_of(full)
        while count > 0:
            r = fs.check(count_at_most=count - 1)
            if r == UNSAT:
                break
            got = witnesses(prob, fs.model_vals(), count - 1) if r == SAT else []
            if not got:
                count_proved = False
                break
            full, cost = got[0]
            count = prob.count_of(full)
    lower, proven = Fraction(0), count_proved
    while proven and cost - lower > prob.tolerance(cost) / 2:
        mid = max(cost - prob.tolerance(cost) / 2, (lower + cost) / 2) if lower == 0 else \
            min(cost - prob.tolerance(cost) / 2, (lower + cost) / 2)
        r = fs.check(below=mid, count_at_most=count)
        if r == UNSAT:
            lower = mid
            continue
        got = witnesses(prob, fs.model_vals(), count) if r == SAT else []
        if not got or got[0][1] >= cost:
            proven = False
            break
        full, cost = got[0]
    status = "optimal" if proven else "feasible"
    lb = (Fraction(count) if prob.metric == "l0" else lower) if proven else None
    return status, full, cost, lb, count, sum(f.checks for f in used)
