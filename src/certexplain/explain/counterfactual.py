"""Counterfactuals: the cheapest state permitting a target behaviour, changing only
actionable variables within their ranges, with P fixed — and a proof of how cheap.

One question is solved in stages, every solver call drawing on one deadline:
  candidate   HiGHS on linear questions (a MILP of the same IR), IPOPT on smooth nonlinear
              ones (nlp.py), else a z3 model
  l0          the least number of changed variables, proved by `count <= k-1` unsat
  bound       a lower bound proved by `cost < bound` unsat (z3, exact arithmetic),
              bisecting only while the candidate is not yet within the tolerance
  print       the state rounded to short decimals that re-check (rounding.py); never a
              variable moved that the answer does not need (no sideways dust)
`optimal` needs the proved bound within the tolerance of the printed cost (linear
questions: 1e-12 absolute + 1e-9 relative; nonlinear: 1e-6 + 1e-4); a timeout weakens the status (`feasible`, or `unknown` when no state was
found) and never invents a bound: `lower_bound` is only ever what was proved.

Alternatives (`k`): regions of the state space, each given by the variables held at their
values and which alternative of each disjunction holds; every answer is the proved
optimum of its own region, and no two answers share a region (see docs/explain.md)."""
from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, field
from fractions import Fraction

from ..errors import QueryError
from ..ir import conj, iter_nodes
from ..ir.rewrite import nnf
from ..solve import SAT, UNKNOWN, UNSAT, Deadline
from .answers import Alternative, CounterfactualAnswer
from .cores import bad_readings, blocking_cores, reads, requirements
from .problem import DEFAULT_TIMEOUT, Problem, Search
from .rounding import printable, verified

METRICS = ("l1", "l0", "linf", "l2")
MAX_REGION_VARS = 6


@dataclass
class _Result:
    status: str
    state: dict | None = None
    cost: Fraction | None = None
    lower_bound: Fraction | None = None
    count: int | None = None
    changed: tuple[str, ...] = ()
    reason: str = ""
    signature: tuple = ()


@dataclass
class _Stats:
    checks: int = 0
    seed: str = ""
    started: float = field(default_factory=time.perf_counter)

    def to_json(self) -> dict:
        return {"checks": self.checks, "seed": self.seed,
                "seconds": round(time.perf_counter() - self.started, 6)}


