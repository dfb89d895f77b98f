"""Run the controller over a scenario and record the decision trace.

Each tick: the keyframed state (and the robot's own motion, if the scenario closes the
loop), then any events (a request, or a turn of dialogue whose command is a request),
then `env.decide` with the standing request, recorded with `TraceWriter`."""
from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from ..trace import TraceWriter, record, served
from .scenario import Scenario
from .session import Session
from .timeline import LiveTimeline


class LiveController:
    """The simulated robot's controller: a request is judged on the current tick's state;
    if the controller grants it, it stands from this tick on."""

    def __init__(self, env):
        self.env = env
        self.state: dict = {}
        self.t: float | None = None
        self.standing: str | None = None
        self.run = env.controller() if getattr(env, "temporal", None) is not None else None

    def decide(self, request: str | None):
        """This tick's decision; with memory (certexplain.temporal) judged without stepping."""
        if self.run is not None:
            return self.run.peek({**self.state, "t": self.t}, request)
        return self.env.decide(self.state, request=request)

    def commit(self, request: str | None):
        """The tick's decision, taken: a controller with memory steps."""
        if self.run is not None:
            return self.run.step({**self.state, "t": self.t}, request)
        return self.env.decide(self.state, request=request)

    def request(self, behaviour: str):
        d = self.decide(self.env.check_behaviour(behaviour, "request"))
        if d.behaviour == behaviour:
            self.standing = behaviour
        return d


@dataclass
class Turn:
    t: float
    said: str
    answer: object            # dialogue.answer.Answer
    role: str
    behaviour: str            # the decision recorded at this tick (after the turn)


@dataclass
class Result:
    ticks: int
    decisions: Counter
    changes: list[dict]
    turns: list[Turn] = field(default_factory=list)

    def to_json(self) -> dict:
        return {"ticks": self.ticks, "decisions": dict(self.decisions), "changes": self.changes,
                "turns": [{"t": x.t, "said": x.said, "role": x.role, "behaviour": x.behaviour,
                           **x.answer.to_json()} for x in self.turns]}


def simulate(env, scenario: Scenario, trace: str | Path, *, role: str = "worker",
             on_turn=None, force: bool = False) -> Result:
    """Simulate `scenario` under `env`, writing the trace to `trace`: a new trace, renamed
    over `trace` when the run completes (a file there that is not a trace is kept, unless
    `force`)."""
    scenario.check(env)
    path = Path(trace)
    live = LiveTimeline()
    ctl = LiveController(env)
    session = Session(env, live, role=role, controller=ctl) if any(e.say for e in scenario.events) else None
    if session is not None:
        session.memory.live = True
    m = scenario.motion
    speed, pos = 0.0, None
    counts: Counter = Counter()
    changes: list[dict] = []
    turns: list[Turn] = []
    events = list(scenario.events)
    prev = None
    dt = 1.0 / scenario.rate
    with TraceWriter(path, env, replace=True, force=force) as w:
        for t in scenario.times():
            fixed = {}
            if m is not None:
                if pos is None:
                    pos = list(m.start)
                fixed = {m.speed: round(speed, 9)}
                if m.x is not None:
                    fixed.update({m.x: round(pos[0], 9), m.y: round(pos[1], 9)})
            state = scenario.state_at(t, env, fixed)
            ctl.state, ctl.t = state, t
            due = []
            while events and events[0].t <= t + 1e-9:
                due.append(events.pop(0))
            for e in due:
                if e.say is None:
                    ctl.standing = None if e.clear else e.request
            d = ctl.decide(ctl.standing)
            if session is not None:
                live.append(served(record(d, t)))
                for e in due:
                    if e.say is None:
                        continue
                    session.t = t
                    a = session.ask_or_note(e.say, role=e.role)
                    d = ctl.decide(ctl.standing)
                    live.records[-1] = served(record(d, t))
                    turn = Turn(t, e.say, a, e.role or session.role, d.behaviour)
                    turns.append(turn)
                    if on_turn is not None:
                        on_turn(turn)
            if ctl.run is not None:
                d = ctl.commit(ctl.standing)
            w.append(d, t)
            counts[d.behaviour] += 1
            if d.behaviour != prev:
                changes.append({"t": t, "behaviour": d.behaviour, "binding": list(d.binding),
                                "request": d.request})
                prev = d.behaviour
            if m is not None:
                speed = m.speeds.get(d.behaviour, 0.0)
                a = math.radians(m.heading)
                pos[0] += speed * dt * math.cos(a)
                pos[1] += speed * dt * math.sin(a)
    return Result(scenario.ticks, counts, changes, turns)
