"""`simulate`, `ask`, `chat`, `demo`, `plot`: the dialogue over recorded traces (issue 5)."""
from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path

from ..cli import emit
from ..errors import QueryError
from .common import add_spec, envelope, state as read_state


def register(sub) -> None:
    p = sub.add_parser("simulate", help="run the controller over a scenario and record the trace")
    add_spec(p)
    p.add_argument("scenario", metavar="SCENARIO", help="scenario (TOML)")
    p.add_argument("--trace", metavar="OUT", required=True,
                   help="trace file to write (JSON Lines; Parquet or MCAP by a .parquet or .mcap name)")
    p.add_argument("--force", action="store_true",
                   help="replace OUT even if it is not a certexplain trace")
    p.add_argument("--role", default="worker", help="role for the scenario's dialogue turns")
    p.set_defaults(run=run_simulate)

    p = sub.add_parser("ask", help="ask one question about a decision")
    add_spec(p)
    _add_source(p)
    p.add_argument("--at", type=float, metavar="T", help="time in the trace (default: the last decision)")
    p.add_argument("question", metavar="QUESTION")
    p.add_argument("--role", default="worker", help="worker (plain words) or engineer (ids, margins, P)")
    p.set_defaults(run=run_ask)

    p = sub.add_parser("chat", help="talk with the robot about its decisions (REPL)")
    add_spec(p)
    _add_source(p)
    p.add_argument("--at", type=float, metavar="T", help="time to start at (default: the last decision)")
    p.add_argument("--role", default="worker", help="worker or engineer")
    p.add_argument("--history", metavar="FILE", help="keep the typed lines here across sessions (on a terminal)")
    p.set_defaults(run=run_chat)

    p = sub.add_parser("demo", help="the paper's construction conversation, end to end")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--role", default="worker", help="worker or engineer")
    p.add_argument("--trace", "--keep-trace", metavar="OUT",
                   help="keep the simulated trace here (default: a temporary file, removed)")
    p.add_argument("--force", action="store_true",
                   help="replace OUT even if it is not a certexplain trace")
    p.set_defaults(run=run_demo)

    p = sub.add_parser("plot", help="margins over time, behaviour bands; or a top-down map")
    p.add_argument("trace", metavar="TRACE")
    p.add_argument("--out", metavar="PNG", required=True)
    p.add_argument("--spec", metavar="SPEC", help="the envelope (needed for --map)")
    p.add_argument("--at", type=float, metavar="T", help="mark this time (and map this state)")
    p.add_argument("--map", action="store_true", help="draw a top-down map of the state at --at")
    p.add_argument("--target", metavar="B", help="with --map: draw the counterfactual state for B")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(run=run_plot)


def _add_source(p) -> None:
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--state", metavar="FILE", help="one state (JSON object)")
    g.add_argument("--trace", metavar="FILE", help="a recorded decision trace")


def session_for(args, env):
    from ..dialogue.session import Session, check_role
    from ..dialogue.timeline import StateTimeline, TraceTimeline
    check_role(args.role)
    if args.state is not None:
        if args.at is not None:
            raise QueryError("--at applies to --trace only")
        tl = StateTimeline(env, read_state(args, env))
    else:
        tl = TraceTimeline(args.trace, env)
    return Session(env, tl, role=args.role, t=args.at, cores=True)


def run_ask(args) -> int:
    env = envelope(args)
    s = session_for(args, env)
    a = s.ask(args.question)
    payload, text = a.to_json(), a.text
    notes = _notes(s)
    if notes:
        payload["trace_notes"] = notes
        text += "".join(f"\nNote: {n}" for n in notes)
    emit(args, payload, text)
    _warn(s)
    return 0


def _warn(s) -> None:
    """A torn last record (the writer stopped mid-line) is ignored, and said so on stderr."""
    trace = getattr(s.timeline, "trace", None)
    for w in (trace.warnings if trace is not None else []):
        print(f"warning: {w}", file=sys.stderr)


def _notes(s, seen: int = 0) -> list[str]:
    """Records whose recorded decision is not what their state gives (re-decided, and the
    re-decided one explained): the trace may be forged or corrupt."""
    trace = getattr(s.timeline, "trace", None)
    return list(trace.notes[seen:]) if trace is not None else []



def run_chat(args) -> int:
    from ..dialogue.repl import chat
    env = envelope(args)
    return chat(session_for(args, env), json_lines=args.json, history=args.history)


def run_simulate(args) -> int:
    from ..dialogue.scenario import load_scenario
    from ..dialogue.simulate import simulate
    from ..dialogue.session import check_role
    env = envelope(args)
    check_role(args.role)
    sc = load_scenario(args.scenario)
    r = simulate(env, sc, args.trace, role=args.role, force=args.force)
    lines = [f"{sc.id}: {r.ticks} ticks -> {args.trace}",
             "decisions: " + ", ".join(f"{b} {n}" for b, n in r.decisions.items())]
    lines += [f"  t={c['t']:>6g}  {c['behaviour']}" + (f"  ({', '.join(c['binding'])})" if c['binding'] else "")
              for c in r.changes]
    for turn in r.turns:
        lines += [f"t={turn.t:g} [{turn.behaviour}] human: {turn.said}", f"{'':>{len(f't={turn.t:g}')}} robot: {turn.answer.text}"]
    emit(args, r.to_json(), "\n".join(lines))
    return 0


def shipped(name: str) -> Path:
    """A file the package ships (package data; see certexplain.resources)."""
    from ..resources import scenario_path, spec_path
    return spec_path(name) if name.endswith("construction.toml") else scenario_path(name)


