"""Writing the files users name: never clobber what is not ours, replace atomically, one
writer at a time.

`Replacement` writes a new version of a file to a temporary file in the same folder and
renames it over the target on `commit` (readers see the old file or the new one, never a
half-written one; a failed run leaves the old file as it was). `WriterLock` is an exclusive
`fcntl.flock` on `<file>.lock` beside the file, taken without waiting: a second writer
fails at once with an error naming the holder's process id."""
from __future__ import annotations

import fcntl
import glob
import os
import secrets
import stat
from pathlib import Path
from typing import Callable

from .errors import CertexplainError


class OutputError(CertexplainError):
    """A file that cannot or must not be written (missing folder, not ours, locked)."""


def _strerror(e: OSError) -> str:
    return e.strerror or str(e)


def target_of(path: str | Path) -> Path:
    """The file a write to `path` lands in (symbolic links followed, so that a link to a
    file stays a link to the new version)."""
    return Path(os.path.realpath(path))


def check_target(path: str | Path, *, what: str, force: bool = False,
                 ours: Callable[[Path], bool] | None = None) -> Path:
    """The resolved target of a write, or OutputError: its folder must exist; an existing
    target must be a regular file (a directory, device, FIFO or socket is never replaced),
    and, unless `force`, empty or `ours(target)`."""
    target = target_of(path)
    folder = target.parent
    if not folder.is_dir():
        raise OutputError(f"{path}: cannot write the {what}: folder {folder} does not exist")
    try:
        st = os.stat(target)
    except FileNotFoundError:
        return target
    except OSError as e:
        raise OutputError(f"{path}: cannot write the {what}: {_strerror(e)}") from None
    if stat.S_ISDIR(st.st_mode):
        raise OutputError(f"{path}: is a directory; name a file for the {what}")
    if not stat.S_ISREG(st.st_mode):
        raise OutputError(f"{path}: is not a regular file (a device, FIFO or socket); "
                          f"refusing to replace it with the {what}")
    if st.st_size and not force and ours is not None and not ours(target):
        raise OutputError(f"{path}: exists and is not a certexplain {what}; refusing to "
                          f"overwrite it (--force replaces it)")
    return target


class WriterLock:
    """An exclusive lock on `<target>.lock`, taken without waiting; released (and the lock
    file removed) by `release`. A lock file left by a killed writer is not held, so it
    does not block: the kernel drops a dead process's flock."""

    def __init__(self, target: Path, what: str):
        self.path = target.with_name(target.name + ".lock")
        self.what = what
        self._fd: int | None = None
        while self._fd is None:
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as e:
                raise OutputError(f"{target}: cannot write the {what}: cannot create its lock "
                                  f"file {self.path.name}: {_strerror(e)}") from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = _read_pid(fd)
                os.close(fd)
                by = f"process {holder}" if holder else "another process"
                raise OutputError(f"{target}: the {what} is being written by {by} (lock "
                                  f"{self.path.name}); wait for it to finish or write elsewhere") from None
            if not _same_file(fd, self.path):   # the holder removed it as we opened it: retry
                os.close(fd)
                continue
            os.ftruncate(fd, 0)
            os.write(fd, f"{os.getpid()}\n".encode())
            self._fd = fd

    def release(self) -> None:
        if self._fd is None:
            return
        try:
            os.unlink(self.path)
        except OSError:
            pass
        os.close(self._fd)
        self._fd = None


def _read_pid(fd: int) -> str:
    try:
        text = os.pread(fd, 32, 0).decode("ascii", "replace").strip()
    except OSError:
        return ""
    return text if text.isdigit() else ""


def _same_file(fd: int, path: Path) -> bool:
    try:
        a, b = os.fstat(fd), os.stat(path)
    except OSError:
        return False
    return (a.st_dev, a.st_ino) == (b.st_dev, b.st_ino)


class Replacement:
    """A new version of `target` (checked with `check_target`), written to a temporary file
    beside it; `commit` renames it over the target (after fsync), `discard` removes it.
    (A writer that reopens `tmp` by name, such as matplotlib's savefig, may; `suffix` keeps
    the format its name says.)"""

    def __init__(self, target: Path, *, what: str, binary: bool = False, suffix: str = ""):
        self.target, self.what = target, what
        self.tmp = target.with_name(f".{target.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp{suffix}")
        try:
            fd = os.open(self.tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        except OSError as e:
            raise OutputError(f"{target}: cannot write the {what}: {_strerror(e)}") from None
        try:
            mode = stat.S_IMODE(os.stat(target).st_mode)
            os.fchmod(fd, mode)                  # the new version keeps the old one's mode
        except OSError:
            pass
        self.file = os.fdopen(fd, "wb" if binary else "w", **({} if binary else {"encoding": "utf-8"}))

    def commit(self) -> Path:
        try:
            self.file.flush()
            os.fsync(self.file.fileno())
            self.file.close()
            os.replace(self.tmp, self.target)
        except OSError as e:
            self.discard()
            raise OutputError(f"{self.target}: cannot write the {self.what}: {_strerror(e)}") from None
        return self.target

    @staticmethod
    def sweep(target: Path) -> int:
        """Remove the temporary files of writers of `target` that died before commit (call
        it holding the target's WriterLock: no live writer has one then). Returns how many."""
        n = 0
        for p in glob.glob(os.path.join(glob.escape(str(target.parent)),
                                        f".{glob.escape(target.name)}.*.tmp*")):
            try:
                os.unlink(p)
                n += 1
            except OSError:
                pass
        return n

    def discard(self) -> None:
        try:
            self.file.close()
        except OSError:
            pass
        try:
            os.unlink(self.tmp)
        except FileNotFoundError:
            pass


def write_atomic(path: str | Path, text: str, *, what: str) -> Path:
    """Write a whole text file atomically: a temporary file beside it, fsynced and renamed
    over it. On any failure (a full disk, a signal) the old file stays as it was, or stays
    absent, and no empty or partial file is left; OutputError names the file."""
    target = target_of(path)
    new = Replacement(target, what=what)
    try:
        new.file.write(text)
    except OSError as e:
        new.discard()
        raise OutputError(f"{path}: cannot write the {what}: {_strerror(e)}") from None
    except BaseException:
        new.discard()
        raise
    return new.commit()
