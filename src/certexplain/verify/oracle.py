"""An incremental z3 solver over an envelope's domain, asked questions by assumption literals.

The domain and the sqrt axioms are asserted once. A question is a set of literals
(`h!c`: constraint c holds, `n!c`: it fails, `p!b`: behaviour b is permitted, `q!b`: it is
blocked); inside a push/pop scope the solver gets just the definitions those literals need
and is checked under them as assumptions, so cores come from `unsat_core()` (made
subset-minimal by deletion) and what the solver learns about the domain is kept.
An `unknown` answer stays `unknown`."""
from __future__ import annotations

import z3

from ..ir import Node, margin as ir_margin

SAT, UNSAT, UNKNOWN = "sat", "unsat", "unknown"


def _answer(r) -> str:
    return SAT if r == z3.sat else UNSAT if r == z3.unsat else UNKNOWN


class Oracle:
    """Questions about one envelope, answered by one incremental z3 solver.

    Literal definitions are one-directional (`h!c -> holds(c)`, `n!c -> not holds(c)`,
    `p!b -> permitted(b)`, `q!b -> not permitted(b)`). With incremental=False every question
    gets a fresh solver instead (the naive baseline of the benchmark)."""

    def __init__(self, env, timeout_ms: int = 10000, incremental: bool = True,
                 float_model: bool = False):
        from ..backends.z3backend import Z3Encoder
        self.env, self.spec = env, env.spec
        self.enc = Z3Encoder(env.spec, float_model=True) if float_model else env.z3
        self.timeout_ms, self.incremental = timeout_ms, incremental
        self.questions = 0
        enc, spec = self.enc, self.spec
        self.h = {c: z3.Bool(f"h!{c}") for c in spec.constraints}
        self.n = {c: z3.Bool(f"n!{c}") for c in spec.constraints}
        self.p = {b: z3.Bool(f"p!{b}") for b in spec.behaviours}
        self.q = {b: z3.Bool(f"q!{b}") for b in spec.behaviours}
        self._defs: dict[int, list] = {}          # literal id -> its definition(s)
        self._deps: dict[int, list] = {}          # literal id -> literals its definition uses
        for c in spec.constraints:
            f = enc.holds(c)
            self._define(self.h[c], [z3.Implies(self.h[c], f)])
            self._define(self.n[c], [z3.Implies(self.n[c], z3.Not(f))])
        for b, beh in spec.behaviours.items():
            req = beh.requires
            self._define(self.p[b], [z3.Implies(self.p[b], z3.And(*[self.h[c] for c in req]))]
                         if req else [], [self.h[c] for c in req])
            self._define(self.q[b], [z3.Implies(self.q[b], z3.Or(*[self.n[c] for c in req]))]
                         if req else [z3.Not(self.q[b])], [self.n[c] for c in req])
        self._base = list(enc.domain())
        self._axioms_in = len(enc.axioms)
        self.solver = None
        if incremental:
            self.solver = self._fresh()
            self.solver.add(*enc.axioms)

    def _define(self, lit, formulas, deps=()):
        self._defs[lit.get_id()] = formulas
        self._deps[lit.get_id()] = list(deps)

    def _fresh(self) -> z3.Solver:
        s = z3.Solver()
        s.set("timeout", int(self.timeout_ms))
        s.add(*self._base)
        return s

    def _definitions(self, assumptions) -> list:
        """The definitions a question needs (the naive, one-solver-per-question mode)."""
        out, seen, todo = [], set(), [a.arg(0) if z3.is_not(a) else a for a in assumptions]
        while todo:
            lit = todo.pop()
            k = lit.get_id()
            if k in seen or k not in self._defs:
                continue
            seen.add(k)
            out += self._defs[k]
            todo += self._deps[k]
        return out

    def _sync_axioms(self):
        """Assert axioms of sqrt auxiliaries introduced since (e.g. by a property's formula)."""
        new = self.enc.axioms[self._axioms_in:]
        if new and self.incremental:
            self.solver.add(*new)
        self._axioms_in = len(self.enc.axioms)

    def formula(self, node: Node, *, lazy: bool = False) -> z3.BoolRef:
        f = self.enc.formula(node, lazy=lazy)
        self._sync_axioms()
        return f

    def ask(self, *assumptions, extra: list | None = None) -> str:
        """sat / unsat / unknown for: domain and the assumed literals and the extra formulas
        (asserted in a push/pop scope)."""
        self.questions += 1
        if not self.incremental:
            s = self._fresh()
            s.add(*self.enc.axioms, *self._definitions(assumptions), *(extra or []))
            r = s.check(*assumptions)
            self._last = s
            return _answer(r)
        s = self.solver
        s.push()
        try:
            s.add(*self._definitions(assumptions), *(extra or []))
            r = s.check(*assumptions)
            self._last_model = s.model() if r == z3.sat else None
            self._last_core = list(s.unsat_core()) if r == z3.unsat else None
        finally:
            s.pop()
        return _answer(r)

    def ask_fresh(self, *literals, extra: list | None = None) -> str:
        """The question in a fresh solver with the literals asserted (not assumed), so
        z3 may pick its nonlinear engine; used to confirm an `unsat` in the float model."""
        self.questions += 1
        s = self._fresh()
        s.add(*self.enc.axioms, *self._definitions(literals), *literals, *(extra or []))
        return _answer(s.check())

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

