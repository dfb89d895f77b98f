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

Collections: padded member columns with a presence mask. `cols["workers.x"]` is a 2-d
array, one row per state and one column per member slot (n, W); `cols["workers"]` says
which slots hold a member: the member counts (n,) (the first count slots are present), or
a bool mask (n, W). A row with more members than max, or a present member's bad field,
fails safe as in the runtime; what padded slots hold is never read. Each (member name,
collection) pair of the spec's quantifiers has its own axis: a value over the members of
w in C has the slots along w's axis (1 elsewhere), row values are lifted to that rank, and
a quantifier reduces its axis with the presence mask (all: every present member, min:
+inf where none; sums member by member, in order, as the runtime adds).
"""
from __future__ import annotations

import math
import re
from typing import Callable

import numpy as np

from ..errors import StateError
from ..ir import QUANTIFIERS, TRUE, Node, conj, fields, free_binders, implies, margin, variables
from ..ir.parse import may_be_infinite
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
    "guard": "{1}",
    # box ends (ir/passes/boxes.py), bit for bit as the runtime's
    "down": "{0} * (1.0 - _copysign(2.220446049250313e-16, {0})) - 5e-324",
    "up": "{0} * (1.0 + _copysign(2.220446049250313e-16, {0})) + 5e-324",
    "down_sum": "{0} * (1.0 - _copysign(2.220446049250313e-16, {0}))",
    "up_sum": "{0} * (1.0 + _copysign(2.220446049250313e-16, {0}))",
}
_NARY = {"min": "_minimum", "max": "_maximum", "and": "&", "or": "|"}


class _Batch:
    def __init__(self, spec, lowering: Lowering):
        self.spec, self.lowering = spec, lowering
        self.lines: list[str] = []
        self.names: dict[Node, str] = {}
        self.count = 0
        self.axes: dict[tuple[str, str], int] = {}    # (member name, collection) -> axis
        self.member: set[Node] = set()                # nodes whose value has member axes
        self.lifted: dict[str, str] = {}
        self.fin: dict[Node, tuple[str, ...]] = {}    # finiteness masks a node still owes
        self.free: dict = {}
        self.enum_masks: dict[Node, str] = {}
        self.fuse_parent: dict[Node, Node] = {}       # inner quantifier -> the outer one
        self.deferred: set[Node] = set()

    def interval(self, node: Node):
        """An enclosure of a node's value (whether it may overflow, be NaN or infinite)."""
        return self.lowering.intervals.walk(node)

    def temp(self) -> str:
        self.count += 1
        return f"t{self.count}"

    def lift(self, x: Node) -> str:
        """A row value as an array of the member rank (n, 1, ..., 1); an enum field as codes."""
        name = self.names[x]
        if x in self.enum_masks:
            key = ("codes", name)
            if key not in self.lifted:
                t = self.temp()
                self.lines.append(f"    {t} = _codes({name})")
                self.lifted[key] = t
            return self.lifted[key]
        if x in self.member or x.op == "const":
            return name
        if name not in self.lifted:
            t = self.temp()
            self.lines.append(f"    {t} = {name}[_L]")
            self.lifted[name] = t
        return self.lifted[name]

    def field(self, n: Node) -> str:
        """A member field along its member name's axis (an enum: its codes; its equality
        masks are `self.enum_masks[n]`)."""
        binder, cname, f = n.value
        j, k = self.axes[(binder, cname)], self.colls[cname]
        t = self.temp()
        if n.type.kind == "enum":
            self.lines.append(f"    {t} = [_axis(e, {j}) for e in y{k}_{f}]")
            self.enum_masks[n] = t
            return t
        self.lines.append(f"    {t} = _axis(y{k}_{f}, {j})")
        return t

    def presence(self, pair) -> str:
        key = ("P",) + pair
        if key not in self.lifted:
            t = self.temp()
            self.lines.append(f"    {t} = _axis(p{self.colls[pair[1]]}, {self.axes[pair]})")
            self.lifted[key] = t
        return self.lifted[key]

    def defer(self, q: Node) -> bool:
        """Whether q, the only argument of a quantifier of the same kind (min of min, all of
        all), is left to that one: both reduce in one pass over their axes together (min
        over the present pairs is the min over members of the min over the inner members,
        +inf where none). Only where neither level owes a finiteness mask."""
        outer = self.fuse_parent.get(q)
        if outer is None or self.fin.get(q.args[0]):
            return False
        iv = self.interval
        if q.op in ("qmin", "qmax") and any(may_overflow(iv(x)) or _may_be_nan(x, iv)
                                            for x in (q.args[0], q)):
            return False
        return True

    def quantify(self, q: Node) -> str:
        """Reduce the body along the member name's axis, with the presence mask (and the
        axes of the same-kind quantifiers fused into it)."""
        body, pairs = q.args[0], [q.value]
        while body in self.deferred:
            pairs.append(body.value)
            body = body.args[0]
        if len(pairs) == 1:
            j = self.axes[q.value]
            P = self.presence(q.value)
        else:
            j = "(" + ", ".join(str(self.axes[p]) for p in pairs) + ")"
            P = self.temp()
            self.lines.append(f"    {P} = {' & '.join(self.presence(p) for p in pairs)}")
        b = self.lift(body)
        t = self.temp()
        op = q.op
        if op == "all":
            expr = f"_all({b} | ~{P}, axis={j}, keepdims=True)"
        elif op == "any":
            expr = f"_any({b} & {P}, axis={j}, keepdims=True)"
        elif op == "count":
            expr = f"_sum({b} & {P}, axis={j}, keepdims=True)"
        elif op == "sum":
            expr = f"_seqsum({b}, {P}, {j})"
        else:
            big = "_INF" if op == "qmin" else "-_INF"
            expr = f"_{'min' if op == 'qmin' else 'max'}(_where({P}, {b}, {big}), axis={j}, " \
                   f"keepdims=True, initial={big})"
        owed = list(self.fin.get(body, ()))
        iv = self.interval
        if op in ("qmin", "qmax") and (may_overflow(iv(body)) or _may_be_nan(body, iv)):
            # the runtime checks each member it absorbs, but not a min / max over no
            # members (+-inf by definition, e.g. an inner `all` over no forklifts)
            owed.append(f"({b} == {b})" if may_be_infinite(body) else f"_isfinite({b})")
        if owed:
            f = self.temp()
            self.lines.append(f"    {f} = _all(({' & '.join(owed)}) | ~{P}, axis={j}, keepdims=True)")
            self.fin[q] = (f,)
        if free_binders(q, self.free):
            self.lines.append(f"    {t} = {expr}")
            self.member.add(q)
        else:
            self.lines.append(f"    {t} = {expr}.reshape(n)")
            if q in self.fin:
                self.lines.append(f"    {self.fin[q][0]} = {self.fin[q][0]}.reshape(n)")
        return t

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
        if a.op == "field" and a.type.kind == "enum" and b.op == "const":
            if a not in self.names:
                self.names[a] = self.field(a)
                self.member.add(a)
            self.member.add(n)
            mask = f"{self.enum_masks[a]}[{a.type.values.index(b.value)}]"
            return mask if n.op == "eq" else f"~{mask}"
        if a.op == "var" and a.type.kind == "enum" and b.op == "const":
            mask = f"e{self.index[a.value]}[{a.type.values.index(b.value)}]"
            return mask if n.op == "eq" else f"~{mask}"
        return None

    def value(self, root: Node) -> str:
        for n in post_order([root]):
            if n in self.names:
                continue
            if n.op == "field":
                self.names[n] = self.field(n)
                self.member.add(n)
                continue
            if n.op in QUANTIFIERS:
                if self.defer(n):
                    self.deferred.add(n)
                    continue
                self.names[n] = self.quantify(n)
                continue
            test = self.enum_test(n)
            if test is not None:
                self.names[n] = test
                continue
            if not n.args:
                self.names[n] = self.leaf(n)
                continue
            owed = tuple(dict.fromkeys(f for x in n.args for f in self.fin.get(x, ())))
            if owed:
                self.fin[n] = owed
            if any(x in self.member for x in n.args):
                self.member.add(n)
                a = [self.lift(x) for x in n.args]
            else:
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

    def read_members(self, roots) -> None:
        """The collections the constraints read, as padded member columns: one axis per
        (member name, collection) of the quantifiers under `roots`, the lines that read each
        collection's presence, list ok, fields and field oks, and `_L` (a row value lifted
        to the member rank). The exact and the robust batch alike."""
        spec = self.spec
        colls = spec.collections if spec.layout is None else {}
        used = [c for c in colls if any(c in k.collections for k in spec.constraints.values())]
        self.colls = {c: k for k, c in enumerate(used)}
        self.collections = colls
        for x in post_order(roots):
            if x.op in QUANTIFIERS and x.value not in self.axes:
                self.axes[x.value] = len(self.axes) + 1
        for c, k in self.colls.items():
            fs = ", ".join(f"y{k}_{f}" for f in colls[c].fields)
            oks = ", ".join(f"oky{k}_{f}" for f in colls[c].fields)
            self.lines.append(f"    p{k}, okc{k}, ({fs}{',' if fs else ''}), ({oks}{',' if oks else ''}) = "
                              f"_mem{k}(cols, n)")
        self.lines.append(f"    _L = (slice(None),) + (None,) * {len(self.axes)}")

    def member_reads(self, c) -> list[str]:
        """The ok masks of the member lists and fields constraint c reads."""
        return [f"okc{self.colls[x]}" for x in sorted(c.collections) if x in self.colls] + \
            [f"oky{self.colls[x]}_{f}" for x, f in sorted(c.members) if x in self.colls]

    def ok_entries(self) -> list[str]:
        """The returned ok masks: each reading, each collection and each member field."""
        oks = [f"{v!r}: ok{i}" for v, i in self.index.items()]
        for c, k in self.colls.items():
            oks.append(f"{c!r}: okc{k}")
            oks += [f"{f'{c}.{f}'!r}: oky{k}_{f}" for f in self.collections[c].fields]
        return oks

    def member_namespace(self, ns: dict) -> dict:
        """What the member code calls: reductions, the axis lifter, each collection's reader."""
        ns.update({"_INF": np.inf, "_all": np.all, "_any": np.any, "_sum": np.sum, "_min": np.min,
                   "_max": np.max, "_seqsum": _seqsum, "_axis": _axis_of(len(self.axes))})
        for c, k in self.colls.items():
            ns[f"_mem{k}"] = _members(self.collections[c])
        return ns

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
        margins = {cid: _hoist(low.margin(c.holds), low.intervals.walk)
                   for cid, c in spec.constraints.items()}
        roots = [r for m in margins.values() for r in (m, low.defined(m))]
        self.read_members(roots)
        self.fuse_parent = _fusable(roots)
        self.lines.append("    with _errstate(all='ignore'):")
        body_start = len(self.lines)
        iv = low.intervals.walk
        outs = []
        for k, (cid, c) in enumerate(spec.constraints.items()):
            m = margins[cid]
            mname = self.value(m)
            reads = [f"ok{self.index[v]}" for v in sorted(c.variables, key=self.index.__getitem__)]
            reads += self.member_reads(c)
            d = _drop_nonneg(low.defined(m), iv)
            if d.op != "const":
                reads.append(self.value(d))
            elif d.value is False:
                reads.append("_false(n)")
            reads += list(self.fin.get(m, ()))
            ok = self.conjunction(reads)
            finite = may_overflow(iv(m)) or _may_be_nan(m, iv)
            if finite:
                test = f"_isfinite({mname})" if not may_be_infinite(m) else f"({mname} > -_INF)"
                ok = f"{ok} & {test}" if ok else test
            if ok:
                self.lines.append(f"    m{k} = _where({ok}, {mname}, _NINF)")
            else:
                self.lines.append(f"    m{k} = _full(n, {mname})")
            outs.append(f"m{k}")
        self.lines[body_start:] = ["    " + line for line in _free(self.lines[body_start:])]
        self.lines.append(f"    return ({', '.join(outs)}{',' if len(outs) == 1 else ''}), "
                          f"{{{', '.join(self.ok_entries())}}}")
        ns = self.member_namespace({
            "_errstate": np.errstate, "_where": np.where, "_minimum": np.minimum,
            "_maximum": np.maximum, "_abs": np.abs, "_sqrt": np.sqrt, "_div": np.true_divide,
            "_isfinite": np.isfinite, "_NINF": -np.inf, "_codes": _codes,
            "_full": lambda n, v: np.broadcast_to(np.asarray(v, dtype=float), (n,)).copy(),
            "_false": lambda n: np.zeros(n, dtype=bool)})
        for v, i in self.index.items():
            ns[f"_col{i}"] = _converter(spec.variables[v])
        source = "\n".join(self.lines)
        exec(compile(source, f"<certexplain-batch:{spec.id}>", "exec"), ns)
        return ns["evaluate"], source


