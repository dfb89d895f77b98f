"""Hand-written reference controllers of the matrix families, from the docs' semantics only.

Nothing here imports certexplain: each constraint of tests/matrix/*.toml is written out by
hand; point readings are computed in float64 as the runtime computes them (a power is its
multiplications), boxes exactly in rationals (the runtime's sound bound agrees wherever the
worst case is not within rounding of the threshold; `delicate` says where it might not be),
with the fail-safe rules of
docs/spec.md, the members of docs/collections.md, the boxes of docs/uncertainty.md and the
memory of docs/time.md (first-tick rule included).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path

HERE = Path(__file__).resolve().parent
FAMILIES = ("plain", "collections", "time", "uncertainty", "all")

D_MIN = Fraction(1.5)
D2 = D_MIN * D_MIN
V_MIN = Fraction(0.6)
V_SLOW = Fraction(0.3)
T_SETTLE = Fraction(0.5)
T_DOCK = Fraction(1.0)
DT = (0.125, 0.5)
LO, HI = Fraction(-10), Fraction(10)
ZONES = ("aisle", "cell", "dock")
ROLES = ("picker", "visitor")
MAX_CREW = 3
U_HUMAN_X = 0.1
U_VIS = 0.02

SCALARS = {
    "human.x": "real", "human.y": "real", "human.zone": "zone",
    "robot.x": "real", "robot.y": "real",
    "env.visibility": "unit", "env.door_closed": "bool",
}
ACTIONABLE = ("human.x", "human.y", "human.zone", "env.door_closed")

READS = {
    "proximity": ("human.x", "human.y", "robot.x", "robot.y"),
    "visibility": ("env.visibility",),
    "settled": ("env.visibility",),
    "zone_ok": ("human.zone", "env.door_closed"),
    "dock_quiet": ("human.zone",),
    "dim_ok": ("env.visibility",),
    "crew_clear": ("robot.x", "robot.y", "crew.x", "crew.y"),
    "few_visitors": ("crew.role",),
}
TEMPORAL = ("settled", "dock_quiet")
CHAIN = ("continue", "slow", "pause", "stop")
FALLBACK = {"continue": "slow", "slow": "pause", "pause": "stop", "stop": None}


@dataclass(frozen=True)
class Family:
    name: str
    constraints: tuple[str, ...]
    requires: dict
    members: bool
    time: bool
    uncertain: dict

    @property
    def spec(self) -> Path:
        return HERE / f"{self.name}.toml"


def _family(name: str) -> Family:
    members = name in ("collections", "all")
    time = name in ("time", "all")
    uncertain = {"human.x": U_HUMAN_X, "env.visibility": U_VIS} if name in ("uncertainty", "all") else {}
    cons = ["proximity", "visibility"] + (["settled"] if time else []) + ["zone_ok"] \
        + (["dock_quiet"] if time else []) + ["dim_ok"] + (["crew_clear", "few_visitors"] if members else [])
    crew = ["crew_clear"] if members else []
    requires = {
        "continue": ["proximity", "visibility"] + (["settled"] if time else []) + ["zone_ok"]
        + (["dock_quiet"] if time else []) + (["crew_clear", "few_visitors"] if members else []),
        "slow": ["proximity", "dim_ok"] + crew,
        "pause": ["proximity"] + crew,
        "stop": [],
    }
    return Family(name, tuple(cons), requires, members, time, uncertain)


FAMILY = {n: _family(n) for n in FAMILIES}


# ---------------------------------------------------------------- readings

def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _real_box(v, kind: str, u: float | None):
    """The box (lo, hi) of a real reading as exact rationals, or None when it is unusable."""
    lo_r, hi_r = (LO, HI) if kind == "real" else (Fraction(0), Fraction(1))
    if isinstance(v, dict) and u is not None:
        if set(v) == {"lo", "hi"} and _number(v["lo"]) and _number(v["hi"]):
            lo, hi = Fraction(v["lo"]), Fraction(v["hi"])
        elif set(v) == {"value", "pm"} and _number(v["value"]) and _number(v["pm"]) and v["pm"] >= 0:
            c = Fraction(v["value"])
            if not lo_r <= c <= hi_r:
                return None
            lo, hi = c - Fraction(v["pm"]), c + Fraction(v["pm"])
        else:
            return None
        if lo > hi:
            return None
        return max(lo, lo_r), min(hi, hi_r)
    if not _number(v):
        return None
    c = Fraction(v)
    if not lo_r <= c <= hi_r:
        return None
    if u:
        return max(c - Fraction(u), lo_r), min(c + Fraction(u), hi_r)
    return c, c


def read_scalars(family: Family, state: dict, exact: bool = False) -> dict:
    """Each scalar variable's reading: a box for reals, the value for enums and bools, None if bad."""
    out = {}
    for var, kind in SCALARS.items():
        v = state.get(var, _MISSING)
        if kind in ("real", "unit"):
            u = None if exact else family.uncertain.get(var)
            if exact and isinstance(v, dict):
                v = v.get("value", v.get("lo"))
            out[var] = None if v is _MISSING else _real_box(v, kind, u)
        elif kind == "zone":
            out[var] = v if isinstance(v, str) and v in ZONES else None
        else:
            out[var] = v if isinstance(v, bool) else None
    return out


