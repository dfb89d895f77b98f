"""Blocking cores: every subset-minimal set of a behaviour's requirements that no change of
the actionable variables can satisfy (non-actionable readings pinned, ranges respected).

Enumerated MARCO-style (Liffiton et al.): a map solver over one Boolean per requirement
proposes seeds not yet covered; satisfiable seeds are grown to maximal satisfiable subsets
and blocked downwards, unsatisfiable ones shrunk (by deletion, using z3's unsat cores) to
minimal unsatisfiable subsets and blocked upwards. Subset checks run on the envelope's
incremental solver under assumption literals."""
from __future__ import annotations

from dataclasses import dataclass

import z3

from .context import Context, Deadline, check


@dataclass
class Cores:
    """The result of a core enumeration. `complete` is False on timeout (then `cores` may
    miss some); `fail_safe` are constraints blocked because they read a bad reading."""
    cores: list[tuple[str, ...]]
    complete: bool
    fail_safe: tuple[str, ...] = ()


def pinned_scope(ctx: Context, state: dict, constraints) -> tuple[list[str], dict[str, str]]:
    """Non-actionable variables the constraints read (to pin) and their bad readings."""
    names = [v for v in ctx.reads(constraints) if not ctx.spec.variables[v].actionable]
    bad = ctx.bad_readings(state, names)
    return [v for v in names if v not in bad], bad


def blocking_cores(env, state: dict, behaviour: str, *, timeout: float | None = 5.0) -> Cores:
    """All blocking cores of `behaviour` in `state` (each tuple in spec order)."""
    ctx = Context.of(env)
    reqs = ctx.requirements(behaviour)
    pins, bad = pinned_scope(ctx, state, reqs)
    fail_safe = tuple(c for c in reqs if ctx.spec.constraints[c].variables & bad.keys())
    rest = [c for c in reqs if c not in fail_safe]
    s = ctx.solver
    s.push()
    try:
        s.add(*ctx.pin(state, pins))
        cores, complete = marco(ctx, rest, Deadline(timeout))
    finally:
        s.pop()
    found = [(c,) for c in fail_safe] + cores
    order = {c: i for i, c in enumerate(reqs)}
    found = sorted({tuple(sorted(x, key=order.__getitem__)) for x in found},
                   key=lambda x: (len(x), [order[c] for c in x]))
    return Cores(found, complete, fail_safe)


def marco(ctx: Context, constraints: list[str], deadline: Deadline) -> tuple[list[tuple[str, ...]], bool]:
    """MUS enumeration over the given constraints on ctx.solver (facts already pushed)."""
    s, lit = ctx.solver, ctx.req
    if not constraints:
        return [], True
    r = check(s, deadline, *(lit[c] for c in constraints))
    if r == z3.sat:
        return [], True                  # the whole set is satisfiable: no core at all
    if r == z3.unknown:
        return [], False
    first_core = _core(s, constraints)
    pick = {c: z3.Bool(f"marco!{c}") for c in constraints}
    m = z3.Solver()
    cores: list[tuple[str, ...]] = []
    seed: list[str] | None = list(constraints)
    known_unsat = first_core
    while True:
        if seed is None:
            if m.check() != z3.sat:
                return cores, True
            model = m.model()
            seed = [c for c in constraints if not z3.is_false(model.eval(pick[c]))]
            known_unsat = None
        if known_unsat is None:
            r = check(s, deadline, *(lit[c] for c in seed))
            if r == z3.unknown:
                return cores, False
            if r == z3.sat:
                mss = _grow(ctx, seed, constraints, deadline)
                if mss is None:
                    return cores, False
                m.add(z3.Or([pick[c] for c in constraints if c not in mss]))
                seed = None
                continue
            known_unsat = _core(s, seed)
        mus = _shrink(ctx, known_unsat, deadline)
        if mus is None:
            return cores, False
        cores.append(tuple(mus))
        m.add(z3.Or([z3.Not(pick[c]) for c in mus]))
        seed = None


def _core(s: z3.Solver, seed: list[str]) -> list[str]:
    names = {str(x) for x in s.unsat_core()}
    return [c for c in seed if f"req!{c}" in names]


def _grow(ctx: Context, seed: list[str], constraints: list[str], deadline: Deadline):
    """A maximal satisfiable superset of seed (None on timeout)."""
    s, lit = ctx.solver, ctx.req
    out = list(seed)
    for c in constraints:
        if c in out:
            continue
        r = check(s, deadline, *(lit[x] for x in out + [c]))
        if r == z3.unknown:
            return None
        if r == z3.sat:
            out.append(c)
    return set(out)


def _shrink(ctx: Context, unsat: list[str], deadline: Deadline):
    """A minimal unsatisfiable subset of an unsatisfiable set (deletion with core trimming)."""
    s, lit = ctx.solver, ctx.req
    keep = list(unsat)
    i = 0
    while i < len(keep):
        trial = keep[:i] + keep[i + 1:]
        r = check(s, deadline, *(lit[x] for x in trial))
        if r == z3.unknown:
            return None
        if r == z3.unsat:
            core = set(_core(s, trial))
            keep = [x for x in trial if x in core]
        else:
            i += 1
    return keep
