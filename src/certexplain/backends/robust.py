"""Robust evaluators: the box IR (ir/passes/boxes.py) as generated Python and numpy.

One evaluator per set of *boxed* variables (those whose readings have width): a boxed
variable is read as its box, every other one as a point, exactly as the runtime reads it.
For each constraint the generated code computes a sound lower bound of its margin over
the box (`lo`, outward-rounded: every float64 the controller could compute at a point of
the box is >= lo) and an upper bound of the best case (`hi`). A constraint that reads no
boxed variable is computed by the very code the point evaluator runs (same margins, bit
for bit). Fail-safe as the runtime: a bad reading makes the constraints that read it
violated (both bounds -inf); a box on which the margin may be undefined (a division by a
box holding 0, a square root of a box reaching below 0) has no lower bound (-inf).

The readings enter as the runtime's do (`s.get(name)`): a number (its box is the number
plus or minus the variable's declared uncertainty, rounded outward exactly where float64
rounded inward), or a `(lo, hi)` tuple (an interval reading already checked by
readings.box)."""
from __future__ import annotations

import math
import re
from typing import Callable

import numpy as np

from ..ir import Node, variables
from ..ir.parse import may_be_infinite
from ..ir.nodes import REAL, TRUE, var
from ..ir.passes import Lowering
from ..ir.passes.boxes import STEP, Box, BoxIntervals, Boxes
from ..ir.passes.defined import defined
from ..ir.passes.float_model import ROUNDING
from ..ir.passes.intervals import may_overflow
from ..ir.walk import iter_nodes
from . import batch as _batch
from .runtime import GLOBALS, MemberReaders, _Codegen, _member_deps, _shared, _strict_nodes, _valid_code


def end_names(name: str) -> tuple[str, str]:
    """The IR variable names of the two ends of a variable's box."""
    return f"{name}:lo", f"{name}:hi"


def ends(spec, boxed) -> dict[str, tuple[Node, Node]]:
    """Box ends as IR variables (`human.x:lo`, `human.x:hi`), typed like the variable."""
    out = {}
    for v in boxed:
        t = spec.variables[v].type
        lo, hi = end_names(v)
        out[v] = (var(lo, t), var(hi, t))
    return out


def box_ranges(spec, boxed) -> dict[str, tuple]:
    """Declared ranges of the variables and of the ends of the boxed ones (a box lies
    inside its variable's range)."""
    r = {v.name: v.range for v in spec.variables.values() if v.range is not None}
    for v in boxed:
        for e in end_names(v):
            r[e] = spec.variables[v].range
    return r


def box_pass(spec, lowering: Lowering, boxed, *, outward: bool = True) -> Boxes:
    """The box pass of the runtime (box ends as variables)."""
    return Boxes(ends(spec, boxed), lowering.intervals, outward)


def _literal(n: Node) -> str:
    v = n.value
    if isinstance(v, float) and not math.isfinite(v):
        return "_INF" if v > 0 else "_NINF"
    return repr(v)


