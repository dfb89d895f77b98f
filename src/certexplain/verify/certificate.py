"""Proof certificates: `proofs/<envelope-id>/` holds each obligation's SMT-LIB2 text and a
`certificate.json` (results, solver versions, envelope digest, the spec's path relative to
the project root and to the certificate directory).

`verify` re-checks a certificate directory: the spec's digest must match, the stored texts
must be the ones the current encoding produces, and both solvers must still give the
recorded answers (a refutation over runs: its recorded run must replay, temporal/prove.py).
Timings are not stored, so re-proving an unchanged spec changes nothing."""
from __future__ import annotations

import hashlib
import json
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import CertexplainError
from ..outfile import write_atomic
from .prove import PROVED, REFUTED, ProveReport, combine, obligations
from .solvers import cvc5_version, run as run_solvers, z3_version

FORMAT = "certexplain-certificate/1"
INDEX = "certificate.json"


class CertificateError(CertexplainError):
    """A certificate directory that cannot be read (missing or malformed files)."""


def sha256(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()


def file_name(obligation_id: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]", "_", obligation_id) + ".smt2"


def project_root(start: Path) -> Path:
    """The nearest ancestor holding .git or pyproject.toml (else the working directory)."""
    start = start.resolve()
    for d in [start, *start.parents]:
        if (d / ".git").exists() or (d / "pyproject.toml").exists():
            return d
    return Path.cwd().resolve()


def write(report: ProveReport, spec_file: str, out: str | Path = "proofs") -> Path:
    """Write the certificates of a prove report to out/<envelope-id>/; returns that directory."""
    d = Path(out) / report.envelope
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise CertexplainError(f"{d}: cannot write the certificates: {e.strerror or e}") from None
    old = d / INDEX
    if old.exists():                       # remove obligation files a previous run wrote
        try:
            for ob in json.loads(old.read_text()).get("obligations", []):
                f = d / Path(ob.get("file", "")).name
                if f.suffix == ".smt2" and f.exists():
                    f.unlink()
        except (OSError, ValueError, AttributeError):
            pass
    root = project_root(d)
    entries = []
    for o in report.outcomes:
        if o.obligation.kind == "robust":        # over boxes: re-run by every prove (robust_prove)
            continue
        name = file_name(o.obligation.id)
        write_atomic(d / name, o.obligation.smt2, what="certificate")
        o.certificate = str(d / name)
        entries.append({"id": o.obligation.id, "kind": o.obligation.kind,
                        "claim": o.obligation.claim, "status": o.status, "file": name,
                        "sha256": sha256(o.obligation.smt2),
                        **({"depth": o.obligation.depth} if o.obligation.depth else {}),
                        "results": {k: r.result for k, r in o.results.items()},
                        "counterexample": o.counterexample,
                        **({"error": o.error} if o.error else {})})
    index = {"format": FORMAT, "envelope": report.envelope, "version": report.version,
             "digest": report.digest,
             "spec": os.path.relpath(Path(spec_file).resolve(), root).replace(os.sep, "/"),
             "spec_from_here": os.path.relpath(Path(spec_file).resolve(), d.resolve())
             .replace(os.sep, "/"),
             "solvers": report.solvers, "obligations": entries}
    write_atomic(d / INDEX, json.dumps(index, indent=2, default=str) + "\n", what="certificate index")
    report.directory = str(d)
    return d


@dataclass
class Check:
    """One re-checked obligation (or a problem with the directory as a whole)."""
    id: str
    ok: bool
    status: str
    message: str = ""
    solver: dict = field(default_factory=dict)

    def to_json(self) -> dict:
        return {"id": self.id, "ok": self.ok, "status": self.status, "message": self.message,
                "solver": self.solver}


@dataclass
class VerifyReport:
    directory: str
    envelope: str
    spec: str | None
    stale: bool
    checks: list[Check]
    solvers: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return not self.stale and all(c.ok for c in self.checks)

    def to_json(self) -> dict:
        return {"verified": self.ok, "stale": self.stale, "directory": self.directory,
                "envelope": self.envelope, "spec": self.spec, "solvers": self.solvers,
                "obligations": [c.to_json() for c in self.checks]}

    def text(self) -> str:
        head = "verified" if self.ok else "STALE" if self.stale else "FAILED"
        lines = [f"{self.directory}: {head} ({self.envelope}, spec {self.spec})"]
        for c in self.checks:
            lines.append(f"  {'ok  ' if c.ok else 'FAIL'} {c.id}: {c.status}"
                         + (f" - {c.message}" if c.message else ""))
        return "\n".join(lines)


def _read_index(directory: Path) -> dict:
    f = directory / INDEX
    try:
        data = json.loads(f.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise CertificateError(f"{directory}: no {INDEX} here (is this a certificate "
                               "directory written by `certexplain prove`?)") from None
    except (OSError, ValueError) as e:
        raise CertificateError(f"{f}: cannot read the certificate: {e}") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT \
            or not isinstance(data.get("obligations"), list):
        raise CertificateError(f"{f}: not a {FORMAT} certificate")
    return data


def find_spec(directory: Path, data: dict, spec: str | None) -> Path:
    if spec is not None:
        return Path(spec)
    rel = data.get("spec")
    if not isinstance(rel, str):
        raise CertificateError(f"{directory / INDEX}: names no spec; pass --spec SPEC")
    tries = [project_root(directory) / rel, Path.cwd() / rel]
    if isinstance(data.get("spec_from_here"), str):
        tries.append(directory / data["spec_from_here"])
    for p in tries:
        if p.exists():
            return Path(os.path.relpath(p.resolve()))
    raise CertificateError(f"{directory / INDEX}: its spec {rel!r} is not found relative to "
                           f"{project_root(directory)}; pass --spec SPEC")


def certificate_dirs(directory: str | Path) -> list[Path]:
    """DIR itself if it holds a certificate, else its subdirectories that do (`proofs/`)."""
    d = Path(directory)
    if (d / INDEX).exists() or not d.is_dir():
        return [d]
    subs = sorted(x for x in d.iterdir() if (x / INDEX).exists())
    return subs or [d]


def verify(directory: str | Path, spec: str | None = None, *, timeout_ms: int = 60000) -> VerifyReport:
    """Re-check a certificate directory against its spec and both solvers."""
    from ..envelope import load
    d = Path(directory)
    data = _read_index(d)
    path = find_spec(d, data, spec)
    env = load(path, lenient=True)
    solvers = {"z3": z3_version(), "cvc5": cvc5_version()}
    checks: list[Check] = []
    stale = False
    if env.digest != data.get("digest"):
        stale = True
        checks.append(Check("digest", False, "stale", f"the spec changed since the certificate "
                            f"was written (certificate {str(data.get('digest'))[:12]}, spec now "
                            f"{env.digest[:12]}); re-run `certexplain prove {path}`"))
    depths = {e.get("id"): e["depth"] for e in data["obligations"]
              if isinstance(e, dict) and isinstance(e.get("depth"), int)}
    current = {ob.id: ob for ob in obligations(env, depths) if ob.kind != "robust"}
    recorded = {e.get("id"): e for e in data["obligations"] if isinstance(e, dict)}
    for oid in current:
        if oid not in recorded:
            stale = True
            checks.append(Check(oid, False, "missing", "the spec has this obligation but the "
                                "certificate does not"))
    for oid, e in recorded.items():
        f = d / Path(str(e.get("file", ""))).name
        try:
            text = f.read_text(encoding="utf-8")
        except OSError:
            checks.append(Check(str(oid), False, "missing", f"{f} cannot be read"))
            continue
        if sha256(text) != e.get("sha256"):
            checks.append(Check(oid, False, "tampered", f"{f.name} does not match its recorded sha256"))
            continue
        if oid not in current or current[oid].smt2 != text:
            stale = True
            checks.append(Check(oid, False, "stale", "the current encoding of the spec no longer "
                                "produces this obligation text; re-run prove"))
            continue
        if current[oid].temporal is not None and e.get("status") == REFUTED:
            from ..temporal.prove import recheck      # over runs: the evidence is the run
            out = recheck(env, current[oid], e.get("counterexample"), timeout_ms)
            results = out.results
        else:
            results = run_solvers(("z3", "cvc5"), text, timeout_ms)
            out = combine(env, current[oid], results, timeout_ms)
        answers = {k: r.result for k, r in results.items()}
        ok = out.status == e.get("status") == PROVED and not out.error
        msg = out.error
        if out.status != e.get("status"):
            msg = msg or f"recorded {e.get('status')}, re-checked {out.status}"
        elif out.status != PROVED:
            msg = msg or f"the obligation is {out.status}"
        checks.append(Check(oid, ok, out.status, msg, answers))
    return VerifyReport(str(d), data.get("envelope", "?"), str(path), stale, checks, solvers)
