"""The Envelope: a loaded, certified spec and its safety controller (contract §3, §5)."""
from __future__ import annotations

from functools import cached_property
from pathlib import Path

import numpy as np

from .backends.runtime import EVAL_ERRORS, compile_envelope
from .decision import BatchDecision, Decision
from .errors import QueryError, StateError
from .loader import load_spec
from .spec import Spec
from .state import input_errors, normalize, plain


class Envelope:
    """A safety envelope: state domain, certified parameters P, constraints, behaviours."""

    def __init__(self, spec: Spec):
        self.spec = spec
        self._evaluate, self.constraint_ids, self.source = compile_envelope(spec)
        self._index = index = {c: i for i, c in enumerate(self.constraint_ids)}
        self._varset = frozenset(spec.variables)
        self._chains = {b: tuple((x, tuple(index[c] for c in sorted(
            spec.behaviours[x].requires, key=index.__getitem__))) for x in spec.chain(b))
            for b in spec.behaviours}

    # identity ----------------------------------------------------------------
    @property
    def id(self) -> str:
        return self.spec.id

    @property
    def version(self) -> str:
        return self.spec.version

    @property
    def digest(self) -> str:
        return self.spec.digest

    @property
    def behaviours(self) -> list[str]:
        return list(self.spec.behaviours)

    @property
    def variables(self) -> list[str]:
        return list(self.spec.variables)

    def __repr__(self) -> str:
        return f"<Envelope {self.id} {self.version} {self.digest[:12]}>"

    # controller --------------------------------------------------------------
    def state(self, state: dict) -> dict:
        """Validate a state's keys (flattening nested objects); values are checked per tick."""
        if state.__class__ is dict and self._varset.issuperset(state) and plain(state):
            return state
        return normalize(self.spec, state)

    def check_behaviour(self, name: str, what: str = "behaviour") -> str:
        if name not in self.spec.behaviours:
            raise QueryError(f"{what} {name!r} is not a behaviour of {self.id} "
                             f"(behaviours: {', '.join(self.spec.behaviours)})")
        return name

    def decide(self, state: dict, request: str | None = None) -> Decision:
        """u_t: the first permitted behaviour along the candidate's fallback chain."""
        if state.__class__ is not dict or not self._varset.issuperset(state) or not plain(state):
            state = normalize(self.spec, state)
        candidate = self.spec.nominal if request is None else request
        chain = self._chains.get(candidate)
        if chain is None:
            self.check_behaviour(candidate, "request")
        m, bad = self._evaluate(state)
        active: set[int] = set()
        binding: list[int] = []
        behaviour = None
        for bid, req in chain:
            viol = [i for i in req if not m[i] >= 0]
            if not viol:
                behaviour = bid
                break
            active.update(viol)
            binding = viol
        if behaviour is None:                 # nothing in the chain is permitted: fail safe
            behaviour = self.spec.terminal
        ids = self.constraint_ids
        errors = []
        if bad is not None or float("-inf") in m:
            errors = self._errors(state, bad, m)
        return Decision(behaviour, candidate, request,
                        tuple(ids[i] for i in sorted(active)) if active else (),
                        tuple(ids[i] for i in binding) if behaviour != candidate else (),
                        ids, m, state, errors)

    def _errors(self, state, bad, m) -> list[dict]:
        out = input_errors(self.spec, state, bad or [])
        blamed = {c for e in out for c in e["constraints"]}
        for cid, v in zip(self.constraint_ids, m):
            if v == float("-inf") and cid not in blamed:
                out.append({"constraint": cid, "problem": "undefined here (division by zero, square "
                            "root of a negative number, or overflow): treated as violated"})
        return out

    def margins(self, state: dict) -> dict[str, float]:
        m, _ = self._evaluate(self.state(state))
        return dict(zip(self.constraint_ids, m))

    def permitted(self, behaviour: str, state: dict) -> bool:
        m, _ = self._evaluate(self.state(state))
        return all(m[self._index[c]] >= 0 for c in self.spec.behaviours[self.check_behaviour(behaviour)].requires)

    def decide_batch(self, columns: dict, request: str | None = None) -> BatchDecision:
        """Decisions over numpy columns (one array per variable, aligned)."""
        from .backends.batch import evaluate_batch
        unknown = [k for k in columns if k not in self._varset]
        if unknown:
            raise StateError(f"column {unknown[0]!r} names no variable of {self.id} "
                             f"(variables: {', '.join(self.spec.variables)})")
        candidate = self.spec.nominal if request is None else self.check_behaviour(request, "request")
        holds, margins, oks, n = evaluate_batch(self.spec, columns)
        permitted = {}
        for b, beh in self.spec.behaviours.items():
            p = np.ones(n, dtype=bool)
            for c in beh.requires:
                p &= holds[c]
            permitted[b] = p
        chain = self.spec.chain(candidate)
        names = np.array(chain + [self.spec.terminal])
        idx = np.full(n, len(chain), dtype=np.intp)
        for i in range(len(chain) - 1, -1, -1):
            idx[permitted[chain[i]]] = i
        return BatchDecision(names[idx], candidate, holds, margins, permitted,
                             {v: ~ok for v, ok in oks.items() if not ok.all()})

    # explanations and verification (the engines live in explain/ and verify/) --
    def why(self, state: dict, request: str | None = None):
        from .explain.why import why
        return why(self, state, request)

    def why_not(self, state: dict, behaviour: str):
        from .explain.why_not import why_not
        return why_not(self, state, behaviour)

    def what_if(self, state: dict, changes: dict, target: str | None = None, **options):
        from .explain.what_if import what_if
        return what_if(self, state, changes, target=target, **options)

    def counterfactual(self, state: dict, target: str, metric: str = "l1", **options):
        from .explain.counterfactual import counterfactual
        return counterfactual(self, state, target, metric=metric, **options)

    def check(self, **options):
        from .verify.check import check
        return check(self, **options)

    # facts and text ------------------------------------------------------------
    @cached_property
    def _define_fns(self):
        from .backends.runtime import compile_expr
        return {name: compile_expr(node, self.spec) for name, node in self.spec.defines.items()}

    def values(self, state: dict) -> dict[str, object]:
        """Every named quantity in a state: variables, `P.name` parameters and definitions.

        A definition that cannot be computed (a bad reading) is absent, never guessed."""
        state = self.state(state)
        out: dict[str, object] = {f"P.{p.name}": p.value for p in self.spec.parameters.values()}
        out.update(state)
        for name, fn in self._define_fns.items():
            try:
                out[name] = fn(state)
            except (KeyError, *EVAL_ERRORS):   # missing/bad reading or undefined arithmetic
                pass
        return out

    def says(self, cid: str, state: dict, values: dict | None = None) -> str:
        """The constraint's `says` template filled in for this state (its condition if none)."""
        from .template import render
        c = self.spec.constraints[cid]
        if not c.says:
            return c.text
        return render(c.says, values if values is not None else self.values(state))

    @cached_property
    def z3(self):
        """The envelope's z3 encoding (built once, shared by the engines)."""
        from .backends.z3backend import Z3Encoder
        return Z3Encoder(self.spec)


def load(path: str | Path, *, lenient: bool = False) -> Envelope:
    """Load and check an envelope spec; raises certexplain.SpecError naming what is wrong."""
    return Envelope(load_spec(path, lenient=lenient))
