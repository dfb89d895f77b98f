"""Every backend evaluates the same corpus to the same values (runtime, numpy, z3, SMT-LIB, casadi)."""
from __future__ import annotations

from fractions import Fraction

import casadi as ca
import numpy as np
import pytest
import z3

from certexplain.backends import batch
from certexplain.backends.casadi_backend import CasadiTranslator
from certexplain.backends.exact import holds_exactly, value as exact_value
from certexplain.backends.runtime import compile_expr
from certexplain.backends.smtlib import Script
from certexplain.backends.z3backend import Z3Translator
from certexplain.ir import Scope, cmp, conj, const, margin, neg_bool, parse
from certexplain.ir.passes import Lowering
from certexplain.loader import load_text

from corpus import CONDITIONS, CORPUS_SPEC, NUMERIC

SPEC = load_text(CORPUS_SPEC, "corpus.toml")
LOW = Lowering(SPEC, "exact")
SCOPE = Scope({v.name: v.type for v in SPEC.variables.values()},
              {p.name: p.type for p in SPEC.parameters.values()}, SPEC.defines.get)


def node(text):
    return parse(text, SCOPE)


def runtime(n, state):
    return compile_expr(n, SPEC)(state)


def numpy_(n, state):
    cols = batch.convert(SPEC, {k: np.array([v]) for k, v in state.items()})
    out = batch.compile_expr(n, SPEC)(cols)
    return np.asarray(out).reshape(-1)[0].item()


def pins(state):
    return [cmp("eq", LOW.var(k), const(v, SPEC.variables[k].type)) for k, v in state.items()]


def z3_(n, state):
    low = LOW.lower(LOW.prepare(n))
    t = Z3Translator(SPEC)
    s = z3.Solver()
    s.add(*(t.walk(x) for x in low.side), *(t.walk(p) for p in pins(state)))
    assert s.check() == z3.sat
    v = s.model().eval(t.walk(low.body), model_completion=True)
    if z3.is_bool(v):
        return z3.is_true(v)
    if z3.is_int_value(v):
        return v.as_long()
    if z3.is_rational_value(v):
        return Fraction(v.numerator_as_long(), v.denominator_as_long())
    return float(v.approx(30).as_fraction())


def smtlib_holds(n, state) -> bool:
    sc = Script(SPEC)
    sc.add(LOW.lower(conj(pins(state) + [neg_bool(LOW.condition(n))])))
    s = z3.Solver()
    s.from_string(sc.text())
    r = s.check()
    assert r != z3.unknown
    return r == z3.unsat


def exact_(n, state):
    lo, hi = exact_value(LOW.prepare(n), state)
    return float(lo) if lo == hi else float((lo + hi) / 2)


@pytest.mark.parametrize("text,state,expected", NUMERIC)
def test_numeric_corpus(text, state, expected):
    n = node(text)
    assert runtime(n, state) == pytest.approx(expected, abs=1e-12)
    assert numpy_(n, state) == pytest.approx(expected, abs=1e-12)
    assert float(z3_(n, state)) == pytest.approx(expected, abs=1e-9)
    reals = {k: ca.SX.sym(k) for k, v in SPEC.variables.items() if v.type.numeric}
    fixed = {k: state[k] for k, v in SPEC.variables.items() if not v.type.numeric}
    assert exact_(n, state) == pytest.approx(expected, abs=1e-12)
    expr = CasadiTranslator(SPEC, reals, fixed).walk(LOW.prepare(n))
    f = ca.Function("f", list(reals.values()), [expr])
    assert float(f(*[state[k] for k in reals])) == pytest.approx(expected, abs=1e-12)


@pytest.mark.parametrize("text,state,holds,expected_margin", CONDITIONS)
def test_condition_corpus(text, state, holds, expected_margin):
    n = node(text)
    assert runtime(n, state) is holds or runtime(n, state) == holds
    m = runtime(margin(n), state)
    assert m == pytest.approx(expected_margin, abs=1e-12)
    assert (m >= 0) == holds, "a margin is >= 0 exactly when its condition holds"
    assert numpy_(n, state) == holds
    assert numpy_(margin(n), state) == pytest.approx(expected_margin, abs=1e-12)
    assert z3_(n, state) == holds
    assert smtlib_holds(n, state) == holds
    assert holds_exactly(LOW.condition(n), state) == holds


def test_walker_reports_missing_handler():
    from certexplain.ir import UnsupportedOperatorError, Walker
    with pytest.raises(UnsupportedOperatorError, match="no handler for operator 'const'"):
        Walker().walk(node("s.a + 1"))
