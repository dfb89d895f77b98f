"""Explanations under uncertainty (docs/uncertainty.md).

  why             uncertain vs violated, and each uncertain requirement's worst case in
                  words ("human.dist could be as low as 1.15 m: 1.25 m plus or minus 0.1");
                  the worst case is the solvers' exact extreme over the box (bisection on
                  z3, proved to a relative 1e-9), the runtime's sound bound where the
                  solver runs out of time
  why-not         `uncertainty_needed`: for each uncertain requirement, the largest
                  uncertainty of each reading (the others as they are) with which it would
                  hold, found on the controller's own robust evaluator (what it would
                  accept), printed as the shortest decimal that still holds
  counterfactual  `--robust`: the closest state whose whole box (same half-widths) permits
                  the target: the counterfactual engine over views.BoxView, proved optimal
                  like every other counterfactual, re-checked by the robust runtime
  sufficient reasons and blocking cores are asked of the same view: facts are readings
  with their uncertainties, cores are what no actionable change can make hold over a box
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from fractions import Fraction

from ..errors import QueryError
from ..ir import Node, iter_nodes, variables
from ..ir.nodes import REAL
from ..ir.rewrite import nnf
from ..readings import box, boxes, centre, centres, half_width
from ..solve import SAT, UNSAT, Deadline, Session
from ..state import jsonable, reading_problem
from ..views import BoxView, PointView, reading_like
from .answers import ConstraintFact, CounterfactualAnswer, WhyAnswer, WhyNotAnswer, constraint_fact
from .cores import blocking_cores, requirements

REL = Fraction(1, 10 ** 9)


def is_robust(env, state: dict) -> bool:
    """Whether the controller decides this state over boxes (a declared uncertainty, or
    an interval reading)."""
    from ..robust import has_interval
    return bool(getattr(env, "uncertain", False)) or has_interval(state)


# worst cases -------------------------------------------------------------------------------
@dataclass
class WorstCase:
    """The worst value over the box of the quantity a requirement compares with its
    threshold: `worst` (the solver's exact extreme when `exact`, else the runtime's sound
    bound `bound`), its value at the readings' centres, and how far apart they are."""
    constraint: str
    quantity: str
    unit: str | None
    centre: float | None
    worst: float | None
    bound: float | None
    exact: bool
    low: bool                       # the worst case is the low end (quantity >= threshold)
    threshold: float | None
    threshold_name: str | None = None

    @property
    def turns(self) -> bool:
        """The worst case is why the comparison is in doubt: it holds at the readings'
        centres (or no centre is known) and not at the worst case. A comparison that fails
        at the centre too (an escape in a disjunction, a past reading under a temporal
        operator) is not what the uncertainty puts in doubt."""
        if self.worst is None or self.threshold is None:
            return self.worst is not None
        def bad(x: float) -> bool:
            return x < self.threshold if self.low else x > self.threshold
        return bad(self.worst) and (self.centre is None or not bad(self.centre))

    @property
    def pm(self) -> float | None:
        if self.centre is None or self.worst is None:
            return None
        return abs(self.centre - self.worst)

    def words(self) -> str:
        u = f" {self.unit}" if self.unit and self.unit not in ("1", "") else ""
        if self.worst is None:
            return f"{self.quantity} cannot be bounded over the readings' box"
        side = "low" if self.low else "high"
        past = self.threshold is not None and self.worst is not None and \
            (self.worst < self.threshold if self.low else self.worst > self.threshold)
        th = f" ({'below' if self.low else 'above'} {self.threshold_name or 'the threshold'} = " \
             f"{_g(self.threshold)}{u})" if past else ""
        base = f"{self.quantity} could be as {side} as {_g(self.worst)}{u}"
        if self.centre is not None:
            base += f": {_g(self.centre)}{u} plus or minus {_g(self.pm)}"
        return base + th

    def to_json(self) -> dict:
        return {"quantity": self.quantity, "unit": self.unit, "centre": self.centre,
                "worst": self.worst, "pm": self.pm, "bound": self.bound, "exact": self.exact,
                "side": "low" if self.low else "high", "threshold": self.threshold,
                "threshold_name": self.threshold_name, "text": self.words()}


