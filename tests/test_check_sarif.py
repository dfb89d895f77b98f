"""`check --format sarif`: a SARIF 2.1.0 log whose results are the findings, located at
their subjects, for editors and CI annotations."""
from __future__ import annotations

import json

import pytest

from certexplain.cli import main
from conftest import CONSTRUCTION, SPECS, slow_heavy
from test_check_locate import FAULTY


def sarif(capsys, path, *extra) -> tuple[int, dict]:
    rc = main(["check", str(path), "--format", "sarif", *extra])
    return rc, json.loads(capsys.readouterr().out)


def test_the_log_mirrors_the_json_report(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "faulty.toml").write_text(FAULTY)
    rc, log = sarif(capsys, "faulty.toml")
    assert rc == 1
    assert main(["check", "faulty.toml", "--json"]) == 1
    report = json.loads(capsys.readouterr().out)
    assert log["version"] == "2.1.0" and log["$schema"].endswith("sarif-2.1.0.json")
    (run,) = log["runs"]
    driver = run["tool"]["driver"]
    assert driver["name"] == "certexplain" and driver["version"] == "0.1.0"
    ids = [r["id"] for r in driver["rules"]]
    assert len(ids) == len(set(ids))
    assert run["artifacts"] == [{"location": {"uri": "faulty.toml"}, "mimeType": "application/toml"}]
    assert len(run["results"]) == len(report["findings"])
    level = {"error": "error", "warning": "warning", "info": "note"}
    for res, f in zip(run["results"], report["findings"]):
        assert res["ruleId"] == f["check"] and ids[res["ruleIndex"]] == f["check"]
        assert res["level"] == level[f["severity"]]
        assert f["message"] in res["message"]["text"]
        (loc,) = res["locations"]
        region = loc["physicalLocation"]["region"]
        assert f"faulty.toml:{region['startLine']}:{region['startColumn']}" == f["location"]
        assert loc["physicalLocation"]["artifactLocation"] == {"uri": "faulty.toml", "index": 0}
        assert loc["logicalLocations"] == [{"name": f["subject"], "kind": "member"}]
        assert res["properties"].get("witness") == f["witness"]


def test_a_clean_envelope_and_an_absolute_path(capsys):
    rc, log = sarif(capsys, CONSTRUCTION.resolve())
    assert rc == 0 and log["runs"][0]["properties"]["consistent"] is True
    uri = log["runs"][0]["artifacts"][0]["location"]["uri"]
    assert uri == CONSTRUCTION.resolve().as_uri()
    (res,) = log["runs"][0]["results"]                          # the one warning, with its witness
    assert res["level"] == "warning" and res["properties"]["witness"]


def test_format_and_json_must_agree(capsys):
    assert main(["check", str(SPECS / "construction.toml"), "--json", "--format", "sarif"]) == 2
    err = json.loads(capsys.readouterr().out)["error"]
    assert err["kind"] == "usage" and "--format sarif" in err["message"]
    assert main(["check", str(SPECS / "construction.toml"), "--format", "json"]) == 0
    assert json.loads(capsys.readouterr().out)["consistent"] is True


def test_errors_under_sarif_are_json_objects(capsys, tmp_path):
    rc = main(["check", str(tmp_path / "none.toml"), "--format", "sarif"])
    assert rc == 2 and json.loads(capsys.readouterr().out)["error"]["kind"] == "spec"


@pytest.mark.parametrize("path", slow_heavy(sorted(SPECS.glob("*.toml"))))
def test_shipped_specs(capsys, path):
    rc, log = sarif(capsys, path)
    assert all(r["locations"][0]["physicalLocation"]["region"]["startLine"] > 1
               for r in log["runs"][0]["results"])
