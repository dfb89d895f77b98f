"""Collections in states, and the instances the solvers and the explanation engines see.

A state lists each collection's present members, in order:
`"workers": [{"id": "w1", "x": 1.0, "y": 2.0}, {"x": 4.0, "y": 0.5}]`; flat keys
`workers[0].x` (by position) or `workers[w1].x` (by id) are folded into that list. A member
is named by its *key*, `workers[w1]` when it has the id w1, `workers[1]` (its position)
when it has none; its *id* (what `{w}` prints and `members{}` lists) is w1, or the key.

The engines that ask solvers see an *instance* of the envelope: each collection's members
are ordinary variables (`workers[w1].x`, cost and actionability from the field) and the
quantifiers are unrolled over them (ir/passes/collections.py), so every engine and backend
works unchanged. `instance(env, state)` has exactly the members of one state (explanations:
a counterfactual moves members, never adds or removes one); `for_solvers(env)` has `max`
slots whose presence is `C.count > i` (check and prove cover every member count 0..max).
A state moves between the two forms with `slot_state` and `listed`.
"""
from __future__ import annotations

import dataclasses
import math
import re
import weakref
from dataclasses import dataclass

from .errors import StateError
from .ir import INT, Node, fields, iter_nodes, margin, substitute, var, variables
from .ir.passes.collections import Slots, Unroll
from .spec import Constraint, Property, Spec, Variable
from .state import BadReading, plain, reading, reading_problem, show

ID = re.compile(r"[A-Za-z0-9_:\-]{1,64}")
FLAT = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)\[([^\[\]]*)\]\.([A-Za-z_][A-Za-z0-9_]*)")
KEY = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)\[([^\[\]]*)\]")


def valid_id(i) -> bool:
    """An id: 1-64 letters, digits, `_`, `-`, `:`, not a number (`workers[3]` is a position)."""
    return isinstance(i, str) and ID.fullmatch(i) is not None and not i.isdigit()


def live(spec) -> bool:
    """Whether the spec reads member lists (a loaded spec with collections, not an instance)."""
    return bool(getattr(spec, "collections", None)) and spec.layout is None


def members(spec, state: dict, cname: str) -> list:
    """The member list of a collection in a state (absent: [] or None, as the spec says)."""
    ws = state.get(cname)
    if ws is None and spec.collections[cname].absent == "empty":
        return []
    return ws


def key_of(cname: str, i: int, m) -> str:
    """A member's key: `C[id]`, or `C[i]` without an id."""
    if isinstance(m, dict) and "id" in m:
        return f"{cname}[{m['id']}]"
    return f"{cname}[{i}]"


def id_of(cname: str, i: int, m) -> str:
    """A member's id: its own, or its key."""
    if isinstance(m, dict) and "id" in m:
        return str(m["id"])
    return f"{cname}[{i}]"


# reading states ---------------------------------------------------------------------------
def fold(spec, flat: dict, source: str = "state") -> dict:
    """A flat state with each collection's members as one list: flat member keys folded in,
    member objects checked for unknown keys (StateError, as a key naming no variable) and
    their numpy scalars read as Python values. Everything else about a member (too many, a
    repeated id, a bad field) is a bad reading, judged per tick, never an error here."""
    colls = spec.collections
    grouped: dict[str, list] = {}
    for k in flat:
        if "[" in k:
            m = FLAT.fullmatch(k)
            if m and m.group(1) in colls:
                grouped.setdefault(m.group(1), []).append((m.group(2), m.group(3), k))
    out = flat
    if grouped:
        folded = {k for items in grouped.values() for _, _, k in items}
        out = {k: v for k, v in flat.items() if k not in folded}
        for cname, items in grouped.items():
            out[cname] = _from_flat(spec, cname, items, flat, source)
    for cname in colls:
        ws = out.get(cname)
        if isinstance(ws, list):
            checked = _check_members(spec, cname, ws, source)
            if checked is not ws:
                out = dict(out) if out is flat else out
                out[cname] = checked
    return out


def _head(k: str) -> str:
    return k.split("[", 1)[0]


