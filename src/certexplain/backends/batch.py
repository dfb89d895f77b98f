"""Numpy batch evaluator: the IR compiled to straight-line numpy over columns of states.

Column layout: one 1-d array per variable, aligned by row. Real/int columns are converted
to float64; bool columns must be numpy bool; enum columns may hold the value strings
(any numpy str dtype or a list of str) or integer codes (index into the declared values);
each becomes one equality mask per value, which the comparisons read directly (no object
arrays, no conversion of strings to codes unless an expression needs codes). A row whose reading is missing, of the wrong type or out of range
is not usable: every constraint reading that column is violated there (-inf), as in the
runtime. Only the columns some constraint reads are converted and validated.

The code is generated once per envelope: every subexpression is one numpy operation
computed once for all constraints; a constraint's margin is kept where its readings are
usable and its definedness condition (the same IR the solvers use) holds, and is finite.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from ..errors import StateError
from ..ir import Node, margin, variables
from ..ir.passes import Lowering
from ..ir.passes.intervals import may_overflow
from ..ir.walk import post_order
from ..state import as_float, is_number


# operator -> numpy expression template over operand names (this backend's table)
TABLE = {
    "add": "{0} + {1}", "sub": "{0} - {1}", "mul": "{0} * {1}", "div": "_div({0}, {1})",
    "neg": "-{0}", "abs": "_abs({0})", "sqrt": "_sqrt({0})", "to_real": "{0}",
    "strict": "_where({0} != 0, {0}, -5e-324)",
    "lt": "{0} < {1}", "le": "{0} <= {1}", "gt": "{0} > {1}", "ge": "{0} >= {1}",
    "eq": "{0} == {1}", "ne": "{0} != {1}",
    "not": "~{0}", "implies": "~{0} | {1}", "ite": "_where({0}, {1}, {2})",
    "finite": "_isfinite({0})",
    "down": "_nextafter({0}, -_inf)", "up": "_nextafter({0}, _inf)",   # box ends (boxes.py)
    "down_sum": "_where({0} == 0, {0}, _nextafter({0}, -_inf))",
    "up_sum": "_where({0} == 0, {0}, _nextafter({0}, _inf))",
}
_NARY = {"min": "_minimum", "max": "_maximum", "and": "&", "or": "|"}


class _Batch:
    def __init__(self, spec, lowering: Lowering):
        self.spec, self.lowering = spec, lowering
        self.lines: list[str] = []
        self.names: dict[Node, str] = {}
        self.count = 0

    def leaf(self, n: Node) -> str:
        if n.op == "const":
            if n.type.kind == "enum":
                return repr(n.type.values.index(n.value))
            return repr(n.value)
        if n.op == "var":
            i = self.index[n.value]
            if n.type.kind == "enum":                # codes, only when something needs them
                if i not in self.codes:
                    self.codes.add(i)
                    self.lines.append(f"    x{i} = _codes(e{i})")
            return f"x{i}"
        raise NotImplementedError(f"numpy backend has no translation for {n.op!r}")

    def enum_test(self, n: Node) -> str | None:
        """`var == 'v'` / `var != 'v'` on an enum: the column's own equality mask."""
        if n.op not in ("eq", "ne"):
            return None
        a, b = n.args
        if a.op == "const":
            a, b = b, a
        if a.op == "var" and a.type.kind == "enum" and b.op == "const":
            mask = f"e{self.index[a.value]}[{a.type.values.index(b.value)}]"
            return mask if n.op == "eq" else f"~{mask}"
        return None

    def value(self, root: Node) -> str:
        for n in post_order([root]):
            if n in self.names:
                continue
            test = self.enum_test(n)
            if test is not None:
                self.names[n] = test
                continue
            if not n.args:
                self.names[n] = self.leaf(n)
                continue
            a = [self.names[x] for x in n.args]
            if n.op in _NARY:
                op = _NARY[n.op]
                expr = a[0]
                for b in a[1:]:
                    expr = f"{op}({expr}, {b})" if op[0] == "_" else f"({expr} {op} {b})"
            elif n.op in TABLE:
                expr = TABLE[n.op].format(*a)
            else:
                raise NotImplementedError(f"numpy backend has no translation for {n.op!r}")
            self.count += 1
            t = f"t{self.count}"
            self.lines.append(f"    {t} = {expr}")
            self.names[n] = t
        return self.names[root]

    def conjunction(self, names: list[str]) -> str:
        """`a & b & ...` computed once per distinct set of masks."""
        if len(names) <= 1:
            return names[0] if names else ""
        key = tuple(names)
        if key not in self.masks:
            self.masks[key] = f"k{len(self.masks)}"
            self.lines.append(f"    {self.masks[key]} = {' & '.join(names)}")
        return self.masks[key]

    def compile(self):
        spec, low = self.spec, self.lowering
        needed = [v for v in spec.variables if any(v in c.variables for c in spec.constraints.values())]
        self.index = {v: i for i, v in enumerate(needed)}
        self.codes: set[int] = set()
        self.masks: dict[tuple, str] = {}
        self.lines = ["def evaluate(cols, n):"]
        for v, i in self.index.items():
            name = "e" if spec.variables[v].type.kind == "enum" else "x"
            self.lines.append(f"    {name}{i}, ok{i} = _col{i}(cols.get({v!r}), n)")
        self.lines.append("    with _errstate(all='ignore'):")
        body_start = len(self.lines)
        iv = low.intervals.walk
        outs = []
        for k, (cid, c) in enumerate(spec.constraints.items()):
            m = low.margin(c.holds)
            mname = self.value(m)
            reads = [f"ok{self.index[v]}" for v in sorted(c.variables, key=self.index.__getitem__)]
            d = low.defined(m)
            if d.op != "const":
                reads.append(self.value(d))
            elif d.value is False:
                reads.append("_false(n)")
            ok = self.conjunction(reads)
            finite = may_overflow(iv(m)) or _may_be_nan(m, iv)
            if finite:
                ok = f"{ok} & _isfinite({mname})" if ok else f"_isfinite({mname})"
            if ok:
                self.lines.append(f"    m{k} = _where({ok}, {mname}, _NINF)")
            else:
                self.lines.append(f"    m{k} = _full(n, {mname})")
            outs.append(f"m{k}")
        self.lines[body_start:] = ["    " + line for line in self.lines[body_start:]]
        self.lines.append(f"    return ({', '.join(outs)}{',' if len(outs) == 1 else ''}), "
                          f"{{{', '.join(f'{v!r}: ok{i}' for v, i in self.index.items())}}}")
        ns = {"_errstate": np.errstate, "_where": np.where, "_minimum": np.minimum,
              "_maximum": np.maximum, "_abs": np.abs, "_sqrt": np.sqrt, "_div": np.true_divide,
              "_isfinite": np.isfinite, "_NINF": -np.inf, "_codes": _codes,
              "_full": lambda n, v: np.broadcast_to(np.asarray(v, dtype=float), (n,)).copy(),
              "_false": lambda n: np.zeros(n, dtype=bool)}
        for v, i in self.index.items():
            ns[f"_col{i}"] = _converter(spec.variables[v])
        source = "\n".join(self.lines)
        exec(compile(source, f"<certexplain-batch:{spec.id}>", "exec"), ns)
        return ns["evaluate"], source


