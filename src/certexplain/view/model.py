"""What the page shows, each piece from the engines: the trace's stretches of equal behaviour,
the margins over time, one tick's `why` / `why-not` and map, and the dialogue's answers (one
session, with its memory, per browser tab). Nothing here decides: every decision is the
envelope's (`Trace.redecide`, `env.why`, `env.why_not`, `Session.ask`)."""
from __future__ import annotations

import math
import threading
from collections import OrderedDict
from pathlib import Path

from ..decision import margin_json
from ..errors import CertexplainError, QueryError
from ..trace import open_trace
from .scene import layout_of, scene

MAX_POINTS = 4000           # about this many margin samples go to the page (behaviour changes kept)
MAX_STATIC = 500            # stretches a static page explains (each one's first tick)
MAX_SESSIONS = 64           # browser tabs remembered (the least recently used is forgotten)
PALETTE = ["#4caf50", "#ffc107", "#ff7043", "#e53935", "#42a5f5", "#ab47bc", "#8d6e63", "#26c6da"]


def _short(v):
    """A margin for the page as a trace writes it (a number, "Infinity", "-Infinity" or null),
    a number to 6 significant digits (the page draws it, it does not judge it)."""
    if isinstance(v, str):
        return v if v in ("Infinity", "-Infinity") else None
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        m = margin_json(float(v))
        return float(f"{m:.6g}") if isinstance(m, float) else m
    return None