def _g(x) -> str:
    if x is None:
        return "?"
    if isinstance(x, float):
        return f"{x:.3g}" if abs(x) >= 1e-3 or x == 0 else f"{x:.2e}"
    return str(x)


def _quantities(env, cid: str) -> list[tuple[Node, str, Node, bool]]:
    """(quantity, its name, threshold, worst is low) for each comparison of the
    constraint with a side that reads no variable."""
    spec, low = env.spec, env.base.lowering("exact") if hasattr(env, "base") else env.lowering("exact")
    names = {low.prepare(node): name for name, node in spec.defines.items()}
    out = []
    for atom in iter_nodes(nnf(spec.constraints[cid].holds)):
        if atom.op not in ("ge", "gt", "le", "lt") or not atom.args[0].type.numeric:
            continue
        a, b = atom.args
        ge = atom.op in ("ge", "gt")
        if variables(b) and not variables(a):
            a, b, ge = b, a, not ge
        if variables(b) or not variables(a):
            continue
        pa = low.prepare(a)
        name = a.value if a.op == "var" else names.get(pa) or _name_of(spec, a, pa, names)
        th = b.value if b.op == "param" else None
        out.append((pa, name, low.prepare(b), ge, f"P.{th}" if th else None))
    return out


def _name_of(spec, a: Node, pa: Node, names: dict) -> str:
    from ..ir import show
    return show(a)


def _box_ends(env, readings: dict, boxed) -> dict:
    out = dict(centres(env.spec, readings))
    for v in boxed:
        lo, hi = boxed[v]
        out[f"{v}:lo"], out[f"{v}:hi"] = lo, hi
    return out


@dataclass
class Extreme:
    """The exact extreme of an expression over a box: `bound` is proved (no point of the
    box goes beyond it), `reached` is its value at `point`; `converged` when they are
    within a relative 1e-9 (else the solver ran out of time on the way)."""
    bound: Fraction | None
    reached: Fraction | None
    point: dict | None
    converged: bool
    undefined: bool = False


def extreme(env, readings: dict, node: Node, *, maximize: bool = False,
            deadline: Deadline | None = None, rel: Fraction = REL) -> Extreme:
    """The exact minimum (maximum) of a prepared numeric node over the readings' box, in
    real arithmetic, by bisection on z3 started from the runtime's sound interval bound
    (to a relative `rel`)."""
    import z3
    from ..backends.robust import compile_box_expr
    from ..backends.z3backend import real
    base = env.base if hasattr(env, "base") else env
    spec = base.spec
    deadline = deadline or Deadline(5.0)
    bx = boxes(spec, readings)
    names = sorted(variables(node))
    enc = base.encoding("exact")
    low = base.lowering("exact")
    s = Session(enc, deadline, names=names)
    point = {v: centre(spec.variables[v], readings[v]) for v in names if v not in bx}
    s.add(*enc.pin(point, list(point)))
    for v in names:
        if v in bx:
            x = enc.var(v)
            s.add(x >= real(bx[v][0]), x <= real(bx[v][1]))
    d = low.defined(node)
    if (d.op == "const" and d.value is False) or \
            (d.op != "const" and s.check(z3.Not(s.prepared(d))) != UNSAT):
        return Extreme(None, None, None, False, undefined=True)
    t = s.prepared(node)
    f = -t if maximize else t
    if s.check() != SAT:
        return Extreme(None, None, None, False)
    hi_v, at = enc.z3.read(s.model, f, REAL), s.values(names)
    try:
        lo_f, hi_f, ok = compile_box_expr(node, spec, low, list(bx))(_box_ends(base, readings, bx))
        start = -hi_f if maximize else lo_f
        lo_v = Fraction(start) if ok and math.isfinite(start) else None
    except (ArithmeticError, ValueError, TypeError, KeyError):
        lo_v = None
    if lo_v is not None and s.check(f < _rv(lo_v)) != UNSAT:
        lo_v = None
    converged = False
    while lo_v is not None:
        if hi_v - lo_v <= rel * max(1, abs(hi_v)):
            converged = True
            break
        if deadline.expired():
            break
        mid = (lo_v + hi_v) / 2
        r = s.check(f < _rv(mid))
        if r == UNSAT:
            lo_v = mid
        elif r == SAT:
            v = enc.z3.read(s.model, f, REAL)
            if v >= hi_v:
                break
            hi_v, at = v, s.values(names)
        else:
            break
    if maximize:
        return Extreme(None if lo_v is None else -lo_v, -hi_v, at, converged)
    return Extreme(lo_v, hi_v, at, converged)


