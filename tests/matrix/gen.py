"""Seeded random states and runs of the matrix families: boundaries, NaN, missing readings,
bad enums, 0..max members (and one too many), interval readings where uncertainty is declared."""
from __future__ import annotations

import math
import random

from .reference import MAX_CREW, Family, delicate

COORD = [-3.0, -2.0, -1.5, -1.0, -0.5, 0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0, -10.0, 10.0]
VIS = [0.0, 0.2, 0.3, 0.31, 0.45, 0.58, 0.59, 0.6, 0.61, 0.62, 0.63, 0.7, 0.8, 0.9, 1.0]
BAD_REAL = [math.nan, 10.5, "near", None]
ZONE = ["aisle", "cell", "dock"]


def _real(rng: random.Random, grid, bad: float) -> object:
    r = rng.random()
    if r < bad:
        return rng.choice(BAD_REAL)
    if r < 0.35:
        return round(rng.uniform(grid[0], grid[-1]), 3)
    return rng.choice(grid)


def _member(rng: random.Random, bad: float, i: int) -> dict:
    m = {"x": _real(rng, COORD[:13], bad / 2), "y": _real(rng, COORD[:13], bad / 2),
         "role": rng.choice(["picker", "visitor"]) if rng.random() >= bad else rng.choice(["boss", None])}
    if rng.random() < 0.3:
        m["id"] = f"w{i}"
    return {k: v for k, v in m.items() if v is not None}


def state(family: Family, rng: random.Random, bad: float = 0.1, boxes: bool = True) -> dict:
    """One state (flat keys; `crew` a member list), missing keys being missing readings."""
    s = {
        "human.x": _real(rng, COORD, bad), "human.y": _real(rng, COORD, bad),
        "human.zone": rng.choice(ZONE) if rng.random() >= bad else rng.choice(["roof", None]),
        "robot.x": rng.choice([0.0, 0.5, -1.0]), "robot.y": rng.choice([0.0, 0.5]),
        "env.visibility": _real(rng, VIS, bad),
        "env.door_closed": rng.random() < 0.5 if rng.random() >= bad else rng.choice(["yes", None]),
    }
    if family.uncertain and boxes and rng.random() < 0.25:
        v = rng.choice(VIS[1:-1])
        s["env.visibility"] = rng.choice([{"lo": v - 0.01, "hi": v + 0.01}, {"value": v, "pm": 0.005}])
    if family.uncertain and boxes and rng.random() < 0.15 and isinstance(s["human.x"], float) and abs(s["human.x"]) < 9:
        s["human.x"] = {"value": s["human.x"], "pm": 0.05}
    if family.members:
        n = rng.choice(range(MAX_CREW + 1)) if rng.random() >= bad / 2 else MAX_CREW + 1
        s["crew"] = [_member(rng, bad, i) for i in range(n)]
        if rng.random() < 0.1:
            del s["crew"]
    return {k: v for k, v in s.items() if v is not None}


def states(family: Family, seed: int, n: int, bad: float = 0.1, boxes: bool = True) -> list[dict]:
    """n states, none delicate (no arithmetic margin within rounding of zero)."""
    rng = random.Random(seed)
    out = []
    while len(out) < n:
        s = state(family, rng, bad, boxes)
        if not delicate(family, s) and not delicate(family, s, exact=True):
            out.append(s)
    return out


def run(family: Family, seed: int, ticks: int = 36, bad: float = 0.06, boxes: bool = True,
        bad_time: float = 0.0) -> list[dict]:
    """A run: readings that drift and jump, times on a binary grid with intervals inside [time] dt
    (with bad_time, now and then a NaN or missing t, a repeated t, or an interval outside dt)."""
    rng = random.Random(seed)
    out, t = [], rng.choice([0.0, 1.0, 2.5])
    s = state(family, rng, 0.0, boxes)
    for _ in range(ticks):
        if rng.random() < 0.3:
            s = state(family, rng, bad, boxes)
        elif rng.random() < 0.5:
            s = dict(s, **{"env.visibility": rng.choice([0.9, 0.95, 0.7, 0.5, 0.65])})
        s = dict(s, t=t)
        if delicate(family, s) or delicate(family, s, exact=True):
            s = dict(s, **{"human.x": 4.0, "human.y": 0.0, "env.visibility": 0.9})
            if family.members:
                s["crew"] = []
        if rng.random() < bad_time:
            kind = rng.choice(["nan", "missing", "repeat", "long", "short"])
            if kind == "nan":
                s = dict(s, t=math.nan)
            elif kind == "missing":
                s = {k: v for k, v in s.items() if k != "t"}
            elif kind == "repeat" and out and "t" in out[-1]:
                s = dict(s, t=out[-1]["t"])
            elif kind == "long":
                t += 0.625
                s = dict(s, t=t)
            else:
                t -= 0.0625 if out else 0
                s = dict(s, t=t)
        out.append(s)
        t += rng.choice([0.125, 0.25, 0.375, 0.5])
    return out
