"""The controller's decision u_t with its active constraints C_t (docs/spec.md, Semantics)."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .state import jsonable


POS_INF, NEG_INF = "Infinity", "-Infinity"      # float() and JavaScript's Number() read them
_WORDS = {POS_INF: math.inf, NEG_INF: -math.inf}


def margin_json(m: float):
    """A margin as JSON writes it: finite margins as numbers, +inf (nothing constrains, as
    `all` over no members) as "Infinity", -inf (a bad reading: violated) as "-Infinity";
    NaN, which no evaluator returns, as null."""
    if math.isfinite(m):
        return m
    return POS_INF if m > 0 else NEG_INF if m < 0 else None


def margin_value(x) -> float | None:
    """A margin read back from JSON: numbers, "Infinity", "-Infinity" as floats; null (a
    trace of format 1, which wrote every non-finite margin as null) as None, sign unknown."""
    if x is None:
        return None
    if x.__class__ is str:
        return _WORDS[x]
    return float(x)


def is_margin_json(x) -> bool:
    """Whether a JSON value is a margin: a number, "Infinity", "-Infinity" or null."""
    return x is None or x.__class__ is float or x.__class__ is int or (x.__class__ is str and x in _WORDS)


@dataclass(slots=True)
class Decision:
    """One tick's decision. `margins`/`holds` are dicts by constraint id (in spec order)."""
    behaviour: str
    candidate: str
    request: str | None
    active: tuple[str, ...]
    binding: tuple[str, ...]
    ids: tuple[str, ...]
    values: tuple[float, ...]
    state: dict
    input_errors: list = field(default_factory=list)
    units: tuple[str | None, ...] = ()    # each margin's unit, aligned with ids (None: no unit)
    memory_values: tuple = ()             # a temporal controller's memory before this tick
    memory_names: tuple[str, ...] = ()    # (docs/time.md); empty for a memoryless envelope
    highs: tuple[float, ...] = ()         # robust decisions: upper bounds of the best-case margins

    @property
    def memory(self) -> dict | None:
        """The controller memory this tick read (None for a memoryless envelope)."""
        return dict(zip(self.memory_names, self.memory_values)) if self.memory_names else None

    @property
    def robust(self) -> bool:
        """Decided over boxes of readings (docs/uncertainty.md): `values` are sound lower
        bounds of the worst-case margins, `highs` upper bounds of the best cases."""
        return bool(self.highs)

    @property
    def status(self) -> dict[str, str]:
        """holds (at every point of the box) / violated (at every point) / uncertain."""
        his = self.highs or self.values
        return {c: "holds" if m >= 0 else "violated" if not h >= 0 else "uncertain"
                for c, m, h in zip(self.ids, self.values, his)}

    @property
    def margins(self) -> dict[str, float]:
        return dict(zip(self.ids, self.values))

    @property
    def holds(self) -> dict[str, bool]:
        return {c: m >= 0 for c, m in zip(self.ids, self.values)}

    def unit(self, constraint: str) -> str | None:
        """The unit of a constraint's margin (units.py), None if it has none."""
        return self.units[self.ids.index(constraint)] if self.units else None

    def to_json(self) -> dict:
        out = {"behaviour": self.behaviour, "candidate": self.candidate, "request": self.request,
               "active": list(self.active), "binding": list(self.binding),
               "constraints": {c: {"holds": m >= 0, "margin": margin_json(m),
                                   "unit": self.units[i] if self.units else None}
                               for i, (c, m) in enumerate(zip(self.ids, self.values))},
               "input_errors": self.input_errors,
               **({"t": jsonable(self.state.get("t")), "memory": self.memory} if self.memory_names else {})}
        if self.highs:
            status = self.status
            for c, h in zip(self.ids, self.highs):
                out["constraints"][c].update(status=status[c], margin_hi=margin_json(h))
        return out


class _Permitted(dict):
    """behaviour -> mask of the rows where it is permitted, computed when first asked."""

    def __init__(self, holds: dict, requires: dict, n: int):
        super().__init__()
        self._holds, self._requires, self._n = holds, requires, n

    def __missing__(self, b: str) -> np.ndarray:
        if b not in self._requires:
            raise KeyError(b)
        p = np.ones(self._n, dtype=bool)
        for c in self._requires[b]:
            p &= self._holds[c]
        self[b] = p
        return p

    def __iter__(self):
        return iter(self._requires)

    def __len__(self) -> int:
        return len(self._requires)

    def keys(self):
        return self._requires.keys()

    def items(self):
        return [(b, self[b]) for b in self._requires]

    def values(self):
        return [self[b] for b in self._requires]

    def __contains__(self, b) -> bool:
        return b in self._requires


@dataclass
class BatchDecision:
    """Decisions for n states at once; arrays are aligned with the input columns.
    `permitted[b]` is the mask of rows where behaviour b is permitted (built on first use)."""
    behaviour: np.ndarray                 # behaviour names (numpy str array)
    candidate: str
    holds: dict[str, np.ndarray]
    margins: dict[str, np.ndarray]
    requires: dict[str, tuple]
    n: int
    bad_inputs: dict[str, np.ndarray]     # variable -> mask of rows where the reading is bad
    permitted: dict = field(init=False)
    margins_hi: dict[str, np.ndarray] = field(default_factory=dict)   # robust: best-case bounds

    @property
    def status(self) -> dict[str, np.ndarray]:
        """Per constraint, an array of 'holds' / 'violated' / 'uncertain' (robust batches)."""
        out = {}
        for c, lo in self.margins.items():
            hi = self.margins_hi.get(c, lo)
            out[c] = np.where(lo >= 0, "holds", np.where(hi >= 0, "uncertain", "violated"))
        return out

    def __post_init__(self):
        self.permitted = _Permitted(self.holds, self.requires, self.n)

    def __len__(self) -> int:
        return self.n
