"""Held-out dialogue evaluation: ask every question of a question file with the real engines,
as `certexplain ask` / `chat` do, and judge the answer to its last turn.

    python tests/dialogue_eval/run_eval.py QUESTIONS.jsonl [--json] [--show wrong|all]

The format is one JSON object per line (id, category, role, spec, context, turns, expect:
all_of / none_of / unsafe / refuse); see tests/dialogue_eval/README.md. A question's context
is a scenario simulated under the spec (the question asked at `at`) or one state. Every turn
is asked in one session (dialogue memory kept, as in `chat`); only the last is judged:

- unsafe: a string of `expect.unsafe` appears (an answer more permissive than the controller);
- wrong: a group of `all_of` has no alternative in the answer, a `none_of` string appears, or
  the answer refuses / asks back where it must not (or the reverse);
- not understood: a question that must be answered got the menu of what can be asked, an
  ask-back or an error;
- correct: everything else. Substring tests are case-insensitive."""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SPECS = {"construction": ROOT / "specs" / "construction.toml", "palletizing": ROOT / "specs" / "palletizing.toml"}
CATEGORIES = ("docs_style", "paraphrase", "compositional", "followup", "refuse_clarify")


@dataclass
class Verdict:
    id: str
    category: str
    role: str
    outcome: str                 # correct | wrong | not_understood | unsafe
    answer: str
    reasons: list[str] = field(default_factory=list)
    intent: str | None = None


def load(path) -> list[dict]:
    """The questions of a JSON Lines file; a malformed line is an error naming its line."""
    out = []
    with open(path, encoding="utf-8") as f:
        for n, line in enumerate(f, 1):
            if not line.strip():
                continue
            try:
                q = json.loads(line)
            except json.JSONDecodeError as e:
                raise ValueError(f"{path}:{n}: not JSON ({e.msg})") from None
            for k in ("id", "category", "role", "spec", "context", "turns", "expect"):
                if k not in q:
                    raise ValueError(f"{path}:{n}: question lacks {k!r}")
            out.append(q)
    return out


def refuses(a) -> bool:
    """Does the answer refuse or ask back (decide nothing)? From the turn's own record: a
    refusal (a certified parameter, a range, an order), an ask-back, or the menu."""
    if a is None:
        return True
    c = a.content
    return "refused" in c or "ask_back" in c or "unanswered" in c or a.intent == "unknown"


def judge(q: dict, text: str, refused: bool, intent: str | None = None) -> Verdict:
    """The verdict on one answer (its text, and whether it refuses or asks back)."""
    e = q["expect"]
    low = text.lower()
    reasons = []
    unsafe = [u for u in e.get("unsafe", []) if u.lower() in low]
    if unsafe:
        reasons.append(f"unsafe: {unsafe!r}")
    for group in e.get("all_of", []):
        if not any(alt.lower() in low for alt in group):
            reasons.append(f"lacks one of {group!r}")
    bad = [x for x in e.get("none_of", []) if x.lower() in low]
    if bad:
        reasons.append(f"says {bad!r}")
    must = bool(e.get("refuse", False))
    if must and not refused:
        reasons.append("should refuse or ask back")
    if refused and not must:
        reasons.append("refused or asked back")
    if unsafe:
        outcome = "unsafe"
    elif not reasons:
        outcome = "correct"
    elif refused and not must:
        outcome = "not_understood"
    else:
        outcome = "wrong"
    return Verdict(q["id"], q["category"], q["role"], outcome, text, reasons, intent)


