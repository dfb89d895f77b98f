"""The command line's memory budget: every `certexplain` command runs with its address space
capped (2 GiB by default; `CERTEXPLAIN_MEMORY_MB` sets another, `0` none), so a question that
would need more (a spec within the loader's limits whose nested quantifiers unroll into
millions of terms) ends in a clean error, exit 2, instead of swapping the machine or being
killed. Solver worker processes inherit the cap, and keep their own smaller budget.

The library never caps itself: a program that imports certexplain owns its process."""
from __future__ import annotations

import os

from .errors import CertexplainError, UsageError

DEFAULT_MB = 2048
ENV = "CERTEXPLAIN_MEMORY_MB"


def budget_mb() -> int | None:
    """The budget in MiB (None: no cap), from the environment or the default."""
    text = os.environ.get(ENV)
    if text is None or not text.strip():
        return DEFAULT_MB
    try:
        mb = int(text.strip())
    except ValueError:
        raise UsageError(f"{ENV}={text!r}: expected a whole number of MiB (0: no cap)") from None
    if mb < 0 or mb > 2**40:
        raise UsageError(f"{ENV}={text!r}: expected 0 (no cap) or a number of MiB up to 2**40")
    if mb and mb < 256:
        raise UsageError(f"{ENV}={text!r}: below 256 MiB the interpreter and its solvers cannot start")
    return mb or None


def apply() -> int | None:
    """Lower the process's address-space limit to the budget (never raise it); the cap in
    MiB, or None where there is none or the platform has no such limit."""
    mb = budget_mb()
    if mb is None:
        return None
    try:
        import resource
    except ImportError:                      # not POSIX: no address-space limit to set
        return None
    want = mb * 2**20
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    if hard != resource.RLIM_INFINITY:
        want = min(want, hard)
    if soft == resource.RLIM_INFINITY or soft > want:
        try:
            resource.setrlimit(resource.RLIMIT_AS, (want, hard))
        except (ValueError, OSError):
            return None
    return mb


class OutOfMemory(CertexplainError):
    """The command needed more memory than its budget."""


def out_of_memory(command: str | None = None) -> OutOfMemory:
    mb = budget_mb()
    return OutOfMemory(f"out of memory within the budget of {mb} MiB: the question is too large "
                       f"as asked (fewer members, or a larger budget: {ENV}=N MiB, 0 for none); "
                       "nothing is claimed")


__all__ = ["apply", "budget_mb", "out_of_memory", "OutOfMemory", "DEFAULT_MB", "ENV"]
