"""The controller's decision u_t with its active constraints C_t (docs/spec.md, Semantics)."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


def margin_json(m: float):
    return m if math.isfinite(m) else None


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

    @property
    def margins(self) -> dict[str, float]:
        return dict(zip(self.ids, self.values))

    @property
    def holds(self) -> dict[str, bool]:
        return {c: m >= 0 for c, m in zip(self.ids, self.values)}

    def unit(self, constraint: str) -> str | None:
        """The unit of a constraint's margin (verify/units.py), None if it has none."""
        return self.units[self.ids.index(constraint)] if self.units else None

    def to_json(self) -> dict:
        return {"behaviour": self.behaviour, "candidate": self.candidate, "request": self.request,
                "active": list(self.active), "binding": list(self.binding),
                "constraints": {c: {"holds": m >= 0, "margin": margin_json(m),
                                    "unit": self.units[i] if self.units else None}
                                for i, (c, m) in enumerate(zip(self.ids, self.values))},
                "input_errors": self.input_errors}


@dataclass
class BatchDecision:
    """Decisions for n states at once; arrays are aligned with the input columns."""
    behaviour: np.ndarray                 # behaviour names (numpy str array)
    candidate: str
    holds: dict[str, np.ndarray]
    margins: dict[str, np.ndarray]
    permitted: dict[str, np.ndarray]
    bad_inputs: dict[str, np.ndarray]     # variable -> mask of rows where the reading is bad

    def __len__(self) -> int:
        return len(self.behaviour)
