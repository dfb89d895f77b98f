"""Hand-made hostile inputs, each a CLI run with a time and a memory bound.

A `Bomb` names the issue item it exercises and who fixes it (`owner`): the ones whose fix
is still to land are expected to fail (`pending`), so that tests mark them xfail(strict)
and notice when the fix lands. Every bomb's input is built on the fly (nothing huge is
committed)."""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

ROOT = Path(__file__).resolve().parents[2]
CONSTRUCTION = ROOT / "specs" / "construction.toml"
SCENARIO = ROOT / "scenarios" / "forklift_occlusion.toml"

HEAD = """[envelope]
id = "bomb"
version = "1"

[state.h]
x = {{ type = "real", range = [-10, 10], actionable = true }}
y = {{ type = "real", range = [-10, 10], actionable = true }}
{state}
{extra}
[behaviours]
go = {{ requires = [{requires}], fallback = "stop" }}
stop = {{ requires = [], terminal = true }}

[policy]
nominal = "go"
"""


def spec(holds: str = "h.x >= 0", *, state: str = "", extra: str = "", defines: str = "",
         says: str | None = None, properties: str = "") -> str:
    """A one-constraint envelope (`c`, required by `go`) around a hostile part."""
    body = ""
    if defines:
        body += "[define]\n" + defines + "\n"
    body += "[constraints.c]\n" + f"holds = {json.dumps(holds)}\n"
    if says is not None:
        body += f"says = {json.dumps(says)}\n"
    body += "\n" + extra + properties
    return HEAD.format(state=state, extra=body, requires='"c"')


@dataclass
class Bomb:
    name: str
    category: str
    item: str                          # the issue item
    make: Callable[[Path], list]       # folder -> CLI arguments (files written there)
    accept: Callable = None            # (Run) -> bool: the outcome is right (default: clean)
    owner: str = "hostile"             # who fixes it: hostile, lead (issue 8), newuser, dialogue
    pending: str | None = None         # why it fails until its owner's fix lands
    timeout: float = 20.0
    memory: int = 2 * 2**30
    tags: set = field(default_factory=set)
    repeat: int = 1                    # runs (a timing-dependent failure shows in one of them)


def clean(r) -> bool:
    """Exit 0/1 (an answer) or 2 with a message, no traceback, no hang, no signal."""
    return r.rc in (0, 1, 2) and not r.traceback and (r.rc != 2 or r.err.strip() != "")


def clean_error(r) -> bool:
    """Exit 2, no traceback, and the error said: on stderr, or as the JSON error object on
    stdout under --json."""
    if r.rc != 2 or r.traceback:
        return False
    if r.err.strip():
        return True
    try:
        return bool(json.loads(r.out)["error"]["message"])
    except (ValueError, KeyError, TypeError):
        return False


def _write(folder: Path, name: str, text: str | bytes) -> Path:
    p = folder / name
    (p.write_bytes if isinstance(text, bytes) else p.write_text)(text)
    return p


def load_bomb(text_of: Callable[[], str], *command: str):
    """`check` (or another command) of a spec written on the fly."""
    def make(folder: Path):
        p = _write(folder, "bomb.toml", text_of())
        return [command[0] if command else "check", p, *command[1:]]
    return make


def decide_bomb(text_of: Callable[[], str], state: dict):
    def make(folder: Path):
        p = _write(folder, "bomb.toml", text_of())
        s = _write(folder, "s.json", json.dumps(state))
        return ["decide", p, "--state", s, "--json"]
    return make


# loader limits (issue 15 item 6; the lead's, issue 8) ---------------------------------
def _sum(n):
    return spec(" + ".join(["h.x"] * n) + " >= 0")


def _nots(n):
    return spec("not " * n + "(h.x >= 0)")


def _and(n):
    return spec(" and ".join(f"h.x >= {-i / 1000!r}" for i in range(n)))


def _megabyte():
    atoms, size = [], 0
    i = 0
    while size < 2**20:
        a = f"h.x + {i} >= {i - 5}"
        atoms.append(a)
        size += len(a) + 5
        i += 1
    return spec(" and ".join(atoms))


def _bool_chain(n):
    lines = ['d0 = "h.x >= 0"'] + [f'd{i} = "d{i - 1} and (d{i - 1} or h.y >= {i})"' for i in range(1, n)]
    return spec(f"d{n - 1}", defines="\n".join(lines))


def _linear_defines(n):
    lines = ['d0 = "h.x + 1"'] + [f'd{i} = "d{i - 1} + {i} * h.y"' for i in range(1, n)]
    return spec(f"d{n - 1} >= 0", defines="\n".join(lines))


