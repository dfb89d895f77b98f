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


# "what if the worker by the forklift steps back?", "what if ana were 3 m away?" -------------
_PRONOUNS = {"she", "her", "he", "him", "they", "them"}


def member_moves(s, q, rec: dict, steps):
    """When a step's action moves a member of a collection (`move = "workers"` in the
    lexicon), or a step sets the distance of the point such an action moves ("what if ana
    were 3 m away?"): which member, and the lexicon and flat state to move it in. The member is the
    one named by id, else the one nearest a member of another collection the question names
    ("the worker by the forklift"), else the binding member for "her" / "him", else the only
    one present; several candidates left is a question back. None when no member moves;
    an Answer when the question must be asked back."""
    import copy
    import dataclasses
    import re

    from ..members import instance, members, slot_state
    from .answer import _ask_back
    env, lex = s.env, s.lex
    colls = env.spec.collections
    if env.spec.layout is not None:
        return None
    state = rec["state"]
    words = re.findall(r"[a-z0-9_:\-]+", q.text.lower())
    moves = [st.action for st in steps if st.action is not None and lex.actions[st.action].move is not None]
    moving = {aid for aid in moves if lex.actions[aid].move[0].split("[", 1)[0] in colls}
    if any(st.var == "distance" for st in steps):       # "if ana were 3 m away": the mover's point
        mover = next((aid for aid, a in lex.actions.items() if a.move is not None), None)
        if mover is not None and lex.actions[mover].move[0].split("[", 1)[0] in colls:
            moving.add(mover)
    view = copy.copy(lex)
    view.actions = dict(lex.actions)
    named = _named_anywhere(env, state, words)        # "what if w2 steps back?": that member,
    retarget = set(moves) - moving                    # though the action moves someone else
    if named is not None and not moving and any(st.var == "distance" for st in steps):
        mover = next((aid for aid, a in lex.actions.items() if a.move is not None), None)
        if mover is not None:                         # "if ana were 3 m away": ana's distance
            retarget.add(mover)
    for aid in retarget:
        if named is not None:
            view.actions[aid] = dataclasses.replace(lex.actions[aid], move=(f"{named}.x", f"{named}.y"))
    if not moving:
        if named is None or not retarget:
            return None
        return view, _retargeted(env, state, view)
    for aid in moving:
        a = lex.actions[aid]
        cname = a.move[0].split("[", 1)[0]
        ws = members(env.spec, state, cname) or []
        keys = [(f"{cname}[{m['id']}]" if isinstance(m, dict) and "id" in m else f"{cname}[{i}]",
                 str(m.get("id", f"{cname}[{i}]")) if isinstance(m, dict) else f"{cname}[{i}]", m)
                for i, m in enumerate(ws)]
        chosen = _named(keys, words) or _near(env, state, keys, words, cname) \
            or (_binding(env, state, cname, keys) if _PRONOUNS & set(words) else None) \
            or (keys[0] if len(keys) == 1 else None)
        if chosen is None:
            if not keys:
                return _ask_back(s, rec, f"There is nobody in {cname} to move.")
            ids = [k[1] for k in keys]
            a_ = _ask_back(s, rec, "Which one do you mean: " + ", ".join(ids[:-1]) + " or " + ids[-1] + "?",
                           intent="clarify")
            a_.content["options"] = ids
            return a_
        key = chosen[0]
        view.actions[aid] = dataclasses.replace(a, move=(f"{key}.x", f"{key}.y"))
    inst = instance(env, state)
    view.env = inst
    return view, slot_state(env, state)


def _named_anywhere(env, state, words) -> str | None:
    """The key (`crew[w2]`) of the one member some collection with positions (x, y) has under
    an id the words name; None when there is no such member or several."""
    from ..members import members
    hits = []
    for cname, coll in env.spec.collections.items():
        if not {"x", "y"} <= set(coll.fields):
            continue
        for m in members(env.spec, state, cname) or []:
            if isinstance(m, dict) and "id" in m and str(m["id"]).lower() in words:
                hits.append(f"{cname}[{m['id']}]")
    return hits[0] if len(hits) == 1 else None


def _retargeted(env, state, view):
    from ..members import instance, slot_state
    view.env = instance(env, state)
    return slot_state(env, state)


def _named(keys, words):
    hit = [k for k in keys if k[1].lower() in words]
    return hit[0] if len(hit) == 1 else None


def _near(env, state, keys, words, cname):
    """The member nearest to any member of another collection the words name (singular or
    plural: "forklift" names `forklifts`)."""
    import math

    from ..members import members
    for other, coll in env.spec.collections.items():
        if other == cname or not ({other, other.rstrip("s")} & set(words)):
            continue
        if not {"x", "y"} <= set(coll.fields):
            continue
        them = [m for m in (members(env.spec, state, other) or []) if isinstance(m, dict)]
        if not them:
            return None
        return min(keys, key=lambda k: min(math.hypot(k[2]["x"] - f["x"], k[2]["y"] - f["y"]) for f in them))
    return None


def _binding(env, state, cname, keys):
    """The binding member of the first violated constraint over cname."""
    w = env.why(state)
    for cid, ids in w.members.items():
        if ids and cname in env.spec.constraints[cid].collections:
            from ..members import member_facts
            facts = member_facts(env, cid, env.values(state))
            for _, (c, key, ident) in facts.binding.items():
                if c == cname:
                    return next((k for k in keys if k[1] == ident), None)
    return None
