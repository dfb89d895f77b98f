"""`certexplain why / why-not / what-if / counterfactual` (docs/explain.md)."""
from __future__ import annotations

from ..cli import emit
from ..errors import QueryError
from .common import add_spec, add_state, add_timeout, envelope, fmt, request_of, state


MAX_K = 100                        # answers asked of one counterfactual search


def register(sub) -> None:
    p = sub.add_parser("why", help="why this behaviour: binding constraints and a sufficient reason")
    add_spec(p)
    add_state(p, trace=True)
    p.add_argument("--request", metavar="B", help="requested behaviour (default: policy.nominal)")
    add_timeout(p, 5.0, "solver budget (s)")
    p.set_defaults(run=run_why)

    p = sub.add_parser("why-not", help="why not behaviour B: violated requirements, blocking cores")
    add_spec(p)
    add_state(p, trace=True)
    p.add_argument("--behaviour", "--behavior", metavar="B", required=True, help="the alternative")
    add_timeout(p, 5.0, "solver budget (s)")
    p.set_defaults(run=run_why_not)

    p = sub.add_parser("what-if", help="decide in a hypothetical state (P unchanged)")
    add_spec(p)
    add_state(p, trace=True)
    p.add_argument("--set", metavar="VAR=VALUE", action="append", required=True, dest="set",
                   help="an assignment (repeatable; VAR+=D and VAR-=D change by D)")
    p.add_argument("--target", metavar="B", help="is B permitted there? if not, how to reach it")
    p.add_argument("--request", metavar="B", help="requested behaviour (default: policy.nominal)")
    _add_search(p)
    p.set_defaults(run=run_what_if)

    p = sub.add_parser("counterfactual", help="the closest state permitting a target behaviour")
    add_spec(p)
    add_state(p, trace=True)
    p.add_argument("--target", metavar="B", required=True, help="the behaviour to reach")
    _add_search(p)
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--robust", action="store_true",
                      help="the whole box of the readings (same uncertainties) must permit the target "
                           "(the default where the spec declares uncertainty)")
    mode.add_argument("--exact", action="store_true",
                      help="judge point readings at their central values, not their boxes")
    p.set_defaults(run=run_counterfactual)


def _add_search(p) -> None:
    p.add_argument("--metric", choices=["l1", "l0", "linf", "l2"], default="l1",
                   help="cost of a change (default l1)")
    p.add_argument("--k", type=int, default=1, metavar="N", help="up to N answers changing different variables")
    add_timeout(p, 5.0, "solver budget (s)")


def _k(args) -> int:
    if not 1 <= args.k <= MAX_K:
        raise QueryError(f"--k must be between 1 and {MAX_K}, got {args.k}")
    return args.k


def run_why(args) -> int:
    env = envelope(args)
    s = state(args, env)
    request = request_of(args)
    if request is not None:
        env.check_behaviour(request, "request")
    a = env.why(s, request, timeout=args.timeout)
    lines = [a.text, "", f"behaviour: {a.behaviour}   (candidate {a.candidate})"]
    for f in a.binding:
        lines.append(f"binding:   {f.id}  margin {fmt(f.margin)}  " + _facts(f))
    rest = [f for f in a.active if f.id not in {b.id for b in a.binding}]
    for f in rest:
        lines.append(f"active:    {f.id}  margin {fmt(f.margin)}  " + _facts(f))
    if a.sufficient_reason is not None:
        facts = ", ".join(f"{k} = {fmt(v)}" for k, v in a.sufficient_reason.items()) or "(none: always)"
        lines.append(f"sufficient reason{'' if a.sufficient_minimal else ' (maybe not minimal)'}: {facts}")
    elif a.note:
        lines.append(f"sufficient reason: {a.note}")
    if hasattr(a, "resume_at"):                   # a tick of a controller with memory
        lines.append(f"t: {fmt(a.t)}   resume_at ({a.candidate}): {fmt(a.resume_at)}")
    emit(args, a.to_json(), "\n".join(lines))
    return 0


def _facts(f) -> str:
    vals = ", ".join(f"{k} = {fmt(v)}" for k, v in list(f.values.items()) + list(f.thresholds.items()))
    return f"[{vals}]"


def run_why_not(args) -> int:
    env = envelope(args)
    s = state(args, env)
    a = env.why_not(s, args.behaviour, timeout=args.timeout)
    lines = [a.text]
    for f in a.violated:
        lines.append(f"violated:  {f.id}  margin {fmt(f.margin)}  {_facts(f)}")
    if a.blocking_cores:
        lines.append("blocking cores: " + "  ".join("{" + ", ".join(c) + "}" for c in a.blocking_cores))
    if not a.cores_complete:
        lines.append("(core enumeration timed out: the list may be incomplete)")
    if hasattr(a, "resume_at"):
        lines.append(f"t: {fmt(a.t)}   resume_at: {fmt(a.resume_at)}"
                     + (f"   (wait {fmt(a.wait)} s)" if a.wait else ""))
    emit(args, a.to_json(), "\n".join(lines))
    return 0


def _cf_lines(c) -> list[str]:
    lines = [c.text, f"status: {c.status}   metric: {c.metric}"]
    if c.cost is not None:
        bound = "none" if c.lower_bound is None else f"{c.lower_bound:.6g}"
        lines.append(f"cost: {c.cost:.6g}   proved lower bound: {bound}")
    for v, ch in c.changes.items():
        lines.append(f"  {v}: {ch['from']} -> {ch['to']}")
    for i, alt in enumerate(c.alternatives, 1):
        moves = ", ".join(f"{v}: {ch['from']} -> {ch['to']}" for v, ch in alt.changes.items())
        lines.append(f"alternative {i} ({alt.status}, cost {alt.cost:.6g}): {moves}")
    if c.blocking_cores:
        lines.append("blocking cores: " + "  ".join("{" + ", ".join(x) + "}" for x in c.blocking_cores))
    return lines


def run_counterfactual(args) -> int:
    env = envelope(args)
    s = state(args, env)
    c = env.counterfactual(s, args.target, metric=args.metric, k=_k(args), timeout=args.timeout,
                           robust=args.robust or None, exact=args.exact)
    emit(args, c.to_json(), "\n".join(_cf_lines(c)))
    return 0


def run_what_if(args) -> int:
    env = envelope(args)
    s = state(args, env)
    a = env.what_if(s, list(args.set), target=args.target, request=request_of(args),
                    metric=args.metric, k=_k(args), timeout=args.timeout)
    lines = [a.text, f"behaviour: {a.before} -> {a.decision.behaviour}"]
    if a.decision.active:
        lines.append(f"active:    {', '.join(a.decision.active)}")
    if a.counterfactual is not None:
        lines += [""] + _cf_lines(a.counterfactual)
    emit(args, a.to_json(), "\n".join(lines))
    return 0
