"""`certexplain export SPEC --format smtlib [--float]`: the envelope as SMT-LIB2 text;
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
    from ..verify.export import smtlib
    env = envelope(args)
    text = smtlib(env, float_model=args.float_model)
    if getattr(args, "json", False):
        import json
        print(json.dumps({"format": "smtlib", "envelope": env.id, "digest": env.digest,
                          "text": text}))
    else:
        print(text, end="")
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