_TEMP = re.compile(r"\bt\d+\b")
_QUOTED = re.compile(r"'[^']*'")


def _free(lines: list[str]) -> list[str]:
    """`del` each temporary after the line that last reads it: a (n, W, F) intermediate
    held to the end costs fresh memory (page faults) for every later one."""
    last: dict[str, int] = {}
    for i, line in enumerate(lines):
        for name in _TEMP.findall(_QUOTED.sub("", line)):
            last[name] = i
    dead: dict[int, list[str]] = {}
    for name, i in last.items():
        dead.setdefault(i, []).append(name)
    out = []
    for i, line in enumerate(lines):
        out.append(line)
        if i in dead:
            out.append(f"    del {', '.join(sorted(dead[i], key=lambda t: int(t[1:])))}")
    return out


def _fusable(roots: list[Node]) -> dict[Node, Node]:
    """inner -> outer for each quantifier whose only parent (over all roots) is a quantifier
    of the same kind (all, any, min, max) over another member name."""
    parents: dict[Node, set[Node]] = {}
    for n in post_order(roots):
        for a in n.args:
            parents.setdefault(a, set()).add(n)
    out = {}
    for n, ps in parents.items():
        if n.op in ("all", "any", "qmin", "qmax") and len(ps) == 1 and n not in roots:
            (p,) = ps
            if p.op == n.op and p.value != n.value:
                out[n] = p
    return out


