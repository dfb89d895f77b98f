"""`NativeEnvelope.decide_batch`: numpy columns into an array of C readings structs, read
as Envelope.decide_batch reads them (backends/batch.py's converters: the same values and
validity), decided row by row by `<name>_step_batch` (each row a first tick)."""
from __future__ import annotations

import numpy as np

from ..backends.batch import _codes, _converter, _members
from ..decision import BatchDecision
from ..errors import StateError


def _lengths(columns: dict) -> int:
    lengths = {len(np.asarray(v)) if np.ndim(v) == 2 else len(np.asarray(v).reshape(-1))
               for v in columns.values()}
    if len(lengths) > 1:
        raise StateError(f"columns have different lengths: {sorted(lengths)}")
    return lengths.pop() if lengths else 0


def _put(rows, cf: str, kind: str, x, ok) -> None:
    if kind == "enum":
        x = _codes(x)
    rows[f"{cf}_ok"] = ok
    if kind == "int":
        rows[cf] = np.where(ok, x, 0).astype(np.int64)
    else:
        rows[cf] = x


def decide_batch(nat, columns: dict, request: str | None = None, *, points: bool = False) -> BatchDecision:
    env = nat.env
    lay = nat.layout
    if not isinstance(columns, dict):
        raise StateError(f"decide_batch takes a dict of columns, got {type(columns).__name__}")
    if not points and (env.uncertain or any(isinstance(c, dict) for c in columns.values())):
        return env.robust().decide_batch(columns, request)        # boxes: the Python evaluator
    spec = nat.temporal.spec if nat.temporal is not None else env.spec
    known = env._varset
    if spec.collections and spec.layout is None:
        known = known | {f"{c}.{f}" for c, coll in spec.collections.items() for f in coll.fields}
    unknown = [k for k in columns if k not in known]
    if unknown:
        raise StateError(f"column {unknown[0]!r} names no variable of {env.id} "
                         f"(variables: {', '.join(env.spec.variables)})")
    candidate = env.spec.nominal if request is None else env.check_behaviour(request, "request")
    n = _lengths(columns)
    if not lay.collections:
        return _by_columns(nat, env, spec, columns, request, candidate, n)
    if nat._rdtype is None:
        nat._rdtype = np.dtype(nat.Readings)
        nat._ddtype = np.dtype(nat.NDecision)
    rows = np.zeros(n, dtype=nat._rdtype)
    oks = {}
    needed = {v for c in env.spec.constraints.values() for v in c.variables}
    for v, kind, cf in lay.readings:
        x, ok = _converter(spec.variables[v])(columns.get(v), n)
        _put(rows, cf, kind, x, ok)
        if v in needed:
            oks[v] = ok
    used = {c for k in env.spec.constraints.values() for c in getattr(k, "collections", ())}
    for c, cf, mx, fs, _ in lay.collections:
        coll = spec.collections[c]
        p, okc, ys, foks = _members(coll)(columns, n)
        count = p.sum(axis=1)
        order = np.argsort(~p, axis=1, kind="stable")[:, :mx]     # present members first, in order
        w = order.shape[1]
        sub = rows[cf]
        sub["n"] = np.where(okc, count, mx + 1)
        sub["ok"] = okc
        for (f, kind, ff), y, var in zip(fs, ys, coll.fields.values()):
            if kind == "enum":
                y = _codes(y)
            take = np.take_along_axis(np.asarray(y), order, axis=1) if w else np.zeros((n, 0))
            good = _member_good(columns.get(f"{c}.{f}"), var, p.shape[1], n)
            gtake = np.take_along_axis(good, order, axis=1) if w else np.zeros((n, 0), dtype=bool)
            if kind == "int":
                take = np.where(gtake, take, 0).astype(np.int64)
            sub[ff][:, :w] = take
            sub[f"{ff}_ok"][:, :w] = gtake
        if c in used:
            oks[c] = okc
            for (f, _, _), fo in zip(fs, foks):
                oks[f"{c}.{f}"] = fo
    if lay.timed:
        rows["t"] = 0.0
        rows["t_ok"] = 1
    out = np.zeros(n, dtype=nat._ddtype)
    req = nat._request(request)
    e = nat._c_batch(n, rows.ctypes.data, req, out.ctypes.data)
    if e:
        raise StateError(f"the native batch refused its arguments (error {e})")
    ids = env.constraint_ids
    lo = out["margin_lo"]
    margins = {cid: np.ascontiguousarray(lo[:, k]) for k, cid in enumerate(ids)}
    holds = {c: m >= 0 for c, m in margins.items()}
    requires = {b: beh.requires for b, beh in env.spec.behaviours.items()}
    res = BatchDecision(None, candidate, holds, margins, requires, n,
                        {v: ~ok for v, ok in oks.items() if not ok.all()})
    res.behaviour = _names(env, lay, candidate)[out["behaviour"]]
    return res


