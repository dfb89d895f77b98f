"""Runtime evaluator: IR -> generated straight-line Python (the per-tick hot path).

Generated from the checked IR only (variable names become locals `v0, v1, ...`, numbers
are printed with repr, which round-trips float64); spec text never reaches it. Every
operation is one line assigning a temporary, so depth costs no parentheses and a
subexpression shared by several constraints is computed once. The branches of a numeric
`ite` (and, in claims, the later operands of and/or) are evaluated only when taken.

Fail-safe: a constraint whose margin raises (division by zero, sqrt of a negative) or
whose evaluation meets a non-finite value is violated (-inf). A non-finite value can only
hide where it is absorbed (a comparison, min/max, a division's denominator); the code
checks exactly there, and only where the operand's enclosure over the declared ranges
leaves the float64 range (usually nowhere), and then checks the margin itself.

Collections: a state lists each collection's present members (`"workers": [{...}, ...]`);
one generated reader per collection validates them (at most `max`, distinct ids, every
field a valid reading) into one column list per field, and a quantifier is a loop over the
present members (`for x, y in zip(cx, cy): ...`), its body's code inside. A bad member list
makes every constraint reading the collection violated; a bad field, every constraint
reading that field. An empty `all` is +inf (it holds), an empty `any` -inf.
"""
from __future__ import annotations

import math
from typing import Callable

from ..ir import QUANTIFIERS, TRUE, Node, fields, margin, post_order, variables
from ..ir.parse import may_be_infinite
from ..ir.passes import Lowering
from ..ir.passes.intervals import may_overflow
from ..state import is_integral, is_number, reading

NEG_INF = float("-inf")


class Undefined(ArithmeticError):
    """A value the controller cannot use (not a finite float64)."""


EVAL_ERRORS = (ZeroDivisionError, ValueError, OverflowError, TypeError, Undefined)
_MISSING = object()

# operator -> template over operand names (the translation table of this backend)
TABLE = {
    "add": "{0} + {1}", "sub": "{0} - {1}", "mul": "{0} * {1}", "div": "{0} / {1}",
    "neg": "-{0}", "abs": "abs({0})", "sqrt": "_sqrt({0})", "to_real": "{0}",
    "strict": "{0} if {0} != 0 else -5e-324",
    "lt": "{0} < {1}", "le": "{0} <= {1}", "gt": "{0} > {1}", "ge": "{0} >= {1}",
    "eq": "{0} == {1}", "ne": "{0} != {1}", "not": "not {0}",
    "finite": "-_MAXF <= {0} <= _MAXF",
    "guard": "{1} if {0} else _undefined()",
    # box ends (ir/passes/boxes.py): past the neighbouring float64, down or up
    "down": "({0} * 0.9999999999999998 if {0} >= 0 else {0} * 1.0000000000000002) - 5e-324",
    "up": "({0} * 1.0000000000000002 if {0} >= 0 else {0} * 0.9999999999999998) + 5e-324",
    "down_sum": "{0} * 0.9999999999999998 if {0} >= 0 else {0} * 1.0000000000000002",
    "up_sum": "{0} * 1.0000000000000002 if {0} >= 0 else {0} * 0.9999999999999998",
}
_ABSORBING = frozenset({"lt", "le", "gt", "ge", "eq", "ne", "min", "max", "qmin", "qmax"})
_INIT = {"all": "True", "any": "False", "count": "0", "qmin": "_INF", "qmax": "_NINF"}
_STEP = {"all": "if not {b}: {t} = False", "any": "if {b}: {t} = True", "count": "if {b}: {t} += 1",
         "sum": "{t} = {t} + {b}", "qmin": "if {b} < {t}: {t} = {b}",
         "qmax": "if {b} > {t}: {t} = {b}"}