def _reader(var_, i: int, local: str, lo: str, hi: str) -> list[str]:
    """Lines reading a boxed variable's reading into its box ends and ok flag."""
    kind = var_.type.kind
    rlo, rhi = var_.range
    u = var_.uncertainty
    ok = f"ok{i}"
    if kind == "int":
        rlo, rhi, u = int(rlo), int(rhi), int(u)
        test = f"({local}.__class__ is int or _int({local})) and {rlo!r} <= {local} <= {rhi!r}"
        body = [f"            {lo} = {local} - {u!r}", f"            if {lo} < {rlo!r}: {lo} = {rlo!r}",
                f"            {hi} = {local} + {u!r}", f"            if {hi} > {rhi!r}: {hi} = {rhi!r}"] \
            if u else [f"            {lo} = {hi} = {local}"]
    else:
        rlo, rhi = float(rlo), float(rhi)
        test = (f"({local}.__class__ is float or {local}.__class__ is int or _num({local})) "
                f"and {rlo!r} <= {local} <= {rhi!r}")
        if u:
            body = [f"            {lo} = {local} - {u!r}", f"            e = {lo} - {local}",
                    f"            if ({local} - ({lo} - e)) + ({-u!r} - e) < 0: {lo} = {lo} - abs({lo}) * {STEP!r}",
                    f"            if {lo} < {rlo!r}: {lo} = {rlo!r}",
                    f"            {hi} = {local} + {u!r}", f"            e = {hi} - {local}",
                    f"            if ({local} - ({hi} - e)) + ({u!r} - e) > 0: {hi} = {hi} + abs({hi}) * {STEP!r}",
                    f"            if {hi} > {rhi!r}: {hi} = {rhi!r}"]
        else:
            body = [f"            {lo} = {hi} = {local}"]
    return [f"    if {local}.__class__ is _T:", f"        {lo}, {hi} = {local}", f"        {ok} = True",
            "    else:", f"        {ok} = {test}", f"        if {ok}:", *body]