def _hoist(root: Node, iv) -> Node:
    """min / max over members of `a - c` (or `a + c`, c a finite constant, no overflow) as
    min / max of `a`, shifted once: equal in float64, as rounding is monotone, and a margin
    `all(E >= c)` then reduces E itself, shared by every constraint over the same E."""
    memo: dict[Node, Node] = {}
    for n in post_order([root]):
        args = tuple(memo[a] for a in n.args)
        m = n if args == n.args else Node(n.op, args, n.value, n.type)
        if m.op in ("qmin", "qmax"):
            b = m.args[0]
            if b.op in ("sub", "add") and b.type.kind == "real" and b.args[1].op == "const" \
                    and b.args[0].type.kind == "real" and isinstance(b.args[1].value, float) \
                    and math.isfinite(b.args[1].value) and not may_overflow(iv(b)) \
                    and not _may_be_nan(b, iv):
                m = Node(b.op, (Node(m.op, (b.args[0],), m.value, m.type), b.args[1]), None, b.type)
        memo[n] = m
    return memo[root]


def _nonneg(n: Node, iv) -> bool:
    """Whether n is >= 0 (or NaN) wherever it is computed: a square, a sum or product of
    such, ... (the enclosures round a sum of zeros outward, so `x*x + y*y` reads as
    possibly negative there)."""
    memo: dict[Node, bool] = {}
    for m in post_order([n]):
        r = iv(m) if m.type.numeric else None
        if r is not None and r[0] >= 0:
            memo[m] = True
        elif m.op in ("sqrt", "abs") or (m.op == "mul" and m.args[0] is m.args[1]):
            memo[m] = True
        elif m.op in ("add", "mul", "div", "min"):
            memo[m] = all(memo[a] for a in m.args)
        elif m.op == "max":
            memo[m] = any(memo[a] for a in m.args)
        else:
            memo[m] = False
    return memo[n]


