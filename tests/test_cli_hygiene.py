"""CLI misuse gets a clear error and the right exit code, never a traceback (issue 15,
item 9): timeouts that are not a finite number of seconds, plot targets that cannot be
written, a closed or full stdout."""
from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from conftest import CONSTRUCTION, CONSTRUCTION_BASE as BASE, ROOT
from hostile import cli

SPEC = str(CONSTRUCTION)
NEVER = """
[envelope]
id = "never"
version = "1"
[state.r]
x = { type = "real", range = [0, 1] }
[constraints.never]
holds = "r.x > 2"
[behaviours]
go = { requires = ["never"], fallback = "stop" }
stop = { requires = [], terminal = true }
[policy]
nominal = "go"
"""


@pytest.fixture
def state(tmp_path):
    p = tmp_path / "s.json"
    p.write_text(json.dumps(BASE))
    return str(p)


@pytest.fixture
def trace(tmp_path):
    p = tmp_path / "t.jsonl"
    r = cli("simulate", SPEC, ROOT / "scenarios" / "forklift_occlusion.toml", "--trace", p)
    assert r.rc == 0, r.err
    return p


TIMEOUTS = ["inf", "1e999", "nan", "0", "-1", "2e6", "soon"]


def main(*args) -> int:
    from certexplain.cli import main as run
    try:
        return run([str(a) for a in args])
    except SystemExit as e:
        return e.code


@pytest.mark.parametrize("value", TIMEOUTS)
def test_timeouts_must_be_finite_positive_seconds(state, value, capsys):
    for command in (["why", SPEC, "--state", state], ["why-not", SPEC, "--state", state, "--behaviour", "continue"],
                    ["counterfactual", SPEC, "--state", state, "--target", "continue"],
                    ["what-if", SPEC, "--state", state, "--set", "human.x=2"],
                    ["check", SPEC], ["prove", SPEC, "--no-certificates"]):
        assert main(*command, f"--timeout={value}") == 2
        err = capsys.readouterr().err
        assert "--timeout" in err and "seconds" in err and "Traceback" not in err, (command, err)


def test_a_tiny_timeout_is_still_a_timeout(tmp_path):
    spec = tmp_path / "never.toml"
    spec.write_text(NEVER)
    r = cli("check", spec, "--timeout", "0.0001", "--json")
    assert r.rc in (0, 1) and not r.traceback, r.err


@pytest.mark.parametrize("k", ["0", "101", "-3"])
def test_k_is_bounded(state, k):
    r = cli("counterfactual", SPEC, "--state", state, "--target", "continue", "--k", k)
    assert r.clean_error and "--k must be between 1 and 100" in r.err, r.err


def unwritable_folder(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        (ro / "probe").write_text("")
    except OSError:
        return ro
    for candidate in ("/sys", "/proc"):                # root writes anywhere else
        try:
            open(os.path.join(candidate, "certexplain-probe.png"), "w").close()
        except OSError:
            return candidate
    pytest.skip("no unwritable folder on this machine")


def test_plot_out_that_cannot_be_written(trace, tmp_path):
    cases = [(tmp_path / "missing" / "x.png", "does not exist"),
             (tmp_path, "is a directory"),
             (tmp_path / "x", "name the image with its format"),
             (tmp_path / "x.doc", "name the image with its format"),
             (os.path.join(unwritable_folder(tmp_path), "x.png"), "cannot write the plot")]
    for out, message in cases:
        r = cli("plot", trace, "--out", out)
        assert r.clean_error and message in r.err, (out, r.err)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ro", "t.jsonl"]


def test_plot_reports_the_file_it_wrote(trace, tmp_path):
    out = tmp_path / "margins.svg"
    r = cli("plot", trace, "--out", out, "--json")
    assert r.rc == 0 and r.json()["out"] == str(out)
    assert out.read_text().lstrip().startswith("<?xml")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["margins.svg", "t.jsonl"]
    r = cli("plot", trace, "--out", out, "--map", "--spec", SPEC, "--at", "17")
    assert r.rc == 0 and r.out.strip() == f"wrote {out}"


def test_plot_map_of_unusable_positions(trace, tmp_path):
    lines = trace.read_text().splitlines()
    rec = json.loads(lines[-1])
    rec["state"]["human.x"] = "NaN"
    lines[-1] = json.dumps(rec)
    trace.write_text("\n".join(lines) + "\n")
    r = cli("plot", trace, "--out", tmp_path / "m.png", "--map", "--spec", SPEC)
    assert r.clean_error and "reading of human.x is unusable" in r.err, r.err


def _run_with_stdout(args, stdout):
    return subprocess.run([sys.executable, "-m", "certexplain.cli", *map(str, args)], stdout=stdout,
                          stderr=subprocess.PIPE, text=True, timeout=120)


def test_a_closed_pipe_keeps_the_verdict(tmp_path):
    spec = tmp_path / "never.toml"
    spec.write_text(NEVER)
    for args, code in [(["check", spec], 1), (["check", spec, "--json"], 1), (["check", SPEC], 0)]:
        read, write = os.pipe()
        os.close(read)                                     # the reader went away
        p = _run_with_stdout(args, write)
        os.close(write)
        assert p.returncode == code and "Traceback" not in p.stderr, (args, p.stderr)
    p = subprocess.run(f"{sys.executable} -m certexplain.cli check {spec} >&-", shell=True,
                       stderr=subprocess.PIPE, text=True, timeout=120)
    assert p.returncode == 1 and "Traceback" not in p.stderr, p.stderr


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full")
def test_output_that_cannot_be_written_is_an_error(tmp_path):
    spec = tmp_path / "never.toml"
    spec.write_text(NEVER)
    with open("/dev/full", "w") as full:
        p = _run_with_stdout(["check", spec], full)
    assert p.returncode == 2 and "cannot write the output" in p.stderr and "Traceback" not in p.stderr
