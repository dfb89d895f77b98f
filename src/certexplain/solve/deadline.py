"""Wall-clock budgets: every solver call in a question draws on one Deadline."""
from __future__ import annotations

import time


class Deadline:
    """A wall-clock budget; `ms()` is what is left, for a solver's per-check timeout."""

    def __init__(self, seconds: float | None):
        self.seconds = seconds
        self.end = None if seconds is None else time.perf_counter() + seconds

    def left(self) -> float:
        return float("inf") if self.end is None else self.end - time.perf_counter()

    def expired(self) -> bool:
        return self.left() <= 0

    def ms(self) -> int:
        """Milliseconds left (at least 1); z3's "no limit" when there is no deadline."""
        left = self.left()
        return 4294967295 if left == float("inf") else max(1, int(left * 1000))

    def part(self, fraction: float) -> "Deadline":
        """A deadline for a sub-task that may use `fraction` of what is left."""
        if self.end is None:
            return Deadline(None)
        d = Deadline(max(self.left(), 0.0) * fraction)
        return d
