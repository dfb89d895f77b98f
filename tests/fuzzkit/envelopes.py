"""Random envelopes (TOML text) and hostile readings, as hypothesis strategies, plus textual
mutants of the shipped specs. Everything is generated from a seed: a failure replays."""
from __future__ import annotations

import json
import math
import random
from dataclasses import dataclass

import numpy as np
from hypothesis import strategies as st

REALS = ["g.a", "g.b", "k.c"]
INTS = ["k.n"]
BOOLS = ["k.on"]
ENUMS = {"g.mode": ["idle", "work", "a|b", "x y"]}
RANGES = {"g.a": (-10.0, 10.0), "g.b": (0.0, 1.0), "k.c": (-1e6, 1e6), "k.n": (-50, 50)}
PARAMS = {"p": 0.5, "q": 2.0, "tiny": 1e-300, "huge": 1e300}
CONSTANTS = [0, 1, 2, 0.5, -1.5, 1e-9, 3, 10, 1e300, 5e-324, 1e-300, 0.1]


@dataclass
class Envelope:
    text: str
    constraints: list[str]
    behaviours: list[str]


# expressions -----------------------------------------------------------------------
def numeric(draw, depth: int, defines: list[str]) -> str:
    choices = ["var", "const", "param"] + (["define"] if defines else [])
    if depth > 0:
        choices += ["bin", "bin", "neg", "pow", "call", "ite"]
    kind = draw(st.sampled_from(choices))
    if kind == "var":
        return draw(st.sampled_from(REALS + INTS))
    if kind == "const":
        return repr(draw(st.sampled_from(CONSTANTS)))
    if kind == "param":
        return "P." + draw(st.sampled_from(sorted(PARAMS)))
    if kind == "define":
        return draw(st.sampled_from(defines))
    a = numeric(draw, depth - 1, defines)
    if kind == "neg":
        return f"-({a})"
    if kind == "pow":
        return f"({a}) ** {draw(st.sampled_from([2, 3, -1, 4]))}"
    if kind == "call":
        fn = draw(st.sampled_from(["abs", "sqrt", "min", "max"]))
        if fn in ("abs", "sqrt"):
            return f"{fn}({a})"
        return f"{fn}({a}, {numeric(draw, depth - 1, defines)})"
    if kind == "ite":
        return f"({a} if {condition(draw, depth - 1, defines)} else {numeric(draw, depth - 1, defines)})"
    b = numeric(draw, depth - 1, defines)
    return f"({a} {draw(st.sampled_from(['+', '-', '*', '/']))} {b})"


def condition(draw, depth: int, defines: list[str]) -> str:
    choices = ["cmp", "cmp", "bool", "enum"]
    if depth > 0:
        choices += ["and", "or", "not", "implies", "chain"]
    kind = draw(st.sampled_from(choices))
    if kind == "cmp":
        op = draw(st.sampled_from([">=", ">", "<=", "<", "==", "!="]))
        return f"{numeric(draw, max(depth - 1, 0), defines)} {op} {numeric(draw, max(depth - 1, 0), defines)}"
    if kind == "chain":
        return f"{numeric(draw, 0, defines)} <= {numeric(draw, 0, defines)} < {numeric(draw, 0, defines)}"
    if kind == "bool":
        return draw(st.sampled_from(["k.on", "not k.on", "k.on == True"]))
    if kind == "enum":
        v = draw(st.sampled_from(ENUMS["g.mode"]))
        return f"g.mode {draw(st.sampled_from(['==', '!=']))} {json.dumps(v)}".replace('"', "'")
    a, b = condition(draw, depth - 1, defines), condition(draw, depth - 1, defines)
    if kind == "not":
        return f"not ({a})"
    if kind == "implies":
        return f"implies({a}, {b})"
    return f"({a}) {kind} ({b})"


