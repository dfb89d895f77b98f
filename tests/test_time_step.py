"""The controller's tick (docs/time.md, "The controller"): its fast path (one generated
function per candidate: readings, memory, margins and fallback chain) against its general
path (state checks, the generated step, the chain) on hostile runs, and the generated
fallback chains against the chain's definition, written out here."""
from __future__ import annotations

import json
import math
import random

import numpy as np
import pytest

import certexplain

from conftest import CONSTRUCTION, CONSTRUCTION_BASE, ENVELOPES, SPECS
from fuzzkit.envelopes import random_members

DWELL_BASE = {"env.camera_conf": 0.7, "env.obstacle": False, "robot.load": 5.0}


def hostile(rng: random.Random, value, p: float):
    """A reading as a caller may pass it: plain, or (with probability p) bad or numpy."""
    if rng.random() >= p:
        return value
    if isinstance(value, bool):
        return rng.choice([np.bool_(value), None, 0, 1, "yes", not value])
    if isinstance(value, str):
        return rng.choice([np.str_(value), None, "nowhere", 3, value.upper()])
    return rng.choice([np.float32(value), np.float64(value), int(value), math.nan, math.inf,
                       -1e9, None, "0.5", True, np.int64(int(value)), value * 0.5, value + 0.3])


def hostile_run(rng: random.Random, base: dict, n: int, dt: tuple[float, float], behaviours,
                collections=()):
    """Ticks with bad readings, times and requests now and then; each collection's list
    (valid, now and then bad, or left out) when the spec has collections."""
    t, out = 3.0, []
    for _ in range(n):
        p = rng.choice([0.0, 0.0, 0.1, 0.4])
        s = {k: hostile(rng, v, p) for k, v in base.items()}
        s = {k: v for k, v in s.items() if v is not None}
        for coll in collections:
            if rng.random() < 0.6:
                ms = random_members(rng, coll, hostile=p)
                if not (isinstance(ms, str) and ms == "missing"):
                    s[coll.name] = ms
        r = rng.random()
        t += rng.choice([dt[0], dt[1], rng.uniform(*dt)])
        s["t"] = t if r < 0.8 else rng.choice([t - 1.0, t + 10.0, math.nan, np.float64(t), int(t),
                                               None, "now", t - dt[0] * 0.5])
        if s["t"] is None:
            del s["t"]
        if rng.random() < 0.02:
            s[rng.choice(["bogus", "memory"])] = {}
        if rng.random() < 0.02:
            s = {k: {"value": v, "pm": 0.01} if isinstance(v, float) else v for k, v in s.items()}
        req = rng.choice([None, None, None, *behaviours, "fly"])
        out.append((s, req))
    return out


def outcome(ctl, step, s, req):
    try:
        d = step(s, req)
    except Exception as e:                          # the error the caller meets
        return ("error", type(e).__name__, str(e), json.dumps(ctl.memory, default=repr))
    return ("decision", json.dumps(d.to_json(), default=repr, sort_keys=True),
            repr(sorted(d.state.items(), key=lambda kv: kv[0])), d.active, d.binding,
            repr(d.values), repr(d.highs), json.dumps(ctl.memory, default=repr))


@pytest.mark.parametrize("spec,base,seed", [(ENVELOPES / "dwell.toml", DWELL_BASE, 1),
                                            (ENVELOPES / "dwell.toml", DWELL_BASE, 2),
                                            (CONSTRUCTION, CONSTRUCTION_BASE, 3)])
def test_the_fast_path_decides_as_the_general_path(spec, base, seed):
    env = certexplain.load(spec)
    rng = random.Random(seed)
    fast, general = env.controller(), env.controller()
    run = hostile_run(rng, dict(base), 1500, env.temporal.dt, env.behaviours,
                      env.spec.collections.values())
    kinds = {"fast": 0, "general": 0, "fast with members": 0}
    for s, req in run:
        f = fast._fast if req is None else env.fast_tick(req)
        n = len(s) - sum(c in s for c in env.spec.collections)
        if f is not None and s.__class__ is dict and n == fast._n:
            took = f(s, fast._mem) is not None
            kinds["fast" if took else "general"] += 1
            kinds["fast with members"] += took and any(s.get(c) for c in env.spec.collections)
        assert outcome(fast, fast.step, s, req) == outcome(general, general._step, s, req), (s, req)
    assert kinds["fast"] > 300 and kinds["general"] > 300            # both paths were taken
    assert kinds["fast with members"] > 100 or not env.spec.collections


