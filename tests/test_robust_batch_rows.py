"""The robust numpy batch decides each row on its own: a row whose box has an infinite or NaN
end (a bad reading, fail-safe) never changes another row's decision, and every row equals
robust `decide` of that row. Checked on the envelopes that declare uncertainties."""
from __future__ import annotations

import math
import random

import numpy as np
import pytest

import certexplain
from conftest import ENVELOPES, SPECS

SPECIAL = [-math.inf, math.inf, math.nan, 1e308, -1e308, 5e-324, 0.0]
NOISY = [SPECS / "construction.toml", SPECS / "construction_noisy.toml", SPECS / "ssm_iso15066.toml",
         SPECS / "ssm_multi_human.toml", ENVELOPES / "crew_noisy.toml", ENVELOPES / "boxed_windows.toml"]


def _row(rng: random.Random, spec) -> dict:
    s = {}
    for v, x in spec.variables.items():
        k = x.type.kind
        if k == "bool":
            s[v] = rng.random() < 0.5
        elif k == "enum":
            s[v] = rng.choice(x.type.values)
        elif k == "int":
            s[v] = rng.randint(int(x.range[0]), int(x.range[1]))
        else:
            s[v] = rng.uniform(*x.range)
    return s


def _columns(spec, rows: list[dict]) -> dict:
    cols = {}
    for v, x in spec.variables.items():
        vals = [r[v] for r in rows]
        if isinstance(vals[0], dict):
            cols[v] = {"lo": np.array([r["lo"] for r in vals]), "hi": np.array([r["hi"] for r in vals])}
        else:
            cols[v] = np.array(vals, dtype=object if x.type.kind == "enum" else None)
    return cols


@pytest.mark.parametrize("path", NOISY, ids=lambda p: p.stem)
def test_a_bad_box_in_one_row_leaves_the_others_alone(path):
    env = certexplain.load(path)
    spec = env.spec
    rng = random.Random(path.stem)
    reals = [v for v, x in spec.variables.items() if x.type.kind == "real"]
    for _ in range(25):
        rows = [_row(rng, spec) for _ in range(5)]
        boxed = [v for v in reals if rng.random() < 0.5]        # a column is boxes or numbers
        for r in rows:
            for v in boxed:
                if True:
                    lo = r[v]
                    hi = lo + rng.choice([0.0, 0.01, 0.3])
                    if rng.random() < 0.3:
                        if rng.random() < 0.5:
                            hi = rng.choice(SPECIAL)
                        else:
                            lo = rng.choice(SPECIAL)
                    r[v] = {"lo": lo, "hi": hi}
        together = env.decide_batch(_columns(spec, rows))
        for i, r in enumerate(rows):
            alone = env.decide_batch(_columns(spec, [r]))
            assert together.behaviour[i] == alone.behaviour[0] == env.decide(r).behaviour, (i, r)
            for c in env.constraint_ids:
                a, b = together.margins[c][i], alone.margins[c][0]
                assert a == b or (math.isnan(a) and math.isnan(b)), (c, i, r)
