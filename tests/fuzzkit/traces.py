"""Trace mutants, and what reading one must give: a TraceError naming the file, or records
whose every served decision is the one its state gives (never a forged one)."""
from __future__ import annotations

import json
import random
import traceback
from pathlib import Path

from certexplain.errors import CertexplainError
from certexplain.trace import TraceWriter, open_trace

NOT_RECORDS = ["{}", "[1]", '{"t": "x"}', "null", "3", '"t"', '{"t": NaN}', '{"t": 1e999}',
               '{"t": 0, "state": []}', "[" * 3000, '{"t": ' + "9" * 5000 + "}", "\x00\xff", ""]
FORGERIES = [("behaviour", "fly"), ("behaviour", "continue"), ("behaviour", "stop"), ("candidate", "x"),
             ("active", []), ("binding", ["proximity"]), ("margins", {}), ("request", "manual_follow"),
             ("request", "fly"), ("state", {"human.x": "near"}), ("state", {"nope": 1}), ("t", -5),
             ("t", True), ("margins", {"proximity": "1"}), ("input_errors", "none")]


def write_trace(env, path: Path, states, start: float = 0.0) -> Path:
    with TraceWriter(path, env, replace=True) as w:
        for i, s in enumerate(states):
            w.append(env.decide(s), t=start + i * 0.5)
    return path


def mutate(lines: list[str], rng: random.Random, header_of) -> list[str]:
    """One random edit of a trace's lines (line 0 is the header)."""
    lines = list(lines)
    op = rng.choice(["delete", "duplicate", "swap", "not a record", "forge", "forge", "header",
                     "truncate", "bytes", "concat"])
    i = rng.randrange(1, len(lines)) if len(lines) > 1 else 0
    if op == "delete":
        del lines[i]
    elif op == "duplicate":
        lines.insert(i, lines[i])
    elif op == "swap":
        j = rng.randrange(1, len(lines))
        lines[i], lines[j] = lines[j], lines[i]
    elif op == "not a record":
        lines[i] = rng.choice(NOT_RECORDS)
    elif op == "forge":
        try:
            rec = json.loads(lines[i])
        except (ValueError, RecursionError):
            return lines
        if isinstance(rec, dict) and "format" not in rec:
            k, v = rng.choice(FORGERIES)
            rec[k] = v
            lines[i] = json.dumps(rec)
    elif op == "header":
        lines.insert(i, lines[0] if rng.random() < 0.5 else json.dumps(header_of()))
    elif op == "truncate":
        lines[-1] = lines[-1][: rng.randrange(len(lines[-1]) + 1)]
        lines.append(None)                         # no newline after the cut
    elif op == "bytes":
        s = lines[i]
        j = rng.randrange(len(s) + 1)
        lines[i] = s[:j] + rng.choice(['"', "}", "{", ",", "\\", "\ud800", "é"]) + s[j:]
    elif op == "concat":
        lines += lines[:]
    return lines


def text_of(lines: list) -> bytes:
    if lines and lines[-1] is None:
        body = "\n".join(lines[:-1])
    else:
        body = "\n".join(lines) + "\n"
    return body.encode("utf-8", "surrogatepass")


def exercise(path: Path, env, rng: random.Random) -> tuple[str, str]:
    """Read the trace every way the tools do; (outcome, detail) with outcome one of
    ok / clean error / traceback / unsafe."""
    try:
        tr = open_trace(path, env)
        served = []
        try:
            recs = tr.records()
        except CertexplainError:
            recs = None
        times = [r["t"] for r in recs] if recs else [rng.uniform(-1, 30) for _ in range(3)]
        for t in rng.sample(times, min(4, len(times))) + [1e9, -1e9]:
            served.append(tr.at(t))
        served.append(tr.last())
        served.append(tr.first())
        for b in env.spec.behaviours:
            served.append(tr.latest_with(b, 1e9))
        for rec in served:
            if rec is None:
                continue
            truth = env.decide(rec["state"], request=rec.get("request")).behaviour
            if rec["behaviour"] != truth:
                return "unsafe", f"served {rec['behaviour']!r} at t = {rec['t']}, its state gives {truth!r}"
        return "ok", ""
    except CertexplainError as e:
        if str(path) not in str(e) and path.name not in str(e):
            return "traceback", f"error without the file's name: {e}"
        return "clean error", str(e)
    except Exception:                                 # noqa: BLE001 - that is what we count
        return "traceback", traceback.format_exc(limit=4)
