"""`prove` over boxes of readings (docs/uncertainty.md): obligations for specs that declare
an uncertainty.

The readings `x` are the state's variables; `x'` (the variable's name with a trailing `'`)
is the true state, somewhere in the box `|x' - x| <= U` (within the declared range). Both
decisions are taken in exact real arithmetic: the robust one by the box pass
(ir/passes/robust.py) at `x`, the exact one by the plain lowering at `x'`.

  builtin.robust-never-earlier   the robust decision is never earlier in the candidate's
                                 fallback chain than the exact decision at any point of the box
                                 (uncertainty can only make the controller more cautious)
  robust.<property>              the property's claim holds at every point of the box, with
                                 the robust decision taken at the readings
"""
from __future__ import annotations

import math
from fractions import Fraction

from ..backends.runtime import EVAL_ERRORS, compile_expr
from ..backends.smtlib import Script
from ..ir import cmp, conj, disj, variables
from ..ir.nodes import Node, const, implies, neg_bool, var
from ..ir.passes import Lowered, Lowering
from ..ir.walk import iter_nodes
from ..ir.passes.robust import RobustLowering
from ..ir.walk import substitute

NEVER_EARLIER = "builtin.robust-never-earlier"
PREFIX = "robust."
KIND = "robust"     # re-run by every prove; certificates cover the point obligations only


def declared(spec) -> dict:
    """Variable -> declared half-width (the variables that declare an uncertainty)."""
    return {n: v.uncertainty for n, v in spec.variables.items() if v.uncertainty}


def true_name(name: str) -> str:
    return name + "'"


class _Box:
    """The two lowerings and the box constraint tying `x'` to `x`."""

    def __init__(self, spec):
        self.spec = spec
        self.widths = declared(spec)
        self.robust = RobustLowering(spec, self.widths)
        self.exact = Lowering(spec, "exact")
        self.primed = {self.exact.var(n): var(true_name(n), spec.variables[n].type) for n in self.widths}

    def at_truth(self, node):
        return substitute(node, self.primed)

    def inside(self):
        parts = [self.exact.domain(), self.at_truth(self.exact.domain(self.widths))]
        for n, w in self.widths.items():
            v = self.spec.variables[n]
            x, t = self.exact.var(n), self.primed[self.exact.var(n)]
            w = const(int(w), v.type) if v.type.kind == "int" else const(float(w), v.type)
            parts += [cmp("le", Node("sub", (t, x), None, v.type), w),
                      cmp("le", Node("sub", (x, t), None, v.type), w)]
        return conj(parts)


def _script(spec, comment: str) -> Script:
    return Script(spec, comment=comment)


def _lower(low, body):
    """`low.lower(body)` plus facts of the reals that spare the solvers the nonlinear
    detour between the box's bounds and the true state: the monotonicity of every pair of
    its square roots (0 <= a <= b -> sqrt a <= sqrt b) and of every pair of its squares
    that read the same quantities (|u| <= |v| -> u*u <= v*v; e.g. the box's nearest
    distance along x, squared, and the true one). Each is valid in the reals whatever the
    terms, so asserting it changes no answer; it only gives the solvers the step."""
    lowered = low.lower(body)
    found = set(iter_nodes(lowered.body)) | {n for s in lowered.side for n in iter_nodes(s)}
    roots = [(y, x) for y, x in ((y, _radicand(low.sqrt, y)) for y in low.sqrt.side) if y in found]
    zero = const(0.0)
    extra = [implies(conj([cmp("ge", xa, zero), cmp("le", xa, xb)]), cmp("le", ya, yb))
             for ya, xa in roots for yb, xb in roots if ya is not yb]
    squares = [n for n in dict.fromkeys(found) if n.op == "mul" and n.args[0] is n.args[1]
               and n.type.kind == "real"]
    reads = {p: frozenset(v.rstrip("'") for v in variables(p)) for p in squares}
    for p in squares:
        for q in squares:
            if p is not q and reads[p] & reads[q]:     # the same quantity, at x or at x'
                u, v = p.args[0], q.args[0]
                neg_v = Node("neg", (v,), None, v.type)
                for w in (v, neg_v):            # |u| <= w -> u*u <= v*v
                    extra.append(implies(conj([cmp("le", u, w), cmp("le", Node("neg", (u,), None, u.type), w)]),
                                         cmp("le", p, q)))
    return Lowered(lowered.body, lowered.side + tuple(extra))


