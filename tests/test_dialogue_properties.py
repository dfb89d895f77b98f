"""Property tests: envelopes generated with random groups, behaviour names, variable types and
`says` styles (instructions, statements, bare conditions, none), with or without a lexicon;
every worker answer to a round of questions is one clean sentence (tests/dialogue_checks.py):
no placeholder, no "I need you to" before a statement, no bare True/False, no ids, no failed turn."""
from __future__ import annotations

import re

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import certexplain
from certexplain.dialogue import Session, StateTimeline
from certexplain.errors import QueryError
from certexplain.loader import load_text
from certexplain.testing import states
from dialogue_checks import problems

BEHAVIOURS = ["palletizing", "full_speed", "run", "conveying", "continue", "wrap", "dock", "teach",
              "reduced_speed", "slow", "hold_position", "manual_follow", "charging", "idle"]
TERMINALS = ["safe_stop", "stop", "protective_stop", "halt", "e_stop"]
GROUPS = ["human", "robot", "env", "cell", "operator", "pendant", "task"]
NAMES = ["gate", "curtain", "load", "door", "key", "beam", "zone", "level", "light", "mode", "side"]
# says per style; {P} and {V} become the constraint's parameter and reading
SAYS = {
    "instruction": ["keep {P} away from me (you are {V} away)", "stay outside the cell", "close the {n}",
                    "do not enter the {n} area", "please hold the {n}", "never reach through the {n}",
                    "be at least {P} from me", "step back from the {n}"],
    "statement": ["the {n} must be closed", "both {n}s must be clear",
                  "my {n} reading must be at least {P} (it is {V})", "nobody may be within {P} of me",
                  "the operator must hold the {n}", "I must see the {n} clearly", "you must stay behind the {n}",
                  "the {n} is required to be at most {P} (now {V})"],
    "condition": ["{n} closed", "{n} value at least {P} (now {V})", "effective {n} speed at most {P}",
                  "{n} clear"],
    "none": [None],
}
UNITS = ["m", "m/s", "1", "%", None]


@st.composite
def envelopes(draw):
    """(TOML text, {constraint: style}) of a small random envelope."""
    groups = draw(st.lists(st.sampled_from(GROUPS), min_size=1, max_size=3, unique=True))
    names = iter(draw(st.permutations(NAMES)))
    variables = {}
    for _ in range(draw(st.integers(2, 5))):
        g, n = draw(st.sampled_from(groups)), next(names)
        kind = draw(st.sampled_from(["real", "real", "bool", "enum", "int"]))
        variables[f"{g}.{n}"] = kind, draw(st.sampled_from(UNITS)) if kind in ("real", "int") else None, \
            draw(st.lists(st.sampled_from(["none", "left", "right", "teach", "automatic", "zone_b"]),
                          min_size=2, max_size=4, unique=True)) if kind == "enum" else None, draw(st.booleans())
    lines = ["[envelope]", 'id = "generated"', 'version = "0.1.0"', "", "[parameters]"]
    cons, styles = [], {}
    for i, (v, (kind, unit, values, _)) in enumerate(variables.items()):
        cid = f"{v.split('.')[1]}_ok" if i % 2 == 0 else f"check_{v.split('.')[1]}"
        if kind in ("real", "int"):
            hi = 100 if unit == "%" else 10
            p = draw(st.integers(1, hi - 1))
            lines.append(f'p_{cid} = {{ value = {p}, ' + (f'unit = "{unit}", ' if unit else "") + 'doc = "a limit" }')
            op = draw(st.sampled_from([">=", "<="]))
            holds = f"{v} {op} P.p_{cid}"
        elif kind == "bool":
            holds = draw(st.sampled_from([v, f"not {v}"]))
        else:
            holds = f"{v} {draw(st.sampled_from(['==', '!=']))} '{draw(st.sampled_from(values))}'"
        style = draw(st.sampled_from(list(SAYS)))
        says = draw(st.sampled_from(SAYS[style]))
        if says is not None:
            u = f" {unit}" if unit not in (None, "1") else ""
            says = says.replace("{n}", v.split(".")[1]).replace(
                "{P}", f"{{P.p_{cid}}}{u}" if kind in ("real", "int") else "the limit").replace(
                "{V}", f"{{{v}}}{u}")
        styles[cid] = style
        cons.append((cid, holds, says))
    lines.append("")
    groups = [g for g in groups if any(v.split(".")[0] == g for v in variables)]
    for g in groups:
        lines.append(f"[state.{g}]")
        for v, (kind, unit, values, act) in variables.items():
            if v.split(".")[0] != g:
                continue
            spec = {"real": 'type = "real", range = [0, {hi}]', "int": 'type = "int", range = [0, {hi}]',
                    "bool": 'type = "bool"', "enum": 'type = "enum", values = [{vals}]'}[kind]
            spec = spec.format(hi=100 if unit == "%" else 10, vals=", ".join(f'"{x}"' for x in values or []))
            if unit:
                spec += f', unit = "{unit}"'
            spec += f", actionable = {'true' if act else 'false'}"
            lines.append(f"{v.split('.')[1]} = {{ {spec} }}")
        lines.append("")
    for cid, holds, says in cons:
        lines += [f"[constraints.{cid}]", f'holds = "{holds}"'] + ([f'says = "{says}"'] if says else []) + [""]
    chain = draw(st.lists(st.sampled_from(BEHAVIOURS), min_size=1, max_size=3, unique=True))
    terminal = draw(st.sampled_from(TERMINALS))
    ids = [c for c, _, _ in cons]
    lines.append("[behaviours]")
    for i, b in enumerate(chain):
        req = draw(st.lists(st.sampled_from(ids), min_size=1, max_size=len(ids), unique=True))
        nxt = chain[i + 1] if i + 1 < len(chain) else terminal
        lines.append(f'{b} = {{ requires = [{", ".join(repr(r).replace(chr(39), chr(34)) for r in req)}], fallback = "{nxt}" }}')
    lines += [f"{terminal} = {{ requires = [], terminal = true }}", "", "[policy]", f'nominal = "{chain[0]}"', ""]
    if draw(st.booleans()):
        lines += _lexicon(draw, variables, chain + [terminal], groups, styles)
    return "\n".join(lines), styles, chain + [terminal]


