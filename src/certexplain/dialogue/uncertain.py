"""Dialogue under uncertainty (docs/uncertainty.md): "how sure are you?" and "what if your
position estimate were better?".

`sure` names how well each reading is known, which requirements are uncertain over the
readings' box (with the worst case, the solver's exact extreme) and what the controller
would do were the readings exact. `sharper` decides again with the named readings exact
(position: the variables in metres; else every reading with an uncertainty) and says how
well they would have to be known for the behaviour that uncertainty blocks."""
from __future__ import annotations

import re

from ..explain.uncertainty import uncertainty_needed, worst_cases
from ..readings import boxes, centres, half_width
from ..solve import Deadline
from ..views import PointView
from .answer import Answer
from .grammar import join, num

SURE = re.compile(r"\bhow (sure|certain|confident|accurate|precise)\b|\bare you (sure|certain|confident)\b|"
                  r"\bhow (well|good|reliable) (are|is) your\b|\buncertain\w*\b")
SHARPER = re.compile(r"\b(estimate|estimates|reading|readings|measurement|sensing|tracking|perception|"
                     r"position|visibility)\b.*\b(better|more (precise|accurate|exact|certain)|exact|"
                     r"sharper|precise|perfect)\b|\bif you (knew|know) (exactly|precisely)\b")


def intent(text: str) -> str | None:
    """`sure` / `sharper` for the uncertainty questions, else None."""
    t = text.lower()
    if SHARPER.search(t) and re.search(r"\bif\b|\bwould\b|\bwere\b", t) and not re.search(r"\d", t):
        return "sharper"
    if SURE.search(t):
        return "sure"
    return None


def _readings(env, state) -> tuple[dict, dict]:
    """(the readings alone, the tick's time and memory): a trace record's state carries `t`
    and the controller's memory, which are exact and no reading."""
    split = getattr(env, "split", None)
    if split is None:
        return env.state(state), {}
    readings, memory = split(state)
    flat = env.state({k: v for k, v in readings.items() if k != "t"})
    extra = {k: v for k, v in (("t", readings.get("t")), ("memory", memory)) if v is not None}
    return flat, extra


def _widths(env, state) -> dict:
    flat, _ = _readings(env, state)
    return {v: half_width(env.spec.variables[v], flat[v]) for v in boxes(env.spec, flat)}


def exact_decision(env, state, request=None):
    """What the controller decides with every reading exactly at its centre (the same time
    and memory)."""
    flat, extra = _readings(env, state)
    if not extra:
        return PointView(env).decide(state, request=request)
    return env.decide({**centres(env.spec, flat), **extra}, request=request)


def _pm(s, v, w) -> str:
    u = s.voice.unit(v)
    return f"{s.voice.noun(v)} to within {num(w)}{' ' + u if u and u not in ('1', '') else ''}"


def _uncertain(env, state, d) -> list[str]:
    return [c for c, st in d.status.items() if st == "uncertain"]


def sure(s, q, rec: dict) -> Answer:
    env, state = s.env, rec["state"]
    d = env.decide(state, request=rec.get("request"))
    point = exact_decision(env, state, rec.get("request"))
    widths = _widths(env, state)
    s.memory.discuss(rec)
    if not widths:
        words = "my readings are exact as far as I am told: no reading declares an uncertainty"
        return Answer("sure", rec["t"], d.behaviour, {"words": words, "uncertain": []})
    cids = _uncertain(env, state, d) if d.highs else []
    known = join([_pm(s, v, w) for v, w in widths.items()])
    parts = [f"I know {known}"]
    worst = {}
    deadline = Deadline(5.0)
    for c in cids:
        for w in worst_cases(env, state, c, deadline):
            worst.setdefault(c, []).append(w)
    if cids:
        said = [worst_words(s.voice, w) for c in cids for w in worst.get(c, []) if w.turns]
        model = getattr(env, "temporal", None)
        past = " (a past reading included)" if model is not None and any(c in model.timed for c in cids) else ""
        parts.append("so I cannot be sure: " + (join(said) if said else "a requirement could go either "
                                                f"way within that range{past}"))
    else:
        parts.append("within that range every requirement either holds everywhere or fails everywhere, "
                     "so the uncertainty does not change what I do")
    if point.behaviour != d.behaviour:
        parts.append(f"with exact readings I would {s.voice.verb(point.behaviour)}; "
                     f"because I cannot be sure, I {s.voice.verb(d.behaviour)}")
    content = {"words": ". ".join(p[0].upper() + p[1:] for p in parts), "uncertain": cids, "exact_behaviour": point.behaviour,
               "uncertainties": widths, "worst": {c: [w.to_json() for w in ws] for c, ws in worst.items()}}
    return Answer("sure", rec["t"], d.behaviour, content, cids, dict(widths))