class _Codegen:
    """Emits statements computing IR nodes into temporaries, block by block."""

    def __init__(self, locals_: dict[str, str], guarded: Callable[[Node], bool], lazy: bool,
                 literal: Callable[[Node], str] = lambda n: repr(n.value),
                 columns: dict | None = None, sizes: dict | None = None,
                 hoist: Callable[[Node], bool] | None = None):
        self.locals, self.guarded, self.lazy, self.literal = locals_, guarded, lazy, literal
        self.hoist = hoist                    # a loop-invariant subterm that cannot fail
        self.columns = columns or {}          # (collection, field) -> the column list's name
        self.sizes = sizes or {}              # collection -> the name of its member count
        self.lines: list[str] = []
        self.count = 0

    def temp(self) -> str:
        self.count += 1
        return f"t{self.count}"

    def value(self, root: Node, avail: dict[Node, str], ind: str) -> str:
        """The name (or literal) of root's value, emitting what is missing at indent ind."""
        if root in avail:
            return avail[root]
        stack = [(root, False)]
        while stack:
            n, ready = stack.pop()
            if n in avail:
                continue
            if n.op == "const":
                avail[n] = self.literal(n)
                continue
            if n.op == "var":
                avail[n] = self.locals[n.value]
                continue
            if n.op == "field":
                raise NotImplementedError(f"member field {n.value[0]}.{n.value[2]} outside its quantifier")
            kids = self.strict_args(n)
            if not ready and any(k not in avail for k in kids):
                stack.append((n, True))
                stack.extend((k, False) for k in kids if k not in avail)
                continue
            avail[n] = self.emit(n, avail, ind)
        return avail[root]

    def strict_args(self, n: Node) -> tuple[Node, ...]:
        if n.op == "ite":
            return n.args[:1]
        if n.op in QUANTIFIERS:
            return ()
        if self.lazy and n.op in ("and", "or", "implies"):
            return n.args[:1]
        return n.args

    def check(self, name: str, node: Node, ind: str) -> None:
        if self.guarded(node):
            self.lines.append(f"{ind}if {name} - {name}: raise _Undefined")

    def quantify(self, n: Node, avail: dict[Node, str], ind: str) -> str:
        """A loop over the present members: the body's code inside, one accumulator."""
        op, t = n.op, self.temp()
        binder, cname = n.value
        body = n.args[0]
        mine = sorted({m for m in _nodes(body) if m.op == "field" and m.value[:2] == n.value},
                      key=lambda m: m.value[2])
        init = _INIT.get(op) or ("0" if n.type.kind == "int" else "0.0")
        if self.hoist is not None:
            for r in self._invariants(body, n.value):
                if r not in avail and self.hoist(r):
                    self.value(r, avail, ind)
        self.lines.append(f"{ind}{t} = {init}")
        inner = dict(avail)
        names = []
        for m in mine:
            names.append(self.temp())
            inner[m] = names[-1]
        if not mine:
            head = f"for _ in range({self.sizes[cname]}):"
        elif len(mine) == 1:
            head = f"for {names[0]} in {self.columns[(cname, mine[0].value[2])]}:"
        else:
            cols = ", ".join(self.columns[(cname, m.value[2])] for m in mine)
            head = f"for {', '.join(names)} in zip({cols}):"
        self.lines.append(ind + head)
        start = len(self.lines)
        b = self.value(body, inner, ind + "    ")
        if op in _ABSORBING:
            self.check(b, body, ind + "    ")
        self.lines.append(ind + "    " + _STEP[op].format(b=b, t=t))
        if len(self.lines) == start:
            self.lines.append(ind + "    pass")
        return t

    def _invariants(self, body: Node, pair) -> list[Node]:
        """The largest subterms the loop evaluates for every member that read no field of
        its member name (nor a quantifier): computed once, before the loop, when they
        cannot fail (with no members the loop computes nothing)."""
        varies: dict[Node, bool] = {}
        for m in post_order([body]):
            varies[m] = (m.op == "field" and m.value[:2] == pair) or m.op in QUANTIFIERS \
                or any(varies[a] for a in m.args)
        out, stack, seen = [], [body], set()
        while stack:
            m = stack.pop()
            if m in seen:
                continue
            seen.add(m)
            if not varies[m]:
                if m.args:
                    out.append(m)
            elif m.op not in QUANTIFIERS:
                stack.extend(self.strict_args(m))
        return out

    def emit(self, n: Node, avail: dict[Node, str], ind: str) -> str:
        if n.op in QUANTIFIERS:
            return self.quantify(n, avail, ind)
        op, t = n.op, self.temp()
        if op == "ite":
            c = avail[n.args[0]]
            self.lines.append(f"{ind}if {c}:")
            self.branch(n.args[1], t, dict(avail), ind + "    ")
            self.lines.append(f"{ind}else:")
            self.branch(n.args[2], t, dict(avail), ind + "    ")
            return t
        if op in ("and", "or", "implies") and self.lazy:
            first = avail[n.args[0]]
            self.lines.append(f"{ind}{t} = {'not ' if op == 'implies' else ''}{first}")
            for a in n.args[1:]:
                self.lines.append(f"{ind}if {'' if op == 'and' else 'not '}{t}:")
                self.branch(a, t, dict(avail), ind + "    ")
            return t
        a = [avail[x] for x in n.args]
        if op in _ABSORBING:
            for name, x in zip(a, n.args):
                self.check(name, x, ind)
        elif op == "div":
            self.check(a[1], n.args[1], ind)
        if op in ("and", "or"):
            expr = f" {op} ".join(a)
        elif op == "implies":
            expr = f"(not {a[0]}) or {a[1]}"
        elif op in ("min", "max"):
            expr = a[0]
            for b in a[1:]:
                self.lines.append(f"{ind}{t} = {expr} if {expr} {'<=' if op == 'min' else '>='} {b} else {b}")
                expr = t
            return t
        elif op in TABLE:
            expr = TABLE[op].format(*a)
        else:
            raise NotImplementedError(f"runtime backend has no translation for {op!r}")
        self.lines.append(f"{ind}{t} = {expr}")
        return t

    def branch(self, node: Node, target: str, avail: dict[Node, str], ind: str) -> None:
        start = len(self.lines)
        v = self.value(node, avail, ind)
        self.lines.append(f"{ind}{target} = {v}")
        if len(self.lines) == start:
            self.lines.append(f"{ind}pass")


