"""Fuzz: trace mutants (lines deleted, duplicated, swapped, torn, not records, forged
decisions, second headers, concatenated traces). Reading one gives a TraceError naming the
file, or records; a served record's decision is always the one its state gives."""
from __future__ import annotations

import random

import pytest

from certexplain.trace import header

from conftest import CONSTRUCTION, CONSTRUCTION_BASE as BASE
from fuzzkit.traces import exercise, mutate, text_of, write_trace
from hostile import cli


@pytest.fixture(scope="module")
def lines(construction, tmp_path_factory):
    rng = random.Random(8)
    states = [dict(BASE, **{"env.visibility": rng.uniform(0.2, 1.0), "human.x": rng.uniform(0.5, 5)})
              for _ in range(30)]
    p = write_trace(construction, tmp_path_factory.mktemp("t") / "t.jsonl", states)
    return p.read_text().splitlines()


def test_trace_mutants(construction, lines, tmp_path):
    rng = random.Random(15)
    seen = {"ok": 0, "clean error": 0}
    for i in range(300):
        m = lines
        for _ in range(rng.randint(1, 3)):
            m = mutate(m if m[-1] is not None else m[:-1], rng, lambda: header(construction))
        p = tmp_path / f"m{i}.jsonl"
        p.write_bytes(text_of(m))
        outcome, detail = exercise(p, construction, rng)
        assert outcome in seen, (outcome, detail, p.read_text(errors="replace")[:3000])
        seen[outcome] += 1
    assert seen["ok"] > 30 and seen["clean error"] > 30, seen


def test_mutants_through_ask(construction, lines, tmp_path):
    rng = random.Random(16)
    for i in range(8):
        m = mutate(lines, rng, lambda: header(construction))
        p = tmp_path / f"m{i}.jsonl"
        p.write_bytes(text_of(m))
        r = cli("ask", CONSTRUCTION, "--trace", p, "--at", "7", "why?", "--json")
        assert r.rc in (0, 2) and not r.traceback, r.err
        if r.rc == 0:
            rec = r.json()
            assert rec["behaviour"] in construction.spec.behaviours
