"""Outward rounding of the robust evaluators, checked in exact rational arithmetic.

Each margin below is one float64 operation over boxes of readings; its exact extreme over
the box is at the box's corners (the operations are monotone in each argument, or a square,
an absolute value), computed here with Fractions. The runtime's and the numpy batch's bounds
must enclose it, agree bit for bit, and stay within a few spacings of it, on values chosen
where rounding is delicate: powers of two, subnormals, the smallest normals, products that
underflow, and random values of every magnitude."""
from __future__ import annotations

import math
import random
from fractions import Fraction

import numpy as np
import pytest

import certexplain

SPEC = """
[envelope]
id = "rounding"
version = "1.0.0"

[state.v]
a = { type = "real", range = [-1e300, 1e300] }
b = { type = "real", range = [-1e300, 1e300] }
p = { type = "real", range = [0, 1e300] }
q = { type = "real", range = [1e-300, 1e300] }
m = { type = "real", range = [-1e300, 0] }

[constraints.sum]
holds = "v.a + v.b >= 0"
[constraints.diff]
holds = "v.a - v.b >= 0"
[constraints.prod]
holds = "v.a * v.b >= 0"
[constraints.quot]
holds = "v.a / v.q >= 0"
[constraints.root]
holds = "sqrt(v.p) >= 0"
[constraints.psum]
holds = "v.p + v.q >= 0"
[constraints.pprod]
holds = "v.p * v.q >= 0"
[constraints.nprod]
holds = "v.m * v.q >= 0"
[constraints.square]
holds = "v.a * v.a >= 0"
[constraints.size]
holds = "abs(v.a) >= 0"
[constraints.shifted]
holds = "v.a - 1.5 >= v.b * 0.1"

[behaviours]
go   = { requires = ["sum", "diff", "prod", "quot", "root", "psum", "pprod", "nprod", "square", "size",
                     "shifted"], fallback = "stop" }
stop = { requires = [], terminal = true }

[policy]
nominal = "go"
"""

F = Fraction
TINY = 2.0 ** -1022
SPECIAL = [0.0, 5e-324, 3 * 5e-324, TINY, TINY - 5e-324, 2 * TINY, TINY * (1 + 2 ** -52), 1e-160, 3e-170,
           2 ** -540, 1.0, 1 + 2 ** -52, 1 - 2 ** -53, 2.0 ** 60, 0.1, 1 / 3, 1.5, 1e150, 7e149]


def _corners(f, x, y):
    return [f(F(u), F(v)) for u in x for v in y]


EXACT = {        # constraint -> (variables, exact (min, max) over the box from the boxes)
    "sum": (("v.a", "v.b"), lambda a, b: (F(a[0]) + F(b[0]), F(a[1]) + F(b[1]))),
    "diff": (("v.a", "v.b"), lambda a, b: (F(a[0]) - F(b[1]), F(a[1]) - F(b[0]))),
    "prod": (("v.a", "v.b"), lambda a, b: (min(_corners(lambda u, v: u * v, a, b)),
                                           max(_corners(lambda u, v: u * v, a, b)))),
    "quot": (("v.a", "v.q"), lambda a, q: (min(_corners(lambda u, v: u / v, a, q)),
                                           max(_corners(lambda u, v: u / v, a, q)))),
    "psum": (("v.p", "v.q"), lambda p, q: (F(p[0]) + F(q[0]), F(p[1]) + F(q[1]))),
    "pprod": (("v.p", "v.q"), lambda p, q: (F(p[0]) * F(q[0]), F(p[1]) * F(q[1]))),
    "nprod": (("v.m", "v.q"), lambda m, q: (F(m[0]) * F(q[1]), F(m[1]) * F(q[0]))),
    "square": (("v.a",), lambda a: (F(0) if a[0] <= 0 <= a[1] else min(F(a[0]) ** 2, F(a[1]) ** 2),
                                    max(F(a[0]) ** 2, F(a[1]) ** 2))),
    "size": (("v.a",), lambda a: (F(0) if a[0] <= 0 <= a[1] else min(abs(F(a[0])), abs(F(a[1]))),
                                  max(abs(F(a[0])), abs(F(a[1]))))),
    "shifted": (("v.a", "v.b"), lambda a, b: (F(a[0]) - F(3, 2) - max(F(b[0]), F(b[1])) * F(0.1) if b[0] >= 0
                                              else F(a[0]) - F(3, 2) - F(b[1]) * F(0.1),
                                              F(a[1]) - F(3, 2) - F(b[0]) * F(0.1))),
}


@pytest.fixture(scope="module")
def env(tmp_path_factory):
    p = tmp_path_factory.mktemp("rounding") / "rounding.toml"
    p.write_text(SPEC)
    return certexplain.load(p)


def _value(r: random.Random, lo: float, hi: float) -> float:
    if r.random() < 0.5:
        x = r.choice(SPECIAL)
    else:
        x = r.uniform(1, 2) * 2.0 ** r.randint(-1074, 490)
    x = x if lo >= 0 or (hi > 0 and r.random() < 0.5) else -x
    return min(max(x, lo), hi)