def _valid_code(var, local: str, enum_set: str) -> str:
    kind = var.type.kind
    if kind == "real":
        lo, hi = var.range
        return (f"({local}.__class__ is float or {local}.__class__ is int or _num({local})) "
                f"and {float(lo)!r} <= {local} <= {float(hi)!r}")
    if kind == "int":
        lo, hi = var.range
        return (f"({local}.__class__ is int or _int({local})) "
                f"and {int(lo)!r} <= {local} <= {int(hi)!r}")
    if kind == "bool":
        return f"({local} is True or {local} is False)"
    return f"{local}.__class__ is str and {local} in {enum_set}"


def _undefined():
    """A guarded value whose condition fails (ir/passes/temporal.py): unknown here."""
    raise Undefined


GLOBALS = {"_NONE": [], "_undefined": _undefined, "_sqrt": math.sqrt, "_MAXF": 1.7976931348623157e308, "_E": EVAL_ERRORS, "_NINF": NEG_INF, "_INF": float("inf"),
           "_nx": math.nextafter, "_num": is_number, "_int": is_integral, "_M": _MISSING, "_Undefined": Undefined,
           "__builtins__": {"abs": abs, "zip": zip, "float": float, "int": int, "str": str,
                            "len": len, "range": range, "list": list, "dict": dict}}


def _guard(lowering: Lowering) -> Callable[[Node], bool]:
    """Nodes whose value may overflow; a min / max over members is infinite only when
    there are none (its members' values are checked where the loop absorbs them)."""
    iv = lowering.intervals.walk
    return lambda n: n.type.numeric and may_overflow(iv(n)) and not may_be_infinite(n)


def _nodes(root: Node):
    from ..ir import iter_nodes
    return iter_nodes(root)