def _from_flat(spec, cname: str, items, flat: dict, source: str) -> list:
    coll = spec.collections[cname]
    if cname in flat:
        raise StateError(f"{source}: {cname} is given twice: as a member list and as flat keys "
                         f"({items[0][2]})")
    refs = [ref for ref, _, _ in items]
    digits = [r.isascii() and r.isdigit() for r in refs]        # '²' is a digit to isdigit()
    if any(digits) and not all(digits):
        raise StateError(f"{source}: {cname} members are named both by position and by id "
                         f"({items[0][2]}); use one or the other")
    for _, f, k in items:
        if f not in coll.fields:
            raise StateError(f"{source}: {shorten_key(k)} names no field of {cname}'s members "
                             f"(fields: {', '.join(coll.fields)})")
    if all(digits):
        cap = coll.max + 1                    # beyond max: too many members (fail-safe)
        index = [_position(r, cap) for r in refs]
        n = min(max(index) + 1, cap)
        out: list[dict] = [{} for _ in range(n)]
        for i, (_, f, k) in zip(index, items):
            if i < n:
                out[i][f] = flat[k]
        return out
    by_id: dict[str, dict] = {}
    for ref, f, k in items:
        by_id.setdefault(ref, {"id": ref})[f] = flat[k]
    return list(by_id.values())


def _position(ref: str, cap: int) -> int:
    """A flat key's member position (ASCII digits), at most `cap` (a longer index, even
    one of 5,000 digits, is just beyond the list: too many members)."""
    ref = ref.lstrip("0") or "0"
    return int(ref) if len(ref) <= len(str(cap)) else cap


def shorten_key(k: str) -> str:
    return k if len(k) <= 60 else k[:40] + "..." + k[-12:]


def _check_members(spec, cname: str, ws: list, source: str) -> list:
    known = set(spec.collections[cname].fields) | {"id"}
    out = ws
    for i, m in enumerate(ws):
        if not isinstance(m, dict):
            continue
        bad = [k for k in m if k not in known]
        if bad:
            raise StateError(f"{source}: {cname}[{i}]: {shorten_key(repr(bad[0]))} names no field "
                             f"of {cname}'s members (fields: {', '.join(spec.collections[cname].fields)}, "
                             "and id)")
        if not plain(m):
            if out is ws:
                out = list(ws)
            out[i] = {k: reading(v) for k, v in m.items()}
    return out


def list_problem(spec, cname: str, ws) -> str | None:
    """Why a member list is unusable as a whole, or None."""
    coll = spec.collections[cname]
    if ws is None:
        return "missing"
    if not isinstance(ws, list):
        return f"expected a list of members, got {type(ws).__name__} {show(ws)}"
    if len(ws) > coll.max:
        return f"{len(ws)} members, more than max = {coll.max}"
    ids = []
    for i, m in enumerate(ws):
        if not isinstance(m, dict):
            return f"member {i} is not an object ({type(m).__name__} {show(m)})"
        if "id" in m:
            if not valid_id(m["id"]):
                return (f"member {i} has the id {show(m['id'])}: an id is 1-64 letters, digits, "
                        "_, -, : and not a number")
            ids.append(m["id"])
    seen = set()
    for i in ids:
        if i in seen:
            return f"the id {i!r} is given to two members"
        seen.add(i)
    return None


def member_errors(spec, state: dict, names=None) -> list[dict]:
    """input_errors entries for the collections: an unusable member list
    ({variable: "C", problem, constraints}) or member fields ({variable: "C[w1].x", ...}).
    `names` (the runtime's report) may name collections "C" and fields "C.f"; None: all."""
    out = []
    for cname, coll in spec.collections.items():
        if names is not None and cname not in names and not any(
                n.startswith(cname + ".") for n in names):
            continue
        ws = members(spec, state, cname)
        reading_c = [c.id for c in spec.constraints.values() if cname in c.collections]
        problem = list_problem(spec, cname, ws)
        if problem:
            out.append({"variable": cname, "problem": problem, "constraints": reading_c})
            continue
        for i, m in enumerate(ws):
            k = key_of(cname, i, m)
            for f, v in coll.fields.items():
                p = reading_problem(v, m.get(f))
                if p:
                    out.append({"variable": f"{k}.{f}", "problem": p,
                                "constraints": [c.id for c in spec.constraints.values()
                                                if (cname, f) in c.members]})
    return out


