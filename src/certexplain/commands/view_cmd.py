"""`certexplain view SPEC TRACE`: the trace as a page in a browser (docs/view.md)."""
from __future__ import annotations

import json
import sys

from ..cli import emit
from ..errors import QueryError
from .common import add_spec, envelope


def register(sub) -> None:
    p = sub.add_parser("view", help="a page over a trace: timeline, why / why-not, map, margins, ask")
    add_spec(p)
    p.add_argument("trace", metavar="TRACE", help="a recorded decision trace")
    p.add_argument("--port", type=int, default=8765, metavar="N", help="port to serve on (0: a free one; default 8765)")
    p.add_argument("--host", default="127.0.0.1", metavar="HOST",
                   help="address to bind (default 127.0.0.1, this machine only)")
    p.add_argument("--static", metavar="OUT.html",
                   help="write the page as one self-contained file (no ask box) instead of serving")
    p.add_argument("--force", action="store_true", help="with --static: replace OUT even if it is not a page of ours")
    p.set_defaults(run=run)


def _ours(path) -> bool:
    try:
        with open(path, "rb") as f:
            return b'<meta name="generator" content="certexplain view">' in f.read(4096)
    except OSError:
        return False


def run(args) -> int:
    from ..view.model import View
    env = envelope(args)
    view = View(env, args.trace)
    for w in view.trace.warnings:
        print(f"warning: {w}", file=sys.stderr)
    if args.static:
        return _static(args, view)
    if not 0 <= args.port <= 65535:
        raise QueryError(f"--port must be between 0 and 65535, got {args.port}")
    return _serve(args, view)


def _static(args, view) -> int:
    from ..outfile import Replacement, check_target
    from ..view.page import page
    text = page(view.overview(), view.static_ticks())
    out = Replacement(check_target(args.static, what="page", force=args.force, ours=_ours), what="page")
    try:
        out.file.write(text)
        out.commit()
    except BaseException:
        out.discard()
        raise
    emit(args, {"out": args.static, "stretches": len(view.overview()["stretches"]), "bytes": len(text.encode())},
         f"wrote {args.static} ({len(view.overview()['stretches'])} stretches)")
    return 0


def _serve(args, view) -> int:
    from ..view.server import is_loopback, make_server
    view.overview()                       # a trace that cannot be shown fails now, not in the browser
    if not is_loopback(args.host):
        print(f"warning: --host {args.host} is not a loopback address: anyone who can reach this "
              "machine on that port can read the trace and ask questions (there is no login)",
              file=sys.stderr)
    try:
        srv = make_server(view, args.host, args.port)
    except OSError as e:
        raise QueryError(f"cannot serve on {args.host}:{args.port}: {e.strerror or e}") from None
    host, port = srv.server_address[:2]
    shown = f"[{host}]" if ":" in str(host) else host
    url = f"http://{shown}:{port}/"
    try:                                  # Ctrl-C from here on stops the server cleanly (exit 0)
        if args.json:
            print(json.dumps({"url": url, "host": host, "port": port}), flush=True)
        else:
            print(f"serving {view.overview()['trace']} at {url}  (Ctrl-C stops)", flush=True)
        srv.serve_forever(poll_interval=0.2)
    except KeyboardInterrupt:
        pass
    finally:
        srv.server_close()
    if not args.json:
        print("stopped", flush=True)
    return 0
