"""A live progress line for `check` and `prove` on a terminal; nothing otherwise."""
from __future__ import annotations

import io
import os
import pty
import subprocess
import sys
import time

import certexplain
from certexplain.cli import main
from certexplain.commands.progress import live
from certexplain.verify.check import check
from certexplain.verify.prove import obligations, prove
from conftest import CONSTRUCTION, ENVELOPES


def test_check_and_prove_report_each_step():
    env = certexplain.load(CONSTRUCTION, lenient=True)
    seen = []
    check(env, progress=lambda *a: seen.append(a))
    assert [s for s, _, _ in seen] == ["structure", "assumptions", "units", "constraints",
                                      "terminal", "behaviours", "properties"]
    assert [(d, t) for _, d, t in seen] == [(i, 7) for i in range(7)]
    seen.clear()
    prove(env, progress=lambda *a: seen.append(a))
    ids = [ob.id for ob in obligations(env)]
    assert seen == [(ob, i, len(ids)) for i, ob in enumerate(ids)]


def test_the_line_names_the_step_on_a_terminal():
    from rich.console import Console
    buf = io.StringIO()
    console = Console(file=buf, force_terminal=True, width=100)
    with live("prove cell", enabled=True, console=console) as progress:
        progress("close-means-stop", 3, 9)
        time.sleep(0.3)                       # rich redraws ten times a second
    out = buf.getvalue()
    assert "prove cell: close-means-stop" in out and "3/9" in out
    with live("prove cell", enabled=False) as progress:
        assert progress is None


def test_nothing_but_the_report_when_not_a_terminal(capsys):
    assert main(["prove", str(CONSTRUCTION), "--no-certificates"]) == 0
    out, err = capsys.readouterr()
    assert out.startswith("construction-beam-transport 1.0.0: 11/11") and err == ""


def test_a_real_terminal_sees_the_line_and_json_never_does():
    def on_tty(*argv) -> str:
        master, slave = pty.openpty()
        p = subprocess.Popen([sys.executable, "-m", "certexplain", *argv], stdin=subprocess.DEVNULL,
                             stdout=slave, stderr=slave, env=dict(os.environ, COLUMNS="120"))
        os.close(slave)
        chunks = []
        while True:
            try:
                data = os.read(master, 4096)
            except OSError:
                break
            if not data:
                break
            chunks.append(data)
        p.wait()
        os.close(master)
        return b"".join(chunks).decode(errors="replace")

    spec = str(ENVELOPES / "sum_of_cubes.toml")
    out = on_tty("check", spec, "--timeout", "0.5")
    assert "check sum-of-cubes: properties" in out and "inconclusive" in out
    out = on_tty("prove", str(CONSTRUCTION), "--no-certificates", "--json")
    assert "prove construction" not in out and out.lstrip().startswith("{")