def _may_be_nan(m: Node, iv) -> bool:
    """Whether some operation under m may yield NaN or inf in numpy (where the runtime
    would raise or overflow): a division whose denominator may be 0, a sqrt of a value
    that may be negative, or an overflow."""
    for n in post_order([m]):
        if n.op == "div":
            r = iv(n.args[1])
            if r is None or r[0] <= 0 <= r[1]:
                return True
        elif n.op == "sqrt":
            r = iv(n.args[0])
            if r is None or r[0] < 0:
                return True
        if n.type.numeric and may_overflow(iv(n)):
            return True
    return False


def _converter(var) -> Callable:
    """column (or None) -> (float64 / bool / int8 codes array, ok mask)."""
    kind = var.type.kind
    if kind in ("real", "int"):
        lo, hi = float(var.range[0]), float(var.range[1])

        def num(col, n):
            if col is None:
                return np.zeros(n), np.zeros(n, dtype=bool)
            col = np.asarray(col).reshape(-1)
            if col.dtype.kind in "iuf":
                x = col.astype(float, copy=False)
                ok = (x >= lo) & (x <= hi)
            elif col.dtype == object:                 # mixed: judge each entry
                ok = np.fromiter((is_number(v) for v in col), dtype=bool, count=len(col))
                x = np.array([as_float(v) if k else 0.0 for v, k in zip(col, ok)])
                ok &= (x >= lo) & (x <= hi)
            else:
                return np.zeros(n), np.zeros(n, dtype=bool)
            if kind == "int":
                ok &= np.equal(np.floor(x), x)
            return x, ok
        return num
    if kind == "bool":
        def boolean(col, n):
            col = None if col is None else np.asarray(col).reshape(-1)
            if col is None or col.dtype != bool:
                return np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
            return col, np.ones(n, dtype=bool)
        return boolean
    values = var.type.values
    k = len(values)

    def masks(col, n):
        """(one equality mask per value, ok): string columns compared directly, integer
        columns as codes; anything else (or no column) is not usable."""
        if col is None:
            z = np.zeros(n, dtype=bool)
            return [z] * k, z
        col = np.asarray(col).reshape(-1)
        if col.dtype.kind in "iu":
            eqs = [col == i for i in range(k)]
            return eqs, (col >= 0) & (col < k)
        if col.dtype.kind in "UO":
            eqs = [col == v for v in values]
            ok = eqs[0].copy()
            for e in eqs[1:]:
                ok |= e
            return eqs, ok
        z = np.zeros(n, dtype=bool)
        return [z] * k, z
    return masks


