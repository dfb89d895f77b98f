"""A constraint failed by an unusable reading is explained as that, never given a cause."""
from __future__ import annotations

import json
import subprocess
import sys

from conftest import CONSTRUCTION, CONSTRUCTION_BASE


def ask(tmp_path, state, question):
    p = tmp_path / "s.json"
    p.write_text(json.dumps(state))
    r = subprocess.run([sys.executable, "-m", "certexplain.cli", "ask", str(CONSTRUCTION), "--state",
                        str(p), question, "--json"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def test_missing_visibility_is_not_blamed_on_the_forklift(tmp_path):
    occluded = dict(CONSTRUCTION_BASE, **{"env.occluder": "forklift", "env.occluder_zone": "zone_c",
                                          "env.occluder_near": "column"})
    ok = ask(tmp_path, dict(occluded, **{"env.visibility": 0.35}), "why did you stop?")
    assert "Zone C" in ok["answer"]                        # a real low reading: the cause is given
    bad = dict(occluded)
    del bad["env.visibility"]
    out = ask(tmp_path, bad, "why did you stop?")
    assert out["behaviour"] == "pause"
    assert "unusable" in out["answer"] and "missing" in out["answer"]
    assert "Zone C" not in out["answer"] and "forklift" not in out["answer"]
