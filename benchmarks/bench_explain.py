"""Latency of the explanation queries on the construction envelope, side by side with a
naive baseline measured in the same run.

    python benchmarks/bench_explain.py [--n 200] [--seed 7]

Ours: the envelope's cached incremental z3 solver (push/pop, assumption literals, unsat
cores), MARCO for cores, z3 Optimize / IPOPT seeds plus one proof check for
counterfactuals. Naive: a fresh z3 solver for every check, deletion without core
trimming, subset enumeration by size for cores, and distance bisection for
counterfactuals (as MACE does). Targets: why / why-not without cores <= 1 ms; cores and
sufficient reasons <= 50 ms median; certified counterfactual <= 100 ms median and
<= 500 ms p95 over states where the target is not permitted."""
from __future__ import annotations

import argparse
import itertools
import math
import random
import statistics
import sys
import time
from fractions import Fraction
from pathlib import Path

import z3

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "src"))

import certexplain                                   # noqa: E402
from certexplain.explain import blocking_cores, sufficient_reason, why, why_not   # noqa: E402
from certexplain.explain.counterfactual import counterfactual, tolerance   # noqa: E402


def random_state(rnd: random.Random, close: bool) -> dict:
    rx, ry = rnd.uniform(-5, 5), rnd.uniform(-5, 5)
    r = rnd.uniform(0.0, 1.45) if close else rnd.uniform(0, 6)
    a = rnd.uniform(0, 2 * math.pi)
    return {"human.x": round(rx + r * math.cos(a), 3), "human.y": round(ry + r * math.sin(a), 3),
            "human.side": rnd.choice(["left", "right", "front", "back"]),
            "human.guiding": rnd.random() < 0.3,
            "robot.x": round(rx, 3), "robot.y": round(ry, 3),
            "robot.speed": rnd.choice([0.1, 0.25, 0.8, 1.2]), "robot.load": 350.0,
            "env.visibility": rnd.choice([0.3, 0.45, 0.52, 0.65, 0.8, 0.95]),
            "env.occluder": "none", "env.occluder_zone": "none", "env.occluder_near": "none"}


# -- the naive baseline: a fresh solver per check ---------------------------------------
class _Terms:
    """The envelope's z3 terms (the engines' own encoding), with the side conditions of the
    terms taken so far, for baselines that build their own solvers."""

    def __init__(self, env):
        self.e = env.encoding("exact")
        self.axioms: list = []
        self.behaviour_consts = {b: self.e.behaviour(b) for b in env.behaviours}
        self.vars = {v: self.e.var(v) for v in env.spec.variables}

    def _t(self, t):
        self.axioms += [x for x in t.sides if not any(x.eq(y) for y in self.axioms)]
        return t.term

    def holds(self, c):
        return self._t(self.e.holds(c))

    def decision_of(self, c):
        return self._t(self.e.decision_of(c))

    def value(self, v, x):
        return self.e.value(v, x)

    def pin(self, state, names=None):
        return self.e.pin(state, list(state) if names is None else names)

    def domain(self):
        return list(self.e.domain)


_TERMS: dict = {}


def terms(env) -> _Terms:
    if id(env) not in _TERMS:
        _TERMS[id(env)] = _Terms(env)
    return _TERMS[id(env)]


def fresh_check(env, formulas) -> z3.CheckSatResult:
    s = z3.Solver()
    s.add(*terms(env).axioms, *terms(env).domain(), *formulas)
    return s.check()


def naive_sufficient(env, state, candidate, behaviour) -> dict:
    enc = terms(env)
    goal = enc.decision_of(candidate) != enc.behaviour_consts[behaviour]
    keep = list(env.spec.variables)
    i = 0
    while i < len(keep):
        trial = keep[:i] + keep[i + 1:]
        if fresh_check(env, [goal, *enc.pin(state, trial)]) == z3.unsat:
            keep = trial
        else:
            i += 1
    return {v: state[v] for v in keep}


def naive_cores(env, state, behaviour) -> list:
    enc = terms(env)
    reqs = list(env.spec.behaviours[behaviour].requires)
    fixed = [v for v, var in env.spec.variables.items() if not var.actionable]
    pins = enc.pin(state, fixed)
    cores = []
    for k in range(1, len(reqs) + 1):
        for sub in itertools.combinations(reqs, k):
            if any(set(c) <= set(sub) for c in cores):
                continue
            if fresh_check(env, [*pins, *(enc.holds(c) for c in sub)]) == z3.unsat:
                cores.append(sub)
    return cores


def naive_why(env, state) -> str:
    """The decision from z3 with every reading pinned, in a fresh solver."""
    enc = terms(env)
    decision = enc.decision_of(env.spec.nominal)
    s = z3.Solver()
    s.add(*enc.axioms, *enc.pin(state))
    s.check()
    return str(s.model().eval(decision, model_completion=True))


def naive_why_not(env, state, behaviour) -> list:
    """Each requirement's truth from z3 in a fresh solver (no cores)."""
    enc = terms(env)
    out = []
    for c in env.spec.behaviours[behaviour].requires:
        f = enc.holds(c)
        s = z3.Solver()
        s.add(*enc.axioms, *enc.pin(state, sorted(env.spec.constraints[c].variables)), z3.Not(f))
        if s.check() != z3.unsat:
            out.append(c)
    return out


