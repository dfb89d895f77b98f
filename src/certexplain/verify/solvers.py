"""Discharge one SMT-LIB2 script with z3 and, independently, with cvc5.

Both solvers read the same text; neither sees the other's terms. Each runs in a worker
process of its own (`solver_worker.py`), kept for the next script, with a memory budget
(its address space is capped) and a wall-clock deadline: the solver is given the timeout,
and a worker still busy at 1.05 times the timeout is killed (and replaced), so `--timeout`
holds for both solvers whatever they do inside. z3 and cvc5 run side by side. A timeout,
a memory-out or an incomplete answer is `unknown` with its reason, never a verdict."""
from __future__ import annotations

import atexit
import json
import os
import select
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path

RESULTS = ("sat", "unsat", "unknown")
MEMORY_MB = 4096              # per solver process
GRACE = 1.05                  # a worker still busy at GRACE * timeout is killed
STARTUP_S = 60.0              # a worker must be ready within this (imports only)
Z3_MEMOUT = 101               # z3's exit code when it cannot allocate
WORKER = Path(__file__).with_name("solver_worker.py")


@dataclass
class SolverResult:
    """One solver's answer to one script; `model` maps declared names to Python values."""
    solver: str
    version: str
    result: str
    seconds: float
    model: dict[str, object] | None = None
    reason: str = ""
    extra: dict = field(default_factory=dict)

    def to_json(self) -> dict:
        out = {"result": self.result, "seconds": round(self.seconds, 4)}
        if self.reason:
            out["reason"] = self.reason
        return out


def _untag(v: dict):
    (k, x), = v.items()
    return {"b": lambda: x, "i": lambda: int(x), "q": lambda: Fraction(x), "s": lambda: x}[k]()


class SolverDied(Exception):
    """The worker ended without answering (killed, crashed, or out of memory)."""


class _Worker:
    """One solver in a child process: ready after its imports, one request at a time."""

    def __init__(self, solver: str, memory_mb: int):
        self.solver, self.memory_mb = solver, memory_mb
        self.pid = os.getpid()
        self.stderr = tempfile.TemporaryFile()
        self.proc = subprocess.Popen([sys.executable, "-P", str(WORKER), solver, str(memory_mb)],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=self.stderr, bufsize=0)
        self.buffer = b""
        self.version: str | None = None

    def _line(self, deadline: float) -> dict:
        """The next JSON line from the worker, or SolverDied / TimeoutError."""
        fd = self.proc.stdout.fileno()
        while b"\n" not in self.buffer:
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError
            ready, _, _ = select.select([fd], [], [], left)
            if ready:
                chunk = os.read(fd, 1 << 16)
                if not chunk:
                    raise SolverDied(self._why_dead())
                self.buffer += chunk
        line, _, self.buffer = self.buffer.partition(b"\n")
        return json.loads(line)

    def ready(self) -> str:
        if self.version is None:
            self.version = self._line(time.monotonic() + STARTUP_S)["ready"]
        return self.version

    def send(self, text: str, timeout_ms: int) -> float:
        self.ready()
        self.stderr.seek(0)                  # keep what this script makes it say, only
        self.stderr.truncate()
        self.proc.stdin.write((json.dumps({"text": text, "timeout_ms": int(timeout_ms)}) + "\n").encode())
        self.proc.stdin.flush()
        return time.monotonic()

    def receive(self, started: float, timeout_ms: int) -> dict:
        return self._line(started + GRACE * timeout_ms / 1000)

    def out_of_memory(self) -> str:
        return f"out of memory (budget {self.memory_mb} MiB)"

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait()

    def _why_dead(self) -> str:
        code = self.proc.wait()
        self.stderr.seek(0)
        tail = self.stderr.read()[-2000:].decode(errors="replace")
        if (code == Z3_MEMOUT and self.solver == "z3") or "bad_alloc" in tail \
                or "MemoryError" in tail or "out of memory" in tail.lower():
            return self.out_of_memory()
        return f"the {self.solver} process ended (exit code {code})" + \
            (f": {tail.strip().splitlines()[-1]}" if tail.strip() else "")


_WORKERS: dict[tuple[str, int], _Worker] = {}


def _worker(solver: str, memory_mb: int) -> _Worker:
    w = _WORKERS.get((solver, memory_mb))
    if w is None or w.pid != os.getpid() or w.proc.poll() is not None:
        w = _WORKERS[(solver, memory_mb)] = _Worker(solver, memory_mb)
    return w


def _retire(solver: str, memory_mb: int) -> None:
    """Kill a worker that overran or died, and start its replacement right away (its
    imports then overlap with whatever the caller does next)."""
    w = _WORKERS.pop((solver, memory_mb), None)
    if w is not None:
        w.kill()
    _WORKERS[(solver, memory_mb)] = _Worker(solver, memory_mb)


@atexit.register
def _shutdown() -> None:
    for w in _WORKERS.values():
        if w.pid == os.getpid():
            w.kill()
    _WORKERS.clear()


def version(solver: str, memory_mb: int = MEMORY_MB) -> str:
    try:
        return _worker(solver, memory_mb).ready()
    except (SolverDied, TimeoutError, OSError, KeyError, ValueError) as e:
        _retire(solver, memory_mb)
        return f"unavailable ({e})"


def z3_version() -> str:
    return version("z3")


def cvc5_version() -> str:
    return version("cvc5")


def run(solvers: tuple[str, ...], text: str, timeout_ms: int = 10000,
        memory_mb: int = MEMORY_MB) -> dict[str, SolverResult]:
    """Give the script to each solver at once; collect each answer by its own deadline."""
    sent: dict[str, tuple[_Worker, float]] = {}
    out: dict[str, SolverResult] = {}
    for s in solvers:
        w = _worker(s, memory_mb)
        try:
            sent[s] = w, w.send(text, timeout_ms)
        except (SolverDied, TimeoutError, OSError, ValueError) as e:
            _retire(s, memory_mb)
            out[s] = SolverResult(s, "?", "unknown", 0.0, reason=f"{s} could not start: {e}")
    for s, (w, t0) in sent.items():
        try:
            a = w.receive(t0, timeout_ms)
        except TimeoutError:
            _retire(s, memory_mb)
            out[s] = SolverResult(s, w.version or "?", "unknown", time.monotonic() - t0,
                                  reason=f"timeout: no answer within {timeout_ms / 1000:g} s "
                                         "(the solver was stopped)")
            continue
        except SolverDied as e:
            _retire(s, memory_mb)
            out[s] = SolverResult(s, w.version or "?", "unknown", time.monotonic() - t0,
                                  reason=str(e))
            continue
        model = {k: _untag(v) for k, v in a["model"].items()} if "model" in a else None
        reason = a.get("reason", "")
        if a["result"] == "unknown" and "memory" in reason:        # z3's own memory limit
            reason = w.out_of_memory()
            _retire(s, memory_mb)
        out[s] = SolverResult(s, w.version, a["result"], time.monotonic() - t0, model, reason)
    return {s: out[s] for s in solvers}


def run_z3(text: str, timeout_ms: int = 10000) -> SolverResult:
    """Parse the script with z3 and check it; read the model on sat."""
    return run(("z3",), text, timeout_ms)["z3"]


def run_cvc5(text: str, timeout_ms: int = 10000) -> SolverResult:
    """Parse the script with cvc5's own SMT-LIB parser and run its commands."""
    return run(("cvc5",), text, timeout_ms)["cvc5"]