def _codes(eqs) -> np.ndarray:
    """int8 codes (-1: no value) from the equality masks of an enum column."""
    out = np.full(len(eqs[0]), -1, dtype=np.int8)
    for i, e in enumerate(eqs):
        out[e] = i
    return out


def compile_expr(node: Node, spec, lowering: Lowering | None = None) -> Callable:
    """One expression over columns (already converted: floats, bools, int8 enum codes):
    `f(columns) -> array`. For tests and tools; decide_batch uses BatchEvaluator."""
    low = lowering or Lowering(spec, "exact")
    b = _Batch(spec, low)
    names = sorted(variables(node))
    b.index = {v: i for i, v in enumerate(names)}
    b.lines, b.codes, b.masks = [], set(b.index.values()), {}
    out = b.value(low.prepare(node))
    src = ["def f(cols):"] + [f"    x{i} = cols[{v!r}]" for v, i in b.index.items()]
    src += [f"    e{i} = [x{i} == j for j in range({len(spec.variables[v].type.values)})]"
            for v, i in b.index.items() if spec.variables[v].type.kind == "enum"]
    src += ["    with _errstate(all='ignore'):"] + ["    " + line for line in b.lines]
    src.append(f"        return {out}")
    ns = {"_errstate": np.errstate, "_where": np.where, "_minimum": np.minimum,
          "_maximum": np.maximum, "_abs": np.abs, "_sqrt": np.sqrt, "_div": np.true_divide,
          "_isfinite": np.isfinite, "_codes": _codes}
    exec(compile("\n".join(src), "<certexplain-batch:expr>", "exec"), ns)
    return ns["f"]


def convert(spec, columns: dict) -> dict:
    """Columns converted as decide_batch converts them (enums as int8 codes)."""
    n = len(np.asarray(next(iter(columns.values()))).reshape(-1)) if columns else 0
    out = {}
    for v, c in columns.items():
        x, _ = _converter(spec.variables[v])(c, n)
        out[v] = _codes(x) if spec.variables[v].type.kind == "enum" else x
    return out


class BatchEvaluator:
    """The compiled batch evaluator of one envelope."""

    def __init__(self, spec, lowering: Lowering | None = None):
        self.spec = spec
        self.ids = tuple(spec.constraints)
        self._fn, self.source = _Batch(spec, lowering or Lowering(spec, "exact")).compile()

    def __call__(self, columns: dict):
        """(holds, margins, ok masks, n) with dicts keyed by constraint id / variable."""
        lengths = {len(np.asarray(v).reshape(-1)) for v in columns.values()}
        if len(lengths) > 1:
            raise StateError(f"columns have different lengths: {sorted(lengths)}")
        n = lengths.pop() if lengths else 0
        ms, oks = self._fn(columns, n)
        margins = dict(zip(self.ids, ms))
        holds = {c: m >= 0 for c, m in margins.items()}
        return holds, margins, oks, n


__all__ = ["BatchEvaluator", "compile_expr", "convert", "TABLE", "margin", "variables"]
