"""The controller's tick over boxes of readings (time and uncertainty together).

A tick of a spec that declares an uncertainty (or reads an interval) is judged as the
robust controller judges a state (robust.py), on the tick spec: the readings are boxes,
the time and the memory are the controller's own, exact. The memory then needs each
temporal operator's argument *status* at this tick, and over a box that status has three
values, which the memory already keeps for bad readings:

- the argument holds at every point of the box: it held (`kt`);
- it is violated at every point: it did not hold;
- it is uncertain (holds somewhere, fails somewhere), or cannot be computed: *unknown*
  (`ku`), exactly as a missing reading is. `held_for` and `within` are then undefined
  (fail-safe: the constraints that read them are violated, whichever way they read them)
  until the window has passed, as for a bad reading (docs/time.md).

A `rate(x)` whose x is a box is bounded over that box against the last sample (an exact
one); a box leaves no sample for the next tick, whose rate is then unknown (fail-safe: the
constraints that read it are violated), as after a bad reading. A rate of exact readings
is as before. One generated evaluator per set of boxed variables, as for the robust controller:
the tick's constraints and one pseudo-constraint per operator argument (`~a<i>`: the
argument as a condition; `~x<i>`: a rate's argument, whose margin is its value)."""
from __future__ import annotations

from collections import OrderedDict
from dataclasses import replace

from ..backends.robust import compile_robust
from ..ir.nodes import REAL, Node, cmp, const
from ..ir.passes import Lowering
from ..ir.passes.temporal import MEMORY, OKT, TIME
from .model import _constraint
from .runtime import compile_update

_NINF = float("-inf")
MAX_EVALUATORS = 64


class RobustTick:
    """`tick(state, memory, okt) -> (lows, highs, bad, next memory)` over boxes."""

    def __init__(self, model):
        self.model = model
        tick = model.tick
        ops = [op for op in model.lowering.operators if not op.claim_only]
        extra = {}
        for op in ops:
            if op.kind == "rate":
                x = op.argument if op.argument.type.kind == "real" else \
                    _to_real(op.argument)
                extra[f"~x{op.index}"] = cmp("ge", x, const(0.0))
            else:
                extra[f"~a{op.index}"] = op.argument
        base = next(iter(tick.constraints.values()))
        constraints = dict(tick.constraints)
        for k, holds in extra.items():
            constraints[k] = _constraint(replace(base, id=k, text=k, says=None, about=(), doc=""), holds)
        self.spec = replace(tick, constraints=constraints, properties=[])
        self.lowering = Lowering(self.spec, "exact")
        self.n = len(tick.constraints)
        self.kinds = tuple("rate" if op.kind == "rate" else "cond" for op in ops)
        self.memory_keys = tuple(MEMORY + c for c in model.cell_names)   # as model.values
        self.update, _ = compile_update(model)
        self.declared = frozenset(v for v, x in model.spec.variables.items() if x.uncertainty > 0)
        self._evaluators: OrderedDict = OrderedDict()

    def evaluator(self, boxed: frozenset):
        f = self._evaluators.get(boxed)
        if f is None:
            f, _, _ = compile_robust(self.spec, self.lowering, boxed)
            self._evaluators[boxed] = f
            if len(self._evaluators) > MAX_EVALUATORS:
                self._evaluators.popitem(last=False)
        else:
            self._evaluators.move_to_end(boxed)
        return f

    def __call__(self, readings: dict, boxed: frozenset, t, memory: tuple, okt: bool):
        """Margins' lower and upper bounds, bad reading names (or None) and the next memory
        (without previous_decision). `readings` as the robust controller reads them (a box
        as a (lo, hi) tuple); `t` the tick's time reading."""
        model = self.model
        s = dict(readings)                       # the readings, then what model.values fixes
        s.update(zip(self.memory_keys, memory))
        s[TIME] = float(t) if t is not None and okt else 0.0
        s[OKT] = bool(okt)
        lows, highs, bad = self.evaluator(boxed)(s)
        statuses = []
        n = self.n
        for k, kind in enumerate(self.kinds):
            lo, hi = lows[n + k], highs[n + k]
            if kind == "rate":                   # the value, known only at a point
                known = lo == hi and lo != _NINF
                statuses += [lo if known else 0.0, known]
            else:
                statuses += [lo >= 0, lo == _NINF or (lo < 0 <= hi)]
        nxt = self.update({"t": t} if t is not None else {}, memory, okt, tuple(statuses))
        if bad is not None:                      # readings and member lists, not t or memory
            known = model.spec.variables.keys() | model.spec.collections.keys()
            bad = [b for b in bad if b in known or b.split(".", 1)[0] in model.spec.collections]
        return lows[:n], highs[:n], bad or None, nxt


def _to_real(node):
    return Node("to_real", (node,), None, REAL)


__all__ = ["RobustTick"]
