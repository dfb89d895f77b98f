"""IPOPT (through casadi) for counterfactuals over smooth nonlinear requirements: the l2
metric, and fast near-optimal seeds for l1/linf/l0 where z3's Optimize does not apply.

IPOPT answers are only candidates: each is rounded outward, re-checked by the runtime
evaluator and z3 (rounding.printable), and its optimality proved by z3 in the caller.
One NLP is built per (target, metric, discrete assignment) and cached on the envelope's
context; the pinned readings and the starting state are NLP parameters, so a new
question costs only the IPOPT solves. The feasible set (e.g. outside a disc) is often
not convex, so IPOPT is started from several points: the state itself, the solver's
model, and moves along each free axis."""
from __future__ import annotations

import itertools
import math
import weakref
from fractions import Fraction

import casadi as ca
import numpy as np

from ..backends.casadi_backend import CasadiTranslator
from ..ir import atoms
from .rounding import printable

MAX_COMBOS = 64
_OPTS = {"ipopt.print_level": 0, "print_time": 0, "ipopt.sb": "yes", "ipopt.max_iter": 200,
         "ipopt.max_wall_time": 0.25,
         "ipopt.tol": 1e-10, "ipopt.constr_viol_tol": 1e-10,
         "show_eval_warnings": False}


def _constant(m):
    """A float when the margin does not depend on any symbol, else the SX itself."""
    if isinstance(m, (int, float, bool)):
        return float(m)
    sx = ca.SX(m)
    if sx.is_constant():
        return float(ca.evalf(sx))
    return sx


class _NLP:
    """One cached NLP: free numeric variables (+ l1/linf slacks), pinned numeric parameters."""

    def __init__(self, prob, fixed: dict):
        spec = prob.spec
        self.free = prob.numeric
        self.params = [v for v in prob.pinned if spec.variables[v].type.numeric]
        n = len(self.free)
        x = ca.SX.sym("x", n)
        p = ca.SX.sym("p", len(self.params) + n)
        symbols = {v: x[i] for i, v in enumerate(self.free)}
        symbols.update({v: p[i] for i, v in enumerate(self.params)})
        enc = CasadiTranslator(spec, symbols, fixed)
        x0 = p[len(self.params):]
        w = np.array([float(prob.cost.weight[v]) for v in self.free])
        g, self.constant_ok = [], True
        for c in prob.requirements:
            for atom in atoms(spec.constraints[c].holds):
                m = _constant(enc.walk(prob.low.margin(atom)))
                if isinstance(m, float):
                    if m < 0:
                        self.constant_ok = False
                    continue
                g.append(m)
        delta = x - x0
        metric = prob.metric
        extra_x, lbx_extra, g_extra = [], [], []
        if metric in ("l1", "l0"):
            t = ca.SX.sym("t", n)
            f = ca.dot(ca.DM(w), t)
            g_extra = [t - delta, t + delta]
            extra_x, lbx_extra = [t], [0.0] * n
        elif metric == "linf":
            t = ca.SX.sym("t", 1)
            f = t
            g_extra = [t - w * delta, t + w * delta]
            extra_x, lbx_extra = [t], [0.0]
        else:
            f = ca.sumsqr(w * delta)
        self.n_extra = len(lbx_extra)
        self.ng = len(g) + sum(int(e.shape[0]) for e in g_extra)
        self.ok = self.constant_ok and bool(g)
        if not self.ok:
            return
        allx = ca.vertcat(x, *extra_x)
        self.solver = ca.nlpsol("cf", "ipopt", {"x": allx, "p": p, "f": f,
                                                "g": ca.vertcat(*g, *g_extra)}, _OPTS)
        lo = [spec.variables[v].range[0] for v in self.free]
        hi = [spec.variables[v].range[1] for v in self.free]
        self.lbx = lo + lbx_extra
        self.ubx = hi + [ca.inf] * self.n_extra

    def solve(self, start: list[float], pvals: list[float], held=(), seconds: float = math.inf):
        n = len(self.free)
        x0 = np.array(pvals[len(self.params):])
        lbx, ubx = list(self.lbx), list(self.ubx)
        start = list(start)
        for i in held:
            lbx[i] = ubx[i] = start[i] = float(x0[i])
        d = np.abs(np.array(start) - x0)
        guess = start + (list(d) if self.n_extra == n else [float(d.max())] * self.n_extra)
        if seconds <= 0:
            return None
        r = self.solver(x0=guess, p=pvals, lbg=0.0, ubg=ca.inf, lbx=lbx, ubx=ubx)
        if not self.solver.stats().get("success"):
            return None
        return [float(v) for v in r["x"].full().ravel()[:n]]


