"""Paraphrase tables per intent (including phrasings the lexicon does not list verbatim),
argument extraction, and an envelope without a lexicon."""
from __future__ import annotations

import pytest

from certexplain.dialogue import lexicon_of, understand


@pytest.fixture(scope="module")
def lex(construction):
    return lexicon_of(construction)


WHY = ["Why did you stop?", "why did you stop", "Why have you stopped?", "How come you stopped?",
       "What made you stop?", "why are you pausing?", "Why the pause?", "why?", "How so?",
       "What caused you to slow down?", "Explain why you slowed down", "Why are you going so slowly?",
       "whats the reason you halted?", "Why did you freeze?", "What stopped you?",
       "why have you halted", "Why are you standing still?", "tell me why you stopped", "What happened?"]
WHY_NOT = ["Why didn't you continue lifting?", "Why not continue?", "why can't you keep going?",
           "Why aren't you carrying on?", "What is stopping you from continuing?", "Can you keep going?",
           "Could you continue?", "why won't you proceed", "Why not?", "Is it possible to resume?",
           "what prevents you from moving faster?", "Why are you not in manual mode?",
           "why dont you keep going", "why wouldnt you continue", "Why isnt manual mode possible?",
           "whats blocking you from resuming", "Why no manual follow?", "Why can't we go faster?"]
WHAT_IF = ["What if I step back?", "What if I step back two metres?", "what if i move back 1.5 m",
           "And if I step back one more metre?", "what about 2 m?", "Suppose I back off 3 m",
           "What if I guide you past it manually?", "what if x = 8", "What if visibility were 0.7?",
           "What happens if I stand on your right?", "If I come closer, what do you do?",
           "What if the forklift leaves?", "What if I were 3 m away?", "I could guide you",
           "What would happen if I moved away?", "how about if I step back half a metre",
           "Suppose the visibility was 0.8", "what if i take a step back", "If I back up 3 metres, can you continue?",
           "could you continue if I stepped back?", "what if i lead you past it", "what if i stand 2 m away"]
CLARIFY = ["Was it the forklift near the column?", "Was it the forklift?", "Is it because of the forklift?",
           "Was that the truck by the pillar?", "Did the forklift block you?", "Zone C?",
           "because of the materials?", "what threshold?"]
COMMAND = ["Do it.", "Do it. Let's go.", "ok lets do it", "go ahead then", "Please follow me", "resume", "let's go", "Go ahead", "OK, do it", "Switch to manual follow",
           "Follow me", "keep going", "Stop!", "please resume", "go to manual mode now", "yes please"]
STATUS = ["What are you doing?", "status", "What's your status?", "Are you moving?",
          "How far am I?", "what is your speed?", "What is going on?", "what mode are you in"]
UNKNOWN = ["blah blah", "the weather is nice", "hello there", "banana"]


@pytest.mark.parametrize("intent,texts", [("why", WHY), ("why_not", WHY_NOT), ("what_if", WHAT_IF),
                                          ("clarify", CLARIFY), ("command", COMMAND),
                                          ("status", STATUS), ("unknown", UNKNOWN)])
def test_paraphrases(lex, intent, texts):
    got = {t: understand(t, lex).intent for t in texts}
    wrong = {t: i for t, i in got.items() if i != intent}
    assert not wrong, wrong


def test_arguments(lex):
    q = understand("What if I step back two metres?", lex)
    assert [(s.action, s.amount) for s in q.steps] == [("step_back", 2.0)]
    q = understand("what if i move back 1.5 m", lex)
    assert q.steps[0].amount == 1.5
    q = understand("step back 150 cm, what then?", lex)
    assert q.steps[0].amount == pytest.approx(1.5)
    q = understand("what if x = 8", lex)
    assert q.steps[0].var == "human.x" and q.steps[0].value == 8 and set(q.steps[0].options) == {"human.x", "robot.x"}
    q = understand("what if your x = 8", lex)
    assert q.steps[0].options == ("robot.x",)
    q = understand("And if I step back one more metre?", lex)
    assert q.more and q.steps[0].amount == 1.0
    q = understand("what about 2 m?", lex)
    assert q.amount.value == 2.0 and q.amount.unit == "m" and not q.steps
    q = understand("Why didn't you continue lifting?", lex)
    assert q.behaviour() == "continue"
    q = understand("Why did you stop?", lex)
    assert set(q.behaviours[0]) == {"pause", "stop"} and q.behaviour(prefer="pause") == "pause"
    q = understand("Was it the forklift near the column?", lex)
    assert q.entities == ["forklift", "column"]
    q = understand("What if the forklift leaves?", lex)
    assert q.steps[0].clear == {"env.occluder": "forklift"}


def test_generic_lexicon(cobot):
    """An envelope with no [lexicon] still understands its behaviour ids and variables."""
    lex = lexicon_of(cobot)
    assert understand("why did you stop?", lex).behaviour() == "safe_stop"
    assert understand("why not fast?", lex).intent == "why_not"
    q = understand("what if gap = 2", lex)
    assert q.intent == "what_if" and q.steps[0].var == "human.gap"
    q = understand("was it because of the walkway?", lex)
    assert q.intent == "clarify" and q.entities == ["human.area=walkway"]
