"""Wall-clock limits for z3 without a timer thread per check.

z3's own `timeout` parameter starts a timer thread for every check (about 1 ms each,
measured: a 0.05 ms check becomes 1.5 ms). One daemon thread here polls (every 5 ms, and
only while checks are being made) for a check that has run past its deadline, and
interrupts z3's context then. The interrupt is sent, and the check disarmed, under one
lock, so it can only reach the check it was meant for (`Z3_interrupt` acts on whatever
call is in progress: a late one would break the next model read)."""
from __future__ import annotations

import threading
import time
from contextlib import contextmanager

POLL = 0.005
IDLE = 1.0                                   # stop polling after this long without a check

_armed: tuple[int, float] | None = None      # (token, end time) of the check in progress
_token = 0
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
            if now >= a[1]:
                with _fire:
                    if _armed is a:
                        ctx.interrupt()
        time.sleep(POLL)


@contextmanager
def limit(end: float | None):
    """Interrupt z3 calls made inside if they run past `end` (perf_counter seconds)."""
    global _armed, _token, _thread
    if end is None:
        yield
        return
    if _thread is None:
        with _start:
            if _thread is None:
                _thread = threading.Thread(target=_run, name="certexplain-z3-watchdog", daemon=True)
                _thread.start()
    _token += 1
    _armed = (_token, end)
    if not _wake.is_set():
        _wake.set()
    try:
        yield
    finally:
        with _fire:
            _armed = None
