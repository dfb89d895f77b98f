"""resume_at: the earliest time a behaviour can be chosen if the readings stay as they are.

A copy of the controller runs on from the tick's memory, the same generated step and the
same readings, ticking as early as [time] dt allows: every dt_min seconds while what
counts ticks (previous_decision, rate) settles, and otherwise straight to the next timer
threshold (a held_for's start + T, a within's or earlier's last + T), landing on it exactly when
intervals in dt can. Once no threshold lies ahead and the count-driven memory has settled,
nothing more can change with the readings fixed: the answer is then None (never). The same
holds once the longest window has passed since the tick (every window then sees only these
readings) and the count-driven memory has had its ticks to settle: the run stops there too,
so a condition that keeps re-stamping a window (a `within` whose C holds at every tick)
costs a few hundred ticks, not the limit."""
from __future__ import annotations

import math

LIMIT = 100_000          # simulated ticks at most


def durations(env) -> dict[int, float]:
    """Each operator's T in seconds (held_for / within / earlier)."""
    from ..ir.passes.temporal import durations as _d
    params = {p.name: p.value for p in env.original.parameters.values()}
    out = {}
    for op in env.temporal.operators:
        if op.duration is not None:
            out[op.index] = next(v for n, v in _d(op.node, params) if n is op.node)
    return out


def thresholds(env, memory: dict, T: dict[int, float]) -> list[float]:
    """Times at which a timer changes by itself (readings fixed), computed as the runtime
    compares them (the first float at which the comparison flips)."""
    out = []
    for op in env.temporal.controller_operators:
        cell = lambda f: memory[op.cells[f].name]
        if op.kind == "held_for" and cell("run"):
            out.append(_first(cell("start"), T[op.index], strict=False))
        elif op.kind in ("within", "earlier"):
            if cell("seen"):
                out.append(_first(cell("last"), T[op.index], strict=True))
            if cell("unknown"):
                out.append(_first(cell("last_unknown"), T[op.index], strict=True))
    return out


def _first(start: float, T: float, strict: bool) -> float:
    """The least float x with x - start >= T (strict: > T) as float64 computes it."""
    x = start + T
    for _ in range(64):
        d = x - start
        if (d > T) if strict else (d >= T):
            break
        x = math.nextafter(x, math.inf)
    return x


def resume_at(env, tick, behaviour: str) -> float | None:
    """See the module doc; `tick` is a temporal.envelope.Tick."""
    req = env.spec.behaviours[env.check_behaviour(behaviour)].requires
    idx = [env.constraint_ids.index(c) for c in req]

    def permitted(d) -> bool:
        return all(d.values[i] >= 0 for i in idx)

    if permitted(tick.decision):
        return tick.time
    memory = tick.after
    names = env._cell_names
    mem = dict(zip(names, memory))
    if not mem["clock.started"]:
        return None
    tau = mem["clock.last"]
    lo, hi = env.temporal.dt
    T = durations(env)
    settle_n = len(env.spec.behaviours) + len(env.temporal.operators) + 3
    settle = 0
    request = tick.decision.request
    readings = tick.readings
    horizon = tau + max(T.values(), default=0.0) + (settle_n + 2) * hi
    for _ in range(LIMIT):
        if tau > horizon:
            return None
        ahead = [x for x in thresholds(env, mem, T) if x > tau]
        nxt = min(ahead) if ahead else None
        if nxt is None and settle >= settle_n:
            return None
        if nxt is not None and tau + lo <= nxt <= tau + hi:
            new = nxt                                # land on the threshold itself
        elif nxt is None or settle < settle_n or nxt - tau <= lo:
            new = tau + lo
        else:
            gap = nxt - tau
            n = math.ceil(gap / hi)
            new = nxt if n == 1 else tau + (gap / n if gap / n >= lo else lo)
        tk = env.tick({**readings, "t": new}, memory, request)
        crossed = nxt is not None and new >= nxt
        tau, memory = new, tk.after
        mem = dict(zip(names, memory))
        if tk.okt and permitted(tk.decision):
            return new
        settle = 0 if crossed else settle + 1
    return None


def settled(env, tick, behaviour: str) -> tuple[dict, float]:
    """(a memory, a time) at which readings held still long enough have settled every
    timer: each held_for's run has gone on past its T, each within's and earlier's window
    has seen nothing, the clock ticks at dt_min, a rate's last sample is this tick's and
    previous_decision is `behaviour`. The instantiation there is what a change of the
    readings must satisfy for waiting to bring `behaviour` back (a model only: every
    answer from it is replayed on the controller, `change_and_wait`)."""
    T = durations(env)
    lo = env.temporal.dt[0]
    now = tick.time if tick.time is not None else 0.0
    at = now + max(T.values(), default=0.0) + max(lo, 1e-3) * 4 + 1.0
    after = dict(zip(env._cell_names, tick.after))
    mem = dict(after)
    mem["clock.started"], mem["clock.last"] = True, at - max(lo, 1e-3)
    for op in env.temporal.controller_operators:
        c = {f: cell.name for f, cell in op.cells.items()}
        if op.kind == "held_for":
            mem.update({c["run"]: True, c["start"]: at - T[op.index] - 1.0, c["tainted"]: False,
                        c["unknown"]: False})
        elif op.kind in ("within", "earlier"):
            mem.update({c["seen"]: False, c["last"]: 0.0, c["unknown"]: False,
                        c["last_unknown"]: 0.0, c["pending"]: False})
        elif after[c["valid"]]:
            mem[c["time"]] = at - max(lo, 1e-3)
    if "previous_decision" in mem:
        mem["previous_decision"] = behaviour
    return mem, at


__all__ = ["resume_at", "thresholds", "settled"]