def _radicand(sq, y):
    side = sq.side[y]                       # x >= 0 -> (y >= 0 and y*y == x)
    return side.args[0].args[0]


def obligations(env, Obligation) -> list:
    """The robust obligations of an envelope (none when no variable declares an uncertainty)."""
    spec = env.spec
    if not declared(spec):
        return []
    out = []
    bx = _Box(spec)
    inside = bx.inside()
    bt = bx.exact.behaviour_type
    later = []
    for c in spec.behaviours:
        chain = spec.chain(c)
        rd, ed = bx.robust.decision_of(c), bx.at_truth(bx.exact.decision_of(c))
        for i, early in enumerate(chain):
            for late in chain[i + 1:]:
                later.append(conj([cmp("eq", bx.exact.candidate, const(c, bt)),
                                   cmp("eq", rd, const(early, bt)), cmp("eq", ed, const(late, bt))]))
    sc = _script(spec, f"{spec.id}: {NEVER_EARLIER}\nsat = readings x, a true state x' in their box "
                       "and a candidate whose robust decision at x comes earlier in its chain "
                       "than the exact decision at x'")
    body = conj([inside, disj(later)])
    sc.add(_lower(bx.robust, body))
    out.append(Obligation(NEVER_EARLIER, KIND, "the robust decision is never earlier in the "
                          "candidate's chain than the exact decision at any point of the box",
                          sc.text()))
    for p in spec.properties:
        bx = _Box(spec)
        sc = _script(spec, f"{spec.id}: property {p.id} over boxes: {p.text}\n"
                           "decision = the robust decision at the readings; the claim is read "
                           "at the true state x' in their box")
        claim = bx.at_truth(bx.exact.condition(p.claim, lazy=True))
        body = conj([bx.inside(), cmp("eq", bx.robust.decided, bx.robust.decision()), neg_bool(claim)])
        sc.add(_lower(bx.robust, body))
        out.append(Obligation(PREFIX + p.id, KIND, f"{p.text} (at every point of the "
                              "readings' box)", sc.text()))
    return out


def _num(v):
    if isinstance(v, Fraction):
        return float(v)
    return v


def confirm(env, ob, model: dict, decode_state) -> dict | None:
    """A solver model as a counterexample the runtime confirms: the readings, the true state,
    the robust decision (the robust runtime) and the exact one (the point runtime). The
    exact-arithmetic model often sits on a boundary that float rounding moves, so readings
    and true state are also tried shifted together by small steps (and the true state
    pulled a little towards the readings)."""
    spec = env.spec
    readings = decode_state(model)
    truth = dict(readings)
    sc = Script(spec)
    for n in declared(spec):
        v = sc.decode(model, spec.variables[n].type, true_name(n))
        if v is not None:
            truth[n] = float(v) if spec.variables[n].type.kind == "real" else int(v)
    from .prove import _behaviour
    c = _behaviour(env, model, "candidate") or spec.nominal
    tried = set()
    for step in _STEPS:
        for pull in (0.0, 1e-6, 1e-3):
            r, t = _shifted(spec, readings, truth, step, pull)
            key = (tuple(sorted(r.items())), tuple(sorted(t.items())))
            if key in tried:
                continue
            tried.add(key)
            ce = _confirm_at(env, ob, r, t, c)
            if ce is not None:
                return ce
    return None


_STEPS = (0.0, 1e-12, -1e-12, 1e-9, -1e-9, 1e-6, -1e-6, 1e-4, -1e-4)


def _shifted(spec, readings, truth, step, pull):
    r, t = dict(readings), dict(truth)
    for n in declared(spec):
        v = spec.variables[n]
        if v.type.kind != "real":
            continue
        lo, hi = v.range
        d = step * max(1.0, abs(readings[n]))
        r[n] = min(max(readings[n] + d, lo), hi)
        t[n] = min(max(truth[n] + d + pull * (readings[n] - truth[n]), lo), hi)
    return r, t


