"""A JSON Schema (draft 2020-12) of the envelope spec format, for editors and CI.

It says what the loader says about the shape of a spec: sections, keys and their types,
required keys, and no unknown keys wherever the loader (or, for `[lexicon]`, the dialogue)
refuses them. What only the loader can judge (expressions, names that must refer to
something, a single terminal behaviour) stays with the loader. `[collections]`, `[time]`
and a variable's `uncertainty` are described as they are designed, ahead of the loader."""
from __future__ import annotations

from .loader import RESERVED

DRAFT = "https://json-schema.org/draft/2020-12/schema"
NAME = r"^[A-Za-z_][A-Za-z0-9_]*$"


def _ref(name: str) -> dict:
    return {"$ref": f"#/$defs/{name}"}


def _table_of(item: dict, what: str, **extra) -> dict:
    return {"type": "object", "propertyNames": _ref("name"), "additionalProperties": item,
            "description": what, **extra}


def _strings(what: str, **extra) -> dict:
    return {"type": "array", "items": {"type": "string", "minLength": 1}, "description": what,
            **extra}


DOC = {"type": "string", "description": "free text for people (not in the safety digest)"}

DEFS = {
    "name": {"type": "string", "pattern": NAME, "not": {"enum": sorted(RESERVED)},
             "description": "letters, digits and _, not starting with a digit; not a reserved word"},
    "expression": {"type": "string", "minLength": 1,
                   "description": "an expression in Python syntax (parsed, never evaluated): "
                                  "group.var, P.name, definitions, + - * / ** abs min max sqrt, "
                                  "comparisons, and or not implies(a, b), a if c else b"},
    "range": {"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2,
              "description": "[low, high], finite, low <= high"},
    "unit": {"type": "string",
             "description": "a unit: m, m/s, m/s^2, kg*m/s**2; 1, '' or % for dimensionless"},
    "variable": {
        "type": "object", "additionalProperties": False, "required": ["type"],
        "description": "a state variable, named group.name in expressions",
        "properties": {
            "type": {"enum": ["real", "int", "bool", "enum"]},
            "range": {**_ref("range"), "description": "the physical domain (required for real/int)"},
            "values": {"type": "array", "items": {"type": "string"}, "minItems": 1,
                       "uniqueItems": True, "description": "the values of an enum"},
            "unit": _ref("unit"),
            "actionable": {"type": "boolean",
                           "description": "may a counterfactual change it (default false)"},
            "cost": {"type": "number", "exclusiveMinimum": 0,
                     "description": "weight of a change in a counterfactual (default 1)"},
            "uncertainty": {"type": "number", "minimum": 0,
                            "description": "plus or minus this, in the variable's unit (real/int; "
                                           "coming: robust semantics)"},
            "doc": DOC,
        },
        "allOf": [
            {"if": {"properties": {"type": {"enum": ["real", "int"]}}},
             "then": {"required": ["range"]}},
            {"if": {"properties": {"type": {"const": "int"}}},
             "then": {"properties": {"range": {"items": {"type": "integer"}}}}},
            {"if": {"properties": {"type": {"const": "enum"}}},
             "then": {"required": ["values"]}},
            {"if": {"properties": {"type": {"enum": ["bool", "enum"]}}},
             "then": {"properties": {"uncertainty": False}}},
        ],
    },
    "parameter": {
        "anyOf": [
            {"type": ["number", "boolean"], "description": "shorthand for { value = ... }"},
            {"type": "object", "additionalProperties": False, "required": ["value"],
             "properties": {
                 "value": {"type": ["number", "boolean"], "description": "the certified value"},
                 "unit": _ref("unit"),
                 "range": {**_ref("range"), "description": "the certified range; a value "
                                                            "outside it is a check error"},
                 "type": {"enum": ["real", "int", "bool"],
                          "description": "int keeps an integer value an integer"},
                 "doc": DOC}},
        ],
        "description": "a certified parameter P.name, fixed once loaded",
    },
    "constraint": {
        "type": "object", "additionalProperties": False, "required": ["holds"],
        "properties": {
            "holds": {**_ref("expression"), "description": "the condition that must hold"},
            "says": {"type": "string", "description": "explanation template: {var}, {P.name}, "
                                                      "{definition:.1f}"},
            "about": {"type": "array", "items": {"type": "string"},
                      "description": "variables or definitions to mention"},
            "doc": DOC,
        },
    },
    "behaviour": {
        "type": "object", "additionalProperties": False,
        "properties": {
            "requires": {"type": "array", "items": {"type": "string"}, "uniqueItems": True,
                         "description": "constraint ids that must all hold"},
            "fallback": {"type": "string", "description": "the behaviour to try next"},
            "terminal": {"type": "boolean", "description": "the one behaviour every chain ends at"},
            "doc": DOC,
        },
        "if": {"properties": {"terminal": {"const": True}}, "required": ["terminal"]},
        "then": {"not": {"required": ["fallback"]}},
    },
    "assumption": {
        "type": "object", "required": ["id", "holds"],
        "properties": {"id": {"type": "string"},
                       "holds": {**_ref("expression"), "description": "a relation among parameters"},
                       "doc": DOC},
    },
    "property": {
        "type": "object", "required": ["id", "claim"],
        "properties": {"id": {"type": "string"},
                       "claim": {**_ref("expression"), "description": "a claim over state, P, "
                                                                      "decision and candidate"},
                       "doc": DOC},
    },
    "lexicon": {
        "type": "object", "additionalProperties": False,
        "description": "the dialogue's vocabulary (docs/dialogue.md)",
        "properties": {
            "behaviours": {"type": "object", "additionalProperties": {"anyOf": [
                _strings("phrases naming the behaviour"),
                {"type": "object", "additionalProperties": False,
                 "properties": {"words": _strings("phrases naming the behaviour"),
                                "said": {"type": "string", "description": "e.g. 'paused'"},
                                "name": {"type": "string", "description": "e.g. 'pause'"},
                                "verb": {"type": "string", "description": "e.g. 'pause'"}}}]}},
            "entities": {"type": "object", "additionalProperties": {
                "type": "object", "additionalProperties": False, "required": ["facts"],
                "properties": {"name": {"type": "string"}, "words": _strings("phrases"),
                               "facts": {"type": "object", "minProperties": 1,
                                         "description": "variable = value"}}}},
            "variables": {"type": "object", "additionalProperties": {"anyOf": [
                _strings("phrases"),
                {"type": "object", "additionalProperties": False,
                 "properties": {"words": _strings("phrases"), "asks": _strings("questions"),
                                "owner": {"enum": ["you", "me", "the"]},
                                "unit": {"type": "string"}, "says": {"type": "string"},
                                "true": {"type": "string"}, "false": {"type": "string"}}}]}},
            "groups": {"type": "object", "additionalProperties": {"enum": ["you", "me", "the"]},
                       "description": "whose readings each group's are"},
            "says": {"type": "object", "additionalProperties": {"type": "string"},
                     "description": "the style of a constraint's says (or '*' for all)"},
            "map": {"type": "object", "additionalProperties": False, "required": ["robot"],
                    "properties": {
                        "robot": {"type": "object", "additionalProperties": False,
                                  "properties": {k: {} for k in ("x", "y", "heading", "label")}},
                        "points": {"type": "object", "additionalProperties": {
                            "type": "object", "additionalProperties": False,
                            "properties": {k: {} for k in ("x", "y", "label", "collection")}}},
                        "zones": {"type": "array", "items": {
                            "type": "object", "additionalProperties": False,
                            "properties": {k: {} for k in ("radius", "from", "to", "label",
                                                           "around")}}},
                        "caption": _strings("variables or definitions"),
                        "occluder": {"type": "object", "additionalProperties": False,
                                     "required": ["present"],
                                     "properties": {k: {} for k in ("present", "x", "y", "ahead",
                                                                    "left", "label")}}}},
            "actions": {"type": "object", "additionalProperties": {
                "type": "object", "additionalProperties": False, "required": ["words"],
                "properties": {"words": _strings("phrases", minItems=1),
                               "set": {"type": "object", "description": "variable = value"},
                               "move": {"type": "string", "description": "the group that moves"},
                               "away_from": {"type": ["string", "array"]},
                               "toward": {"type": ["string", "array"]},
                               "amount": {"type": "number", "exclusiveMinimum": 0},
                               "unit": {"type": "string"},
                               "target": {"type": "string", "description": "a behaviour"}}}},
            "causes": {"type": "object", "additionalProperties": {"type": "string"}},
        },
    },
    "collection": {
        "type": "object", "additionalProperties": False, "required": ["max"],
        "description": "a varying number of like entities (workers, forklifts)",
        "properties": {
            "max": {"type": "integer", "minimum": 0,
                    "description": "the most members a state may hold"},
            "doc": DOC,
            "vars": _table_of(_ref("variable"), "each member's variables, as in [state.GROUP]"),
            "define": _table_of(_ref("expression"), "per-member definitions; self is the member"),
            "absent": {"enum": ["missing", "empty"],
                       "description": "a state without the member list: a missing reading "
                                      "(fail-safe, the default) or no members"},
        },
    },
}