def counterfactual(env, state: dict, target: str, metric: str = "l1", *, k: int = 1,
                   timeout: float | None = DEFAULT_TIMEOUT, multistart: int = 4,
                   robust: bool | None = None, exact: bool = False) -> CounterfactualAnswer:
    """The closest state permitting `target`, and up to k-1 alternatives: the optima of
    other regions (other variables moved, or another alternative of a disjunction).

    Where the controller decides over boxes (a declared uncertainty, or an interval
    reading) the whole box of the answer's readings must permit the target, as the
    controller judges it (`robust`, the default there); `exact=True` (or `robust=False`)
    asks for point readings at their central values instead. The answer is re-checked by the
    controller's own decision (`env.decide`) before it is returned."""
    from ..views import _View
    if robust and exact:
        raise QueryError("robust and exact exclude each other: ask for one of them")
    exact = exact or robust is False               # robust=False: point readings, as before
    if env.spec.collections and env.spec.layout is None:      # on this state's instance
        from ..members import counterfactual as on_members
        return recheck(env, on_members(env, state, target, metric=metric, k=k, timeout=timeout,
                                       multistart=multistart, robust=robust, exact=exact), target,
                       exact=exact)
    if not isinstance(env, _View):
        from .uncertainty import is_robust
        if robust or exact or is_robust(env, env.state(state)):
            from .uncertainty import routed_counterfactual
            return recheck(env, routed_counterfactual(env, state, target, metric, robust=not exact,
                                                      k=k, timeout=timeout, multistart=multistart),
                           target, exact=exact)
    if metric not in METRICS:
        raise QueryError(f"metric {metric!r} is not known (metrics: {', '.join(METRICS)})")
    if not isinstance(k, int) or isinstance(k, bool) or k < 1:
        raise QueryError(f"k must be a positive integer, got {k!r}")
    if timeout is not None and (not isinstance(timeout, (int, float)) or not timeout > 0
                                or not math.isfinite(timeout)):
        raise QueryError(f"timeout must be a positive number of seconds, got {timeout!r}")
    env.check_behaviour(target, "target")
    state = env.state(state)
    spec = env.spec
    reqs = requirements(spec, target)
    stats = _Stats()
    deadline = Deadline(timeout)
    bad = bad_readings(spec, state, reads(spec, reqs))
    if bad:
        errors = [{"variable": v, "problem": p, "constraints": [c for c in reqs if v in
                   spec.constraints[c].variables]} for v, p in bad.items()]
        reason = ("the requirements of " + target + " read unusable inputs (" +
                  ", ".join(f"{v}: {p}" for v, p in bad.items()) +
                  "); no counterfactual is computed from a guessed value")
        ans = _answer(env, target, metric, _Result("unknown", reason=reason), state, [], [], stats,
                      f"I cannot say how to reach {target}: {reason}.")
        ans.input_errors = errors
        return ans
    margins = env.margins(state)
    if all(margins[c] >= 0 for c in reqs):          # the controller permits it: nothing to do
        return _answer(env, target, metric, _Result("optimal", dict(state), Fraction(0),
                                                    Fraction(0), 0),
                       state, [], [], stats, f"{target} is already permitted: nothing needs to change.")
    prob = Problem(env, state, target, metric)
    main = solve(prob, (), deadline, stats, multistart)
    alts = alternatives(prob, main, k, deadline, stats, multistart) if k > 1 and main.state else []
    cores = []
    if main.status == "infeasible":
        cores = blocking_cores(env, state, target, deadline=deadline.part(1.0)).cores
    return _answer(env, target, metric, main, state, alts, cores, stats, None)


def recheck(env, ans: CounterfactualAnswer, target: str, *, exact: bool = False) -> CounterfactualAnswer:
    """`ans` with every state the controller's own decision (`env.decide`, over the boxes of
    the readings where it decides over boxes) does not let permit `target` withdrawn: such
    an answer is never returned (`exact`: judged at the readings' central values)."""
    reqs = env.spec.behaviours[target].requires

    def permits(state) -> bool:
        if exact:
            from ..views import PointView
            margins = PointView(env).decide(state).margins
        else:
            margins = env.decide(state).margins
        return all(margins[c] >= 0 for c in reqs)

    if ans.state is not None and ans.status in ("optimal", "feasible") and not permits(ans.state):
        how = "at its readings' central values" if exact else "over the boxes of its readings"
        why = (f"the state found does not permit {target} by the controller's own decision "
               f"({how}); it is withdrawn")
        ans.status, ans.state, ans.changes, ans.cost, ans.lower_bound = "unknown", None, {}, None, None
        ans.cost_exact = ans.lower_bound_exact = None
        ans.reason = "; ".join(x for x in (ans.reason, why) if x)
        ans.text = f"I could not decide how to reach {target}: {why}."
    ans.alternatives = [a for a in ans.alternatives if a.state is None or permits(a.state)]
    return ans


# one region --------------------------------------------------------------------------------
def solve(prob: Problem, held, deadline: Deadline, stats: _Stats, multistart: int = 4,
          extra=()) -> _Result:
    """Find, certify and print the optimum with the `held` variables at their values (and
    the `extra` IR conditions)."""
    free = [v for v in prob.free if v not in held]
    if not prob.free:
        return _Result("infeasible", reason="no actionable variable is read by the requirements")
    search = Search(prob, deadline, held=held, extra=list(extra))
    try:
        res = _solve(prob, search, free, held, deadline, stats, multistart)
    finally:
        stats.checks += search.checks
    if res.status in ("infeasible", "unknown") and not extra and on_float_model(prob.env):
        if deadline.expired():
            return _Result("unknown", reason="the solver timed out before the controller's "
                                             "float64 arithmetic was searched") \
                if res.status == "infeasible" else res
        res = _on_controller(prob, held, deadline, stats, res)
    return res