def _box(r: random.Random, lo: float, hi: float) -> tuple[float, float]:
    """A box with width: a few float64 spacings, or a relative or absolute width."""
    a = _value(r, lo, hi)
    kind = r.random()
    if kind < 0.4:
        b = a
        for _ in range(r.randint(1, 3)):
            b = math.nextafter(b, math.inf)
    elif kind < 0.7:
        b = a + abs(a) * r.choice([1e-15, 1e-3, 0.5, 3.0])
    else:
        b = a + r.choice([5e-324, 1e-300, 1e-3, 0.25])
    b = min(b, hi)
    if not b > a:
        a = math.nextafter(b, -math.inf)
    return max(a, lo), b


def _states(env, n: int, seed: int) -> list[dict]:
    r = random.Random(seed)
    out = []
    for _ in range(n):
        s = {}
        for name, var in env.spec.variables.items():
            lo, hi = map(float, var.range)
            s[name] = _box(r, lo, hi)
        out.append(s)
    return out


def _within(bound: float, exact: Fraction, slack: int) -> bool:
    """bound is within `slack` float64 spacings (at exact's magnitude) of exact."""
    scale = max(abs(exact), F(2.0 ** -1022))
    return abs(F(bound) - exact) <= slack * F(2.0 ** -52) * scale + slack * F(5e-324)


def test_bounds_enclose_the_exact_extremes_and_stay_close(env):
    states = _states(env, 400, 1)
    robust = env.robust()
    close = 0
    for s in states:
        readings = {k: {"lo": lo, "hi": hi} for k, (lo, hi) in s.items()}
        bounds = robust.bounds(readings)
        for cid, (names, exact) in EXACT.items():
            lo_x, hi_x = exact(*(s[n] for n in names))
            lo, hi = bounds[cid]
            assert F(lo) <= lo_x if math.isfinite(lo) else lo == -math.inf, (cid, s, lo, lo_x)
            assert hi == math.inf or F(hi) >= hi_x, (cid, s, hi, hi_x)
            if abs(lo_x) < 1e290 and abs(hi_x) < 1e290:      # no overflow anywhere in the box
                assert _within(lo, lo_x, 6) and _within(hi, hi_x, 6), (cid, s, lo, lo_x, hi, hi_x)
                close += 1
        lo, hi = bounds["root"]
        p0, p1 = s["v.p"]
        assert lo <= 0 or F(lo) ** 2 <= F(p0), (s, lo)
        assert F(hi) ** 2 >= F(p1) and hi >= 0, (s, hi)
        assert lo >= math.sqrt(p0) * (1 - 2 ** -50) - 1e-300
    assert close > 3000


def test_batch_bounds_are_the_runtime_bounds_bit_for_bit(env):
    states = _states(env, 400, 2)
    cols = {k: {"lo": np.array([s[k][0] for s in states]), "hi": np.array([s[k][1] for s in states])}
            for k in env.spec.variables}
    b = env.decide_batch(cols)
    robust = env.robust()
    agree = 0
    for i, s in enumerate(states):
        bounds = robust.bounds({k: {"lo": lo, "hi": hi} for k, (lo, hi) in s.items()})
        for cid, (lo, hi) in bounds.items():
            if lo > -math.inf:
                assert b.margins[cid][i] == lo and b.margins_hi[cid][i] == hi, (cid, s)
                agree += 1
            else:               # an overflow in the box: no lower bound (the upper one may differ)
                assert b.margins[cid][i] == -math.inf, (cid, s)
    assert agree > 3000


def test_declared_uncertainty_boxes_contain_every_real_the_reading_allows(tmp_path):
    """A number read with a declared uncertainty U is the box [x - U, x + U], the ends
    rounded outward only where float64 rounded inward: exact differences stay exact."""
    p = tmp_path / "u.toml"
    p.write_text(SPEC.replace('a = { type = "real", range = [-1e300, 1e300] }',
                              'a = { type = "real", range = [-1e300, 1e300], uncertainty = 0.1 }'))
    env = certexplain.load(p)
    r = random.Random(3)
    xs = [r.uniform(-5, 5) for _ in range(300)] + [1.25, 0.1, -0.1, 0.05, 0.2, 0.0, 1e-17, 2.0 ** -1030,
                                                   0.5 - 0.1, 1.0 - 0.1, 2.0 - 0.1]
    base = {k: 1.0 for k in env.spec.variables} | {"v.m": -1.0}
    batch = env.decide_batch({k: np.array([x if k == "v.a" else base[k] for x in xs]) for k in base})
    exact_ends = 0
    for i, x in enumerate(xs):
        lo, hi = env.robust().bounds(base | {"v.a": x})["size"]
        want_lo = F(0) if abs(F(x)) <= F(0.1) else abs(F(x)) - F(0.1)
        assert F(lo) <= want_lo and F(hi) >= abs(F(x)) + F(0.1)
        assert batch.margins["size"][i] == lo and batch.margins_hi["size"][i] == hi
        end = abs(x) + 0.1
        if F(end) == abs(F(x)) + F(0.1):           # float64 added exactly: no step
            assert hi == end, x
            exact_ends += 1
    assert exact_ends >= 5
