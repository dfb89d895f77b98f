"""Wall-clock limits for z3 without a timer thread per check.

z3's own `timeout` parameter starts a timer thread for every check (about 1 ms each,
measured: a 0.05 ms check becomes 1.5 ms). One daemon thread here polls (every 5 ms, and
only while checks are being made) for a check that has run past its deadline, and
interrupts z3's context then. The interrupt is sent, and the check disarmed, under one
lock. An interrupt that lands just after the check returned leaves z3's context
cancelled (model reads then fail), so a check the watchdog fired on is reported as such
(`Limit.fired`: its answer is not used) and the context is reset by a trivial check."""
from __future__ import annotations

import threading
import time
from contextlib import contextmanager

POLL = 0.005
IDLE = 1.0                                   # stop polling after this long without a check

_armed: "Limit | None" = None                # the check in progress
_wake = threading.Event()
_thread: threading.Thread | None = None
_start = threading.Lock()
_fire = threading.Lock()


def _run() -> None:
    import z3
    ctx = z3.main_ctx()
    last = time.perf_counter()
    while True:
        a = _armed
        now = time.perf_counter()
        if a is None:
            if now - last > IDLE:
                _wake.clear()
                if _armed is None:
                    _wake.wait()
                last = time.perf_counter()
                continue
        else:
            last = now
            if now >= a.end:
                with _fire:
                    if _armed is a:
                        a.fired = True
                        ctx.interrupt()
        time.sleep(POLL)


class Limit:
    """One armed check: `fired` tells whether the watchdog interrupted it."""
    __slots__ = ("end", "fired")

    def __init__(self, end: float):
        self.end, self.fired = end, False


def _reset() -> None:
    """Clear a cancellation an interrupt left on the context (a check resets it)."""
    import z3
    z3.Solver().check()


@contextmanager
def limit(end: float | None):
    """Interrupt z3 calls made inside if they run past `end` (perf_counter seconds);
    yields the Limit (None without an end)."""
    global _armed, _thread
    if end is None:
        yield None
        return
    if _thread is None:
        with _start:
            if _thread is None:
                _thread = threading.Thread(target=_run, name="certexplain-z3-watchdog", daemon=True)
                _thread.start()
    armed = Limit(end)
    _armed = armed
    if not _wake.is_set():
        _wake.set()
    try:
        yield armed
    finally:
        with _fire:
            _armed = None
        if armed.fired:
            _reset()