def on_float_model(env) -> bool:
    """Whether the float model describes env's decision: the envelope's own (a view over
    boxes or instances decides with its own evaluator, and keeps exact reals)."""
    from ..views import _View
    return not isinstance(env, _View)


def _on_controller(prob: Problem, held, deadline: Deadline, stats: _Stats, res: _Result) -> _Result:
    """Where exact reals find no state (or none that prints), the controller's float64
    arithmetic decides (explain/controller.py): a state it permits is never unreachable."""
    from ..ir.walk import UnsupportedOperatorError
    from .controller import float_solve
    try:
        status, full, cost, lb, count, checks = float_solve(prob, held, deadline)
    except UnsupportedOperatorError:         # a spec the float model cannot express
        return res
    stats.checks += checks
    if status == "infeasible":
        return _Result("infeasible")
    if status == "unknown":
        return _Result("unknown", reason="the solver timed out before the controller's float64 "
                                         "arithmetic was decided")
    if full is None:                  # the float model over-approximates: exact reals decide
        res.reason = "; ".join(x for x in (res.reason, "the float model of the runtime admits a "
                                           "state near the boundary, but the controller permits "
                                           "none of the float64 states near it") if x)
        return res
    stats.seed = "float-model"
    changed = prob.changed(full)
    reason = ("reached through the controller's float64 rounding at a boundary (exact "
              "arithmetic finds no such state)")
    if status == "feasible":
        reason += ("; timed out before the lower bound met the cost" if deadline.expired() else
                   "; the lower bound was not proved (no cheaper float64 state near the models)")
    return _Result(status, full, cost, lb, len(changed) if prob.metric == "l0" else count,
                   changed, reason, _signature(prob, full))


def _solve(prob, search, free, held, deadline, stats, multistart) -> _Result:
    body = search.body
    if body.op == "const" and not body.value:
        return _Result("infeasible")
    best, optimistic = None, False
    if prob.linear:
        from .milp import milp_candidate
        status, cand = milp_candidate(prob, search, free, held, deadline)
        if cand is not None:
            best, optimistic, stats.seed = _snap(prob, cand), True, "highs"
    if best is None:
        r = search.check()
        if r == UNSAT:
            return _Result("infeasible")
        if r == UNKNOWN:
            return _Result("unknown", reason="the solver timed out before finding any state")
        best = search.model_vals
        stats.seed = "z3-model"
        if not prob.linear and prob.numeric:
            from .nlp import nlp_seed
            seed, tight = nlp_seed(prob, set(held), deadline, multistart, start=best)
            if seed is not None and prob.cost_of(seed) <= prob.cost_of(best):
                best, optimistic, stats.seed = seed, tight, "ipopt" if tight else "ipopt-rounded"
    count, count_proved = None, True
    if prob.metric == "l0":
        best, count, count_proved = _min_count(prob, search, best)
        if count_proved and not prob.linear and prob.numeric and count < len(prob.free):
            from .nlp import nlp_seed
            seed, tight = nlp_seed(prob, set(held), deadline, multistart, start=best, count=count)
            if seed is not None and prob.count_of(seed) <= count and prob.cost_of(seed) <= prob.cost_of(best):
                best, optimistic = seed, tight
            else:
                optimistic = False
    lower = Fraction(0)
    if not prob.linear and count_proved:       # over members: a bound proved part by part
        from .separate import separated_bound
        got = separated_bound(prob, search, best, count, deadline)
        if got is not None:
            best, lower = got
    best_cost = prob.cost_of(best)
    proven = count_proved
    while proven:
        tol = prob.tolerance(best_cost)
        if best_cost - lower <= tol / 2:
            break
        if optimistic:
            mid, optimistic = best_cost - tol / 2, False
        else:
            mid = min(best_cost - tol / 2, (lower + best_cost) / 2)
        r = search.check(objective_below=mid, count_at_most=count)
        if r == UNSAT:
            lower = mid
        elif r == SAT:
            cand = search.model_vals
            c = prob.cost_of(cand)
            if c >= best_cost:               # an algebraic model read back too coarsely
                proven = False
            else:
                best, best_cost = cand, c
        else:
            proven = False
    limit = (lower + prob.tolerance(best_cost)) if proven else math.inf
    printed = None
    if not proven:                       # unproved: still print what was found, not coarser
        printed = printable(prob, _undust(prob, best, 0), best_cost + prob.tolerance(best_cost),
                            count=count)
    if printed is None:
        printed = _print(prob, search, best, best_cost, limit, count, deadline)
    if printed is None:
        return _Result("unknown", reason="the solver timed out before a state that re-checks "
                                         "was printed")
    full, cost = printed
    full, cost = _keep_unneeded(prob, full, cost)
    status = "optimal" if proven and cost - lower <= prob.tolerance(cost) else "feasible"
    changed = prob.changed(full)
    lb = lower if proven else None
    if prob.metric == "l0":
        lb = Fraction(count) if count_proved else None
    reason = ""
    if status == "feasible":
        reason = ("timed out before the lower bound met the cost" if deadline.expired() or not proven
                  else "the printed state is further from the bound than the tolerance")
    return _Result(status, full, cost, lb, len(changed) if prob.metric == "l0" else count,
                   changed, reason, _signature(prob, full))


