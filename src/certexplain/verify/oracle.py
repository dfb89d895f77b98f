"""An incremental z3 solver over an envelope's domain, asked questions by assumption literals.

The domain, the sqrt axioms and one definitional literal per constraint (`h!c <-> holds(c)`)
and per behaviour (`p!b <-> permitted(b)`) are asserted once; every question of `check` is a
`check(assumptions)` call on that one solver. Cores come from `unsat_core()` and are made
subset-minimal by deletion. An `unknown` answer stays `unknown`."""
from __future__ import annotations

import z3

from ..ir import Node, margin as ir_margin

SAT, UNSAT, UNKNOWN = "sat", "unsat", "unknown"


def _answer(r) -> str:
    return SAT if r == z3.sat else UNSAT if r == z3.unsat else UNKNOWN


class Oracle:
    """Questions about one envelope, answered by one incremental z3 solver."""

    def __init__(self, env, timeout_ms: int = 10000, incremental: bool = True):
        self.env, self.spec, self.enc = env, env.spec, env.z3
        self.timeout_ms, self.incremental = timeout_ms, incremental
        self.questions = 0
        enc = self.enc
        self.h = {cid: z3.Bool(f"h!{cid}") for cid in self.spec.constraints}
        self.p = {b: z3.Bool(f"p!{b}") for b in self.spec.behaviours}
        self._defs = [self.h[c] == enc.holds(c) for c in self.spec.constraints]
        self._defs += [self.p[b] == z3.And(*[self.h[c] for c in beh.requires])
                       if beh.requires else self.p[b] for b, beh in self.spec.behaviours.items()]
        self._base = list(enc.domain()) + self._defs
        self.solver = self._fresh() if incremental else None
        self._axioms_in = len(enc.axioms)
        if incremental:
            self.solver.add(*enc.axioms)

    def _fresh(self) -> z3.Solver:
        s = z3.Solver()
        s.set("timeout", int(self.timeout_ms))
        s.add(*self._base)
        return s

    def _sync_axioms(self):
        """Assert axioms of sqrt auxiliaries introduced since (e.g. by a property's formula)."""
        new = self.enc.axioms[self._axioms_in:]
        if new and self.incremental:
            self.solver.add(*new)
        self._axioms_in = len(self.enc.axioms)

    def formula(self, node: Node) -> z3.BoolRef:
        f = self.enc.formula(node)
        self._sync_axioms()
        return f

    def ask(self, *assumptions, extra: list | None = None) -> str:
        """sat / unsat / unknown for: domain and definitions and the assumptions (literals)
        and the extra formulas (asserted in a push/pop scope)."""
        self.questions += 1
        if not self.incremental:
            s = self._fresh()
            s.add(*self.enc.axioms, *(extra or []))
            r = s.check(*assumptions)
            self._last = s
            return _answer(r)
        s = self.solver
        if extra:
            s.push()
            s.add(*extra)
        try:
            r = s.check(*assumptions)
            self._last_model = s.model() if r == z3.sat else None
            self._last_core = list(s.unsat_core()) if r == z3.unsat else None
        finally:
            if extra:
                s.pop()
        return _answer(r)

    def model(self):
        if not self.incremental:
            return self._last.model()
        return self._last_model

    def core(self):
        if not self.incremental:
            return list(self._last.unsat_core())
        return self._last_core

    def minimal_core(self, lits: list, *, fixed: tuple = (), extra=None) -> tuple[list, bool]:
        """A subset-minimal unsat subset of `lits` (with `fixed` always assumed), and whether
        minimality is proved (False if some removal test came back unknown)."""
        r = self.ask(*fixed, *lits, extra=extra)
        if r != UNSAT:
            return [], False
        core_ids = {c.get_id() for c in self.core()}
        keep = [x for x in lits if x.get_id() in core_ids] or list(lits)
        proved = True
        i = 0
        while i < len(keep):
            trial = keep[:i] + keep[i + 1:]
            r = self.ask(*fixed, *trial, extra=extra)
            if r == UNSAT:
                ids = {c.get_id() for c in self.core()}
                keep = [x for x in trial if x.get_id() in ids] or trial
            else:
                proved = proved and r == SAT
                i += 1
        return keep, proved

    # witnesses ---------------------------------------------------------------
    def state(self, model) -> dict:
        """A complete state (every variable) from a model, as the floats the runtime reads."""
        out = {}
        for name, var in self.spec.variables.items():
            v = self.enc.read(model, name)
            out[name] = float(v) if var.type.kind == "real" else v
        return out

    def behaviour_of(self, model, const) -> str:
        v = model.eval(const, model_completion=True)
        return str(v).split(":", 1)[1]

    def robust(self, conditions: list[tuple[Node, bool | None]], eps: float) -> list:
        """Formulas keeping each condition at least eps from its boundary on the wanted side
        (None: either side), so that float rounding of the witness cannot flip it."""
        out = []
        e = z3.RealVal(str(eps))
        for node, want in conditions:
            m = self.enc.walk(ir_margin(node))
            self._sync_axioms()
            if want is True:
                out.append(m >= e)
            elif want is False:
                out.append(m <= -e)
            else:
                out.append(z3.Or(m >= e, m <= -e))
        return out

    def witness(self, assumptions: tuple, confirm, *, extra=None,
                conditions: list[tuple[Node, bool | None]] = ()) -> tuple[dict | None, object]:
        """A complete state for a satisfiable question that `confirm(state, model)` accepts
        (the runtime evaluator's verdict), trying ever more robust models; else (None, model)."""
        r = self.ask(*assumptions, extra=extra)
        if r != SAT:
            return None, None
        model = self.model()
        state = self.state(model)
        if confirm(state, model):
            return state, model
        first = model
        for eps in (1e-9, 1e-6, 1e-3):
            more = self.robust(list(conditions), eps)
            if self.ask(*assumptions, extra=list(extra or []) + more) == SAT:
                model = self.model()
                state = self.state(model)
                if confirm(state, model):
                    return state, model
        return None, first


def condition_nodes(spec, cids) -> list[tuple[Node, None]]:
    """Every constraint in cids, to be kept off its boundary on whichever side it is."""
    return [(spec.constraints[c].holds, None) for c in cids]

