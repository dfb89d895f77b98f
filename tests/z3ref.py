"""A fresh z3 solver over an envelope's lowered formulas, for tests that re-check an engine's
answer outside the engine's own session (no assumption literals, no shared state)."""
from __future__ import annotations

import z3


class Fresh:
    """A new solver with the envelope's domain; terms come with their side conditions."""

    def __init__(self, env, domain: bool = True, mode: str = "exact"):
        if env.spec.collections and env.spec.layout is None:
            # members: the instance of a state that lists none (the states these tests pin);
            # a test about members present passes their instance (certexplain.members.instance)
            from certexplain.members import instance
            env = instance(env, {})
        self.env, self.enc = env, env.encoding(mode)
        self.s = z3.Solver()
        if domain:
            self.s.add(*self.enc.domain)

    def use(self, t):
        self.s.add(*t.sides)
        return t.term

    def holds(self, cid):
        return self.use(self.enc.holds(cid))

    def permitted(self, b):
        return self.use(self.enc.permitted(b))

    def decision_of(self, c):
        return self.use(self.enc.decision_of(c))

    def behaviour(self, b):
        return self.enc.behaviour(b)

    def pin(self, state, names=None):
        names = list(state) if names is None else names
        self.s.add(*self.enc.pin(state, names))

    def add(self, *terms):
        self.s.add(*terms)

    def check(self):
        r = self.s.check()
        assert r != z3.unknown
        return r
