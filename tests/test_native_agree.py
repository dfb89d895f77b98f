"""The native controller decides exactly as the Python runtime: behaviour, active and binding
constraints, input errors, memory, and every margin's float64 bit pattern, on hostile
random states of every shipped spec without declared uncertainty (docs/native.md)."""
from __future__ import annotations

import math
import shutil
import struct
from pathlib import Path

import numpy as np
import pytest

import certexplain
from certexplain.errors import CertexplainError
from certexplain.native.hostile import Hostile

ROOT = Path(__file__).resolve().parent.parent
SPECS = ["specs/palletizing.toml", "specs/paper_table2.toml", "specs/ssm_iso15066.toml",
         "specs/ssm_multi_human.toml", "specs/construction-v2.toml", "specs/construction-crowd.toml",
         "tests/envelopes/construction.toml", "tests/envelopes/crew.toml",
         "tests/envelopes/crew_dwell.toml", "tests/envelopes/dwell.toml",
         "tests/envelopes/palletiser.toml", "tests/envelopes/sum_of_cubes.toml",
         "tests/envelopes/switch.toml"]
TIMED = ["tests/envelopes/construction.toml", "tests/envelopes/crew_dwell.toml",
         "tests/envelopes/dwell.toml", "tests/envelopes/switch.toml"]

pytestmark = pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")


@pytest.fixture(scope="module", autouse=True)
def _cache(tmp_path_factory):
    mp = pytest.MonkeyPatch()
    mp.setenv("XDG_CACHE_HOME", str(tmp_path_factory.mktemp("cache")))
    yield
    mp.undo()


_BUILT: dict = {}


def pair(path: str, extension: bool = True):
    """(envelope, native envelope); `extension=False`: the ctypes binding reads every state."""
    if (path, extension) not in _BUILT:
        from certexplain.native.binding import NativeEnvelope
        env = _BUILT[(path, True)][0] if (path, True) in _BUILT else certexplain.load(ROOT / path)
        _BUILT[(path, extension)] = (env, env.native() if extension else NativeEnvelope(env, extension=False))
    return _BUILT[(path, extension)]


def bits(values) -> tuple[bytes, ...]:
    return tuple(struct.pack("<d", float(v)) for v in values)


def key(d) -> tuple:
    return (d.behaviour, d.candidate, d.request, d.active, d.binding, d.ids, bits(d.values),
            d.input_errors, d.memory_values, d.memory_names, d.highs)


def agree_states(path: str, n: int, seed: int, extension: bool = True) -> dict:
    env, nat = pair(path, extension)
    h = Hostile(env, seed=seed)
    seen: dict = {}
    for _ in range(n):
        s = h.state()
        request = None if h.rng.random() < 0.8 else h.rng.choice(env.behaviours)
        try:
            want = env.decide(s, request)
        except CertexplainError as e:
            with pytest.raises(type(e)) as got:
                nat.decide(s, request)
            assert str(got.value) == str(e)
            continue
        got = nat.decide(s, request)
        assert key(got) == key(want), s
        seen[got.behaviour] = seen.get(got.behaviour, 0) + 1
    return seen