def compile_robust(spec, lowering: Lowering, boxed) -> tuple[Callable, tuple[str, ...], str]:
    """Generate `evaluate(state) -> (lows, highs, bad variable names or None)` for one
    set of boxed variables (see module doc)."""
    boxed = [v for v in spec.variables if v in set(boxed)]
    names = list(spec.variables)
    endv = ends(spec, boxed)
    locals_ = {name: f"v{i}" for i, name in enumerate(names)}
    for i, name in enumerate(names):
        if name in endv:
            lo, hi = end_names(name)
            locals_[lo], locals_[hi] = f"a{i}", f"b{i}"
    okname = {name: f"ok{i}" for i, name in enumerate(names)}
    boxes = Boxes(endv, lowering.intervals, outward=True)
    static = BoxIntervals(box_ranges(spec, boxed), lowering.params)
    members = MemberReaders(spec, okname)                # as the runtime reads them
    # as the point runtime's guard: +inf from an `all` / min over no members is a value
    gen = _Codegen(locals_, lambda n: n.type.numeric and may_overflow(static.walk(n))
                   and not may_be_infinite(n), lazy=False,
                   literal=_literal, columns=members.columns, sizes=members.sizes)
    lines = gen.lines
    lines += ["def evaluate(s):", "    g = s.get"]
    for i, name in enumerate(names):
        v = locals_[name]
        lines.append(f"    {v} = g({name!r}, _M)")
        if name in endv:
            lines += _reader(spec.variables[name], i, v, f"a{i}", f"b{i}")
        else:
            lines.append(f"    {okname[name]} = {_valid_code(spec.variables[name], v, f'_S{i}')}")
    lines += members.lines()
    checked = names + members.names
    oks = [okname[n] for n in checked]
    lines.append(f"    bad = None if ({' and '.join(oks)}) else "
                 f"[n for n, k in zip({tuple(checked)!r}, ({', '.join(oks)},)) if not k]")
    results: dict[str, Box] = {}
    for cid, c in spec.constraints.items():
        results[cid] = boxes(lowering.margin(c.holds))
    roots = {cid: Node("and", (b.ok, _mark(b.lo), _mark(b.hi)), None, TRUE.type)
             for cid, b in results.items()}
    shared = _shared(roots)
    strict_of = {cid: _strict_nodes(r) for cid, r in roots.items()}
    users = {h: frozenset(cid for cid, st in strict_of.items() if h in st) for h in shared}
    groups: list[list[Node]] = []
    for node in shared:             # read by the same constraints: one block, common parts once
        if groups and users[groups[-1][-1]] == users[node]:
            groups[-1].append(node)
        else:
            groups.append([node])
    avail: dict[Node, str] = {}
    flags: dict[Node, str] = {}
    for j, group in enumerate(groups):
        deps = [okname[_base(v)] for node in group for v in sorted(variables(node))]
        deps += [d for node in group for d in _member_deps(node, okname)]
        deps += [flags[h] for node in group for h in flags if h in _strict_nodes(node)]
        flag = f"h{j}"
        lines.append(f"    if {' and '.join(dict.fromkeys(deps)) or 'True'}:")
        lines.append("        try:")
        inner = dict(avail)
        computed = [gen.value(node, inner, "            ") for node in group]
        lines += [f"            {flag} = True", "        except _E:", f"            {flag} = False",
                  "    else:", f"        {flag} = False"]
        for node, name in zip(group, computed):
            avail[node] = name
            flags[node] = flag
    lows, highs = [], []
    for k, (cid, b) in enumerate(results.items()):
        strict = strict_of[cid]
        deps = [okname[v] for v in sorted(spec.constraints[cid].variables)]
        deps += _member_deps(roots[cid], okname)
        deps += [flags[h] for h in shared if h in strict]
        lines += [f"    if {' and '.join(dict.fromkeys(deps)) or 'True'}:", "        try:"]
        inner = {h: avail[h] for h in shared if h in strict}
        ind = "            "
        lo = gen.value(b.lo, inner, ind)
        top = "<=" if may_be_infinite(lowering.margin(spec.constraints[cid].holds)) else "<"
        if b.point:
            lines += [f"{ind}l{k} = u{k} = {lo}", "        except _E:", f"            l{k} = u{k} = _NINF",
                      f"        if not -_INF < l{k} {top} _INF:", f"            l{k} = u{k} = _NINF"]
        else:
            hi = gen.value(b.hi, inner, ind)
            if b.ok is TRUE:
                lines.append(f"{ind}l{k} = {lo}")
            else:
                ok = gen.value(b.ok, inner, ind)
                lines.append(f"{ind}l{k} = {lo} if {ok} else _NINF")
            lines += [f"{ind}u{k} = {hi}", "        except _E:", f"            l{k} = _NINF",
                      f"            u{k} = _INF", f"        if not -_INF < l{k} {top} _INF:",
                      f"            l{k} = _NINF", f"        if u{k} != u{k}:", f"            u{k} = _INF"]
            if may_overflow(static.walk(b.hi)):     # overflowed below -MAX: -MAX bounds it
                lines += [f"        elif u{k} == _NINF:", f"            u{k} = -_MAXF"]
        lines += ["    else:", f"        l{k} = u{k} = _NINF"]
        lows.append(f"l{k}")
        highs.append(f"u{k}")
    comma = "," if len(lows) == 1 else ""
    lines.append(f"    return ({', '.join(lows)}{comma}), ({', '.join(highs)}{comma}), bad")
    source = "\n".join(lines)
    ns = dict(GLOBALS, _T=tuple)
    for i, name in enumerate(names):
        if spec.variables[name].type.kind == "enum":
            ns[f"_S{i}"] = frozenset(spec.variables[name].type.values)
    exec(compile(source, f"<certexplain-robust:{spec.id}>", "exec"), ns)
    source += members.install(ns)
    return ns["evaluate"], tuple(results), source


def _mark(n: Node) -> Node:
    """A numeric root as a condition node for the sharing analysis (never evaluated)."""
    return Node("ge", (n, n), None, TRUE.type) if n.type.numeric else n


def _base(name: str) -> str:
    return name.rsplit(":", 1)[0] if name.endswith((":lo", ":hi")) else name