def _rv(f: Fraction):
    from ..backends.z3backend import real
    return real(f)


def worst_cases(env, readings: dict, cid: str, deadline: Deadline | None = None) -> list[WorstCase]:
    """The worst case of each comparison of a constraint over the readings' box."""
    base = env.base if hasattr(env, "base") else env
    spec = base.spec
    bx = boxes(spec, readings)
    from ..backends.robust import compile_box_expr
    from ..units import margin_units
    unit = margin_units(spec)[cid]
    values = base.values(centres(spec, readings))
    out = []
    for q, name, th, low_side, th_name in _quantities(base, cid):
        if not set(variables(q)) & bx.keys() or any(n.op in ("field", "guard") for n in iter_nodes(q)):
            continue                     # a member's quantity, or the memory's: no worst case in words
        if not all(v in readings and box(spec.variables[v], readings[v]) is not None for v in variables(q)):
            continue                               # a missing or bad reading: no worst case to give
        c = values.get(name)
        if c is None:
            try:
                from ..backends.runtime import compile_expr
                c = float(compile_expr(q, spec)(centres(spec, readings)))
            except Exception:                        # noqa: BLE001 - undefined there: no centre
                c = None
        try:
            lo_f, hi_f, ok = compile_box_expr(q, spec, base.lowering("exact"), list(bx))(
                _box_ends(base, readings, bx))
            bound = (lo_f if low_side else hi_f) if ok else None
        except (ArithmeticError, ValueError, TypeError, KeyError):
            bound = None
        e = extreme(base, readings, q, maximize=not low_side,
                    deadline=deadline.part(0.5) if deadline else None)
        exact = e.converged
        worst = float(e.reached) if exact else bound
        out.append(WorstCase(cid, name, unit, None if c is None else float(c), worst,
                             bound, exact, low_side, float(th.value) if th.op == "const" else None,
                             th_name))
    return out


# uncertainty needed ---------------------------------------------------------------------
def _holds_with(env, readings: dict, reqs, var: str, pm) -> bool:
    r = dict(readings)
    v = env.spec.variables[var]
    r[var] = {"value": centre(v, readings[var]), "pm": pm}
    m = env.robust().margins(r)
    return all(m[c] >= 0 for c in reqs)


def largest_pm(env, readings: dict, reqs, var: str):
    """The largest uncertainty of `var` (every other reading as it is) with which every
    requirement in reqs holds on the controller's robust evaluator, as a short decimal
    that still holds; None when even an exact reading would not do."""
    v = env.spec.variables[var]
    if not _holds_with(env, readings, reqs, var, 0):
        return None
    hi = half_width(v, readings[var])
    if v.type.kind == "int":
        lo, hi = 0, int(hi)
        while hi - lo > 1:
            mid = (lo + hi) // 2
            lo, hi = (mid, hi) if _holds_with(env, readings, reqs, var, mid) else (lo, mid)
        return lo if _holds_with(env, readings, reqs, var, hi) is False else hi
    lo, hi = 0.0, float(hi)
    if _holds_with(env, readings, reqs, var, hi):
        return hi
    for _ in range(200):
        mid = lo / 2 + hi / 2
        if mid <= lo or mid >= hi:
            break
        lo, hi = (mid, hi) if _holds_with(env, readings, reqs, var, mid) else (lo, mid)
    if lo == 0:
        return 0.0
    for digits in range(1, 18):
        scale = 10 ** digits
        x = math.floor(Fraction(lo) * scale) / scale
        if x > 0 and lo - x <= 1e-9 * lo and _holds_with(env, readings, reqs, var, x):
            return float(x)
    return lo