def _lexicon(draw, variables, behaviours, groups, styles) -> list[str]:
    out = ["[lexicon.behaviours]"]
    for b in behaviours:
        if draw(st.booleans()):
            forms = draw(st.sampled_from([{}, {"name": b.replace("_", " ") + " mode"},
                                          {"name": b.replace("_", " "), "verb": "switch to " + b.replace("_", " ")},
                                          {"said": "switched to " + b.replace("_", " ")}]))
            extra = "".join(f', {k} = "{x}"' for k, x in forms.items())
            out.append(f'{b} = {{ words = ["{b.replace("_", " ")} please"]{extra} }}')
    out += ["", "[lexicon.entities]"]
    for i, (v, (kind, unit, values, _)) in enumerate(variables.items()):
        n = v.split(".")[1]
        if kind == "bool":
            fact = draw(st.booleans())
            out.append(f'e{i} = {{ name = "the {n} signal", words = ["{n} signal"], facts = {{ "{v}" = {str(fact).lower()} }} }}')
        elif kind == "enum":
            value = draw(st.sampled_from([x for x in values if x != "none"] or values))
            out.append(f'e{i} = {{ name = "the {value.replace("_", " ")}", words = ["{value.replace("_", " ")} {n}"], '
                       f'facts = {{ "{v}" = "{value}" }} }}')
        elif draw(st.booleans()):
            out.append(f'e{i} = {{ name = "a full {n}", words = ["full {n}"], facts = {{ "{v}" = 3 }} }}')
    out += ["", "[lexicon.variables]"]
    for v, (kind, unit, values, _) in variables.items():
        n = v.split(".")[1]
        if kind == "bool" and draw(st.booleans()):
            out.append(f'"{v}" = {{ words = ["{n} flag"], true = "the {n} is on", false = "the {n} is off" }}')
        elif draw(st.booleans()):
            out.append(f'"{v}" = ["{n} reading"]')
    out += ["", "[lexicon.groups]"]
    for g in groups:
        if draw(st.booleans()):
            out.append(f'{g} = "{draw(st.sampled_from(["you", "me", "the"]))}"')
    out += ["", "[lexicon.says]"]
    for cid, style in styles.items():
        if style != "none" and draw(st.booleans()):
            out.append(f'{cid} = "{style}"')
    return out + [""]


def questions(env, voice, rec) -> list[str]:
    spec = env.spec
    b = rec["behaviour"]
    others = [x for x in spec.behaviours if x != b] or [b]
    qs = [f"Why did you {voice.verb(b)}?", "why?", "why?", f"Why didn't you {voice.verb(others[0])}?",
          f"why not {voice.name(others[-1])}?", "what are you doing?", "how far am I?", "how fast are you going?"]
    for v, var in spec.variables.items():
        words = voice.lex.variable_name(v)
        if var.type.kind == "real":
            qs += [f"what if {words} were {var.range[1] / 3:.3g}?", f"what if {words} were 1e-3?",
                   f"what if {words} were {var.range[1] * 5:g}?", f"what is my {words}?"]
        elif var.type.kind == "bool":
            qs.append(f"what if {words} were true?")
        elif var.type.kind == "enum":
            qs.append(f"what if {words} is {var.type.values[-1].replace('_', ' ')}?")
    for e in list(voice.lex.entities.values())[:3]:
        qs += [f"was it {e.name}?", f"what if {e.name} is gone?"]
    first = voice.lex.variable_name(next(iter(spec.variables)))
    qs += [f"what if {first} were 2?", f"could you {voice.verb(spec.nominal)} if {first} were 1?", "do it",
           voice.verb(others[0]), "banana"]
    return qs


_ONE = {"why", "why_not", "what_if", "status", "command", "clarify"}


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(data=st.data())
def test_every_answer_is_a_clean_sentence(data):
    text, styles, _ = data.draw(envelopes())
    env = certexplain.Envelope(load_text(text, "generated.toml"))
    state = data.draw(states(env))
    s = Session(env, StateTimeline(env, state))
    statements = tuple(h for h in (_head(env, c) for c, st_ in styles.items() if st_ in ("statement", "condition")) if h)
    for q in questions(env, s.voice, s.record()):
        try:
            a = s.ask(q)
        except QueryError as e:
            assert not str(e).startswith("I could not answer that ("), (q, str(e), text)
            continue
        one = a.intent in _ONE and "ask_back" not in a.content
        bad = problems(a.text, one_sentence=one, statements=statements)
        assert not bad, (q, a.text, bad, text)
        eng = s.ask(q, role="engineer") if a.intent not in ("command",) else None
        if eng is not None:
            assert "{" not in eng.text and not re.search(r"\b(True|False|None)\b", eng.text), (q, eng.text)


def _head(env, cid: str) -> str:
    """The words a statement's `says` starts with (before its first placeholder)."""
    says = env.spec.constraints[cid].says or ""
    return says.split("{")[0].split("(")[0].strip() if len(says.split("{")[0].split()) >= 2 else ""
