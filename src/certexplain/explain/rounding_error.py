"""A sound bound on how far the runtime's float64 value of a numeric IR node may be from its
exact value (on the same float inputs), over the declared ranges.

With E bounding the error of a requirement's margin, every state the controller permits
(float margin >= 0) has exact margin >= -E: the exact question with each margin relaxed by
its E contains every float64 answer. Its infeasibility proves that no float64 state
permits the target, and its lower bound is a lower bound for the controller's states; one
exact linear check instead of a search over the float model (explain/controller.py).

Per operation, with u = 2^-53, M the enclosure's largest magnitude (ir/passes/intervals)
and e the operands' errors:
  add, sub   e_a + e_b + u (M + e_a + e_b) + eta
  mul        (|a| + e_a) e_b + |b| e_a, plus the rounding as above
  div        by a constant c != 0: e_a / |c|, plus the rounding
  sqrt       sqrt(e_a) (sqrt is 1/2-Hoelder), plus the rounding
  neg, abs, min, max, to_real   no rounding: the largest operand error
  ite        on a condition without arithmetic (bools, enums): the larger branch error
anything else (a comparison inside arithmetic, collections, a division by a variable) has
no bound here (None): the caller then searches the float model."""
from __future__ import annotations

import math
from fractions import Fraction

from ..ir import Node, iter_nodes

U = Fraction(1, 2 ** 53)
ETA = Fraction(2) ** -1074
_EXACT = frozenset({"neg", "abs", "min", "max", "to_real", "strict"})
_ROUNDED = frozenset({"add", "sub", "mul", "div", "sqrt"})
_CONDITION_OPS = frozenset({"var", "const", "eq", "ne", "not", "and", "or"})


def _mag(iv, n: Node) -> Fraction | None:
    r = iv.walk(n)
    if r is None or not (math.isfinite(r[0]) and math.isfinite(r[1])):
        return None
    return max(abs(Fraction(r[0])), abs(Fraction(r[1])))


def _exact_condition(c: Node) -> bool:
    """A condition the runtime decides without rounding: bool / enum tests."""
    return all(n.op in _CONDITION_OPS and (n.op not in ("eq", "ne") or not n.args[0].type.numeric
                                           or n.args[0].type.kind == "int")
               for n in iter_nodes(c))


def error_bound(node: Node, iv) -> Fraction | None:
    """A bound on |float64 value - exact value| of node over the ranges, or None."""
    memo: dict[Node, Fraction | None] = {}
    for n in _post(node):
        memo[n] = _one(n, memo, iv)
        if memo[n] is None:
            return None
    return memo[node]


def _post(root: Node) -> list[Node]:
    out, seen, stack = [], set(), [(root, False)]
    while stack:
        n, done = stack.pop()
        if done:
            out.append(n)
            continue
        if n in seen:
            continue
        seen.add(n)
        stack.append((n, True))
        if n.op != "ite":
            stack.extend((a, False) for a in n.args)
        else:
            stack.extend((a, False) for a in n.args[1:])
    return out


def _one(n: Node, memo, iv) -> Fraction | None:
    op = n.op
    if op in ("const", "var", "param"):
        return Fraction(0)
    if n.type.kind == "int" and op in ("add", "sub", "mul", "neg", "abs", "min", "max"):
        return Fraction(0) if all(memo[a] == 0 for a in n.args) else None
    if op in _EXACT:
        extra = ETA if op == "strict" else 0
        return max(memo[a] for a in n.args) + extra
    if op == "ite":
        if not _exact_condition(n.args[0]):
            return None
        return max(memo[n.args[1]], memo[n.args[2]])
    if op not in _ROUNDED:
        return None
    m = _mag(iv, n)
    if m is None:
        return None
    if op in ("add", "sub"):
        e = memo[n.args[0]] + memo[n.args[1]]
    elif op == "mul":
        a, b = n.args
        ma, mb = _mag(iv, a), _mag(iv, b)
        if ma is None or mb is None:
            return None
        e = (ma + memo[a]) * memo[b] + mb * memo[a]
    elif op == "div":
        a, b = n.args
        if b.op != "const" or float(b.value) == 0:
            return None
        e = memo[a] / abs(Fraction(b.value))
    else:
        ea = memo[n.args[0]]
        e = Fraction(math.sqrt(ea) * (1 + 1e-15)) if ea else Fraction(0)   # math.sqrt rounds
        if e and e * e < ea:
            e = Fraction(math.nextafter(float(e), math.inf))
    return e + U * (m + e) + ETA
