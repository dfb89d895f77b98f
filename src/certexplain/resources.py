"""The envelopes and scenarios shipped with the package (`certexplain/data/`).

In a checkout `data/specs` and `data/scenarios` are links to the top-level `specs/` and
`scenarios/`; an installed wheel carries copies. Either way they are read through
importlib.resources, so `certexplain demo` works from any folder after a plain install."""
from __future__ import annotations

from importlib import resources
from pathlib import Path

from .errors import CertexplainError


def _shipped(kind: str, name: str) -> Path:
    item = resources.files("certexplain").joinpath("data", kind, name)
    if not item.is_file():
        raise CertexplainError(f"the package ships no {kind[:-1]} {name!r} (installation broken?)")
    return Path(str(item))          # an installed package is a directory tree, never a zip


def spec_path(name: str) -> Path:
    """A shipped envelope spec, e.g. spec_path("construction.toml")."""
    return _shipped("specs", name)


def scenario_path(name: str) -> Path:
    """A shipped scenario, e.g. scenario_path("forklift_occlusion.toml")."""
    return _shipped("scenarios", name)