def test_the_fast_path_replays_a_clean_run_exactly():
    """No bad reading: every tick on the fast path, the decisions those of the general path."""
    env = certexplain.load(ENVELOPES / "dwell.toml")
    rng = random.Random(5)
    fast, general = env.controller(), env.controller()
    t, conf = 0.0, 0.7
    for _ in range(2000):
        conf = min(1.0, max(0.0, conf + rng.choice([-0.15, -0.05, 0.0, 0.05, 0.1])))
        s = {"env.camera_conf": conf, "env.obstacle": rng.random() < 0.03,
             "robot.load": rng.choice([5.0, 5.1, 5.4]), "t": t}
        t += rng.uniform(0.05, 0.25)
        assert fast._fast(s, fast._mem) is not None
        assert outcome(fast, fast.step, s, None) == outcome(general, general._step, s, None)


def reference_chain(spec, ids, candidate, m):
    """The chain's definition: the first behaviour along it whose constraints all hold
    (the terminal when none does); active = the violated constraints of the behaviours
    passed over, binding = those of the last one passed over."""
    passed, last = [], []
    for b in spec.chain(candidate):
        viol = [c for c in spec.behaviours[b].requires if not m[ids.index(c)] >= 0]
        if not viol:
            break
        passed += viol
        last = viol
    else:
        b = spec.terminal
    if b == candidate:
        return b, (), ()
    order = lambda cs: tuple(c for c in ids if c in set(cs))
    return b, order(passed), order(last)


WIDE = "\n".join(
    ['[envelope]\nid = "wide"\nversion = "1.0.0"\n[state.env]\nx = { type = "real", range = [0, 1] }']
    + [f'[constraints.c{i:02d}]\nholds = "env.x >= {i / 50}"' for i in range(40)]
    + ['[behaviours]',
       'all = { requires = [' + ", ".join(f'"c{i:02d}"' for i in range(40)) + '], fallback = "half" }',
       'half = { requires = [' + ", ".join(f'"c{i:02d}"' for i in range(0, 40, 2)) + '], fallback = "stop" }',
       'stop = { requires = [], terminal = true }', '[policy]\nnominal = "all"'])


@pytest.mark.parametrize("spec", [ENVELOPES / "dwell.toml", CONSTRUCTION, SPECS / "palletizing.toml", "wide"])
def test_generated_chains_follow_the_definition(spec, tmp_path):
    if spec == "wide":                      # 40 constraints: a long list is picked in a loop
        spec = tmp_path / "wide.toml"
        spec.write_text(WIDE)
    env = certexplain.load(spec)
    rng = random.Random(9)
    ids = env.constraint_ids
    for candidate in env.behaviours:
        choose = env._chain(candidate)
        for _ in range(400):
            m = tuple(rng.choice([1.0, 0.0, -0.0, -1.0, math.nan, -math.inf, 2.5]) for _ in ids)
            assert choose(m) == reference_chain(env.spec, ids, candidate, m), (candidate, m)


@pytest.mark.parametrize("spec,base,seed", [(ENVELOPES / "dwell.toml", DWELL_BASE, 4),
                                            (CONSTRUCTION, CONSTRUCTION_BASE, 5)])
def test_decide_takes_the_fast_tick_from_the_initial_memory_as_the_general_tick_does(spec, base, seed):
    """env.decide on a spec with time is a first tick: the fast tick from the initial memory
    where the readings are plain and valid, the general tick otherwise — the same decision."""
    env = certexplain.load(spec)
    rng = random.Random(seed)
    run = hostile_run(rng, dict(base), 1500, env.temporal.dt, env.behaviours,
                      env.spec.collections.values())
    fast = 0
    for s, req in run:
        if rng.random() < 0.3 and isinstance(s, dict):
            s = {k: v for k, v in s.items() if k != "t"}           # a first tick needs no t
        try:
            want = env.tick(s, None, req).decision
        except Exception as e:                              # the error the caller meets
            with pytest.raises(type(e)):
                env.decide(s, req)
            continue
        d = env.decide(s, req)
        assert json.dumps(d.to_json(), default=repr, sort_keys=True) == \
            json.dumps(want.to_json(), default=repr, sort_keys=True), (s, req)
        assert (d.active, d.binding, repr(d.values), d.highs) == (want.active, want.binding, repr(want.values), want.highs)
        f = env.fast_tick(env.spec.nominal if req is None else req) if req in (None, *env.behaviours) else None
        r = f({**s, "t": s.get("t", 0.0)}, env._initial) if f is not None and isinstance(s, dict) else None
        fast += r is not None and r[1] and float("-inf") not in r[0]
    # dwell's rate is undefined at a first tick (-inf: the general tick says so)
    assert fast > 300 or spec.name == "dwell.toml"