def naive_counterfactual(env, state, target):
    """Distance bisection with a fresh solver per step (MACE-style), l1 metric."""
    enc = terms(env)
    free = [v for v, var in env.spec.variables.items() if var.actionable]
    fixed = [v for v in env.spec.variables if v not in free]
    base = [*enc.pin(state, fixed), *(enc.holds(c) for c in env.spec.behaviours[target].requires)]
    parts = []
    for v in free:
        var = env.spec.variables[v]
        x, x0 = enc.vars[v], enc.value(v, state[v])
        w = z3.RealVal(str(Fraction(var.cost)))
        parts.append(w * z3.If(x >= x0, x - x0, x0 - x) if var.type.numeric else z3.If(x != x0, w, 0))
    cost = z3.Sum(parts)
    if fresh_check(env, base) != z3.sat:
        return "infeasible", None
    lo, hi = Fraction(0), Fraction(sum(2 * (env.spec.variables[v].range[1] - env.spec.variables[v].range[0])
                                       * env.spec.variables[v].cost if env.spec.variables[v].range else
                                       env.spec.variables[v].cost for v in free))
    while hi - lo > tolerance(hi):
        mid = (lo + hi) / 2
        if fresh_check(env, [*base, cost <= z3.RealVal(str(mid))]) == z3.sat:
            hi = mid
        else:
            lo = mid
    return "optimal", float(hi)


# -- timing -------------------------------------------------------------------------------
def timed(fn, items) -> list[float]:
    out = []
    for it in items:
        t = time.perf_counter()
        fn(it)
        out.append((time.perf_counter() - t) * 1000)
    return out


def pct(xs, p) -> float:
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(round(p / 100 * (len(xs) - 1))))]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=200, help="blocked states for the counterfactual rows")
    ap.add_argument("--seed", type=int, default=7)
    args = ap.parse_args(argv)
    env = certexplain.load(ROOT / "tests" / "envelopes" / "construction.toml")   # exact, as the naive baseline
    rnd = random.Random(args.seed)
    mixed = [random_state(rnd, rnd.random() < 0.5) for _ in range(max(50, args.n // 2))]
    blocked = []
    while len(blocked) < args.n:
        s = random_state(rnd, True)
        if not env.permitted("continue", s):
            blocked.append(s)
    why(env, mixed[0]); why_not(env, mixed[0], "manual_follow"); counterfactual(env, blocked[0], "continue")
    naive_counterfactual(env, blocked[0], "continue")

    rows = []

    def row(name, ours, naive, target):
        rows.append((name, statistics.median(ours), pct(ours, 95),
                     statistics.median(naive) if naive else None, pct(naive, 95) if naive else None, target))

    row("why (no sufficient reason)", timed(lambda s: why(env, s, sufficient=False), mixed),
        timed(lambda s: naive_why(env, s), mixed), "<= 1 ms")
    row("why-not continue (no cores)", timed(lambda s: why_not(env, s, "continue", cores=False), mixed),
        timed(lambda s: naive_why_not(env, s, "continue"), mixed), "<= 1 ms")
    d = {id(s): env.decide(s) for s in mixed}
    row("sufficient reason", timed(lambda s: sufficient_reason(env, s, "continue", d[id(s)].behaviour), mixed),
        timed(lambda s: naive_sufficient(env, s, "continue", d[id(s)].behaviour), mixed), "<= 50 ms median")
    row("blocking cores (manual_follow)", timed(lambda s: blocking_cores(env, s, "manual_follow"), mixed),
        timed(lambda s: naive_cores(env, s, "manual_follow"), mixed), "<= 50 ms median")
    statuses = []

    def ours_cf(s):
        statuses.append(counterfactual(env, s, "continue").status)
    ours = timed(ours_cf, blocked)
    naive = timed(lambda s: naive_counterfactual(env, s, "continue"), blocked)
    row(f"counterfactual l1 to continue (all {args.n} blocked)", ours, naive,
        "<= 100 ms median, <= 500 ms p95")
    reach = [i for i, st in enumerate(statuses) if st in ("optimal", "feasible")]
    if reach:
        row(f"  of which reachable ({len(reach)}, certified optimum)", [ours[i] for i in reach],
            [naive[i] for i in reach], "")
    stuck = [i for i, st in enumerate(statuses) if st == "infeasible"]
    if stuck:
        row(f"  of which infeasible ({len(stuck)}; ours adds all cores)", [ours[i] for i in stuck],
            [naive[i] for i in stuck], "")
    counts = {k: statuses.count(k) for k in sorted(set(statuses))}
    follow = []
    while len(follow) < 20:                  # mixed real/enum/bool: manual_follow reachable
        s = dict(random_state(rnd, rnd.random() < 0.5), **{"robot.speed": 0.2})
        s["env.visibility"] = max(s["env.visibility"], 0.3)
        if not env.permitted("manual_follow", s):
            follow.append(s)
    row("counterfactual l1 to manual_follow (20, x/y/side/guiding)",
        timed(lambda s: counterfactual(env, s, "manual_follow"), follow),
        timed(lambda s: naive_counterfactual(env, s, "manual_follow"), follow), "")

    print(f"certexplain explanation latency, {env.id} ({len(mixed)} mixed states, {args.n} blocked)")
    print(f"{'query':52} {'median ms':>10} {'p95 ms':>9} {'naive med':>10} {'naive p95':>10} {'ratio':>7}  target")
    for name, med, p95, nmed, np95, target in rows:
        ratio = f"{nmed / med:6.1f}x" if nmed else "     -"
        nm = f"{nmed:10.2f}" if nmed else f"{'-':>10}"
        n9 = f"{np95:10.2f}" if np95 else f"{'-':>10}"
        print(f"{name:52} {med:10.3f} {p95:9.3f} {nm} {n9} {ratio:>7}  {target}")
    print("counterfactual statuses:", ", ".join(f"{k} {v}" for k, v in counts.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
