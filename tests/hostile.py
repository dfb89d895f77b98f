"""Helpers of the hostile-input tests: run the CLI (in a subprocess, with time and memory
bounds), and tell a clean error from a traceback or a hang."""
from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MEMORY_LIMIT = 2 * 2**30                 # address space of a CLI run under test (bytes)


@dataclass
class Run:
    rc: int | None                       # None: killed at the time limit (a hang)
    out: str
    err: str
    seconds: float = 0.0

    @property
    def traceback(self) -> bool:
        return "Traceback (most recent call last)" in self.err or (self.rc is not None and self.rc < 0)

    @property
    def hang(self) -> bool:
        return self.rc is None

    @property
    def clean_error(self) -> bool:
        """Exit 2 with a one-paragraph message and no traceback."""
        return self.rc == 2 and not self.traceback and self.err.strip() != ""

    def json(self) -> dict:
        return json.loads(self.out)


def _limits(memory: int):
    def apply():
        resource.setrlimit(resource.RLIMIT_AS, (memory, memory))
        resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
    return apply


def cli(*args, timeout: float = 60, memory: int = MEMORY_LIMIT, stdin: str | None = None,
        cwd: str | Path | None = None, **popen) -> Run:
    """`certexplain ARGS` in a fresh interpreter, killed after `timeout` s, within `memory`."""
    import time
    start = time.perf_counter()
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
    try:
        p = subprocess.run([sys.executable, "-m", "certexplain.cli", *map(str, args)],
                           capture_output=True, text=True, timeout=timeout, input=stdin,
                           preexec_fn=_limits(memory), cwd=cwd, env=env, **popen)
    except subprocess.TimeoutExpired as e:
        return Run(None, _text(e.stdout), _text(e.stderr), time.perf_counter() - start)
    return Run(p.returncode, p.stdout, p.stderr, time.perf_counter() - start)


def python(code: str, *, timeout: float = 60, memory: int = MEMORY_LIMIT) -> Run:
    """Python `code` in a fresh interpreter under the same bounds as `cli`."""
    import time
    start = time.perf_counter()
    try:
        p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           timeout=timeout, preexec_fn=_limits(memory))
    except subprocess.TimeoutExpired as e:
        return Run(None, _text(e.stdout), _text(e.stderr), time.perf_counter() - start)
    return Run(p.returncode, p.stdout, p.stderr, time.perf_counter() - start)


def _text(b) -> str:
    if b is None:
        return ""
    return b.decode("utf-8", "replace") if isinstance(b, bytes) else b
