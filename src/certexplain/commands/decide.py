"""`certexplain decide SPEC --state FILE [--request B]`."""
from __future__ import annotations

from ..cli import emit
from .common import add_spec, add_state, envelope, fmt, request_of, state, table


def register(sub) -> None:
    p = sub.add_parser("decide", help="decide the behaviour for a state")
    add_spec(p)
    add_state(p, trace=True)
    p.add_argument("--request", metavar="B", help="requested behaviour (default: policy.nominal)")
    p.set_defaults(run=run)


def render(env, d) -> str:
    lines = [f"behaviour: {d.behaviour}" + (f"   (candidate {d.candidate})" if d.behaviour != d.candidate else "")]
    if d.binding:
        lines.append(f"binding:   {', '.join(d.binding)}")
    if d.active:
        lines.append(f"active:    {', '.join(d.active)}")
    rows = []
    for cid, m in d.margins.items():
        c = env.spec.constraints[cid]
        unit = d.unit(cid)
        shown = fmt(m) + (f" {unit}" if unit else "") if m != float("-inf") else "-"
        status = "holds" if m >= 0 else "VIOLATED"
        if d.highs and d.status[cid] == "uncertain":     # over the readings' box
            status = "UNCERTAIN"
        rows.append([cid, status, shown, c.text])
    lines += ["", table(rows, ["constraint", "status", "margin", "condition"])]
    for e in d.input_errors:
        what = e.get("variable") or e.get("constraint")
        lines.append(f"input error: {what}: {e['problem']}")
    return "\n".join(lines)


def run(args) -> int:
    env = envelope(args)
    s = state(args, env)
    request = request_of(args)
    if request is not None:
        env.check_behaviour(request, "request")
    d = env.decide(s, request=request)
    emit(args, d.to_json(), render(env, d))
    return 0
