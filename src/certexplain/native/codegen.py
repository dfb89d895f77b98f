"""C statements computing IR nodes into typed temporaries: the runtime's code generator
(backends/runtime.py _Codegen) with C templates (templates.py) in place of Python's.

The emission order, the temporaries, what is shared and what is recomputed, the lazily
evaluated branches of a numeric `ite` and the checks for non-finite values are those of
the runtime's generator, line for line; where the runtime raises (and its `try` makes the
constraint violated) the C jumps forward to the block's fail label."""
from __future__ import annotations

from typing import Callable

from ..errors import CertexplainError
from ..ir import QUANTIFIERS, Node, iter_nodes
from .templates import CTYPE, FAILS, INIT, INT_TABLE, NONFINITE, STEP, TABLE, literal_int, literal_real

_SELF = {"le": "1", "ge": "1", "eq": "1", "lt": "0", "gt": "0", "ne": "0"}
_ABSORBING = frozenset({"lt", "le", "gt", "ge", "eq", "ne", "min", "max", "qmin", "qmax"})


class Unsupported(CertexplainError):
    """A spec the C generator cannot translate exactly (said, never approximated)."""


def ctype(n: Node) -> str:
    kind = n.type.kind
    if kind not in CTYPE:
        raise Unsupported(f"no C type for a {n.type} value ({n!r})")
    return CTYPE[kind]


def literal(n: Node, other: Node | None = None) -> str:
    """A constant as an exact C literal (an enum value as its index)."""
    kind, v = n.type.kind, n.value
    if kind == "real":
        return literal_real(float(v))
    if kind == "int":
        return literal_int(int(v))
    if kind == "bool":
        return "1" if v else "0"
    values = n.type.values if kind == "enum" else (other.type.values if other is not None else ())
    if v not in values:
        raise Unsupported(f"the constant {v!r} is no value of {n.type}")
    return str(values.index(v))