def usable(spec, state: dict) -> dict[str, list]:
    """The usable member lists, each member with its usable fields only (so that nothing
    computed from them ever reads a bad one)."""
    out = {}
    for cname, coll in spec.collections.items():
        ws = members(spec, state, cname)
        if list_problem(spec, cname, ws):
            continue
        out[cname] = [m if all(not reading_problem(v, m.get(f)) for f, v in coll.fields.items())
                      else {k: x for k, x in m.items()
                            if k == "id" or not reading_problem(coll.fields[k], x)}
                      for m in ws]
    return out


# layouts and instances -----------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Layout:
    """The member slots of an instance, per collection (see module doc)."""
    slots: dict[str, Slots]
    unroll: Unroll
    varies: bool

    @property
    def signature(self) -> tuple:
        return tuple((s.collection, s.keys, s.varies, s.bad) for s in self.slots.values())


def _types(spec) -> dict:
    return {(c, f): v.type for c, coll in spec.collections.items() for f, v in coll.fields.items()}


def layout_of(spec, state: dict) -> Layout:
    """The members present in a state, every slot present (a bad member list: no slots)."""
    slots = {}
    for cname in spec.collections:
        ws = members(spec, state, cname)
        if list_problem(spec, cname, ws):
            slots[cname] = Slots(cname, (), False, True)
        else:
            slots[cname] = Slots(cname, tuple(key_of(cname, i, m) for i, m in enumerate(ws)))
    return Layout(slots, Unroll(slots, _types(spec)), False)


def slots_layout(spec) -> Layout:
    """`max` slots per collection, present while `C.count > i`."""
    slots = {c: Slots(c, tuple(f"{c}[{i}]" for i in range(coll.max)), True)
             for c, coll in spec.collections.items()}
    return Layout(slots, Unroll(slots, _types(spec)), True)


def instance_spec(spec: Spec, layout: Layout) -> Spec:
    """The spec with the layout's member slots as variables (see module doc)."""
    variables_ = dict(spec.variables)
    for cname, coll in spec.collections.items():
        s = layout.slots[cname]
        variables_[s.count] = Variable(s.count, cname, INT, None, (0, coll.max), False, 1.0,
                                       f"how many members of {cname} are present")
        for key in s.keys:
            for f, v in coll.fields.items():
                variables_[f"{key}.{f}"] = dataclasses.replace(v, name=f"{key}.{f}", group=key)
    u = layout.unroll
    unroll_now = not layout.varies            # fixed members: unroll once, here
    constraints = {}
    for cid, c in spec.constraints.items():
        flat = u(c.holds)
        constraints[cid] = dataclasses.replace(c, holds=flat if unroll_now else c.holds,
                                               variables=variables(flat))
    properties = [dataclasses.replace(p, claim=u(p.claim)) if unroll_now else p
                  for p in spec.properties]
    defines = {k: u(n) for k, n in spec.defines.items()} if unroll_now else {}
    return dataclasses.replace(spec, variables=variables_, constraints=constraints,
                               properties=properties, defines=defines,
                               define_text={k: spec.define_text[k] for k in defines},
                               layout=layout)


_INSTANCES: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()
MAX_CACHED = 64


def _instance(env, layout: Layout):
    from .envelope import Envelope
    cache = _INSTANCES.setdefault(env, {})
    key = layout.signature
    inst = cache.get(key)
    if inst is None:
        if len(cache) >= MAX_CACHED:
            cache.pop(next(iter(cache)))
        inst = cache[key] = Envelope(instance_spec(env.spec, layout))
        inst.parent = env
    return inst


def instance(env, state: dict):
    """The envelope over the members present in `state` (a state's explanations)."""
    return _instance(env, layout_of(env.spec, state))


