"""`check`: find what is wrong with an envelope before a robot runs it (docs/verify.md).

Every question goes to one solver session (solve.Session) over the envelope's lowered
formulas; every witness printed is a complete state that the runtime evaluator
(`Envelope.decide` / `margins`) confirms, and every "no state exists" answer a finding
relies on is re-asked in the float model of the runtime (a fresh float-mode session)."""
from __future__ import annotations

import re
import time
from dataclasses import dataclass, field

from ..backends.runtime import EVAL_ERRORS, compile_expr
from ..ir import Node, cmp, conj, neg_bool
from ..solve import SAT, UNKNOWN, UNSAT, Deadline, Session
from .locate import locate_findings
from ..units import unit_mismatches

ERROR, WARNING, INFO = "error", "warning", "info"
SEVERITY = {
    "fallback_dangling": ERROR, "fallback_cycle": ERROR, "parameter_out_of_range": ERROR,
    "assumption_violated": ERROR, "unit_mismatch": ERROR, "unsatisfiable_constraint": ERROR,
    "terminal_not_always_permitted": ERROR, "unreachable_behaviour": ERROR,
    "property_violated": ERROR, "vacuous_constraint": WARNING, "redundant_requirement": WARNING,
    "non_monotone_fallback": WARNING, "unused_constraint": INFO, "shadowed_behaviour": INFO,
    "dwell_exceeds_window": ERROR, "never_resumed": ERROR, "uncertainty_too_wide": WARNING,
}
_ORDER = {ERROR: 0, WARNING: 1, INFO: 2}


@dataclass
class Finding:
    """One thing `check` found; `witness` is a complete state the runtime confirmed, or None."""
    check: str
    severity: str
    subject: str
    message: str
    witness: dict | None = None
    details: dict = field(default_factory=dict)
    location: str | None = None          # "FILE:LINE:COL" of the subject (verify/locate.py)

    def to_json(self) -> dict:
        return {"check": self.check, "severity": self.severity, "subject": self.subject,
                "message": self.message, "witness": self.witness, "location": self.location,
                **self.details}


@dataclass
class CheckReport:
    """The `check` report: consistent iff no finding is an error."""
    envelope: str
    version: str
    digest: str
    findings: list[Finding]
    questions: int = 0
    seconds: float = 0.0

    @property
    def consistent(self) -> bool:
        return not any(f.severity == ERROR for f in self.findings)

    def count(self, severity: str) -> int:
        return sum(f.severity == severity for f in self.findings)

    def to_json(self) -> dict:
        return {"consistent": self.consistent, "envelope": self.envelope, "version": self.version,
                "digest": self.digest, "findings": [f.to_json() for f in self.findings],
                "summary": {"errors": self.count(ERROR), "warnings": self.count(WARNING),
                            "info": self.count(INFO), "questions": self.questions,
                            "seconds": round(self.seconds, 3)}}

    def text(self) -> str:
        head = (f"{self.envelope} {self.version}: "
                f"{'consistent' if self.consistent else 'NOT consistent'} "
                f"({self.count(ERROR)} errors, {self.count(WARNING)} warnings, "
                f"{self.count(INFO)} notes; {self.questions} solver questions, "
                f"{self.seconds:.2f} s)")
        lines = [head]
        for f in self.findings:
            lines.append(f"\n{f.location + ': ' if f.location else ''}{f.severity}: {f.check}: {f.subject}")
            lines.append(f"    {f.message}")
            if f.details.get("core"):
                lines.append(f"    conflicting requirements: {', '.join(f.details['core'])}")
            if f.details.get("candidate"):
                lines.append(f"    candidate: {f.details['candidate']}")
            if f.witness:
                lines.append("    witness: " + ", ".join(f"{k}={_fmt(v)}" for k, v in f.witness.items()))
        return "\n".join(lines)


def _fmt(v) -> str:
    return f"{v:.6g}" if isinstance(v, float) else repr(v) if isinstance(v, str) else str(v)


def condition_nodes(spec, cids) -> list[tuple]:
    """Every constraint in cids, to be kept off its boundary on whichever side it is."""
    return [(spec.constraints[c].holds, None) for c in cids]


_LIT = {"h": "holds", "n": "fails", "p": "permitted", "q": "blocked"}


