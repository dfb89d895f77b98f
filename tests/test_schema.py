"""`certexplain schema`: a JSON Schema (draft 2020-12) of the spec format. It validates every
shipped spec, and it refuses what the loader refuses wherever a key or a type is wrong
(the loader is the reference: each mutation below is judged by both)."""
from __future__ import annotations

import copy
import json
import sys
import tomllib

import jsonschema
import pytest

from certexplain.cli import main
from certexplain.dialogue.lexicon import Lexicon
from certexplain.envelope import Envelope
from certexplain.errors import SpecError
from certexplain.loader import VAR_KEYS, PARAM_KEYS, CONSTRAINT_KEYS, BEHAVIOUR_KEYS, SECTIONS, _Loader
from certexplain.schema import spec_schema
from conftest import CONSTRUCTION, ENVELOPES, ROOT, SPECS

SCHEMA = spec_schema()
VALIDATOR = jsonschema.Draft202012Validator(SCHEMA)
SHIPPED = sorted(SPECS.glob("*.toml")) + sorted(ENVELOPES.glob("*.toml"))
BASE = tomllib.loads(CONSTRUCTION.read_text())


def schema_ok(data) -> bool:
    return VALIDATOR.is_valid(data)


def loader_ok(data) -> bool:
    try:
        _Loader("", "m.toml", False).load(data)
        return True
    except SpecError:
        return False


def test_the_schema_is_a_valid_2020_12_schema():
    jsonschema.Draft202012Validator.check_schema(SCHEMA)
    assert SCHEMA["$schema"] == "https://json-schema.org/draft/2020-12/schema"


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.name)
def test_every_shipped_spec_validates(path):
    errors = [e.message for e in VALIDATOR.iter_errors(tomllib.loads(path.read_text()))]
    assert errors == []


@pytest.mark.parametrize("seed", [1, 2])
def test_generated_specs_validate(seed):
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from bench_check import generate
    assert schema_ok(tomllib.loads(generate(50, 30, seed)))


def test_the_schema_knows_every_key_the_loader_knows():
    d = SCHEMA["$defs"]
    assert set(d["variable"]["properties"]) == VAR_KEYS | {"uncertainty"}
    assert set(d["parameter"]["anyOf"][1]["properties"]) == PARAM_KEYS
    assert set(d["constraint"]["properties"]) == CONSTRAINT_KEYS
    assert set(d["behaviour"]["properties"]) == BEHAVIOUR_KEYS
    assert set(SCHEMA["properties"]) == SECTIONS | {"collections", "time"}


def rename(path, new):
    def f(d):
        *head, last = path
        t = d
        for k in head:
            t = t[k]
        t[new] = t.pop(last)
    return f


def put(path, value):
    def f(d):
        *head, last = path
        t = d
        for k in head:
            t = t[k]
        if value is DELETE:
            del t[last]
        else:
            t[last] = value
    return f