def for_solvers(env):
    """The envelope over every member count 0..max (check, prove); env itself without
    collections."""
    if not live(env.spec):
        return env
    return _instance(env, slots_layout(env.spec))


def slot_state(env, state: dict) -> dict:
    """A (normalised) state in the instance's variables: member fields as `C[id].f`, each
    collection's count, an unusable member list as an unusable count."""
    spec = env.spec
    out = {k: v for k, v in state.items() if k in spec.variables}
    for cname, coll in spec.collections.items():
        ws = members(spec, state, cname)
        problem = list_problem(spec, cname, ws)
        if problem:
            out[f"{cname}.count"] = BadReading(problem)
            continue
        out[f"{cname}.count"] = len(ws)
        for i, m in enumerate(ws):
            k = key_of(cname, i, m)
            for f in coll.fields:
                out[f"{k}.{f}"] = m.get(f)
    return out


def listed(spec, flat: dict) -> dict:
    """An instance's state (slot variables, counts) as a state with member lists: the first
    `C.count` slots (all of a fixed instance's), ids from their keys."""
    out = {k: v for k, v in flat.items() if k in spec.variables and not _slot_var(spec, k)}
    layout = spec.layout
    for cname, coll in spec.collections.items():
        s = layout.slots[cname] if layout is not None else None
        keys = s.keys if s is not None else ()
        n = flat.get(f"{cname}.count", len(keys))
        if isinstance(n, BadReading) or (s is not None and s.bad):
            continue
        ws = []
        for key in keys[:int(n) if s is not None and s.varies else len(keys)]:
            m = {}
            ref = KEY.fullmatch(key).group(2)
            if not ref.isdigit():
                m["id"] = ref
            for f in coll.fields:
                if f"{key}.{f}" in flat:
                    m[f] = flat[f"{key}.{f}"]
            ws.append(m)
        out[cname] = ws
    return out


def _slot_var(spec, name: str) -> bool:
    return name.endswith(".count") and name[:-6] in spec.collections or (
        "[" in name and _head(name) in spec.collections)


# members in explanations -------------------------------------------------------------------
def _outer(node: Node) -> list[Node]:
    """The quantifier nodes not inside another quantifier, in the order met."""
    from .ir import QUANTIFIERS
    out, stack, seen = [], [node], set()
    while stack:
        n = stack.pop()
        if n in seen:
            continue
        seen.add(n)
        if n.op in QUANTIFIERS:
            out.append(n)
            continue
        stack.extend(reversed(n.args))
    return out


def _member_fn(env, node: Node, cname: str, binder: str):
    """node (over the member bound to `binder`) as a function of a values dict in which
    the member's fields are `C[].f`."""
    from .backends.runtime import compile_expr
    cache = env.__dict__.setdefault("_member_fns", {})
    key = (node, binder, cname)
    fn = cache.get(key)
    if fn is None:
        mine = {n: var(f"{cname}[].{n.value[2]}", n.type) for n in iter_nodes(node)
                if n.op == "field" and n.value[:2] == (binder, cname)}
        fn = cache[key] = compile_expr(substitute(node, mine), env.spec, lowering=env.lowering())
    return fn


def _evaluate(fn, values: dict, cname: str, m: dict):
    from .backends.runtime import EVAL_ERRORS
    try:
        v = fn({**values, **{f"{cname}[].{f}": x for f, x in m.items()}})
    except (KeyError, *EVAL_ERRORS):
        return None
    if isinstance(v, float) and v - v != 0:
        return None
    return v


def member_values(env, state: dict, values: dict | None = None) -> dict:
    """Every usable member's fields and per-member definitions, keyed `C[id].f`."""
    spec = env.spec
    values = values if values is not None else env.values(state)
    out = {}
    for cname, ws in usable(spec, state).items():
        coll = spec.collections[cname]
        for i, m in enumerate(ws):
            k = key_of(cname, i, m)
            for f in coll.fields:
                if f in m:
                    out[f"{k}.{f}"] = m[f]
            for d, node in coll.defines.items():
                v = _evaluate(_member_fn(env, node, cname, "self"), values, cname, m)
                if v is not None:
                    out[f"{k}.{d}"] = v
    return out