def uncertainty_needed(env, readings: dict, reqs) -> tuple[dict, dict]:
    """({var: pm} making every requirement in reqs hold, {constraint: {var: pm}})."""
    spec = env.spec
    bx = boxes(spec, readings)
    by: dict[str, dict] = {}
    flat: dict[str, object] = {}
    for c in reqs:
        mine = [v for v in spec.variables if v in spec.constraints[c].variables and v in bx]
        by[c] = {v: largest_pm(env, readings, [c], v) for v in mine}
    for v in spec.variables:
        users = [c for c in reqs if v in by[c]]
        if users:
            flat[v] = largest_pm(env, readings, users, v)
    return flat, by


# answers ----------------------------------------------------------------------------------------
@dataclass
class BoxFact(ConstraintFact):
    """A constraint's facts over the readings' box."""
    status: str = "holds"
    margin_hi: float = 0.0
    worst: list = field(default_factory=list)

    def to_json(self) -> dict:
        out = super().to_json()
        out.update(status=self.status, margin_hi=_num(self.margin_hi),
                   worst_case=[w.to_json() for w in self.worst])
        return out


def _num(v):
    return v if isinstance(v, float) and math.isfinite(v) else None if isinstance(v, float) else v


def _facts(env, readings: dict, d, deadline: Deadline, explain: set) -> dict[str, BoxFact]:
    values = env.values(centres(env.spec, readings))
    status = d.status
    highs = dict(zip(d.ids, d.highs or d.values))
    out = {}
    for cid in env.spec.constraints:
        f = constraint_fact(env, cid, values, d.margins)
        worst = worst_cases(env, readings, cid, deadline) if cid in explain else []
        out[cid] = BoxFact(f.id, f.holds, f.margin, f.values, f.thresholds, f.says, f.about,
                           status[cid], highs[cid], worst)
    return out


def _readings_json(env, readings: dict) -> dict:
    return {v: {"lo": lo, "hi": hi} for v, (lo, hi) in boxes(env.spec, readings).items()}


@dataclass
class RobustWhyAnswer(WhyAnswer):
    """Why u_t when the readings are boxes."""
    boxes: dict = field(default_factory=dict)
    exact_behaviour: str | None = None

    def to_json(self) -> dict:
        out = super().to_json()
        out.update(robust=True, boxes=self.boxes, exact_behaviour=self.exact_behaviour,
                   uncertain=[c for c, f in self.constraints.items() if f.status == "uncertain"])
        return out


@dataclass
class RobustWhyNotAnswer(WhyNotAnswer):
    """Why not B when the readings are boxes: with `uncertainty_needed`."""
    status: dict = field(default_factory=dict)
    uncertainty_needed: dict = field(default_factory=dict)
    uncertainty_needed_by: dict = field(default_factory=dict)
    worst: dict = field(default_factory=dict)

    def to_json(self) -> dict:
        out = super().to_json()
        for v in out["violated"]:
            f = next(x for x in self.violated if x.id == v["constraint"])
            v.update(status=f.status, margin_hi=_num(f.margin_hi),
                     worst_case=[w.to_json() for w in f.worst])
        out.update(robust=True, status=self.status,
                   uncertainty_needed={k: jsonable(v) for k, v in self.uncertainty_needed.items()},
                   uncertainty_needed_by=self.uncertainty_needed_by)
        return out