@st.composite
def envelopes(draw, max_constraints: int = 4, depth: int = 3) -> Envelope:
    """A random well-formed envelope over fixed variables: a few definitions, constraints
    of random shape, and a chain of behaviours down to `stop`."""
    defines = []
    lines = ["[envelope]", 'id = "fuzz"', 'version = "1"', "", "[parameters]"]
    lines += [f"{k} = {v!r}" for k, v in PARAMS.items()]
    lines += ["", "[state.g]",
              'a = { type = "real", range = [-10, 10], actionable = true }',
              'b = { type = "real", range = [0, 1], actionable = true }',
              'mode = { type = "enum", values = ["idle", "work", "a|b", "x y"], actionable = true }',
              "", "[state.k]",
              'c = { type = "real", range = [-1e6, 1e6] }',
              'n = { type = "int", range = [-50, 50], actionable = true }',
              'on = { type = "bool", actionable = true }', ""]
    ndef = draw(st.integers(0, 2))
    if ndef:
        lines.append("[define]")
        for i in range(ndef):
            body = numeric(draw, depth - 1, list(defines))
            lines.append(f"d{i} = {json.dumps(body)}")
            defines.append(f"d{i}")
        lines.append("")
    n = draw(st.integers(1, max_constraints))
    cids = [f"c{i}" for i in range(n)]
    for cid in cids:
        lines += [f"[constraints.{cid}]", f"holds = {json.dumps(condition(draw, depth, defines))}", ""]
    nb = draw(st.integers(1, 3))
    names = [f"b{i}" for i in range(nb)] + ["stop"]
    lines.append("[behaviours]")
    for i, b in enumerate(names[:-1]):
        req = draw(st.lists(st.sampled_from(cids), min_size=1, max_size=n, unique=True))
        lines.append(f"{b} = {{ requires = {json.dumps(req)}, fallback = \"{names[i + 1]}\" }}")
    lines += ['stop = { requires = [], terminal = true }', "", "[policy]", 'nominal = "b0"', ""]
    if draw(st.booleans()):
        b = draw(st.sampled_from(names[:-1]))
        claim = f"implies(decision == '{b}', {condition(draw, 1, defines)})"
        lines += ["[[properties]]", 'id = "p0"', f"claim = {json.dumps(claim)}", ""]
    return Envelope("\n".join(lines), cids, names)


# readings ---------------------------------------------------------------------------
HOSTILE_NUMBERS = [float("nan"), float("inf"), float("-inf"), 10**400, -(10**400), 2**53 + 1, 1e308,
                   -0.0, 5e-324, True, "1.0", None, [], {}, np.float32(0.25), np.int64(7), np.float16(-1.5),
                   np.int64(2**62), np.bool_(True), np.str_("work")]


def _valid(draw, name):
    if name in RANGES:
        lo, hi = RANGES[name]
        if name in INTS:
            return draw(st.integers(int(lo), int(hi)) | st.sampled_from([int(lo), int(hi), 0]))
        return draw(st.floats(lo, hi, allow_nan=False) | st.sampled_from([lo, hi, 0.0, -0.0]))
    if name in BOOLS:
        return draw(st.booleans())
    return draw(st.sampled_from(ENUMS[name]))


@st.composite
def readings(draw, names=None, hostile: float = 0.25):
    """A state over the fuzz envelope's variables: mostly valid readings (boundaries too),
    with hostile ones (NaN, inf, huge integers, wrong types, numpy scalars, missing)."""
    names = names or REALS + INTS + BOOLS + list(ENUMS)
    out = {}
    for name in names:
        if draw(st.floats(0, 1)) < hostile:
            v = draw(st.sampled_from(HOSTILE_NUMBERS + ["missing"]))
            if isinstance(v, str) and v == "missing":
                continue
            out[name] = v
        else:
            out[name] = _valid(draw, name)
    return out


# textual mutants of a spec ------------------------------------------------------------
TOKENS = ["0", "-1", "1e309", "1e-320", "nan", "inf", '""', "[]", "{}", "true", "'x'", "[1]",
          '"h.q"', '"P.none"', "sqrt(-1)", "1/0", "__import__('os')", "(", "]", "=", "\\", "\"",
          '{ type = "complex" }', '"a|b"', "0x" + "f" * 20, "9" * 30]


def mutate(text: str, rng: random.Random, n: int = 1) -> str:
    """The spec with n random edits: a line deleted, duplicated or swapped, a value or
    token replaced, a character inserted or deleted, the text cut short."""
    for _ in range(n):
        lines = text.splitlines()
        op = rng.choice(["delete", "duplicate", "swap", "value", "token", "char", "cut", "key"])
        i = rng.randrange(len(lines))
        if op == "delete":
            del lines[i]
        elif op == "duplicate":
            lines.insert(i, lines[i])
        elif op == "swap":
            j = rng.randrange(len(lines))
            lines[i], lines[j] = lines[j], lines[i]
        elif op == "value" and "=" in lines[i]:
            k, _, _ = lines[i].partition("=")
            lines[i] = f"{k}= {rng.choice(TOKENS)}"
        elif op == "token":
            words = lines[i].split(" ")
            j = rng.randrange(len(words))
            words[j] = rng.choice(TOKENS)
            lines[i] = " ".join(words)
        elif op == "char":
            s = lines[i]
            j = rng.randrange(len(s) + 1)
            lines[i] = s[:j] + rng.choice("()[]{}=\"'.,#\\ \t+-*/<>!&|x0é\x00") + s[j + 1 if rng.random() < 0.5 else j:]
        elif op == "cut":
            return "\n".join(lines[:i]) + "\n" + lines[i][: rng.randrange(len(lines[i]) + 1)]
        elif op == "key" and "=" in lines[i]:
            _, _, v = lines[i].partition("=")
            lines[i] = rng.choice(["fallback", "requires", "terminal", "type", "range", "values", "nominal",
                                   "holds", "claim", "says", "actionable", "cost", "value", "unit"]) + " =" + v
        text = "\n".join(lines) + "\n"
    return text