def compile_box_expr(node: Node, spec, lowering: Lowering, boxed) -> Callable[[dict], tuple]:
    """One prepared numeric expression's box: `f(values) -> (lo, hi, ok)` where values
    has the points and the box ends (`name:lo`, `name:hi`) of the boxed variables; raises
    one of the runtime's EVAL_ERRORS where it cannot be computed."""
    b = box_pass(spec, lowering, boxed)(node)
    static = BoxIntervals(box_ranges(spec, boxed), lowering.params)
    names = sorted(set(variables(b.lo)) | set(variables(b.hi)) | set(variables(b.ok)))
    loc = {n: f"v{i}" for i, n in enumerate(names)}
    gen = _Codegen(loc, lambda n: n.type.numeric and may_overflow(static.walk(n)), lazy=False,
                   literal=_literal)
    avail: dict[Node, str] = {}
    out = [gen.value(x, avail, "    ") for x in (b.lo, b.hi, b.ok)]
    src = ["def f(s):"] + [f"    {loc[n]} = s[{n!r}]" for n in names] + gen.lines + \
        [f"    return ({out[0]}, {out[1]}, {out[2]})"]
    ns = dict(GLOBALS)
    exec(compile("\n".join(src), "<certexplain:box-expr>", "exec"), ns)
    return ns["f"]


# numpy ---------------------------------------------------------------------------------------
class _BoxBatch(_batch._Batch):
    """The numpy code generator, knowing the box ends as columns (and their ranges)."""

    def interval(self, node: Node):
        return self.static.walk(node)

    def leaf(self, n: Node) -> str:
        if n.op == "var" and n.value in self.end_index:
            return self.end_index[n.value]
        if n.op == "const" and isinstance(n.value, float) and not math.isfinite(n.value):
            return "_inf" if n.value > 0 else "-_inf"
        return super().leaf(n)


def _sub_down(x: np.ndarray, u) -> np.ndarray:
    """x - u rounded toward -inf, as readings.sub_down (bit for bit): TwoSum's error, and
    where it is negative a step of |s| * 2**-52 (in place: few column-sized temporaries)."""
    s = x - u
    bp = s - x
    w = s - bp
    np.subtract(x, w, out=w)
    bp += u                                     # -(-u - bp), exactly
    w -= bp                                     # TwoSum's error of x - u
    np.abs(s, out=bp)
    bp *= STEP
    bp *= w < 0
    s -= bp
    return s


def _add_up(x: np.ndarray, u) -> np.ndarray:
    s = x + u
    bp = s - x
    w = s - bp
    np.subtract(x, w, out=w)
    np.subtract(u, bp, out=bp)
    w += bp                                     # TwoSum's error of x + u
    np.abs(s, out=bp)
    bp *= STEP
    bp *= w > 0
    s += bp
    return s


def box_column(var_, col, n: int):
    """A column of readings -> (lo, hi, ok) arrays: numbers (plus or minus the declared
    uncertainty), or {"lo": array, "hi": array} / {"value": array, "pm": array or number}."""
    rlo, rhi = float(var_.range[0]), float(var_.range[1])
    is_int = var_.type.kind == "int"
    if isinstance(col, dict):
        keys = frozenset(col)
        try:
            if keys == frozenset(("lo", "hi")):
                lo = np.broadcast_to(np.asarray(col["lo"], dtype=float).reshape(-1), (n,))
                hi = np.broadcast_to(np.asarray(col["hi"], dtype=float).reshape(-1), (n,))
                with np.errstate(invalid="ignore"):
                    ok = np.isfinite(lo) & np.isfinite(hi) & (lo <= hi)
                if is_int:
                    lo, hi = np.ceil(lo), np.floor(hi)
                    ok &= lo <= hi
            elif keys == frozenset(("value", "pm")):
                v = np.broadcast_to(np.asarray(col["value"], dtype=float).reshape(-1), (n,))
                pm = np.broadcast_to(np.asarray(col["pm"], dtype=float).reshape(-1), (n,))
                with np.errstate(invalid="ignore"):
                    ok = (v >= rlo) & (v <= rhi) & np.isfinite(pm) & (pm >= 0)
                if is_int:
                    ok &= np.equal(np.floor(v), v)
                    pm = np.floor(pm)
                    lo, hi = v - pm, v + pm
                else:
                    with np.errstate(invalid="ignore", over="ignore"):
                        lo, hi = _sub_down(v, pm), _add_up(v, pm)
            else:
                z = np.zeros(n)
                return z, z, np.zeros(n, dtype=bool)
        except (TypeError, ValueError):
            z = np.zeros(n)
            return z, z, np.zeros(n, dtype=bool)
        with np.errstate(invalid="ignore"):
            ok = ok & (hi >= rlo) & (lo <= rhi)
        return np.fmax(lo, rlo), np.fmin(hi, rhi), ok
    x, ok = _batch._converter(var_)(col, n)
    u = var_.uncertainty
    if not u:
        return x, x, ok
    if is_int:
        lo, hi = x - u, x + u
    else:
        with np.errstate(invalid="ignore", over="ignore"):
            lo, hi = _sub_down(x, u), _add_up(x, u)
    return np.fmax(lo, rlo, out=lo), np.fmin(hi, rhi, out=hi), ok


