"""What a plain install gives a new user: the shipped specs and scenarios as package data,
`python -m certexplain`, a typed package, a licence, and a demo that cleans up after itself."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import pytest

from certexplain.cli import main
from certexplain.resources import scenario_path, spec_path
from conftest import ROOT

SHIPPED = sorted((ROOT / "specs").glob("*")) + sorted((ROOT / "scenarios").glob("*"))


def test_every_shipped_file_is_package_data_with_the_same_bytes():
    for f in SHIPPED:
        find = spec_path if f.parent.name == "specs" else scenario_path
        assert find(f.name).read_bytes() == f.read_bytes(), f


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(out), str(ROOT)],
                   check=True, capture_output=True)
    return next(out.glob("certexplain-*.whl"))


def test_the_wheel_carries_data_types_and_licence(wheel):
    z = zipfile.ZipFile(wheel)
    names = set(z.namelist())
    for f in SHIPPED:
        assert z.read(f"certexplain/data/{f.parent.name}/{f.name}") == f.read_bytes()
    assert {"certexplain/py.typed", "certexplain/__main__.py"} <= names
    meta = next(n for n in names if n.endswith(".dist-info/METADATA"))
    text = z.read(meta).decode()
    assert "License-Expression: MIT" in text and "Classifier: Typing :: Typed" in text
    assert any(n.endswith("licenses/LICENSE") for n in names)


def test_demo_runs_from_a_plain_install_in_any_folder(wheel, tmp_path):
    """The wheel installed (no editable link to this checkout) and run from an empty folder."""
    site = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(site),
                    str(wheel)], check=True, capture_output=True)
    work = tmp_path / "elsewhere"
    work.mkdir()
    env = dict(os.environ, PYTHONPATH=str(site), TMPDIR=str(work))
    where = subprocess.run([sys.executable, "-c", "import certexplain; print(certexplain.__file__)"],
                           cwd=work, env=env, capture_output=True, text=True, check=True).stdout
    assert where.startswith(str(site))
    p = subprocess.run([sys.executable, "-m", "certexplain", "demo", "--json"], cwd=work, env=env,
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout)
    assert out["decisions"]["manual_follow"] > 0 and out["trace"] is None
    assert list(work.iterdir()) == []                       # no temporary trace left behind


def test_demo_removes_its_temporary_trace(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    assert main(["demo"]) == 0
    assert "--trace FILE" in capsys.readouterr().out
    assert list(tmp_path.iterdir()) == []


def test_demo_keeps_the_trace_when_asked(tmp_path, capsys):
    out = tmp_path / "run.jsonl"
    assert main(["demo", "--json", "--keep-trace", str(out)]) == 0
    assert json.loads(capsys.readouterr().out)["trace"] == str(out)
    header = json.loads(out.read_text().splitlines()[0])
    assert header["envelope"] == "construction-beam-transport"


def test_python_m_certexplain():
    p = subprocess.run([sys.executable, "-m", "certexplain", "--version"], capture_output=True, text=True)
    assert p.returncode == 0 and p.stdout.strip() == "certexplain 0.1.0"
