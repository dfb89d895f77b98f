"""Counterfactuals (docs/spec.md, Semantics): the cheapest state permitting a target behaviour, changing
only actionable variables within their ranges, with P fixed - and a proof of how cheap.

A candidate comes from z3's Optimize (linear requirements), IPOPT (smooth nonlinear ones,
see nlp.py) or a plain model; the incremental solver then proves a lower bound by checking
`cost < bound` unsat, bisecting where the candidate was not yet close. The answer is
`optimal` only when that bound is within the tolerance (1e-6 absolute + 1e-4 relative) of
the reported cost; the reported state is rounded outward and re-checked (rounding.py)."""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from fractions import Fraction

import z3

from ..errors import QueryError
from .answers import Alternative, CounterfactualAnswer
from .context import Context, Deadline
from .cores import blocking_cores
from .problem import DEFAULT_TIMEOUT, Problem, Prover, rv, tolerance
from .rounding import printable, verified

METRICS = ("l1", "l0", "linf", "l2")
@dataclass
class _Result:
    status: str
    state: dict | None = None
    cost: Fraction | None = None
    lower_bound: Fraction | None = None
    count: int | None = None
    changed: tuple[str, ...] = ()
    reason: str = ""


@dataclass
class _Stats:
    checks: int = 0
    seed: str = ""
    started: float = field(default_factory=time.perf_counter)

    def to_json(self) -> dict:
        return {"checks": self.checks, "seed": self.seed,
                "seconds": round(time.perf_counter() - self.started, 6)}


def counterfactual(env, state: dict, target: str, metric: str = "l1", *, k: int = 1,
                   timeout: float | None = DEFAULT_TIMEOUT, multistart: int = 4) -> CounterfactualAnswer:
    """The closest state permitting `target`, and up to k-1 alternatives that each keep at
    least one variable of every earlier answer unchanged (different ways to get there)."""
    if metric not in METRICS:
        raise QueryError(f"metric {metric!r} is not known (metrics: {', '.join(METRICS)})")
    if not isinstance(k, int) or isinstance(k, bool) or k < 1:
        raise QueryError(f"k must be a positive integer, got {k!r}")
    env.check_behaviour(target, "target")
    state = env.state(state)
    ctx = Context.of(env)
    reqs = ctx.requirements(target)
    margins = env.margins(state)
    stats = _Stats()
    bad = ctx.bad_readings(state, ctx.reads(reqs))
    boundary = ""
    if all(margins[c] >= 0 for c in reqs):
        if verified(ctx, state, reqs):
            return _answer(env, target, metric, _Result("optimal", dict(state), Fraction(0), Fraction(0), 0),
                           state, [], [], stats, f"{target} is already permitted: nothing needs to change.")
        boundary = (f"{target} holds here only through float64 rounding at a boundary (exact "
                    "arithmetic disagrees); the state below permits it in both")
    if bad:
        errors = [{"variable": v, "problem": p, "constraints": [c for c in reqs if v in
                   env.spec.constraints[c].variables]} for v, p in bad.items()]
        reason = ("the requirements of " + target + " read unusable inputs (" +
                  ", ".join(f"{v}: {p}" for v, p in bad.items()) +
                  "); no counterfactual is computed from a guessed value")
        ans = _answer(env, target, metric, _Result("unknown", reason=reason), state, [], [], stats,
                      f"I cannot say how to reach {target}: {reason}.")
        ans.input_errors = errors
        return ans
    prob = Problem(ctx, state, target, metric)
    deadline = Deadline(timeout)
    results: list[_Result] = []
    extra: list[z3.BoolRef] = []
    frozen: list[tuple[str, ...]] = []
    for i in range(k):
        res = solve(prob, extra, deadline, stats, multistart, frozen)
        if res.status in ("optimal", "feasible"):
            results.append(res)
            extra.append(z3.Or([z3.Not(prob.changed[v]) for v in res.changed]))
            frozen.append(res.changed)
            continue
        if i == 0:
            results.append(res)
        break
    main = results[0]
    cores = []
    if main.status == "infeasible":
        cores = blocking_cores(env, state, target, timeout=max(deadline.left(), 0.5)
                               if deadline.end is not None else None).cores
    ans = _answer(env, target, metric, main, state, results[1:], cores, stats, None)
    if boundary:
        ans.reason = "; ".join(x for x in (boundary, ans.reason) if x)
    return ans


