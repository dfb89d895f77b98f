"""Shared fixtures: the shipped envelopes and the tests' own small cobot cell."""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SPECS = ROOT / "specs"
ENVELOPES = Path(__file__).resolve().parent / "envelopes"
SHIPPED_CONSTRUCTION = SPECS / "construction.toml"
CONSTRUCTION = ENVELOPES / "construction.toml"   # the shipped spec with every reading exact
COBOT = ENVELOPES / "palletiser.toml"          # a palletising cell: see the file's header

sys.path.insert(0, str(Path(__file__).resolve().parent))

HEAVY = frozenset({"ssm_multi_human.toml"})    # shipped specs whose every check takes tens of seconds


def slow_heavy(paths):
    """Test parameters over spec files, the heavy ones in the slow tier (`-m slow`)."""
    return [pytest.param(p, marks=pytest.mark.slow) if p.name in HEAVY else p for p in paths]


@pytest.fixture(scope="session")
def construction():
    import certexplain
    return certexplain.load(CONSTRUCTION)


@pytest.fixture(scope="session")
def cobot():
    import certexplain
    return certexplain.load(COBOT)


CONSTRUCTION_BASE = {
    "human.x": 4.0, "human.y": 0.0, "human.side": "front", "human.guiding": False,
    "robot.x": 0.0, "robot.y": 0.0, "robot.speed": 0.8, "robot.load": 350.0,
    "env.visibility": 0.9, "env.occluder": "none", "env.occluder_zone": "none",
    "env.occluder_near": "none",
}
COBOT_BASE = {"human.gap": 3.0, "human.area": "station", "robot.load": 8.0, "robot.layer": 2,
              "env.tracking": 0.9}
