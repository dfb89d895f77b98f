"""The tracebacks of the hostile-input campaign on the log path, each now a clean answer:
flat member keys with a non-ASCII digit or a 5,000-digit index (fail-safe readings), a
`[time] dt` whose minimum is the smallest float (`check` answers). (`rate = 1e308` and
`max_age = 1e308` in an ingest mapping: tests/test_logpath_outputs.py.)"""
from __future__ import annotations

import json

import certexplain

from conftest import SPECS
from fleetspec import run_cli

CROWD = SPECS / "construction-crowd.toml"
SCENE = {"robot.x": 0.0, "robot.y": 0.0, "robot.speed": 0.2, "env.visibility": 0.95}


def test_a_non_ascii_digit_is_an_id_and_a_bad_one():
    env = certexplain.load(CROWD)
    d = env.decide({**SCENE, "workers[²].x": 5.0, "workers[²].y": 5.0})
    assert d.behaviour == env.spec.terminal or "proximity" in d.active
    [err] = [e for e in d.input_errors if e["variable"] == "workers"]
    assert "has the id '²'" in err["problem"] and "proximity" in err["constraints"]


def test_a_5000_digit_index_is_too_many_members():
    env = certexplain.load(CROWD)
    big = "9" * 5000
    d = env.decide({**SCENE, f"workers[{big}].x": 5.0})
    [err] = [e for e in d.input_errors if e["variable"] == "workers"]
    assert err["problem"] == f"{env.spec.collections['workers'].max + 1} members, more than max = " \
                             f"{env.spec.collections['workers'].max}"
    assert not d.holds["proximity"]


def test_leading_zeros_name_the_same_position():
    env = certexplain.load(CROWD)
    far = {"x": 9.0, "y": 9.0}
    a = env.decide({**SCENE, "workers": [far, far]})
    b = env.decide({**SCENE, "workers[0].x": 9.0, "workers[0].y": 9.0,
                    "workers[" + "0" * 5000 + "1].x": 9.0, "workers[001].y": 9.0})
    assert (a.behaviour, a.margins) == (b.behaviour, b.margins) and not b.input_errors


def test_flat_keys_on_the_command_line(tmp_path, capsys):
    for key in ("workers[²].x", "workers[" + "7" * 5000 + "].y"):
        p = tmp_path / "s.json"
        p.write_text(json.dumps({**SCENE, key: 1.0}))
        rc, out, err = run_cli(capsys, "decide", CROWD, "--state", p, "--json")
        assert rc == 0 and "Traceback" not in err
        assert json.loads(out)["constraints"]["proximity"]["holds"] is False
    p.write_text(json.dumps({**SCENE, "workers[²].x": 1.0, "workers[3].y": 1.0}))
    rc, out, err = run_cli(capsys, "decide", CROWD, "--state", p)
    assert rc == 2 and "named both by position and by id" in err and "Traceback" not in err


def test_check_with_the_smallest_dt(tmp_path, capsys):
    text = (SPECS / "construction.toml").read_text()
    assert "\ndt = [0.05, 0.5]\n" in text
    p = tmp_path / "tiny-dt.toml"
    p.write_text(text.replace("\ndt = [0.05, 0.5]\n", "\ndt = [5e-324, 0.25]\n"))
    rc, out, err = run_cli(capsys, "check", p, "--json")
    assert rc in (0, 1) and "Traceback" not in err and "OverflowError" not in err, err
    assert isinstance(json.loads(out), dict)