def _reader(spec, k: int, coll) -> tuple[str, dict]:
    """Source of `_R{k}(members) -> (ok, n, columns, field oks)` for one collection: the
    members list checked (a list of at most max objects with distinct ids) and one column per
    field, each field's validity over every member. A key that names no field is bad input
    (StateError), as for a state's own keys."""
    names = list(coll.fields)
    nf = len(names)
    ns = {"_K": frozenset(names) | {"id"}, "_MAX": coll.max,
          "_BAD": (False, 0, tuple([] for _ in names), (False,) * nf)}
    lines = [f"def _R{k}(ws):",
             "    if ws.__class__ is not list or len(ws) > _MAX:",
             "        return _BAD"]
    for j in range(nf):
        lines.append(f"    c{j} = []")
    if nf:
        lines.append(f"    {' = '.join(f'o{j}' for j in range(nf))} = True")
    lines += ["    ids = None",
              "    for m in ws:",
              "        if m.__class__ is not dict:",
              "            return _BAD",
              "        if not _K.issuperset(m):",
              f"            _unknown({coll.name!r}, m, _K)",
              "        if 'id' in m:",
              "            if ids is None:",
              "                ids = []",
              "            ids.append(m['id'])"]
    for j, f in enumerate(names):
        var = coll.fields[f]
        lines.append(f"        v = m.get({f!r}, _M)")
        if var.type.kind in ("real", "int"):
            lines.append("        if v.__class__ is not float and v.__class__ is not int:")
            lines.append("            v = _reading(v)")
        if var.type.kind == "enum":
            ns[f"_S{j}"] = frozenset(var.type.values)
        lines.append(f"        if not ({_valid_code(var, 'v', f'_S{j}')}):")
        lines.append(f"            o{j} = False")
        lines.append(f"        c{j}.append(v)")
    lines += ["    if ids is not None and not _ids_ok(ids):",
              "        return _BAD",
              f"    return True, len(ws), ({''.join(f'c{j}, ' for j in range(nf))}), "
              f"({''.join(f'o{j}, ' for j in range(nf))})"]
    return "\n".join(lines), ns


def _unknown(cname: str, m: dict, known) -> None:
    from ..errors import StateError
    bad = sorted(str(x) for x in m if x not in known)
    raise StateError(f"{cname}: member key {bad[0]!r} names no field (fields: "
                     f"{', '.join(sorted(k for k in known if k != 'id'))}, and id)")


def _ids_ok(ids) -> bool:
    from ..members import valid_id
    return all(valid_id(i) for i in ids) and len(set(ids)) == len(ids)


def _strict_nodes(root: Node) -> set[Node]:
    """Nodes that evaluating root always evaluates (everything but numeric-ite branches)."""
    seen, stack = set(), [root]
    while stack:
        n = stack.pop()
        if n in seen:
            continue
        seen.add(n)
        if n.op not in QUANTIFIERS:                   # a body runs only for present members
            stack.extend(n.args[:1] if n.op == "ite" else n.args)
    return seen


