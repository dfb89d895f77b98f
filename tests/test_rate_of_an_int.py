"""rate() of an int reading: the temporal pass reads it as a real (to_real), which the units
walker once had no handler for (decide ended in a traceback)."""
from __future__ import annotations

import json
import subprocess
import sys

import certexplain
from conftest import ENVELOPES

SPEC = ENVELOPES / "rate_int.toml"


def test_decide_and_a_run_read_the_rate_of_an_int(tmp_path):
    f = tmp_path / "s.json"
    f.write_text(json.dumps({"k.n": 3}))
    p = subprocess.run([sys.executable, "-m", "certexplain", "decide", str(SPEC), "--state", str(f), "--json"],
                       capture_output=True, text=True)
    assert p.returncode == 0 and "Traceback" not in p.stderr, p.stderr
    assert json.loads(p.stdout)["behaviour"] == "stop"        # a first tick: no rate yet (fail-safe)
    ctl = certexplain.load(SPEC).controller()
    got = [ctl.step({"k.n": n, "t": 0.1 * k}) for k, n in enumerate([3, 5, 50])]
    assert [d.behaviour for d in got] == ["stop", "b0", "stop"]     # 20 /s, then 450 /s
    assert got[1].margins["c0"] == 100 - abs(5 - 3) / 0.1