class CCodegen:
    """Emits C statements computing IR nodes, block by block (see the module doc).

    `locals_`: variable name -> C expression; `columns`: (collection, field) -> the C array
    its members are read from; `sizes`: collection -> its count; `guarded(node)`: the
    runtime's overflow guard (a non-finite check where the node is absorbed)."""

    def __init__(self, locals_: dict[str, str], guarded: Callable[[Node], bool],
                 columns: dict | None = None, sizes: dict | None = None):
        self.locals, self.guarded = locals_, guarded
        self.columns = columns or {}
        self.sizes = sizes or {}
        self.lines: list[str] = []
        self.decls: dict[str, str] = {}
        self.count = 0
        self.loops = 0
        self.fail: str | None = None           # the current block's fail label

    def temp(self, ty: str) -> str:
        self.count += 1
        name = f"t{self.count}"
        self.decls[name] = ty
        return name

    def jump(self, test: str, ind: str) -> None:
        if self.fail is None:
            raise Unsupported(f"a value that may fail outside a constraint ({test})")
        self.lines.append(f"{ind}if ({test}) {{ goto {self.fail}; }}")

    def value(self, root: Node, avail: dict[Node, str], ind: str) -> str:
        if root in avail:
            return avail[root]
        stack = [(root, False)]
        while stack:
            n, ready = stack.pop()
            if n in avail:
                continue
            if n.op == "const":
                avail[n] = literal(n)
                continue
            if n.op == "var":
                avail[n] = self.locals[n.value]
                continue
            if n.op == "field":
                raise Unsupported(f"member field {n.value[0]}.{n.value[2]} outside its quantifier")
            kids = self.strict_args(n)
            if not ready and any(k not in avail for k in kids):
                stack.append((n, True))
                stack.extend((k, False) for k in kids if k not in avail)
                continue
            avail[n] = self.emit(n, avail, ind)
        return avail[root]

    @staticmethod
    def strict_args(n: Node) -> tuple[Node, ...]:
        if n.op == "ite":
            return n.args[:1]
        if n.op in QUANTIFIERS:
            return ()
        return n.args

    def check(self, name: str, node: Node, ind: str) -> None:
        if self.guarded(node) and node.type.kind == "real":
            self.jump(NONFINITE.format(name), ind)

    def quantify(self, n: Node, avail: dict[Node, str], ind: str) -> str:
        op = n.op
        binder, cname = n.value
        body = n.args[0]
        if op in ("qmin", "qmax") and n.type.kind != "real":
            raise Unsupported(f"{op} over int values ({n!r}): its empty value is infinite")
        t = self.temp(ctype(n))
        mine = sorted({m for m in iter_nodes(body) if m.op == "field" and m.value[:2] == n.value},
                      key=lambda m: m.value[2])
        init = INIT.get(op) or ("0LL" if n.type.kind == "int" else "0.0")
        self.lines.append(f"{ind}{t} = {init};")
        inner = dict(avail)
        self.loops += 1
        i = f"i{self.loops}"
        self.decls[i] = "int"
        self.lines.append(f"{ind}for ({i} = 0; {i} < {self.sizes[cname]}; {i}++) {{")
        for m in mine:
            nm = self.temp(ctype(m))
            inner[m] = nm
            self.lines.append(f"{ind}    {nm} = {self.columns[(cname, m.value[2])]}[{i}];")
        b = self.value(body, inner, ind + "    ")
        if op in _ABSORBING:
            self.check(b, body, ind + "    ")
        self.lines.append(ind + "    " + STEP[op].format(b=b, t=t))
        self.lines.append(f"{ind}}}")
        return t

    def emit(self, n: Node, avail: dict[Node, str], ind: str) -> str:
        if n.op in QUANTIFIERS:
            return self.quantify(n, avail, ind)
        op = n.op
        t = self.temp("double" if op == "strict" else ctype(n))
        if op == "ite":
            c = avail[n.args[0]]
            self.lines.append(f"{ind}if ({c}) {{")
            self.branch(n.args[1], t, dict(avail), ind + "    ")
            self.lines.append(f"{ind}}} else {{")
            self.branch(n.args[2], t, dict(avail), ind + "    ")
            self.lines.append(f"{ind}}}")
            return t
        a = [avail[x] for x in n.args]
        if op in ("eq", "ne") and any(x.op == "const" and x.type.kind == "str" for x in n.args):
            a = [literal(x, n.args[1 - k]) if x.op == "const" and x.type.kind == "str" else a[k]
                 for k, x in enumerate(n.args)]
        if op in _ABSORBING:
            for name, x in zip(a, n.args):
                self.check(name, x, ind)
        elif op == "div":
            self.check(a[1], n.args[1], ind)
        if op in FAILS:
            self.jump(FAILS[op].format(*a), ind)
        if op in _SELF and len(a) == 2 and a[0] == a[1] and n.args[0].type.kind != "real":
            self.lines.append(f"{ind}{t} = {_SELF[op]};")      # no NaN: x op x is known (and C warns)
            return t
        if op in ("and", "or"):
            expr = f" {'&&' if op == 'and' else '||'} ".join(a)
        elif op == "implies":
            expr = f"!{a[0]} || {a[1]}"
        elif op in ("min", "max"):
            # a strict margin of an int is a double in C (-5e-324 at 0), as in the runtime
            if any(x.type.kind != n.type.kind or (x.op == "strict" and n.type.kind != "real")
                   for x in n.args):
                raise Unsupported(f"{op} over int and real operands ({n!r}): the runtime keeps the "
                                  "Python type of the operand it picks")
            expr = a[0]
            rest = list(a[1:])
            while rest and rest[0] == expr:     # min(x, x) is x (and C warns of x <= x)
                rest.pop(0)
            if not rest:
                self.lines.append(f"{ind}{t} = {expr};")
            for b in rest:
                self.lines.append(f"{ind}{t} = ({expr} {'<=' if op == 'min' else '>='} {b}) ? {expr} : {b};")
                expr = t
            return t
        else:
            kind = n.args[0].type.kind if n.args else n.type.kind
            if op == "div" and n.type.kind != "real":
                raise Unsupported(f"an int division ({n!r})")
            table = INT_TABLE if kind == "int" else TABLE
            if op not in table:
                raise Unsupported(f"the C target has no translation for {op!r}")
            expr = table[op].format(*a)
        self.lines.append(f"{ind}{t} = {expr};")
        return t

    def branch(self, node: Node, target: str, avail: dict[Node, str], ind: str) -> None:
        v = self.value(node, avail, ind)
        self.lines.append(f"{ind}{target} = {v};")


__all__ = ["CCodegen", "Unsupported", "ctype", "literal"]