class _Questions:
    """check's questions on one solver session (or, `incremental=False`, a fresh one per
    question: the naive baseline). A question names its literals by keys: ("h", c) c holds,
    ("n", c) c fails, ("p", b) b permitted, ("q", b) b blocked."""

    def __init__(self, env, mode: str, timeout_ms: int, incremental: bool = True):
        self.env, self.mode, self.timeout_ms, self.incremental = env, mode, timeout_ms, incremental
        self.questions = 0
        self.s = self._session() if incremental else None

    def _session(self) -> Session:
        return Session(self.env.encoding(self.mode), Deadline(None), scoped=True)

    def session(self) -> Session:
        s = self.s if self.incremental else self._session()
        s.deadline = Deadline(self.timeout_ms / 1000)
        return s

    @staticmethod
    def lits(s: Session, keys) -> list:
        return [getattr(s, _LIT[k])(x) for k, x in keys]

    def ask(self, *keys, facts=()) -> str:
        """sat / unsat / unknown; `facts` is a function of the session giving z3 facts."""
        self.questions += 1
        s = self.session()
        return s.check(*self.lits(s, keys), facts=facts(s) if facts else (), model=False)

    def core(self, keys, fixed=()) -> tuple[list, bool]:
        """A minimal unsat subset of keys (with `fixed` keys assumed), and whether proved."""
        s = self.session()
        lits = self.lits(s, keys)
        before = s.checks
        core, proved = s.minimal_core(lits, fixed=tuple(self.lits(s, fixed)))
        self.questions += s.checks - before
        ids = {x.get_id() for x in core}
        return [k for k, x in zip(keys, lits) if x.get_id() in ids], proved

    def witness(self, keys, confirm, *, facts=None, conditions=()):
        self.questions += 1
        s = self.session()
        return s.witness(tuple(self.lits(s, keys)), lambda st, m: confirm(st, m, s),
                         facts=facts(s) if facts else (), conditions=conditions)