def _drop_nonneg(d: Node, iv) -> Node:
    """A definedness condition without its `x >= 0` parts (a sqrt's) where x is never
    negative; every other part (a division's, a finiteness guard) stays."""
    memo: dict[Node, Node] = {}
    for n in post_order([d]):
        if n.op == "ge" and n.args[1].op == "const" and n.args[1].value == 0 \
                and _nonneg(n.args[0], iv):
            memo[n] = TRUE
        elif n.op == "and":
            memo[n] = conj([memo[a] for a in n.args])
        elif n.op == "all":
            b = memo[n.args[0]]
            memo[n] = TRUE if b is TRUE else (n if b is n.args[0] else Node("all", (b,), n.value, n.type))
        elif n.op == "implies":
            a, b = n.args
            memo[n] = implies(a, memo[b]) if memo[b] is not b else n
        else:
            memo[n] = n
    return memo[d]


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
            if (r is None or r[0] < 0) and not _nonneg(n.args[0], iv):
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


def _axis_of(rank: int):
    """(n, W) member columns -> an array of rank 1 + rank with the slots along `axis`."""
    def axis(x: np.ndarray, j: int) -> np.ndarray:
        shape = [x.shape[0]] + [1] * rank
        shape[j] = x.shape[1]
        return x.reshape(shape)
    return axis


def _seqsum(body: np.ndarray, present: np.ndarray, j: int) -> np.ndarray:
    """The sum over axis j of the present members' values, member by member in order (as
    the runtime adds them; numpy's pairwise sum rounds differently)."""
    shape = np.broadcast_shapes(body.shape, present.shape)
    b, p = np.broadcast_to(body, shape), np.broadcast_to(present, shape)
    acc = None
    for i in range(shape[j]):
        x = np.where(np.take(p, [i], axis=j), np.take(b, [i], axis=j), 0)
        acc = x if acc is None else acc + x
    if acc is None:
        out = list(shape)
        out[j] = 1
        return np.zeros(out, dtype=body.dtype if body.dtype != bool else int)
    return acc


