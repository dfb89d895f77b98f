"""The native controller on the fuzz kit's random envelopes (random expression shapes over
powers, ite, min / max / abs / sqrt / division, huge and tiny constants) and hostile
readings (NaN, inf, huge integers, wrong types, numpy scalars, missing): bit for bit the
Python runtime's decisions, or the same error. Derandomised: CI replays the same inputs."""
from __future__ import annotations

import random
import shutil
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from certexplain import Envelope
from certexplain.errors import CertexplainError, SpecError
from certexplain.loader import load_text
from certexplain.native import Unsupported

from fuzzkit.envelopes import columns, envelopes, random_state, readings
from test_native_agree import key as exact_key


def key(d) -> tuple:
    """As test_native_agree.key, with a zero margin's sign left out: on random envelopes a margin
    of 0 computed from readings whose Python type the runtime keeps (an int) is +0 in Python and
    may be -0 in float64 (docs/native.md, "Where the C and the runtime differ"); every other bit
    is compared. The shipped specs are compared with the sign (test_native_agree.py)."""
    k = exact_key(d)
    return k[:6] + (tuple(b"\x00" * 8 if b == b"\x00" * 7 + b"\x80" else b for b in k[6]),) + k[7:]

FUZZ = settings(deadline=None, derandomize=True, database=None, max_examples=12,
                suppress_health_check=list(HealthCheck))

pytestmark = pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")


@pytest.fixture(scope="module", autouse=True)
def _cache(tmp_path_factory):
    mp = pytest.MonkeyPatch()
    mp.setenv("XDG_CACHE_HOME", str(tmp_path_factory.mktemp("cache")))
    yield
    mp.undo()


def unsigned_zero(spec, s: dict) -> dict:
    """The readings whose Python type the runtime computes with (the two pinned differences
    below): an int variable read as the float -0.0 as 0.0, a real variable read as an int
    as its float."""
    ints = {v for v, x in spec.variables.items() if x.type.kind == "int"}
    reals = {v for v, x in spec.variables.items() if x.type.kind == "real"}

    def integral(v) -> bool:                    # a Python or numpy integer, not a bool
        return isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))
    return {k: 0.0 if k in ints and isinstance(v, float) and v == 0 else
            float(v) if k in reals and integral(v) and abs(int(v)) < 2 ** 53 else v for k, v in s.items()}


def agree(text: str, states: list[dict], seed: int) -> int:
    try:
        env = Envelope(load_text(text, "fuzz.toml"))
    except SpecError:
        return 0
    try:
        nat = env.native()
    except Unsupported:
        return 0
    rng = random.Random(seed)
    states = [unsigned_zero(env.spec, s) for s in states + [random_state(rng, env.spec) for _ in range(200)]]
    for s in states:
        try:
            want = env.decide(s)
        except CertexplainError as e:
            with pytest.raises(type(e)) as got:
                nat.decide(s)
            assert str(got.value) == str(e)
            continue
        assert key(nat.decide(s)) == key(want), (text, s)
    plain = [s for s in states if all(type(v) in (float, int, bool, str) for v in s.values())]
    if plain:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            cols = columns(env, plain)
            want, got = env.decide_batch(cols), nat.decide_batch(cols)
        assert np.array_equal(got.behaviour, want.behaviour), text
        for cid in want.margins:      # (the Python batch gives a constant margin as a 0-d array)
            w = np.broadcast_to(np.asarray(want.margins[cid], dtype=float), got.margins[cid].shape)
            w, g = w + 0.0, got.margins[cid] + 0.0          # -0 + 0 is +0: a zero's sign left out
            assert np.array_equal(w.view(np.uint64), g.view(np.uint64)), (text, cid)
    return 1


@FUZZ
@given(envelopes(), st.lists(readings(), min_size=20, max_size=40), st.integers(0, 2**31))
def test_random_envelopes_bit_identical(env, states, seed):
    agree(env.text, states, seed)


@pytest.mark.slow
@settings(FUZZ, max_examples=150)
@given(envelopes(max_constraints=6, depth=4), st.lists(readings(), min_size=50, max_size=100),
       st.integers(0, 2**31))
def test_random_envelopes_bit_identical_slow(env, states, seed):
    agree(env.text, states, seed)


WRAPS = ["held_for({c}, 0.3)", "within({c}, 0.5)", "({c}) or not within({c}, 0.2)", "earlier({c}, 1)",
         "({c}) and rate(g.a) < 5", "({c}) and abs(rate(g.b)) <= 100", "previous_decision != 'stop' or ({c})",
         "held_for({c}, P.q) or within(not ({c}), 0.15)"]


