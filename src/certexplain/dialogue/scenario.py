"""Scenarios: a timeline of state keyframes and events, interpolated at a tick rate.

    [scenario]
    id = "forklift-occlusion"            # required
    envelope = "construction-beam-transport"   # optional: refuse another envelope
    spec = "../specs/construction.toml"  # optional: the spec `demo` uses (relative to this file)
    rate = 10                            # ticks per second (default 10)
    duration = 40                        # seconds (default: the last keyframe or event)

    [motion]                             # optional closed loop: the robot moves as decided
    speed = "robot.speed"                # the variable holding the speed
    x = "robot.x"                        # position variables (integrated along heading; optional,
                                         #   without them only the speed follows the decision)
    y = "robot.y"
    heading = 0                          # degrees, counter-clockwise from +x
    start = [0, 0]                       # initial position
    speeds = { continue = 1.0, slow = 0.4 }   # m/s per behaviour (others: 0)

    [[keyframes]]                        # the first must give every other variable
    t = 0
    "env.visibility" = 0.95
    "human.x" = { from = "robot.x", offset = 8.0 }    # relative to another variable

    [[events]]
    t = 12.0
    say = "Why did you slow down?"       # a turn of the dialogue (run by simulate / demo)
    role = "worker"                      # optional
    [[events]]
    t = 30.0
    request = "manual_follow"            # the task's request from t on ("" clears it)

Between keyframes, real variables are interpolated linearly (int: rounded); bool and
enum values hold from their keyframe until the next one that names them."""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import CertexplainError
from ..state import reading_problem


class ScenarioError(CertexplainError):
    """A scenario file that cannot be run (names the file and the entry)."""


@dataclass
class Event:
    t: float
    say: str | None = None
    role: str | None = None
    request: str | None = None
    clear: bool = False               # request = "": back to the policy's nominal candidate


@dataclass
class Motion:
    speed: str
    x: str | None              # position variables; None for a robot that does not travel
    y: str | None
    heading: float
    speeds: dict[str, float]
    start: tuple[float, float] = (0.0, 0.0)


@dataclass
class Scenario:
    id: str
    file: str
    rate: float
    duration: float
    keys: dict[str, list[tuple[float, object]]]       # variable -> [(t, value)]
    events: list[Event] = field(default_factory=list)
    motion: Motion | None = None
    envelope: str | None = None
    spec: str | None = None
    description: str = ""

    @property
    def ticks(self) -> int:
        return int(round(self.duration * self.rate)) + 1

    def times(self):
        for i in range(self.ticks):
            yield round(i / self.rate, 9)

    def state_at(self, t: float, env, fixed: dict) -> dict:
        """The keyframed state at t (variables in `fixed`, e.g. the motion's, come from it)."""
        out = dict(fixed)
        for name, keys in self.keys.items():
            if name in fixed:
                continue
            if name in (getattr(env.spec, "collections", None) or {}):
                out[name] = _members_at(keys, t)
                continue
            kind = env.spec.variables[name].type.kind
            prev = next_ = None
            for k in keys:
                if k[0] <= t:
                    prev = k
                elif next_ is None:
                    next_ = k
            if prev is None:
                prev = keys[0]
            if kind not in ("real", "int") or next_ is None:
                v = _resolve(prev[1], out)
            else:
                a, b = _resolve(prev[1], out), _resolve(next_[1], out)
                f = (t - prev[0]) / (next_[0] - prev[0])
                v = a + (b - a) * f
                if kind == "int":
                    v = int(round(v))
                else:
                    v = round(v, 9)
            out[name] = v
        return out

    def check(self, env) -> None:
        """Refuse a scenario written for another envelope or naming unknown things."""
        where = self.file
        if self.envelope is not None and self.envelope != env.id:
            raise ScenarioError(f"{where}: written for envelope {self.envelope!r}, not {env.id!r}")
        spec = env.spec
        moving = {self.motion.speed, self.motion.x, self.motion.y} - {None} if self.motion else set()
        for name, keys in self.keys.items():
            if name in (getattr(spec, "collections", None) or {}):
                for t, v in keys:                # members: a list of tables (the controller
                    if not isinstance(v, list) or not all(isinstance(m, dict) for m in v):
                        raise ScenarioError(f"{where}: keyframe t={t:g} {name}: a member list is "
                                            f"[{{ id = \"w1\", x = ..., ... }}, ...]")
                continue                         # judges the members, failing safe)
            if name not in spec.variables:
                raise ScenarioError(f"{where}: keyframe variable {name!r} is not a variable of {env.id}")
            if name in moving:
                raise ScenarioError(f"{where}: {name} is driven by [motion]; do not keyframe it")
            for t, v in keys:
                if isinstance(v, dict):
                    if v["from"] not in spec.variables:
                        raise ScenarioError(f"{where}: keyframe t={t:g} {name}: from = {v['from']!r} "
                                            f"is not a variable")
                    continue
                problem = reading_problem(spec.variables[name], v)
                if problem:
                    raise ScenarioError(f"{where}: keyframe t={t:g} {name}: {problem}")
        missing = [v for v in spec.variables if v not in self.keys and v not in moving]
        if missing:
            raise ScenarioError(f"{where}: the first keyframe must give every variable; "
                                f"missing {', '.join(missing)}")
        for e in self.events:
            if e.request is not None:
                env.check_behaviour(e.request, f"{where}: event t={e.t:g} request")
        if self.motion:
            for b in self.motion.speeds:
                env.check_behaviour(b, f"{where}: [motion] speeds")
            for v in moving:
                if v not in spec.variables:
                    raise ScenarioError(f"{where}: [motion] names {v!r}, not a variable of {env.id}")