class View:
    """One envelope and one trace, as the page sees them. Engine calls are serialised (one
    lock): the HTTP server answers several tabs at once, the solvers one question at a time."""

    def __init__(self, env, trace_path: str | Path):
        self.env = env
        self.path = str(trace_path)
        self.trace = open_trace(trace_path, env)
        self.lock = threading.RLock()
        self.sessions: OrderedDict[str, object] = OrderedDict()
        try:
            self.layout = layout_of(env)
        except QueryError as e:
            self.layout, self.no_map = None, str(e)
        self._overview = None

    # the whole trace ---------------------------------------------------------------
    def overview(self) -> dict:
        """Header, stretches of equal behaviour (each with its first tick's binding
        constraints, re-decided from its state), constraints and margins over time."""
        if self._overview is not None:
            return self._overview
        starts, samples, n, last, limit = [], [], 0, None, 2 * MAX_POINTS
        for rec in self.trace:
            n += 1
            if last is None or rec["behaviour"] != last["behaviour"]:
                starts.append(rec)
            last = rec
            samples.append((rec["t"], rec["behaviour"], rec["margins"]))
            if len(samples) > limit:
                samples = _thin(samples)
                limit = max(limit, 2 * len(samples))     # a trace that flaps keeps every change
        if last is None:
            raise QueryError(f"{self.path}: the trace has no decisions to show")
        if samples[-1][0] != last["t"]:
            samples.append((last["t"], last["behaviour"], last["margins"]))
        stretches = []
        with self.lock:
            for i, rec in enumerate(starts):
                served = self.trace.redecide(rec)
                end = starts[i + 1]["t"] if i + 1 < len(starts) else last["t"]
                stretches.append({"behaviour": rec["behaviour"], "t_start": rec["t"], "t_end": end,
                                  "binding": list(served["binding"]), "decided": served["behaviour"]})
        cids = list(samples[0][2])
        ts = [r[0] for r in samples]
        series = {c: [_short(r[2].get(c)) for r in samples] for c in cids}
        behaviours = list(self.env.spec.behaviours)
        h = self.trace.header
        self._overview = {
            "envelope": h.get("envelope"), "version": h.get("version"), "digest": h.get("digest"),
            "trace": Path(self.path).name, "ticks": n, "span": [samples[0][0], last["t"]],
            "behaviours": [{"id": b, "colour": PALETTE[i % len(PALETTE)]} for i, b in enumerate(behaviours)],
            "stretches": stretches, "constraints": cids, "margins": {"t": ts, "series": series},
            "map": self.layout is not None, "notes": list(self.trace.notes),
            "warnings": list(self.trace.warnings)}
        return self._overview

    # one tick ----------------------------------------------------------------------
    def record(self, t: float) -> dict:
        lo, hi = self.overview()["span"]
        if not (isinstance(t, (int, float)) and math.isfinite(t)):
            raise QueryError(f"t must be a number of seconds, got {t!r}")
        if not lo <= t <= hi:
            raise QueryError(f"time {t:g} is outside the trace (it runs from t = {lo:g} to {hi:g})")
        rec = self.trace.at(t)
        if rec is None:
            raise QueryError(f"no decision recorded at or before t = {t:g}")
        return rec

    def tick(self, t: float) -> dict:
        """The decision in force at t: `why` (binding constraints, their margins, the
        sufficient reason), `why-not` for every other behaviour, and the map."""
        with self.lock:
            rec = self.record(t)
            state, request = rec["state"], rec.get("request")
            why = self.env.why(state, request)
            wj = why.to_json()
            why_not = []
            for b in self.env.spec.behaviours:
                if b == rec["behaviour"]:
                    continue
                wn = self.env.why_not(state, b)
                why_not.append({"behaviour": b, "permitted": wn.to_json().get("permitted"),
                                "violated": [f.id for f in wn.violated], "text": wn.text})
            out = {"t": rec["t"], "asked": t, "behaviour": rec["behaviour"], "request": request,
                   "why": {"text": why.text, "binding": list(wj.get("binding", [])),
                           "active": list(wj.get("active", [])),
                           "margins": {c: _short(v.get("margin")) for c, v in wj.get("constraints", {}).items()},
                           "sufficient_reason": wj.get("sufficient_reason")},
                   "why_not": why_not, "notes": [n for n in self.trace.notes if f"record at t = {rec['t']:g} " in n]}
            if "resume_at" in wj:
                out["why"]["resume_at"] = wj["resume_at"]
            out["scene"] = self.scene_of(rec)
        return out

    def static_ticks(self) -> dict[int, dict]:
        """The first tick of each stretch (up to MAX_STATIC), explained: what a static page holds."""
        return {i: self.tick(s["t_start"]) for i, s in enumerate(self.overview()["stretches"][:MAX_STATIC])}

    def scene_of(self, rec: dict, **kw) -> dict | None:
        if self.layout is None:
            return None
        try:
            return scene(self.env, rec, layout=self.layout, **kw).to_json()
        except QueryError as e:                   # an unusable position: said, not drawn
            return {"error": str(e)}

    def scene(self, t: float, target: str | None = None) -> dict:
        with self.lock:
            rec = self.record(t)
            if target is not None:
                self.env.check_behaviour(target, "target")
            if self.layout is None:
                raise QueryError(self.no_map)
            return scene(self.env, rec, layout=self.layout, target=target).to_json()

    # the dialogue ------------------------------------------------------------------
    def session(self, key: str, role: str):
        """The tab's session (made on first use), its role set for this turn."""
        from ..dialogue.session import Session, check_role
        from ..dialogue.timeline import TraceTimeline
        check_role(role)
        s = self.sessions.get(key)
        if s is None:
            s = Session(self.env, TraceTimeline(self.path, self.env), role=role, cores=True)
            self.sessions[key] = s
            while len(self.sessions) > MAX_SESSIONS:
                self.sessions.popitem(last=False)
        self.sessions.move_to_end(key)
        s.role = role
        return s

    def ask(self, key: str, question: str, role: str = "worker", t: float | None = None) -> dict:
        """One turn of the tab's conversation, at time t when given (the tick shown): the
        dialogue's answer (as `certexplain ask --json` gives it) and, for a what-if or a
        counterfactual, the map with the positions it moves."""
        with self.lock:
            s = self.session(key, role)
            if t is not None:
                self.record(t)
                s.at(t)
            before = len(s.timeline.trace.notes)
            a = s.ask(question)
            out = {"said": question, **a.to_json()}
            notes = s.timeline.trace.notes[before:]       # as `ask` and `chat` add them to a turn
            if notes:
                out["trace_notes"] = notes
                out["answer"] = a.text + "".join(f"\nNote: {n}" for n in notes)
            moved = _positions(out.get("changes"))
            cf = out.get("counterfactual")
            reached = _positions(cf.get("changes")) if isinstance(cf, dict) else {}
            if (moved or reached) and self.layout is not None:
                rec = s.record()
                out["scene"] = self.scene_of(rec, what_if=moved or None, reached=reached or None)
        return out


def _thin(samples: list) -> list:
    """Every other sample, the first and last and each behaviour change's two sides kept."""
    last = len(samples) - 1
    return [x for i, x in enumerate(samples)
            if i % 2 == 0 or i == last or x[1] != samples[i - 1][1] or samples[i + 1][1] != x[1]]


def _positions(changes) -> dict:
    """{var: new value} of a what-if's or counterfactual's changes."""
    if not isinstance(changes, dict):
        return {}
    return {k: v["to"] for k, v in changes.items() if isinstance(v, dict) and "to" in v}


def error_json(e: Exception) -> dict:
    """`{"error": {kind, message[, location]}}` as the CLI's --json gives it."""
    if isinstance(e, CertexplainError):
        from ..commands.errors import error_object
        return {"error": error_object(e)}
    return {"error": {"kind": "request", "message": str(e)}}
