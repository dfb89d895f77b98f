"""Random and hostile readings of an envelope's state (the native agreement tests and the
benchmark): values near the spec's constants and range ends, NaN, +-inf, huge and
subnormal numbers, wrong types, bad enums, missing readings, member lists of 0..max+1
members (bad ids, bad fields), and for a spec with time runs with gaps in and out of dt."""
from __future__ import annotations

import math
import random

from ..ir import iter_nodes

_SPECIALS = [math.nan, math.inf, -math.inf, 1e308, -1e308, 5e-324, -5e-324, 2.2250738585072014e-308,
             0.0, -0.0, 1e-300, 1e300]


def constants(env) -> list[float]:
    """The real constants of the envelope's margins (thresholds the readings meet)."""
    low = env.lowering("exact")
    seen: set = set()
    out = set()
    for c in env.spec.constraints.values():
        for n in iter_nodes(low.margin(c.holds), seen):
            if n.op == "const" and n.type.numeric and not isinstance(n.value, bool):
                out.add(float(n.value))
    return sorted(out)


class Hostile:
    """Draws states of one envelope (seeded: deterministic)."""

    def __init__(self, env, seed: int = 0, bad: float = 0.15):
        self.env = env
        self.rng = random.Random(seed)
        self.bad = bad
        self.consts = constants(env) or [0.0, 1.0]
        self.temporal = getattr(env, "temporal", None)
        self.spec = self.temporal.spec if self.temporal is not None else env.spec

    def real(self, var) -> object:
        r, (lo, hi) = self.rng, (float(var.range[0]), float(var.range[1]))
        p = r.random()
        if p < self.bad * 0.5:
            return r.choice(_SPECIALS + [lo - 1.0, hi + 1.0, math.nextafter(lo, -math.inf),
                                         math.nextafter(hi, math.inf), "1.0", None, True])
        if p < 0.35:
            c = r.choice(self.consts + [lo, hi])
            c = r.choice([c, math.nextafter(c, math.inf), math.nextafter(c, -math.inf), c * (1 + 1e-12),
                          c + 1e-9, -c, c / 2, math.sqrt(abs(c))])
            return c if lo <= c <= hi or r.random() < 0.2 else min(max(c, lo), hi)
        if p < 0.40:
            return r.choice([lo, hi, 0.0, -0.0, 5e-324, int(min(max(0, lo), hi))])
        return lo + (hi - lo) * r.random() if math.isfinite(hi - lo) else r.uniform(-1e6, 1e6)

    def integer(self, var) -> object:
        r, (lo, hi) = self.rng, (int(var.range[0]), int(var.range[1]))
        p = r.random()
        if p < self.bad * 0.5:
            return r.choice([lo - 1, hi + 1, 10 ** 30, float(lo) + 0.5, math.nan, math.inf, True, "3", None])
        if p < 0.2:
            return float(r.randint(lo, hi))
        return r.choice([lo, hi, r.randint(lo, hi), r.randint(lo, hi)])

    def value(self, var) -> object:
        kind, r = var.type.kind, self.rng
        if kind == "real":
            return self.real(var)
        if kind == "int":
            return self.integer(var)
        if kind == "bool":
            return r.choice([True, False]) if r.random() >= self.bad * 0.5 else r.choice([1, 0, None, "true"])
        values = list(var.type.values)
        return r.choice(values) if r.random() >= self.bad * 0.5 else r.choice(["nope", 0, None, values[0].upper()])

    def members(self, coll) -> object:
        r = self.rng
        if r.random() < self.bad * 0.2:
            return r.choice(["x", None, {"id": "a"}, [1, 2]])
        n = r.randint(0, coll.max + (1 if r.random() < self.bad * 0.3 else 0))
        out = []
        for i in range(n):
            m = {}
            if r.random() < 0.8:
                m["id"] = f"m{i}" if r.random() >= self.bad * 0.2 else r.choice(["m0", "", 7])
            for f, var in coll.fields.items():
                if r.random() >= self.bad * 0.2:
                    m[f] = self.value(var)
            out.append(m)
        return out

    def state(self) -> dict:
        """One state (readings and member lists): half of them clean, the others with
        some hostile readings (some left out)."""
        r, s = self.rng, {}
        keep = self.bad
        self.bad = 0.0 if r.random() < 0.5 else keep * 2
        try:
            return self._state(r, s)
        finally:
            self.bad = keep

    def _state(self, r, s) -> dict:
        for name, var in self.spec.variables.items():
            if r.random() >= self.bad * 0.1:
                s[name] = self.value(var)
        if self.spec.layout is None:
            for c, coll in self.spec.collections.items():
                if r.random() >= self.bad * 0.1:
                    s[c] = self.members(coll)
        return s

    def run(self, ticks: int, t0: float = 0.0) -> list[dict]:
        """A run of states with times: gaps mostly inside dt, some outside, some t bad."""
        lo, hi = self.temporal.dt if self.temporal is not None and self.temporal.dt else (0.05, 0.5)
        hi = hi if math.isfinite(hi) else lo * 10 + 1
        t, out, r = t0, [], self.rng
        for _ in range(ticks):
            s = self.state()
            p = r.random()
            if p < 0.03:
                s["t"] = r.choice([math.nan, math.inf, None, "0", 2e12, t])
            elif p < 0.08:
                t = t + r.choice([lo * 0.5, hi * 2, -lo, lo * (1 - 1e-6), hi * (1 + 1e-6), lo, hi])
                s["t"] = t
            elif p < 0.10:
                pass                                        # no t at all
            else:
                t = t + r.uniform(lo, hi)
                s["t"] = t
            out.append(s)
        return out


__all__ = ["Hostile", "constants"]
