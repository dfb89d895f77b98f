"""The envelope's controller as C99 (docs/native.md): the generator (generate.py, one C
template per IR operator in templates.py), the build and its cache (build.py) and the
binding that runs it from Python (binding.py, batch.py)."""
from __future__ import annotations

from pathlib import Path

from .build import NoCompiler
from .codegen import Unsupported
from .generate import VERSION, source


def native(env):
    """The envelope's controller compiled to C (a NativeEnvelope)."""
    from .binding import NativeEnvelope
    return NativeEnvelope(env)


def export(env, out: str | Path) -> list[Path]:
    """Write `<name>.h` and `<name>.c` into folder `out`; the paths written."""
    header, src, lay = source(env)
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    paths = [folder / f"{lay.name}.h", folder / f"{lay.name}.c"]
    paths[0].write_text(header)
    paths[1].write_text(src)
    return paths


__all__ = ["native", "export", "source", "VERSION", "NoCompiler", "Unsupported"]
