"""Every backend evaluates the same corpus to the same values (runtime, numpy, z3, SMT-LIB, casadi)."""
from __future__ import annotations

from fractions import Fraction

import casadi as ca
import numpy as np
import pytest
import z3

from certexplain.backends import CasadiEncoder, NumpyEval, SmtLibWriter, Z3Encoder, compile_expr, script
from certexplain.backends.batch import prepare_columns
from certexplain.ir import Scope, margin, parse
from certexplain.loader import load_text

from corpus import CONDITIONS, CORPUS_SPEC, NUMERIC

SPEC = load_text(CORPUS_SPEC, "corpus.toml")
SCOPE = Scope({v.name: v.type for v in SPEC.variables.values()},
              {p.name: p.type for p in SPEC.parameters.values()}, SPEC.defines.get)


def node(text):
    return parse(text, SCOPE)


def runtime(n, state):
    return compile_expr(n, SPEC)(state)


def numpy_(n, state):
    arrays, _, _ = prepare_columns(SPEC, {k: np.array([v]) for k, v in state.items()})
    out = NumpyEval(arrays, {p.name: p.value for p in SPEC.parameters.values()}).walk(n)
    return np.asarray(out).reshape(-1)[0].item()


def z3_(n, state):
    enc = Z3Encoder(SPEC)
    term = enc.walk(n)
    s = z3.Solver()
    s.add(*enc.axioms, *enc.pin(state))
    assert s.check() == z3.sat
    v = s.model().eval(term, model_completion=True)
    if z3.is_bool(v):
        return z3.is_true(v)
    if z3.is_int_value(v):
        return v.as_long()
    if z3.is_rational_value(v):
        return Fraction(v.numerator_as_long(), v.denominator_as_long())
    return float(v.approx(30).as_fraction())


def smtlib_holds(n, state) -> bool:
    w = SmtLibWriter(SPEC)
    f = w.formula(n)
    pins = [f"(= |{k}| {w.walk(parse(repr(v) if not isinstance(v, bool) else str(v), SCOPE))})"
            if SPEC.variables[k].type.kind != "enum" else f"(= |{k}| |{SPEC.variables[k].type.name}:{v}|)"
            for k, v in state.items()]
    text = script(w, pins + [f"(not {f})"])
    s = z3.Solver()
    s.from_string(text)
    r = s.check()
    assert r != z3.unknown
    return r == z3.unsat


@pytest.mark.parametrize("text,state,expected", NUMERIC)
def test_numeric_corpus(text, state, expected):
    n = node(text)
    assert runtime(n, state) == pytest.approx(expected, abs=1e-12)
    assert numpy_(n, state) == pytest.approx(expected, abs=1e-12)
    assert float(z3_(n, state)) == pytest.approx(expected, abs=1e-9)
    reals = {k: ca.SX.sym(k) for k, v in SPEC.variables.items() if v.type.numeric}
    fixed = {k: state[k] for k, v in SPEC.variables.items() if not v.type.numeric}
    expr = CasadiEncoder(SPEC, reals, fixed).walk(n)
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


def test_walker_reports_missing_handler():
    from certexplain.ir import UnsupportedOperatorError, Walker
    with pytest.raises(UnsupportedOperatorError, match="no handler for operator 'const'"):
        Walker().walk(node("s.a + 1"))
