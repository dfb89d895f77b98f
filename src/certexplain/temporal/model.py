"""The temporal model of a spec: the pass (ir/passes/temporal.py) applied to every
expression, the *tick spec* (one tick of the controller as an ordinary spec whose state is
the readings, the time `t`, the flag `~okt` and the memory cells), and its instantiation at
one tick (memory, t and ~okt fixed: an ordinary spec over the readings alone, which every
single-state engine explains)."""
from __future__ import annotations

import math
from dataclasses import replace
from functools import cached_property

from ..ir import BOOL, REAL, Node, iter_nodes, variables
from ..ir.passes.decision import behaviour_type
from ..ir.passes.intervals import MAXF, Intervals
from ..ir.passes.temporal import (MEMORY, OKT, OK_T, TIME, T_MAX, Cell, Temporal, instantiate,
                                  uses_time)
from ..spec import Constraint, Property, Spec, Variable


def is_temporal(spec: Spec) -> bool:
    """Whether the controller of this spec keeps memory (a constraint or a definition reads
    the state over time)."""
    seen: dict = {}
    return any(uses_time(c.holds, seen) for c in spec.constraints.values()) or \
        any(uses_time(d, seen) for d in spec.defines.values())


def has_temporal_claims(spec: Spec) -> bool:
    return any(uses_time(p.claim) for p in spec.properties)


class TemporalModel:
    """The temporal lowering of one spec, with its tick spec and instantiations."""

    def __init__(self, spec: Spec):
        self.spec = spec
        self.btype = behaviour_type(spec)
        self.lowering = Temporal(spec, self.btype)
        for node in spec.defines.values():
            self.lowering._collect(node, claim=False)
        for op in self.lowering.operators:
            if op.value is None:
                op.argument = self.lowering.rewrite(op.arg)
                op.value = self.lowering._value(op)
        self.cells: list[Cell] = self.lowering.cells()
        self.cell_names: tuple[str, ...] = tuple(c.name for c in self.cells)
        self.initial: tuple = tuple(c.initial for c in self.cells)
        self.dt = spec.dt

    @property
    def operators(self):
        return self.lowering.operators

    @property
    def controller_operators(self):
        return self.lowering.controller_operators

    def rewrite(self, node: Node) -> Node:
        return self.lowering.rewrite(node)

    # the tick spec ---------------------------------------------------------------------
    @cached_property
    def tick(self) -> Spec:
        """One tick as an ordinary spec: readings, `t`, `~okt` and every memory cell
        (the claims' too) are its state variables; constraints, definitions and claims
        are rewritten over them."""
        spec, rw = self.spec, self.rewrite
        vars_ = dict(spec.variables)
        vars_[TIME] = Variable(TIME, "", REAL, "s", (-T_MAX, T_MAX), False, 1.0,
                               "the tick's time (seconds)")
        vars_[OKT] = Variable(OKT, "", BOOL, None, None, False, 1.0,
                              "the tick's time is usable (valid, and dt after the last tick)")
        ranges = {v.name: v.range for v in spec.variables.values() if v.range is not None}
        iv = Intervals(ranges, {p.name: p.value for p in spec.parameters.values()})
        rates = {op.cells["value"].name: op for op in self.operators if op.kind == "rate"}
        for c in self.lowering.cells(claims=True):
            vars_[MEMORY + c.name] = self._cell_variable(c, rates, iv)
        defines = {k: rw(n) for k, n in spec.defines.items()}
        constraints = {cid: _constraint(c, rw(c.holds)) for cid, c in spec.constraints.items()}
        props = [Property(p.id, rw(p.claim), p.text, p.doc) for p in spec.properties]
        return replace(spec, variables=vars_, defines=defines, constraints=constraints,
                       properties=props)

    def _cell_variable(self, c: Cell, rates, iv) -> Variable:
        name = MEMORY + c.name
        if c.type.kind != "real":
            return Variable(name, "memory", c.type, None, None, False, 1.0, "controller memory")
        if c.name in rates:                      # the last sample of rate(x): x's enclosure
            r = _finite(iv.walk(self.spec_prepare(rates[c.name].arg)))
            return Variable(name, "memory", REAL, None, (min(r[0], 0.0), max(r[1], 0.0)),
                            False, 1.0, "controller memory")
        return Variable(name, "memory", REAL, "s", (-T_MAX, T_MAX), False, 1.0, "controller memory")

    def spec_prepare(self, node: Node) -> Node:
        from ..ir.passes.prepare import Prepare
        return Prepare({p.name: p.value for p in self.spec.parameters.values()}, fold=True)(node)

    @cached_property
    def timed(self) -> frozenset[str]:
        """Constraints whose rewrite reads the time or the memory (they need a usable t)."""
        own = {TIME, OKT}
        return frozenset(cid for cid, c in self.tick.constraints.items()
                         if any(v in own or v.startswith(MEMORY) for v in c.variables))

    # one tick --------------------------------------------------------------------------
    def values(self, memory: dict, t: float | None, okt: bool) -> dict[str, object]:
        """The tick spec's non-reading variables fixed for one tick."""
        out = {MEMORY + k: v for k, v in memory.items()}
        out[TIME] = float(t) if t is not None and okt else 0.0
        out[OKT] = bool(okt)
        return out

    def instantiate(self, memory: dict, t: float | None, okt: bool) -> Spec:
        """An ordinary spec over the readings: the tick spec at this memory and time."""
        fixed = self.values(memory, t, okt)
        tick = self.tick
        constraints = {cid: _constraint(c, instantiate(c.holds, fixed), readings=self.spec.variables)
                       for cid, c in tick.constraints.items()}
        defines = {k: instantiate(n, fixed) for k, n in tick.defines.items()}
        return replace(self.spec, defines=defines, constraints=constraints, properties=[])


def _constraint(c: Constraint, holds: Node, readings=None) -> Constraint:
    vs = variables(holds)
    if readings is not None:
        vs = frozenset(v for v in vs if v in readings)
    params = frozenset(n.value for n in iter_nodes(holds) if n.op == "param")
    return replace(c, holds=holds, variables=vs, parameters=params | c.parameters)


def _finite(r) -> tuple[float, float]:
    if r is None or not (math.isfinite(r[0]) and math.isfinite(r[1])):
        return (-MAXF, MAXF)
    return r


__all__ = ["TemporalModel", "is_temporal", "has_temporal_claims", "OK_T"]
