"""A dialogue session: E = Explain(D_t, Q, M_t) turn by turn (paper eq. 1).

The session reads decisions from a timeline (a trace, a live simulation or one state),
keeps the dialogue memory, and sends commands to a controller, which decides with
`Envelope.decide` as it always does."""
from __future__ import annotations

from ..errors import QueryError
from . import answer as answers
from .answer import Answer
from .lexicon import lexicon_of
from .memory import Memory
from .respond import ROLES, Speaker
from .timeline import Timeline
from ..members import members
from .parse import Reading, read


class Controller:
    """Judges a request on the state under discussion (a recorded trace or a state file):
    what the controller decides for that request there. Nothing is executed."""

    def __init__(self, env, session: "Session"):
        self.env, self.session = env, session
        self.t = None

    def request(self, behaviour: str):
        rec = self.session.record()
        return self.env.decide(rec["state"], request=self.env.check_behaviour(behaviour, "request"))


def check_role(role: str) -> str:
    if role not in ROLES:
        raise QueryError(f"role {role!r} is not known (roles: {', '.join(ROLES)})")
    return role


class Session:
    """Turns of one conversation over one timeline."""

    def __init__(self, env, timeline: Timeline, *, role: str = "worker", t: float | None = None,
                 controller=None, cores: bool = False):
        self.env = env
        self.lex = lexicon_of(env)
        self.timeline = timeline
        self.role = check_role(role)
        self.memory = Memory()
        self.speaker = Speaker(env, self.lex)
        self.voice = self.speaker.v
        self.controller = controller or Controller(env, self)
        self.cores = cores
        self.t = None
        if t is not None:
            self.at(t)

    def at(self, t: float) -> None:
        """Discuss the decision in force at time t (within the recording)."""
        self.t = self.timeline.check_time(float(t))

    def record(self) -> dict:
        rec = self.timeline.at(self.t) if self.t is not None else self.timeline.last()
        if rec is None:
            raise QueryError("no decision recorded yet")
        return rec

    def ask(self, text: str, role: str | None = None) -> Answer:
        """Answer one utterance; the memory carries over to the next."""
        role = check_role(role or self.role)
        if not isinstance(text, str) or not text.strip():
            raise QueryError("ask a question, for example \"why did you stop?\"")
        try:
            r = read(text, self.lex, self._names())
            q = r.query
            if q.at is not None:
                self.at(q.at)                 # "why did you stop at 17 s?"
            rec = self.record()
            a = self._answer(r, rec, role)
        except (TypeError, KeyError, ValueError, ArithmeticError, AttributeError, IndexError) as e:
            # a bug must not kill a chat or print a traceback: one turn fails, with the reason
            raise QueryError(f"I could not answer that ({type(e).__name__}: {e}); "
                             "please rephrase, or report this question") from e
        self.memory.last_intent = a.intent
        self.memory.history.append((text, a.text))
        return a

    def _names(self) -> frozenset:
        """The ids of the collection members in the state under discussion (words a question
        may use: "what if ana were 3 m away?")."""
        try:
            state = self.record()["state"]
        except QueryError:
            return frozenset()
        out = set()
        for cname in self.env.spec.collections:
            for m in members(self.env.spec, state, cname) or []:
                if isinstance(m, dict) and "id" in m:
                    out.update(str(m["id"]).lower().split())
        return frozenset(out)

    def _answer(self, r: Reading, rec: dict, role: str) -> Answer:
        """The answer to every part of the reading, or an ask-back naming the part not
        understood (nothing is decided on half a what-if)."""
        q = r.query
        if r.order is not None:
            a = answers.order(self, r.order, rec)
        elif q.intent in ("what_if", "command") and (r.vague or r.missing) or \
                q.intent == "clarify" and r.missing and not q.entities and not q.variables:
            a = answers.partial(self, r, rec, q.intent)
        else:
            a = getattr(answers, q.intent)(self, q, rec)
        a.text = self.speaker.text(a, role)
        more = []
        for q2 in r.questions:
            b = getattr(answers, q2.intent)(self, q2, self.record())
            more.append(self.speaker.text(b, role))
        if more:
            a.text = " ".join([a.text] + more)
        if r.missing and not ("ask_back" in a.content):
            a.text += " " + self.speaker.not_understood(r.missing, role)
        if r.claims and a.intent in ("command", "what_if", "why", "why_not", "status", "clarify"):
            a.text += " " + self.speaker.claims(r.claims, role)
        a.parts = r.parts
        a.read_as = r.text if r.fixes else None
        return a

    def ask_or_note(self, text: str, role: str | None = None) -> Answer:
        """Like `ask`, but a question that cannot be answered is recorded as unanswered
        (an Answer with `unanswered` and the reason) instead of raised: a scenario goes on."""
        try:
            return self.ask(text, role)
        except QueryError as e:
            a = answers.unanswered(self, text, str(e))
            self.memory.history.append((text, a.text))
            return a