def _behaviour_chain(n):
    rows = [f'b{i} = {{ requires = ["c"], fallback = "b{i + 1}" }}' for i in range(n - 1)]
    rows.append(f'b{n - 1} = {{ requires = ["c"], fallback = "stop" }}')
    text = spec("h.x >= 0").replace('go = { requires = ["c"], fallback = "stop" }', "\n".join(rows))
    return text.replace('nominal = "go"', 'nominal = "b0"')


def _param(value_literal: str):
    return spec("h.x >= P.k", extra="").replace("[constraints.c]", f"[parameters]\nk = {value_literal}\n\n[constraints.c]")


LOADER = [
    Bomb("sum of 494 terms", "loader limits", "6", load_bomb(lambda: _sum(494)), owner="lead"),
    Bomb("495 nested not", "loader limits", "6", load_bomb(lambda: _nots(495)), owner="lead"),
    Bomb("and of 2,000 atoms", "loader limits", "6", load_bomb(lambda: _and(2000)), owner="lead", timeout=6),
    Bomb("1 MB expression", "loader limits", "6", load_bomb(_megabyte), owner="lead", timeout=6),
    Bomb("boolean define chain of 30", "loader limits", "6", load_bomb(lambda: _bool_chain(30)),
         owner="lead", timeout=6),
    Bomb("800 linear defines", "loader limits", "6", load_bomb(lambda: _linear_defines(800)),
         owner="lead", timeout=6),
    Bomb("4,000 chained defines", "loader limits", "6", load_bomb(lambda: _linear_defines(4000)),
         owner="lead", timeout=6),          # each definition's subterms were re-walked: 8 s
    Bomb("2,000-behaviour chain", "loader limits", "6",
         decide_bomb(lambda: _behaviour_chain(2000), {"h.x": 1.0, "h.y": 0.0}), owner="lead",
         accept=clean_error, timeout=6),             # beyond the 256-behaviour limit
    Bomb("hex integer of 4,400 digits", "loader limits", "6", load_bomb(lambda: _param("0x" + "f" * 4400)),
         owner="lead"),
    Bomb("decimal integer of 4,400 digits", "loader limits", "6", load_bomb(lambda: _param("9" * 4400)),
         owner="lead"),
    Bomb("range bound 1.8e309", "loader limits", "6",
         load_bomb(lambda: spec("h.z >= 0", state='z = { type = "real", range = [0, 1.8e309] }')),
         accept=clean_error),
    Bomb("range bound of 400 digits", "loader limits", "6",
         load_bomb(lambda: spec("h.z >= 0", state='z = { type = "int", range = [0, 1' + "0" * 400 + "] }")),
         accept=clean_error, owner="lead"),
    Bomb("unit = [1]", "loader limits", "6",
         load_bomb(lambda: spec("h.x >= 0").replace('range = [-10, 10], actionable', 'range = [-10, 10], unit = [1], actionable', 1)),
         accept=clean_error, owner="lead"),
    Bomb("format width 10**9", "loader limits", "6",
         load_bomb(lambda: spec("h.x >= 0", says="{h.x:>1000000000}")), accept=clean_error,
         owner="lead", memory=2**30),
]


# encoding and solver limits (item 4: bound the work (lead), timeouts that hold (newuser)) --
def _mul_chain(n):
    lines = ['m0 = "h.x * h.y + 1"'] + [f'm{i} = "m{i - 1} * m{i - 1} + h.x"' for i in range(1, n)]
    return spec(f"m{n - 1} >= 0", defines="\n".join(lines))


def _cubes():
    """a**3 + b**3 + c**3 == 42 over big integers, six properties that need it (whether a
    solver honours a tiny timeout on one is a matter of timing: six make a hang near certain)."""
    ints = "\n".join(f'{v} = {{ type = "int", range = [-100000000, 100000000] }}' for v in "abc")
    props = "".join(f"[[properties]]\nid = \"p{k}\"\nclaim = \"implies(h.a >= {-k * 1000}, decision != 'go')\"\n"
                    for k in range(6))
    return spec("h.a**3 + h.b**3 + h.c**3 == 42", state=ints, properties=props)


SOLVER = [
    Bomb("30-step multiplication chain, check --timeout 1", "solver limits", "4",
         load_bomb(lambda: _mul_chain(30), "check", "--timeout", "1"), owner="lead",
         timeout=12, memory=2 * 2**30),
    Bomb("exponent 10**6, check", "solver limits", "4",
         load_bomb(lambda: spec("h.x ** 1000000 >= 0"), "check", "--timeout", "1"), owner="lead", timeout=12),
    Bomb("integer sum of cubes, prove --timeout 0.01", "solver limits", "4",
         load_bomb(_cubes, "prove", "--no-certificates", "--timeout", "0.01"), owner="newuser", timeout=12,
         repeat=4),
]


