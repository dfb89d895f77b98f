"""IR-to-IR rewrites shared by every backend: negation normal form, margins, definedness.

Margins (docs/spec.md, Margins) are themselves IR numeric expressions, so every numeric backend
computes them the same way:
  a >= b, a > b   ->  a - b          a <= b, a < b  ->  b - a
  a == b (numbers) -> -|a - b|       a != b (numbers) -> |a - b|
  strict forms (>, <, !=) map an exact 0 to the smallest negative float (op `strict`),
  so that margin >= 0 holds exactly when the comparison does
  enum/bool atoms  ->  +1 when they hold, -1 when not
  and -> min, or -> max (after pushing `not` down to the atoms)
"""
from __future__ import annotations

from .nodes import FLIP, Node, TRUE, FALSE, const
from .types import BOOL, REAL


def _mk(op, args, type_=BOOL, value=None) -> Node:
    return Node(op, tuple(args), value, type_)


def conj(items) -> Node:
    items = [i for i in items if i is not TRUE]
    if any(i is FALSE for i in items):
        return FALSE
    if not items:
        return TRUE
    return items[0] if len(items) == 1 else _mk("and", items)


def nnf(n: Node, positive: bool = True) -> Node:
    """Negation normal form over and/or/atoms; implies and boolean ite are expanded."""
    op = n.op
    if op == "not":
        return nnf(n.args[0], not positive)
    if op in ("and", "or"):
        kind = op if positive else ("or" if op == "and" else "and")
        return _mk(kind, [nnf(a, positive) for a in n.args])
    if op == "implies":
        a, b = n.args
        return nnf(_mk("or", [_mk("not", [a]), b]), positive)
    if op == "ite" and n.type.kind == "bool":
        c, a, b = n.args
        return nnf(_mk("or", [_mk("and", [c, a]), _mk("and", [_mk("not", [c]), b])]), positive)
    if op in FLIP:
        return n if positive else _mk(FLIP[op], n.args)
    if op == "const":
        return n if positive else const(not n.value)
    return n if positive else _mk("not", [n])          # bool variable (or bool-valued ite leaf)


def _num(op, args, type_=REAL, value=None) -> Node:
    return Node(op, tuple(args), value, type_)


_ONE, _MINUS_ONE = const(1.0), const(-1.0)


def _flag(cond: Node) -> Node:
    return _num("ite", [cond, _ONE, _MINUS_ONE])


def margin(n: Node) -> Node:
    """Signed margin of a boolean node, >= 0 iff it holds (see module doc)."""
    return _margin(nnf(n))


def _margin(n: Node) -> Node:
    op = n.op
    if op == "and":
        return _num("min", [_margin(a) for a in n.args])
    if op == "or":
        return _num("max", [_margin(a) for a in n.args])
    if op in ("ge", "gt", "le", "lt", "eq", "ne"):
        a, b = n.args
        if not a.type.numeric:
            return _flag(n)
        if op in ("ge", "gt"):
            d = _num("sub", [a, b])
        elif op in ("le", "lt"):
            d = _num("sub", [b, a])
        elif op == "eq":
            return _num("neg", [_num("abs", [_num("sub", [a, b])])])
        else:
            d = _num("abs", [_num("sub", [a, b])])
        return _num("strict", [d]) if op in ("gt", "lt", "ne") else d
    if op == "const":
        return _ONE if n.value else _MINUS_ONE
    return _flag(n)                                       # bool var, not var


def defined(n: Node) -> Node:
    """Condition under which evaluating n raises nothing (no /0, no sqrt of a negative).

    Strict in every operand except the branches of a numeric `ite`, which only need to be
    defined when taken; TRUE when n contains neither `/` nor `sqrt`."""
    memo: dict[int, Node] = {}

    def go(m: Node) -> Node:
        key = id(m)
        if key in memo:
            return memo[key]
        if m.op == "ite":
            c, a, b = m.args
            da, db = go(a), go(b)
            parts = [go(c)]
            if da is not TRUE:
                parts.append(_mk("implies", [c, da]))
            if db is not TRUE:
                parts.append(_mk("implies", [_mk("not", [c]), db]))
            r = conj(parts)
        else:
            parts = [go(a) for a in m.args]
            if m.op == "div":
                parts.append(_mk("ne", [m.args[1], const(0)]))
            elif m.op == "sqrt":
                parts.append(_mk("ge", [m.args[0], const(0)]))
            r = conj(parts)
        memo[key] = r
        return r

    return go(n)


def defined_lazy(n: Node) -> Node:
    """Definedness under Python's short-circuit evaluation of the condition itself (how the
    runtime evaluates a property's claim): `a and b` needs b defined only where a holds,
    `a or b` and `implies(a, b)` only where a fails / holds, `ite` only on the taken branch.
    Used for `[[properties]]` claims; constraints use the strict `defined(margin(.))`."""
    memo: dict[int, Node] = {}

    def guard(cond: Node, d: Node) -> Node:
        return TRUE if d is TRUE else _mk("implies", [cond, d])

    def go(m: Node) -> Node:
        key = id(m)
        if key in memo:
            return memo[key]
        op = m.op
        if op in ("and", "or"):
            parts, prefix = [], []
            for a in m.args:
                da = go(a)
                if prefix and da is not TRUE:
                    ctx = conj(prefix)
                    da = guard(ctx, da)
                parts.append(da)
                prefix.append(a if op == "and" else _mk("not", [a]))
            r = conj(parts)
        elif op == "implies":
            a, b = m.args
            r = conj([go(a), guard(a, go(b))])
        elif op == "ite":
            c, a, b = m.args
            r = conj([go(c), guard(c, go(a)), guard(_mk("not", [c]), go(b))])
        else:
            parts = [go(a) for a in m.args]
            if op == "div":
                parts.append(_mk("ne", [m.args[1], const(0)]))
            elif op == "sqrt":
                parts.append(_mk("ge", [m.args[0], const(0)]))
            r = conj(parts)
        memo[key] = r
        return r

    return go(n)
