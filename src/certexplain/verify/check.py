"""`check`: find what is wrong with an envelope before a robot runs it (docs/verify.md).

Every question goes to one incremental z3 solver (`Oracle`); every witness printed is a
complete state that the runtime evaluator (`Envelope.decide` / `margins`) confirms."""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import z3

from ..backends.runtime import compile_expr
from .locate import locate_findings
from .oracle import SAT, UNKNOWN, UNSAT, Oracle, condition_nodes
from .units import unit_mismatches

ERROR, WARNING, INFO = "error", "warning", "info"
SEVERITY = {
    "fallback_dangling": ERROR, "fallback_cycle": ERROR, "parameter_out_of_range": ERROR,
    "assumption_violated": ERROR, "unit_mismatch": ERROR, "unsatisfiable_constraint": ERROR,
    "terminal_not_always_permitted": ERROR, "unreachable_behaviour": ERROR,
    "property_violated": ERROR, "vacuous_constraint": WARNING, "redundant_requirement": WARNING,
    "non_monotone_fallback": WARNING, "unused_constraint": INFO, "shadowed_behaviour": INFO,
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


class _Checker:
    def __init__(self, env, timeout_ms: int, incremental: bool):
        self.env, self.spec = env, env.spec
        self.o = Oracle(env, timeout_ms, incremental)
        self.findings: list[Finding] = []
        self.vacuous: set[str] = set()
        self._fo: Oracle | None = None

    @property
    def fo(self) -> Oracle:
        """The float-model oracle (rounding as bounded auxiliaries), built on first need."""
        if self._fo is None:
            self._fo = Oracle(self.env, self.o.timeout_ms, incremental=False, float_model=True)
        return self._fo

    def sure_unsat(self, *lits) -> bool:
        """An exact-real `unsat` holds for the float64 controller too only if the float model
        of the runtime is unsat as well."""
        return self.fo.ask_fresh(*lits) == UNSAT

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
                    f"{self.o.timeout_ms / 1000:g} s; nothing is claimed about it", None,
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
        return f" given {', '.join(parts)}" if parts else ""

    # checks ------------------------------------------------------------------
    def run(self, progress=None) -> None:
        steps = [("structure", self.structural), ("assumptions", self.assumptions),
                 ("units", self.units), ("constraints", self.constraints),
                 ("terminal", self.terminal), ("behaviours", self.behaviours),
                 ("properties", self.properties)]
        for i, (name, step) in enumerate(steps):
            if progress is not None:
                progress(name, i, len(steps))
            step()

    def structural(self):
        seen = set()
        for p in self.spec.problems:
            if (p.check, p.subject) not in seen:
                seen.add((p.check, p.subject))
                self.add(p.check, p.subject, p.message)

    def assumptions(self):
        for a in self.spec.assumptions:
            r = self.o.ask(extra=[z3.Not(self.o.formula(a.holds))])
            pnames = sorted({n.value for n in _params(a.holds)})
            values = ", ".join(f"P.{n} = {self.spec.parameters[n].value}" for n in pnames)
            if r == SAT:
                self.add("assumption_violated", a.id, f"the parameters break the declared assumption "
                         f"`{a.text}` ({values})", assumption=a.text)
            elif r == UNKNOWN:
                self.inconclusive(a.id, f"whether assumption `{a.text}` holds", "assumption_violated")

    def units(self):
        for subject, message in unit_mismatches(self.spec):
            self.add("unit_mismatch", subject, message)

    def constraints(self):
        used = {c for b in self.spec.behaviours.values() for c in b.requires}
        for cid, c in self.spec.constraints.items():
            h = self.o.h[cid]
            r = self.o.ask(h)
            if r == UNSAT and not self.sure_unsat(h):
                self.rounding(cid, "unsatisfiable_constraint", f"no state satisfies {cid}")
                continue
            if r == UNSAT:
                self.add("unsatisfiable_constraint", cid, f"{cid} can never hold: no state in the "
                         f"domain satisfies `{c.text}`{self.params([cid])}{self.ranges([cid])}; every "
                         f"behaviour that requires it is blocked everywhere")
                continue
            if r == UNKNOWN:
                self.inconclusive(cid, f"whether {cid} can hold", "unsatisfiable_constraint")
            r = self.o.ask(self.o.n[cid])
            if r == UNSAT and not self.sure_unsat(self.o.n[cid]):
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
        conf = lambda s, m: not self.env.permitted(t, s)
        w, _ = self.o.witness((self.o.q[t],), conf,
                              conditions=condition_nodes(self.spec, self.spec.behaviours[t].requires))
        r = SAT if w is not None else self.o.ask(self.o.q[t])
        if r == UNSAT and not self.sure_unsat(self.o.q[t]):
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
            lits = [o.h[c] for c in beh.requires]
            r = o.ask(*lits)
            if r == UNSAT and not self.sure_unsat(*lits):
                self.rounding(b, "unreachable_behaviour", f"{b} can never be permitted")
                continue
            if r == UNSAT:
                core, minimal = o.minimal_core(lits)
                names = [str(x)[2:] for x in core]
                via = [c for c in spec.behaviours if b in spec.chain(c)]
                what = (f"{names[0]} alone can never hold" if len(names) == 1 else
                        f"its requirements {' and '.join(self.cond(c) for c in names)} never "
                        f"hold together")
                self.add("unreachable_behaviour", b, f"{b} can never be selected: {what} in any "
                         f"state of the domain{self.params(names)}; so no "
                         f"candidate whose chain reaches it ({', '.join(via)}) ever yields {b}",
                         core=names, minimal=minimal, candidates=via)
                continue
            if r == UNKNOWN:
                self.inconclusive(b, f"whether {b} can ever be permitted", "unreachable_behaviour")
                continue
            self.redundant(b, beh)
            self.monotone(b, beh)
            self.shadowed(b)

    def shadowed(self, b):
        """b is permitted somewhere, yet no other candidate's chain ever stops at it."""
        spec, o = self.spec, self.o
        via = [c for c in spec.behaviours if c != b and b in spec.chain(c)]
        if not via:
            return
        target = o.enc.behaviour_consts[b]
        answers = [o.ask(extra=[o.enc.decision_of(c) == target]) for c in via]
        if SAT in answers:
            return
        if UNKNOWN in answers:
            self.inconclusive(b, f"whether {b} is ever reached through a fallback chain",
                              "shadowed_behaviour")
            return
        self.add("shadowed_behaviour", b, f"{b} is selected only when requested: wherever it "
                 f"is permitted, an earlier behaviour in the chains of "
                 f"{', '.join(via)} is permitted too", candidates=via)

    def redundant(self, b, beh):
        o = self.o
        for r in beh.requires:
            if r in self.vacuous or len(beh.requires) < 2:
                continue
            others = [o.h[c] for c in beh.requires if c != r]
            ans = o.ask(*others, o.n[r])
            if ans == UNSAT and not self.sure_unsat(*others, o.n[r]):
                self.rounding(f"{b}.{r}", "redundant_requirement",
                              f"{b}'s other requirements imply {r}")
            elif ans == UNSAT:
                core, _ = o.minimal_core(others, fixed=(o.n[r],))
                names = [str(x)[2:] for x in core]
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
        conf = lambda s, m: env.permitted(b, s) and not env.permitted(f, s)
        cids = set(beh.requires) | set(self.spec.behaviours[f].requires)
        w, _ = o.witness((o.p[b], o.q[f]), conf,
                         conditions=condition_nodes(self.spec, sorted(cids)))
        if w is None:
            r = o.ask(o.p[b], o.q[f])
            if r == UNSAT and not self.sure_unsat(o.p[b], o.q[f]):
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
        env, spec = self.env, self.spec
        for p in spec.properties:
            w, cand, r = self._property(self.o, p)
            if w is None and r == UNSAT and not self._float_holds(p):
                w, cand, r = self._property(self.fo, p)       # look again in float64 terms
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

    def _negated(self, o, p) -> list:
        enc = o.enc
        return [enc.extras["decision"] == enc.decision(), z3.Not(o.formula(p.claim, lazy=True))]

    def _property(self, o, p):
        """(runtime-confirmed witness or None, its candidate, the solver's answer)."""
        env, spec, enc = self.env, self.spec, o.enc
        fn = compile_expr(p.claim, spec)
        negated = self._negated(o, p)
        conf = lambda state, model: claim_fails(env, fn, state, o.behaviour_of(model, enc.extras["candidate"]))
        w, model = o.witness((), conf, extra=negated,
                             conditions=[(p.claim, False)] + condition_nodes(spec, sorted(spec.constraints)))
        if w is not None:
            return w, o.behaviour_of(model, enc.extras["candidate"]), SAT
        return None, None, o.ask(extra=negated)

    def _float_holds(self, p) -> bool:
        """The claim also holds in the float model of the runtime."""
        return self.fo.ask_fresh(extra=self._negated(self.fo, p)) == UNSAT


def claim_fails(env, fn, state: dict, candidate: str) -> bool:
    """Runtime verdict: does the property's claim fail in state with this candidate?"""
    d = env.decide(state, request=candidate)
    try:
        return not fn({**state, "decision": d.behaviour, "candidate": candidate})
    except (ZeroDivisionError, ValueError, OverflowError):
        return True          # undefined arithmetic: the claim does not hold


def _params(node):
    from ..ir import iter_nodes
    return [n for n in iter_nodes(node) if n.op == "param"]


def check(env, *, timeout_ms: int = 10000, incremental: bool = True,
          progress=None) -> CheckReport:
    """Run every consistency check on an envelope; see docs/verify.md for each finding.
    `progress(step, done, total)`, if given, is called as each group of checks starts."""
    t0 = time.perf_counter()
    c = _Checker(env, timeout_ms, incremental)
    c.run(progress)
    findings = sorted(c.findings, key=lambda f: _ORDER[f.severity])
    locate_findings(env.spec, findings)
    return CheckReport(env.id, env.version, env.digest, findings, c.o.questions,
                       time.perf_counter() - t0)
