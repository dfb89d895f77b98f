"""Resource bombs: each is a CLI run in its own process under a time limit and an address
space limit (tests/fuzzkit/bombs.py). Every one must end cleanly: an answer, or exit 2 with
a message, within its bounds. Bombs whose fix is another engineer's are xfail(strict): when
the fix lands they pass, the run reports XPASS, and the marker must go."""
from __future__ import annotations

import pytest

from fuzzkit.bombs import ALL
from fuzzkit.outcome import run_bombs


@pytest.fixture(scope="module")
def outcomes():
    """All bombs, four at a time (the slow ones are killed at their limit)."""
    return run_bombs(ALL, workers=4)


def _param(b):
    marks = [pytest.mark.xfail(strict=True, reason=b.pending)] if b.pending else []
    return pytest.param(b, marks=marks, id=f"{b.category}: {b.name}")


@pytest.mark.parametrize("bomb", [_param(b) for b in ALL])
def test_bomb_ends_cleanly_within_its_bounds(outcomes, bomb):
    outcome, run = outcomes[bomb.name]
    assert outcome in ("ok", "clean error"), (
        f"{bomb.name}: {outcome} (exit {run.rc}, {run.seconds:.1f} s)\n{run.err[-2000:]}")