def timed(text: str, rng: random.Random) -> str:
    """The random envelope with time: each constraint's condition inside a temporal operator."""
    import json
    out = []
    for line in text.splitlines():
        if line.startswith("holds = "):
            c = json.loads(line[len("holds = "):])
            line = "holds = " + json.dumps(rng.choice(WRAPS).format(c=c))
        elif line == "[policy]":
            out += ["[time]", "dt = [0.05, 0.5]", ""]
        out.append(line)
    return "\n".join(out) + "\n"


def agree_runs(text: str, seed: int, ticks: int = 150) -> int:
    try:
        env = Envelope(load_text(text, "fuzz.toml"))
    except SpecError:
        return 0
    if getattr(env, "temporal", None) is None:
        return 0
    try:
        nat = env.native()
    except Unsupported:
        return 0
    rng = random.Random(seed)
    py, c = env.controller(), nat.controller()
    t = rng.uniform(-5, 5)
    for _ in range(ticks):
        s = unsigned_zero(env.temporal.spec, random_state(rng, env.temporal.spec, hostile=0.1))
        p = rng.random()
        t = t + (rng.uniform(0.05, 0.5) if p < 0.85 else rng.choice([0.01, 0.7, -0.1, 0.0]))
        if p < 0.97:
            s["t"] = t
        elif p < 0.99:
            s["t"] = rng.choice([float("nan"), float("inf"), None, "1"])
        try:
            want = py.step(s)
        except CertexplainError as e:
            with pytest.raises(type(e)):
                c.step(s)
            continue
        assert key(c.step(s)) == key(want), (text, s)
        assert c.memory == py.memory
    return 1


@FUZZ
@given(envelopes(max_constraints=3, depth=2), st.integers(0, 2**31))
def test_random_envelopes_with_time_bit_identical(env, seed):
    agree_runs(timed(env.text, random.Random(seed)), seed)


@pytest.mark.slow
@settings(FUZZ, max_examples=100)
@given(envelopes(max_constraints=4, depth=3), st.integers(0, 2**31))
def test_random_envelopes_with_time_bit_identical_slow(env, seed):
    agree_runs(timed(env.text, random.Random(seed)), seed, ticks=600)


def test_an_int_read_as_minus_zero():
    """The runtime computes with a reading's Python value: an int variable read as the float
    -0.0 (an integral float, so a valid reading) keeps its sign through the arithmetic, and a
    margin can come out -0.0 where the C, reading it into an int64, gives 0.0. The numbers
    are equal (so every comparison, status and decision is); only the zero's sign differs."""
    text = """[envelope]
id = "minus-zero"
version = "1"
[state.k]
n = { type = "int", range = [-50, 50] }
[constraints.c0]
holds = "k.n * 2 >= 0"
[behaviours]
b0 = { requires = ["c0"], fallback = "stop" }
stop = { requires = [], terminal = true }
[policy]
nominal = "b0"
"""
    env = Envelope(load_text(text, "minus-zero.toml"))
    nat = env.native()
    want, got = env.decide({"k.n": -0.0}), nat.decide({"k.n": -0.0})
    assert want.values == got.values == (0.0,) and want.behaviour == got.behaviour == "b0"
    assert str(want.values[0]) == "-0.0" and str(got.values[0]) == "0.0"
    assert key(nat.decide({"k.n": 0.0})) == key(env.decide({"k.n": 0.0}))


def test_a_real_read_as_an_int():
    """The runtime computes with a reading's Python value: a real variable read as an int
    is computed in Python's integer arithmetic where only ints meet, so `x - x` is the int
    0 and its margin `-abs(x - x)` is 0, where float64 (the C, and the float model of
    prove) gives -0.0. Equal numbers, the same decision; read as a float, bit for bit."""
    text = """[envelope]
id = "int-reading"
version = "1"
[state.g]
a = { type = "real", range = [-10, 10] }
[constraints.c0]
holds = "g.a == g.a"
[behaviours]
b0 = { requires = ["c0"], fallback = "stop" }
stop = { requires = [], terminal = true }
[policy]
nominal = "b0"
"""
    env = Envelope(load_text(text, "int-reading.toml"))
    nat = env.native()
    want, got = env.decide({"g.a": 3}), nat.decide({"g.a": 3})
    assert want.values == got.values == (0.0,) and want.behaviour == got.behaviour == "b0"
    assert str(want.values[0]) == "0" and str(got.values[0]) == "-0.0"
    assert key(nat.decide({"g.a": 3.0})) == key(env.decide({"g.a": 3.0}))
