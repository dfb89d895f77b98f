"""`check`'s "no state exists" findings hold for the float64 controller, not only for reals."""
from __future__ import annotations

from certexplain import Envelope
from certexplain.loader import load_text

from test_prove_float_model import EPS


def test_a_constraint_that_holds_through_rounding_is_not_called_unsatisfiable():
    env = Envelope(load_text(EPS, "eps.toml"))
    assert env.decide({"human.x": 3.0}).behaviour == "go"       # float64: it always holds
    report = env.check().to_json()
    checks = {(f["check"], f["subject"]) for f in report["findings"]}
    assert ("unsatisfiable_constraint", "c") not in checks
    assert ("unreachable_behaviour", "go") not in checks
    assert ("inconclusive", "c") in checks                       # exact reals and float64 part
    assert ("property_violated", "never-go") in checks           # with a runtime witness
    assert report["consistent"] is False


def test_a_real_conflict_is_still_found(construction):
    from conftest import SPECS
    import certexplain
    report = certexplain.load(SPECS / "paper_table2.toml", lenient=True).check().to_json()
    [f] = [f for f in report["findings"] if f["check"] == "unreachable_behaviour"]
    assert f["subject"] == "manual_follow" and sorted(f["core"]) == ["guidance_zone", "proximity"]
