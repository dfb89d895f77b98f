"""The construction envelope's controller written out by hand (fail-safe included), as an
oracle that shares no code with certexplain: tests compare the generated controller with
it, and benchmarks/bench_foundation.py times the two side by side."""
from __future__ import annotations

import math

NINF = float("-inf")
SIDES = frozenset(["left", "right", "front", "back"])
OCC = frozenset(["none", "forklift", "materials"])


def hand_decide(s, request=None):
    """The construction envelope written out by hand, fail-safe included."""
    hx, hy, side, guiding = s.get("human.x"), s.get("human.y"), s.get("human.side"), s.get("human.guiding")
    rx, ry, speed, vis = s.get("robot.x"), s.get("robot.y"), s.get("robot.speed"), s.get("env.visibility")
    okpos = all((v.__class__ is float or v.__class__ is int) and -30 <= v <= 30 for v in (hx, hy, rx, ry))
    okside = side.__class__ is str and side in SIDES
    okg = guiding is True or guiding is False
    okspeed = (speed.__class__ is float or speed.__class__ is int) and 0 <= speed <= 2
    okvis = (vis.__class__ is float or vis.__class__ is int) and 0 <= vis <= 1
    sep = math.sqrt((hx - rx) ** 2 + (hy - ry) ** 2) if okpos else None
    m = (
        sep - 1.5 if okpos else NINF,
        vis - 0.6 if okvis else NINF,
        vis - 0.4 if okvis else NINF,
        min(1.0 if side == "right" else -1.0, 1.0 - sep) if okpos and okside else NINF,
        sep - 0.5 if okpos else NINF,
        (1.0 if guiding else -1.0) if okg else NINF,
        vis - 0.25 if okvis else NINF,
        0.3 - speed if okspeed else NINF,
    )
    chains = {"continue": [("continue", (0, 1)), ("slow", (0, 2)), ("pause", (0,)), ("stop", ())],
              "manual_follow": [("manual_follow", (3, 4, 5, 6, 7)), ("pause", (0,)), ("stop", ())]}
    active, binding = set(), []
    cand = request or "continue"
    for b, req in chains[cand]:
        viol = [i for i in req if not m[i] >= 0]
        if not viol:
            return b, tuple(sorted(active)), tuple(binding) if b != cand else (), m
        active.update(viol)
        binding = viol
    return "stop", tuple(sorted(active)), tuple(binding), m