class _Missing:
    pass


_MISSING = _Missing()


def read_crew(state: dict):
    """(members, list_ok): each member as {x, y, role} with None for a bad field."""
    crew = state.get("crew", [])
    if not isinstance(crew, list) or len(crew) > MAX_CREW or not all(isinstance(m, dict) for m in crew):
        return [], False
    ids = [m["id"] for m in crew if "id" in m]
    if len(set(ids)) != len(ids):
        return [], False
    members = []
    for m in crew:
        x, y = (_real_box(m.get(k, _MISSING), "real", None) if k in m else None for k in ("x", "y"))
        role = m.get("role")
        members.append({"x": x and x[0], "y": y and y[0], "role": role if isinstance(role, str) and role in ROLES else None})
    return members, True


# ---------------------------------------------------------------- constraints

def _sq_range(lo: Fraction, hi: Fraction) -> tuple[Fraction, Fraction]:
    top = max(lo * lo, hi * hi)
    return (Fraction(0) if lo <= 0 <= hi else min(lo * lo, hi * hi)), top


def _sep2_float(x, y, rx, ry) -> float:
    """A squared distance as the float64 runtime computes it: `(x - rx)**2 + (y - ry)**2`."""
    dx, dy = float(x) - float(rx), float(y) - float(ry)
    return dx * dx + dy * dy


def _status_ge(lo: Fraction, hi: Fraction, bound: Fraction) -> str:
    return "holds" if lo >= bound else ("violated" if hi < bound else "uncertain")


def tri(status: str) -> str:
    """The three-valued truth of a condition from its status ('T', 'F' or 'U')."""
    return {"holds": "T", "violated": "F"}.get(status, "U")


def instant(family: Family, state: dict, exact: bool = False) -> tuple[dict, dict]:
    """The status of every memoryless constraint, and the exact worst margins of the arithmetic ones."""
    r = read_scalars(family, state, exact)
    st: dict[str, str] = {}
    worst: dict[str, Fraction] = {}
    hx, hy, rx, ry = (r[k] for k in ("human.x", "human.y", "robot.x", "robot.y"))
    if None in (hx, hy, rx, ry):
        st["proximity"] = "bad"
    else:
        if hx[0] == hx[1] and hy[0] == hy[1]:
            sep2 = _sep2_float(hx[0], hy[0], rx[0], ry[0])
            st["proximity"] = "holds" if sep2 >= 1.5 ** 2 else "violated"
        else:
            ax = _sq_range(hx[0] - rx[1], hx[1] - rx[0])
            ay = _sq_range(hy[0] - ry[1], hy[1] - ry[0])
            lo, hi = ax[0] + ay[0], ax[1] + ay[1]
            st["proximity"] = _status_ge(lo, hi, D2)
            worst["proximity"] = min(abs(lo - D2), abs(hi - D2))
    vis = r["env.visibility"]
    st["visibility"] = "bad" if vis is None else _status_ge(vis[0], vis[1], V_MIN)
    if vis is not None and vis[0] != vis[1]:
        for bound in (V_MIN, V_SLOW):
            worst[f"visibility-{bound}"] = min(abs(vis[0] - bound), abs(vis[1] - bound))
    st["dim_ok"] = "bad" if vis is None else _status_ge(vis[0], vis[1], V_SLOW)
    zone, door = r["human.zone"], r["env.door_closed"]
    st["zone_ok"] = "bad" if zone is None or door is None else ("holds" if zone != "cell" or door else "violated")
    if family.members:
        members, ok = read_crew(state)
        if not ok or rx is None or ry is None or any(m["x"] is None or m["y"] is None for m in members):
            st["crew_clear"] = "bad"
        else:
            d2s = [_sep2_float(m["x"], m["y"], rx[0], ry[0]) for m in members]
            st["crew_clear"] = "holds" if all(d >= 1.5 ** 2 for d in d2s) else "violated"
        if not ok or any(m["role"] is None for m in members):
            st["few_visitors"] = "bad"
        else:
            st["few_visitors"] = "holds" if sum(m["role"] == "visitor" for m in members) <= 1 else "violated"
    return st, worst


