"""Outcomes of hostile inputs, and the campaign's table."""
from __future__ import annotations

import tempfile
from collections import Counter, defaultdict
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from hostile import Run, cli

COLUMNS = ["ok", "clean error", "wrong", "traceback", "hang", "unsafe"]
"""ok: answered; clean error: refused with exit 2 and a message; wrong: a clean exit with the
wrong result (bad input accepted, a claim not held); traceback: an exception escaped (or the
process died: signal, MemoryError); hang: killed at the time limit; unsafe: a decision more
permissive than the oracle, or a proof/check claim the runtime contradicts."""


def classify(r: Run, accept=None, unsafe: bool = False) -> str:
    if r.hang:
        return "hang"
    if r.traceback or r.rc not in (0, 1, 2) or "MemoryError" in r.err:
        return "traceback"
    from .bombs import clean
    ok = accept(r) if accept is not None else clean(r)
    if not ok:
        return "unsafe" if unsafe else "wrong"
    return "ok" if r.rc in (0, 1) else "clean error"


def run_bomb(bomb) -> tuple[str, Run]:
    """The bomb's outcome: its first unclean one over `bomb.repeat` runs."""
    for _ in range(bomb.repeat):
        outcome, r = _run_once(bomb)
        if outcome not in ("ok", "clean error"):
            break
    return outcome, r


def _run_once(bomb) -> tuple[str, Run]:
    with tempfile.TemporaryDirectory(prefix="certexplain-bomb-") as d:
        args = bomb.make(Path(d))
        r = cli(*args, timeout=bomb.timeout, memory=bomb.memory, cwd=d)
        try:
            return classify(r, bomb.accept, "unsafe" in bomb.tags), r
        except (ValueError, KeyError, TypeError):     # --json output not as expected
            return ("unsafe" if "unsafe" in bomb.tags else "wrong"), r


def run_bombs(bombs, workers: int = 3) -> dict[str, tuple[str, Run]]:
    """Every bomb in a subprocess of its own, a few at a time."""
    with ThreadPoolExecutor(workers) as pool:
        return dict(zip([b.name for b in bombs], pool.map(run_bomb, bombs)))


class Table:
    """Counts per category and outcome; prints the campaign's one table."""

    def __init__(self):
        self.counts: dict[str, Counter] = defaultdict(Counter)
        self.examples: dict[tuple[str, str], str] = {}

    def add(self, category: str, outcome: str, example: str = "") -> None:
        self.counts[category][outcome] += 1
        if outcome not in ("ok", "clean error"):
            self.examples.setdefault((category, outcome), example)

    def render(self) -> str:
        cats = list(self.counts)
        width = max([len(c) for c in cats] + [8])
        head = f"{'category':<{width}}  {'tried':>7}  " + "  ".join(f"{c:>11}" for c in COLUMNS)
        lines = [head, "-" * len(head)]
        total = Counter()
        for c in cats:
            n = sum(self.counts[c].values())
            total.update(self.counts[c])
            lines.append(f"{c:<{width}}  {n:>7}  " + "  ".join(f"{self.counts[c][k]:>11}" for k in COLUMNS))
        lines.append("-" * len(head))
        lines.append(f"{'all':<{width}}  {sum(total.values()):>7}  " + "  ".join(f"{total[k]:>11}" for k in COLUMNS))
        return "\n".join(lines)
