"""The feature x command matrix, verification: check, prove, prove --verify and export on each
family of tests/matrix/. Every witness and counterexample is re-decided by the family's
hand-written reference controller (tests/matrix/reference.py); certificates are re-checked."""
from __future__ import annotations

import re
from fractions import Fraction

import pytest
import z3

from matrix import reference as R
from matrix.harness import cli

FAMILIES = R.FAMILIES


def fam(name: str) -> R.Family:
    return R.FAMILY[name]


def confirm_tick(f: R.Family, prop: str, state: dict, candidate: str, decision: str) -> None:
    """A memoryless counterexample: the reference (exact readings, as the point obligations
    are) decides `decision` for `candidate`, and the claim fails there."""
    d = R.decide(f, state, request=candidate, exact=True)
    assert d.behaviour == decision, (state, candidate, d.behaviour, decision, d.status)
    assert R.claim_fails(f, prop, state, d), (prop, state, decision)


def confirm_run(f: R.Family, prop: str, run: list[dict]) -> None:
    """A counterexample run: stepped by the reference from the initial memory it decides what
    the run records at every tick, and the claim fails at its last tick."""
    ctl = R.Stepper(f, exact=True)
    for i, tick in enumerate(run):
        d = ctl.step(dict(tick["state"], t=tick["t"]), tick["request"])
        if d.behaviour != tick["decision"]:
            # a solver's run may sit on a timer's boundary to the last float: only there may
            # the reference's time arithmetic part from the runtime's
            assert ctl.edge, (i, run, d.behaviour, d.status)
            d.behaviour = run[-1]["decision"]
            break
    assert d.behaviour == run[-1]["decision"]
    assert R.claim_fails(f, prop, dict(run[-1]["state"]), d), (prop, run[-1])


def confirm_counterexample(f: R.Family, prop: str, cx: dict) -> None:
    if "run" in cx:
        confirm_run(f, prop, cx["run"])
    else:
        confirm_tick(f, prop, cx["state"], cx["candidate"], cx["decision"])


# ---------------------------------------------------------------- check

@pytest.mark.parametrize("name", FAMILIES)
def test_check(name):
    f = fam(name)
    code, out, _ = cli("check", f.spec, "--json", "--timeout", "120", ok=(0, 1))
    assert code == (0 if out["consistent"] else 1)
    violated = [x for x in out["findings"] if x["check"] == "property_violated"]
    if name != "uncertainty":
        assert [x["subject"] for x in violated] == [R.FALSE_PROPERTY[name]], out["findings"]
    for x in violated:
        if "run" in x:
            confirm_run(f, x["subject"], x["run"])
        else:
            confirm_tick(f, x["subject"], x["witness"], x["candidate"], x["decision"])
    for x in out["findings"]:
        assert x["subject"] != R.TRUE_PROPERTY[name], x
        if x["witness"] is not None and x["check"] != "property_violated":
            R.decide(f, x["witness"])     # a complete state of the family's variables


def test_check_refutes_a_false_property_under_uncertainty():
    f = fam("uncertainty")
    _, out, _ = cli("check", f.spec, "--json", "--timeout", "120", ok=(0, 1))
    violated = [x for x in out["findings"] if x["check"] == "property_violated"]
    assert [x["subject"] for x in violated] == [R.FALSE_PROPERTY["uncertainty"]], out["findings"]


# ---------------------------------------------------------------- prove, prove --verify

_PROOFS: dict = {}


@pytest.fixture(scope="module")
def proofs(tmp_path_factory):
    """prove of a family, once per module: proofs(name) -> (exit code, report, certificate directory)."""
    def get(name: str):
        if name not in _PROOFS:
            d = tmp_path_factory.mktemp(f"proofs-{name}")
            code, report, _ = cli("prove", fam(name).spec, "--out", d, "--timeout", "120", "--json", ok=(0, 1))
            _PROOFS[name] = (code, report, d / f"matrix-{name}")
        return _PROOFS[name]
    yield get
    _PROOFS.clear()


