"""One solver session: the single layer between the engines (explain/, verify/) and z3.

A session is one incremental z3 solver over an envelope's domain in one mode. Questions
are asked under assumption literals:
  holds(c) -> c holds        fails(c) -> c fails
  permitted(b) / blocked(b)  -> behaviour b is permitted / blocked
  not_decision(a, b)         -> with candidate a the controller does not decide b
Each literal's definition, and the side conditions of every term a session uses, are
asserted the first time they are needed (and again after a `pop` took them away). One
core shrinker (`minimal_core`), one MUS enumerator (`marco`), one model decoder
(`state`). A timeout is `unknown`, never a verdict.

Build a session per question (`Session(env.encoding("exact"), deadline)`): what a question
finds never depends on the questions asked before it."""
from __future__ import annotations

from contextlib import contextmanager
from typing import Callable, Iterable

import z3

from ..ir import Node
from .deadline import Deadline
from .watchdog import limit
from .encoding import Encoding, Term

SAT, UNSAT, UNKNOWN = "sat", "unsat", "unknown"


def answer(r) -> str:
    return SAT if r == z3.sat else UNSAT if r == z3.unsat else UNKNOWN


class Session:
    """One incremental solver for one question (see module doc)."""

    def __init__(self, encoding: Encoding, deadline: Deadline | None = None, *,
                 solver: z3.Solver | None = None, names=None, scoped: bool = False):
        self.enc, self.spec = encoding, encoding.spec
        self.deadline = deadline or Deadline(None)
        self.solver = solver if solver is not None else z3.Solver()
        self.solver.set("unsat_core", True)
        self.checks = 0
        self._level: list[dict[int, object]] = [{}]  # terms asserted at each push level
        self._lits: dict[tuple, z3.BoolRef] = {}
        self._defined: dict[int, int] = {}           # literal id -> level of its definition
        self._define: dict[int, Callable[[], list]] = {}
        self.scoped, self._defining = scoped, False  # scoped: definitions per question
        self.model: z3.ModelRef | None = None
        self.core_ids: set[int] = set()
        self.add(*(encoding.domain if names is None else encoding.domain_of(names)))

    # assertions ----------------------------------------------------------------------
    def _known(self, key: int) -> bool:
        return any(key in s for s in self._level)

    def add(self, *terms) -> None:
        """Assert z3 terms in the current scope."""
        for t in terms:
            k = t.get_id()
            if not self._known(k):
                self._level[-1][k] = t                   # (kept alive: z3 ids are reused)
                self.solver.add(t)

    def use(self, t: Term):
        """The term, with its side conditions asserted."""
        self.add(*t.sides)
        return t.term

    def condition(self, node: Node, *, lazy: bool = False):
        return self.use(self.enc.condition(node, lazy=lazy))

    def prepared(self, node: Node):
        return self.use(self.enc.term(node))

    @contextmanager
    def scope(self):
        """Facts asserted inside are gone afterwards (literal definitions made inside too)."""
        self.solver.push()
        self._level.append({})
        try:
            yield self
        finally:
            self.solver.pop()
            gone = self._level.pop()
            self._defined = {k: lvl for k, lvl in self._defined.items() if lvl < len(self._level)}
            del gone

    # literals ------------------------------------------------------------------------
    def _lit(self, key: tuple, define: Callable[[], list]) -> z3.BoolRef:
        lit = self._lits.get(key)
        if lit is None:
            lit = self._lits[key] = z3.Bool("!".join(("L",) + tuple(str(k) for k in key)))
        self._define[lit.get_id()] = define
        if lit.get_id() not in self._defined and (not self.scoped or self._defining):
            self._defined[lit.get_id()] = len(self._level) - 1
            self.solver.add(*define())
        return lit

    def _define_for(self, assumptions) -> None:
        """(scoped sessions) the definitions the assumption literals need, in this scope."""
        self._defining = True
        try:
            for a in assumptions:
                lit = a.arg(0) if z3.is_not(a) else a
                k = lit.get_id()
                if k in self._define and k not in self._defined:
                    self._defined[k] = len(self._level) - 1
                    self.solver.add(*self._define[k]())
        finally:
            self._defining = False

    def holds(self, cid: str) -> z3.BoolRef:
        return self._lit(("h", cid), lambda: [z3.Implies(self._lits[("h", cid)],
                                                          self.use(self.enc.holds(cid)))])

    def fails(self, cid: str) -> z3.BoolRef:
        return self._lit(("n", cid), lambda: [z3.Implies(self._lits[("n", cid)],
                                                          z3.Not(self.use(self.enc.holds(cid))))])

    def permitted(self, b: str) -> z3.BoolRef:
        req = self.spec.behaviours[b].requires

        def define():
            return [z3.Implies(self._lits[("p", b)], z3.And(*[self.holds(c) for c in req]))] if req else []
        return self._lit(("p", b), define)

    def blocked(self, b: str) -> z3.BoolRef:
        req = self.spec.behaviours[b].requires

        def define():
            lit = self._lits[("q", b)]
            return [z3.Implies(lit, z3.Or(*[self.fails(c) for c in req]))] if req else [z3.Not(lit)]
        return self._lit(("q", b), define)

    def not_decision(self, candidate: str, b: str) -> z3.BoolRef:
        key = ("d", candidate, b)
        return self._lit(key, lambda: [z3.Implies(self._lits[key], self.use(
            self.enc.decision_of(candidate)) != self.enc.behaviour(b))])

    def fact(self, name: str, value) -> z3.BoolRef:
        """A literal for `variable == value` (sufficient reasons)."""
        key = ("f", name, repr(value))
        return self._lit(key, lambda: [z3.Implies(self._lits[key],
                                                  self.enc.var(name) == self.enc.value(name, value))])

    def literal(self, key: tuple, formula) -> z3.BoolRef:
        """A literal for an arbitrary z3 formula (already with its sides asserted)."""
        return self._lit(("x",) + key, lambda: [z3.Implies(self._lits[("x",) + key], formula)])

    # checks ----------------------------------------------------------------------------
    def check(self, *assumptions, facts: Iterable = (), model: bool = True) -> str:
        """sat / unsat / unknown under the assumptions (and facts asserted in a scope);
        `model=False` when the answer alone is wanted (reading a model costs time)."""
        facts = list(facts)
        if self.scoped and not self._defining and len(self._level) == 1:
            with self.scope():                   # a question's literals live in its scope
                self._define_for(assumptions)
                self.add(*facts)
                self._defining = True            # nested uses define at once, in scope
                try:
                    return self._check(assumptions, model)
                finally:
                    self._defining = False
        if facts:
            with self.scope():
                self.add(*facts)
                return self.check(*assumptions, model=model)
        return self._check(assumptions, model)

    def _check(self, assumptions, model: bool) -> str:
        self.checks += 1
        if self.deadline.expired():
            self.model, self.core_ids = None, set()
            return UNKNOWN
        with limit(self.deadline.end) as armed:
            r = answer(self.solver.check(*assumptions))
        if armed is not None and armed.fired:    # interrupted at the deadline: no verdict
            r = UNKNOWN
        try:
            self.model = self.solver.model() if r == SAT and model else None
        except z3.Z3Exception:
            self.model, r = None, UNKNOWN
        self.core_ids = {c.get_id() for c in self.solver.unsat_core()} if r == UNSAT else set()
        return r

    def in_core(self, lits) -> list:
        return [x for x in lits if x.get_id() in self.core_ids]

    def minimal_core(self, lits: list, *, fixed: tuple = ()) -> tuple[list, bool]:
        """A subset-minimal unsat subset of `lits` (with `fixed` always assumed), and
        whether minimality is proved (False if some removal test came back unknown)."""
        if self.check(*fixed, *lits, model=False) != UNSAT:
            return [], False
        keep = self.in_core(lits) or list(lits)
        proved, i = True, 0
        while i < len(keep):
            trial = keep[:i] + keep[i + 1:]
            r = self.check(*fixed, *trial, model=False)
            if r == UNSAT:
                keep = self.in_core(trial) or trial
            else:
                proved = proved and r == SAT
                i += 1
        return keep, proved

    def marco(self, lits: list) -> tuple[list[list], bool]:
        """Every minimal unsatisfiable subset of `lits` (MARCO, Liffiton et al.): a map
        solver proposes unexplored seeds; satisfiable ones grow to maximal satisfiable
        subsets (blocked downwards), unsatisfiable ones shrink to MUSes (blocked upwards).
        Returns (cores, complete): complete is False on timeout."""
        if not lits:
            return [], True
        r = self.check(*lits, model=False)
        if r == SAT:
            return [], True
        if r == UNKNOWN:
            return [], False
        pick = {x.get_id(): z3.Bool(f"marco!{i}") for i, x in enumerate(lits)}
        m = z3.Solver()
        cores: list[list] = []
        seed: list | None = list(lits)
        unsat = self.in_core(lits) or list(lits)
        while True:
            if seed is None:
                if m.check() != z3.sat:
                    return cores, True
                model = m.model()
                seed = [x for x in lits if not z3.is_false(model.eval(pick[x.get_id()]))]
                unsat = None
            if unsat is None:
                r = self.check(*seed, model=False)
                if r == UNKNOWN:
                    return cores, False
                if r == SAT:
                    mss = self._grow(seed, lits)
                    if mss is None:
                        return cores, False
                    ids = {x.get_id() for x in mss}
                    m.add(z3.Or([pick[x.get_id()] for x in lits if x.get_id() not in ids]))
                    seed = None
                    continue
                unsat = self.in_core(seed) or seed
            mus, proved = self.minimal_core(unsat)
            if not proved:
                return cores, False
            cores.append(mus)
            m.add(z3.Or([z3.Not(pick[x.get_id()]) for x in mus]))
            seed = None

    def _grow(self, seed: list, lits: list):
        out = list(seed)
        for x in lits:
            if any(x.eq(y) for y in out):
                continue
            r = self.check(*out, x, model=False)
            if r == UNKNOWN:
                return None
            if r == SAT:
                out.append(x)
        return out

    # witnesses ---------------------------------------------------------------------------
    def robust(self, conditions, eps) -> list:
        """Facts keeping each condition at least eps from its boundary on the wanted side
        (None: either side), so that float rounding of a witness cannot flip it."""
        out = []
        e = z3.RealVal(str(eps))
        for node, want in conditions:
            m = self.use(self.enc.margin(node))
            if want is True:
                out.append(m >= e)
            elif want is False:
                out.append(m <= -e)
            else:
                out.append(z3.Or(m >= e, m <= -e))
        return out

    def witness(self, assumptions: tuple, confirm, *, facts=(), conditions=()):
        """A complete state for a satisfiable question that `confirm(state, model)` accepts
        (the runtime evaluator's verdict), trying ever more robust models; (None, first
        model) when none is confirmed, (None, None) when the question is not sat."""
        if self.check(*assumptions, facts=facts) != SAT:
            return None, None
        model = self.model
        state = self.state(model)
        if confirm(state, model):
            return state, model
        first = model
        for eps in (1e-9, 1e-6, 1e-3):
            more = self.robust(list(conditions), eps)
            if self.check(*assumptions, facts=list(facts) + more) == SAT:
                state = self.state(self.model)
                if confirm(state, self.model):
                    return state, self.model
        return None, first

    # models ------------------------------------------------------------------------------
    def values(self, names, model=None) -> dict:
        """Exact values of the named variables in the last model (Fraction, int, bool, str)."""
        return self.enc.z3.decode(model or self.model, names)

    def state(self, model=None) -> dict:
        """A complete state (every variable) as the floats the runtime reads."""
        vals = self.values(self.spec.variables, model)
        return {n: float(v) if self.spec.variables[n].type.kind == "real" else v
                for n, v in vals.items()}

    def behaviour_of(self, term, model=None) -> str:
        return self.enc.behaviour_of(model or self.model, term)


__all__ = ["Session", "SAT", "UNSAT", "UNKNOWN", "answer", "Deadline"]