SNAP = Fraction(1, 10 ** 6)


def _snap(prob: Problem, cand: dict) -> dict:
    """HiGHS's optimum moved onto the requirements: its float tolerances leave it a little
    outside, below the optimum by more than the linear tolerance allows, so the shortest
    re-checking rounding within 1e-6 of its cost is the candidate (the proof that follows
    bisects down from there if it is not within the tolerance)."""
    c = prob.cost_of(cand)
    got = printable(prob, cand, c + max(prob.tolerance(c), SNAP * (1 + abs(c))))
    return cand if got is None else {v: got[0][v] for v in prob.free}


def _keep_unneeded(prob: Problem, full: dict, cost):
    """No sideways moves: each changed variable whose own value still re-checks, at no
    greater cost, is put back (a local optimiser moves what linf or l2 leave free)."""
    changed = prob.changed(full)
    if len(changed) < 2:
        return full, cost
    for v in sorted(changed, key=lambda v: abs(Fraction(full[v]) - Fraction(prob.state[v]))
                    if prob.spec.variables[v].type.numeric else 0):
        vals = {x: full[x] for x in prob.free}
        vals[v] = prob.state[v]
        c = prob.cost_of(vals)
        if c <= cost:
            trial = prob.full(vals)
            if verified(prob.env, trial, prob.requirements):
                full, cost = trial, c
    return full, cost


def _min_count(prob: Problem, search: Search, best: dict):
    """The least number of changed variables (l0), proved by an unsat check below it."""
    count = prob.count_of(best)
    while count > 0:
        r = search.check(count_at_most=count - 1)
        if r == UNSAT:
            return best, count, True
        if r == UNKNOWN:
            return best, count, False
        best = search.model_vals
        count = prob.count_of(best)
    return best, count, True


SHORT = 4                      # digits tried by rounding before a grid search (linear)
GRID = (1, 2, 3, 4, 5, 6)