class MemberReaders:
    """How a generated evaluator reads a spec's member lists (the runtime's, the robust
    evaluator's and the controller's tick alike): each collection's count, field columns and
    validity flags as locals (`okname` gets the flags), the lines that read them, and the
    reader functions `_R<k>` to install in the evaluator's namespace."""

    def __init__(self, spec, okname: dict):
        self.spec_id = spec.id
        self.colls = spec.collections if spec.layout is None else {}
        self.columns: dict = {}
        self.sizes: dict = {}
        self.readers = []
        for k, (cname, coll) in enumerate(self.colls.items()):
            okname[cname] = f"okc{k}"
            self.sizes[cname] = f"nc{k}"         # not n<k>: the tick's next-memory locals
            for j, f in enumerate(coll.fields):
                self.columns[(cname, f)] = f"q{k}_{j}"
                okname[f"{cname}.{f}"] = f"okq{k}_{j}"
            self.readers.append(_reader(spec, k, coll))

    @property
    def names(self) -> list[str]:
        """What the readers check, in order: each collection, then its fields."""
        return [n for cname, coll in self.colls.items()
                for n in [cname] + [f"{cname}.{f}" for f in coll.fields]]

    def lines(self, ind: str = "    ") -> list[str]:
        out = []
        for k, (cname, coll) in enumerate(self.colls.items()):
            nf = len(coll.fields)
            out.append(f"{ind}okc{k}, nc{k}, ({''.join(f'q{k}_{j}, ' for j in range(nf))}), "
                       f"({''.join(f'okq{k}_{j}, ' for j in range(nf))}) = "
                       f"_R{k}(g({cname!r}, {'_NONE' if coll.absent == 'empty' else '_M'}))")
        return out

    def install(self, ns: dict) -> str:
        """Compile the readers into ns; their source, to append to the evaluator's."""
        text = ""
        for k, (src, rns) in enumerate(self.readers):
            local = {**GLOBALS, **rns, "_unknown": _unknown, "_ids_ok": _ids_ok, "_reading": reading}
            exec(compile(src, f"<certexplain-members:{self.spec_id}:{k}>", "exec"), local)
            ns[f"_R{k}"] = local[f"_R{k}"]
            text += "\n\n" + src
        return text


def compile_envelope(spec, lowering: Lowering | None = None) -> tuple[Callable, tuple[str, ...], str]:
    """Generate `evaluate(state) -> (margins tuple, bad variable names or None)`.

    A bad reading (missing, wrong type, NaN, out of range) makes every constraint that reads
    it -inf (violated); so does a constraint whose evaluation fails or is not finite."""
    lowering = lowering or Lowering(spec, "exact")
    names = list(spec.variables)
    vlocal = {name: f"v{i}" for i, name in enumerate(names)}
    okname = {name: f"ok{i}" for i, name in enumerate(names)}
    margins = {cid: lowering.margin(c.holds) for cid, c in spec.constraints.items()}
    members = MemberReaders(spec, okname)
    gen = _Codegen(vlocal, _guard(lowering), lazy=False, columns=members.columns, sizes=members.sizes,
                   hoist=lambda n: lowering.defined(n) is TRUE)
    lines = gen.lines
    lines += ["def evaluate(s):", "    g = s.get"]
    for i, name in enumerate(names):
        v = vlocal[name]
        lines.append(f"    {v} = g({name!r}, _M)")
        lines.append(f"    {okname[name]} = {_valid_code(spec.variables[name], v, f'_S{i}')}")
    lines += members.lines()
    checked = names + members.names
    oks = [okname[n] for n in checked]
    lines.append(f"    bad = None if ({' and '.join(oks) or 'True'}) else "
                 f"[n for n, k in zip({tuple(checked)!r}, ({', '.join(oks)},)) if not k]")
    shared = _shared(margins)
    avail: dict[Node, str] = {}
    flags: dict[Node, str] = {}
    for j, node in enumerate(shared):
        deps = [okname[v] for v in sorted(variables(node))] + _member_deps(node, okname)
        deps += [flags[h] for h in shared[:j] if h in _strict_nodes(node)]
        flag = f"h{j}"
        lines.append(f"    if {' and '.join(deps) or 'True'}:")
        lines.append("        try:")
        inner = dict(avail)
        name = gen.value(node, inner, "            ")
        lines += [f"            {flag} = True", "        except _E:", f"            {flag} = False",
                  "    else:", f"        {flag} = False"]
        avail[node] = name
        flags[node] = flag
    outs = []
    for k, (cid, m) in enumerate(margins.items()):
        strict = _strict_nodes(m)
        deps = [okname[v] for v in sorted(spec.constraints[cid].variables)] + _member_deps(m, okname)
        deps += [flags[h] for h in shared if h in strict]
        lines += [f"    if {' and '.join(deps) or 'True'}:", "        try:"]
        name = gen.value(m, {h: avail[h] for h in shared if h in strict}, "            ")
        top = "<=" if may_be_infinite(m) else "<"         # an empty all() is +inf: it holds
        lines += [f"            m{k} = {name}", "        except _E:", f"            m{k} = _NINF",
                  f"        if not -_INF < m{k} {top} _INF:", f"            m{k} = _NINF",
                  "    else:", f"        m{k} = _NINF"]
        outs.append(f"m{k}")
    lines.append(f"    return ({', '.join(outs)}{',' if len(outs) == 1 else ''}), bad")
    source = "\n".join(lines)
    ns = dict(GLOBALS)
    for i, name in enumerate(names):
        if spec.variables[name].type.kind == "enum":
            ns[f"_S{i}"] = frozenset(spec.variables[name].type.values)
    exec(compile(source, f"<certexplain:{spec.id}>", "exec"), ns)
    source += members.install(ns)
    return ns["evaluate"], tuple(margins), source