def _column(nat, var, kind: str, col, n: int):
    """(values, present flags) of one reading's column, as the C reads them; the C tests
    the range (the batch converter's test), so a plain numeric column goes as it is."""
    ones = np.ones(n, dtype=np.uint8)
    c = None if col is None else np.asarray(col).reshape(-1)
    if kind == "real" and c is not None and c.dtype.kind in "iuf":
        return np.ascontiguousarray(c, dtype=np.float64), ones
    if kind == "bool" and c is not None and c.dtype == bool:
        return np.ascontiguousarray(c).view(np.uint8), ones
    if kind == "enum" and c is not None and c.dtype.kind == "U":
        c = np.ascontiguousarray(c)
        width = c.dtype.itemsize // 4
        values = np.zeros((len(var.type.values), width), dtype=np.uint32)
        for j, x in enumerate(var.type.values):
            if len(x) <= width:                  # a longer value matches no string of the column
                values[j, :len(x)] = [ord(ch) for ch in x]
            else:
                values[j, 0] = 0xFFFFFFFF
        codes = np.empty(n, dtype=np.int32)
        if n:
            nat._c_codes(n, c.ctypes.data, width, values.ctypes.data, len(values), width, codes.ctypes.data)
        return codes, ones
    x, ok = _converter(var)(c, n)
    if kind == "enum":
        return np.where(ok, _codes(x), -1).astype(np.int32), ok.view(np.uint8)
    if kind == "int":
        return np.where(ok, x, 0).astype(np.int64), ok.view(np.uint8)
    if kind == "bool":
        return np.ascontiguousarray(x).view(np.uint8), ok.view(np.uint8)
    return np.ascontiguousarray(x, dtype=np.float64), ok.view(np.uint8)


def _by_columns(nat, env, spec, columns: dict, request, candidate: str, n: int) -> BatchDecision:
    """A batch of an envelope without collections: columns straight into the C."""
    import ctypes
    lay = nat.layout
    keep, ptrs = [], []
    for v, kind, _ in lay.readings:
        x, p = _column(nat, spec.variables[v], kind, columns.get(v), n)
        keep += [x, p]
        ptrs += [x.ctypes.data, p.ctypes.data]
    arr = (ctypes.c_void_p * max(1, len(ptrs)))(*ptrs)
    nc, nr = len(lay.constraints), len(lay.checked)
    beh = np.empty(n, dtype=np.int32)
    mar = np.empty((max(1, nc), n), dtype=np.float64)
    bad = np.zeros((max(1, nr), n), dtype=np.uint8)
    e = nat._c_columns(n, ctypes.addressof(arr), nat._request(request), beh.ctypes.data,
                       mar.ctypes.data, bad.ctypes.data)
    if e:
        raise StateError(f"the native batch refused its arguments (error {e})")
    ids = env.constraint_ids
    margins = {cid: mar[k] for k, cid in enumerate(ids)}
    holds = {c: m >= 0 for c, m in margins.items()}
    needed = {v for c in env.spec.constraints.values() for v in c.variables}
    oks = {}
    for k, v in enumerate(lay.checked):
        if v in needed:
            row = bad[k].view(bool)
            if row.any():
                oks[v] = row
    requires = {b: beh_.requires for b, beh_ in env.spec.behaviours.items()}
    res = BatchDecision(None, candidate, holds, margins, requires, n, oks)
    res.behaviour = np.take(_names(env, lay, candidate), beh)
    return res


def _names(env, lay, candidate: str) -> np.ndarray:
    """behaviour index -> its name, as the Python batch's array of the chain's names has it."""
    chain = env.spec.chain(candidate)
    names = np.array(chain + [env.spec.terminal])
    where = {b: i for i, b in reversed(list(enumerate(chain + [env.spec.terminal])))}
    return names[np.array([where.get(b, len(chain)) for b in lay.behaviours], dtype=np.intp)]


def _member_good(col, var, width: int, n: int) -> np.ndarray:
    """(n, width) validity of a padded member column, as the batch's reader judges it."""
    if col is None:
        return np.zeros((n, width), dtype=bool)
    x = np.asarray(col)
    if x.shape[1] < width:
        x = np.concatenate([x, np.zeros((n, width - x.shape[1]), dtype=x.dtype)], axis=1)
    _, good = _converter(var)(x.reshape(-1), n * width)
    good = good.reshape(n, width)[:, :width]
    if np.asarray(col).shape[1] < width:
        good[:, np.asarray(col).shape[1]:] = False
    return good


__all__ = ["decide_batch"]