DELETE = object()
REFUSED = {
    "variable key typo": rename(["state", "human", "x", "range"], "rnage"),
    "variable type typo": rename(["state", "human", "x", "type"], "tpye"),
    "actionable typo": rename(["state", "human", "x", "actionable"], "actionalbe"),
    "unknown variable type": put(["state", "human", "x", "type"], "float"),
    "real without range": put(["state", "human", "x", "range"], DELETE),
    "enum without values": put(["state", "human", "side", "values"], DELETE),
    "range of three": put(["state", "human", "x", "range"], [0, 1, 2]),
    "range of strings": put(["state", "human", "x", "range"], ["a", "b"]),
    "zero cost": put(["state", "human", "x", "cost"], 0),
    "actionable as a string": put(["state", "human", "x", "actionable"], "yes"),
    "int with a fractional range": put(["state", "robot", "x"], {"type": "int", "range": [0, 2.5]}),
    "group name with a dash": rename(["state", "human"], "hu-man"),
    "parameter value typo": rename(["parameters", "d_min", "value"], "vaule"),
    "parameter value a string": put(["parameters", "d_min", "value"], "1.5"),
    "parameter shorthand a string": put(["parameters", "d_min"], "1.5"),
    "reserved parameter name": rename(["parameters", "d_min"], "sqrt"),
    "constraint key typo": rename(["constraints", "proximity", "holds"], "hold"),
    "constraint extra key": put(["constraints", "proximity", "severity"], "high"),
    "says not a string": put(["constraints", "proximity", "says"], 3),
    "behaviour key typo": rename(["behaviours", "continue", "fallback"], "fallbak"),
    "requires not a list": put(["behaviours", "continue", "requires"], "proximity"),
    "requires twice": put(["behaviours", "slow", "requires"], ["proximity", "proximity"]),
    "terminal with a fallback": put(["behaviours", "stop", "fallback"], "pause"),
    "terminal not a bool": put(["behaviours", "stop", "terminal"], "yes"),
    "policy key typo": rename(["policy", "nominal"], "nomimal"),
    "policy extra key": put(["policy", "mode"], "auto"),
    "section typo": rename(["behaviours"], "behaviors"),
    "no envelope id": put(["envelope", "id"], DELETE),
    "empty version": put(["envelope", "version"], ""),
    "no state": put(["state"], DELETE),
    "no constraints": put(["constraints"], {}),
    "a definition not a string": put(["define", "separation"], 3),
    "properties not a list": put(["properties"], {"id": "x", "claim": "True"}),
    "a property without claim": put(["properties"], [{"id": "x"}]),
    "an assumption without holds": put(["assumptions"], [{"id": "x"}]),
}
ACCEPTED = {
    "as shipped": lambda d: None,
    "parameter shorthand": put(["parameters", "d_min"], 1.5),
    "int parameter": put(["parameters", "n"], {"value": 3, "type": "int"}),
    "bool parameter": put(["parameters", "strict"], True),
    "envelope extra key": put(["envelope", "owner"], "site safety"),
    "docs everywhere": put(["constraints", "proximity", "doc"], "the 1.5 m zone"),
    "int variable": put(["state", "robot", "layer"], {"type": "int", "range": [0, 8]}),
    "property with doc": put(["properties"], [{"id": "x", "claim": "True", "doc": "trivial"}]),
}


@pytest.mark.parametrize("name", REFUSED)
def test_the_schema_refuses_what_the_loader_refuses(name):
    d = copy.deepcopy(BASE)
    REFUSED[name](d)
    assert not loader_ok(d), "the mutation should be bad input"
    assert not schema_ok(d)


@pytest.mark.parametrize("name", ACCEPTED)
def test_the_schema_accepts_what_the_loader_accepts(name):
    d = copy.deepcopy(BASE)
    ACCEPTED[name](d)
    assert loader_ok(d) and schema_ok(d)


@pytest.mark.parametrize("mutate", [
    rename(["lexicon", "entities", "forklift", "words"], "wrods"),
    put(["lexicon", "extra"], {}),
    put(["lexicon", "actions", "step_back", "amount"], -1),
], ids=["entity key typo", "unknown lexicon section", "negative amount"])
def test_lexicon_typos_refused_by_schema_and_dialogue(mutate):
    d = copy.deepcopy(BASE)
    mutate(d)
    assert not schema_ok(d)
    env = Envelope(_Loader("", "m.toml", False).load(d))
    with pytest.raises(SpecError):
        Lexicon(env)


COMING = """
[envelope]
id = "crew"
version = "0"
[parameters]
d_min = { value = 1.2, unit = "m" }
[collections.workers]
max = 6
doc = "people on the floor"
[collections.workers.vars]
x    = { type = "real", unit = "m", range = [-30, 30], actionable = true, uncertainty = 0.1 }
role = { type = "enum", values = ["picker", "visitor"] }
[collections.workers.define]
sep = "abs(self.x)"
[state.robot]
x = { type = "real", unit = "m", range = [-30, 30], uncertainty = 0.05 }
[time]
dt = [0.05, 0.2]
[constraints.proximity]
holds = "all(w.sep >= P.d_min for w in workers)"
[behaviours]
go = { requires = ["proximity"], fallback = "stop" }
stop = { requires = [], terminal = true }
[policy]
nominal = "go"
"""


def test_collections_time_and_uncertainty_have_room():
    d = tomllib.loads(COMING)
    assert schema_ok(d)
    for bad in (rename(["collections", "workers", "max"], "mx"), put(["time", "dt"], [0, 0.2]),
                put(["state", "robot", "x", "uncertainty"], -1),
                put(["collections", "workers", "vars", "role", "uncertainty"], 0.1)):
        e = copy.deepcopy(d)
        bad(e)
        assert not schema_ok(e)


def test_cli_prints_the_schema(capsys):
    assert main(["schema"]) == 0
    assert json.loads(capsys.readouterr().out) == SCHEMA