@dataclass
class MemberFacts:
    """Per constraint: each outer quantifier's members with their margins, the binding
    member per member name, and the members that violate it."""
    margins: dict[tuple[str, str], list[tuple[str, str, float]]]   # (binder, C) -> [(key, id, m)]
    binding: dict[str, tuple[str, str, str]]                        # binder -> (C, key, id)
    violating: list[str]                                            # ids


def member_facts(env, cid: str, values: dict) -> MemberFacts:
    """The members a constraint's outermost quantifiers range over, their margins, the
    binding member (smallest margin of an `all`, first on ties; largest of an `any`) and the
    members violating it (an `all`'s or `any`'s members whose own condition fails, a
    `count`'s members it counts)."""
    spec = env.spec
    c = spec.constraints[cid]
    lists = {k: v for k, v in values.items() if k in spec.collections}     # usable lists
    margins: dict = {}
    binding: dict = {}
    violating: list[str] = []
    best: dict[str, tuple] = {}
    for q in _outer(c.holds):
        binder, cname = q.value
        ws = lists.get(cname)
        if ws is None:
            continue
        body = q.args[0]
        fn = _member_fn(env, margin(body), cname, binder)
        rows = []
        for i, m in enumerate(ws):
            v = _evaluate(fn, values, cname, m)
            rows.append((key_of(cname, i, m), id_of(cname, i, m), -math.inf if v is None else float(v)))
        margins.setdefault((binder, cname), []).extend(rows)
        sign = -1 if q.op == "any" else 1
        for key, ident, v in rows:
            score = sign * v
            if binder not in best or score < best[binder][0]:
                best[binder] = (score, cname, key, ident)
        if q.op in ("all", "any"):
            violating += [ident for _, ident, v in rows if not v >= 0]
        elif q.op == "count":
            violating += [ident for _, ident, v in rows if v >= 0]
    for binder, (_, cname, key, ident) in best.items():
        binding[binder] = (cname, key, ident)
    return MemberFacts(margins, binding, list(dict.fromkeys(violating)))


def say_values(env, cid: str, values: dict) -> dict:
    """values (env.values) with the `says` placeholders of a constraint's members filled:
    `{w}` is the binding member's id ("nobody" when there is none), `{w.f}` its field or
    per-member definition."""
    c = env.spec.constraints[cid]
    if not c.binders:
        return values
    facts = member_facts(env, cid, values)
    out = dict(values)
    for binder, cname in c.binders:
        b = facts.binding.get(binder)
        if b is None:
            out[binder] = "nobody"
            continue
        _, key, ident = b
        out[binder] = ident
        for name in [*env.spec.collections[cname].fields, *env.spec.collections[cname].defines]:
            if f"{key}.{name}" in values:
                out[f"{binder}.{name}"] = values[f"{key}.{name}"]
    return out


def empty_any(spec, state: dict) -> set[str]:
    """Constraints over a collection with no members (an empty `any` is -inf by
    definition, not undefined arithmetic)."""
    empty = {c for c in spec.collections if members(spec, state, c) == []}
    return {c.id for c in spec.constraints.values() if c.collections & empty}


__all__ = ["fold", "valid_id", "list_problem", "member_errors", "instance", "for_solvers",
           "slot_state", "listed", "member_facts", "member_values", "say_values", "Layout",
           "layout_of", "slots_layout", "instance_spec", "key_of", "id_of", "live", "usable",
           "Constraint", "Property", "fields"]


def violating(env, decision, values: dict) -> dict[str, list[str]]:
    """{constraint: [member ids]} for each violated constraint over a collection: the
    members whose own condition fails it (member_facts)."""
    out = {}
    for cid, c in env.spec.constraints.items():
        if c.collections and not decision.margins[cid] >= 0:
            ids = member_facts(env, cid, values).violating
            if ids:
                out[cid] = ids
    return out