_TEMP = re.compile(r"\b(?:t|k|lo|hi|x|e)\d+\b")
_ASSIGN = re.compile(r"^\s*((?:t|k|x)\d+) = ")


def _release(lines: list[str]) -> list[str]:
    """Straight-line numpy code with each temporary freed after its last use (`del`) and
    assignments nothing reads dropped: the allocator then reuses warm memory, instead of
    holding a column-sized array per operation (page faults cost more than the arithmetic)."""
    while True:
        used: dict[str, int] = {}
        for i, line in enumerate(lines):
            m = _ASSIGN.match(line)
            for name in _TEMP.findall(line[m.end():] if m else line):
                used[name] = i
        dead = [i for i, line in enumerate(lines) if (m := _ASSIGN.match(line)) and m.group(1) not in used]
        if not dead:
            break
        lines = [line for i, line in enumerate(lines) if i not in set(dead)]
    last: dict[str, int] = {}
    for i, line in enumerate(lines):
        for name in _TEMP.findall(line):
            last[name] = i
    out = []
    for i, line in enumerate(lines):
        out.append(line)
        body = line.strip()
        if body.startswith(("def ", "with ", "return ")):
            continue
        gone = [name for name in dict.fromkeys(_TEMP.findall(line)) if last[name] == i]
        if gone:
            out.append(f"{line[:len(line) - len(line.lstrip())]}del {', '.join(gone)}")
    return out