def robust_why(env, state: dict, request: str | None = None, *, sufficient: bool = True,
               timeout: float | None = 5.0) -> RobustWhyAnswer:
    """Why the decision over the readings' boxes (see module doc)."""
    from .sufficient import sufficient_reason
    from .why import previous
    spec = env.spec
    state = env.state(state)
    deadline = Deadline(timeout)
    d = env.decide(state, request=request)
    explain = {c for c in set(d.binding) | set(d.active)}
    explain |= {c for c, s in d.status.items() if s == "uncertain"}
    facts = _facts(env, state, d, deadline, explain)
    exact = PointView(env).decide(state, request).behaviour if not d.input_errors else None
    reason, minimal, note = None, False, "not requested"
    if sufficient:
        if spec.collections and spec.layout is None:     # the solver: this state's instance
            from ..members import instance, slot_state
            view, mid = BoxView.of(instance(env, state), slot_state(env, state))
        else:
            view, mid = BoxView.of(env, state)
        r = sufficient_reason(view, mid, d.candidate, d.behaviour, timeout=deadline.left()
                              if deadline.left() != math.inf else None)
        reason, minimal, note = r.facts, r.minimal, r.note
        if reason:
            reason = {v: reading_like(spec.variables[v], state.get(v), x) if v in spec.variables
                      else x for v, x in reason.items()}
    crowd = {}
    if spec.collections and spec.layout is None:      # members are read exactly: at the centres
        from ..members import violating
        crowd = violating(env, d, env.values(centres(spec, state)))
    binding = [facts[c] for c in d.binding]
    active = [facts[c] for c in d.active]
    text = _why_text(env, d, binding, exact, previous(env, d.candidate, d.behaviour), facts)
    if reason:
        given = ", ".join(f"{k} = {_reading(v)}" for k, v in reason.items())
        text += f" Proved: every state with {given} (the same uncertainties) gets the same decision."
    return RobustWhyAnswer(d.behaviour, d.candidate, request, binding, active, reason, minimal, text,
                           d.input_errors, note, constraints=facts, members=crowd,
                           boxes=_readings_json(env, state), exact_behaviour=exact)


def _reading(v) -> str:
    if isinstance(v, dict):
        if "pm" in v:
            return f"{v['value']!r} ± {v['pm']!r}"
        return f"[{v.get('lo')!r}, {v.get('hi')!r}]"
    return repr(v) if isinstance(v, float) else str(v)


def _why_text(env, d, binding, exact, prev, facts) -> str:
    from .why import describe
    if d.behaviour == d.candidate:
        req = env.spec.behaviours[d.behaviour].requires
        kind = "requested" if d.request is not None else "nominal"
        if not req:
            return f"{d.behaviour} is the {kind} behaviour and requires nothing."
        held = "; ".join(facts[c].says for c in req)
        return (f"{d.behaviour} is the {kind} behaviour and everything it requires holds over the "
                f"whole box of the readings: {held}.")
    causes = []
    for f in binding:
        if f.status == "uncertain":
            worst = "; ".join(w.words() for w in f.worst) or describe(f)
            causes.append(f"{f.id} is uncertain, not violated: {worst}")
        else:
            causes.append(f"{f.id} does not hold: {describe(f)}")
    text = f"{d.behaviour} instead of {prev} because " + "; and ".join(causes)
    if d.input_errors:
        text += " (bad readings: " + ", ".join(
            f"{e.get('variable') or e.get('constraint')}: {e['problem']}" for e in d.input_errors) + ")"
    text += "."
    if exact is not None and exact != d.behaviour:
        text += f" With exact readings at their central values I would choose {exact}: only the uncertainty decides this."
    return text


