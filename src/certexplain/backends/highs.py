"""HiGHS backend: prepared linear IR -> a mixed-integer linear program, solved by HiGHS.

Translation only (the IR is the requirements of a question with its pinned readings
substituted, and the cost of ir/passes/cost.py): numeric variables become columns with
their ranges, bools binaries, enums one binary per value summing to 1. A condition is
asserted under an indicator (a binary that switches it on): `and` passes the indicator
down, `or` splits it among one binary per disjunct, an atom `e >= 0` becomes the big-M
row e >= L (1 - z) with L the least value of e over the ranges (interval enclosure), so
no row is weaker or stronger than the atom. abs / min / max / ite inside numbers get an
auxiliary column with exact big-M rows. Strict atoms get a small margin. HiGHS answers
are candidates only: callers certify them exactly (z3) and re-check them at runtime.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..ir import Node
from ..ir.passes.intervals import Intervals
from ..ir.rewrite import nnf

EPS = 1e-7


_QUIET = False


def _highs():
    """A HiGHS instance; the first one prints a banner on file descriptor 1, which must not
    reach stdout (JSON output), so that one is made with fd 1 pointed at /dev/null."""
    global _QUIET, highspy
    import highspy
    if _QUIET:
        return highspy.Highs()
    import os
    import sys
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            h = highspy.Highs()
    finally:
        os.dup2(saved, 1)
        os.close(saved)
    _QUIET = True
    return h


def _reset_scheduler() -> bool:
    """Drop a thread scheduler another Highs instance in this process started with more
    threads (then `threads = 1` is an error and HiGHS solves nothing); True if done."""
    reset = getattr(highspy.Highs, "resetGlobalScheduler", None) or \
        getattr(highspy.Highs, "resetThreadScheduler", None)
    if reset is None:
        return False
    reset(True)
    return True


class NotLinear(Exception):
    """The IR has a construct this backend does not translate (a product of variables...)."""


class Infeasible(Exception):
    """A condition is false whatever the variables (e.g. FALSE asserted unconditionally)."""


@dataclass
class Milp:
    lo: list[float] = field(default_factory=list)
    hi: list[float] = field(default_factory=list)
    integer: list[bool] = field(default_factory=list)
    rows: list[tuple[dict[int, float], float, float]] = field(default_factory=list)

    def col(self, lo: float, hi: float, integer: bool = False) -> int:
        self.lo.append(lo)
        self.hi.append(hi)
        self.integer.append(integer)
        return len(self.lo) - 1

    def binary(self) -> int:
        return self.col(0.0, 1.0, True)

    def row(self, coefs: dict[int, float], lo: float, hi: float) -> None:
        coefs = {k: v for k, v in coefs.items() if v != 0}
        if not coefs:
            if lo > 1e-9 or hi < -1e-9:
                raise Infeasible
            return
        self.rows.append((coefs, lo, hi))


Lin = tuple[dict[int, float], float]          # (column -> coefficient, constant)


def _add(a: Lin, b: Lin, k: float = 1.0) -> Lin:
    d = dict(a[0])
    for c, v in b[0].items():
        d[c] = d.get(c, 0.0) + k * v
    return d, a[1] + k * b[1]


def _scale(a: Lin, k: float) -> Lin:
    return {c: v * k for c, v in a[0].items()}, a[1] * k


class MilpTranslator:
    """Builds the MILP of one question over the variables in `ranges` (free ones)."""

    def __init__(self, spec, free: list[str], ranges: dict[str, tuple[float, float]]):
        self.spec, self.free = spec, free
        self.m = Milp()
        self.iv = Intervals(ranges)
        self.cols: dict[str, int] = {}
        self.codes: dict[str, dict[str, int]] = {}
        self.aux: dict[str, int] = {}
        self.memo: dict[Node, Lin] = {}
        for v in free:
            var = spec.variables[v]
            k = var.type.kind
            if k in ("real", "int"):
                self.cols[v] = self.m.col(float(var.range[0]), float(var.range[1]), k == "int")
            elif k == "bool":
                self.cols[v] = self.m.binary()
            else:
                self.codes[v] = {x: self.m.binary() for x in var.type.values}
                self.m.row({c: 1.0 for c in self.codes[v].values()}, 1.0, 1.0)

    # numbers ------------------------------------------------------------------------
    def bounds(self, n: Node) -> tuple[float, float]:
        r = self.iv.walk(n)
        if r is None or not (math.isfinite(r[0]) and math.isfinite(r[1])):
            raise NotLinear("an unbounded expression")
        return r

    def lin(self, n: Node) -> Lin:
        if n in self.memo:
            return self.memo[n]
        op = n.op
        if op == "const":
            out = ({}, float(n.value))
        elif op == "var":
            if n.value not in self.cols or not n.type.numeric:
                raise NotLinear(f"variable {n.value}")
            out = ({self.cols[n.value]: 1.0}, 0.0)
        elif op == "aux":
            if n.value not in self.aux:
                self.aux[n.value] = self.m.col(0.0, math.inf)
            out = ({self.aux[n.value]: 1.0}, 0.0)
        elif op == "to_real":
            out = self.lin(n.args[0])
        elif op == "add":
            out = _add(self.lin(n.args[0]), self.lin(n.args[1]))
        elif op == "sub":
            out = _add(self.lin(n.args[0]), self.lin(n.args[1]), -1.0)
        elif op == "neg":
            out = _scale(self.lin(n.args[0]), -1.0)
        elif op == "mul":
            a, b = self.lin(n.args[0]), self.lin(n.args[1])
            if a[0] and b[0]:
                raise NotLinear("a product of variables")
            out = _scale(b, a[1]) if not a[0] else _scale(a, b[1])
        elif op == "div":
            a, b = self.lin(n.args[0]), self.lin(n.args[1])
            if b[0] or b[1] == 0:
                raise NotLinear("a division by a variable")
            out = _scale(a, 1.0 / b[1])
        elif op in ("abs", "min", "max", "ite"):
            out = self._piecewise(n)
        elif op == "guard":                      # its condition is part of definedness
            out = self.lin(n.args[1])
        else:
            raise NotLinear(f"operator {op}")
        self.memo[n] = out
        return out

    def _piecewise(self, n: Node) -> Lin:
        lo, hi = self.bounds(n)
        t = self.m.col(lo - 1.0, hi + 1.0)
        tl: Lin = ({t: 1.0}, 0.0)
        if n.op == "ite":
            c, a, b = n.args
            y = self.m.binary()
            self.require(c, (y, True))
            self.require(nnf(c, False), (y, False))
            self._equal_if(tl, self.lin(a), (y, True), n.args[1])
            self._equal_if(tl, self.lin(b), (y, False), n.args[2])
            return tl
        if n.op == "abs":
            parts = [n.args[0], Node("neg", (n.args[0],), None, n.args[0].type)]
            pick = max
        else:
            parts, pick = list(n.args), (min if n.op == "min" else max)
        ys = [self.m.binary() for _ in parts]
        self.m.row({y: 1.0 for y in ys}, 1.0, 1.0)
        for p, y in zip(parts, ys):
            e = self.lin(p)
            d = _add(tl, e, -1.0)                    # t - e
            if pick is max:
                self._ge(d, None)                    # t >= every part
            else:
                self._ge(_scale(d, -1.0), None)      # t <= every part
            self._equal_if(tl, e, (y, True), p)      # t == the picked part
        return tl

    def _equal_if(self, t: Lin, e: Lin, ind, node: Node) -> None:
        d = _add(t, e, -1.0)
        self._ge(d, ind)
        self._ge(_scale(d, -1.0), ind)

    def _range(self, e: Lin) -> tuple[float, float]:
        lo = hi = e[1]
        for c, v in e[0].items():
            a, b = self.m.lo[c], self.m.hi[c]
            lo += min(v * a, v * b)
            hi += max(v * a, v * b)
        return lo, hi

    def _ge(self, e: Lin, ind, eps: float = 0.0) -> None:
        """e >= eps, when the indicator (column, on-value) is on (always if None)."""
        coefs, k = e
        lo, _ = self._range(e)
        if ind is None:
            self.m.row(coefs, eps - k, math.inf)
            return
        if lo - eps >= 0:
            return
        if not math.isfinite(lo):
            raise NotLinear("no big-M bound")
        col, on = ind
        big = eps - lo                                # e - eps >= -big * (off)
        c = dict(coefs)
        if on:                                        # off = 1 - y
            c[col] = c.get(col, 0.0) - big
            self.m.row(c, eps - k - big, math.inf)
        else:                                         # off = y
            c[col] = c.get(col, 0.0) + big
            self.m.row(c, eps - k, math.inf)

    # conditions --------------------------------------------------------------------
    def require(self, n: Node, ind=None) -> None:
        """Assert the NNF condition n (when the indicator is on)."""
        op = n.op
        if op == "const":
            if n.value:
                return
            if ind is None:
                raise Infeasible
            col, on = ind
            self.m.row({col: 1.0}, 0.0, 0.0) if on else self.m.row({col: 1.0}, 1.0, 1.0)
            return
        if op == "and":
            for a in n.args:
                self.require(a, ind)
            return
        if op == "or":
            ys = [self.m.binary() for _ in n.args]
            coefs = {y: 1.0 for y in ys}
            if ind is None:
                self.m.row(coefs, 1.0, math.inf)
            else:
                col, on = ind
                coefs[col] = coefs.get(col, 0.0) + (-1.0 if on else 1.0)
                self.m.row(coefs, 0.0 if on else 1.0, math.inf)
            for a, y in zip(n.args, ys):
                self.require(a, (y, True))
            return
        if op in ("ge", "gt", "le", "lt", "eq", "ne") and n.args[0].type.numeric:
            a, b = self.lin(n.args[0]), self.lin(n.args[1])
            e = _add(a, b, -1.0)
            scale = max(1.0, max((abs(v) for v in e[0].values()), default=1.0))
            if op in ("ge", "gt"):
                self._ge(e, ind, EPS * scale if op == "gt" else 0.0)
            elif op in ("le", "lt"):
                self._ge(_scale(e, -1.0), ind, EPS * scale if op == "lt" else 0.0)
            elif op == "eq":
                self._ge(e, ind)
                self._ge(_scale(e, -1.0), ind)
            else:
                x, y = n.args
                self.require(Node("or", (Node("gt", (x, y), None, n.type),
                                         Node("lt", (x, y), None, n.type)), None, n.type), ind)
            return
        self._discrete(n, ind)

    def _indicator_row(self, col: int, positive: bool, ind) -> None:
        """binary col == 1 (positive) or == 0, when ind is on."""
        if ind is None:
            self.m.row({col: 1.0}, 1.0, 1.0) if positive else self.m.row({col: 1.0}, 0.0, 0.0)
            return
        icol, on = ind
        z = ({icol: 1.0}, 0.0) if on else ({icol: -1.0}, 1.0)       # the indicator's value
        x = ({col: 1.0}, 0.0) if positive else ({col: -1.0}, 1.0)   # the literal's value
        self._ge(_add(x, z, -1.0), None)                            # literal >= indicator

    def _discrete(self, n: Node, ind) -> None:
        positive = True
        if n.op == "not":
            n, positive = n.args[0], False
        if n.op == "var" and n.type.kind == "bool":
            if n.value not in self.cols:
                raise NotLinear("a pinned bool")
            self._indicator_row(self.cols[n.value], positive, ind)
            return
        if n.op in ("eq", "ne") and positive:
            a, b = n.args
            if a.op == "const":
                a, b = b, a
            if a.op == "var" and b.op == "const" and a.value in self.codes:
                self._indicator_row(self.codes[a.value][b.value], n.op == "eq", ind)
                return
            if a.op == "var" and b.op == "const" and a.value in self.cols and a.type.kind == "bool":
                self._indicator_row(self.cols[a.value], (n.op == "eq") == bool(b.value), ind)
                return
        raise NotLinear(f"condition {n.op}")

    # objective and solving ------------------------------------------------------------
    def objective(self, n: Node) -> Lin:
        """A cost to minimise: sums of linear terms and ite(c, w, 0) with w >= 0 (paid
        whenever c holds: a binary y with `not c` required where y is off)."""
        if n.op == "add":
            return _add(self.objective(n.args[0]), self.objective(n.args[1]))
        if n.op == "ite" and n.args[2].op == "const" and n.args[1].op == "const" \
                and float(n.args[1].value) >= float(n.args[2].value):
            y = self.m.binary()
            self.require(nnf(n.args[0], False), (y, False))
            w, base = float(n.args[1].value), float(n.args[2].value)
            return {y: w - base}, base
        return self.lin(n)

    def solve(self, objective: Lin, seconds: float | None, bound: Lin | None = None,
              upper: float | None = None):
        """(status, {var: value}, objective value); status optimal | infeasible | unknown."""
        m = self.m
        rows = list(m.rows)
        if bound is not None and upper is not None:
            rows.append((bound[0], -math.inf, upper - bound[1]))
        h = _highs()
        h.setOptionValue("output_flag", False)
        h.setOptionValue("mip_rel_gap", 0.0)
        h.setOptionValue("mip_abs_gap", 1e-9)
        h.setOptionValue("primal_feasibility_tolerance", 1e-9)
        h.setOptionValue("mip_feasibility_tolerance", 1e-9)
        h.setOptionValue("threads", 1)
        if seconds is not None:
            h.setOptionValue("time_limit", max(seconds, 0.001))
        lp = highspy.HighsLp()
        ncol = len(m.lo)
        lp.num_col_, lp.num_row_ = ncol, len(rows)
        cost = np.zeros(ncol)
        for c, v in objective[0].items():
            cost[c] += v
        lp.col_cost_ = cost
        lp.col_lower_ = np.array(m.lo, dtype=float)
        lp.col_upper_ = np.array(m.hi, dtype=float)
        lp.row_lower_ = np.array([r[1] for r in rows], dtype=float)
        lp.row_upper_ = np.array([r[2] for r in rows], dtype=float)
        starts, index, value = [0], [], []
        for coefs, _, _ in rows:
            for c, v in coefs.items():
                index.append(c)
                value.append(v)
            starts.append(len(index))
        lp.a_matrix_.format_ = highspy.MatrixFormat.kRowwise
        lp.a_matrix_.start_ = np.array(starts, dtype=np.int32)
        lp.a_matrix_.index_ = np.array(index, dtype=np.int32)
        lp.a_matrix_.value_ = np.array(value, dtype=float)
        if any(m.integer):
            lp.integrality_ = [highspy.HighsVarType.kInteger if i else highspy.HighsVarType.kContinuous
                               for i in m.integer]
        h.passModel(lp)
        if h.run() == highspy.HighsStatus.kError and _reset_scheduler():
            h.run()                       # another Highs in the process started 2 threads
        status = h.getModelStatus()
        if status == highspy.HighsModelStatus.kInfeasible:
            return "infeasible", None, None
        if status != highspy.HighsModelStatus.kOptimal:
            return "unknown", None, None
        x = list(h.getSolution().col_value)
        vals = {}
        for v, c in self.cols.items():
            var = self.spec.variables[v]
            vals[v] = (x[c] > 0.5) if var.type.kind == "bool" else x[c]
        for v, codes in self.codes.items():
            vals[v] = max(codes, key=lambda k: x[codes[k]])
        obj = objective[1] + sum(v * x[c] for c, v in objective[0].items())
        return "optimal", vals, obj
