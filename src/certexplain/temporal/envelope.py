"""TemporalEnvelope: an envelope whose constraints read the state over time.

`decide(state)` judges one state as the first tick of a fresh controller (nothing has held
yet, `within` sees only this state, `rate` is unknown, previous_decision is the terminal
behaviour), unless the state carries the controller's `memory` (as a trace record does):
then it is that tick of a running controller. `controller()` is the stateful controller
that steps through a run. Every single-state engine (why, why-not, what-if,
counterfactual) explains a tick through the tick's instantiation: the tick spec with its
memory and time fixed, an ordinary spec over the readings (temporal/model.py)."""
from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass

from ..decision import Decision
from ..envelope import Envelope
from ..errors import StateError
from ..ir.passes.temporal import MEMORY, PREVIOUS, T_MAX
from ..robust import has_interval
from ..state import input_errors, normalize, plain, reading, reading_problem, show
from .model import TemporalModel
from .runtime import compile_okt, compile_step

_NINF = float("-inf")
_AT_CACHE = 16


@dataclass
class Tick:
    """One tick: its readings, time, the memory it read, the decision and the next memory."""
    readings: dict
    t: object                       # the reading of t (possibly unusable)
    memory: tuple                   # before the tick
    okt: bool
    decision: Decision
    after: tuple                    # the next memory

    @property
    def time(self) -> float | None:
        """The tick's time if it is usable, else None."""
        return float(self.t) if self.okt else None