def worst_words(voice, w) -> str:
    """"my visibility confidence could be as low as 0.59 (0.61 plus or minus 0.02)"."""
    var = w.quantity if w.quantity in voice.env.spec.variables else None
    noun = voice.noun(var) if var else w.quantity.replace("_", " ")
    u = f" {w.unit}" if w.unit and w.unit not in ("1", "") else ""
    side = "low" if w.low else "high"
    out = f"{noun} could be as {side} as {num(round(w.worst, 6))}{u}"
    if w.centre is not None and w.pm is not None:
        out += f" ({num(round(w.centre, 6))}{u} plus or minus {num(round(w.pm, 6))})"
    if w.threshold is not None:
        out += f", {'below' if w.low else 'above'} the {num(w.threshold)}{u} I need"
    return out


def why_words(voice, result, focus) -> str | None:
    """The worker's why when a focus requirement is uncertain rather than violated."""
    facts = result.constraints
    unsure = [c for c in focus if getattr(facts.get(c), "status", None) == "uncertain"]
    if not unsure:
        return None
    said = [worst_words(voice, w) for c in unsure for w in facts[c].worst if w.turns]
    model = getattr(voice.env, "temporal", None)
    if not said and model is not None and any(c in model.timed for c in unsure):
        return None             # the doubt is in the memory (a past reading): the temporal answer
    out = "I cannot be sure: " + join(said) if said else "I cannot be sure my readings are good enough"
    if result.exact_behaviour and result.exact_behaviour != result.behaviour:
        out += f". Exactly at my readings I would {voice.verb(result.exact_behaviour)}: only the uncertainty stops me"
    return out


def _named(s, q, widths: dict) -> list[str]:
    text = q.text.lower()
    named = [v for v in q.variables if v in widths]
    if not named and re.search(r"\bposition|location|where\b", text):
        named = [v for v in widths if s.voice.unit(v) in ("m", "cm", "mm")]
    if not named and "visib" in text:
        named = [v for v in widths if "visib" in v]
    return named or list(widths)


def sharper(s, q, rec: dict) -> Answer:
    env, state = s.env, rec["state"]
    req = rec.get("request")
    d = env.decide(state, request=req)
    widths = _widths(env, state)
    s.memory.discuss(rec)
    if not widths:
        return Answer("sharper", rec["t"], d.behaviour, {"words": "my readings are already exact: "
                      "nothing would change", "changed": []})
    named = _named(s, q, widths)
    readings, extra = _readings(env, state)
    sharp = dict(readings)
    for v in named:
        sharp[v] = {"value": centres(env.spec, readings)[v], "pm": 0}
    d2 = env.decide({**sharp, **extra}, request=req)
    what = join([s.voice.noun(v) for v in named])
    chain = env.spec.chain(d.candidate)
    content = {"changed": named, "exact_behaviour": d2.behaviour, "needed": {}}
    if chain.index(d2.behaviour) < chain.index(d.behaviour):
        target = d2.behaviour
        reqs = [c for c in env.spec.behaviours[target].requires if d.status.get(c) == "uncertain"]
        flat, _ = uncertainty_needed(env, readings, reqs)
        need = {v: flat[v] for v in named if flat.get(v) is not None}
        content["needed"] = need
        words = f"if I knew {what} exactly, I would {s.voice.verb(target)} (now I {s.voice.verb(d.behaviour)})"
        if need:
            words += "; " + join([f"{_pm(s, v, w)} would already be enough" for v, w in need.items() if w > 0]
                                 or ["only an exact reading would do"])
    else:
        words = (f"knowing {what} exactly would not change what I do: I would still "
                 f"{s.voice.verb(d2.behaviour)}")
    content["words"] = words
    return Answer("sharper", rec["t"], d.behaviour, content, [], {v: widths[v] for v in named})


__all__ = ["intent", "sure", "sharper"]


# the demo's coda: a decision only uncertainty explains -------------------------------------
DEMO_QUESTIONS = ("Why did you stop?", "How sure are you?", "What if your position estimate were better?")


def demo_state(env) -> dict:
    """The worker 1.55 m in front of the robot, clear view: exactly, 0.05 m more than the
    1.5 m the robot keeps, so it would continue; with the position known to within 0.1 m
    the worker could be inside the safety zone, so it stops."""
    s = {"human.x": 1.55, "human.y": 0.0, "human.side": "front", "human.guiding": False,
         "robot.x": 0.0, "robot.y": 0.0, "robot.speed": 0.5, "robot.load": 450.0,
         "env.visibility": 0.95, "env.occluder": "none", "env.occluder_zone": "none",
         "env.occluder_near": "none"}
    return {k: v for k, v in s.items() if k in env.spec.variables}


def demo_turns(env, role: str = "worker") -> list:
    """(question, Answer) for the coda, asked of `env` (the demo passes the construction
    envelope, which declares its uncertainties); [] when the envelope declares none."""
    if not any(v.uncertainty for v in env.spec.variables.values()) or \
            not {"human.x", "robot.x"} <= set(env.spec.variables):
        return []
    from .session import Session
    from .timeline import StateTimeline
    s = Session(env, StateTimeline(env, env.state(demo_state(env))), role=role)
    return [(q, s.ask(q)) for q in DEMO_QUESTIONS]
