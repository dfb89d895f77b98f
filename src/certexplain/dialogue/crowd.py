"""Questions about members of a collection: "who is too close?".

The answer comes from `why` on the decision under discussion: for each violated
constraint over a collection, the members that violate it (`members{constraint: [ids]}`),
and the constraint's `says` filled in for its binding member (the one with the smallest
margin), so that the words name who the robot stopped for.
"""
from __future__ import annotations

from .answer import Answer, grounding


def who(s, q, rec: dict) -> Answer:
    env = s.env
    state = rec["state"]
    w = env.why(state, rec.get("request"))
    violated = [c for c, ids in w.members.items() if ids]
    s.memory.discuss(rec)
    s.memory.constraints = list(violated)
    content = {"members": {c: list(w.members[c]) for c in violated},
               "says": {c: env.says(c, state) for c in violated},
               "collections": list(env.spec.collections)}
    return Answer("who", rec["t"], rec["behaviour"], content, violated,
                  grounding(w.constraints[c] for c in violated), result=w)


def who_words(voice, a: Answer) -> str:
    """ "ana is too close for me: keep 1.20 m from me at this speed (ana is 0.90 m away)". """
    members, says = a.content["members"], a.content["says"]
    if not a.content["collections"]:
        return "I do not track anyone by name here; ask me why I " + voice.verb(a.behaviour) + "."
    if not members:
        return f"Nobody: every check on the people and machines I track holds (I {voice.past(a.behaviour)} for other reasons)." \
            if a.behaviour != voice.spec.nominal else "Nobody: every check on the people and machines I track holds."
    ids = list(dict.fromkeys(i for c in members for i in members[c]))
    names = ids[0] if len(ids) == 1 else ", ".join(ids[:-1]) + " and " + ids[-1]
    first = next(iter(members))                 # the first violated, in the spec's order
    return f"{names}: {says[first]}; so I {voice.past(a.behaviour)}."
