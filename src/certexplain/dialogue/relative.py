"""Changes said relative to the reading at the asked time: "twice as far", "half a metre
closer", "visibility 0.1 higher", "if the visibility doubled", "dropped by 0.2"; and changes
named without an amount ("if visibility dropped"), which are asked back, never guessed."""
from __future__ import annotations

import re
from dataclasses import dataclass

from .steps import Mention, Step
from .words import Quantity

FACTORS = {"twice": 2.0, "double": 2.0, "doubled": 2.0, "thrice": 3.0, "triple": 3.0, "tripled": 3.0,
           "half": 0.5, "halved": 0.5, "halve": 0.5}
UP = {"higher", "more", "greater", "bigger", "larger", "better", "up", "increased", "increase", "rose",
      "raised", "improved", "longer", "further", "farther"}
DOWN = {"lower", "less", "smaller", "worse", "down", "decreased", "decrease", "dropped", "drop", "fell",
        "reduced", "lowered", "shorter", "dipped", "sank", "degraded"}
CHANGED = re.compile(r"\b(dropped|drops|drop|fell|falls|rose|rises|increased|increases|decreased|decreases|"
                     r"went (up|down)|goes (up|down)|improved|improves|got (worse|better|lower|higher)|"
                     r"gets (worse|better|lower|higher)|degraded|dipped|were (lower|higher|worse|better)|"
                     r"was (lower|higher|worse|better)|is (lower|higher|worse|better))\b")


@dataclass
class Same:
    """A reading said to stay as it is ("visibility stayed the same"): no change."""
    variable: str


SAME = re.compile(r"^(stayed|stays|stay|remained|remains|remain|is|were|was|kept|keeps|held|holds) ?(still )?"
                  r"(the same|unchanged|as it is|as it was|where it is|where it was|constant|steady)\b")


@dataclass
class Vague:
    """A change named without an amount: which reading, and the words."""
    variable: str | None
    words: str


def _factor(words: list[str], i: int) -> float | None:
    w = words[i]
    if w in FACTORS:
        return FACTORS[w]
    if w == "times" and i > 0:
        try:
            return float({"two": 2, "three": 3, "four": 4, "ten": 10}.get(words[i - 1], words[i - 1]))
        except ValueError:
            return None
    return None


def relative(lex, toks: list[str], mentions: list[Mention], qty: list[Quantity]) -> list[Step] | Vague | Same | None:
    """The relative changes of one clause, a Vague change, a reading that stays the same, or
    None (nothing relative said)."""
    from .steps import ASSIGN_WORDS
    mentions = [m for m in mentions if not (m.kind == "entity" and "=" in m.keys[0] and m.end - m.start == 1
                                            and toks[m.start] in ASSIGN_WORDS)]     # "dropped back to 0.5"
    plain = " ".join(toks)
    variables = [m for m in mentions if m.kind == "variable"]
    moves = [m for m in mentions if m.kind == "action" and lex.actions[m.keys[0]].move is not None]
    movable = any(a.move is not None for a in lex.actions.values())
    mover_distance = _distance_names(lex)
    # "twice as far (away)", "half as far", "three times as far", "double the distance"
    m = re.search(r"\b(twice|double|doubled|thrice|triple|tripled|half|halve|halved|(?:\w+) times) (as )?"
                  r"(far|distant|much distance|the distance|the gap|away)\b", plain)
    dist_var = next((v for v in variables if v.keys[0] in mover_distance), None)
    if m and movable and not moves:
        f = _factor(toks, _index(toks, plain, m.start(1) + len(m.group(1)) - 1))
        if f is not None:
            return [Step(var="distance", scale=f)]
    m = re.search(r"\b(twice|double|thrice|triple|(?:\w+) times) as (close|near)\b", plain)
    if m and movable and not moves:
        f = _factor(toks, _index(toks, plain, m.start(1) + len(m.group(1)) - 1))
        if f:
            return [Step(var="distance", scale=1.0 / f)]
    if dist_var is not None and not moves:
        f = next((FACTORS[w] for w in toks[dist_var.end:] if w in ("doubled", "halved", "tripled")), None)
        if f is not None:
            return [Step(var="distance", scale=f)]
    # "1 m closer", "half a metre further away" (no move action: the worker's distance)
    if movable and not moves:
        for q in qty:
            after = toks[q.end:q.end + 2]
            if q.unit == "m" and after and after[0] in ("closer", "nearer"):
                return [Step(var="distance", delta=-q.value)]
            if q.unit == "m" and after and after[0] in ("further", "farther", "more") and \
                    (after[0] != "more" or after[1:2] in (["away"], ["back"])):
                return [Step(var="distance", delta=q.value)]
    out: list[Step] = []
    for v in variables:
        key = v.keys[0]
        var = lex.env.spec.variables.get(key)
        numeric = key in mover_distance or (var is not None and var.type.kind in ("real", "int"))
        if not numeric:
            continue
        name = "distance" if key in mover_distance and movable else key
        scope = _scope(toks, v, mentions)
        words = toks[v.end:scope]
        f = next((FACTORS[w] for w in words if w in ("doubled", "halved", "tripled")), None)
        if f is None:
            mm = re.search(r"\b(twice|half) as (high|much|big|large|good|low)\b|\b(double|half) (what it is|of what it is)\b",
                           " ".join(words))
            if mm:
                f = 2.0 if (mm.group(1) or mm.group(3)) in ("twice", "double") else 0.5
        if f is not None:
            out.append(Step(var=name, options=(key,) if name == key else (), scale=f))
            continue
        q = next((x for x in qty if v.end <= x.start < scope), None)
        if q is not None:
            before = toks[max(v.end, q.start - 1):q.start]
            after = toks[q.end:q.end + 1]
            sign = None
            if after and after[0] in UP:
                sign = 1.0
            elif after and after[0] in DOWN:
                sign = -1.0
            elif before == ["by"]:
                verb = " ".join(toks[v.end:q.start])
                sign = -1.0 if any(w in DOWN for w in verb.split()) else 1.0 if any(w in UP for w in verb.split()) else None
            if sign is not None:
                out.append(Step(var=name, options=(key,) if name == key else (), delta=sign * q.value))
            continue
        if SAME.search(" ".join(words)):
            return Same(key)
        if CHANGED.search(" ".join(words[:4])):
            return Vague(key, " ".join(toks[v.start:scope]))
    return out or None


def _index(toks: list[str], plain: str, char: int) -> int:
    """The token index of the character offset `char` in " ".join(toks)."""
    return plain[:char + 1].count(" ")


def _scope(toks, v: Mention, mentions: list[Mention]) -> int:
    """Where what is said about a variable ends: at the next mention, or the clause's end."""
    nxt = [m.start for m in mentions if m.start >= v.end]
    return min(nxt) if nxt else len(toks)


def _distance_names(lex) -> set[str]:
    """The definitions that are the distance a move action changes ("separation")."""
    spec = lex.env.spec
    out = set()
    for a in lex.actions.values():
        if a.move is None:
            continue
        pts = {x for x in (*a.move, *a.anchor) if isinstance(x, str)}
        for d, expr in spec.defines.items():
            reads = {n.value for n in _nodes(expr) if n.op == "var"}
            if reads and reads <= pts | {p.replace("[*]", "") for p in pts}:
                out.add(d)
    return out


def _nodes(expr):
    from ..ir.walk import iter_nodes
    return iter_nodes(expr)
