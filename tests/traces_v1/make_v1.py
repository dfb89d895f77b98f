"""Writes the format-1 fixtures with the code of before format 2 (run under main's src)."""
import sys
import certexplain
from certexplain.trace import TraceWriter
env = certexplain.load("specs/construction.toml")
base = {"robot.speed": 0.4, "robot.x": 10.0, "robot.y": 0.0, "env.visibility": 0.9,
        "env.occluder": "none", "env.occluder_zone": "none", "env.occluder_near": "none",
        "human.x": 14.0, "human.y": -2.0, "human.side": "right", "human.guiding": False,
        "robot.load": 450.0}
for out in sys.argv[1:]:
    ctl = env.controller()
    with TraceWriter(out, env) as w:
        for i in range(16):
            s = dict(base, **{"robot.x": 10.0 + 0.04 * i, "t": round(0.1 * i, 9)})
            if 4 <= i < 7:
                del s["human.x"]                     # missing: proximity's margin -inf
            if 8 <= i < 10:
                s["env.visibility"] = 0.5            # slow, then settling
            if i >= 12 and out.endswith(".jsonl"):  # format 1 Parquet kept no member lists
                s["crew"] = [{"id": "dan", "x": 30.0, "y": 0.0}]
            w.append(ctl.step(s), s["t"])
