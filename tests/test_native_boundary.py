"""The native controller at the boundaries the solver finds (certexplain.testing's
boundary_states: margins within 1e-3 of zero on both sides, re-checked by the runtime):
bit-identical margins and the same decision as the Python runtime."""
from __future__ import annotations

import shutil

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from certexplain.testing import boundary_states

from test_native_agree import bits, key, pair

SETTINGS = settings(max_examples=30, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
SPECS = ["specs/paper_table2.toml", "specs/ssm_iso15066.toml", "specs/palletizing.toml",
         "specs/construction-v2.toml", "tests/envelopes/palletiser.toml"]

pytestmark = pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")


@pytest.fixture(scope="module", autouse=True)
def _cache(tmp_path_factory):
    mp = pytest.MonkeyPatch()
    mp.setenv("XDG_CACHE_HOME", str(tmp_path_factory.mktemp("cache")))
    yield
    mp.undo()


@pytest.mark.parametrize("path", SPECS)
@SETTINGS
@given(data=st.data())
def test_boundary_states_bit_identical(path, data):
    env, nat = pair(path)
    s = data.draw(boundary_states(env, width=1e-3))
    want, got = env.decide(s), nat.decide(s)
    assert key(got) == key(want)
    assert bits(got.values) == bits(want.values)
