"""`certexplain decide`: table by default, the documented JSON with --json, and the exit codes."""
from __future__ import annotations

import json
import subprocess
import sys

from conftest import CONSTRUCTION, CONSTRUCTION_BASE


def cli(*args):
    p = subprocess.run([sys.executable, "-m", "certexplain.cli", *args], capture_output=True, text=True)
    return p.returncode, p.stdout, p.stderr


def state_file(tmp_path, **changes):
    s = dict(CONSTRUCTION_BASE)
    s.update({k.replace("__", "."): v for k, v in changes.items()})
    p = tmp_path / "s.json"
    p.write_text(json.dumps(s))
    return str(p)


def test_json(tmp_path):
    rc, out, err = cli("decide", str(CONSTRUCTION), "--state", state_file(tmp_path, env__visibility=0.52), "--json")
    assert rc == 0, err
    d = json.loads(out)
    assert d["behaviour"] == "slow" and d["binding"] == ["visibility"]
    assert d["constraints"]["visibility"]["holds"] is False
    assert abs(d["constraints"]["visibility"]["margin"] + 0.08) < 1e-12


def test_table(tmp_path):
    rc, out, _ = cli("decide", str(CONSTRUCTION), "--state", state_file(tmp_path, human__x=1.0))
    assert rc == 0
    assert "behaviour: stop" in out and "binding:   proximity" in out
    assert "proximity" in out and "VIOLATED" in out


def test_request(tmp_path):
    s = state_file(tmp_path, human__x=0.8, human__side="right", human__guiding=True, robot__speed=0.0)
    rc, out, _ = cli("decide", str(CONSTRUCTION), "--state", s, "--request", "manual_follow", "--json")
    assert rc == 0 and json.loads(out)["behaviour"] == "manual_follow"
    rc, _, err = cli("decide", str(CONSTRUCTION), "--state", s, "--request", "fly")
    assert rc == 2 and "behaviours: continue" in err and "Traceback" not in err


def test_bad_inputs_exit_2_without_traceback(tmp_path):
    bad = tmp_path / "bad.json"
    for content, msg in [("[1,2]", "JSON object"), ("{nope", "not JSON"),
                         ('{"human.q": 1}', "names no variable"),
                         ('{"base": {"human.x": 1}}', "names no variable")]:
        bad.write_text(content)
        rc, out, err = cli("decide", str(CONSTRUCTION), "--state", str(bad))
        assert rc == 2 and msg in err and "Traceback" not in err, (content, err)
    rc, _, err = cli("decide", str(tmp_path / "none.toml"), "--state", str(bad))
    assert rc == 2 and "cannot read spec" in err
    rc, _, err = cli("decide", str(CONSTRUCTION))
    assert rc == 2 and "--state" in err


def test_fail_safe_reading_reported(tmp_path):
    rc, out, _ = cli("decide", str(CONSTRUCTION), "--state", state_file(tmp_path, env__visibility="dark"), "--json")
    d = json.loads(out)
    assert rc == 0 and d["behaviour"] == "pause"
    assert d["input_errors"][0]["variable"] == "env.visibility"


def test_a_reading_given_twice_is_refused(tmp_path):
    bad = tmp_path / "twice.json"
    for content in ['{"human.x": 5, "human": {"x": 0.5}}', '{"human.x": 5, "human.x": 0.5}']:
        bad.write_text(content)
        rc, _, err = cli("decide", str(CONSTRUCTION), "--state", str(bad))
        assert rc == 2 and "twice" in err and "Traceback" not in err, err