# the collections family's false property is refuted only after both solvers' 10 s in the
# float model (three member slots of rounded squared distances): the slow tier
HEAVY = {"collections": [pytest.mark.slow]}
PROVED = [pytest.param(n, marks=HEAVY.get(n, [])) for n in FAMILIES]


@pytest.mark.parametrize("name", PROVED)
def test_prove(name, proofs):
    f = fam(name)
    code, report, _ = proofs(name)
    assert code == 1 and not report["proved"]
    status = {o["id"]: o for o in report["obligations"]}
    assert status[R.TRUE_PROPERTY[name]]["status"] == "proved"
    false = status[R.FALSE_PROPERTY[name]]
    assert false["status"] == "refuted", false
    confirm_counterexample(f, R.FALSE_PROPERTY[name], false["counterexample"])
    for o in report["obligations"]:
        assert o["status"] != "refuted" or o["id"] in (R.FALSE_PROPERTY[name], "robust." + R.FALSE_PROPERTY[name]), o
        assert o["id"] != "robust." + R.TRUE_PROPERTY[name] or o["status"] != "refuted", o


@pytest.mark.parametrize("name", ["uncertainty"])
def test_prove_robust_refutation(name, proofs):
    """robust.<false property>: the reference's robust decision at the readings, the claim
    failing at the true state, which lies in the readings' box."""
    f = fam(name)
    o = {o["id"]: o for o in proofs(name)[1]["obligations"]}["robust." + R.FALSE_PROPERTY[name]]
    assert o["status"] == "refuted", o
    cx = o["counterexample"]
    d = R.decide(f, cx["state"], request=cx["candidate"])
    assert d.behaviour == cx["decision"], (cx, d.status)
    for var, u in f.uncertain.items():
        assert abs(Fraction(cx["true_state"][var]) - Fraction(cx["state"][var])) <= Fraction(u)
    assert R.claim_fails(f, R.FALSE_PROPERTY[name], cx["true_state"], d)


def test_proof_notes_do_not_contradict_the_runs(proofs):
    report = proofs("all")[1]
    status = {o["id"]: o for o in report["obligations"]}
    prop = R.FALSE_PROPERTY["all"]
    assert status[prop]["status"] == "refuted"
    note = status["robust." + prop].get("note") or ""
    assert "property is proved" not in note, note


def _verify(directory) -> tuple[int, dict]:
    code, out, _ = cli("prove", "--verify", directory, "--json", ok=(0, 1))
    return code, out


@pytest.mark.parametrize("name", [p for p in PROVED if p.values[0] != "all"])
def test_prove_verify(name, proofs):
    """The written certificate re-checks: every proved obligation still proved, the refuted
    one still refuted (by its evidence), nothing stale; exit 1 for the refutation."""
    code, out = _verify(proofs(name)[2])
    assert code == 1 and not out["stale"]
    for o in out["obligations"]:
        if o["id"] == R.FALSE_PROPERTY[name]:
            assert (o["ok"], o["message"]) == (False, "the obligation is refuted"), o
        else:
            assert o["ok"], o


@pytest.mark.slow                    # about a minute: three solver runs over members and time
def test_prove_verify_with_members_in_a_refuting_run(proofs):
    code, out = _verify(proofs("all")[2])
    assert code == 1 and not out["stale"]
    for o in out["obligations"]:
        if o["id"] == R.FALSE_PROPERTY["all"]:
            assert (o["ok"], o["message"]) == (False, "the obligation is refuted"), o
        else:
            assert o["ok"], o


def _true_only(name: str, tmp_path):
    """The family's spec without its false property."""
    text = fam(name).spec.read_text()
    prop = R.FALSE_PROPERTY[name]
    text = re.sub(r'\[\[properties\]\]\nid = "%s"\nclaim = "[^"]*"\n' % re.escape(prop), "", text)
    assert prop not in text
    spec = tmp_path / f"{name}.toml"
    spec.write_text(text)
    return spec