_CACHE: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def nlp_seed(prob, held: set, deadline, multistart: int = 4, start: dict | None = None,
             count: int | None = None):
    """(assignment, tight): a re-checked, rounded near-optimal assignment of prob.free with
    the `held` variables at their values; tight when it is within the tolerance of IPOPT's
    local optimum (integers relaxed by IPOPT and rounded may not be); (None, False) when
    none is found."""
    if not prob.numeric:
        return None, False
    found = []
    _seed_into(prob, set(held), deadline, multistart, start, found)
    ranked = sorted(found, key=lambda t: (t[0], t[1]))[:3]
    for limit in ("tight", "loose"):
        for c, _, vals in ranked:
            if deadline.expired():
                return None, False
            got = printable(prob, vals, c + _slack(c) if limit == "tight" else math.inf,
                            count=count)
            if got is not None:
                full = got[0]
                return {v: (Fraction(full[v]) if v in prob.numeric else full[v])
                        for v in prob.free}, limit == "tight"
    return None, False


def _seed_into(prob, frozen: set, deadline, multistart, start, found: list) -> None:
    """IPOPT solutions with the `frozen` variables held at their values, into `found`."""
    spec = prob.spec
    pinned_disc = {v: prob.state[v] for v in prob.pinned if not spec.variables[v].type.numeric}
    domains = [(prob.state[v],) if v in frozen else spec.variables[v].domain for v in prob.discrete]
    combos = list(itertools.product(*domains)) if prob.discrete else [()]
    if len(combos) > MAX_COMBOS:
        combos = [tuple(prob.state[v] for v in prob.discrete)]
    cache = _CACHE.setdefault(prob.env, {})
    x0 = [float(prob.state[v]) for v in prob.numeric]
    held = [i for i, v in enumerate(prob.numeric) if v in frozen]
    for combo in combos:
        if deadline.expired():
            break
        fixed = dict(pinned_disc)
        fixed.update(zip(prob.discrete, combo))
        key = (prob.target, prob.metric, tuple(sorted(fixed.items(), key=lambda kv: kv[0])))
        nlp = cache.get(key)
        if nlp is None and key not in cache:
            try:
                nlp = _NLP(prob, fixed)
            except Exception:            # a seed is optional: z3 alone still answers
                nlp = None
            cache[key] = nlp
        if nlp is None or not nlp.ok:
            continue
        pvals = [float(prob.state[v]) for v in nlp.params] + x0
        for s0 in _starts(prob, x0, start, multistart):
            if deadline.expired():
                break
            try:
                sol = nlp.solve(s0, pvals, held, deadline.left())
            except Exception:            # IPOPT failure: try the next start
                sol = None
            if sol is None:
                continue
            vals = dict(zip(prob.numeric, sol))
            vals.update(zip(prob.discrete, combo))
            found.append((prob.cost_of(vals), len(found), vals))


def _slack(c: Fraction) -> Fraction:
    from .problem import tolerance
    return tolerance(c) / 4


def _starts(prob, x0: list[float], start: dict | None, limit: int):
    """Starting points: the state, the z3 model, then +/- moves along each axis."""
    yield [v + 1e-7 for v in x0]          # off the state itself: sqrt is not smooth at 0
    if start is not None:
        yield [float(start[v]) for v in prob.numeric]
    spec = prob.spec
    count = 0
    for i, v in enumerate(prob.numeric):
        lo, hi = spec.variables[v].range
        step = max(1.0, 0.1 * (hi - lo))
        for sign in (1, -1):
            if count >= limit:
                return
            s = list(x0)
            s[i] = min(max(x0[i] + sign * step, lo), hi)
            count += 1
            yield s