def agree_runs(path: str, ticks: int, seed: int, length: int = 300, extension: bool = True) -> int:
    env, nat = pair(path, extension)
    h = Hostile(env, seed=seed)
    gaps = 0
    for _ in range(max(1, ticks // length)):
        py, c = env.controller(), nat.controller()
        for s in h.run(length, t0=h.rng.uniform(-100.0, 100.0)):
            try:
                want = py.step(s)
            except CertexplainError as e:
                with pytest.raises(type(e)):
                    c.step(s)
                continue
            got = c.step(s)
            assert key(got) == key(want), s
            assert c.memory == py.memory
            gaps += not want.input_errors == []
    return gaps


@pytest.mark.parametrize("path", SPECS)
def test_decide_bit_identical(path):
    seen = agree_states(path, 10_000, seed=11)
    env, _ = pair(path)
    assert len(seen) >= 2          # the draws reach more than one behaviour
    assert sum(seen.values()) > 5_000


@pytest.mark.parametrize("path", TIMED)
def test_controller_runs_bit_identical(path):
    assert agree_runs(path, 10_000, seed=12) > 0      # some ticks had bad readings or times


@pytest.mark.parametrize("path", SPECS)
def test_ctypes_binding_bit_identical(path):
    """Without the CPython fast path (no Python headers): the ctypes binding alone."""
    env, nat = pair(path, extension=False)
    assert nat._tick is None
    agree_states(path, 2_000, seed=15, extension=False)
    if path in TIMED:
        agree_runs(path, 2_000, seed=16, extension=False)


@pytest.mark.parametrize("path", ["tests/envelopes/construction.toml", "specs/palletizing.toml",
                                  "tests/envelopes/crew_dwell.toml"])
def test_states_the_fast_path_leaves_to_python(path):
    """numpy scalars, nested objects and unknown keys: the fast path declines them and the
    decision is still the runtime's (or the same error)."""
    env, nat = pair(path)
    assert nat._tick is not None
    h = Hostile(env, seed=17, bad=0.0)
    for i in range(300):
        s = h.state()
        if i % 3 == 0:
            s = {k: np.float64(v) if isinstance(v, float) else v for k, v in s.items()}
        elif i % 3 == 1:
            s = {**s, "nope": 1.0}
        else:
            s = {k: np.int64(v) if isinstance(v, int) and not isinstance(v, bool) else
                 np.bool_(v) if isinstance(v, bool) else v for k, v in s.items()}
        try:
            want = env.decide(s)
        except CertexplainError as e:
            with pytest.raises(type(e)) as got:
                nat.decide(s)
            assert str(got.value) == str(e)
            continue
        assert key(nat.decide(s)) == key(want)


@pytest.mark.parametrize("path", TIMED)
def test_decide_with_memory(path):
    """A state carrying the controller's memory (a trace record) is that tick of the run."""
    env, nat = pair(path)
    h = Hostile(env, seed=13, bad=0.05)
    ctl = env.controller()
    for s in h.run(400):
        try:
            ctl.step(s)
        except CertexplainError:
            continue
        record = {**ctl.last.state, "memory": ctl.last.memory}
        assert key(nat.decide(record)) == key(env.decide(record))


def columns(env, states: list[dict]) -> dict:
    """The states as decide_batch columns (padded member columns with counts)."""
    spec = getattr(env, "temporal", None).spec if getattr(env, "temporal", None) else env.spec
    n = len(states)

    def number(x):
        return float(x) if isinstance(x, (int, float)) and not isinstance(x, bool) and abs(x) < 1e300 \
            or isinstance(x, float) else math.nan
    cols: dict = {}
    for v, var in spec.variables.items():
        vals = [s.get(v) for s in states]
        k = var.type.kind
        if k in ("real", "int"):
            cols[v] = np.array([number(x) for x in vals])
        elif k == "bool":
            cols[v] = np.array([x is True for x in vals])
        else:
            cols[v] = np.array([x if isinstance(x, str) else "??" for x in vals])
    for c, coll in (spec.collections.items() if spec.layout is None else ()):
        w = coll.max
        cols[c] = np.array([min(len(s[c]), w + 1) if isinstance(s.get(c), list) else -1 for s in states])
        for f, var in coll.fields.items():
            k = var.type.kind
            arr = np.zeros((n, w)) if k in ("real", "int") else np.zeros((n, w), dtype=bool) \
                if k == "bool" else np.full((n, w), "??", dtype=object)
            for i, s in enumerate(states):
                ws = s.get(c)
                for j, m in enumerate(ws[:w] if isinstance(ws, list) else []):
                    x = m.get(f) if isinstance(m, dict) else None
                    arr[i, j] = number(x) if k in ("real", "int") else (x is True) if k == "bool" \
                        else x if isinstance(x, str) else "??"
            cols[f"{c}.{f}"] = arr
    return cols


def agree_batch(path: str, n: int, seed: int) -> None:
    env, nat = pair(path)
    h = Hostile(env, seed=seed)
    cols = columns(env, [h.state() for _ in range(n)])
    for request in [None] + env.behaviours[:2]:
        want, got = env.decide_batch(cols, request), nat.decide_batch(cols, request)
        assert got.n == want.n == n
        assert got.behaviour.dtype == want.behaviour.dtype
        assert np.array_equal(got.behaviour, want.behaviour)
        assert list(got.margins) == list(want.margins)
        for cid in want.margins:
            assert np.array_equal(np.asarray(want.margins[cid], dtype=float).view(np.uint64),
                                  got.margins[cid].view(np.uint64)), cid
            assert np.array_equal(got.holds[cid], want.holds[cid])
        assert got.bad_inputs.keys() == want.bad_inputs.keys()
        for v in want.bad_inputs:
            assert np.array_equal(got.bad_inputs[v], want.bad_inputs[v])
        for b in env.behaviours:
            assert np.array_equal(got.permitted[b], want.permitted[b])


@pytest.mark.parametrize("path", SPECS)
def test_batch_bit_identical(path):
    agree_batch(path, 10_000, seed=14)


def test_batch_of_no_rows_and_bad_columns():
    env, nat = pair("specs/paper_table2.toml")
    assert nat.decide_batch({}).n == env.decide_batch({}).n
    with pytest.raises(CertexplainError, match="names no variable"):
        nat.decide_batch({"nope": [1.0]})
    with pytest.raises(CertexplainError, match="different lengths"):
        v = env.variables
        nat.decide_batch({v[0]: [1.0, 2.0], v[1]: [1.0]})
    with pytest.raises(CertexplainError, match="dict of columns"):
        nat.decide_batch([1.0])


def test_requests_and_bad_requests():
    env, nat = pair("tests/envelopes/construction.toml")
    s = Hostile(env, seed=5, bad=0.0).state()
    for b in env.behaviours:
        assert key(nat.decide(s, b)) == key(env.decide(s, b))
    with pytest.raises(CertexplainError) as want:
        env.decide(s, "fly")
    with pytest.raises(type(want.value), match="fly"):
        nat.decide(s, "fly")


def test_special_values_of_one_reading():
    """NaN, infinities, huge, subnormal and signed zeros in each real reading in turn, the
    others valid: bit-identical margins, and the bad ones named."""
    for path in ("specs/ssm_iso15066.toml", "tests/envelopes/dwell.toml", "specs/construction-crowd.toml"):
        env, nat = pair(path)
        spec = getattr(env, "temporal", None).spec if getattr(env, "temporal", None) else env.spec
        base = Hostile(env, seed=6, bad=0.0).state()
        for v, var in spec.variables.items():
            if var.type.kind != "real":
                continue
            for x in (math.nan, math.inf, -math.inf, 1e308, -1e308, 5e-324, -5e-324, 0.0, -0.0,
                      float(var.range[0]), float(var.range[1]), math.nextafter(float(var.range[1]), math.inf)):
                s = {**base, v: x}
                got, want = nat.decide(s), env.decide(s)
                assert key(got) == key(want), (v, x)
                if not (var.range[0] <= x <= var.range[1]):
                    assert any(e.get("variable") == v for e in got.input_errors)


def test_native_decisions_explain_as_python_ones():
    """A trace of native decisions is an ordinary trace: why / why-not of the native
    controller's last step equal the Python controller's."""
    env, nat = pair("tests/envelopes/dwell.toml")
    h = Hostile(env, seed=7, bad=0.0)
    py, c = env.controller(), nat.controller()
    for s in h.run(30):
        py.step(s)
        c.step(s)
    assert c.tick_state() == py.tick_state()
    assert str(c.why()) == str(py.why())
    other = next(b for b in env.behaviours if b != c.last.behaviour)
    assert str(c.why_not(other)) == str(py.why_not(other))
    c.reset()
    assert c.memory == env.controller().memory


@pytest.mark.slow
@pytest.mark.parametrize("path", SPECS)
def test_decide_bit_identical_slow(path):
    agree_states(path, 100_000, seed=21)
    agree_batch(path, 100_000, seed=22)


@pytest.mark.slow
@pytest.mark.parametrize("path", TIMED)
def test_controller_runs_bit_identical_slow(path):
    agree_runs(path, 100_000, seed=23)


@pytest.mark.parametrize("path", ["tests/envelopes/dwell.toml", "tests/envelopes/construction.toml"])
def test_traces_of_native_decisions_are_ordinary_traces(path, tmp_path):
    """The same run through the native and the Python controller writes byte-identical
    traces, and `why --trace` explains a tick of the native one."""
    import subprocess
    import sys
    from certexplain.trace import TraceWriter
    env, nat = pair(path)
    h = Hostile(env, seed=8, bad=0.05)
    reals = {v for v, x in env.temporal.spec.variables.items() if x.type.kind == "real"}
    run, last = [], -math.inf
    for s in h.run(80):
        t = s.get("t")
        if isinstance(t, float) and last < t < 1e12:     # (an int reading: see the test below)
            run.append({k: float(v) if k in reals and type(v) is int else v for k, v in s.items()})
            last = t
    for name, ctl in (("py", env.controller()), ("c", nat.controller())):
        with TraceWriter(tmp_path / f"{name}.jsonl", env) as w:
            for s in run:
                w.append(ctl.step(s), t=s["t"])
    native = (tmp_path / "c.jsonl").read_bytes()
    assert native == (tmp_path / "py.jsonl").read_bytes()
    assert native.count(b"\n") >= len(run) > 20
    at = repr(run[len(run) // 2]["t"])
    r = subprocess.run([sys.executable, "-m", "certexplain", "why", str(ROOT / path), "--trace",
                        str(tmp_path / "c.jsonl"), "--at", at], capture_output=True, text=True,
                       env={**__import__("os").environ, "PYTHONPATH": str(ROOT / "src")})
    assert r.returncode == 0 and "behaviour:" in r.stdout, r.stderr


def test_where_the_c_and_the_runtime_differ_in_type_not_value():
    """The one difference: the runtime computes with the Python types of the readings, so an
    int reading can give an int margin (an int constraint) or an int memory cell (rate(x) of
    a real x read as an int), printed `3` in JSON where the C gives the float64 `3.0`. The
    values are equal and so are their float64 bit patterns; nothing else differs."""
    env, nat = pair("tests/envelopes/sum_of_cubes.toml")
    s = {"s.a": 1, "s.b": 2, "s.c": 3}
    want, got = env.decide(s), nat.decide(s)
    assert type(want.values[0]) is int and type(got.values[0]) is float
    assert bits(want.values) == bits(got.values) and key(got) == key(want)
    env, nat = pair("tests/envelopes/dwell.toml")
    py, c = env.controller(), nat.controller()
    for t in (0.0, 0.1):
        py.step({"env.camera_conf": 0.9, "env.obstacle": False, "robot.load": 0, "t": t})
        c.step({"env.camera_conf": 0.9, "env.obstacle": False, "robot.load": 0, "t": t})
    assert type(py.memory["rate3.value"]) is int and type(c.memory["rate3.value"]) is float
    assert py.memory == c.memory


def test_enum_string_columns_match_exactly():
    """String enum columns matched in C: prefixes, extensions, empty strings, a column
    narrower than some values, and non-string columns (codes, objects) as the batch reads them."""
    env, nat = pair("specs/construction-v2.toml")
    var = next(v for v in env.spec.variables.values() if v.type.kind == "enum")
    base = columns(env, [Hostile(env, seed=9, bad=0.0).state() for _ in range(1)])
    vals = list(var.type.values)
    tricky = vals + [x[:-1] for x in vals] + [x + "x" for x in vals] + ["", " " + vals[0], vals[0].upper()]
    short = min(len(x) for x in vals)
    for col in (np.array(tricky), np.array([x[:short] for x in tricky]), np.array(tricky, dtype=object),
                np.arange(-1, len(vals) + 1).repeat(3)[:len(tricky)]):
        n = len(col)
        cols = {k: np.repeat(v, n, axis=0) for k, v in base.items()}
        cols[var.name] = col
        want, got = env.decide_batch(cols), nat.decide_batch(cols)
        assert np.array_equal(got.behaviour, want.behaviour)
        for cid in want.margins:
            assert np.array_equal(np.asarray(want.margins[cid], dtype=float).view(np.uint64),
                                  got.margins[cid].view(np.uint64))
        assert got.bad_inputs.keys() == want.bad_inputs.keys()
        for v in want.bad_inputs:
            assert np.array_equal(got.bad_inputs[v], want.bad_inputs[v])