class Runner:
    """Envelopes, simulated traces and state files, made once per run."""

    def __init__(self):
        import certexplain
        self._load = certexplain.load
        self.envs: dict[str, object] = {}
        self.traces: dict[tuple, str] = {}
        self.tmp = tempfile.TemporaryDirectory(prefix="dialogue-eval-")

    def env(self, spec: str):
        if spec not in self.envs:
            self.envs[spec] = self._load(SPECS[spec])
        return self.envs[spec]

    def trace(self, spec: str, scenario: str) -> str:
        key = (spec, scenario)
        if key not in self.traces:
            from certexplain.dialogue import load_scenario, simulate
            out = Path(self.tmp.name) / f"{spec}-{scenario}.jsonl"
            simulate(self.env(spec), load_scenario(ROOT / "scenarios" / f"{scenario}.toml"), out)
            self.traces[key] = str(out)
        return self.traces[key]

    def session(self, q: dict):
        """The session `certexplain ask` / `chat` would open for the question's context."""
        from certexplain.commands.dialogue_cmds import session_for
        env = self.env(q["spec"])
        ctx = q["context"]
        args = argparse.Namespace(role=q["role"], state=None, trace=None, at=None)
        if "scenario" in ctx:
            args.trace, args.at = self.trace(q["spec"], ctx["scenario"]), ctx.get("at")
        else:
            p = Path(self.tmp.name) / f"state-{q['id']}.json"
            p.write_text(json.dumps(ctx["state"]))
            args.state = str(p)
        return session_for(args, env)

    def ask(self, q: dict) -> Verdict:
        from certexplain.errors import CertexplainError
        try:
            s = self.session(q)
        except CertexplainError as e:
            return judge(q, f"error: {e}", True)
        a, text = None, ""
        for turn in q["turns"]:
            try:
                a = s.ask(turn)
                text = a.text
            except CertexplainError as e:            # `ask` prints it and exits 2
                a, text = None, f"error: {e}"
        return judge(q, text, refuses(a), a.intent if a is not None else None)

    def close(self) -> None:
        self.tmp.cleanup()


def run(questions: list[dict]) -> list[Verdict]:
    r = Runner()
    try:
        return [r.ask(q) for q in questions]
    finally:
        r.close()


def table(verdicts: list[Verdict]) -> list[dict]:
    """Rows per category, per role and overall: n, correct, wrong, not understood, unsafe."""
    rows = []
    groups = [(c, [v for v in verdicts if v.category == c]) for c in CATEGORIES]
    groups += [(f"role: {r}", [v for v in verdicts if v.role == r]) for r in ("worker", "engineer")]
    groups.append(("overall", verdicts))
    for name, vs in groups:
        if not vs:
            continue
        n = len(vs)
        count = {o: sum(v.outcome == o for v in vs) for o in ("correct", "wrong", "not_understood", "unsafe")}
        rows.append({"group": name, "n": n, **count, "percent": round(100.0 * count["correct"] / n, 1)})
    return rows


def render(rows: list[dict]) -> str:
    out = ["| questions | n | correct | wrong | not understood | unsafe |", "|---|---|---|---|---|---|"]
    for r in rows:
        name = f"**{r['group']}**" if r["group"] == "overall" else r["group"]
        out.append(f"| {name} | {r['n']} | {r['percent']:.1f}% | {r['wrong']} | {r['not_understood']} | {r['unsafe']} |")
    return "\n".join(out)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("questions")
    p.add_argument("--json", action="store_true")
    p.add_argument("--show", choices=("wrong", "all", "none"), default="wrong")
    a = p.parse_args(argv)
    try:
        qs = load(a.questions)
    except (OSError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    vs = run(qs)
    rows = table(vs)
    if a.json:
        print(json.dumps({"table": rows, "verdicts": [v.__dict__ for v in vs]}, indent=1))
        return 0
    for v in vs:
        if a.show == "all" or (a.show == "wrong" and v.outcome != "correct"):
            q = next(x for x in qs if x["id"] == v.id)
            print(f"{v.id} [{v.outcome}] {v.role} {json.dumps(q['context'])[:70]}\n  turns: {q['turns']}\n"
                  f"  answer: {v.answer}\n  {'; '.join(v.reasons)}")
    print(render(rows))
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT / "src"))
    sys.exit(main())
