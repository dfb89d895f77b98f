"""The command line's memory budget (certexplain/budget.py, docs/limits.md "Memory"): a
question too large for it ends in a clean error, exit 2, never a traceback or a killed
process; a bad budget is a usage error; main() called from Python leaves its caller's
process limits alone."""
from __future__ import annotations

import json
import os
import resource
import subprocess
import sys

from conftest import ENVELOPES, SPECS

NESTED = ENVELOPES / "nested_256.toml"


def _run(*args, budget: str | None = None):
    env = dict(os.environ)
    env.pop("CERTEXPLAIN_MEMORY_MB", None)
    if budget is not None:
        env["CERTEXPLAIN_MEMORY_MB"] = budget
    return subprocess.run([sys.executable, "-m", "certexplain", *map(str, args)], capture_output=True,
                          text=True, env=env, timeout=600)


def test_a_question_beyond_the_budget_is_a_clean_error():
    p = _run("check", NESTED, "--json", budget="300")
    assert p.returncode == 2, p.stderr[-2000:]
    assert "Traceback" not in p.stderr
    err = json.loads(p.stdout)["error"]
    assert "out of memory within the budget of 300 MiB" in err["message"]
    assert "nothing is claimed" in err["message"]
    p = _run("check", NESTED, budget="300")
    assert p.returncode == 2 and "Traceback" not in p.stderr and "out of memory" in p.stderr


def test_a_bad_budget_is_a_usage_error():
    for bad in ("abc", "-1", "12"):
        p = _run("check", SPECS / "palletizing.toml", budget=bad)
        assert p.returncode == 2 and "CERTEXPLAIN_MEMORY_MB" in p.stderr and "Traceback" not in p.stderr, p.stderr


def test_the_shipped_envelopes_check_within_the_default_budget():
    p = _run("check", SPECS / "construction.toml", "--json")
    assert p.returncode in (0, 1), p.stderr[-2000:]
    assert "consistent" in json.loads(p.stdout)


def test_main_from_python_leaves_the_process_limits_alone():
    from certexplain.cli import main
    before = resource.getrlimit(resource.RLIMIT_AS)
    assert main(["schema"]) == 0
    assert resource.getrlimit(resource.RLIMIT_AS) == before