@pytest.mark.parametrize("name", FAMILIES)
def test_prove_and_verify_true_properties(name, tmp_path):
    """A spec whose properties all hold: prove exits 0 and its certificate verifies (exit 0)."""
    spec = _true_only(name, tmp_path)
    code, report, _ = cli("prove", spec, "--out", tmp_path / "proofs", "--timeout", "120", "--json", ok=(0, 1))
    assert code == 0 and report["proved"], [o for o in report["obligations"] if o["status"] != "proved"]
    code, out = _verify(tmp_path / "proofs" / f"matrix-{name}")
    assert code == 0 and out["verified"], out


# ---------------------------------------------------------------- export

def _pins(f: R.Family, s: dict) -> str:
    """SMT-LIB assertions fixing the exported variables to a state's readings (exact binary64 values)."""
    def num(v) -> str:
        q = Fraction(v)
        return f"(/ {q.numerator}.0 {q.denominator}.0)" if q >= 0 else f"(- (/ {-q.numerator}.0 {q.denominator}.0))"

    out = []
    for var, kind in R.SCALARS.items():
        v = s[var]
        if kind == "zone":
            out.append(f"(assert (= |{var}| |{var}!{R.ZONES.index(v)}|))")
        elif kind == "bool":
            out.append(f"(assert (= |{var}| {'true' if v else 'false'}))")
        else:
            out.append(f"(assert (= |{var}| {num(v)}))")
    if f.members:
        crew = s.get("crew", [])
        out.append(f"(assert (= |crew.count| {len(crew)}))")
        for i, m in enumerate(crew):
            out.append(f"(assert (= |crew[{i}].x| {num(m['x'])}))")
            out.append(f"(assert (= |crew[{i}].y| {num(m['y'])}))")
            out.append(f"(assert (= |crew[{i}].role| |crew.role!{R.ROLES.index(m['role'])}|))")
    return "\n".join(out)


def _valid(f: R.Family, s: dict) -> bool:
    d = R.decide(f, s, exact=True)
    return all(v != "bad" for c, v in d.status.items() if c not in R.TEMPORAL)


@pytest.mark.parametrize("name", FAMILIES)
@pytest.mark.parametrize("flt", [False, pytest.param(True, marks=pytest.mark.slow)])
def test_export_smtlib(name, flt):
    """The exported text reads in z3, and with a state's readings pinned each behaviour is
    permitted in it exactly where the reference (exact readings; a first tick for a family
    with time) permits it."""
    f = fam(name)
    _, text, _ = cli("export", f.spec, "--format", "smtlib", *(["--float"] if flt else []))
    z3.parse_smt2_string(text)
    from matrix import gen
    states = [s for s in gen.states(f, 31, 80, bad=0.0, boxes=False) if _valid(f, s)][:12]
    assert len(states) == 12
    for s in states:
        for b in R.CHAIN:
            solver = z3.Solver()
            solver.set("rlimit", 5_000_000)
            first = "\n(assert |initial|)" if f.time else ""      # the tick relation, at a first tick
            solver.add(z3.parse_smt2_string(text + _pins(f, s) + first +
                                            f"\n(assert |domain|)\n(assert |permitted.{b}|)"))
            verdict = solver.check()
            assert verdict != z3.unknown, (s, b)
            assert (verdict == z3.sat) == R.permits(f, s, b, exact=True), (s, b, verdict)


@pytest.mark.parametrize("name", FAMILIES)
def test_export_float_reads_in_z3(name):
    _, text, _ = cli("export", fam(name).spec, "--format", "smtlib", "--float")
    z3.parse_smt2_string(text)
    assert "(define-fun |permitted.continue|" in text


@pytest.mark.parametrize("name", ["time", "all"])
def test_export_of_time_says_what_it_encodes(name):
    _, text, _ = cli("export", fam(name).spec, "--format", "smtlib")
    header = [line for line in text.splitlines() if line.startswith(";")]
    assert any("memory" in line or "first tick" in line for line in header), header
    assert "(define-fun |holds.settled| () Bool false)" not in text
