"""`certexplain export SPEC --format smtlib [--float]`: the envelope as SMT-LIB2 text."""
from __future__ import annotations

from .common import add_spec, envelope


def register(sub) -> None:
    p = sub.add_parser("export", help="print the envelope in another format (SMT-LIB2)")
    add_spec(p)
    p.add_argument("--format", choices=["smtlib"], default="smtlib",
                   help="smtlib: declarations, and one define-fun per constraint and behaviour")
    p.add_argument("--float", dest="float_model", action="store_true",
                   help="the float model of the runtime (rounding included) instead of exact reals")
    p.set_defaults(run=run)


def run(args) -> int:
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