class TemporalEnvelope(Envelope):
    """A safety envelope with a memory (docs/time.md)."""

    def __init__(self, spec):
        model = TemporalModel(spec)
        super().__init__(model.instantiate(dict(zip(model.cell_names, model.initial)), 0.0, True))
        self.temporal = model
        self.original = spec
        self._step, self.step_source = compile_step(model)
        self._okt = None                 # the time's validity alone (the robust tick's)
        self._cell_names = model.cell_names
        self._initial = model.initial
        self._previous = model.lowering.previous is not None
        self._keys = self._varset | {"t"}
        self._lists = tuple(spec.collections)          # a state may leave a list out
        self._plain_n = len(self._keys) - len(self._lists)   # readings + t: the fast tick's
        self._at: OrderedDict = OrderedDict()
        self._timed = tuple(c for c in self.constraint_ids if c in model.timed)
        for name in ("decide", "margins", "permitted"):   # the point overrides of an envelope
            self.__dict__.pop(name, None)                 # with uncertainty: ticks decide here
        self._boxes = None                                # the tick over boxes, on first use
        self._uncertain = any(v.uncertainty > 0 for v in spec.variables.values())
        self._fast: dict[str, object] = {}                # candidate -> the controller's fast tick

    def __repr__(self) -> str:
        return f"<TemporalEnvelope {self.id} {self.version} {self.digest[:12]}>"

    # states ---------------------------------------------------------------------------
    def split(self, state) -> tuple[dict, dict | None]:
        """(readings with `t` if given, the memory if the state carries one)."""
        if state.__class__ is dict and self._keys.issuperset(state) and plain(state):
            return state, None
        if not isinstance(state, dict):
            normalize(self.spec, state)                     # raises the usual StateError
        memory = state.get("memory")
        flat_mem = {k[len(MEMORY):]: v for k, v in state.items() if k.startswith(MEMORY)}
        rest = {k: v for k, v in state.items() if k not in ("t", "memory") and not k.startswith(MEMORY)}
        s = normalize(self.spec, rest)
        if s is rest:
            s = dict(rest)
        if "t" in state:
            s["t"] = reading(state["t"])
        if memory is not None or flat_mem:
            if memory is not None and not isinstance(memory, dict):
                raise StateError(f"memory must be an object of the controller's memory cells, got "
                                 f"{type(memory).__name__}")
            memory = {**(memory or {}), **flat_mem}
        return s, memory

    def memory_tuple(self, memory: dict) -> tuple:
        """A memory given as a dict (a trace record's), checked cell by cell."""
        names = self._cell_names
        missing = [n for n in names if n not in memory]
        extra = [k for k in memory if k not in names]
        if missing or extra:
            what = f"lacks {missing[0]!r}" if missing else f"has {extra[0]!r}, which is no cell"
            raise StateError(f"memory {what} (the cells of {self.id}: {', '.join(names)})")
        out = []
        for c in self.temporal.cells:
            v = memory[c.name]
            k = c.type.kind
            ok = (v is True or v is False) if k == "bool" else \
                (isinstance(v, str) and v in c.type.values) if k == "enum" else \
                (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                 and abs(v) <= T_MAX * 2)
            if not ok:
                raise StateError(f"memory {c.name} = {show(v)} is not a {c.type} value")
            out.append(float(v) if k == "real" else v)
        return tuple(out)

    # the controller ---------------------------------------------------------------------
    def tick(self, state, memory: tuple | None = None, request: str | None = None) -> Tick:
        """Judge one tick: `state` (readings and t) with `memory` (the initial memory if
        None and the state carries none: a first tick, where t may be left out)."""
        s, given = self.split(state)
        first = memory is None and given is None        # a single state: the first tick
        if memory is None:
            memory = self.memory_tuple(given) if given is not None else self._initial
        run = s if "t" in s or not first else {**s, "t": 0.0}
        candidate = self.spec.nominal if request is None else request
        choose = self._chains.get(candidate) or self._chain(candidate)
        highs = ()
        if self._uncertain or has_interval(s):            # readings are boxes (boxes.py)
            m, highs, bad, nxt, okt = self.boxed_tick(run, memory)
        else:
            m, bad, okt, nxt = self._step(run, memory)
        behaviour, active, binding = choose(m)
        errors = self.tick_errors(s, bad, okt, m, memory) if bad is not None or not okt or _NINF in m else []
        after = nxt + (behaviour,) if self._previous else nxt
        d = Decision(behaviour, candidate, request, active, binding, self.constraint_ids, m, s,
                     errors, self.margin_units, () if first else memory,
                     () if first else self._cell_names, highs)
        return Tick({k: v for k, v in s.items() if k != "t"}, run.get("t"), memory, okt, d, after)

    def boxed_tick(self, run: dict, memory: tuple) -> tuple:
        """(lows, highs, bad, next memory, okt) of a tick over the readings' boxes: of the
        exact step only the time's validity is needed (compile_okt)."""
        if self._okt is None:
            self._okt, _ = compile_okt(self.temporal)
        okt, okT = self._okt(run, memory)
        lows, highs, bad, nxt = self.boxed(run, memory, okt, None if okT else ["t"])
        return lows, highs, bad, nxt, okt

    def boxed(self, run: dict, memory: tuple, okt: bool, bad) -> tuple:
        """(lows, highs, bad, next memory) of a tick over the readings' boxes; `bad` the
        point step's (it names an unusable t)."""
        if self._boxes is None:
            from .boxes import RobustTick
            self._boxes = RobustTick(self.temporal)
        t = run.get("t")
        readings, boxed = self.robust().readings(run, normalized=True)   # t: the evaluator's own
        lows, highs, rbad, nxt = self._boxes(readings, boxed, t, memory, okt)
        if bad is not None and "t" in bad:
            rbad = (rbad or []) + ["t"]
        return lows, highs, rbad, nxt

    def fast_tick(self, candidate: str):
        """The controller's whole tick for `candidate` as one generated function
        (temporal/runtime.py, the fast variant: it reads member lists as the runtime
        does); None with declared uncertainties, and for a name that is no behaviour (the
        general path reports it)."""
        tick = self._fast.get(candidate)
        if tick is None and not self._uncertain and candidate in self.spec.behaviours:
            tick, _ = compile_step(self.temporal, chain=lambda result: self.chain_code(candidate, result))
            self._fast[candidate] = tick
        return tick

    def decide(self, state: dict, request: str | None = None) -> Decision:
        """The decision for one tick (see the module doc: without memory, a first tick).
        Plain valid readings take the controller's fast tick from the initial memory; the
        rest (bad readings, boxes, numpy scalars, requests that name no behaviour) the
        general tick."""
        if state.__class__ is dict and not self._uncertain:
            fast = self.fast_tick(self.spec.nominal if request is None else request) \
                if request is None or request in self.spec.behaviours else None
            if fast is not None:
                run = state if "t" in state else {**state, "t": 0.0}
                n = len(run) - sum(c in run for c in self._lists) if self._lists else len(run)
                r = fast(run, self._initial) if n == self._plain_n else None
                if r is not None and r[1] and _NINF not in r[0]:
                    m, _, _, behaviour, active, binding = r
                    return Decision(behaviour, self.spec.nominal if request is None else request,
                                    request, active, binding, self.constraint_ids, m, state, [],
                                    self.margin_units, (), (), ())
        return self.tick(state, None, request).decision

    def controller(self):
        """A fresh stateful controller: `ctl.step(state)` per tick (state carries `t`)."""
        from .controller import Controller
        return Controller(self)

    def tick_errors(self, s: dict, bad, okt: bool, m, memory: tuple) -> list[dict]:
        names = [n for n in (bad or []) if n != "t"]
        out = input_errors(self.spec, s, names)
        timed = list(self._timed)
        problem = self.time_problem(s.get("t"), memory) if (bad and "t" in bad) or not okt else None
        if problem:
            out.append({"variable": "t", "problem": problem, "constraints": timed})
        blamed = {c for e in out for c in e["constraints"]}
        for cid, v in zip(self.constraint_ids, m):
            if v == _NINF and cid not in blamed:
                why = ("not known at this tick: a reading it needs, or the time, was unusable "
                       "within its window (fail-safe: treated as violated)") if cid in self._timed else \
                    ("undefined here (division by zero, square root of a negative number, or "
                     "overflow): treated as violated")
                out.append({"constraint": cid, "problem": why})
        return out

    def time_problem(self, t, memory: tuple) -> str | None:
        """Why the tick's time t is unusable (None if it is usable)."""
        from ..ir.types import REAL
        from ..spec import Variable
        p = reading_problem(Variable("t", "", REAL, "s", (-T_MAX, T_MAX)), t)
        if p:
            return p
        if t.__class__ not in (float, int):      # an interval: the tick's time is one number
            return f"t must be one number (the tick's time), got {type(t).__name__}"
        started, last = memory[0], memory[1]
        if not started:
            return None
        gap = t - last
        lo, hi = self.temporal.lowering.lo, self.temporal.lowering.hi
        if t <= last:
            return f"t = {t!r} does not come after the last tick's t = {last!r} (time must increase)"
        if gap < lo:
            return f"{gap:.6g} s after the last tick (t = {last!r}): less than dt = {self.temporal.dt[0]:g} s"
        if gap > hi:
            return f"{gap:.6g} s after the last tick (t = {last!r}): more than dt = {self.temporal.dt[1]:g} s"
        return None

    # one tick as an ordinary envelope ---------------------------------------------------
    def at(self, tick: Tick) -> Envelope:
        """The instantiated envelope of a tick (cached for a few ticks)."""
        key = (tick.memory, tick.time, tick.okt)
        env = self._at.get(key)
        if env is None:
            spec = self.temporal.instantiate(dict(zip(self._cell_names, tick.memory)), tick.time, tick.okt)
            env = Envelope(spec)
            self._at[key] = env
            if len(self._at) > _AT_CACHE:
                self._at.popitem(last=False)
        else:
            self._at.move_to_end(key)
        return env

    def margins(self, state: dict) -> dict[str, float]:
        return self.decide(state).margins

    def permitted(self, behaviour: str, state: dict) -> bool:
        d = self.decide(state)
        return all(d.margins[c] >= 0 for c in self.spec.behaviours[self.check_behaviour(behaviour)].requires)

    def values(self, state: dict) -> dict[str, object]:
        tk = self.tick(state)
        out = self.at(tk).values(tk.readings)
        if tk.okt:
            out["t"] = float(tk.t)
        return out

    def says(self, cid: str, state: dict, values: dict | None = None) -> str:
        if values is not None:
            return super().says(cid, state, values)
        return super().says(cid, state, self.values(state))

    # explanations over time (temporal/explain.py) ---------------------------------------
    def why(self, state: dict, request: str | None = None, **options):
        from .explain import why
        return why(self, self.tick(state, None, request), **options)

    def why_not(self, state: dict, behaviour: str, **options):
        from .explain import why_not
        return why_not(self, self.tick(state), behaviour, **options)

    def what_if(self, state: dict, changes: dict, target: str | None = None, **options):
        from .explain import what_if
        return what_if(self, self.tick(state, None, options.get("request")), changes, target, **options)

    def counterfactual(self, state: dict, target: str, metric: str = "l1", **options):
        from .explain import counterfactual
        return counterfactual(self, self.tick(state), target, metric, **options)

    def resume_at(self, state: dict, behaviour: str | None = None, request: str | None = None):
        """The earliest time `behaviour` (default: the candidate) can be chosen if the readings
        stay as they are (temporal/resume.py); None if never."""
        from .resume import resume_at
        tk = self.tick(state, None, request)
        return resume_at(self, tk, behaviour or tk.decision.candidate)

    def check(self, **options):
        from .check import check
        return check(self, **options)


__all__ = ["TemporalEnvelope", "Tick", "PREVIOUS"]