# the engines on an instance ------------------------------------------------------------------
def _listed_answer(inst, a) -> None:
    """A counterfactual answer's states as states with member lists (in place)."""
    if a.state is not None:
        a.state = listed(inst.spec, a.state)
    for alt in a.alternatives:
        if alt.state is not None:
            alt.state = listed(inst.spec, alt.state)


def _count_named(spec, text: str) -> str:
    for c in spec.collections:
        text = text.replace(f"{c}.count: ", f"{c}: ")
    return text


def counterfactual(env, state: dict, target: str, **options):
    """The closest state permitting target, moving present members' actionable fields
    (`changes` keyed `C[id].f`), never adding or removing a member: the counterfactual
    engine on this state's instance."""
    from .explain.counterfactual import counterfactual as engine
    state = env.state(state)
    env.check_behaviour(target, "target")
    inst = instance(env, state)
    a = engine(inst, slot_state(env, state), target, **options)
    _listed_answer(inst, a)
    a.text, a.reason = _count_named(env.spec, a.text), _count_named(env.spec, a.reason or "")
    for e in a.input_errors:
        v = e.get("variable", "")
        if v.endswith(".count") and v[:-6] in env.spec.collections:
            e["variable"] = v[:-6]
    return a


def what_if(env, state: dict, changes, target=None, *, request=None, **options):
    """What-if with member fields assignable by key (`C[w1].x=3`, `C[0].x+=1`); members
    are neither added nor removed."""
    from .errors import QueryError
    from .explain.answers import WhatIfAnswer
    from .explain.what_if import _text, apply_changes, judge
    state = env.state(state)
    if target is not None:
        env.check_behaviour(target, "target")
    if request is not None:
        env.check_behaviour(request, "request")
    inst = instance(env, state)
    names = changes.keys() if isinstance(changes, dict) else [
        c.split("=")[0].rstrip("+-").strip() if isinstance(c, str) else c[0] for c in changes]
    for n in names:
        if n.endswith(".count") and n[:-6] in env.spec.collections:
            raise QueryError(f"{n} is not a reading: a what-if moves members, it never adds or "
                             f"removes one (give another state for that)")
        if KEY.match(n) and n.split("[", 1)[0] in env.spec.collections and n not in inst.spec.variables:
            cname = n.split("[", 1)[0]
            keys = layout_of(env.spec, state).slots[cname].keys
            raise QueryError(f"{n!r} names no member field of this state (members of {cname}: "
                             f"{', '.join(keys) or 'none'})")
    before = env.decide(state, request=request).behaviour
    new, diff = apply_changes(inst, slot_state(env, state), changes)
    new = listed(inst.spec, new)
    for c in env.spec.collections:                # an unusable list stays so: fail-safe
        if list_problem(env.spec, c, members(env.spec, state, c)):
            if c in state:
                new[c] = state[c]
            else:
                new.pop(c, None)
    d = env.decide(new, request=request)
    permitted, cf = judge(env, d, target, lambda: counterfactual(env, new, target, **options))
    return WhatIfAnswer(diff, before, d, target, permitted, cf, _text(diff, before, d, target, permitted, cf))


def positional(env, state: dict) -> dict:
    """A state in the variables of `for_solvers(env)`: member i's fields as `C[i].f` (ids
    dropped), each collection's count."""
    spec = env.spec
    out = {k: v for k, v in state.items() if k in spec.variables}
    for cname, coll in spec.collections.items():
        ws = members(spec, state, cname)
        problem = list_problem(spec, cname, ws)
        out[f"{cname}.count"] = BadReading(problem) if problem else len(ws)
        ws = ws if not problem else []
        for i in range(coll.max):                # absent slots: any in-domain value
            m = ws[i] if i < len(ws) else None
            for f, v in coll.fields.items():
                out[f"{cname}[{i}].{f}"] = m.get(f) if m is not None else _low(v)
    return out


def _low(v):
    """Some value of a variable's domain (what an absent slot holds; it is never read)."""
    d = v.domain
    return d[0] if v.type.kind != "int" else int(d[0])