def _print(prob, search, best, best_cost, limit, count, deadline):
    """A printed state within `limit` that re-checks: the best assignment rounded to the
    fewest decimals (a few, then up to the float nearest it); for linear questions else a
    state on a decimal grid found by the solver (a vertex optimum needs its numbers moved
    together); else an exact model under the limit, else a model kept off every boundary."""
    slack = limit if limit != math.inf else math.inf
    vals = _undust(prob, best, limit - best_cost if limit != math.inf else 0)
    got = printable(prob, vals, slack, count=count, max_digits=SHORT)
    if got is not None or deadline.expired():
        return got
    got = printable(prob, vals, slack, count=count)
    if got is not None or deadline.expired():
        return got
    if prob.linear and limit != math.inf:
        got = _grid(prob, search, prob.changed(vals), limit, count, deadline)
        if got is not None or deadline.expired():
            return got
    target = limit if limit != math.inf else best_cost
    if search.check(objective_at_most=target, count_at_most=count) == SAT:
        got = printable(prob, search.model_vals, slack, count=count)
        if got is not None:
            return got
    for eps in (Fraction(1, 10 ** 9), Fraction(1, 10 ** 6), Fraction(1, 10 ** 3)):
        if deadline.expired():
            return None
        inner = Search(prob, deadline, held=search.held, extra=_interior(prob, eps))
        r = inner.check(objective_at_most=target, count_at_most=count)
        search.checks += inner.checks
        if r == SAT:
            got = printable(prob, inner.model_vals, slack, count=count)
            if got is not None:
                return got
    return None


def _grid(prob, search, moved, limit, count, deadline):
    """A state whose moved numbers are decimals of a few digits, strictly inside every
    requirement, within the cost limit: asked of the solver with integer grid steps."""
    from ..ir import INT, REAL, Node, aux, cmp, const
    moved = [v for v in moved if prob.spec.variables[v].type.kind == "real"]
    if not moved:
        return None
    held = [v for v in prob.free if v not in moved]
    inside = _interior(prob, Fraction(1, 10 ** 9))
    from .milp import milp_grid
    for d in GRID:                                # HiGHS first: a small MILP per grid
        if deadline.expired():
            return None
        vals = milp_grid(prob, search, moved, held, limit, d, inside, deadline)
        if vals is not None:
            got = printable(prob, vals, limit, count=count, max_digits=d)
            if got is not None:
                return got
    for d in GRID:                                # else z3, with integer grid steps
        if deadline.expired():
            return None
        scale = const(float(10 ** d))
        grid = [cmp("eq", Node("mul", (prob.low.var(v), scale), None, REAL),
                    Node("to_real", (aux(f"cf.grid.{v}", INT),), None, REAL)) for v in moved]
        s = Search(prob, deadline.part(0.25), held=held, extra=inside + grid)
        r = s.check(objective_at_most=limit, count_at_most=count)
        search.checks += s.checks
        if r == SAT:
            got = printable(prob, {v: s.model_vals[v] for v in prob.free}, limit, count=count,
                            max_digits=d)
            if got is not None:
                return got
    return None


def _undust(prob: Problem, vals: dict, slack) -> dict:
    """vals with each number moved by no more than it costs within the slack kept at its
    value (solvers leave such dust; people should not see it)."""
    out = dict(vals)
    budget = Fraction(slack) if slack else Fraction(0)
    for v in prob.numeric:
        d = abs(Fraction(vals[v]) - Fraction(prob.state[v])) * prob.cost.weight[v]
        if 0 < d <= max(budget, Fraction(1, 10 ** 9)):
            out[v] = prob.state[v]
            budget -= d
    return out


def _interior(prob: Problem, eps: Fraction):
    """Conditions keeping every atom of the requirements eps inside its boundary."""
    from ..ir import cmp, const
    out = []
    for c in prob.requirements:
        m = prob.low.margin(prob.spec.constraints[c].holds)
        out.append(cmp("ge", m, const(float(eps))))
    return out


# alternatives -------------------------------------------------------------------------------
def _signature(prob: Problem, state: dict) -> tuple:
    """Which alternative of each disjunction in the requirements holds in state."""
    from ..backends.exact import holds_exactly
    sig = []
    for c in prob.requirements:
        n = nnf(prob.spec.constraints[c].holds)
        for node in iter_nodes(n):
            if node.op == "or":
                sig.append(tuple(bool(holds_exactly(prob.low.prepare(a), state)) for a in node.args))
    return tuple(sig)