class _Checker:
    def __init__(self, env, timeout_ms: int, incremental: bool):
        self.env, self.spec = env, env.spec
        self.o = _Questions(env, "exact", timeout_ms, incremental)
        self.timeout_ms = timeout_ms
        self.findings: list[Finding] = []
        self.vacuous: set[str] = set()

    def float_session(self) -> Session:
        s = Session(self.env.encoding("float"), Deadline(self.timeout_ms / 1000))
        self.o.questions += 1
        return s

    def boxed(self) -> bool:
        from .robust_prove import declared
        return bool(declared(self.spec))

    def box_session(self) -> Session:
        """A session over the declared boxes (views.BoxView): its decision is the robust
        controller's, so an exact-real counterexample that the boxes move away from (the
        robust controller decides otherwise at its readings) is looked for there too."""
        from ..views import BoxView
        from .robust_prove import declared
        s = Session(BoxView(self.env, declared(self.spec)).encoding("exact"),
                    Deadline(self.timeout_ms / 1000))
        self.o.questions += 1
        return s

    def sure_unsat(self, *keys, claim=None) -> bool:
        """An exact-real `unsat` holds for the float64 controller too only if the float model
        of the runtime is unsat as well: asked in a fresh float-mode session, the whole
        question lowered as one formula (so the monotone pairs of its roundings are all
        there) and asserted (so z3 may pick its nonlinear engine). `claim`: a property whose
        counterexample is the question."""
        s = self.float_session()
        low = s.enc.lowering
        parts = [{"h": low.holds, "p": low.permitted}[k](x) if k in "hp" else
                 neg_bool({"n": low.holds, "q": low.permitted}[k](x)) for k, x in keys]
        if claim is not None:
            parts.append(negated_ir(low, claim))
        s.add(s.prepared(conj(parts)))
        return s.check() == UNSAT

    def rounding(self, subject: str, about: str, claim: str):
        """Exact reals exclude it, float64 rounding may not: claim nothing, as severe as `about`."""
        self.findings.append(Finding("inconclusive", SEVERITY[about], subject,
                                     f"in exact arithmetic {claim}; float64 rounding, as the "
                                     "controller computes, may break that, so nothing is "
                                     "claimed", None, {"about": about}))

    def add(self, check: str, subject: str, message: str, witness=None, **details):
        self.findings.append(Finding(check, SEVERITY[check], subject, message, witness, details))

    def inconclusive(self, subject: str, question: str, about: str, why: str | None = None):
        """A question left open (a timeout, or no runtime-confirmed witness): as severe as
        the finding it might have been, because an open question is never a clean bill."""
        f = Finding("inconclusive", SEVERITY[about], subject,
                    why or f"the solver could not decide {question} within "
                    f"{self.timeout_ms / 1000:g} s; nothing is claimed about it", None,
                    {"about": about})
        self.findings.append(f)

    # wording -------------------------------------------------------------------
    def cond(self, cid: str) -> str:
        return f"{cid} ({self.spec.constraints[cid].text})"

    def params(self, cids) -> str:
        names = sorted({p for c in cids for p in self.spec.constraints[c].parameters})
        parts = []
        for n in names:
            p = self.spec.parameters[n]
            parts.append(f"P.{n} = {p.value}{' ' + p.unit if p.unit else ''}")
        return f" (with {', '.join(parts)})" if parts else ""

    def ranges(self, cids) -> str:
        names = sorted({v for c in cids for v in self.spec.constraints[c].variables})
        parts = [f"{n} in [{self.spec.variables[n].range[0]}, {self.spec.variables[n].range[1]}]"
                 for n in names if self.spec.variables[n].range is not None]
        if self.spec.layout is not None:           # member slots: one entry per field
            parts = list(dict.fromkeys(re.sub(r"\[\d+\]\.", "[*].", p) for p in parts))
        return f" given {', '.join(parts)}" if parts else ""

    # checks ------------------------------------------------------------------
    def run(self, progress=None) -> None:
        steps = [("structure", self.structural), ("assumptions", self.assumptions),
                 ("units", self.units), ("constraints", self.constraints),
                 ("terminal", self.terminal), ("behaviours", self.behaviours),
                 ("properties", self.properties)]
        if any(v.uncertainty for v in self.spec.variables.values()):
            steps.append(("uncertainty", self.uncertainty))       # robust_check
        for i, (name, step) in enumerate(steps):
            if progress is not None:
                progress(name, i, len(steps))
            step()

    def uncertainty(self):
        """Declared uncertainties so wide that a behaviour can never be chosen (robust_check)."""
        from .robust_check import CHECK, too_wide
        for b, msg, witness, details in too_wide(self.env, self.timeout_ms):
            if details["decided"]:
                self.add(CHECK, b, msg, witness, **details)
            else:
                self.inconclusive(b, f"whether the declared uncertainties leave {b} possible", CHECK)

    def structural(self):
        seen = set()
        for p in self.spec.problems:
            if (p.check, p.subject) not in seen:
                seen.add((p.check, p.subject))
                self.add(p.check, p.subject, p.message)

    def assumptions(self):
        for a in self.spec.assumptions:
            r = self.o.ask(facts=lambda s, a=a: negated(s, a))
            if r == UNSAT and not self.sure_unsat(claim=a):
                r = SAT if self._float_fails(a) else UNKNOWN
            pnames = sorted({n.value for n in _params(a.holds)})
            values = ", ".join(f"P.{n} = {self.spec.parameters[n].value}" for n in pnames)
            note = self._binary64_note(a)
            if r == SAT:
                self.add("assumption_violated", a.id, f"the parameters break the declared assumption "
                         f"`{a.text}` ({values}){note}", assumption=a.text)
            elif r == UNKNOWN:
                self.inconclusive(a.id, f"whether assumption `{a.text}` holds", "assumption_violated")

    def _float_fails(self, a) -> bool:
        """Does the assumption fail as the controller computes it (float64)?"""
        try:
            return not bool(compile_expr(a.holds, self.spec)({}))
        except Exception:
            return True

    def _binary64_note(self, a) -> str:
        """Where float64 and exact decimal arithmetic of the written numbers part, say so."""
        from fractions import Fraction
        from ..backends.exact import holds_exactly
        try:
            fl = bool(compile_expr(a.holds, self.spec)({}))
        except EVAL_ERRORS:
            return ""
        dec = {f"P.{n.value}": Fraction(repr(self.spec.parameters[n.value].value))
               for n in _params(a.holds)}
        exact = holds_exactly(a.holds, dec)
        if exact is None or exact == fl:
            return ""
        return (f"; binary64 matters here: in float64, as the controller computes it, the "
                f"relation {'holds' if fl else 'fails'}, while in exact decimal arithmetic of "
                f"the written numbers it {'holds' if exact else 'fails'}")

    def units(self):
        for subject, message in unit_mismatches(self.spec):
            self.add("unit_mismatch", subject, message)

    def constraints(self):
        used = {c for b in self.spec.behaviours.values() for c in b.requires}
        for cid, c in self.spec.constraints.items():
            r = self.o.ask(("h", cid))
            if r == UNSAT and not self.sure_unsat(("h", cid)):
                self.rounding(cid, "unsatisfiable_constraint", f"no state satisfies {cid}")
                continue
            if r == UNSAT:
                self.add("unsatisfiable_constraint", cid, f"{cid} can never hold: no state in the "
                         f"domain satisfies `{c.text}`{self.params([cid])}{self.ranges([cid])}; every "
                         f"behaviour that requires it is blocked everywhere")
                continue
            if r == UNKNOWN:
                self.inconclusive(cid, f"whether {cid} can hold", "unsatisfiable_constraint")
            r = self.o.ask(("n", cid))
            if r == UNSAT and not self.sure_unsat(("n", cid)):
                self.rounding(cid, "vacuous_constraint", f"{cid} holds in every state")
            elif r == UNSAT:
                self.vacuous.add(cid)
                self.add("vacuous_constraint", cid, f"{cid} holds in every state of the domain: "
                         f"`{c.text}`{self.params([cid])}{self.ranges([cid])} can never be "
                         f"violated, so it protects nothing")
            elif r == UNKNOWN:
                self.inconclusive(cid, f"whether {cid} can be violated", "vacuous_constraint")
            if cid not in used:
                self.add("unused_constraint", cid, f"no behaviour requires {cid}")

    def terminal(self):
        t = self.spec.terminal
        if not self.spec.behaviours[t].requires:
            return
        conf = lambda st, m, s: not self.env.permitted(t, st)
        w, _ = self.o.witness([("q", t)], conf,
                              conditions=condition_nodes(self.spec, self.spec.behaviours[t].requires))
        r = SAT if w is not None else self.o.ask(("q", t))
        if r == UNSAT and not self.sure_unsat(("q", t)):
            self.rounding(t, "terminal_not_always_permitted", f"{t} is permitted everywhere")
            return
        if r == SAT:
            self.add("terminal_not_always_permitted", t, f"the terminal behaviour {t} is blocked "
                     f"where {' or '.join(self.cond(c) for c in self.spec.behaviours[t].requires)} "
                     f"fails; the controller falls back to it anyway, so it must be permitted "
                     f"everywhere" + ("" if w else " (no witness survived float rounding)"), w)
        elif r == UNKNOWN:
            self.inconclusive(t, f"whether the terminal behaviour {t} is always permitted",
                              "terminal_not_always_permitted")

    def behaviours(self):
        spec, o = self.spec, self.o
        for b, beh in spec.behaviours.items():
            if beh.terminal:
                continue
            keys = [("h", c) for c in beh.requires]
            r = o.ask(*keys)
            if r == UNSAT and not self.sure_unsat(*keys):
                self.rounding(b, "unreachable_behaviour", f"{b} can never be permitted")
                continue
            if r == UNSAT:
                core, minimal = o.core(keys)
                names = [c for _, c in core]
                via = self.candidates_through(b)
                what = (f"{names[0]} alone can never hold" if len(names) == 1 else
                        f"its requirements {' and '.join(self.cond(c) for c in names)} never "
                        f"hold together")
                self.add("unreachable_behaviour", b, f"{b} can never be selected: {what} in any "
                         f"state of the domain{self.params(names)}; so no "
                         f"candidate whose chain reaches it ({_names(via)}) ever yields {b}",
                         core=names, minimal=minimal, candidates=via)
                continue
            if r == UNKNOWN:
                self.inconclusive(b, f"whether {b} can ever be permitted", "unreachable_behaviour")
                continue
            self.redundant(b, beh)
            self.monotone(b, beh)
            self.shadowed(b)

    def candidates_through(self, b: str) -> list[str]:
        """Every candidate whose fallback chain reaches b (b itself first), by walking the
        fallback edges backwards once (linear in the behaviours)."""
        if not hasattr(self, "_preds"):
            self._preds: dict[str, list[str]] = {}
            for c, beh in self.spec.behaviours.items():
                if beh.fallback in self.spec.behaviours and beh.fallback != c:
                    self._preds.setdefault(beh.fallback, []).append(c)
        out, seen, todo = [], {b}, [b]
        while todo:
            x = todo.pop(0)
            out.append(x)
            for p in self._preds.get(x, []):
                if p not in seen:
                    seen.add(p)
                    todo.append(p)
        return out

    def shadowed(self, b):
        """b is permitted somewhere, yet no other candidate's chain ever stops at it. Asked
        of the behaviours falling back to b directly: a longer chain reaches b only through
        one of them, and stops at b only where that one would."""
        spec, o = self.spec, self.o
        via = [c for c in spec.behaviours if c != b and spec.behaviours[c].fallback == b]
        if not via:
            return
        answers = []
        for c in via:
            reach = lambda s, c=c: [s.use(s.enc.decision_of(c)) == s.enc.behaviour(b)]
            answers.append(o.ask(facts=reach))
            if answers[-1] == SAT:
                return
        if UNKNOWN in answers:
            self.inconclusive(b, f"whether {b} is ever reached through a fallback chain",
                              "shadowed_behaviour")
            return
        via = self.candidates_through(b)[1:]
        self.add("shadowed_behaviour", b, f"{b} is selected only when requested: wherever it "
                 f"is permitted, an earlier behaviour in the chains of "
                 f"{_names(via)} is permitted too", candidates=via)

    def redundant(self, b, beh):
        o = self.o
        for r in beh.requires:
            if r in self.vacuous or len(beh.requires) < 2:
                continue
            others = [("h", c) for c in beh.requires if c != r]
            ans = o.ask(*others, ("n", r))
            if ans == UNSAT and not self.sure_unsat(*others, ("n", r)):
                self.rounding(f"{b}.{r}", "redundant_requirement",
                              f"{b}'s other requirements imply {r}")
            elif ans == UNSAT:
                core, _ = o.core(others, fixed=[("n", r)])
                names = [c for _, c in core]
                self.add("redundant_requirement", f"{b}.{r}", f"{b}'s requirement {self.cond(r)} "
                         f"is implied by its other requirements {', '.join(names)}"
                         f"{self.params(names + [r])}: it never decides whether {b} is permitted",
                         behaviour=b, constraint=r, implied_by=names)
            elif ans == UNKNOWN:
                self.inconclusive(f"{b}.{r}", f"whether {b}'s requirement {r} is redundant",
                                  "redundant_requirement")

    def monotone(self, b, beh):
        f = beh.fallback
        if f is None or f not in self.spec.behaviours or f == b:
            return
        o, env = self.o, self.env
        conf = lambda st, m, s: env.permitted(b, st) and not env.permitted(f, st)
        cids = set(beh.requires) | set(self.spec.behaviours[f].requires)
        w, _ = o.witness([("p", b), ("q", f)], conf,
                         conditions=condition_nodes(self.spec, sorted(cids)))
        if w is None:
            r = o.ask(("p", b), ("q", f))
            if r == UNSAT and not self.sure_unsat(("p", b), ("q", f)):
                self.rounding(b, "non_monotone_fallback",
                              f"{f} is permitted wherever {b} is")
                return
            if r == UNKNOWN:
                self.inconclusive(b, f"whether {b}'s fallback {f} can be blocked where {b} is "
                                  "permitted", "non_monotone_fallback")
            if r != SAT:
                return
        extra = ""
        if w is not None:
            m = env.margins(w)
            blocked = [c for c in self.spec.behaviours[f].requires if not m[c] >= 0]
            after = next((x for x in self.spec.chain(f) if x != b and env.permitted(x, w)),
                         self.spec.terminal)
            extra = (f"; e.g. in the witness {', '.join(blocked)} fails for {f}, so losing {b} "
                     f"there lands on {after}")
        self.add("non_monotone_fallback", b, f"{b}'s fallback {f} is blocked in states where {b} "
                 f"itself is permitted{extra}", w, fallback=f)

    def properties(self):
        env = self.env
        for p in self.spec.properties:
            w, cand, r = self._property(p)
            if w is None and r == SAT and self.boxed():     # the controller decides over boxes
                bw, bcand, br = self._property(p, self.box_session())
                if bw is not None:
                    w, cand = bw, bcand
            if w is None and r == UNSAT and not self.sure_unsat(claim=p):
                w, cand, r = self._property(p, self.float_session())   # look again in float64
                if w is None:
                    self.rounding(p.id, "property_violated", f"the claim `{p.text}` holds")
                    continue
            if w is not None:
                dec = env.decide(w, request=cand).behaviour
                self.add("property_violated", p.id, f"the claim `{p.text}` fails: with candidate "
                         f"{cand} the controller decides {dec} in the witness state", w,
                         candidate=cand, decision=dec)
            elif r == SAT:               # no confirmed witness: never claim a violation
                self.inconclusive(p.id, "", "property_violated",
                                  f"the claim `{p.text}` fails in exact arithmetic, but no "
                                  "counterexample survived float rounding; nothing is claimed")
            elif r == UNKNOWN:
                self.inconclusive(p.id, f"whether the claim `{p.text}` holds", "property_violated")

    def _property(self, p, session: Session | None = None):
        """(runtime-confirmed witness or None, its candidate, the solver's answer)."""
        env, spec = self.env, self.spec
        fn = compile_expr(p.claim, spec, lazy=True)
        s = session or self.o.session()
        self.o.questions += 1
        conf = lambda st, m: claim_fails(env, fn, st, s.behaviour_of(s.enc.candidate, m))
        conditions = [(p.claim, False)] + condition_nodes(spec, sorted(spec.constraints))
        w, model = s.witness((), conf, facts=negated(s, p), conditions=conditions)
        if w is not None:
            return w, s.behaviour_of(s.enc.candidate, model), SAT
        return None, None, s.check(facts=negated(s, p))


