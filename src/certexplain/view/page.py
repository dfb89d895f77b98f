"""The page: one HTML file with its style and script inline (package data in
`certexplain/view/assets`; nothing is fetched from elsewhere), the data embedded as JSON."""
from __future__ import annotations

import html
import json
import re
from importlib import resources


def _asset(name: str) -> str:
    return resources.files("certexplain.view").joinpath("assets", name).read_text(encoding="utf-8")


def _embed(obj) -> str:
    """JSON safe inside a <script> element (no `<`, so no `</script>` or `<!--`)."""
    from .server import finite
    return json.dumps(finite(obj), default=str, allow_nan=False).replace("<", "\\u003c")


def page(overview: dict, ticks: dict | None = None) -> str:
    """The page over one trace. With `ticks` ({stretch index: tick}) it is static: every
    explanation is embedded and there is no ask box; else it asks the server."""
    static = ticks is not None
    title = f"certexplain view: {overview['envelope']} {overview['version']} / {overview['trace']}"
    data = {"mode": "static" if static else "server", "overview": overview}
    if static:
        data["ticks"] = {str(k): v for k, v in ticks.items()}
    parts = {"title": html.escape(title), "mode": "static" if static else "server",
             "style": _asset("page.css"), "script": _asset("page.js"),
             "ask": "" if static else _asset("ask.html"), "data": _embed(data)}
    return re.sub(r"\{\{(\w+)\}\}", lambda m: parts[m.group(1)], _asset("page.html"))
