"""`chat`: readline line editing and history on a terminal, JSON Lines under --json, and a
scenario `say` that cannot be answered recorded as unanswered (the run goes on)."""
from __future__ import annotations

import json
import os
import select
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from certexplain.dialogue import load_scenario, simulate

ROOT = Path(__file__).resolve().parent.parent
SPEC = str(ROOT / "tests" / "envelopes" / "construction.toml")   # the fixture's (exact) envelope
SCENARIO = ROOT / "scenarios" / "forklift_occlusion.toml"


@pytest.fixture(scope="module")
def trace(construction, tmp_path_factory):
    path = tmp_path_factory.mktemp("chat") / "forklift.jsonl"
    simulate(construction, load_scenario(SCENARIO), path)
    return path


def cli(*args, stdin=None):
    return subprocess.run([sys.executable, "-m", "certexplain.cli", *args], capture_output=True,
                          text=True, input=stdin, timeout=120)


class Pty:
    """A chat process on a pseudo-terminal."""

    def __init__(self, *args):
        import pty
        self.master, slave = pty.openpty()
        env = dict(os.environ, TERM="xterm")
        self.p = subprocess.Popen([sys.executable, "-m", "certexplain.cli", "chat", *args],
                                  stdin=slave, stdout=slave, stderr=slave, close_fds=True, env=env)
        os.close(slave)
        self.buf = b""

    def until(self, token: bytes, timeout: float = 60.0, count: int = 1) -> None:
        """Read until `token` has appeared `count` times in all output so far."""
        end = time.time() + timeout
        while self.buf.count(token) < count and time.time() < end:
            r, _, _ = select.select([self.master], [], [], 0.5)
            if r:
                try:
                    self.buf += os.read(self.master, 65536)
                except OSError:
                    break
        assert self.buf.count(token) >= count, self.buf.decode(errors="replace")[-2000:]

    def send(self, raw: bytes) -> None:
        os.write(self.master, raw)

    def close(self) -> int:
        try:
            return self.p.wait(timeout=30)
        finally:
            if self.p.poll() is None:
                self.p.kill()
            os.close(self.master)


def test_arrow_keys_edit_and_recall_lines(trace, tmp_path):
    history = tmp_path / "history"
    c = Pty(SPEC, "--trace", str(trace), "--at", "17", "--history", str(history))
    try:
        c.until(b"you> ")
        c.send(b"Why did you stop?\r")
        c.until(b"you> ", count=2)                    # typed ahead, keys are echoed by the tty
        c.send(b"\x1b[A\r")                          # up arrow: the last line again ("why?" once more)
        c.until(b"In numbers:")
        assert c.buf.count(b"you> Why did you stop?") == 2
        c.until(b"you> ", count=3)
        c.send(b"was it the forkliftt\x7f?\r")          # backspace edits the line
        c.until(b"Yes:")
        c.until(b"you> ", count=4)
        c.send(b":quit\r")
        assert c.close() == 0
    finally:
        if c.p.poll() is None:
            c.p.kill()
    out = c.buf.decode(errors="replace")
    assert "^[[A" not in out and "\\x1b[A" not in out
    assert "Why did you stop?" in history.read_text()      # kept across sessions


def test_chat_json_lines(trace):
    r = cli("chat", SPEC, "--trace", str(trace), "--json",
            stdin=":at 17\nwhy did you stop?\nwhat if I step back 1e999 m?\n:at 500\n:role boss\n:history\n:quit\n")
    assert r.returncode == 0, r.stderr
    rows = [json.loads(line) for line in r.stdout.splitlines()]
    assert len(rows) == 6                                  # one object per turn, nothing else
    assert rows[0] == {"command": "at", "t": 17.0, "behaviour": "pause"}
    assert rows[1]["said"] == "why did you stop?" and rows[1]["intent"] == "why"
    assert "visibility_slow" in rows[1]["grounding"]["constraints"]
    assert rows[2]["refused"]["kind"] == "number"
    assert rows[3]["error"]["kind"] == "QueryError" and "outside the trace" in rows[3]["error"]["message"]
    assert "role 'boss'" in rows[4]["error"]["message"]
    assert [h["said"] for h in rows[5]["history"]] == ["why did you stop?", "what if I step back 1e999 m?"]


def test_an_unanswerable_say_is_recorded_not_fatal(construction, tmp_path):
    sc = tmp_path / "s.toml"
    sc.write_text(SCENARIO.read_text().split("# The paper's conversation")[0] + textwrap.dedent("""
        [[events]]
        t = 3
        say = "what if it leaves?"
        [[events]]
        t = 17
        say = "Why did you stop?"
        """))
    r = simulate(construction, load_scenario(sc), tmp_path / "t.jsonl")
    assert r.ticks == 401 and sum(r.decisions.values()) == 401        # the whole run, no abort
    first, second = r.turns
    assert first.answer.content["unanswered"] and "what should be gone" in first.answer.text
    assert first.answer.to_json()["unanswered"]
    assert second.answer.intent == "why" and "Zone C" in second.answer.text
    out = cli("simulate", SPEC, str(sc), "--trace", str(tmp_path / "u.jsonl"), "--json")
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["turns"][0]["unanswered"]
