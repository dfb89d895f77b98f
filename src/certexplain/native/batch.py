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
    chain = env.spec.chain(candidate)
    names = np.array(chain + [env.spec.terminal])
    where = {b: i for i, b in reversed(list(enumerate(chain + [env.spec.terminal])))}
    lookup = np.array([where.get(b, len(chain)) for b in lay.behaviours], dtype=np.intp)
    res.behaviour = names[lookup[out["behaviour"]]]
    return res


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
