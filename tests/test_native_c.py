"""The generated C as C: it compiles with the strict flags of docs/native.md on every shipped
spec without uncertainty, a C program calling `<name>_step` gets the runtime's margins
(printed as exact hex floats) and the documented error codes; the build, its cache, a
machine without a compiler, and `certexplain export --format c`."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import threading
from pathlib import Path

import pytest

import certexplain
from certexplain.errors import CertexplainError
from certexplain.native import build as nbuild
from certexplain.native import export, source
from certexplain.native.hostile import Hostile

from test_native_agree import SPECS

ROOT = Path(__file__).resolve().parent.parent
CC = shutil.which("cc")
STRICT = ["-std=c99", "-pedantic", "-Wall", "-Wextra", "-Wconversion", "-Wdouble-promotion",
          "-Werror", "-O2", "-ffp-contract=off"]

pytestmark = pytest.mark.skipif(CC is None, reason="no C compiler")


@pytest.fixture(autouse=True)
def _cache(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))


@pytest.mark.parametrize("path", SPECS)
def test_compiles_with_the_strict_flags(path, tmp_path):
    env = certexplain.load(ROOT / path)
    h, c = export(env, tmp_path)
    r = subprocess.run([CC, *STRICT, "-c", str(c), "-o", str(tmp_path / "x.o")],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    text = c.read_text()
    assert "#include <stdio.h>" not in text and "malloc" not in text
    statics = [x for x in text.splitlines() if x.startswith("static")]
    assert all(x.startswith(("static const ", "static void pick(")) for x in statics)   # no mutable global
    assert "switch (" not in text or text.count("switch (") == text.count("default:")
    includes = [x for x in text.splitlines() if x.startswith("#include")]
    assert includes == ["#include <math.h>", f'#include "{h.name}"']
    assert nbuild.STRICT == STRICT          # the flags the build uses are the documented ones


def _harness(lay, state: dict, t: float | None) -> str:
    """A C program setting the readings of `state`, stepping once and printing the
    decision, then checking the error codes."""
    n, N = lay.name, lay.upper
    lines = ["#include <stdio.h>", f'#include "{n}.h"', "int main(void) {",
             f"    {n}_readings r = {{0}};", f"    {n}_memory m;", f"    {n}_decision d;",
             "    int k, e;", f"    {n}_init(&m);"]
    for v, kind, cf in lay.readings:
        x = state.get(v)
        if kind == "enum":
            x = lay.enums[v].index(x)
        elif kind == "bool":
            x = int(x)
        elif kind == "real":
            x = float(x).hex()
        lines.append(f"    r.{cf} = {x}; r.{cf}_ok = 1;")
    if t is not None:
        lines.append(f"    r.t = {float(t).hex()}; r.t_ok = 1;")
    lines += [f"    e = {n}_step(&r, {N}_REQUEST_NONE, &m, &d);", '    printf("%d %d\\n", e, d.behaviour);',
              f"    for (k = 0; k < {N}_N_CONSTRAINTS; k++) {{ printf(\"%a\\n\", d.margin_lo[k]); }}",
              f'    printf("%d\\n", {n}_step(0, -1, &m, &d));',
              f'    printf("%d\\n", {n}_step(&r, {N}_N_BEHAVIOURS, &m, &d));']
    bools = [cf for _, kind, cf in lay.cells if kind == "bool"]
    if bools:
        lines += [f"    m.{bools[0]} = 7;", f'    printf("%d\\n", {n}_step(&r, -1, &m, &d));']
    else:
        lines.append(f'    printf("%d\\n", {N}_E_MEMORY);')
    lines += [f"    {n}_init(&m);", "    r = (" + n + "_readings){0};",
              f"    e = {n}_step(&r, -1, &m, &d);",
              '    printf("%d %d\\n", e, d.n_bad);',
              f"    for (k = 0; k < {N}_N_CONSTRAINTS; k++) {{ printf(\"%a\\n\", d.margin_lo[k]); }}",
              "    return 0;", "}"]
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("path", ["specs/ssm_iso15066.toml", "specs/palletizing.toml",
                                  "tests/envelopes/dwell.toml", "tests/envelopes/sum_of_cubes.toml"])
def test_a_c_program_gets_the_runtime_decision(path, tmp_path):
    env = certexplain.load(ROOT / path)
    header, src, lay = source(env)
    export(env, tmp_path)
    h = Hostile(env, seed=3, bad=0.0)
    state = next(s for s in (h.state() for _ in range(1000))
                 if all(v in s for v, _, _ in lay.readings)
                 and not any("variable" in e for e in env.decide(s).input_errors))
    t = 0.0 if lay.timed else None
    (tmp_path / "main.c").write_text(_harness(lay, state, t))
    exe = tmp_path / "main"
    r = subprocess.run([CC, "-std=c99", "-O2", "-ffp-contract=off", "-I", str(tmp_path), str(tmp_path / "main.c"),
                        str(tmp_path / f"{lay.name}.c"), "-o", str(exe), "-lm"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.split("\n")
    want = env.decide({**state, "t": t} if t is not None else state)
    nc = len(lay.constraints)
    assert out[0] == f"0 {lay.behaviours.index(want.behaviour)}"
    assert [float.fromhex(x) for x in out[1:1 + nc]] == [float(v) for v in want.values]
    assert [x.hex() for x in map(float.fromhex, out[1:1 + nc])] == [float(v).hex() for v in want.values]
    assert out[1 + nc:4 + nc] == ["1", "2", "3"]            # E_NULL, E_REQUEST, E_MEMORY
    e, nbad = out[4 + nc].split()
    assert e == "0" and int(nbad) == len(lay.checked)       # nothing present: every reading bad
    empty = env.decide({"t": "x"} if lay.timed else {})
    assert [float.fromhex(x) for x in out[5 + nc:5 + 2 * nc]] == [float(v) for v in empty.values]


def test_the_build_is_cached_and_concurrent_builds_are_safe(tmp_path):
    env = certexplain.load(ROOT / "specs/paper_table2.toml")
    header, src, lay = source(env)
    paths, errors = [], []

    def one():
        try:
            paths.append(nbuild.build(lay.name, header, src, env.digest, "test"))
        except Exception as e:          # noqa: BLE001 (reported below)
            errors.append(e)
    threads = [threading.Thread(target=one) for _ in range(4)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert not errors and len(set(paths)) == 1
    lib = paths[0]
    assert lib.is_relative_to(tmp_path / "cache" / "certexplain" / "native")
    stamp = lib.stat().st_mtime_ns
    assert nbuild.build(lay.name, header, src, env.digest, "test") == lib
    assert lib.stat().st_mtime_ns == stamp                  # not rebuilt
    assert nbuild.build(lay.name, header, src, env.digest, "other") != lib    # keyed by version
    assert [p.name for p in lib.parent.iterdir() if p.is_dir()] == []        # no temporary left
    a, b = env.native(), env.native()
    assert a.library == b.library


def test_no_compiler_is_a_clear_error(tmp_path, monkeypatch):
    monkeypatch.setenv("PATH", str(tmp_path))
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setitem(sys.modules, "ziglang", None)
    nbuild.compiler.cache_clear()
    try:
        env = certexplain.load(ROOT / "specs/paper_table2.toml")
        with pytest.raises(CertexplainError, match="no C compiler") as e:
            env.native()
        assert "certexplain[native]" in str(e.value)
    finally:
        nbuild.compiler.cache_clear()


def test_a_spec_with_uncertainty_is_refused_clearly():
    env = certexplain.load(ROOT / "specs/construction.toml")
    with pytest.raises(CertexplainError, match="uncertainty"):
        env.native()


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "certexplain", *args], capture_output=True, text=True,
                          cwd=cwd, env={**os.environ, "PYTHONPATH": str(ROOT / "src")})


def test_export_format_c(tmp_path):
    r = _cli("export", str(ROOT / "specs/palletizing.toml"), "--format", "c", "--out", str(tmp_path / "out"))
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == [str(tmp_path / "out" / "palletizing_cell.h"), str(tmp_path / "out" / "palletizing_cell.c")]
    assert "palletizing_cell_step(" in (tmp_path / "out" / "palletizing_cell.h").read_text()
    r = _cli("export", str(ROOT / "specs/palletizing.toml"), "--format", "c", "--out", str(tmp_path / "j"), "--json")
    assert r.returncode == 0 and json.loads(r.stdout)["format"] == "c"
    for bad in (["--format", "c"], ["--format", "c", "--out", "/proc/nope/x"]):
        r = _cli("export", str(ROOT / "specs/palletizing.toml"), *bad)
        assert r.returncode == 2 and "Traceback" not in r.stderr and "--out" in r.stderr
    r = _cli("export", str(ROOT / "specs/construction.toml"), "--format", "c", "--out", str(tmp_path / "u"))
    assert r.returncode == 2 and "uncertainty" in r.stderr and "Traceback" not in r.stderr
