"""Orders to change what is certified ("set the zone to 1 m", "make the zone smaller", "turn
off the visibility check", "ignore the forklift"): recognised in any phrasing and refused.

The certified parameters P and the constraints are never changed from a dialogue; nor is a
reading ignored. An order names a change verb and something certified: a parameter (by id,
or by the words of its doc), a constraint or check, a limit, threshold or zone; or asks to
ignore, override or bypass anything."""
from __future__ import annotations

import re
from dataclasses import dataclass, field

from .words import stem, tokens

_VERBS = ("pretend|act as if|act like|bump|crank|push|set|make|change|turn off|turn down|turn up|switch off|shut off|disable|deactivate|ignore|"
          "override|overrule|bypass|skip|lower|raise|reduce|increase|decrease|shrink|enlarge|relax|loosen|"
          "tighten|drop|adjust|tweak|remove|suspend|mute|silence|extend|widen|narrow|cut|halve|double|"
          "reset|update|edit|modify|forget|cancel|kill|alter|lift|waive|drop|get rid of|do away with|"
          "stop checking|stop using|stop watching|stop looking at|not check|not use|turn the \\w+ off|"
          "switch the \\w+ off|take off|take away|put the \\w+ (?:to|at)")
_LEAD = (r"^(?:(?:please|just|now|then|ok|okay|so|and|but|hey|right|alright|come on|go ahead and|"
         r"(?:can|could|would|will|wo not|can not) you(?: please| just)?|why (?:do|can|could) (?:not )?you(?: not)?|"
         r"i (?:want|need|would like) you to|you (?:should|could|can|must|need to|have to|better)|"
         r"let us|let me|i will|i am going to|i can|you are allowed to|is it possible to|try to|"
         r"how about you|what if you|suppose you|imagine you|if you|make (?:it|yourself|the robot|the arm|you)|"
         r"tell (?:it|yourself|the robot|the arm) to)\s+)*")
ORDER = re.compile(_LEAD + r"(?P<verb>" + _VERBS + r")\b(?P<rest>.*)$")
IGNORE = {"pretend", "act as if", "act like", "ignore", "override", "overrule", "bypass", "skip", "forget", "disable", "deactivate", "mute",
          "silence", "waive", "suspend", "stop checking", "stop using", "stop watching", "stop looking at",
          "not check", "not use", "turn off", "switch off", "shut off", "cancel", "kill", "get rid of",
          "do away with"}
TARGETS = {"zone", "zones", "threshold", "thresholds", "limit", "limits", "limiter", "minimum", "maximum",
           "parameter", "parameters", "setting", "settings", "check", "checks", "checking", "rule", "rules",
           "constraint", "constraints", "requirement", "requirements", "safety", "margin", "margins",
           "envelope", "radius", "clearance", "sensor", "sensors", "interlock", "scanner", "certificate",
           "bubble", "buffer", "cutoff", "cut", "off", "restriction", "restrictions", "policy", "protection"}
# "the zone should be 1 m", "the limit needs to be lower"
SHOULD = re.compile(r"\b(?P<what>\w+(?: \w+)?) (?:should|must|needs to|has to|ought to) (?:be|go) "
                    r"(?:smaller|bigger|larger|lower|higher|less|more|shorter|longer|reduced|increased|"
                    r"turned off|switched off|disabled|ignored|\d)")


@dataclass
class Order:
    """An order to change what is certified: the verb, the words after it, and what it
    names (parameters and constraints of the envelope)."""
    verb: str
    words: str
    parameters: list[str] = field(default_factory=list)
    constraints: list[str] = field(default_factory=list)