def run_demo(args) -> int:
    from ..dialogue.scenario import load_scenario
    from ..dialogue.simulate import simulate
    from ..dialogue.session import check_role
    from ..envelope import load
    check_role(args.role)
    sc = load_scenario(shipped("forklift_occlusion.toml"))
    spec = Path(sc.file).parent / sc.spec if sc.spec else None
    env = load(spec if spec is not None and spec.exists() else shipped("construction.toml"))
    scratch = None if args.trace else tempfile.TemporaryDirectory(prefix="certexplain-demo-")
    out = args.trace or str(Path(scratch.name) / "forklift.trace.jsonl")
    printed = []

    def show(turn):
        if not args.json:
            print(f"\n[t = {turn.t:g} s | robot: {_before(turn)}]")
            print(f"  Human: {turn.said}")
            print(f"  Robot: {turn.answer.text}")
            if turn.answer.intent == "command":
                print(f"  [controller: request {turn.answer.request} -> {turn.behaviour}]")
        printed.append(turn)

    if not args.json:
        print(f"certexplain demo: {sc.description}\n(envelope {env.id} {env.version}, "
              f"digest {env.digest[:12]}; scenario {sc.id}, {sc.ticks} ticks at {sc.rate:g} Hz)")
    try:
        r = simulate(env, sc, out, role=args.role, on_turn=show, force=args.force)
        after = _epilogue(env, args, show)
    finally:
        if scratch is not None:
            scratch.cleanup()               # the trace is kept only when asked (--trace OUT)
    from ..dialogue.uncertain import demo_turns           # a decision only uncertainty explains
    coda = demo_turns(env, args.role)
    if args.json:
        print(json.dumps({**r.to_json(), "trace": args.trace,
                          **({"epilogue": after.to_json()} if after is not None else {}),
                          **({"uncertainty": [{"said": q, **a.to_json()} for q, a in coda]} if coda else {})},
                         default=str))
    else:
        if coda:
            print("\n[after the run: perception knows the worker's position to within 0.1 m and "
                  "visibility to within 0.02 | the worker stands 1.55 m in front]")
            for q, a in coda:
                print(f"  Human: {q}\n  Robot: {a.text}")
        print("\nDecisions over the run: " + " -> ".join(f"{c['behaviour']}@{c['t']:g}s" for c in r.changes))
        print(f"Trace: {out}\nAsk more:  certexplain chat {shipped('construction.toml')} --trace {out}"
              if args.trace else "Keep the trace with `certexplain demo --trace FILE` and ask "
              "more with `certexplain chat SPEC --trace FILE`.")
    return 0


def _epilogue(env, args, show):
    """The occlusion clears: the robot keeps to slow mode while the view settles
    (scenarios/forklift_clears.toml), asked why and when it goes again (docs/time.md)."""
    from ..dialogue.scenario import load_scenario
    from ..dialogue.simulate import simulate
    if getattr(env, "temporal", None) is None:
        return None
    sc = load_scenario(shipped("forklift_clears.toml"))
    if not args.json:
        print(f"\n--- later: {sc.description} ({sc.ticks} ticks at {sc.rate:g} Hz)")
    with tempfile.TemporaryDirectory(prefix="certexplain-demo-") as d:
        return simulate(env, sc, str(Path(d) / "clears.trace.jsonl"), role=args.role, on_turn=show)


def _before(turn) -> str:
    b = turn.answer.behaviour if turn.answer.intent != "command" else turn.answer.decision.behaviour
    return f"{b}" if turn.answer.intent != "command" else f"request judged -> {b}"


MAP_READINGS = ("human.x", "human.y", "robot.x", "robot.y", "env.visibility")


def _image(out: str):
    """The checked target of `plot --out` and its temporary file (same folder, same suffix)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from ..outfile import Replacement, check_target
    formats = FigureCanvasAgg.get_supported_filetypes()
    suffix = Path(out).suffix.lower().lstrip(".")
    target = check_target(out, what="plot")
    if suffix not in formats:
        raise QueryError(f"--out {out}: name the image with its format, e.g. plot.png "
                         f"(formats: {', '.join(sorted(formats))})")
    return Replacement(target, what="plot", suffix="." + suffix)


def _mappable(env, tr, at) -> None:
    """The state a map draws must have usable positions (and visibility)."""
    from ..state import reading_problem
    rec = tr.at(at) if at is not None else tr.last()
    if rec is None:
        return
    for v in MAP_READINGS:
        if v in env.spec.variables:
            problem = reading_problem(env.spec.variables[v], rec["state"].get(v))
            if problem:
                raise QueryError(f"no map of t = {rec['t']:g}: the reading of {v} is unusable ({problem})")


def run_plot(args) -> int:
    from ..dialogue.plot import plot_map, plot_timeline
    from ..envelope import load
    from ..trace import open_trace
    env = load(args.spec) if args.spec else None
    tr = open_trace(args.trace, env)
    if args.map and env is None:
        raise QueryError("--map needs --spec SPEC (positions and P come from the envelope)")
    if not args.map and args.target:
        raise QueryError("--target applies to --map")
    if args.map:
        _mappable(env, tr, args.at)
    out = _image(args.out)
    try:
        if args.map:
            info = plot_map(env, tr, str(out.tmp), at=args.at, target=args.target)
        else:
            info = plot_timeline(tr, str(out.tmp), at=args.at, env=env)
        written = out.commit()
    except BaseException:
        out.discard()
        raise
    info["out"] = str(args.out)
    emit(args, info, f"wrote {args.out}" + (f" ({written})" if str(written) != str(Path(args.out).absolute()) else ""))
    return 0