def negated_ir(low, p) -> Node:
    """A counterexample to a property (decision is the controller's, the claim fails, with
    short-circuit definedness) or to an assumption (it fails), as one prepared formula."""
    if hasattr(p, "claim"):
        return conj([cmp("eq", low.decided, low.decision()),
                     neg_bool(low.condition(p.claim, lazy=True))])
    return neg_bool(low.condition(p.holds))


def negated(s: Session, p) -> list:
    """negated_ir as facts of a session."""
    return [s.prepared(negated_ir(s.enc.lowering, p))]


def _names(items, limit: int = 12) -> str:
    shown = ", ".join(items[:limit])
    return shown + (f" and {len(items) - limit} more" if len(items) > limit else "")


def claim_fails(env, fn, state: dict, candidate: str) -> bool:
    """Runtime verdict: does the property's claim fail in state with this candidate?"""
    d = env.decide(state, request=candidate)
    try:
        return not fn({**state, "decision": d.behaviour, "candidate": candidate})
    except EVAL_ERRORS:
        return True          # undefined arithmetic: the claim does not hold


def _params(node):
    from ..ir import iter_nodes
    return [n for n in iter_nodes(node) if n.op == "param"]


def check(env, *, timeout_ms: int = 10000, incremental: bool = True,
          progress=None) -> CheckReport:
    """Run every consistency check on an envelope; see docs/verify.md for each finding.
    `progress(step, done, total)`, if given, is called as each group of checks starts."""
    from ..temporal.model import has_temporal_claims
    if getattr(env, "temporal", None) is not None or has_temporal_claims(env.spec):
        from ..temporal.check import check as over_runs          # an envelope with time
        return over_runs(env, timeout_ms=timeout_ms, incremental=incremental, progress=progress)
    t0 = time.perf_counter()
    from ..members import for_solvers, listed
    env = for_solvers(env)                 # collections: every member count 0..max
    c = _Checker(env, timeout_ms, incremental)
    c.run(progress)
    findings = sorted(c.findings, key=lambda f: _ORDER[f.severity])
    if env.spec.layout is not None:
        for f in findings:
            if f.witness is not None:
                f.witness = listed(env.spec, f.witness)
    locate_findings(env.spec, findings)
    return CheckReport(env.id, env.version, env.digest, findings, c.o.questions,
                       time.perf_counter() - t0)
