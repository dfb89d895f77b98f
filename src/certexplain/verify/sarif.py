"""`check --format sarif`: the check report as a SARIF 2.1.0 log, for editors and CI.

One run of the tool `certexplain`; one rule per check name (its severity as the default
level); one result per finding, located at its subject's declaration (`location`), with the
subject as a logical location and the witness and details in the result's property bag."""
from __future__ import annotations

from pathlib import Path
from urllib.parse import quote

from .. import __version__
from .check import SEVERITY, CheckReport

SCHEMA = "https://json.schemastore.org/sarif-2.1.0.json"
LEVEL = {"error": "error", "warning": "warning", "info": "note"}
RULES = {
    "fallback_dangling": "A fallback names no behaviour, or a non-terminal behaviour has none.",
    "fallback_cycle": "A fallback chain loops and never reaches the terminal behaviour.",
    "parameter_out_of_range": "A certified parameter lies outside its own declared range.",
    "assumption_violated": "The parameters break a declared assumption.",
    "unit_mismatch": "An expression adds, subtracts or compares quantities of different units.",
    "unsatisfiable_constraint": "The constraint holds in no state of the domain.",
    "terminal_not_always_permitted": "The terminal behaviour is blocked in some state.",
    "unreachable_behaviour": "No state yields this behaviour: its requirements cannot hold together.",
    "property_violated": "A declared property fails; the witness is a counterexample.",
    "vacuous_constraint": "The constraint holds in every state of the domain: it protects nothing.",
    "redundant_requirement": "A requirement of a behaviour is implied by its other requirements.",
    "non_monotone_fallback": "The fallback is blocked where the behaviour itself is permitted.",
    "shadowed_behaviour": "The behaviour is reached only when requested, never through a fallback.",
    "unused_constraint": "No behaviour requires the constraint.",
    "inconclusive": "The solver could not decide a question; nothing is claimed about it.",
}


def artifact_uri(file: str) -> str:
    """A relative path stays relative (to the working folder: `%SRCROOT%` in CI), else file://."""
    p = Path(file)
    return p.resolve().as_uri() if p.is_absolute() else quote(p.as_posix())


def _region(location: str | None) -> dict:
    parts = (location or "").rsplit(":", 2)
    if len(parts) == 3 and parts[1].isdigit() and parts[2].isdigit():
        return {"startLine": int(parts[1]), "startColumn": int(parts[2])}
    return {"startLine": 1}


def to_sarif(report: CheckReport, spec_file: str) -> dict:
    """The SARIF log of a check report (spec_file: the spec's path as given to `check`)."""
    names = list(RULES) + sorted({f.check for f in report.findings} - set(RULES))
    index = {n: i for i, n in enumerate(names)}
    rules = [{"id": n, "name": "".join(w.title() for w in n.split("_")),
              "shortDescription": {"text": RULES.get(n, n.replace("_", " "))},
              "defaultConfiguration": {"level": LEVEL[SEVERITY.get(n, "warning")]}}
             for n in names]
    uri = artifact_uri(spec_file)
    results = []
    for f in report.findings:
        props = {"subject": f.subject, "severity": f.severity, **f.details}
        if f.witness is not None:
            props["witness"] = f.witness
        results.append({
            "ruleId": f.check, "ruleIndex": index[f.check], "level": LEVEL[f.severity],
            "message": {"text": f"{f.subject}: {f.message}"},
            "locations": [{
                "physicalLocation": {"artifactLocation": {"uri": uri, "index": 0},
                                     "region": _region(f.location)},
                "logicalLocations": [{"name": f.subject, "kind": "member"}]}],
            "properties": props})
    return {"$schema": SCHEMA, "version": "2.1.0", "runs": [{
        "tool": {"driver": {"name": "certexplain", "version": __version__,
                            "semanticVersion": __version__, "rules": rules}},
        "artifacts": [{"location": {"uri": uri}, "mimeType": "application/toml"}],
        "invocations": [{"executionSuccessful": True}],
        "properties": {"envelope": report.envelope, "version": report.version,
                       "digest": report.digest, "consistent": report.consistent},
        "results": results}]}
