"""The robust controller: decisions over boxes of readings (docs/uncertainty.md).

A constraint holds only if it holds at every point of the readings' box; its status is
`holds`, `violated` (at every point) or `uncertain`. Permission needs `holds`; the decision
is then the first permitted behaviour along the candidate's chain, as always.

One generated evaluator per set of boxed variables (backends/robust.py), built on first
use and kept (a few sets occur in practice: the variables that declare an uncertainty,
and those an interval reading names). With no box of width the point evaluator decides,
so zero-width readings give exactly the decisions and margins of a spec without
uncertainty."""
from __future__ import annotations

from collections import OrderedDict

import numpy as np

from .decision import BatchDecision, Decision
from .errors import StateError
from .readings import box
from .state import input_errors, normalize, plain

_NINF = float("-inf")
MAX_EVALUATORS = 64


class RobustController:
    """Robust decide / margins / decide_batch of one envelope."""

    def __init__(self, env):
        self.env = env
        spec = env.spec
        self.spec = spec
        self.declared = frozenset(v for v, x in spec.variables.items() if x.uncertainty > 0)
        self.numeric = frozenset(v for v, x in spec.variables.items() if x.type.kind in ("real", "int"))
        self._evaluators: OrderedDict = OrderedDict()
        self._batches: dict = {}
        self._declared_f = None
        if self.declared:
            self._declared_f = self.evaluator(self.declared)

    # readings --------------------------------------------------------------------------
    def readings(self, state: dict, normalized: bool = False) -> tuple[dict, frozenset]:
        """(the state as the evaluator reads it, the boxed variables): an interval reading
        becomes its (lo, hi) box, or its value where the box has no width; a number keeps
        its place (the evaluator adds the declared uncertainty). `normalized`: the caller
        has normalised the state already (the controller's tick)."""
        if not normalized and (state.__class__ is not dict or not self.env._varset.issuperset(state)
                               or not plain(state)):
            state = normalize(self.spec, state)
        if plain(state):
            return state, self.declared
        resolved = dict(state)
        boxed = set()
        variables = self.spec.variables
        for k, v in state.items():
            if v.__class__ is dict:
                if k not in self.numeric:
                    continue                      # bad reading: left for the evaluator to refuse
                b = box(variables[k], v)
                if b is None:
                    continue
                if b[0] < b[1]:
                    resolved[k] = b
                    boxed.add(k)
                else:
                    resolved[k] = b[0]
            elif k in self.declared:
                boxed.add(k)
        return resolved, frozenset(boxed)

    def evaluator(self, boxed: frozenset):
        """The evaluator for one set of boxed variables (None: the point evaluator)."""
        if not boxed:
            return None
        f = self._evaluators.get(boxed)
        if f is None:
            from .backends.robust import compile_robust
            f, ids, _ = compile_robust(self.spec, self.env.lowering("exact"), boxed)
            assert ids == self.env.constraint_ids
            self._evaluators[boxed] = f
            if len(self._evaluators) > MAX_EVALUATORS:
                self._evaluators.popitem(last=False)
        else:
            self._evaluators.move_to_end(boxed)
        return f

    def evaluate(self, state: dict):
        """(state, lows, highs, bad): margins' lower and upper bounds over the box."""
        if state.__class__ is dict and self._declared_f is not None and \
                self.env._varset.issuperset(state) and plain(state):
            lows, highs, bad = self._declared_f(state)        # numbers: the declared boxes
            return state, lows, highs, bad
        given = state
        if state.__class__ is not dict or not self.env._varset.issuperset(state) or not plain(state):
            given = normalize(self.spec, state)
        resolved, boxed = self.readings(given)
        f = self.evaluator(boxed)
        if f is None:
            m, bad = self.env._evaluate(resolved)
            return given, m, m, bad
        lows, highs, bad = f(resolved)
        return given, lows, highs, bad

    # the controller ----------------------------------------------------------------------
    def decide(self, state: dict, request: str | None = None) -> Decision:
        """u_t over the boxes of the readings (robust permission)."""
        env = self.env
        candidate = self.spec.nominal if request is None else request
        choose = env._chains.get(candidate) or env._chain(candidate)
        given, lows, highs, bad = self.evaluate(state)
        behaviour, active, binding = choose(lows)
        errors = self._errors(given, bad, lows, highs) if bad is not None or _NINF in lows else []
        return Decision(behaviour, candidate, request, active, binding, env.constraint_ids, lows,
                        given, errors, env.margin_units, highs=highs)

    def _errors(self, state, bad, lows, highs) -> list[dict]:
        out = input_errors(self.spec, state, bad or [])
        blamed = {c for e in out for c in e["constraints"]}
        for cid, lo, hi in zip(self.env.constraint_ids, lows, highs):
            if lo == _NINF and hi == _NINF and cid not in blamed:
                out.append({"constraint": cid, "problem": "undefined here (division by zero, square "
                            "root of a negative number, or overflow): treated as violated"})
        return out

    def margins(self, state: dict) -> dict[str, float]:
        """Sound lower bounds of the worst-case margins over the box."""
        _, lows, _, _ = self.evaluate(state)
        return dict(zip(self.env.constraint_ids, lows))

    def bounds(self, state: dict) -> dict[str, tuple[float, float]]:
        """{constraint: (margin lower bound, best-case upper bound)} over the box."""
        _, lows, highs, _ = self.evaluate(state)
        return {c: (lo, hi) for c, lo, hi in zip(self.env.constraint_ids, lows, highs)}

    def permitted(self, behaviour: str, state: dict) -> bool:
        env = self.env
        m = self.margins(state)
        return all(m[c] >= 0 for c in self.spec.behaviours[env.check_behaviour(behaviour)].requires)

    # batches -----------------------------------------------------------------------------
    def decide_batch(self, columns: dict, request: str | None = None) -> BatchDecision:
        """Decisions over columns; a column is numbers (plus or minus the declared
        uncertainty) or an interval column {"lo": array, "hi": array} / {"value": array,
        "pm": array or number}."""
        env, spec = self.env, self.spec
        if not isinstance(columns, dict):
            raise StateError(f"decide_batch takes a dict of columns, got {type(columns).__name__}")
        known = env._varset
        if spec.collections and spec.layout is None:   # padded member columns (never boxed)
            known = known | {f"{c}.{f}" for c, coll in spec.collections.items() for f in coll.fields}
        unknown = [k for k in columns if k not in known]
        if unknown:
            raise StateError(f"column {unknown[0]!r} names no variable of {env.id} "
                             f"(variables: {', '.join(spec.variables)})")
        candidate = spec.nominal if request is None else env.check_behaviour(request, "request")
        boxed = set(self.declared & columns.keys())
        cols = {}
        lengths = set()
        for k, c in columns.items():
            if isinstance(c, dict) and k in self.numeric:
                parts = {p: np.asarray(x).reshape(-1) for p, x in c.items()}
                lengths |= {len(x) for x in parts.values() if x.size != 1}
                if set(c) == {"value", "pm"} and parts["pm"].size and not np.any(parts["pm"]):
                    cols[k] = c["value"]                    # zero width: a point column
                    boxed.discard(k)
                    continue
                if set(c) == {"lo", "hi"} and np.array_equal(parts["lo"], parts["hi"]):
                    cols[k] = c["lo"]
                    boxed.discard(k)
                    continue
                boxed.add(k)
            elif k in spec.collections or k not in env._varset:   # counts / (n, W) members
                a = np.asarray(c)
                lengths.add(a.shape[0] if a.ndim else 1)
            else:
                lengths.add(len(np.asarray(c).reshape(-1)))
            cols[k] = c
        if len(lengths) > 1:
            raise StateError(f"columns have different lengths: {sorted(lengths)}")
        boxed = frozenset(boxed)
        if not boxed:
            return env.decide_batch(cols, request, points=True)
        n = lengths.pop() if lengths else 1 if columns else 0    # columns of one: one row
        flat = self._flat_rows(cols, boxed, n)
        if flat:
            return self._grouped(cols, flat, n, candidate, request)
        f = self._batch(boxed)
        lows, highs, oks = f(cols, n)
        ids = env.constraint_ids
        margins = dict(zip(ids, lows))
        holds = {c: m >= 0 for c, m in margins.items()}
        requires = {b: beh.requires for b, beh in spec.behaviours.items()}
        out = BatchDecision(None, candidate, holds, margins, requires, n,
                            {v: ~ok for v, ok in oks.items() if not ok.all()})
        out.margins_hi = dict(zip(ids, highs))
        chain = spec.chain(candidate)
        names = np.array(chain + [spec.terminal])
        idx = np.full(n, len(chain), dtype=np.intp)
        for i in range(len(chain) - 1, -1, -1):
            idx[out.permitted[chain[i]]] = i
        out.behaviour = names[idx]
        return out

    def _flat_rows(self, cols: dict, boxed: frozenset, n: int) -> dict[str, np.ndarray]:
        """{variable: mask} of the interval columns whose box has no width in some rows but
        not all: there the reading is a point, as `decide` reads it (the point's arithmetic,
        not the box's outward-rounded one), so a row never depends on its neighbours."""
        out = {}
        for k in boxed:
            c = cols[k]
            if not isinstance(c, dict) or n < 2:
                continue
            with np.errstate(invalid="ignore"):
                if set(c) == {"lo", "hi"}:
                    flat = np.asarray(c["lo"], dtype=float) == np.asarray(c["hi"], dtype=float)
                elif set(c) == {"value", "pm"}:
                    flat = np.asarray(c["pm"], dtype=float) == 0
                else:
                    continue
            flat = np.broadcast_to(flat.reshape(-1), (n,))
            if flat.any() and not flat.all():
                out[k] = flat
        return out

    def _grouped(self, cols: dict, flat: dict, n: int, candidate: str, request) -> BatchDecision:
        """decide_batch one group of rows at a time, a group per pattern of point readings
        among the interval columns (few patterns occur), merged back in row order."""
        names = sorted(flat)
        key = np.zeros(n, dtype=np.int64)
        for k in names:
            key = key * 2 + flat[k]
        ids = self.env.constraint_ids
        margins = {c: np.empty(n) for c in ids}
        highs = {c: np.empty(n) for c in ids}
        behaviour = np.empty(n, dtype=object)
        bad: dict[str, np.ndarray] = {}
        for pattern in np.unique(key).tolist():
            rows = np.flatnonzero(key == pattern)
            # within a group each such column is flat in every row or in none: decide_batch
            # then reads it whole as points (no declared box either) or as boxes
            sub = {k: {p: _rows(x, rows, n) for p, x in c.items()} if isinstance(c, dict)
                   else _rows(c, rows, n) for k, c in cols.items()}
            d = self.decide_batch(sub, request)
            behaviour[rows] = d.behaviour
            for c in ids:
                margins[c][rows] = d.margins[c]
                highs[c][rows] = d.margins_hi.get(c, d.margins[c])
            for v, mask in d.bad_inputs.items():
                bad.setdefault(v, np.zeros(n, dtype=bool))[rows] = mask
        requires = {b: beh.requires for b, beh in self.spec.behaviours.items()}
        out = BatchDecision(None, candidate, {c: m >= 0 for c, m in margins.items()}, margins,
                            requires, n, bad)
        out.margins_hi = highs
        out.behaviour = behaviour.astype(str)
        return out

    def _batch(self, boxed: frozenset):
        f = self._batches.get(boxed)
        if f is None:
            from .backends.robust import compile_robust_batch
            f, _ = compile_robust_batch(self.spec, self.env.lowering("exact"), boxed)
            if len(self._batches) >= MAX_EVALUATORS:
                self._batches.pop(next(iter(self._batches)))
            self._batches[boxed] = f
        return f


def _rows(column, rows: np.ndarray, n: int):
    """The given rows of a column (a column of one value applies to every row as it is)."""
    a = np.asarray(column)
    return a[rows] if a.ndim and a.shape[0] == n else column


def has_interval(state) -> bool:
    """A state with an interval reading ({lo, hi} or {value, pm})."""
    return isinstance(state, dict) and any(v.__class__ is dict for v in state.values())


__all__ = ["RobustController", "has_interval"]
