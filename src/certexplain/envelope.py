"""The Envelope: a loaded, certified spec and its safety controller (decide, decide_batch),
and the entry points of the engines that explain and verify it."""
from __future__ import annotations

from functools import cached_property
from pathlib import Path

import numpy as np

from .backends.runtime import EVAL_ERRORS, compile_envelope
from .decision import BatchDecision, Decision
from .errors import QueryError, StateError
from .ir.passes import Lowering
from .loader import load_spec
from .spec import Spec
from .state import input_errors, normalize, plain, reading_problem
from .robust import has_interval
from .units import margin_units


_NINF = float("-inf")


class Envelope:
    """A safety envelope: state domain, certified parameters P, constraints, behaviours."""

    def __new__(cls, spec: Spec, *args, **kwargs):
        """A spec whose constraints read the state over time gets a TemporalEnvelope (a
        controller with memory; certexplain.temporal)."""
        if cls is Envelope:
            from .temporal.model import is_temporal
            if is_temporal(spec):
                from .temporal.envelope import TemporalEnvelope
                return super().__new__(TemporalEnvelope)
        return super().__new__(cls)

    def __init__(self, spec: Spec):
        self.spec = spec
        self._lowerings: dict[str, Lowering] = {"exact": Lowering(spec, "exact")}
        self._encodings: dict = {}
        self._evaluate, self.constraint_ids, self.source = compile_envelope(spec, self._lowerings["exact"])
        self._index = {c: i for i, c in enumerate(self.constraint_ids)}
        self._varset = frozenset(spec.variables)
        self._plain = plain
        if spec.collections and spec.layout is None:     # member lists go to the runtime
            self._varset |= frozenset(spec.collections)
            self._plain = _plain_or_members
        self._chains: dict[str, tuple] = {}
        units = margin_units(spec)
        self.margin_units = tuple(units[c] for c in self.constraint_ids)
        self._robust = None
        if any(v.uncertainty for v in spec.variables.values()):   # readings are boxes
            robust = self.robust()
            self.decide, self.margins, self.permitted = robust.decide, robust.margins, robust.permitted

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
    def vocabulary_digest(self) -> str:
        """The digest of the dialogue vocabulary (lexicon, docs, says); not in `digest`."""
        return self.spec.vocabulary_digest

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

    @property
    def collections(self) -> list[str]:
        return list(self.spec.collections)

    def check_behaviour(self, name: str, what: str = "behaviour") -> str:
        if name not in self.spec.behaviours:
            raise QueryError(f"{what} {name!r} is not a behaviour of {self.id} "
                             f"(behaviours: {', '.join(self.spec.behaviours)})")
        return name

    def decide(self, state: dict, request: str | None = None) -> Decision:
        """u_t: the first permitted behaviour along the candidate's fallback chain."""
        if state.__class__ is not dict or not self._varset.issuperset(state) or not self._plain(state):
            state = normalize(self.spec, state)
            if has_interval(state):
                return self.robust().decide(state, request)
        candidate = self.spec.nominal if request is None else request
        choose = self._chains.get(candidate) or self._chain(candidate)
        m, bad = self._evaluate(state)
        behaviour, active, binding = choose(m)
        errors = self._errors(state, bad, m) if bad is not None or _NINF in m else []
        return Decision(behaviour, candidate, request, active, binding, self.constraint_ids, m,
                        state, errors, self.margin_units)

    def _chain(self, candidate: str):
        """The candidate's fallback chain as generated code: `choose(margins) -> (behaviour,
        active, binding)`, one test per behaviour along the chain (and the terminal
        behaviour when none is permitted: fail safe)."""
        lines = ["def choose(m):"]
        if self.constraint_ids:
            lines.append(f"    {''.join(f'm{i}, ' for i in range(len(self.constraint_ids)))}= m")
        lines += self.chain_code(candidate, lambda b, a, bi: f"({b}, {a}, {bi})")
        ids = self.constraint_ids
        ns = {"_pick": lambda m, idx: tuple(ids[i] for i in idx if not m[i] >= 0)}
        exec(compile("\n".join(lines), f"<certexplain-chain:{candidate}>", "exec"), ns)
        self._chains[candidate] = ns["choose"]
        return ns["choose"]

    def chain_code(self, candidate: str, result) -> list[str]:
        """The body of the candidate's chain over locals `m0, m1, ...` (the margins, `m` their
        tuple): lines that return `result(behaviour, active, binding)`, each argument the
        code of that value (`_pick` picks the violated constraints of a long list)."""
        self.check_behaviour(candidate, "request")
        index, ids, spec = self._index, self.constraint_ids, self.spec

        def pick(idx: tuple[int, ...]) -> str:       # the violated ones among idx, in order
            if len(idx) > 32:                        # no deep expression for the compiler
                return f"_pick(m, {idx!r})"
            return " + ".join(f"(({ids[i]!r},) if not m{i} >= 0 else ())" for i in idx) or "()"

        lines = []
        skipped: set[int] = set()
        before: tuple[int, ...] = ()
        for k, b in enumerate(spec.chain(candidate) + [None]):
            act = tuple(sorted(skipped))
            name = repr(b if b is not None else spec.terminal)
            if not k:
                ret = [f"return {result(name, '()', '()')}"]
            elif act == before:                      # active and binding are the same
                ret = [f"_a = {pick(act)}", f"return {result(name, '_a', '_a')}"]
            else:
                ret = [f"return {result(name, pick(act), pick(before))}"]
            if b is None:
                lines.extend(f"    {r}" for r in ret)
                break
            req = tuple(sorted(index[c] for c in spec.behaviours[b].requires))
            test = " and ".join(f"m{i} >= 0" for i in req) or "True"
            lines.append(f"    if {test}:")
            lines.extend(f"        {r}" for r in ret)
            skipped |= set(req)
            before = req
        return lines

    def _errors(self, state, bad, m) -> list[dict]:
        out = input_errors(self.spec, state, bad or [])
        blamed = {c for e in out for c in e["constraints"]}
        if self.spec.collections and self.spec.layout is None:
            from .members import empty_any
            blamed |= empty_any(self.spec, state)
        for cid, v in zip(self.constraint_ids, m):
            if v == float("-inf") and cid not in blamed:
                out.append({"constraint": cid, "problem": "undefined here (division by zero, square "
                            "root of a negative number, or overflow): treated as violated"})
        return out

    def margins(self, state: dict) -> dict[str, float]:
        state = self.state(state)
        if has_interval(state):
            return self.robust().margins(state)
        m, _ = self._evaluate(state)
        return dict(zip(self.constraint_ids, m))

    def permitted(self, behaviour: str, state: dict) -> bool:
        state = self.state(state)
        if has_interval(state):
            return self.robust().permitted(behaviour, state)
        m, _ = self._evaluate(state)
        return all(m[self._index[c]] >= 0 for c in self.spec.behaviours[self.check_behaviour(behaviour)].requires)

    # uncertainty (docs/uncertainty.md) -------------------------------------------------
    @property
    def uncertain(self) -> bool:
        """Whether some variable declares an uncertainty (the controller decides over boxes)."""
        return self._robust is not None and bool(self._robust.declared)

    def robust(self):
        """The robust controller (robust.py): decisions over boxes of readings."""
        if self._robust is None:
            from .robust import RobustController
            self._robust = RobustController(self)
        return self._robust

    def decide_batch(self, columns: dict, request: str | None = None, *,
                     points: bool = False) -> BatchDecision:
        """Decisions over numpy columns (one array per variable, aligned). `points`: every
        reading is exact (no box, whatever the declared uncertainties)."""
        if not isinstance(columns, dict):
            raise StateError(f"decide_batch takes a dict of columns, got {type(columns).__name__}")
        if not points and (self.uncertain or any(isinstance(c, dict) for c in columns.values())):
            return self.robust().decide_batch(columns, request)
        known = self._varset
        if self.spec.collections and self.spec.layout is None:    # padded member columns
            known = known | {f"{c}.{f}" for c, coll in self.spec.collections.items()
                             for f in coll.fields}
        unknown = [k for k in columns if k not in known]
        if unknown:
            raise StateError(f"column {unknown[0]!r} names no variable of {self.id} "
                             f"(variables: {', '.join(self.spec.variables)})")
        candidate = self.spec.nominal if request is None else self.check_behaviour(request, "request")
        holds, margins, oks, n = self._batch(columns)
        requires = {b: beh.requires for b, beh in self.spec.behaviours.items()}
        out = BatchDecision(None, candidate, holds, margins, requires, n,
                            {v: ~ok for v, ok in oks.items() if not ok.all()})
        chain = self.spec.chain(candidate)
        names = np.array(chain + [self.spec.terminal])
        idx = np.full(n, len(chain), dtype=np.intp)
        for i in range(len(chain) - 1, -1, -1):
            idx[out.permitted[chain[i]]] = i
        out.behaviour = names[idx]
        return out

    @cached_property
    def _batch(self):
        from .backends.batch import BatchEvaluator
        return BatchEvaluator(self.spec, self._lowerings["exact"])

    # lowering and solver encodings (shared by explain/ and verify/) -------------------
    def lowering(self, mode: str = "exact") -> Lowering:
        """The IR passes of this envelope in `mode` (exact reals | the float64 model)."""
        if mode not in self._lowerings:
            self._lowerings[mode] = Lowering(self.spec, mode)
        return self._lowerings[mode]

    def encoding(self, mode: str = "exact"):
        """The z3 terms of this envelope in `mode`, built once and shared by every question."""
        if mode not in self._encodings:
            from .solve.encoding import Encoding
            self._encodings[mode] = Encoding(self, mode)
        return self._encodings[mode]

    # explanations and verification (the engines live in explain/ and verify/) --
    def why(self, state: dict, request: str | None = None, **options):
        from .explain.why import why
        return why(self, state, request, **options)

    def why_not(self, state: dict, behaviour: str, **options):
        from .explain.why_not import why_not
        return why_not(self, state, behaviour, **options)

    def what_if(self, state: dict, changes: dict, target: str | None = None, **options):
        from .explain.what_if import what_if
        return what_if(self, state, changes, target=target, **options)

    def counterfactual(self, state: dict, target: str, metric: str = "l1", **options):
        from .explain.counterfactual import counterfactual
        return counterfactual(self, state, target, metric=metric, **options)

    def check(self, **options):
        from .verify.check import check
        return check(self, **options)

    def native(self):
        """The controller compiled to C, with decide / decide_batch / controller() (docs/native.md)."""
        from .native import native
        return native(self)

    def controller(self):
        """The stateful controller (`ctl.step(state)` per tick); for an envelope without
        memory every step is `decide` (a `t` in the state is checked and otherwise unused)."""
        from .temporal.controller import Controller
        return Controller(self)

    # facts and text ------------------------------------------------------------
    @cached_property
    def _define_fns(self):
        from .backends.runtime import compile_expr
        low = self._lowerings["exact"]
        return {name: compile_expr(node, self.spec, lowering=low)
                for name, node in self.spec.defines.items()}

    def values(self, state: dict) -> dict[str, object]:
        """Every named quantity in a state: usable readings, `P.name` parameters and
        definitions. An unusable reading, and a definition that cannot be computed from
        the usable ones, is absent, never guessed (no "nan m away")."""
        state = self.state(state)
        out: dict[str, object] = {f"P.{p.name}": p.value for p in self.spec.parameters.values()}
        variables = self.spec.variables
        good = {k: v for k, v in state.items() if k in variables and not reading_problem(variables[k], v)}
        if has_interval(good):                   # interval readings: at their centres
            from .readings import centres
            good = centres(self.spec, good)
        out.update(good)
        if self.spec.collections and self.spec.layout is None:
            from .members import usable
            good.update(usable(self.spec, state))
            out.update(usable(self.spec, state))          # C: the member list (all usable)
        for name, fn in self._define_fns.items():
            try:
                v = fn(good)
            except (KeyError, *EVAL_ERRORS):   # missing/bad reading or undefined arithmetic
                continue
            if not (isinstance(v, float) and v - v != 0):
                out[name] = v
        if self.spec.collections and self.spec.layout is None:
            from .members import member_values
            out.update(member_values(self, state, out))
        return out

    def says(self, cid: str, state: dict, values: dict | None = None) -> str:
        """The constraint's `says` template filled in for this state (its condition if none)."""
        from .template import render
        if cid not in self.spec.constraints:
            raise QueryError(f"{cid!r} is not a constraint of {self.id} "
                             f"(constraints: {', '.join(self.spec.constraints)})")
        c = self.spec.constraints[cid]
        if not c.says:
            return c.text
        values = values if values is not None else self.values(state)
        if c.binders and self.spec.layout is None:
            from .members import say_values
            values = say_values(self, cid, values)
        return render(c.says, values)


def _plain_or_members(state: dict) -> bool:
    """plain(), with member lists left to the runtime's reader (it checks them)."""
    for v in state.values():
        c = v.__class__
        if c is not float and c is not int and c is not str and c is not bool and c is not list \
                and v is not None:
            return False
    return True


def load(path: str | Path, *, lenient: bool = False) -> Envelope:
    """Load and check an envelope spec; raises certexplain.SpecError naming what is wrong."""
    return Envelope(load_spec(path, lenient=lenient))