def _members(coll) -> Callable:
    """cols -> (presence (n, W), list ok (n,), field arrays, field oks) for one collection:
    `cols[C]` counts (n,) or a presence mask (n, W); `cols[C.f]` (n, W) padded columns."""
    convs = {f: _converter(v) for f, v in coll.fields.items()}
    kinds = {f: v.type.kind for f, v in coll.fields.items()}

    def read(cols, n):
        raw = {f: cols.get(f"{coll.name}.{f}") for f in coll.fields}
        arrays = {f: None if x is None else np.asarray(x) for f, x in raw.items()}
        for f, x in arrays.items():
            if x is not None and (x.ndim != 2 or x.shape[0] != n):
                raise StateError(f"column {coll.name}.{f} must be 2-d: one row per state, one "
                                 f"column per member slot (n={n} rows), got shape {x.shape}")
        width = max([x.shape[1] for x in arrays.values() if x is not None] + [0])
        pres = cols.get(coll.name)
        if pres is None:
            if coll.absent == "empty":
                p, ok = np.zeros((n, width), dtype=bool), np.ones(n, dtype=bool)
            else:
                p, ok = np.zeros((n, width), dtype=bool), np.zeros(n, dtype=bool)
        else:
            pres = np.asarray(pres)
            if pres.ndim == 1:
                if pres.shape[0] != n or pres.dtype.kind not in "iu":
                    raise StateError(f"column {coll.name} (members present) must be n={n} integer "
                                     "counts or an (n, W) bool mask")
                width = max(width, min(int(pres.max(initial=0)), coll.max))
                p = np.arange(width)[None, :] < pres[:, None]
                ok = (pres >= 0) & (pres <= coll.max)
            elif pres.ndim == 2 and pres.dtype == bool and pres.shape[0] == n:
                width = max(width, pres.shape[1])
                p = np.zeros((n, width), dtype=bool)
                p[:, :pres.shape[1]] = pres
                ok = p.sum(axis=1) <= coll.max
            else:
                raise StateError(f"column {coll.name} (members present) must be n={n} integer "
                                 "counts or an (n, W) bool mask")
        ys, oks = [], []
        for f, x in arrays.items():
            if x is None:
                x = np.zeros((n, width))
                good = np.zeros((n, width), dtype=bool)
                y = [np.zeros((n, width), dtype=bool)] * len(coll.fields[f].type.values) \
                    if kinds[f] == "enum" else np.zeros((n, width), dtype=bool if kinds[f] == "bool" else float)
            else:
                if x.shape[1] < width:
                    pad = np.zeros((n, width - x.shape[1]), dtype=x.dtype)
                    x = np.concatenate([x, pad], axis=1)
                flat, good = convs[f](x.reshape(-1), n * width)
                good = good.reshape(n, width)
                if kinds[f] == "enum":
                    y = [e.reshape(n, width) for e in flat]
                else:
                    y = flat.reshape(n, width)
                if x.shape[1] > width:
                    y = [e[:, :width] for e in y] if kinds[f] == "enum" else y[:, :width]
                    good = good[:, :width]
            if raw[f] is not None and arrays[f].shape[1] < width:
                good[:, arrays[f].shape[1]:] = False
            ys.append(y)
            oks.append(np.all(good | ~p, axis=1))
        return p, ok, tuple(ys), tuple(oks)
    return read


def _codes(eqs) -> np.ndarray:
    """int8 codes (-1: no value) from the equality masks of an enum column."""
    if np.ndim(eqs[0]) != 1:
        out = np.full(np.shape(eqs[0]), -1, dtype=np.int8)
        for i, e in enumerate(eqs):
            out[e] = i
        return out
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
        lengths = {len(np.asarray(v)) if np.ndim(v) == 2 else len(np.asarray(v).reshape(-1))
                   for v in columns.values()}
        if len(lengths) > 1:
            raise StateError(f"columns have different lengths: {sorted(lengths)}")
        n = lengths.pop() if lengths else 0
        ms, oks = self._fn(columns, n)
        margins = dict(zip(self.ids, ms))
        holds = {c: m >= 0 for c, m in margins.items()}
        return holds, margins, oks, n


__all__ = ["BatchEvaluator", "compile_expr", "convert", "TABLE", "margin", "variables"]