def delicate(family: Family, state: dict, exact: bool = False, eps: float = 1e-6) -> bool:
    """True where an arithmetic margin lies within eps of zero: float64 may decide it either way."""
    _, worst = instant(family, state, exact)
    return any(abs(w) <= eps for w in worst.values())


# ---------------------------------------------------------------- decisions

@dataclass
class RefDecision:
    behaviour: str
    candidate: str
    active: list
    binding: list
    status: dict
    t: object = None

    def holds(self, c: str) -> bool:
        return self.status[c] == "holds"


def choose(family: Family, status: dict, request: str | None = None) -> RefDecision:
    """The first permitted behaviour along the candidate's chain (docs/spec.md, Semantics)."""
    cand = request or "continue"
    b, skipped = cand, []
    while True:
        bad = [c for c in family.requires[b] if status[c] != "holds"]
        if not bad or FALLBACK[b] is None:
            break
        skipped.append(bad)
        b = FALLBACK[b]
    active = [c for c in family.constraints if any(c in s for s in skipped)]
    binding = skipped[-1] if skipped else []
    return RefDecision(b, cand, active, [c for c in family.constraints if c in binding], dict(status))


@dataclass
class Memory:
    started: bool = False
    last_t: Fraction | None = None
    run_start: Fraction | None = None       # held_for: first tick of the current sure run of C
    run_tainted: bool = False               # ... which began just after C was unknown (undefined till T)
    last_c: str = "F"                       # C's truth at the last tick
    dock_true: Fraction | None = None       # within: the last tick C surely held
    dock_unknown: Fraction | None = None    # within: the last tick C could have held
    dock_pending: bool = False              # ... at an unusable time: as late as the next usable tick


@dataclass
class Stepper:
    """A controller with memory: docs/time.md's held_for and within, three-valued (docs/uncertainty.md);
    times compared in float64 as the runtime computes them (`edge` notes a comparison within
    rounding of its bound, where the formula the runtime uses could decide otherwise)."""
    family: Family
    exact: bool = False
    memory: Memory = field(default_factory=Memory)
    edge: bool = False                      # a time comparison fell within rounding of its bound

    def time_ok(self, t) -> bool:
        """A usable time: a finite number, after the last tick by an interval inside [time] dt
        (a relative jitter of 1e-6 allowed); any finite t at the first tick."""
        if not _number(t):
            return False
        if not self.memory.started:
            return True
        gap = float(t) - float(self.memory.last_t)
        lo, hi = DT[0] * (1 - 1e-6), DT[1] * (1 + 1e-6)
        self._edge(gap - lo, hi - gap)
        return gap > 0 and lo <= gap <= hi

    def _edge(self, *margins: float) -> None:
        """Note a time comparison within rounding of its bound (float64 and exact reals may part)."""
        if any(abs(m) < 1e-9 for m in margins):
            self.edge = True

    def _bad_time(self, st: dict, t) -> None:
        """An unusable time: what reads memory is violated, a held_for run is broken, and the
        tick counts as one where a within's condition could have held, as late as the next
        usable tick (when it was is not known); a t that does not increase does not move the clock."""
        m = self.memory
        moves = _number(t) and (not m.started or Fraction(t) > m.last_t)
        st["settled"] = st["dock_quiet"] = "bad"
        m.run_start, m.last_c = None, "U"
        if moves:
            m.started, m.last_t = True, Fraction(t)
        m.dock_pending = True

    def step(self, state: dict, request: str | None = None) -> RefDecision:
        st, _ = instant(self.family, state, self.exact)
        t = state.get("t")
        if self.family.time:
            m = self.memory
            if not self.time_ok(t):
                self._bad_time(st, t)
                d = choose(self.family, st, request)
                d.t = t
                return d
            now = Fraction(t)
            c = tri(st["visibility"])
            if c == "T":
                if m.run_start is None:
                    m.run_start, m.run_tainted = now, m.last_c == "U"
                held = float(now) - float(m.run_start)
                self._edge(held - float(T_SETTLE))
                st["settled"] = "holds" if held >= float(T_SETTLE) else ("bad" if m.run_tainted else "violated")
            else:
                m.run_start = None
                st["settled"] = "violated" if c == "F" else "bad"
            m.last_c = c
            if m.dock_pending:
                m.dock_unknown, m.dock_pending = now, False
            zone = read_scalars(self.family, state)["human.zone"]
            d = "U" if zone is None else ("T" if zone == "dock" else "F")
            if d == "T":
                m.dock_true = now
            elif d == "U":
                m.dock_unknown = now
            ago = [None if x is None else float(now) - float(x) for x in (m.dock_true, m.dock_unknown)]
            self._edge(*(float(T_DOCK) - a for a in ago if a is not None))
            if ago[0] is not None and ago[0] <= float(T_DOCK):
                st["dock_quiet"] = "violated"
            elif ago[1] is not None and ago[1] <= float(T_DOCK):
                st["dock_quiet"] = "bad"
            else:
                st["dock_quiet"] = "holds"
            m.started, m.last_t = True, now
        d = choose(self.family, st, request)
        d.t = t
        return d


