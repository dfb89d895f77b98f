"""Views of an envelope for the engines that explain and verify it under uncertainty.

An engine (cores, sufficient reasons, counterfactuals, check) speaks an envelope: its
`lowering` and `encoding` for the solvers, `margins` / `permitted` / `decide` for the
runtime re-check. A view answers the same calls with other semantics, so the engines run
unchanged:

  PointView(env)          every reading exact at its central value (what the controller
                          would decide with perfect perception)
  BoxView(env, readings)  every reading a box of its own half-width around the value the
                          engine chooses (robust permission: the whole box must permit);
                          a state the engine builds is re-checked by the robust runtime
                          evaluator on exactly the boxes it stands for
"""
from __future__ import annotations

from .readings import centre, centres, half_width


class _View:
    def __init__(self, env):
        self._env = env
        self.spec = env.spec

    def __getattr__(self, name):
        return getattr(self._env, name)

    @property
    def base(self):
        """The envelope itself."""
        return self._env


class PointView(_View):
    """The envelope with every reading taken exactly at its central value."""

    def state(self, state: dict) -> dict:
        return centres(self.spec, self._env.state(state))

    def margins(self, state: dict) -> dict[str, float]:
        from .envelope import Envelope
        return Envelope.margins(self._env, self.state(state))

    def permitted(self, behaviour: str, state: dict) -> bool:
        from .envelope import Envelope
        return Envelope.permitted(self._env, behaviour, self.state(state))

    def decide(self, state: dict, request: str | None = None):
        from .envelope import Envelope
        return Envelope.decide(self._env, self.state(state), request)


def widths_of(spec, readings: dict) -> dict:
    """{variable: half-width} of every reading whose box has width (numbers use the
    declared uncertainty)."""
    out = {}
    for name, r in readings.items():
        var = spec.variables.get(name)
        if var is None or var.type.kind not in ("real", "int") or r is None:
            continue
        if r.__class__ is dict or var.uncertainty:
            w = half_width(var, r)
            if w:
                out[name] = w
    return out


class BoxView(_View):
    """The envelope over boxes: each variable of `widths` is read as the box of that
    half-width around its value (see ir/passes/robust.py)."""

    def __init__(self, env, widths: dict):
        super().__init__(env)
        from .ir.passes.robust import RobustLowering
        self.widths = dict(widths)
        self._low = RobustLowering(self.spec, self.widths)
        self._enc = None

    @classmethod
    def of(cls, env, readings: dict) -> tuple["BoxView", dict]:
        """(the view of a state's boxes, the state at the boxes' centres)."""
        readings = env.state(readings)
        return cls(env, widths_of(env.spec, readings)), centres(env.spec, readings)

    def lowering(self, mode: str = "exact"):
        if mode != "exact":
            return self._env.lowering(mode)
        return self._low

    def encoding(self, mode: str = "exact"):
        if mode != "exact":
            return self._env.encoding(mode)
        if self._enc is None:
            from .solve.encoding import Encoding
            self._enc = Encoding(self, "exact")
        return self._enc

    def readings(self, state: dict) -> dict:
        """A state of central values as the readings of its boxes."""
        state = centres(self.spec, self._env.state(state))
        out = dict(state)
        for name, var in self.spec.variables.items():
            w = self.widths.get(name)
            if w is None and not var.uncertainty:
                continue
            v = state.get(name)
            if v is not None and not isinstance(v, (bool, str)):
                out[name] = {"value": v, "pm": w or 0}
        return out

    def state(self, state: dict) -> dict:
        return centres(self.spec, self._env.state(state))

    def margins(self, state: dict) -> dict[str, float]:
        return self._env.robust().margins(self.readings(state))

    def bounds(self, state: dict) -> dict:
        return self._env.robust().bounds(self.readings(state))

    def permitted(self, behaviour: str, state: dict) -> bool:
        return self._env.robust().permitted(behaviour, self.readings(state))

    def decide(self, state: dict, request: str | None = None):
        return self._env.robust().decide(self.readings(state), request)

    def values(self, state: dict) -> dict:
        return self._env.values(self.state(state))


def reading_like(var, original, value):
    """`value` written as `original` was: a number stays a number (plus or minus the
    declared uncertainty); an interval reading keeps its half-width around the new value."""
    if original.__class__ is not dict or var.type.kind not in ("real", "int"):
        return value
    if value == centre(var, original):
        return original
    return {"value": value, "pm": half_width(var, original)}


__all__ = ["PointView", "BoxView", "widths_of", "reading_like"]
