"""What can be asked, in an envelope's own words (for `unknown` answers and ask-backs), and
the words of a question that name nothing the envelope knows ("fly" in "why not fly?")."""
from __future__ import annotations

from .grammar import num
from .words import normalise, quantities, stem, tokens

_CUE_WORDS = set("""why not no do does did you i we it can could would will should may might must is are
was were be been being the a an to what how come still only instead now then so and but please just
ever yet mode anymore there that this me us my your let right take need needed get make able allowed
permitted possible ok okay safe from stop stopping stops prevent prevents preventing keep keeping
block blocking blocks hold holding holds ? ! . = either again also too already yourself if about
suppose imagine happen happens instead more further one another say moving going driving working
carrying running travelling traveling rolling motion anything anymore doing""".split())


def unnamed(lex, q) -> str | None:
    """The words a why-not names that are no behaviour, entity, variable or action of the
    envelope ("fly" in "why not fly?"), or None when nothing is left over ("why not?")."""
    from .understand import _AT, _match        # (understand imports nothing from here)
    toks = tokens(_AT.sub(" ", normalise(q.text)))
    spans = [(m.start, m.end) for m in _match(lex, [stem(t) for t in toks])]
    spans += [(x.start, x.end) for x in quantities(toks)]
    left = [t for i, t in enumerate(toks) if t not in _CUE_WORDS and not any(a <= i < b for a, b in spans)]
    return " ".join(left) or None


def example_what_if(s) -> str:
    """A what-if this envelope understands, for a hint."""
    lex = s.lex
    a = next(iter(lex.actions.values()), None)
    if a is not None:
        return f"\"what if I {a.words[0]}{' 1 m' if a.move else ''}?\""
    v = next((v for v, var in lex.env.spec.variables.items() if var.actionable and var.type.kind == "real"), None)
    if v is None:
        return "\"what if ... = ...?\""
    return f"\"what if {lex.variable_name(v)} = {num(float(lex.env.spec.variables[v].range[1]))}?\""


def examples(s, rec: dict) -> list[str]:
    """What can be asked, in this envelope's own words."""
    voice, lex = s.voice, s.lex
    b = rec["behaviour"]
    other = next((x for x in lex.env.spec.behaviours if x != b), b)
    ent = next((e for e in lex.entities.values() if e.words), next(iter(lex.entities.values()), None))
    out = [f"\"Why did you {voice.verb(b)}?\"", f"\"Why didn't you {voice.verb(other)}?\"",
           f"\"What if ...?\", for example {example_what_if(s)}"]
    if ent is not None:
        out.append(f"\"Was it {ent.name}?\"")
    out += ["\"Do it.\" (after a what-if that works)", "\"What are you doing?\""]
    return out