def solve(prob: Problem, extra: list, deadline: Deadline, stats: _Stats, multistart: int = 4,
          frozen: list | None = None) -> _Result:
    """Find, certify and print one counterfactual under the extra constraints (`frozen`:
    the same constraints as sets of which one variable must stay, for the NLP seeds)."""
    ctx = prob.ctx
    if not prob.free:
        return _Result("infeasible", reason="no actionable variable is read by the requirements")
    linear = prob.metric != "l2" and ctx.is_linear(prob.requirements, prob.free)
    prover = Prover(prob, extra, linear, deadline, stats)
    try:
        r = prover.check()
        if r == z3.unsat:
            return _Result("infeasible")
        if r == z3.unknown:
            return _Result("unknown", reason="the solver timed out before finding any state")
        best = prover.read()
        optimistic = False
        if linear:
            seed, infimum = _optimize(prob, extra, deadline)
            if seed is not None:
                best, optimistic, stats.seed = seed, True, "z3-optimize"
                if infimum is not None and prob.metric != "l0" and \
                        prob.cost(best) > infimum + tolerance(infimum) / 4:
                    # a strict bound: the optimum is an infimum, not attained; take a
                    # model just above it
                    if prover.check(prob.objective <= rv(infimum + tolerance(infimum) / 4)) == z3.sat:
                        best = prover.read()
        elif prob.numeric:
            from .nlp import nlp_seed
            seed, tight = nlp_seed(prob, frozen or [], deadline, multistart, start=best)
            if seed is not None:
                optimistic, stats.seed = tight, "ipopt" if tight else "ipopt-rounded"
                if prob.cost(seed) <= prob.cost(best):
                    best = seed
        stats.seed = stats.seed or "z3-model"
        proven = True
        count = None
        if prob.metric == "l0":
            best, count, proven = _min_count(prob, prover, best)
            prover.limit_changes(count)
            held = len(prob.free) - count
            if not linear and prob.numeric and held > 0:
                # re-seed the l1 tie-break with `held` variables kept unchanged
                from .nlp import nlp_seed
                seed, tight = nlp_seed(prob, (frozen or []) + [tuple(prob.free)] * held,
                                       deadline, multistart, start=best)
                if seed is not None and prob.count_of(seed) <= count and \
                        prob.cost(seed) <= prob.cost(best):
                    best, optimistic = seed, tight
                else:
                    optimistic = False
        best_cost = prob.cost(best)
        lower = Fraction(0)
        while proven:
            tol = tolerance(best_cost)
            if best_cost - lower <= tol / 2:
                break
            if optimistic:
                mid, optimistic = best_cost - tol / 2, False
            else:
                mid = min(best_cost - tol / 2, (lower + best_cost) / 2)
            r = prover.check(prob.objective < rv(mid))
            if r == z3.unsat:
                lower = mid
            elif r == z3.sat:
                cand = prover.read()
                c = prob.cost(cand)
                if c >= best_cost:           # an algebraic model read back too coarsely
                    proven = False
                else:
                    best, best_cost = cand, c
            else:
                proven = False
        tol = tolerance(best_cost)
    finally:
        prover.close()
    printed = printable(ctx, prob.state, best, prob.requirements, prob.cost, best_cost + tol / 2,
                        snap=True) \
        or printable(ctx, prob.state, best, prob.requirements, prob.cost, math.inf)
    if printed is None:
        return _Result("unknown", reason="no printable state re-checks under the runtime evaluator")
    full, cost = printed
    status = "optimal" if proven and cost - lower <= tolerance(cost) else "feasible"
    changed = tuple(v for v in prob.free if full[v] != prob.state[v])
    lb = Fraction(count) if prob.metric == "l0" and count is not None else lower
    return _Result(status, full, cost, lb, count, changed,
                   "" if status == "optimal" else "timed out before the lower bound met the cost")


