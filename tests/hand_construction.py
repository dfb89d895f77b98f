"""The construction envelope's controller written out by hand (fail-safe included), as an
oracle that shares no code with certexplain: tests compare the generated controller with
it, and benchmarks/bench_foundation.py times the two side by side."""
from __future__ import annotations

import math
import re

NINF = float("-inf")
INF = float("inf")
ID = re.compile(r"[A-Za-z0-9_:-]{1,64}")
SIDES = frozenset(["left", "right", "front", "back"])
OCC = frozenset(["none", "forklift", "materials"])


def _num(v, lo=-30, hi=30) -> bool:
    return (v.__class__ is float or v.__class__ is int) and lo <= v <= hi


def _members(s, name: str, most: int):
    """The listed members (absent: none), or None for a bad list (fail-safe)."""
    ms = s.get(name, [])
    if ms.__class__ is not list or len(ms) > most or any(m.__class__ is not dict for m in ms):
        return None
    ids = [m["id"] for m in ms if "id" in m]
    if len(set(ids)) < len(ids) or any(i.__class__ is not str or not ID.fullmatch(i) or
                                       re.fullmatch(r"[+-]?[0-9.eE+-]+", i) for i in ids):
        return None
    return ms


def _crew_margin(s, rx, ry, okr) -> float:
    """all(w.separation >= 1.5 for w in crew): the least member margin, +inf for nobody."""
    crew = _members(s, "crew", 1)
    if crew is None or (crew and not okr):
        return NINF
    out = INF
    for w in crew:
        if not (_num(w.get("x")) and _num(w.get("y"))):
            return NINF
        out = min(out, math.sqrt((w["x"] - rx) ** 2 + (w["y"] - ry) ** 2) - 1.5)
    return out


def _fork_margin(s, hx, hy, okh) -> float:
    """all(dist^2 >= 2^2 or not f.moving for f in forklifts)."""
    forks = _members(s, "forklifts", 2)
    if forks is None or (forks and not okh):
        return NINF
    out = INF
    for f in forks:
        mv = f.get("moving")
        if not (_num(f.get("x")) and _num(f.get("y")) and (mv is True or mv is False)):
            return NINF
        out = min(out, max((hx - f["x"]) ** 2 + (hy - f["y"]) ** 2 - 4.0, -1.0 if mv else 1.0))
    return out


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
        _crew_margin(s, rx, ry, _num(rx) and _num(ry)),          # 8: crew_proximity
        _fork_margin(s, hx, hy, _num(hx) and _num(hy)),          # 9: fork_room
    )
    chains = {"continue": [("continue", (0, 8, 9, 1)), ("slow", (0, 8, 2)), ("pause", (0, 8)), ("stop", ())],
              "manual_follow": [("manual_follow", (8, 3, 4, 5, 6, 7)), ("pause", (0, 8)), ("stop", ())]}
    active, binding = set(), []
    cand = request or "continue"
    for b, req in chains[cand]:
        viol = [i for i in req if not m[i] >= 0]
        if not viol:
            return b, tuple(sorted(active)), tuple(binding) if b != cand else (), m
        active.update(viol)
        binding = viol
    return "stop", tuple(sorted(active)), tuple(binding), m