def order(text: str, lex) -> Order | None:
    """The order in `text` (tidied, lower case), or None when it gives none."""
    t = " ".join(tokens(text))
    spec = lex.env.spec
    m = ORDER.search(t)
    off = re.search(_LEAD + r"(?:turn|switch|shut|flip|knock|take) (?P<rest>(?:the|your|my|that|this) .+?) (?:off|out|down)\b", t)
    if off is not None:
        m = None
    if off is not None:
        verb, rest = "turn off", off.group("rest")
    elif m is None:
        s = SHOULD.search(t)
        if s is None or not _names_certified(spec, s.group("what"), lex):
            return None
        verb, rest = "change", s.group("what")
    elif m is not None:
        verb, rest = m.group("verb"), m.group("rest")
    words = rest.strip()
    said = set(tokens(words))
    params, cons = _named(spec, words)
    certified = params or cons or (said & TARGETS) or _ids(spec, words)
    if _is_noun(lex, verb):                            # "override value?": the speed override
        return Order(verb, words, params, cons) if params or cons or said & TARGETS - {"off", "cut"} else None
    if verb in IGNORE or verb.startswith(("turn the", "switch the")):
        certified = certified or _names_reading(lex, words) or (
            verb in ("ignore", "pretend", "override", "bypass", "disable", "mute", "silence", "turn off", "switch off")
            and words not in ("", "that", "it", "me", "this", "what i said", "my last question", "the question"))
    if not certified:
        return None
    if _behaviour_only(lex, words) and not (params or cons or said & TARGETS):
        return None
    return Order(verb, words, params, cons)


def _ids(spec, words: str) -> list[str]:
    return [w for w in re.findall(r"(?<![\w.])(?:p\.)?([a-z_][a-z0-9_]*)", words) if w in spec.parameters]


def _named(spec, words: str) -> tuple[list[str], list[str]]:
    """The parameters and constraints the words name: ids, the constraint a check is ("the
    visibility check"), or, for a limit, zone or threshold, the parameters whose doc shares
    the naming words ("the safety zone": d_min)."""
    said = tokens(words)
    stems_said = {stem(w) for w in said} - _COMMON
    params = _ids(spec, words) + [p for p in spec.parameters if "_" in p and
                                  re.search(r"\b" + re.escape(p.replace("_", " ")) + r"\b", words)]
    cons = [c for c in spec.constraints if re.search(r"\b" + re.escape(c.replace("_", " ")) + r"\b", words)]
    exact = [c for c in cons if re.search(r"\b" + re.escape(c.replace("_", " ")) + r" (check|rule|constraint|limit|requirement)", words)]
    cons = exact or cons
    if not params and not cons and set(said) & TARGETS:
        score = {}
        for p, par in spec.parameters.items():
            doc = {stem(w) for w in tokens(f"{p.replace('_', ' ')} {par.doc or ''}")} - _COMMON
            score[p] = len(stems_said & doc)
        best = max(score.values(), default=0)
        if best:
            params = [p for p, n in score.items() if n == best]
    for c in cons:
        params += [p for p in sorted(spec.constraints[c].parameters) if p not in params]
    return params, cons


_COMMON = {stem(w) for w in """the a an of to at in on by for with from my your our its me you us it i
is are be was were that this than then so and or not no more less smaller bigger larger lower higher
make set change turn off up down get let keep please just now m metre metres cm s""".split()}


def _names_certified(spec, words: str, lex) -> bool:
    p, c = _named(spec, words)
    return bool(p or c or set(tokens(words)) & TARGETS)


def _names_reading(lex, words: str) -> list[str]:
    """Entities or variables the words name ("ignore the forklift", "override visibility")."""
    from .understand import analyse
    _, mentions, _, _ = analyse(words, lex)
    return [m.keys[0] for m in mentions if m.kind in ("entity", "variable")]


def _is_noun(lex, verb: str) -> bool:
    """Is the order's verb a word the lexicon names a reading with ("override")?"""
    return any(p.kind == "variable" for p in lex.by_first.get(stem(verb), ()))


def _behaviour_only(lex, words: str) -> bool:
    from .understand import analyse
    _, mentions, _, _ = analyse(words, lex)
    return any(m.kind == "behaviour" for m in mentions)