def _reading(rng: random.Random, var, hostile: float):
    """One reading of a variable: valid (an edge of its range now and then), or hostile."""
    if rng.random() < hostile:
        return rng.choice(HOSTILE_NUMBERS + ["missing"])
    k = var.type.kind
    if k in ("real", "int"):
        lo, hi = var.range
        v = rng.choice([lo, hi]) if rng.random() < 0.2 else rng.uniform(lo, hi)
        return int(round(v)) if k == "int" and math.isfinite(v) else v
    if k == "bool":
        return rng.random() < 0.5
    return rng.choice(list(var.type.values))


def random_members(rng: random.Random, coll, hostile: float = 0.2):
    """A collection's list for a state: 0..max members (ids now and then), or, with
    probability `hostile`, a bad list (too many members, a repeated id, not a list, a member
    that is not a table, a missing or hostile field). "missing" means no list at all."""
    if rng.random() < 0.1:
        return "missing"
    out = []
    ids = rng.random() < 0.5
    for i in range(rng.randint(0, coll.max)):
        m = {"id": f"{coll.name[0]}{i}"} if ids else {}
        for f, var in coll.fields.items():
            v = _reading(rng, var, hostile / 4)
            if not (isinstance(v, str) and v == "missing"):
                m[f] = v
        out.append(m)
    if rng.random() < hostile:
        kind = rng.choice(["too many", "repeated id", "not a list", "not a table"])
        good = {f: _reading(rng, var, 0.0) for f, var in coll.fields.items()}
        if kind == "too many":
            out = out + [dict(good) for _ in range(coll.max + 1 - len(out))]
        elif kind == "repeated id":
            out = [dict(good, id="same"), dict(good, id="same")]
        elif kind == "not a list":
            return rng.choice([3, "crowd", 2.5, True])
        else:
            out = (out + [rng.choice([3, "m", None, [1.0]])])[-coll.max:]
    return out


def random_state(rng: random.Random, spec, hostile: float = 0.2) -> dict:
    """A state for a loaded spec: valid readings, with some hostile ones; each collection's
    members (random_members)."""
    out = {}
    for name, var in spec.variables.items():
        v = _reading(rng, var, hostile)
        if not (isinstance(v, str) and v == "missing"):
            out[name] = v
    for name, coll in spec.collections.items():
        ms = random_members(rng, coll, hostile)
        if not (isinstance(ms, str) and ms == "missing"):
            out[name] = ms
    return out


def columns(env, states) -> dict:
    """decide_batch columns (object arrays, entry by entry: a list stays one entry). A
    collection is padded member columns of width max + 1 and counts; a list that is not one
    of tables within max is written as max + 1 members (a bad list, as too many is)."""
    out = {}
    for name in env.spec.variables:
        col = np.empty(len(states), dtype=object)
        for i, s in enumerate(states):
            col[i] = s.get(name)
        out[name] = col
    for name, coll in env.spec.collections.items():
        width = coll.max + 1
        counts = np.zeros(len(states), dtype=np.int64)
        fields = {f: np.full((len(states), width), None, dtype=object) for f in coll.fields}
        for i, s in enumerate(states):
            ms = s.get(name, [] if coll.absent == "empty" else None)
            ids = [m.get("id") for m in ms if isinstance(m, dict) and "id" in m] if isinstance(ms, list) else []
            if not isinstance(ms, list) or len(ms) > coll.max or len(set(ids)) < len(ids) \
                    or not all(isinstance(m, dict) for m in ms):
                counts[i] = coll.max + 1
                continue
            counts[i] = len(ms)
            for j, m in enumerate(ms):
                for f in coll.fields:
                    fields[f][i, j] = m.get(f)
        out[name] = counts
        out.update({f"{name}.{f}": a for f, a in fields.items()})
    return out
