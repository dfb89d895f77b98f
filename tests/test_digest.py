"""Two digests: the safety content (what traces and certificates name) and the dialogue
vocabulary. Editing the words never makes a trace or certificate stale; editing anything
the controller, the engines or the proofs read always changes the safety digest."""
from __future__ import annotations

import copy
import shutil
import tomllib

import pytest

import certexplain
from certexplain.digest import digests, split
from certexplain.loader import _Loader, load_text
from certexplain.trace import TraceWriter, open_trace
from certexplain.verify import certificate
from conftest import CONSTRUCTION, CONSTRUCTION_BASE, ROOT, SHIPPED_CONSTRUCTION

TEXT = CONSTRUCTION.read_text()
BASE = tomllib.loads(TEXT)


def spec_of(data):
    return _Loader("", "m.toml", False).load(data)


def edited(path, value):
    d = copy.deepcopy(BASE)
    t = d
    for k in path[:-1]:
        t = t[k]
    t[path[-1]] = value
    return d


VOCABULARY = {
    "a lexicon phrase": (["lexicon", "behaviours", "stop"], ["halt", "freeze"]),
    "a parameter's doc": (["parameters", "d_min", "doc"], "the zone, in metres"),
    "a variable's doc": (["state", "human", "x", "doc"], "east, from the site origin"),
    "a says template": (["constraints", "proximity", "says"], "please keep {P.d_min} m away"),
    "about": (["constraints", "proximity", "about"], []),
    "the description": (["envelope", "description"], "a new description"),
    "a behaviour's doc": (["behaviours", "stop", "doc"], "the end of every chain"),
    "a property's doc": (["properties", 0, "doc"], "the paper's rule"),
}
SAFETY = {
    "a parameter value": (["parameters", "d_min", "value"], 1.6),
    "a parameter unit": (["parameters", "d_min", "unit"], "cm"),
    "a parameter range": (["parameters", "d_min", "range"], [1.0, 2.0]),
    "a variable range": (["state", "human", "x", "range"], [-20, 20]),
    "a variable unit": (["state", "human", "x", "unit"], "mm"),
    "actionable": (["state", "human", "x", "actionable"], False),
    "a cost": (["state", "human", "x", "cost"], 2.0),
    "enum values": (["state", "human", "side", "values"], ["left", "right", "front", "back", "up"]),
    "a definition": (["define", "separation"], "abs(human.x - robot.x) + abs(human.y - robot.y)"),
    "a condition": (["constraints", "proximity", "holds"], "separation > P.d_min"),
    "requirements": (["behaviours", "continue", "requires"], ["proximity"]),
    "a fallback": (["behaviours", "continue", "fallback"], "pause"),
    "the nominal behaviour": (["policy", "nominal"], "slow"),
    "a claim": (["properties", 0, "claim"], "implies(separation < P.d_min, decision != 'continue')"),
    "a property id": (["properties", 0, "id"], "renamed"),
    "the version": (["envelope", "version"], "1.0.1"),
}


@pytest.mark.parametrize("name", VOCABULARY)
def test_words_change_only_the_vocabulary_digest(name):
    a, b = spec_of(BASE), spec_of(edited(*VOCABULARY[name]))
    assert a.digest == b.digest and a.vocabulary_digest != b.vocabulary_digest


@pytest.mark.parametrize("name", SAFETY)
def test_safety_content_changes_the_safety_digest(name):
    a, b = spec_of(BASE), spec_of(edited(*SAFETY[name]))
    assert a.digest != b.digest and a.vocabulary_digest == b.vocabulary_digest


def leaves(x, path=()):
    if isinstance(x, dict):
        for k, v in x.items():
            yield from leaves(v, path + (k,))
    elif isinstance(x, list) and x and all(isinstance(i, dict) for i in x):
        for i, v in enumerate(x):
            yield from leaves(v, path + (i,))
    else:
        yield path, x


def test_the_two_contents_partition_the_spec():
    for path in sorted((ROOT / "specs").glob("*.toml")):
        data = tomllib.loads(path.read_text())
        safe, rest = split(data)
        a, b = dict(leaves(safe)), dict(leaves(rest))
        assert not set(a) & {k for k, v in b.items() if v != {}}
        everything = dict(leaves(data))
        assert {k: v for k, v in {**a, **b}.items() if v != {}} == everything


def test_a_bare_parameter_value_is_formatting():
    short = "[parameters]\nx = 1.5\n"
    assert digests(tomllib.loads(short)) == digests(tomllib.loads("[parameters]\nx = { value = 1.5 }\n"))
    line = next(ln for ln in TEXT.splitlines() if ln.startswith("v_min"))
    bare = load_text(TEXT.replace(line, "v_min = 0.6"))         # its doc and range go, too
    with_range = load_text(TEXT.replace(line, "v_min = { value = 0.6, range = [0.5, 0.9] }"))
    env = certexplain.load(CONSTRUCTION)
    assert with_range.digest == env.digest != bare.digest
    assert with_range.vocabulary_digest != env.vocabulary_digest


def test_a_trace_survives_a_lexicon_edit(tmp_path, construction):
    trace = tmp_path / "t.jsonl"
    w = TraceWriter(trace, construction)
    w.append(construction.decide(CONSTRUCTION_BASE), 0.0)
    spec = tmp_path / "c.toml"
    spec.write_text(TEXT.replace('says  = "keep', 'says  = "please keep', 1))
    later = certexplain.load(spec)
    assert later.digest == construction.digest != "" and later.vocabulary_digest != construction.vocabulary_digest
    assert open_trace(trace, later).at(0.0)["behaviour"] == "continue"


def test_a_certificate_stays_valid_after_a_docs_edit(tmp_path):
    """The shipped spec's committed certificate, after an edit of its docs only."""
    env = certexplain.load(SHIPPED_CONSTRUCTION, lenient=True)
    d = tmp_path / "proofs" / env.id
    shutil.copytree(ROOT / "proofs" / env.id, d)
    spec = tmp_path / "c.toml"
    spec.write_text(SHIPPED_CONSTRUCTION.read_text()
                    .replace('doc = "minimum worker-robot separation', 'doc = "the separation', 1)
                    .replace("[lexicon", "# words\n[lexicon", 1))
    assert certexplain.load(spec).digest == env.digest
    v = certificate.verify(d, str(spec))
    assert not v.stale, v.text()
