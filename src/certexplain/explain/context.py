"""Per-envelope solver state shared by the explanation engines.

One incremental z3 solver per envelope holds what never changes between questions: the
sqrt axioms, the variables' ranges, and one assumption literal per constraint
(`req!c -> holds(c)`) and per (candidate, behaviour) pair (`dec!a!b -> decision_of(a) != b`).
A question pushes its own facts (pinned readings, cost bounds), checks under assumptions,
and pops, so nothing is re-encoded or re-asserted from one question to the next."""
from __future__ import annotations

import time

import z3

from ..ir import iter_nodes, nnf
from ..state import reading_problem

class Context:
    """z3 terms and incremental solvers for one envelope (build with `Context.of(env)`)."""

    def __init__(self, env):
        self.env, self.spec, self.enc = env, env.spec, env.z3
        enc, spec = self.enc, self.spec
        self.holds = {cid: enc.holds(cid) for cid in spec.constraints}
        self.decision_of = {b: enc.decision_of(b) for b in spec.behaviours}
        self.req = {cid: z3.Bool(f"req!{cid}") for cid in spec.constraints}
        self.not_decision: dict[tuple[str, str], z3.BoolRef] = {}
        self.solver = z3.Solver()
        self.solver.set("unsat_core", True)
        s = self.solver
        s.add(*enc.domain())
        for cid, lit in self.req.items():
            s.add(z3.Implies(lit, self.holds[cid]))
        for cand, term in self.decision_of.items():
            for b, const in enc.behaviour_consts.items():
                lit = z3.Bool(f"dec!{cand}!{b}")
                self.not_decision[cand, b] = lit
                s.add(z3.Implies(lit, term != const))
        self._optimize = None
        self._linear: dict[tuple, bool] = {}
        self.nlp_cache: dict = {}                  # nlp.py: one IPOPT problem per shape
        self._axioms = 0
        self.sync_axioms()

    @classmethod
    def of(cls, env) -> "Context":
        ctx = env.__dict__.get("_explain_context")
        if ctx is None:
            ctx = env.__dict__["_explain_context"] = cls(env)
        return ctx

    def sync_axioms(self) -> None:
        """Assert the encoder's auxiliary axioms created since the last call."""
        new = self.enc.axioms[self._axioms:]
        if new:
            self.solver.add(*new)
            if self._optimize is not None:
                self._optimize.add(*new)
            self._axioms = len(self.enc.axioms)

    @property
    def optimize(self) -> z3.Optimize:
        """A cached z3 Optimize with the same permanent facts (for linear objectives)."""
        if self._optimize is None:
            o = z3.Optimize()
            o.add(*self.enc.domain())
            o.add(*self.enc.axioms)
            self._optimize = o
        return self._optimize

    # facts -------------------------------------------------------------------
    def requirements(self, behaviour: str) -> tuple[str, ...]:
        """b.requires in spec order."""
        req = set(self.spec.behaviours[behaviour].requires)
        return tuple(c for c in self.spec.constraints if c in req)

    def reads(self, constraints) -> list[str]:
        """Variables the constraints read, in spec order."""
        used = set()
        for c in constraints:
            used |= self.spec.constraints[c].variables
        return [v for v in self.spec.variables if v in used]

    def bad_readings(self, state: dict, names) -> dict[str, str]:
        """{variable: problem} for the unusable readings among names."""
        out = {}
        for n in names:
            p = reading_problem(self.spec.variables[n], state.get(n))
            if p:
                out[n] = p
        return out

    def pin(self, state: dict, names) -> list[z3.BoolRef]:
        return self.enc.pin(state, names)

    def is_linear(self, constraints, free) -> bool:
        """Whether the constraints are linear (piecewise) in the free variables."""
        key = (tuple(constraints), tuple(sorted(free)))
        if key not in self._linear:
            self._linear[key] = _linear(
                [nnf(self.spec.constraints[c].holds) for c in constraints], set(free))
        return self._linear[key]


def _linear(roots, free: set[str]) -> bool:
    touches: dict[int, bool] = {}

    def has(n) -> bool:
        k = id(n)
        if k not in touches:
            touches[k] = any(m.op == "var" and m.value in free for m in iter_nodes(n))
        return touches[k]

    for root in roots:
        for n in iter_nodes(root):
            if n.op == "mul" and has(n.args[0]) and has(n.args[1]):
                return False
            if n.op == "div" and has(n.args[1]):
                return False
            if n.op in ("pow", "sqrt") and has(n.args[0]) and not (n.op == "pow" and n.value <= 1):
                return False
    return True


class Deadline:
    """A wall-clock budget; `ms()` is what is left, for z3's per-check timeout."""

    def __init__(self, seconds: float | None):
        self.end = None if seconds is None else time.perf_counter() + seconds

    def left(self) -> float:
        return float("inf") if self.end is None else self.end - time.perf_counter()

    def expired(self) -> bool:
        return self.left() <= 0

    def ms(self) -> int:
        left = self.left()
        return 0 if left == float("inf") else max(1, int(left * 1000))


def check(solver, deadline: Deadline, *assumptions):
    """solver.check under the deadline; returns z3.sat / unsat / unknown."""
    if deadline.expired():
        return z3.unknown
    solver.set("timeout", deadline.ms() if deadline.end is not None else 4294967295)
    return solver.check(*assumptions)
