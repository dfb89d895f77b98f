"""`certexplain export SPEC --format smtlib [--float]`: the envelope as SMT-LIB2 text (a spec
with time: its tick relation, memory as declared inputs; docs/verify.md);
`--format c --out DIR`: the controller as C99 (docs/native.md)."""
from __future__ import annotations

from .common import add_spec, envelope


def register(sub) -> None:
    p = sub.add_parser("export", help="print the envelope in another format (SMT-LIB2)")
    add_spec(p)
    p.add_argument("--format", choices=["smtlib", "c"], default="smtlib",
                   help="smtlib: declarations, and one define-fun per constraint and behaviour; "
                        "c: the controller as C99, DIR/<name>.h and DIR/<name>.c (docs/native.md)")
    p.add_argument("--out", metavar="DIR", help="c: the folder to write <name>.h and <name>.c into")
    p.add_argument("--float", dest="float_model", action="store_true",
                   help="the float model of the runtime (rounding included) instead of exact reals")
    p.set_defaults(run=run)


def run(args) -> int:
    if args.format == "c":
        return _c(args)
    import sys
    from ..verify.export import TICK_NOTE, is_tick, smtlib
    env = envelope(args)
    text = smtlib(env, float_model=args.float_model)
    tick = is_tick(env)
    if getattr(args, "json", False):
        import json
        out = {"format": "smtlib", "envelope": env.id, "digest": env.digest,
               "semantics": "tick" if tick else "state", "text": text}
        if tick:
            cells = list(env.temporal.cell_names)
            out.update(note=TICK_NOTE, memory=[f"memory.{c}" for c in cells],
                       next=[f"next.{c}" for c in cells])
        print(json.dumps(out))
    else:
        print(text, end="")
        if tick:                       # stdout stays SMT-LIB (pipe it to a solver)
            print(f"certexplain export: {TICK_NOTE}", file=sys.stderr)
    return 0


def _c(args) -> int:
    from ..errors import UsageError
    from ..native import export
    if not args.out:
        raise UsageError("export --format c needs --out DIR (the folder for <name>.h and <name>.c)")
    env = envelope(args)
    try:
        paths = export(env, args.out)
    except OSError as e:
        raise UsageError(f"--out {args.out}: cannot write there ({e.strerror or e})") from None
    if getattr(args, "json", False):
        import json
        print(json.dumps({"format": "c", "envelope": env.id, "digest": env.digest,
                          "files": [str(p) for p in paths]}))
    else:
        print("\n".join(str(p) for p in paths))
    return 0
