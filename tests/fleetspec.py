"""A small envelope with every variable kind, and states with every kind of bad reading."""
from __future__ import annotations

import math
import random

CELL = """\
[envelope]
id = "fleet-test-cell"
version = "1.0.0"

[parameters]
d_min = { value = 1.0, unit = "m", range = [0.5, 2.0] }
v_min = { value = 0.6 }

[state.human]
dist  = { type = "real", unit = "m", range = [0, 50], actionable = true }
count = { type = "int", range = [0, 10] }
zone  = { type = "enum", values = ["bench", "aisle", "dock"] }

[state.env]
ok         = { type = "bool" }
visibility = { type = "real", range = [0, 1] }

[constraints.far]
holds = "human.dist >= P.d_min"
[constraints.few]
holds = "human.count <= 3"
[constraints.bench]
holds = "human.zone == 'bench'"
[constraints.sensor_ok]
holds = "env.ok"
[constraints.visible]
holds = "env.visibility >= P.v_min"

[behaviours]
go     = { requires = ["far", "few", "sensor_ok", "visible"], fallback = "slow" }
slow   = { requires = ["far"], fallback = "stop" }
stop   = { requires = [], terminal = true }
assist = { requires = ["bench", "sensor_ok"], fallback = "slow" }

[policy]
nominal = "go"
"""


def cell(tmp_path, **params):
    """The cell spec written to tmp_path, with parameters changed (e.g. d_min=1.5)."""
    text = CELL
    for k, v in params.items():
        head = f"{k} = {{ value = "
        start = text.index(head) + len(head)
        end = text.index(",", start) if "," in text[start:text.index("}", start)] else text.index(" }", start)
        text = text[:start] + repr(v) + text[end:]
    p = tmp_path / f"cell-{'-'.join(f'{k}{v}' for k, v in params.items()) or 'base'}.toml"
    p.write_text(text)
    return p


GOOD = {"human.dist": lambda r: r.uniform(0, 5), "human.count": lambda r: r.randint(0, 6),
        "human.zone": lambda r: r.choice(["bench", "aisle", "dock"]), "env.ok": lambda r: r.random() < 0.8,
        "env.visibility": lambda r: r.uniform(0.3, 1.0)}
BAD = {"real": ["far", True, None, math.nan, math.inf, -1.0, 1e9, [1.0]],
       "int": [3.5, "3", True, None, 11, -1, math.nan],
       "bool": [1, "true", None, 0.0],
       "enum": ["hall", 2, None, True]}


def states(spec, n: int, seed: int = 0, bad: float = 0.15):
    """n (state, request) pairs; each reading is bad (or missing) with probability `bad`."""
    r = random.Random(seed)
    out = []
    for _ in range(n):
        st = {}
        for name, var in spec.variables.items():
            if r.random() < bad:
                v = r.choice(BAD[var.type.kind])
                if v is not None:
                    st[name] = v
            else:
                st[name] = GOOD[name](r)
                if var.type.kind == "int" and r.random() < 0.2:
                    st[name] = float(st[name])          # 3.0 is a good int reading
        out.append((st, r.choice([None, None, None, "assist", "slow"])))
    return out


def run_cli(capsys, *args) -> tuple[int, str, str]:
    """certexplain's main() in this process: (exit code, stdout, stderr)."""
    from certexplain.cli import main
    capsys.readouterr()
    try:
        rc = main([str(a) for a in args])
    except SystemExit as e:                  # argparse's own usage errors
        rc = e.code
    out, err = capsys.readouterr()
    return rc, out, err