def _members_at(keys, t: float) -> list:
    """A member list at t: each member present in both surrounding keyframes (same id) has
    its numbers interpolated; otherwise the earlier keyframe's list holds."""
    prev = next_ = None
    for k in keys:
        if k[0] <= t:
            prev = k
        elif next_ is None:
            next_ = k
    prev = prev or keys[0]
    if prev[1] is None or next_ is None or next_[1] is None:
        return [dict(m) for m in prev[1]] if prev[1] is not None else None
    later = {m.get("id"): m for m in next_[1] if "id" in m}
    f = (t - prev[0]) / (next_[0] - prev[0])
    out = []
    for m in prev[1]:
        b = later.get(m.get("id"))
        row = dict(m)
        if b is not None:
            for k, a in m.items():
                if isinstance(a, float) and isinstance(b.get(k), (int, float)) and not isinstance(b.get(k), bool):
                    row[k] = round(a + (b[k] - a) * f, 9)
        out.append(row)
    return out


def _resolve(v, state: dict):
    if isinstance(v, dict):
        return state[v["from"]] + v.get("offset", 0.0)
    return v


def _num(v, where: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ScenarioError(f"{where}: expected a number, got {v!r}")
    return float(v)


def load_scenario(path: str | Path) -> Scenario:
    """Read and shape-check a scenario TOML file; ScenarioError names what is wrong."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as e:
        raise ScenarioError(f"{path}: cannot read scenario: {e.strerror}") from None
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"{path}: not TOML: {e}") from None
    extra = set(data) - {"scenario", "motion", "keyframes", "events"}
    if extra:
        raise ScenarioError(f"{path}: unknown section [{sorted(extra)[0]}]")
    head = data.get("scenario")
    if not isinstance(head, dict) or not isinstance(head.get("id"), str):
        raise ScenarioError(f"{path}: [scenario] with id = \"...\" is required")
    rate = _num(head.get("rate", 10), f"{path}: [scenario] rate")
    if rate <= 0:
        raise ScenarioError(f"{path}: [scenario] rate must be positive")
    frames = data.get("keyframes")
    if not isinstance(frames, list) or not frames:
        raise ScenarioError(f"{path}: at least one [[keyframes]] entry is required")
    keys: dict[str, list] = {}
    last_t = -math.inf
    for i, kf in enumerate(frames, 1):
        where = f"{path}: keyframe {i}"
        if not isinstance(kf, dict) or "t" not in kf:
            raise ScenarioError(f"{where}: needs t = seconds")
        t = _num(kf["t"], where + " t")
        if t < last_t:
            raise ScenarioError(f"{where}: keyframes must be in time order (t = {t:g} after {last_t:g})")
        last_t = t
        for k, v in kf.items():
            if k == "t":
                continue
            if isinstance(v, dict):
                if set(v) - {"from", "offset"} or "from" not in v:
                    raise ScenarioError(f"{where}: {k}: a relative value is {{ from = \"var\", offset = n }}")
                v = {"from": v["from"], "offset": _num(v.get("offset", 0.0), f"{where}: {k} offset")}
            keys.setdefault(k, []).append((t, v))
    first_t = frames[0]["t"]
    for k, ks in keys.items():
        if ks[0][0] > first_t:
            keys[k] = [(first_t, None)] + ks      # reported by check() as a missing reading
    events = []
    for i, ev in enumerate(data.get("events", []), 1):
        where = f"{path}: event {i}"
        if not isinstance(ev, dict) or "t" not in ev:
            raise ScenarioError(f"{where}: needs t = seconds")
        bad = set(ev) - {"t", "say", "role", "request"}
        if bad or ("say" in ev) == ("request" in ev):
            raise ScenarioError(f"{where}: an event has t and exactly one of say = \"...\" or request = \"...\"")
        req = ev.get("request")
        events.append(Event(_num(ev["t"], where + " t"), ev.get("say"), ev.get("role"),
                            req or None, req == ""))
    events.sort(key=lambda e: e.t)
    motion = None
    if "motion" in data:
        m = data["motion"]
        try:
            start = m.get("start", [0.0, 0.0])
            if ("x" in m) != ("y" in m):
                raise KeyError("x")
            motion = Motion(m["speed"], m.get("x"), m.get("y"), float(m.get("heading", 0.0)),
                            {k: _num(v, f"{path}: [motion] speeds.{k}") for k, v in m.get("speeds", {}).items()},
                            (_num(start[0], f"{path}: [motion] start"), _num(start[1], f"{path}: [motion] start")))
        except (KeyError, TypeError):
            raise ScenarioError(f"{path}: [motion] needs speed (and x, y together, if the robot travels): "
                                "variable names, and speeds") from None
    end = max([last_t] + [e.t for e in events])
    duration = _num(head.get("duration", end), f"{path}: [scenario] duration")
    return Scenario(head["id"], str(path), rate, duration, keys, events, motion,
                    head.get("envelope"), head.get("spec"), head.get("description", ""))