def spec_schema() -> dict:
    """The JSON Schema of an envelope spec (as TOML reads it into a table)."""
    return {
        "$schema": DRAFT,
        "$id": "urn:certexplain:envelope-spec",
        "title": "certexplain envelope spec",
        "description": "A robot safety envelope: certified parameters P, state, constraints, "
                       "behaviours with fallback chains, policy (docs/spec.md).",
        "type": "object",
        "additionalProperties": False,
        "required": ["envelope", "state", "constraints", "behaviours", "policy"],
        "properties": {
            "envelope": {"type": "object", "required": ["id", "version"],
                         "properties": {"id": {"type": "string", "minLength": 1},
                                        "version": {"type": "string", "minLength": 1},
                                        "description": {"type": "string"}}},
            "parameters": _table_of(_ref("parameter"), "P: the certified parameters"),
            "state": _table_of(_table_of(_ref("variable"), "a state group's variables"),
                               "state groups (human, robot, env, ...)", minProperties=1),
            "define": _table_of(_ref("expression"), "named derived quantities"),
            "constraints": _table_of(_ref("constraint"), "named conditions", minProperties=1),
            "behaviours": _table_of(_ref("behaviour"), "behaviours and fallback chains",
                                    minProperties=1),
            "policy": {"type": "object", "additionalProperties": False, "required": ["nominal"],
                       "properties": {"nominal": {"type": "string", "description": "the "
                                                  "candidate when no request is given"},
                                      "doc": DOC}},
            "assumptions": {"type": "array", "items": _ref("assumption")},
            "properties": {"type": "array", "items": _ref("property")},
            "lexicon": _ref("lexicon"),
            "collections": _table_of(_ref("collection"), "collections of like entities"),
            "time": {"type": "object", "additionalProperties": False,
                     "description": "coming: the tick intervals prove covers",
                     "properties": {"dt": {**_ref("range"), "items": {"type": "number",
                                                                      "exclusiveMinimum": 0},
                                           "description": "[min, max] seconds between ticks"}}},
        },
        "$defs": DEFS,
    }