# fail-safe numbers and proofs (items 1, 2; the lead's) -----------------------------------
OVERFLOW_ITE = spec("(1.0 if h.x*1e300*1e300 - h.x*1e300*1e300 <= 0 else 5.0) >= 2",
                    properties="[[properties]]\nid = \"never-go\"\nclaim = \"decision != 'go'\"\n")


def _overflow_decides_stop(r) -> bool:
    return r.rc == 0 and r.json()["behaviour"] == "stop"


def _overflow_not_proved(r) -> bool:
    """An overflowing intermediate makes the constraint violated everywhere (the runtime
    decides stop: the decide bomb above), so `decision != 'go'` is true and prove must say
    so; what it must never do is prove it while the runtime decides go."""
    if r.rc not in (0, 1) or r.traceback:
        return False
    [ob] = [o for o in r.json()["obligations"] if o["id"] == "never-go"]
    return ob["status"] == "proved"


# the l0 claim under a timeout (item 1) depends on where the budget runs out: it is tried
# in-process, many times (tests/test_fuzz_timeouts.py, benchmarks/fuzz.py), not as one bomb
L0_STATE = {"human.x": -3.227887410614173, "human.y": 0.8446087077844133, "human.side": "left",
            "human.guiding": False, "robot.x": 0.0, "robot.y": 0.0, "robot.speed": 0.23912926879064886,
            "robot.load": 200.0, "env.visibility": 0.8715061593924835, "env.occluder": "none",
            "env.occluder_zone": "none", "env.occluder_near": "none"}
L0_OPTIMUM = 3.0                      # human.x, human.side, human.guiding (proved without a timeout)


def _l0(folder: Path):
    s = _write(folder, "s.json", json.dumps(L0_STATE))
    return ["counterfactual", CONSTRUCTION, "--state", s, "--target", "manual_follow", "--metric", "l0",
            "--timeout", "0.01", "--json"]


def _l0_claim_holds(r) -> bool:
    if r.rc != 0:
        return False
    c = r.json()
    lb_ok = c["lower_bound"] is None or c["lower_bound"] <= L0_OPTIMUM + 1e-6
    return lb_ok and not (c["status"] == "optimal" and c["cost"] > L0_OPTIMUM + 1e-6)


CLAIMS = [
    Bomb("overflow through a conditional: decide", "fail-safe numbers", "2",
         decide_bomb(lambda: OVERFLOW_ITE, {"h.x": 1.0, "h.y": 0.0}), accept=_overflow_decides_stop,
         owner="lead", tags={"unsafe"}),
    Bomb("overflow through a conditional: prove", "fail-safe numbers", "2",
         load_bomb(lambda: OVERFLOW_ITE, "prove", "--no-certificates", "--json"), accept=_overflow_not_proved,
         owner="lead", tags={"unsafe"}),
]


# spec encoding hygiene (item 9, the lead's parts) ----------------------------------------
def _enum_pipe():
    return spec("h.mode == 'a|b'", state='mode = { type = "enum", values = ["a|b", "c\\\\d", "e"], actionable = true }',
                properties="[[properties]]\nid = \"go-means-ab\"\nclaim = \"implies(decision == 'go', h.mode == 'a|b')\"\n")


def _all_proved(r) -> bool:
    return r.rc == 0 and all(o["status"] == "proved" for o in r.json()["obligations"])


def _collision_refuted(r) -> bool:
    """go is reachable (a_b.c = 0.6, a.b_c = 0.1): `decision != 'go'` must be refuted, which
    it cannot be if the two names are one solver variable."""
    if clean_error(r):
        return True
    return r.rc == 1 and [o["status"] for o in r.json()["obligations"] if o["id"] == "never-go"] == ["refuted"]


def _collide():
    text = spec("a_b.c >= 0.5 and a.b_c <= 0.2", state="")
    return text.replace("[state.h]", "[state.a_b]\nc = { type = \"real\", range = [0, 1] }\n[state.a]\n"
                        "b_c = { type = \"real\", range = [0, 1] }\n\n[state.h]")


HYGIENE = [
    Bomb("enum values with | and \\", "spec hygiene", "9",
         load_bomb(_enum_pipe, "prove", "--no-certificates", "--json"), accept=_all_proved, owner="lead"),
    Bomb("names colliding after mangling", "spec hygiene", "9",
         load_bomb(lambda: _collide() + "[[properties]]\nid = \"never-go\"\nclaim = \"decision != 'go'\"\n",
                   "prove", "--no-certificates", "--json"), accept=_collision_refuted),
    Bomb("name with a newline", "spec hygiene", "9",
         load_bomb(lambda: spec("h.x >= 0").replace("[state.h]\n", '[state.h]\n"x2\\n" = { type = "bool" }\n')),
         accept=clean_error, owner="lead"),
    Bomb("nominal = {}", "spec hygiene", "9",
         load_bomb(lambda: spec("h.x >= 0").replace('nominal = "go"', "nominal = {}")), accept=clean_error,
         owner="lead"),
    Bomb("type = complex on a parameter", "spec hygiene", "9",
         load_bomb(lambda: _param('{ value = 1.0, type = "complex" }')), accept=clean_error, owner="lead"),
]


