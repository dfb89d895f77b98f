"""Compiling the generated C into a shared library, cached (docs/native.md, From Python).

The cache key is the spec digest, the generator version, the compiler (its path and
version line) and the text of the generated code; a build is written under a temporary
name in the cache folder and moved into place with os.replace, so concurrent builds of
one envelope never see a half-written library."""
from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
from functools import lru_cache
from pathlib import Path

from ..errors import CertexplainError

STRICT = ["-std=c99", "-pedantic", "-Wall", "-Wextra", "-Wconversion", "-Wdouble-promotion",
          "-Werror", "-O2", "-ffp-contract=off"]


class NoCompiler(CertexplainError):
    """No C compiler to build the native controller with."""


@lru_cache(maxsize=1)
def compiler() -> tuple[list[str], str]:
    """(the command that compiles C, its identity for the cache key): $CC, the system's
    `cc`, or `zig cc` from the ziglang package."""
    cand: list[list[str]] = []
    if os.environ.get("CC"):
        cand.append(os.environ["CC"].split())
    for name in ("cc", "gcc", "clang"):
        path = shutil.which(name)
        if path:
            cand.append([path])
    try:
        import ziglang  # noqa: F401  (the package ships the zig binary)
        cand.append([sys.executable, "-m", "ziglang", "cc"])
    except ImportError:
        pass
    for cmd in cand:
        try:
            r = subprocess.run(cmd + ["--version"], capture_output=True, text=True, timeout=60)
        except (OSError, subprocess.SubprocessError):
            continue
        if r.returncode == 0:
            first = (r.stdout or r.stderr).strip().splitlines()[:1]
            return cmd, " ".join(cmd) + " | " + (first[0] if first else "")
    raise NoCompiler("no C compiler found for the native controller: install one (e.g. `apt-get "
                     "install gcc`), set $CC, or `pip install 'certexplain[native]'` for zig cc")


def cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "certexplain" / "native"


def build(name: str, header: str, source: str, digest: str, version: str,
          extra: dict[str, str] | None = None) -> Path:
    """The path of the shared library of this code (and the `extra` sources, file name ->
    text, compiled beside it), compiled once per key."""
    cmd, ident = compiler()
    extra = extra or {}
    key = hashlib.sha256("\0".join([digest, version, ident, header, source, *extra, *extra.values()])
                         .encode()).hexdigest()[:32]
    folder = cache_dir() / key
    lib = folder / f"lib{name}.so"
    if lib.exists():
        return lib
    folder.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=folder) as tmp:
        t = Path(tmp)
        (t / f"{name}.h").write_text(header)
        (t / f"{name}.c").write_text(source)
        for fname, text in extra.items():
            (t / fname).write_text(text)
        out = t / f"lib{name}.so"
        files = [str(t / f"{name}.c")] + [str(t / f) for f in extra]
        r = subprocess.run(cmd + STRICT + ["-fPIC", "-shared", "-o", str(out), *files, "-lm"],
                           capture_output=True, text=True, cwd=tmp)
        if r.returncode != 0:
            raise CertexplainError(f"compiling the native controller of {name} failed "
                                   f"({' '.join(cmd)}):\n{r.stderr.strip()[:4000]}")
        for ext in (".h", ".c"):
            os.replace(t / f"{name}{ext}", folder / f"{name}{ext}")
        os.replace(out, lib)
    return lib




def build_extension(name: str, module: str, header: str, source: str, ext_source: str, digest: str,
                    version: str) -> Path | None:
    """The path of the CPython extension `module` (the controller, compiled with the strict
    flags, and the binding's state reader), or None where Python's headers are missing."""
    import sysconfig
    include = sysconfig.get_paths().get("include")
    suffix = sysconfig.get_config_var("EXT_SUFFIX") or ".so"
    if not include or not (Path(include) / "Python.h").exists():
        return None
    cmd, ident = compiler()
    key = hashlib.sha256("\0".join([digest, version, ident, header, source, ext_source, include, suffix])
                         .encode()).hexdigest()[:32]
    folder = cache_dir() / key
    lib = folder / f"{module}{suffix}"
    if lib.exists():
        return lib
    folder.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=folder) as tmp:
        t = Path(tmp)
        (t / f"{name}.h").write_text(header)
        (t / f"{name}.c").write_text(source)
        (t / f"{module}.c").write_text(ext_source)
        steps = [cmd + STRICT + ["-fPIC", "-c", str(t / f"{name}.c"), "-o", str(t / "a.o")],
                 cmd + ["-O2", "-ffp-contract=off", "-fPIC", "-I", include, "-c", str(t / f"{module}.c"),
                        "-o", str(t / "b.o")],
                 cmd + ["-shared", "-o", str(t / lib.name), str(t / "a.o"), str(t / "b.o"), "-lm"]]
        for step in steps:
            r = subprocess.run(step, capture_output=True, text=True, cwd=tmp)
            if r.returncode != 0:
                return None                       # the ctypes binding still works
        os.replace(t / lib.name, lib)
    return lib


__all__ = ["build", "build_extension", "compiler", "cache_dir", "STRICT", "NoCompiler"]
