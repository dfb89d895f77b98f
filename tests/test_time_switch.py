"""Limits on switching over time (docs/time.md): `earlier(C, T)` - C at an earlier tick in
[t - T, t), i.e. `within` without the tick itself - against a reference that re-reads the
whole history, and "at most one switch to go per second" written with it, proved where the
envelope enforces it and refuted by a replayed run where it does not."""
from __future__ import annotations

import math
import random

import pytest

import certexplain
from certexplain import SpecError
from certexplain.temporal.prove import Monitor, obligation_parts
from certexplain.verify.prove import PROVED, REFUTED, prove

from conftest import ENVELOPES

SWITCH = (ENVELOPES / "switch.toml").read_text()
GAP = 1.0
JITTER = 1e-6

WINDOWS = """
[envelope]
id = "windows"
version = "1.0.0"
[state.env]
v = { type = "real", range = [0, 1] }
[time]
dt = [0.1, 0.3]
[constraints.recent]
holds = "earlier(env.v >= 0.5, 0.6)"
[constraints.quiet]
holds = "not earlier(env.v >= 0.5, 0.6)"
[constraints.now_or_recent]
holds = "within(env.v >= 0.5, 0.6)"
[behaviours]
a = { requires = ["recent", "quiet", "now_or_recent"], fallback = "stop" }
stop = { requires = [], terminal = true }
[policy]
nominal = "a"
"""


