"""Numpy batch evaluator: the same IR, over columns of states at once."""
from __future__ import annotations

import numpy as np

from ..ir import Walker, fold, defined, margin
from ..ir.nodes import TRUE
from ..state import as_float, is_number

TINY = -5e-324


class NumpyEval(Walker):
    """IR -> numpy arrays (or scalars); enums are integer codes, bools are bool arrays."""
    name = "numpy"

    def __init__(self, columns: dict[str, np.ndarray], params: dict[str, object]):
        super().__init__()
        self.columns, self.params = columns, params

    def walk_const(self, n):
        if n.type.kind == "enum":
            return n.type.values.index(n.value)
        return n.value

    def walk_var(self, n):
        return self.columns[n.value]

    def walk_param(self, n):
        return self.params[n.value]

    walk_add = lambda self, n, a, b: np.add(a, b)
    walk_sub = lambda self, n, a, b: np.subtract(a, b)
    walk_mul = lambda self, n, a, b: np.multiply(a, b)
    walk_div = lambda self, n, a, b: np.true_divide(a, b)
    walk_neg = lambda self, n, a: np.negative(a)
    walk_abs = lambda self, n, a: np.abs(a)
    walk_sqrt = lambda self, n, a: np.sqrt(a)
    walk_lt = lambda self, n, a, b: np.less(a, b)
    walk_le = lambda self, n, a, b: np.less_equal(a, b)
    walk_gt = lambda self, n, a, b: np.greater(a, b)
    walk_ge = lambda self, n, a, b: np.greater_equal(a, b)
    walk_eq = lambda self, n, a, b: np.equal(a, b)
    walk_ne = lambda self, n, a, b: np.not_equal(a, b)
    walk_not = lambda self, n, a: np.logical_not(a)
    walk_implies = lambda self, n, a, b: np.logical_or(np.logical_not(a), b)
    walk_ite = lambda self, n, c, a, b: np.where(c, a, b)
    walk_strict = lambda self, n, a: np.where(np.not_equal(a, 0), a, TINY)

    def walk_pow(self, n, a):
        k = n.value
        if k == 2:
            return np.multiply(a, a)
        return np.power(np.asarray(a, dtype=float), k)

    walk_min = fold(np.minimum)
    walk_max = fold(np.maximum)
    walk_and = fold(np.logical_and)
    walk_or = fold(np.logical_or)


def prepare_columns(spec, columns: dict, n: int | None = None, needed=None):
    """Validate columns: returns (arrays, ok masks, n). Missing/bad entries get ok=False.

    Only the variables in `needed` (default: all) are converted and validated."""
    if n is None:
        lengths = {len(np.asarray(v).reshape(-1)) for v in columns.values()}
        if len(lengths) > 1:
            raise ValueError(f"columns have different lengths: {sorted(lengths)}")
        n = lengths.pop() if lengths else 0
    arrays, oks = {}, {}
    for name, var in spec.variables.items():
        if needed is not None and name not in needed:
            continue
        kind = var.type.kind
        col = columns.get(name)
        if col is None:
            arrays[name] = np.zeros(n, dtype=np.int8 if kind == "enum" else
                                    bool if kind == "bool" else float)
            oks[name] = np.zeros(n, dtype=bool)
            continue
        col = np.asarray(col).reshape(-1)
        if kind in ("real", "int"):
            if col.dtype.kind in "iuf":
                x = col.astype(float, copy=False)
                ok = (x >= var.range[0]) & (x <= var.range[1])
            elif col.dtype == object:                    # mixed column: judge each entry
                ok = np.array([is_number(v) for v in col], dtype=bool)
                x = np.array([as_float(v) if k else 0.0 for v, k in zip(col, ok)])
                ok &= (x >= var.range[0]) & (x <= var.range[1])
            else:
                x, ok = np.zeros(n), np.zeros(n, dtype=bool)
            if kind == "int":
                ok &= np.equal(np.floor(x), x)
        elif kind == "bool":
            if col.dtype == bool:
                x, ok = col, np.ones(n, dtype=bool)
            else:
                x, ok = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
        else:
            x = np.full(n, -1, dtype=np.int8)
            if col.dtype.kind in "iu":                   # already integer codes
                ok = (col >= 0) & (col < len(var.type.values))
                x = np.where(ok, col, -1).astype(np.int8)
            else:
                for i, v in enumerate(var.type.values):
                    x[col == v] = i
                ok = x >= 0
        arrays[name], oks[name] = x, ok
    return arrays, oks, n


def evaluate_batch(spec, columns: dict):
    """Per-constraint (holds, margin) arrays and ok masks of the variables constraints read
    (a column no constraint reads cannot change a decision, so it is not converted)."""
    needed = set().union(*(c.variables for c in spec.constraints.values()))
    arrays, oks, n = prepare_columns(spec, columns, needed=needed)
    params = {p.name: p.value for p in spec.parameters.values()}
    ev = NumpyEval(arrays, params)
    holds, margins = {}, {}
    with np.errstate(all="ignore"):
        for cid, c in spec.constraints.items():
            m_node = margin(c.holds)
            m = np.broadcast_to(np.asarray(ev.walk(m_node), dtype=float), (n,))
            ok = np.ones(n, dtype=bool)
            for v in c.variables:
                ok &= oks[v]
            d_node = defined(m_node)
            if d_node is not TRUE:
                ok &= np.broadcast_to(np.asarray(ev.walk(d_node), dtype=bool), (n,))
            m = np.where(ok & np.isfinite(m), m, -np.inf)     # overflow/NaN: violated
            margins[cid], holds[cid] = m, m >= 0
    return holds, margins, oks, n
