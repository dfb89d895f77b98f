"""The page's HTTP server: the standard library's ThreadingHTTPServer (one thread per request,
so several tabs are served at once; engine calls are serialised by the View's lock).

    GET  /                      the page (the trace's overview embedded)
    GET  /api/trace             the overview: stretches, margins, behaviours
    GET  /api/tick?t=T          the decision in force at T: why, why-not, map
    GET  /api/scene?t=T[&target=B]   the map at T (with B's counterfactual positions)
    POST /api/ask               {"session", "question"[, "role", "t"]}: one dialogue turn

A request the server cannot answer gets a JSON error: 400 (bad input, named), 404, 405; on a
loopback address, a request naming another host (DNS rebinding) gets 403."""
from __future__ import annotations

import ipaddress
import json
import math
import socket
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from urllib.parse import parse_qs, urlsplit

from ..errors import CertexplainError
from .model import View, error_json
from .page import page

MAX_BODY = 64 * 1024
MAX_QUESTION = 2000


class BadRequest(Exception):
    """A request the server refuses (400 with the message)."""


def finite(obj):
    """`obj` with every non-finite float as JSON can hold it ("Infinity", "-Infinity", null)."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return "Infinity" if obj > 0 else "-Infinity" if obj < 0 else None
    if isinstance(obj, dict):
        return {k: finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite(v) for v in obj]
    return obj


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _number(text: str | None, name: str) -> float:
    if text is None:
        raise BadRequest(f"{name} is required (seconds, e.g. ?{name}=17)")
    try:
        v = float(text)
    except ValueError:
        raise BadRequest(f"{name} must be a number of seconds, got {text!r}") from None
    if not math.isfinite(v):
        raise BadRequest(f"{name} must be a finite number of seconds, got {text!r}")
    return v


def handler_for(view: View, quiet: bool = True):
    """The request handler class bound to one View."""

    class Handler(BaseHTTPRequestHandler):
        server_version = "certexplain-view"
        protocol_version = "HTTP/1.1"

        def log_message(self, fmt, *args):            # no access log on the terminal
            if not quiet:
                super().log_message(fmt, *args)

        def _send(self, status: int, body: bytes, ctype: str) -> None:
            self.send_response(status)
            self.send_header("Content-Type", ctype)
            self.send_header("Content-Length", str(len(body)))
            self.send_header("Cache-Control", "no-store")
            self.send_header("X-Content-Type-Options", "nosniff")
            self.end_headers()
            if self.command != "HEAD":
                self.wfile.write(body)

        def _json(self, status: int, obj) -> None:
            self._send(status, json.dumps(finite(obj), default=str, allow_nan=False).encode(), "application/json")

        def _error(self, status: int, kind: str, message: str) -> None:
            self._json(status, {"error": {"kind": kind, "message": message}})

        def _guard(self, fn) -> None:
            try:
                fn()
            except BadRequest as e:
                self._error(400, "request", str(e))
            except CertexplainError as e:
                self._json(400, error_json(e))
            except (BrokenPipeError, ConnectionResetError):
                pass
            except Exception as e:                     # a bug answers 500, never kills the server
                self._error(500, "internal", f"{type(e).__name__}: {e}")

        def _host_ok(self) -> bool:
            """Served on loopback, only requests that name this machine (a page elsewhere
            whose name resolves here, DNS rebinding, cannot read the trace)."""
            allowed = getattr(self.server, "allowed_hosts", None)
            host = (self.headers.get("Host") or "").strip().lower()
            if allowed is None or host in allowed:
                return True
            self._error(403, "request", f"Host {host!r} is not this server (use http://127.0.0.1:{self.server.server_address[1]}/)")
            return False

        def do_HEAD(self):
            self.do_GET()

        def do_GET(self):
            if not self._host_ok():
                return
            url = urlsplit(self.path)
            q = parse_qs(url.query, keep_blank_values=True)
            one = lambda k: q[k][-1] if k in q else None
            if url.path in ("/", "/index.html"):
                self._guard(lambda: self._send(200, page(view.overview()).encode(), "text/html; charset=utf-8"))
            elif url.path == "/api/trace":
                self._guard(lambda: self._json(200, view.overview()))
            elif url.path == "/api/tick":
                self._guard(lambda: self._json(200, view.tick(_number(one("t"), "t"))))
            elif url.path == "/api/scene":
                self._guard(lambda: self._json(200, view.scene(_number(one("t"), "t"), one("target") or None)))
            elif url.path in ("/api/ask",):
                self._error(405, "request", "POST a JSON object {\"session\", \"question\"} to /api/ask")
            else:
                self._error(404, "request", f"no such page: {url.path}")

        def do_POST(self):
            if not self._host_ok():
                return
            url = urlsplit(self.path)
            if url.path != "/api/ask":
                self._error(404 if not url.path.startswith("/api/") else 405, "request",
                            f"nothing to POST to at {url.path}")
                return
            self._guard(self._ask)

        def _body(self) -> dict:
            try:
                n = int(self.headers.get("Content-Length") or 0)
            except ValueError:
                raise BadRequest("Content-Length must be a number") from None
            if n > MAX_BODY:
                self.close_connection = True
                raise BadRequest(f"the request body is larger than {MAX_BODY // 1024} KiB")
            raw = self.rfile.read(n) if n > 0 else b""
            try:
                body = json.loads(raw.decode("utf-8"))
            except (UnicodeDecodeError, json.JSONDecodeError) as e:
                raise BadRequest(f"the body must be a JSON object: {e}") from None
            if not isinstance(body, dict):
                raise BadRequest("the body must be a JSON object {\"session\", \"question\"}")
            return body

        def _ask(self) -> None:
            body = self._body()
            session, question = body.get("session"), body.get("question")
            role, t = body.get("role", "worker"), body.get("t")
            if not isinstance(session, str) or not 0 < len(session) <= 100:
                raise BadRequest("session must be a string of 1 to 100 characters (one per tab)")
            if not isinstance(question, str) or not question.strip():
                raise BadRequest("question must be a non-empty string")
            if len(question) > MAX_QUESTION:
                raise BadRequest(f"question is longer than {MAX_QUESTION} characters")
            if not isinstance(role, str):
                raise BadRequest("role must be a string (worker or engineer)")
            if t is not None and (isinstance(t, bool) or not isinstance(t, (int, float)) or not math.isfinite(t)):
                raise BadRequest(f"t must be a number of seconds, got {t!r}")
            self._json(200, view.ask(session, question, role, t))

    return Handler


class _ServerV6(ThreadingHTTPServer):
    address_family = socket.AF_INET6


def make_server(view: View, host: str = "127.0.0.1", port: int = 0, quiet: bool = True) -> ThreadingHTTPServer:
    """A bound server (port 0: a free port, see `server.server_address`); not yet serving."""
    cls = _ServerV6 if ":" in host else ThreadingHTTPServer
    srv = cls((host, port), handler_for(view, quiet))
    srv.daemon_threads = True
    if is_loopback(host):
        p = srv.server_address[1]
        srv.allowed_hosts = {f"{h}:{p}" for h in ("127.0.0.1", "localhost", "[::1]", str(host).lower())}
    return srv