def load(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return certexplain.load(p)


def usable_times(ts: list, dt: tuple[float, float]) -> list[bool]:
    """Whether each tick's time is usable: a number, and the first, or dt after the last time
    that advanced (within the jitter)."""
    lo, hi = dt[0] * (1 - JITTER), dt[1] * (1 + JITTER)
    out, last = [], None
    for t in ts:
        ok = isinstance(t, float) and math.isfinite(t)
        out.append(ok and (last is None or lo <= t - last <= hi))
        if ok and (last is None or t > last):
            last = t
    return out


def window(ts, okt, held, unknown, j: int, T: float) -> tuple[bool, bool]:
    """(C held at an earlier usable tick at most T ago, whether that can be known): a tick
    where C was unknown, or the first usable tick after an unusable one, hides T s."""
    found = any(okt[i] and held[i] and ts[j] - ts[i] <= T for i in range(j))
    hidden = (j > 0 and not okt[j - 1]) or any(
        okt[i] and (unknown[i] or (i > 0 and not okt[i - 1])) and ts[j] - ts[i] <= T for i in range(j))
    return found, not hidden


def test_earlier_is_within_without_the_tick_itself(tmp_path):
    env = load(tmp_path, WINDOWS)
    rng = random.Random(4)
    ts, v, t = [], [], 1.0
    for _ in range(600):
        t += rng.choice([0.1, 0.3, rng.uniform(0.1, 0.3), rng.uniform(0.1, 0.3)])
        r = rng.random()
        ts.append(t if r < 0.95 else rng.choice([t + 1.0, t - 0.5, math.nan]))
        v.append(rng.choice([0.2, 0.7, 0.7, 0.2, 0.2, math.nan]) if rng.random() < 0.5 else 0.2)
    okt = usable_times(ts, env.temporal.dt)
    held = [x == x and x >= 0.5 for x in v]
    unknown = [x != x for x in v]
    ctl = env.controller()
    seen = set()
    for j, (tj, vj) in enumerate(zip(ts, v)):
        d = ctl.step({"env.v": vj, "t": tj}).holds
        found, known = window(ts, okt, held, unknown, j, 0.6)
        recent = okt[j] and known and found
        quiet = okt[j] and known and not found
        now = okt[j] and not unknown[j] and (held[j] or (known and found))   # within reads C now
        assert (d["recent"], d["quiet"], d["now_or_recent"]) == (recent, quiet, now), j
        seen.add((recent, quiet, now))
    assert {(True, False, True), (False, True, False), (False, True, True), (False, False, False)} <= seen


def run_of(env, ticks):
    ctl = env.controller()
    return [ctl.step(s).behaviour for s in ticks]


def ticks(times, beacon):
    return [{"env.zone": "clear", "env.beacon": b, "human.dist": 5.0, "t": t}
            for t, b in zip(times, beacon)]


def test_the_switch_limit_holds_the_robot_out_of_go(tmp_path):
    """The beacon fails for one tick: the free envelope switches straight back to go, the
    one that limits switching waits until go has not been decided for P.gap seconds."""
    times = [0.5 * i for i in range(12)]
    beacon = [True, True, False] + [True] * 9
    free = load(tmp_path, SWITCH.replace('"resume_spacing", ', ""), "free.toml")
    limited = load(tmp_path, SWITCH, "limited.toml")
    assert run_of(free, ticks(times, beacon)) == ["creep", "go", "creep"] + ["go"] * 9
    # go last decided at t = 0.5, seen as previous_decision at 1.0: go again after 2.0 s
    assert run_of(limited, ticks(times, beacon)) == ["creep", "go"] + ["creep"] * 3 + ["go"] * 7
    # the claim, as the runtime judges it on these runs: broken at the second switch only
    for env, broken in [(free, [3]), (limited, [])]:
        _, parts = obligation_parts(env)
        claim = next(c for oid, _, _, _, c in parts if oid == "one-switch-to-go-per-gap")
        rep = Monitor(env, env.temporal, [claim]).replay(
            [{"state": s, "request": None} for s in ticks(times, beacon)])
        assert [i for i, r in enumerate(rep) if r["verdicts"][0] is False] == broken
        run = [{"t": s["t"], "decision": r["behaviour"]} for s, r in zip(ticks(times, beacon), rep)]
        assert [i for i in range(len(run)) if switch_claim_fails(run[:i + 1], env.temporal.dt)] == broken


def switch_claim_fails(run: list[dict], dt) -> bool:
    """The claim at the run's last tick, from the whole history: a switch to go there, and a
    switch to go at an earlier usable tick at most GAP s before, or a usable time that hides
    one (the first usable tick after an unusable one)."""
    ts = [tk["t"] for tk in run]
    okt = usable_times(ts, dt)
    dec = [tk["decision"] for tk in run]
    prev = ["stop"] + dec[:-1]
    switch = [d == "go" and p != "go" for d, p in zip(dec, prev)]
    j = len(run) - 1
    found, known = window(ts, okt, switch, [False] * len(run), j, GAP)
    return okt[j] and switch[j] and (found or not known)


def without_rate(text: str) -> str:
    """The envelope without its rate constraint (a division: nonlinear, and slower for cvc5
    at the ticks this proof needs, on a busy machine)."""
    return text.replace('"approach", ', "")


def test_prove_proves_the_switch_limit_where_the_envelope_enforces_it(tmp_path):
    env = load(tmp_path, without_rate(SWITCH))
    out = {o.obligation.id: o for o in prove(env).outcomes}["one-switch-to-go-per-gap"]
    assert out.status == PROVED, (out.status, out.note, {k: r.reason for k, r in out.results.items()})
    assert out.obligation.depth > 1          # the window spans several ticks


@pytest.mark.parametrize("rate", [False, True])
def test_prove_refutes_the_switch_limit_with_a_run_where_it_is_not_enforced(tmp_path, rate):
    text = SWITCH.replace('"resume_spacing", ', "")
    env = load(tmp_path, text if rate else without_rate(text))
    out = {o.obligation.id: o for o in prove(env).outcomes}["one-switch-to-go-per-gap"]
    assert out.status == REFUTED and out.confirmed
    run = out.counterexample["run"]
    ctl = env.controller()
    got = [ctl.step({**{k: v for k, v in tk["state"].items() if v is not None}, "t": tk["t"]},
                    tk["request"]).behaviour for tk in run]
    assert got == [tk["decision"] for tk in run]
    assert switch_claim_fails(run, env.temporal.dt)


def test_earlier_needs_a_duration_of_parameters(tmp_path):
    bad = WINDOWS.replace('earlier(env.v >= 0.5, 0.6)"\n[constraints.quiet]', 'earlier(env.v >= 0.5, env.v)"\n[constraints.quiet]')
    with pytest.raises(SpecError) as e:
        load(tmp_path, bad)
    assert "s.toml" in str(e.value) and "duration of earlier" in str(e.value)


def test_why_says_when_the_condition_last_held_before_this_tick(tmp_path):
    env = load(tmp_path, WINDOWS.replace('requires = ["recent", "quiet", "now_or_recent"]',
                                         'requires = ["quiet"]'))
    ctl = env.controller()
    for t, v in [(0.0, 0.2), (0.2, 0.7), (0.4, 0.2)]:
        d = ctl.step({"env.v": v, "t": t})
    assert d.behaviour == "stop"
    a = ctl.why()
    fact = a.temporal["quiet"][0]
    assert fact["operator"] == "earlier" and fact["last_held"] == 0.2 and fact["window"] == 0.6
    assert "last held before this tick at t = 0.2 s" in a.text, a.text
    # quiet again once more than 0.6 s have passed since t = 0.2, as float64 subtracts
    r = ctl.resume_at()
    assert r == pytest.approx(0.8, abs=1e-9)
    ctl.step({"env.v": 0.2, "t": 0.6})
    assert ctl.peek({"env.v": 0.2, "t": r}).behaviour == "a"
    assert ctl.peek({"env.v": 0.2, "t": math.nextafter(r, 0.0)}).behaviour == "stop"