def _disjunct_choices(prob: Problem) -> list[list]:
    """One list of IR conditions per way of choosing an alternative of each top-level
    disjunction of the requirements (at most 16 ways)."""
    options = []
    for c in prob.requirements:
        n = nnf(prob.spec.constraints[c].holds)
        for part in (n.args if n.op == "and" else (n,)):
            if part.op == "or":
                options.append([prob.low.prepare(a) for a in part.args])
    combos = list(itertools.islice(itertools.product(*options), 17))
    return [list(x) for x in combos] if len(combos) <= 16 and options else [[]]


def alternatives(prob: Problem, main: _Result, k: int, deadline: Deadline, stats: _Stats,
                 multistart: int) -> list[_Result]:
    """Up to k-1 further answers: the optima of other regions (variables held at their
    values x alternatives chosen), cheapest first, each proved optimal in its region and
    genuinely different (its own moved variables or alternative; an answer equal to one
    already given, or that moves a variable its region does not need, is not another)."""
    free = list(prob.free)
    if len(free) > MAX_REGION_VARS:
        subsets = [tuple(v for v in free if v != w) for w in free]
    else:
        subsets = [s for r in range(len(free) - 1, -1, -1) for s in itertools.combinations(free, r)]
    seen = {(main.changed, main.signature)}
    found: list[_Result] = []
    for choice in _disjunct_choices(prob):
        for keep_free in [tuple(free)] + subsets:
            if deadline.expired():
                break
            held = tuple(v for v in free if v not in keep_free)
            if not choice and not held:
                continue
            res = solve(prob, held, deadline, stats, multistart, extra=choice)
            if res.status not in ("optimal", "feasible") or res.state is None:
                continue
            if set(res.changed) != set(keep_free) and keep_free != tuple(free):
                continue                 # the region's optimum does not use all it may move
            key = (res.changed, res.signature)
            if key in seen:
                continue
            seen.add(key)
            found.append(res)
    found.sort(key=lambda r: (r.cost if r.cost is not None else math.inf))
    return found[:k - 1]


# answers --------------------------------------------------------------------------------------
def _float(f: Fraction | None, down: bool = False):
    if f is None:
        return None
    x = float(f)
    if down and Fraction(x) > f:
        x = math.nextafter(x, -math.inf)
    return x


def _changes(base: dict, full: dict | None) -> dict:
    if full is None:
        return {}
    return {v: {"from": base.get(v), "to": full[v]} for v in full if full[v] != base.get(v)}


def _alt(res: _Result, base: dict, metric: str) -> Alternative:
    a = Alternative(res.status, _float(res.cost), _float(res.lower_bound, down=True),
                    _changes(base, res.state), res.state, _exact(res.cost), _exact(res.lower_bound))
    if metric == "l0" and res.state is not None:
        a.cost = float(len(res.changed))
        a.cost_exact = str(len(res.changed))
    return a


def _exact(f: Fraction | None) -> str | None:
    """An exact rational as "p/q" (or "p"), for JSON beside its float."""
    return None if f is None else str(Fraction(f))


def _answer(env, target, metric, main: _Result, base: dict, alts: list[_Result], cores, stats,
            text) -> CounterfactualAnswer:
    a = _alt(main, base, metric)
    if text is None:
        text = _text(target, main, a, cores)
    alternatives = [_alt(r, base, metric) for r in alts]
    return CounterfactualAnswer(target, metric, main.status, a.cost, a.lower_bound, a.changes, a.state,
                                list(cores), alternatives, text, main.reason, [], stats.to_json(),
                                a.cost_exact, a.lower_bound_exact)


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


__all__ = ["counterfactual", "solve", "METRICS", "conj"]
