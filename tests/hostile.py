"""Helpers of the hostile-input tests: run the CLI (in a subprocess, with time and memory
bounds), and tell a clean error from a traceback or a hang."""
from __future__ import annotations

import json
import os
import resource
import signal
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MEMORY_LIMIT = 2 * 2**30                 # address space of a CLI run under test (bytes)


# A run's time bound is CPU seconds (RLIMIT_CPU), which other load on the machine does not
# consume, so a bomb is judged the same on a quiet or a busy machine; the wall clock only
# catches a process that waits for ever (WALL x the bound, plus a margin for start-up).
WALL = 4
WALL_MARGIN = 30.0
_CPU_KILLED = (-signal.SIGXCPU, -signal.SIGKILL)


@dataclass
class Run:
    rc: int | None                       # None: killed at the time limit (a hang)
    out: str
    err: str
    seconds: float = 0.0

    @property
    def traceback(self) -> bool:
        return "Traceback (most recent call last)" in self.err or \
            (self.rc is not None and self.rc < 0 and not self.hang)

    @property
    def hang(self) -> bool:
        """Killed at its bound: CPU time spent (SIGXCPU / SIGKILL) or the wall clock."""
        return self.rc is None or self.rc in _CPU_KILLED

    @property
    def clean_error(self) -> bool:
        """Exit 2 with a one-paragraph message and no traceback."""
        return self.rc == 2 and not self.traceback and self.err.strip() != ""

    def json(self) -> dict:
        return json.loads(self.out)


def _limits(memory: int, cpu: float | None = None):
    def apply():
        resource.setrlimit(resource.RLIMIT_AS, (memory, memory))
        resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
        if cpu is not None:
            soft = max(1, int(-(-cpu // 1)))
            resource.setrlimit(resource.RLIMIT_CPU, (soft, soft + 1))
    return apply


def _wall(timeout: float) -> float:
    return timeout * WALL + WALL_MARGIN


def cli(*args, timeout: float = 60, memory: int = MEMORY_LIMIT, stdin: str | None = None,
        cwd: str | Path | None = None, **popen) -> Run:
    """`certexplain ARGS` in a fresh interpreter, killed after `timeout` s of CPU time (or
    WALL times that on the wall clock), within `memory`."""
    import time
    start = time.perf_counter()
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
    try:
        p = subprocess.run([sys.executable, "-m", "certexplain.cli", *map(str, args)],
                           capture_output=True, text=True, timeout=_wall(timeout), input=stdin,
                           preexec_fn=_limits(memory, timeout), cwd=cwd, env=env, **popen)
    except subprocess.TimeoutExpired as e:
        return Run(None, _text(e.stdout), _text(e.stderr), time.perf_counter() - start)
    return Run(p.returncode, p.stdout, p.stderr, time.perf_counter() - start)


def python(code: str, *, timeout: float = 60, memory: int = MEMORY_LIMIT) -> Run:
    """Python `code` in a fresh interpreter under the same bounds as `cli`."""
    import time
    start = time.perf_counter()
    try:
        p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           timeout=_wall(timeout), preexec_fn=_limits(memory, timeout))
    except subprocess.TimeoutExpired as e:
        return Run(None, _text(e.stdout), _text(e.stderr), time.perf_counter() - start)
    return Run(p.returncode, p.stdout, p.stderr, time.perf_counter() - start)


def _text(b) -> str:
    if b is None:
        return ""
    return b.decode("utf-8", "replace") if isinstance(b, bytes) else b
