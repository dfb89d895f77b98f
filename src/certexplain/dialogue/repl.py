"""`chat`: the read-answer loop over one Session.

On a terminal the line is read with readline (line editing, arrow keys, history within the
session, and across sessions with a history file); from a pipe, line by line. With JSON,
every turn prints one JSON object on its own line (JSON Lines) and nothing else is printed."""
from __future__ import annotations

import json
import sys

from ..errors import CertexplainError, QueryError

HELP = """Ask about my decisions in your own words, for example "why did you stop?",
"why didn't you continue?", "what if I step back 2 m?", "was it the forklift?", "do it".
  :at T      discuss the decision at time T        :role worker|engineer
  :history   what was said                         :help   this text       :quit"""


class _Lines:
    """Lines from a terminal (readline, with history) or from any other stream."""

    def __init__(self, stdin, prompt: str, history: str | None):
        self.stdin, self.prompt, self.history = stdin, prompt, history
        self.readline = None
        if stdin.isatty():
            try:
                import readline                   # noqa: F401  (input() edits lines once imported)
                self.readline = readline
            except ImportError:                   # a Python without readline: plain input()
                self.readline = False
            if self.readline and history:
                try:
                    readline.read_history_file(history)
                except OSError:
                    pass

    def __iter__(self):
        while True:
            if self.readline is not None:
                try:
                    line = input(self.prompt)
                except EOFError:
                    return
            else:
                line = self.stdin.readline()
                if not line:
                    return
            yield line.strip()

    def close(self) -> None:
        if self.readline and self.history:
            try:
                self.readline.write_history_file(self.history)
            except OSError as e:
                print(f"warning: cannot write the chat history to {self.history}: {e.strerror}", file=sys.stderr)


def chat(session, *, json_lines: bool = False, history: str | None = None, stdin=None, stdout=None) -> int:
    """Run the conversation until :quit or the end of input; exit code 0."""
    stdin = stdin or sys.stdin
    out = stdout or sys.stdout

    def say(obj: dict, text: str) -> None:
        print(json.dumps(obj, default=str) if json_lines else text, file=out, flush=True)

    env = session.env
    trace = getattr(session.timeline, "trace", None)
    shown = 0

    def notes() -> None:
        """Records whose recorded decision is not what their state gives (re-decided, and
        the re-decided one explained): the trace may be forged or corrupt."""
        nonlocal shown
        new = list(getattr(trace, "notes", []))[shown:]
        for n in new:
            say({"note": n}, f"robot> (note: {n})")
        shown += len(new)

    if not json_lines:
        rec = session.record()
        say({}, f"certexplain chat - {env.id} {env.version}; decision at t = {rec['t']:g}: "
                f"{rec['behaviour']}. :help for help, :quit to leave.")
    notes()
    lines = _Lines(stdin, "" if json_lines else "you> ", history)
    try:
        for line in lines:
            if not line:
                continue
            try:
                if line.startswith(":"):
                    if _command(session, line, say) == "quit":
                        break
                    continue
                a = session.ask(line)
                say({"said": line, **a.to_json()}, f"robot> {a.text}")
            except CertexplainError as e:
                say({"said": line, "error": {"kind": type(e).__name__, "message": str(e), "location": None}},
                    f"robot> {e}")
            finally:
                notes()
    finally:
        lines.close()
    return 0


def _command(session, line: str, say) -> str | None:
    from .session import check_role
    cmd, _, arg = line[1:].partition(" ")
    if cmd in ("quit", "q", "exit"):
        return "quit"
    if cmd == "help":
        say({"command": "help", "help": HELP}, HELP)
    elif cmd == "at":
        try:
            t = float(arg)
        except ValueError:
            raise QueryError(":at needs a time in seconds, for example :at 17") from None
        session.at(t)
        r = session.record()
        say({"command": "at", "t": r["t"], "behaviour": r["behaviour"]}, f"[t = {r['t']:g}: {r['behaviour']}]")
    elif cmd == "role":
        session.role = check_role(arg.strip())
        say({"command": "role", "role": session.role}, f"[role: {session.role}]")
    elif cmd == "history":
        items = session.memory.history
        say({"command": "history", "history": [{"said": q, "answer": a} for q, a in items]},
            "\n".join(f"you> {q}\nrobot> {a}" for q, a in items))
    else:
        raise QueryError(f"unknown command :{cmd} (:help lists them)")
    return None