def robust_why_not(env, state: dict, behaviour: str, *, cores: bool = True,
                   timeout: float | None = 5.0) -> RobustWhyNotAnswer:
    """Why not B over the readings' boxes, with the uncertainty each reading may have."""
    from .why import describe
    from .why_not import _text as plain_text
    env.check_behaviour(behaviour)
    spec = env.spec
    state = env.state(state)
    deadline = Deadline(timeout)
    d = env.decide(state)
    reqs = requirements(spec, behaviour)
    status = d.status
    explain = {c for c in reqs if status[c] != "holds"}
    facts = _facts(env, state, d, deadline, explain)
    violated = [facts[c] for c in reqs if status[c] != "holds"]
    permitted = not violated
    found, complete, fixable = [], True, True
    crowd = {}
    if spec.collections and spec.layout is None:     # the solver: this state's instance
        from ..members import instance, slot_state, violating
        view, mid = BoxView.of(instance(env, state), slot_state(env, state))
        crowd = {c: ids for c, ids in violating(env, d, env.values(centres(spec, state))).items()
                 if c in reqs}
    else:
        view, mid = BoxView.of(env, state)
    if not permitted:
        if cores:
            res = blocking_cores(view, mid, behaviour, deadline=deadline.part(1.0))
            found, complete = res.cores, res.complete
            fixable = False if found else (True if complete else None)
        else:
            found, complete, fixable = None, False, None
    uncertain = [f.id for f in violated if f.status == "uncertain"]
    needed, by = uncertainty_needed(env, state, uncertain) if uncertain else ({}, {})
    pointer = None
    if not permitted and fixable:
        pointer = {"target": behaviour,
                   "command": f"certexplain counterfactual SPEC --state FILE --target {behaviour} --robust",
                   "python": f"env.counterfactual(state, {behaviour!r}, robust=True)"}
    text = plain_text(behaviour, d.behaviour, permitted, violated, found, fixable)
    for f in violated:
        if f.status == "uncertain":
            text += f" {f.id} is uncertain rather than violated: " + ("; ".join(w.words() for w in f.worst)
                                                                     or describe(f)) + "."
    for v, pm in needed.items():
        u = spec.variables[v].unit
        now = half_width(spec.variables[v], state[v])
        text += (f" It would hold with {v} known to within ±{_g(pm)}{' ' + u if u else ''} (now ±{_g(now)})."
                 if pm is not None else f" Even an exact {v} would not make it hold.")
    return RobustWhyNotAnswer(behaviour, d.behaviour, permitted, violated, found, complete, fixable,
                              text, pointer, d.input_errors, members=crowd,
                              status={c: status[c] for c in reqs},
                              uncertainty_needed=needed, uncertainty_needed_by=by)


# counterfactuals ----------------------------------------------------------------------------
def routed_counterfactual(env, state: dict, target: str, metric: str = "l1", *, robust: bool = False,
                          **options):
    """A counterfactual when readings are boxes: `robust` over BoxView (the whole box of
    the state must permit the target), else over PointView (readings exact at their
    centres). States are printed as the readings were written."""
    from .counterfactual import counterfactual
    spec = env.spec
    state = env.state(state)
    if robust:
        view, mid = BoxView.of(env, state)
    else:
        view, mid = PointView(env), centres(spec, state)
    ans = counterfactual(view, mid, target, metric, **options)
    if robust:
        import dataclasses
        ans = RobustCounterfactualAnswer(**{f.name: getattr(ans, f.name) for f in dataclasses.fields(ans)},
                                         widths=dict(view.widths))
        ans.text = ans.text.replace(f"To allow {target}:", f"To allow {target} over the whole box of the readings:")
    _restate(spec, state, ans)
    for a in ans.alternatives:
        _restate(spec, state, a)
    return ans


@dataclass
class RobustCounterfactualAnswer(CounterfactualAnswer):
    """The closest state whose whole box (same half-widths) permits the target."""
    widths: dict = field(default_factory=dict)

    def to_json(self) -> dict:
        out = super().to_json()
        out.update(robust=True, widths=self.widths)
        return out


def _restate(spec, original: dict, ans) -> None:
    if ans.state is None:
        return
    ans.state = {v: reading_like(spec.variables[v], original.get(v), x) if v in original else x
                 for v, x in ans.state.items()}


__all__ = ["robust_why", "robust_why_not", "routed_counterfactual", "uncertainty_needed",
           "largest_pm", "worst_cases", "extreme", "WorstCase", "is_robust", "QueryError",
           "reading_problem", "box"]