def compile_robust_batch(spec, lowering: Lowering, boxed) -> tuple[Callable, str]:
    """`evaluate(columns, n) -> (lows, highs, ok masks)`: the box IR over columns."""
    boxed = [v for v in spec.variables if v in set(boxed)]
    gen = _BoxBatch(spec, lowering)
    needed = [v for v in spec.variables if any(v in c.variables for c in spec.constraints.values())]
    gen.index = {v: i for i, v in enumerate(needed)}
    gen.end_index = {}
    gen.codes, gen.masks = set(), {}
    endv = ends(spec, [v for v in boxed if v in gen.index])
    for v in endv:
        lo, hi = end_names(v)
        gen.end_index[lo], gen.end_index[hi] = f"lo{gen.index[v]}", f"hi{gen.index[v]}"
    gen.lines = ["def evaluate(cols, n):"]
    for v, i in gen.index.items():
        if v in endv:
            gen.lines.append(f"    lo{i}, hi{i}, ok{i} = _box{i}(cols.get({v!r}), n)")
        else:
            kind = "e" if spec.variables[v].type.kind == "enum" else "x"
            gen.lines.append(f"    {kind}{i}, ok{i} = _col{i}(cols.get({v!r}), n)")
    boxes = Boxes(endv, lowering.intervals, outward=True)
    static = gen.static = BoxIntervals(box_ranges(spec, boxed), lowering.params)
    parts = {}                  # cid -> (box IR, its definedness condition)
    for cid, c in spec.constraints.items():
        b = boxes(lowering.margin(c.holds))
        over = frozenset(x for x in iter_nodes(b.lo) if x.op in ROUNDING and x.type.kind == "real"
                         and may_overflow(static.walk(x)))
        parts[cid] = (b, defined(b.lo, over, static.walk))
    # collections: padded member columns, as the exact batch reads them; fields are never boxed
    gen.read_members([r for b, d in parts.values() for r in (b.lo, b.hi, b.ok, d)])
    gen.lines.append("    with _errstate(all='ignore'):")
    start = len(gen.lines)
    lows, highs = [], []
    for k, (cid, c) in enumerate(spec.constraints.items()):
        b, d = parts[cid]
        reads = [f"ok{gen.index[v]}" for v in sorted(c.variables, key=gen.index.__getitem__)]
        reads += gen.member_reads(c)
        ok = gen.conjunction(reads) if reads else ""
        lo = gen.value(b.lo)
        conds = [ok] if ok else []
        if d.op != "const":
            conds.append(gen.value(d))
        elif d.value is False:
            conds.append("_false(n)")
        if b.ok is not TRUE:
            conds.append(gen.value(b.ok))
        conds += list(gen.fin.get(b.lo, ()))       # finiteness a member's body owes
        # +inf is the bound of an `all` / min over no members (it holds), as in the runtime
        conds.append(f"({lo} > -_inf)" if may_be_infinite(b.lo) else f"_isfinite({lo})")
        gen.lines.append(f"    l{k} = _where({' & '.join(conds)}, {lo}, -_inf)")
        if b.point:
            gen.lines.append(f"    u{k} = l{k}")
        else:
            hi = gen.value(b.hi)
            if may_overflow(static.walk(b.hi)):     # overflowed below -MAX: -MAX bounds it
                clamped = gen.temp()
                gen.lines.append(f"    {clamped} = _maximum({hi}, -1.7976931348623157e+308)")
                hi = clamped
            base = f"_where(_isnan({hi}), _inf, {hi})" if _batch._may_be_nan(b.hi, static.walk) else hi
            owed = gen.fin.get(b.hi, ())
            if owed:                                  # +inf bounds what could not be computed
                base = f"_where({' & '.join(owed)}, {base}, _inf)"
            gen.lines.append(f"    u{k} = _where({ok}, {base}, -_inf)" if ok else
                             f"    u{k} = _full(n, {base})")
        lows.append(f"l{k}")
        highs.append(f"u{k}")
    gen.lines[start:] = ["    " + line for line in gen.lines[start:]]
    comma = "," if len(lows) == 1 else ""
    gen.lines.append(f"    return ({', '.join(lows)}{comma}), ({', '.join(highs)}{comma}), "
                     f"{{{', '.join(gen.ok_entries())}}}")
    gen.lines = _release(gen.lines)
    ns = {"_errstate": np.errstate, "_where": np.where, "_minimum": np.minimum,
          "_maximum": np.maximum, "_abs": np.abs, "_sqrt": np.sqrt, "_div": np.true_divide,
          "_isfinite": np.isfinite, "_isnan": np.isnan, "_copysign": np.copysign,
          "_inf": np.inf, "_NINF": -np.inf, "_codes": _batch._codes,
          "_full": lambda n, v: np.broadcast_to(np.asarray(v, dtype=float), (n,)).copy(),
          "_false": lambda n: np.zeros(n, dtype=bool)}
    gen.member_namespace(ns)
    for v, i in gen.index.items():
        var_ = spec.variables[v]
        if v in endv:
            ns[f"_box{i}"] = (lambda var_: lambda col, n: box_column(var_, col, n))(var_)
        else:
            ns[f"_col{i}"] = _batch._converter(var_)
    source = "\n".join(gen.lines)
    exec(compile(source, f"<certexplain-robust-batch:{spec.id}>", "exec"), ns)
    return ns["evaluate"], source


__all__ = ["compile_robust", "compile_robust_batch", "compile_box_expr", "box_pass", "ends",
           "end_names", "box_ranges", "box_column", "REAL"]
