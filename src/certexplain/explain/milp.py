"""The HiGHS candidate of a linear counterfactual: the same question (requirements with the
pinned readings substituted, the cost of ir/passes/cost.py) as a MILP. Only a candidate:
the caller proves its bound exactly with z3 and prints a state that re-checks."""
from __future__ import annotations

import math
from fractions import Fraction

from ..ir.rewrite import nnf

try:                                   # optional: without highspy the z3 path answers alone
    import highspy  # noqa: F401
    HAVE_HIGHS = True
except ImportError:                    # pragma: no cover - exercised only without the wheel
    HAVE_HIGHS = False


def milp_candidate(prob, search, free, held, deadline):
    """("optimal", {var: Fraction or value}) or (status, None) when HiGHS cannot help."""
    if not HAVE_HIGHS or deadline.expired():
        return "unknown", None
    from ..backends.highs import Infeasible, MilpTranslator, NotLinear
    spec = prob.spec
    fixed = {v: prob.state[v] for v in held}
    ranges = {v: spec.variables[v].range for v in free if spec.variables[v].range is not None}
    try:
        t = MilpTranslator(spec, free, ranges)
        t.require(nnf(search.body))
        lin = prob.cost.linear()
        for side in lin.side:
            t.require(nnf(prob.fix(side, fixed)))
        objective = t.objective(prob.fix(lin.body, fixed))
        count = t.objective(prob.fix(prob.cost.count, fixed)) if prob.metric == "l0" else None
    except Infeasible:
        return "infeasible", None
    except (NotLinear, KeyError, ValueError, ZeroDivisionError):
        return "unknown", None
    left = deadline.left()
    seconds = None if left == math.inf else left
    if count is not None:
        status, vals, k = t.solve(count, seconds)
        if status != "optimal":
            return status, None
        left = deadline.left()
        status, vals2, _ = t.solve(objective, None if left == math.inf else left,
                                   bound=count, upper=round(k) + 0.5)
        vals = vals2 if status == "optimal" else vals
    else:
        status, vals, _ = t.solve(objective, seconds)
        if status != "optimal":
            return status, None
    out = {}
    for v in prob.free:
        if v in held:
            out[v] = prob.state[v]
        elif spec.variables[v].type.numeric:
            x = vals[v]
            if spec.variables[v].type.kind == "int":
                x = round(x)
            x0 = prob.state[v]
            out[v] = Fraction(x0) if abs(x - x0) <= 1e-9 * max(1.0, abs(x0)) else Fraction(x)
        else:
            out[v] = vals[v]
    return "optimal", out


def milp_grid(prob, search, moved, held, limit, digits, inside, deadline):
    """A state whose `moved` numbers are multiples of 10^-digits, strictly inside the
    requirements (the `inside` IR conditions), with cost <= limit: one MILP with an integer
    column per moved number (HiGHS). {var: value} with exact decimals, or None."""
    if not HAVE_HIGHS or deadline.expired():
        return None
    from ..backends.highs import Infeasible, MilpTranslator, NotLinear
    spec = prob.spec
    free = [v for v in prob.free if v not in held]
    fixed = {v: prob.state[v] for v in (*prob.pinned, *held)}
    ranges = {v: spec.variables[v].range for v in free if spec.variables[v].range is not None}
    try:
        t = MilpTranslator(spec, free, ranges)
        t.require(nnf(search.body))
        for cond in inside:
            t.require(nnf(prob.fix(cond, fixed)))
        lin = prob.cost.linear()
        for side in lin.side:
            t.require(nnf(prob.fix(side, {v: prob.state[v] for v in held})))
        objective = t.objective(prob.fix(lin.body, {v: prob.state[v] for v in held}))
        scale = 10 ** digits
        for v in moved:
            lo, hi = spec.variables[v].range
            n = t.m.col(math.ceil(lo * scale) - 1, math.floor(hi * scale) + 1, True)
            t.m.row({t.cols[v]: float(scale), n: -1.0}, 0.0, 0.0)
    except Infeasible:
        return None
    except (NotLinear, KeyError, ValueError, ZeroDivisionError):
        return None
    left = deadline.left()
    status, vals, _ = t.solve(({}, 0.0), None if left == math.inf else left,
                              bound=objective, upper=float(limit))
    if status != "optimal":
        return None
    out = {}
    for v in prob.free:
        if v in held:
            out[v] = prob.state[v]
        elif v in moved:
            out[v] = Fraction(round(vals[v] * 10 ** digits), 10 ** digits)
        elif spec.variables[v].type.numeric:
            out[v] = Fraction(prob.state[v]) if abs(vals[v] - prob.state[v]) <= 1e-9 else Fraction(vals[v])
        else:
            out[v] = vals[v]
    return out