def decide(family: Family, state: dict, request: str | None = None, exact: bool = False) -> RefDecision:
    """A single state: for a family with time, a first tick (nothing has held yet)."""
    s = dict(state)
    if family.time and not _number(s.get("t")):
        s["t"] = 0.0
    return Stepper(family, exact).step(s, request)


def run(family: Family, states: list, requests=None, exact: bool = False) -> list[RefDecision]:
    """The reference controller stepped over a run of states (each with its t)."""
    ctl = Stepper(family, exact)
    requests = requests or [None] * len(states)
    return [ctl.step(s, r) for s, r in zip(states, requests)]


def violated(family: Family, state: dict, behaviour: str, exact: bool = False) -> list[str]:
    """The requirements of a behaviour that do not hold in a single state (why-not's set)."""
    d = decide(family, state, exact=exact)
    return [c for c in family.requires[behaviour] if d.status[c] != "holds"]


def permits(family: Family, state: dict, behaviour: str, exact: bool = False) -> bool:
    return not violated(family, state, behaviour, exact)


# ---------------------------------------------------------------- properties

TRUE_PROPERTY = {"plain": "close-means-stop", "uncertainty": "close-means-stop",
                 "collections": "anyone-close-means-stop",
                 "time": "continue-only-after-settling", "all": "continue-only-after-settling"}
FALSE_PROPERTY = {"plain": "continue-means-bright", "uncertainty": "continue-means-bright",
                  "collections": "continue-needs-a-picker",
                  "time": "slow-means-dark", "all": "no-continue-with-a-visitor"}


def claim_fails(family: Family, prop: str, state: dict, d: RefDecision) -> bool:
    """Whether the (false) property's claim is judged and fails at this tick, with exact readings."""
    r = read_scalars(family, state, exact=True)
    if prop == "continue-means-bright":
        return d.behaviour == "continue" and r["env.visibility"] is not None and r["env.visibility"][0] < Fraction(0.8)
    if prop == "continue-needs-a-picker":
        members, ok = read_crew(state)
        return (d.behaviour == "continue" and ok and all(m["role"] for m in members)
                and sum(m["role"] == "picker" for m in members) < 1)
    if prop == "slow-means-dark":
        return d.behaviour == "slow" and r["env.visibility"] is not None and r["env.visibility"][0] >= V_MIN
    if prop == "no-continue-with-a-visitor":
        members, ok = read_crew(state)
        return (d.behaviour == "continue" and ok and all(m["role"] for m in members)
                and sum(m["role"] == "visitor" for m in members) >= 1)
    raise KeyError(prop)


def too_close(state: dict) -> list[str]:
    """The crew members that violate crew_clear (by id, else by position `crew[i]`), in order."""
    members, ok = read_crew(state)
    if not ok:
        return []
    rx, ry = state["robot.x"], state["robot.y"]
    crew = state.get("crew", [])
    return [crew[i].get("id", f"crew[{i}]") for i, m in enumerate(members)
            if m["x"] is not None and m["y"] is not None and _sep2_float(m["x"], m["y"], rx, ry) < 1.5 ** 2]