def _optimize(prob: Problem, extra: list, deadline: Deadline):
    """z3 Optimize on the linear problem: (an optimal model, the exact optimum or infimum of
    the objective), or (None, None) on timeout."""
    ctx = prob.ctx
    o = ctx.optimize
    o.push()
    try:
        o.add(*ctx.pin(prob.state, prob.pinned))
        o.add(*prob.defs)
        o.add(*extra)
        o.add(*(ctx.holds[c] for c in prob.requirements))
        if prob.metric == "l0":
            o.minimize(prob.count)
        h = o.minimize(prob.objective)
        if deadline.expired():
            return None, None
        o.set("timeout", deadline.ms() if deadline.end is not None else 4294967295)
        if o.check() != z3.sat:
            return None, None
        infimum = None
        inf, rational, _eps = h.lower_values()
        if z3.is_arith(inf) and str(inf) == "0" and (z3.is_int_value(rational) or
                                                       z3.is_rational_value(rational)):
            infimum = Fraction(str(rational))
        return prob.read(o.model()), infimum
    finally:
        o.pop()


def _min_count(prob: Problem, prover: Prover, best: dict):
    """The least number of changed variables (l0), proved by an unsat check below it."""
    count = prob.count_of(best)
    while count > 0:
        r = prover.check(prob.count <= count - 1)
        if r == z3.unsat:
            return best, count, True
        if r == z3.unknown:
            return best, count, False
        best = prover.read()
        count = prob.count_of(best)
    return best, count, True


def _float(f: Fraction | None, down: bool = False):
    if f is None:
        return None
    x = float(f)
    if down and Fraction(x) > f:
        x = math.nextafter(x, -math.inf)
    return x


def _changes(base: dict, full: dict | None, free) -> dict:
    if full is None:
        return {}
    return {v: {"from": base.get(v), "to": full[v]} for v in full if full[v] != base.get(v)}


def _alt(res: _Result, base: dict) -> Alternative:
    return Alternative(res.status, _float(res.cost), _float(res.lower_bound, down=True),
                       _changes(base, res.state, ()), res.state)


def _answer(env, target, metric, main: _Result, base: dict, alts: list[_Result], cores, stats,
            text) -> CounterfactualAnswer:
    a = _alt(main, base)
    if metric == "l0" and main.count is not None and main.state is not None:
        a.cost = float(main.count)
    if text is None:
        text = _text(target, main, a, cores)
    alternatives = []
    for r in alts:
        x = _alt(r, base)
        if metric == "l0" and r.count is not None:
            x.cost = float(r.count)
        alternatives.append(x)
    return CounterfactualAnswer(target, metric, main.status, a.cost, a.lower_bound, a.changes, a.state,
                                list(cores), alternatives, text, main.reason, [], stats.to_json())


def _text(target, main: _Result, a: Alternative, cores) -> str:
    if main.status == "infeasible":
        blocked = " and ".join("{" + ", ".join(c) + "}" for c in cores)
        return f"No change of the actionable variables permits {target}" + \
            (f": blocked by {blocked}." if blocked else ".")
    if main.status == "unknown":
        return f"I could not decide how to reach {target}: {main.reason}."
    moves = ", ".join(f"{v} from {_show(c['from'])} to {_show(c['to'])}" for v, c in a.changes.items())
    proof = "proved optimal" if main.status == "optimal" else "not proved optimal"
    return f"To allow {target}: change {moves} (cost {a.cost:.6g}, {proof})."


def _show(v) -> str:
    return repr(v) if isinstance(v, float) else str(v)