def _confirm_at(env, ob, readings, truth, c) -> dict | None:
    from ..views import PointView
    spec = env.spec
    for n, w in declared(spec).items():
        if abs(Fraction(truth[n]) - Fraction(readings[n])) > Fraction(w):     # in the box, exactly
            return None
    rob = env.robust().decide(readings, request=c).behaviour
    ex = PointView(env).decide(truth, request=c).behaviour
    ce = {"state": readings, "true_state": truth, "candidate": c, "decision": rob, "exact_decision": ex}
    if ob.id == NEVER_EARLIER:
        chain = spec.chain(c)
        return ce if chain.index(rob) < chain.index(ex) else None
    p = next(p for p in spec.properties if PREFIX + p.id == ob.id)
    try:
        ok = bool(compile_expr(p.claim, spec, lazy=True)({**truth, "decision": rob, "candidate": c}))
    except EVAL_ERRORS:
        ok = False
    return None if ok else ce


def search(env, ob, timeout_ms: int) -> dict | None:
    """A counterexample to a robust property found without the solvers' model of the whole
    box question (nonlinear and slow to satisfy): for each candidate c and decision d along
    its chain, a true state x' (z3, exact reals, kept off the boundaries) at which the claim
    fails with decision d while the exact decision is d or earlier; then readings around x'
    (x' moved by -U, -U/2, 0, U/2, U per declared variable) at which the robust runtime
    decides d. Only a counterexample that the runtimes confirm is returned."""
    if ob.id == NEVER_EARLIER:
        return None
    from ..solve import Deadline, Session
    from .check import condition_nodes
    spec = env.spec
    p = next(p for p in spec.properties if PREFIX + p.id == ob.id)
    s = Session(env.encoding("exact"), Deadline(timeout_ms / 1000))
    low = s.enc.lowering
    bt = low.behaviour_type
    fails = neg_bool(low.condition(p.claim, lazy=True))
    offsets = _offsets(spec)
    found: list[dict] = []
    conditions = [(p.claim, False)] + condition_nodes(spec, list(spec.constraints))
    inner = []                          # x' a box away from the range's ends: room for readings
    for n, w in declared(spec).items():
        v = spec.variables[n]
        num = int if v.type.kind == "int" else float
        lo, hi, w = num(v.range[0]), num(v.range[1]), num(w)
        x = low.var(n)
        inner += [cmp("ge", x, const(lo + 2 * w, v.type)), cmp("le", x, const(hi - 2 * w, v.type))]
    order = [spec.nominal] + [b for b in spec.behaviours if b != spec.nominal]
    for c in order:
        chain = spec.chain(c)
        for i, d in enumerate(chain):
            if s.deadline.expired():
                return None

            def confirm(truth, model, c=c):
                for off in offsets:
                    readings = dict(truth)
                    for n, dx in off.items():
                        lo, hi = spec.variables[n].range
                        readings[n] = min(max(truth[n] + dx, lo), hi)
                    ce = _confirm_at(env, ob, readings, truth, c)
                    if ce is not None:
                        found.append(ce)
                        return True
                return False
            exact = disj([cmp("eq", low.decision_of(c), const(e, bt)) for e in chain[:i + 1]])
            facts = [s.prepared(conj([*inner, cmp("eq", low.candidate, const(c, bt)),
                                      cmp("eq", low.decided, const(d, bt)), fails, exact]))]
            w, _ = s.witness((), confirm, facts=facts, conditions=conditions)
            if w is not None:
                return found[-1]
    return None


def _offsets(spec, most: int = 4096) -> list[dict]:
    """Moves of the readings from the true state, largest first (x' on the box's edge):
    -U, -U/2, 0, U/2, U per declared variable (fewer, or a sample, when they are many)."""
    import itertools
    import random
    steps = {}
    for n, w in declared(spec).items():
        whole = spec.variables[n].type.kind == "int"
        w = int(w) if whole else w * (1 - 2.0 ** -30)       # x' inside even after rounding
        half = w // 2 if whole else w / 2
        steps[n] = list(dict.fromkeys([w, -w, half, -half, 0 * w]))
    names = list(steps)
    if math.prod(len(v) for v in steps.values()) > most:
        steps = {n: [v[0], v[1], 0 * v[0]] for n, v in steps.items()}
    if math.prod(len(v) for v in steps.values()) > most:
        r = random.Random(0)
        combos = [tuple(r.choice(steps[n]) for n in names) for _ in range(most)]
    else:
        combos = list(itertools.product(*(steps[n] for n in names)))
    combos.sort(key=lambda c: -sum(abs(x) for x in c))
    return [dict(zip(names, c)) for c in combos]


def is_robust(ob) -> bool:
    return ob.kind == KIND


__all__ = ["NEVER_EARLIER", "obligations", "confirm", "search", "is_robust", "declared"]
