"""Each solver runs in a process of its own, so `--timeout` holds for z3 and cvc5 alike
(cvc5's own per-query limit alone overran a 2 s budget by minutes on the obligation below),
a memory budget caps it, and a dead or killed solver is `unknown` with its reason.

How closely the timeout is kept (within 20 %) is measured by benchmarks/bench_solvers.py,
not asserted here: the suite makes no assertion on wall time (a loaded machine must not
fail it). Here: a spent budget is `unknown` with the reason, never an answer."""
from __future__ import annotations

import os
import signal
import threading

import pytest

import certexplain
from certexplain.verify import solvers
from certexplain.verify.prove import UNKNOWN, obligations, prove
from conftest import ENVELOPES

CUBES = certexplain.load(ENVELOPES / "sum_of_cubes.toml")
HARD = next(ob for ob in obligations(CUBES) if ob.id == "never-33").smt2
SAT = "(declare-const x Int)\n(declare-const y Real)\n(assert (> x 2))\n(assert (= (* 2 y) 1))\n(check-sat)\n"
CUBES_33 = """(declare-const a Int)
(declare-const b Int)
(declare-const c Int)
(assert (and (<= (- 100000) a 100000) (<= (- 100000) b 100000) (<= (- 100000) c 100000)))
(assert (= (+ (* a a a) (* b b b) (* c c c)) 33))
(check-sat)
"""                                 # z3 spends memory fast on this one
UNSAT = "(declare-const x Int)\n(assert (> x 2))\n(assert (< x 1))\n(check-sat)\n"


@pytest.fixture(autouse=True)
def warm():
    for s in ("z3", "cvc5"):
        assert not solvers.version(s).startswith("unavailable")


@pytest.mark.parametrize("timeout_ms", [500, 1500])
def test_a_spent_budget_is_unknown_for_both_solvers(timeout_ms):
    r = solvers.run(("z3", "cvc5"), HARD, timeout_ms)
    for name, res in r.items():
        assert res.result == "unknown" and "timeout" in res.reason, (name, res)


def test_answers_and_models_after_a_killed_solver():
    solvers.run(("z3", "cvc5"), HARD, 300)                 # both overrun and are replaced
    r = solvers.run(("z3", "cvc5"), SAT, 5000)
    for res in r.values():
        assert res.result == "sat" and res.model["x"] > 2 and res.model["y"] * 2 == 1
        assert isinstance(res.model["x"], int)
    assert {res.result for res in solvers.run(("z3", "cvc5"), UNSAT, 5000).values()} == {"unsat"}


def test_a_memory_budget_is_unknown_out_of_memory():
    r = solvers.run(("z3",), CUBES_33, 10000, memory_mb=120)["z3"]
    assert r.result == "unknown" and r.reason == "out of memory (budget 120 MiB)"
    assert solvers.run(("z3",), SAT, 5000, memory_mb=120)["z3"].result == "sat"


def test_a_solver_that_dies_is_unknown_with_the_reason():
    w = solvers._worker("cvc5", solvers.MEMORY_MB)
    threading.Timer(0.3, lambda: os.kill(w.proc.pid, signal.SIGKILL)).start()
    r = solvers.run(("cvc5",), HARD, 10000)["cvc5"]
    assert r.result == "unknown" and "exit code -9" in r.reason
    assert solvers.run(("cvc5",), UNSAT, 5000)["cvc5"].result == "unsat"


def test_prove_holds_the_timeout_end_to_end():
    report = prove(CUBES, timeout_ms=1000)
    (hard,) = [o for o in report.outcomes if o.obligation.id == "never-33"]
    assert hard.status == UNKNOWN and set(hard.to_json()["reasons"]) == {"z3", "cvc5"}
