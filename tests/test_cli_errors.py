"""Errors under --json are one JSON object on stdout, `{"error": {kind, message, location}}`,
with exit 2; without --json one line on stderr. `--state -` reads standard input."""
from __future__ import annotations

import io
import json
import subprocess
import sys

import pytest

from certexplain.cli import main
from conftest import CONSTRUCTION, CONSTRUCTION_BASE

BAD_SPEC = """[envelope]
id = "x"
version = "1"
[state.human]
side = { type = "enum", values = ["left", "right"] }
[constraints.near]
holds = "human.side == 'up'"
[behaviours]
stop = { requires = [], terminal = true }
[policy]
nominal = "stop"
"""


def run(capsys, *argv):
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def error_of(out: str) -> dict:
    lines = out.splitlines()
    assert len(lines) == 1, out                   # one object, nothing else on stdout
    obj = json.loads(lines[0])
    assert list(obj) == ["error"] and {"kind", "message", "location"} <= set(obj["error"])
    return obj["error"]


@pytest.fixture
def files(tmp_path):
    spec = tmp_path / "x.toml"
    spec.write_text(BAD_SPEC)
    state = tmp_path / "s.json"
    state.write_text(json.dumps(CONSTRUCTION_BASE))
    broken = tmp_path / "broken.json"
    broken.write_text('{\n  "human.x": 1.0,\n  oops\n}')
    return spec, state, broken


def test_a_spec_error_has_its_file_line_col(capsys, files):
    spec, state, _ = files
    rc, out, err = run(capsys, "decide", spec, "--state", state, "--json")
    e = error_of(out)
    assert rc == 2 and err == ""
    assert e["kind"] == "spec" and e["location"] == f"{spec}:7:24"
    assert "'up' is not a value of human.side" in e["message"] and e["message"].startswith("[constraints.near]")
    rc, out, err = run(capsys, "decide", spec, "--state", state)
    assert rc == 2 and out == "" and f"{spec}:7:24" in err and "Traceback" not in err


def test_a_state_error_is_located_and_the_location_cut_from_the_message(capsys, files):
    _, _, broken = files
    rc, out, _ = run(capsys, "decide", CONSTRUCTION, "--state", broken, "--json")
    e = error_of(out)
    assert rc == 2 and e["kind"] == "state" and e["location"] == f"{broken}:3:3"
    assert e["message"].startswith("not JSON")


@pytest.mark.parametrize("argv, kind, needle", [
    (["decide", "SPEC"], "usage", "--state"),
    (["decide", "SPEC", "--state", "S", "--frobnicate"], "usage", "--frobnicate"),
    (["why-not", "SPEC", "--state", "S", "--behaviour", "fly"], "query", "continue, slow"),
    (["ask", "SPEC", "--trace", "NOWHERE", "why?"], "trace", "no such trace"),
    (["prove", "--verify", "TMP"], "certificate", "certificate.json"),
    (["check", "NOWHERE"], "spec", "cannot read spec"),
    (["simulate", "SPEC", "NOWHERE", "--trace", "TMP/t.jsonl"], "scenario", "cannot read scenario"),
])
def test_every_kind_of_error_under_json(capsys, tmp_path, argv, kind, needle):
    s = tmp_path / "s.json"
    s.write_text(json.dumps(CONSTRUCTION_BASE))
    subst = {"SPEC": CONSTRUCTION, "S": s, "NOWHERE": tmp_path / "nowhere", "TMP": tmp_path}
    argv = [str(subst.get(a, a)).replace("TMP", str(tmp_path)) for a in argv] + ["--json"]
    rc, out, err = run(capsys, *argv)
    e = error_of(out)
    assert rc == 2 and e["kind"] == kind and needle in e["message"] + str(e["location"]), e
    assert "Traceback" not in err


def test_a_usage_error_without_json_prints_the_usage(capsys):
    rc, out, err = run(capsys, "decide", CONSTRUCTION)
    assert rc == 2 and out == ""
    assert err.startswith("usage: certexplain decide") and "error: one of the arguments --state --trace is required" in err


def test_state_from_standard_input(capsys, monkeypatch):
    monkeypatch.setattr(sys, "stdin", io.StringIO(json.dumps(dict(CONSTRUCTION_BASE, **{"human.x": 1.0}))))
    rc, out, _ = run(capsys, "decide", CONSTRUCTION, "--state", "-", "--json")
    assert rc == 0 and json.loads(out)["behaviour"] == "stop"
    monkeypatch.setattr(sys, "stdin", io.StringIO("[1, 2]"))
    rc, out, _ = run(capsys, "why", CONSTRUCTION, "--state", "-", "--json")
    e = error_of(out)
    assert rc == 2 and e["kind"] == "state" and e["location"] == "<stdin>"


def test_state_from_a_pipe():
    p = subprocess.run([sys.executable, "-m", "certexplain", "decide", str(CONSTRUCTION), "--state", "-",
                        "--json"], input=json.dumps(CONSTRUCTION_BASE), capture_output=True, text=True)
    assert p.returncode == 0 and json.loads(p.stdout)["behaviour"] == "continue"