# dialogue numbers (item 8: the dialogue's, issue 14) ---------------------------------------
ASK_STATE = {"human.x": 3.0, "human.y": 0.5, "human.side": "front", "human.guiding": False, "robot.x": 0.0,
             "robot.y": 0.0, "robot.speed": 0.5, "robot.load": 200.0, "env.visibility": 0.9,
             "env.occluder": "none", "env.occluder_zone": "none", "env.occluder_near": "none"}


def _ask(question: str):
    def make(folder: Path):
        s = _write(folder, "s.json", json.dumps(ASK_STATE))
        return ["ask", CONSTRUCTION, "--state", s, question, "--json"]
    return make


def _heard(var: str, value: float):
    """The what-if moved `var` to exactly `value`, or did not guess (refused / asked back)."""
    def accept(r) -> bool:
        if r.rc == 2 and clean_error(r):
            return True
        if r.rc != 0:
            return False
        a = r.json()
        changes = a.get("changes") or {}
        if not changes:
            return a.get("refused") is not None or a["intent"] in ("clarify", "unknown")
        return var in changes and changes[var]["to"] == value
    return accept


def _refused(r) -> bool:
    if r.rc != 0:
        return clean_error(r)
    a = r.json()
    return not a.get("changes") or a.get("refused") is not None


DIALOGUE = [
    Bomb("what if visibility were 1e-3?", "dialogue numbers", "8", _ask("what if visibility were 1e-3?"),
         accept=_heard("env.visibility", 0.001), owner="dialogue"),
    Bomb("step back 1e308 m", "dialogue numbers", "8", _ask("what if I step back 1e308 m?"),
         accept=_refused, owner="dialogue"),
    Bomb("x = 3e1", "dialogue numbers", "8", _ask("what if human.x = 3e1?"),
         accept=_heard("human.x", 30.0), owner="dialogue"),
]


# readings, traces and the CLI (items 3, 5, 7, 9: ours) ------------------------------------
def _state_literal(folder: Path, literal: str, command=("decide",)):
    text = json.dumps({"human.x": 0, "env.visibility": 0.9}).replace('"human.x": 0', f'"human.x": {literal}')
    s = _write(folder, "s.json", text)
    return [command[0], CONSTRUCTION, *command[1:], "--state", s]


def _trace_with(folder: Path, line: str):
    from certexplain.trace import FORMAT
    header = json.dumps({"format": FORMAT, "envelope": "construction-beam-transport", "version": "1.0.0",
                         "digest": _digest()})
    return _write(folder, "t.jsonl", header + "\n" + line + "\n")


def _digest():
    from certexplain import load
    return load(CONSTRUCTION).digest


OURS = [
    Bomb("reading of 400 digits", "readings", "5", lambda f: _state_literal(f, "9" * 400, ("why",))),
    Bomb("reading of 4,301 digits", "readings", "5",
         lambda f: _state_literal(f, "9" * 4301, ("counterfactual", "--target", "continue"))),
    Bomb("100,000 nested [", "readings", "5", lambda f: _state_literal(f, "[" * 100_000 + "]" * 100_000),
         accept=clean_error),
    Bomb("state file of 17 MB", "readings", "5",
         lambda f: ["decide", CONSTRUCTION, "--state", _write(f, "s.json", b"{" + b" " * (17 * 2**20) + b"}")],
         accept=clean_error),
    Bomb("trace line of 17 MB", "traces", "7",
         lambda f: ["ask", CONSTRUCTION, "--trace", _trace_with(f, '{"t": 0, "x": "' + "a" * (17 * 2**20) + '"}'),
                    "why?"], accept=clean_error),
    Bomb("trace record nesting bomb", "traces", "7",
         lambda f: ["ask", CONSTRUCTION, "--trace", _trace_with(f, "[" * 100_000), "why?"]),
    Bomb("simulate over a user's file", "traces", "3",
         lambda f: ["simulate", CONSTRUCTION, SCENARIO, "--trace", _write(f, "notes.txt", "mine\n")],
         accept=lambda r: clean_error(r) and "not a certexplain trace" in r.err),
    Bomb("--timeout 1e999", "cli misuse", "9",
         lambda f: ["check", CONSTRUCTION, "--timeout", "1e999"], accept=clean_error),
    Bomb("plot --out into a missing folder", "cli misuse", "9",
         lambda f: ["plot", _trace_with(f, ""), "--out", f / "no" / "x.png"], accept=clean_error),
]

ALL = LOADER + SOLVER + CLAIMS + HYGIENE + DIALOGUE + OURS