def _member_deps(node: Node, okname: dict) -> list[str]:
    """The validity flags of the member lists and fields a node reads."""
    read = fields(node)
    out = [okname[c] for c in sorted({c for c, _ in read}) if c in okname]
    return out + [okname[f"{c}.{f}"] for c, f in sorted(read) if f"{c}.{f}" in okname]


def _shared(margins: dict[str, Node]) -> list[Node]:
    """Maximal non-leaf subexpressions that several constraints always evaluate (and no
    constraint reads only in an untaken-maybe branch), in dependency order."""
    users: dict[Node, int] = {}
    anywhere: dict[Node, int] = {}
    strict_of = {}
    for cid, m in margins.items():
        s = _strict_nodes(m)
        strict_of[cid] = s
        for n in s:
            if n.args:
                users[n] = users.get(n, 0) + 1
        from ..ir import iter_nodes
        for n in iter_nodes(m):
            if n.args:
                anywhere[n] = anywhere.get(n, 0) + 1
    cands = {n for n, k in users.items() if k >= 2 and anywhere[n] == k and n.type.numeric}
    inner = set()
    for n in cands:
        stack = list(n.args)
        while stack:
            x = stack.pop()
            if x in inner:
                continue
            if x in cands:
                inner.add(x)
            stack.extend(x.args)
    top = [n for n in cands if n not in inner]
    from ..ir.walk import post_order
    order = {n: i for i, n in enumerate(post_order(list(margins.values())))}
    return sorted(top, key=order.__getitem__)


def compile_expr(node: Node, spec, *, lazy: bool = False,
                 lowering: Lowering | None = None) -> Callable[[dict], object]:
    """One expression as a function of a (valid) state dict: raises one of EVAL_ERRORS where
    the runtime cannot compute it. `lazy`: and/or/implies short-circuit (claims)."""
    lowering = lowering or Lowering(spec, "exact")
    node = lowering.prepare(node)
    names = sorted(variables(node))
    loc = {n: f"v{i}" for i, n in enumerate(names)}
    read = sorted(fields(node))
    colls = sorted({c for c, _ in read} | {n.value[1] for n in _nodes(node) if n.op in QUANTIFIERS})
    columns = {cf: f"q{i}" for i, cf in enumerate(read)}
    sizes = {c: f"n{i}" for i, c in enumerate(colls)}
    gen = _Codegen(loc, _guard(lowering), lazy=lazy, columns=columns, sizes=sizes)
    body = gen.value(node, {}, "    ")
    src = ["def f(s):"] + [f"    {loc[n]} = s[{n!r}]" for n in names]
    src += [f"    {sizes[c]} = len(s[{c!r}])" for c in colls]
    src += [f"    {columns[(c, f)]} = [m[{f!r}] for m in s[{c!r}]]" for c, f in read]
    src += gen.lines + [f"    return {body}"]
    ns = dict(GLOBALS)
    exec(compile("\n".join(src), "<certexplain:expr>", "exec"), ns)
    return ns["f"]


__all__ = ["compile_envelope", "compile_expr", "EVAL_ERRORS", "Undefined", "TABLE", "margin"]
