"""Shared fixtures: paths of the shipped and public envelopes."""
from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SPECS = ROOT / "specs"
CONSTRUCTION = SPECS / "construction.toml"
ACCEPTANCE = ROOT.parent / "shared" / "acceptance" / "cobot-cell.toml"
if not ACCEPTANCE.exists():                      # CI lays shared/ beside the clone
    ACCEPTANCE = Path(os.environ.get("CERTEXPLAIN_SHARED", ROOT / "shared")) / "acceptance" / "cobot-cell.toml"

sys.path.insert(0, str(Path(__file__).resolve().parent))


@pytest.fixture(scope="session")
def construction():
    import certexplain
    return certexplain.load(CONSTRUCTION)


@pytest.fixture(scope="session")
def cobot():
    import certexplain
    if not ACCEPTANCE.exists():
        pytest.skip("the public acceptance envelope (shared/acceptance) is not beside this checkout")
    return certexplain.load(ACCEPTANCE)


CONSTRUCTION_BASE = {
    "human.x": 4.0, "human.y": 0.0, "human.side": "front", "human.guiding": False,
    "robot.x": 0.0, "robot.y": 0.0, "robot.speed": 0.8, "robot.load": 350.0,
    "env.visibility": 0.9, "env.occluder": "none", "env.occluder_zone": "none",
    "env.occluder_near": "none",
}
COBOT_BASE = {"human.dist": 2.0, "human.zone": "bench", "robot.payload": 5.0, "env.camera_conf": 0.9}
