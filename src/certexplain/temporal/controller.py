"""The stateful controller: `ctl.step(state)` per tick (the state carries its time `t`).

The memory is a tuple of O(1) cells per temporal operator (ir/passes/temporal.py); the
generated step (temporal/runtime.py) reads it and returns the next one. `why()`,
`why_not(b)`, `counterfactual(b)` and `resume_at()` explain the last step from what it
read (its state and memory), exactly as an explanation of the same trace record would."""
from __future__ import annotations

from ..decision import Decision
from ..robust import has_interval
from ..state import plain

_NINF = float("-inf")


class Controller:
    """One run of an envelope's controller."""

    def __init__(self, env):
        self.env = env
        self.temporal = getattr(env, "temporal", None) is not None
        self.last: Decision | None = None
        self._mem = env._initial if self.temporal else ()
        self._t = None
        if self.temporal:                # the common tick as one function (temporal/runtime.py)
            self._fast = env.fast_tick(env.spec.nominal)
            self._lists, self._n = env._lists, env._plain_n

    def reset(self) -> None:
        """Forget the run (memory back to its initial cells)."""
        self._mem = self.env._initial if self.temporal else ()
        self.last = None

    @property
    def memory(self) -> dict:
        """The memory the next step will read."""
        return dict(zip(self.env._cell_names, self._mem)) if self.temporal else {}

    def step(self, state: dict, request: str | None = None) -> Decision:
        """Decide this tick and remember what the next tick needs."""
        env = self.env
        if not self.temporal:
            if isinstance(state, dict) and "t" in state:
                state = dict(state)
                del state["t"]
            self.last = d = env.decide(state, request)
            return d
        fast = self._fast if request is None else env.fast_tick(request)
        memory = self._mem
        n = len(state) - sum(c in state for c in self._lists) if self._lists else len(state)
        r = fast(state, memory) if fast is not None and state.__class__ is dict and \
            n == self._n else None
        if r is None:                    # a bad or unusual reading, or boxes: the general path
            return self._step(state, request)
        m, okt, self._mem, behaviour, active, binding = r
        errors = env.tick_errors(state, None, okt, m, memory) if not okt or _NINF in m else []
        self.last = d = Decision(behaviour, env.spec.nominal if request is None else request, request,
                                 active, binding, env.constraint_ids, m, state, errors,
                                 env.margin_units, memory, env._cell_names, ())
        return d

    def _step(self, state, request: str | None) -> Decision:
        env = self.env
        if state.__class__ is not dict or not env._keys.issuperset(state) or not plain(state):
            state, given = env.split(state)
            if given is not None:
                raise _memory_given()
        candidate = env.spec.nominal if request is None else request
        choose = env._chains.get(candidate) or env._chain(candidate)
        memory = self._mem
        highs = ()
        if env._uncertain or has_interval(state):        # readings are boxes (boxes.py)
            m, highs, bad, nxt, okt = env.boxed_tick(state, memory)
        else:
            m, bad, okt, nxt = env._step(state, memory)
        behaviour, active, binding = choose(m)
        errors = env.tick_errors(state, bad, okt, m, memory) \
            if bad is not None or not okt or _NINF in m else []
        self._mem = nxt + (behaviour,) if env._previous else nxt
        d = Decision(behaviour, candidate, request, active, binding, env.constraint_ids, m, state,
                     errors, env.margin_units, memory, env._cell_names, highs)
        self.last = d
        return d

    def peek(self, state: dict, request: str | None = None) -> Decision:
        """The decision this tick would take, without stepping (a request judged)."""
        if not self.temporal:
            return self.env.decide({k: v for k, v in state.items() if k != "t"}, request)
        return self.env.tick(state, self._mem, request).decision

    # explanations of the last step -------------------------------------------------------
    def tick_state(self) -> dict:
        """The last step's state and the memory it read (what a trace record holds)."""
        if self.last is None:
            from ..errors import QueryError
            raise QueryError("the controller has not stepped yet: nothing to explain")
        if not self.temporal:
            return dict(self.last.state)
        return {**self.last.state, "memory": self.last.memory}

    def why(self, **options):
        return self.env.why(self.tick_state(), self.last.request, **options)

    def why_not(self, behaviour: str, **options):
        return self.env.why_not(self.tick_state(), behaviour, **options)

    def counterfactual(self, target: str, metric: str = "l1", **options):
        return self.env.counterfactual(self.tick_state(), target, metric, **options)

    def resume_at(self, behaviour: str | None = None):
        if not self.temporal:
            return None
        return self.env.resume_at(self.tick_state(), behaviour, self.last.request)


def _memory_given():
    from ..errors import StateError
    return StateError("a controller keeps its own memory: step() takes readings and t only")


__all__ = ["Controller"]
