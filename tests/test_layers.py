"""The layers stand on each other in one direction only: each is imported alone, in a fresh
interpreter, and what it pulled in is checked. And the IR is hash-consed: memo tables stay
as small as the number of distinct subexpressions, however often a formula is asked for."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

import certexplain
from certexplain.ir import Node, const, interned, var
from certexplain.ir.types import REAL

from conftest import CONSTRUCTION

# layer -> packages it must not load (directly or through what it imports)
LAYERS = {
    "certexplain.ir": ["certexplain.backends", "certexplain.solve", "certexplain.explain",
                       "certexplain.verify", "certexplain.envelope", "z3", "casadi", "numpy"],
    "certexplain.ir.passes": ["certexplain.backends", "certexplain.solve", "certexplain.explain",
                              "certexplain.verify", "z3", "casadi"],
    "certexplain.backends.runtime": ["certexplain.solve", "certexplain.explain",
                                     "certexplain.verify", "z3", "casadi", "highspy"],
    "certexplain.backends.smtlib": ["certexplain.solve", "certexplain.explain",
                                    "certexplain.verify", "z3", "casadi"],
    "certexplain": ["certexplain.solve", "certexplain.explain", "certexplain.verify.check",
                    "certexplain.verify.prove", "z3", "casadi", "highspy", "cvc5"],
    "certexplain.solve": ["certexplain.explain", "certexplain.verify", "certexplain.dialogue"],
    "certexplain.explain": ["certexplain.verify", "certexplain.dialogue", "certexplain.fleet"],
    "certexplain.verify.check": ["certexplain.explain", "certexplain.dialogue"],
    "certexplain.units": ["certexplain.envelope", "certexplain.solve", "certexplain.verify", "z3"],
}


@pytest.mark.parametrize("layer", sorted(LAYERS))
def test_a_layer_imported_alone_pulls_in_only_what_lies_below(layer):
    code = (f"import json, sys; import {layer}; "
            "print(json.dumps(sorted(m for m in sys.modules)))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    loaded = json.loads(out.stdout)
    bad = [m for m in loaded for p in LAYERS[layer] if m == p or m.startswith(p + ".")]
    assert bad == [], f"{layer} loads {bad}"


def test_equal_structure_is_one_node():
    x = var("s.x", REAL)
    a = Node("add", (x, const(1.0)), None, REAL)
    b = Node("add", (var("s.x", REAL), const(1.0)), None, REAL)
    assert a is b and hash(a) == hash(b)
    assert Node("add", (x, const(1)), None, REAL) is not a          # 1 and 1.0 are told apart
    assert const(0.0) is not const(-0.0)


def _memo_size(p) -> int:
    """Entries memoised by a pass, or by each pass of a composition (the member slots'
    unrolling, then the preparation)."""
    return _memo_size(p.first) + _memo_size(p.second) if hasattr(p, "first") else len(p.memo)


def test_asking_for_the_same_formulas_again_grows_no_table():
    from certexplain.members import for_solvers
    env = for_solvers(certexplain.load(CONSTRUCTION))      # the solvers' envelope: member slots
    enc = env.encoding("exact")
    low = env.lowering("exact")
    for cid in env.spec.constraints:                     # first time: build everything
        enc.holds(cid)
        low.lower(low.holds(cid))
    sizes = (len(enc.z3.memo), len(enc._terms), _memo_size(low.prepare), interned())
    for _ in range(1000):
        for cid in env.spec.constraints:
            enc.holds(cid)
            low.lower(low.holds(cid))
            low.condition(env.spec.constraints[cid].holds)
    assert (len(enc.z3.memo), len(enc._terms), _memo_size(low.prepare)) == sizes[:3]
    assert interned() <= sizes[3] + 50


def test_a_definition_used_twice_is_one_subterm_everywhere():
    from certexplain.ir import iter_nodes
    env = certexplain.load(CONSTRUCTION)
    sep = env.spec.defines["separation"]
    users = [c for c in env.spec.constraints.values()
             if any(n is sep for n in iter_nodes(c.holds))]
    assert len(users) >= 3                               # proximity, guidance zone, clearance
    src = env.source
    # computed once per tick for all three, plus the crew's own separation in its loop
    assert src.count("_sqrt(") == 1 + len(env.spec.collections["crew"].defines)
