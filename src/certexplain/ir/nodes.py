"""IR nodes: one immutable, hash-consed node type, `Node(op, args, value, type)`.

Equal structure is the same object (pysmt's FNode idea): building a node looks it up in
one weak table first, so memo tables keyed on nodes stay as small as the number of
distinct subexpressions, and a definition used twice is one shared subterm.

Ops
  const(value)  var(value=name)  param(value=name)  aux(value=name: a pass's auxiliary)
  add sub mul div neg abs sqrt min max  pow(value=int exponent)  strict(margin at equality)
  lt le gt ge eq ne                      (binary comparisons)
  and or (n-ary)  not  implies  ite(cond, then, else)
  field(value=(binder, collection, name))   a field of the member a quantifier binds
  all any count sum qmin qmax (value=(binder, collection); one argument, the body over the
                                 bound member: collections, ir/passes/collections.py)
"""
from __future__ import annotations

import weakref

from .types import BOOL, INT, REAL, Type

ARITH = frozenset({"add", "sub", "mul", "div", "neg", "abs", "sqrt", "min", "max", "pow", "strict"})
COMPARE = frozenset({"lt", "le", "gt", "ge", "eq", "ne"})
LOGIC = frozenset({"and", "or", "not", "implies"})
LEAVES = frozenset({"const", "var", "param", "aux"})
QUANTIFIERS = frozenset({"all", "any", "count", "sum", "qmin", "qmax"})
FLIP = {"lt": "ge", "le": "gt", "gt": "le", "ge": "lt", "eq": "ne", "ne": "eq"}
SYMBOL = {"add": "+", "sub": "-", "mul": "*", "div": "/", "lt": "<", "le": "<=", "gt": ">",
          "ge": ">=", "eq": "==", "ne": "!="}

_TABLE: "weakref.WeakValueDictionary[tuple, Node]" = weakref.WeakValueDictionary()


def _value_key(value) -> object:
    """A key telling apart values Python calls equal (1, 1.0, True; 0.0 and -0.0)."""
    if isinstance(value, float):
        return ("f", value.hex())
    return (type(value).__name__, value)


class Node:
    """One IR node. Build with `Node(op, args, value, type)`; equal structure is one object,
    so `is` and `==` agree and nodes hash by identity."""
    __slots__ = ("op", "args", "value", "type", "__weakref__")

    op: str
    args: tuple["Node", ...]
    value: object
    type: Type

    def __new__(cls, op: str, args: tuple = (), value: object = None, type: Type = REAL) -> "Node":
        args = tuple(args)
        key = (op, args, _value_key(value), type)
        node = _TABLE.get(key)
        if node is None:
            node = object.__new__(cls)
            object.__setattr__(node, "op", op)
            object.__setattr__(node, "args", args)
            object.__setattr__(node, "value", value)
            object.__setattr__(node, "type", type)
            _TABLE[key] = node
        return node

    def __setattr__(self, name, value):
        raise AttributeError("IR nodes are immutable")

    def __reduce__(self):
        return (Node, (self.op, self.args, self.value, self.type))

    def __repr__(self) -> str:
        return show(self)


def interned() -> int:
    """How many distinct nodes are alive (for tests of boundedness)."""
    return len(_TABLE)


def const(value, type_: Type | None = None) -> Node:
    if type_ is None:
        type_ = BOOL if isinstance(value, bool) else INT if isinstance(value, int) else REAL
    if type_.kind == "real" and not isinstance(value, float):
        value = float(value)
    return Node("const", (), value, type_)


def var(name: str, type_: Type) -> Node:
    return Node("var", (), name, type_)


def field(binder: str, collection: str, name: str, type_: Type) -> Node:
    """A field of the member bound to `binder` by an enclosing quantifier over `collection`."""
    return Node("field", (), (binder, collection, name), type_)


def quantifier(op: str, body: Node, binder: str, collection: str, type_: Type) -> Node:
    """`op(body for binder in collection)`; op is one of QUANTIFIERS."""
    return Node(op, (body,), (binder, collection), type_)


def aux(name: str, type_: Type = REAL) -> Node:
    """An auxiliary variable a lowering pass introduces (with side conditions of its own)."""
    return Node("aux", (), name, type_)


TRUE = const(True)
FALSE = const(False)
ZERO = const(0.0)
ONE = const(1.0)


def is_true(n: Node) -> bool:
    return n is TRUE


def conj(items) -> Node:
    """`and` of items, flattened, with TRUE dropped and FALSE absorbing."""
    out: list[Node] = []
    for i in items:
        if i is FALSE:
            return FALSE
        if i is TRUE:
            continue
        out.extend(i.args if i.op == "and" else (i,))
    out = list(dict.fromkeys(out))
    if not out:
        return TRUE
    return out[0] if len(out) == 1 else Node("and", tuple(out), None, BOOL)


def disj(items) -> Node:
    """`or` of items, flattened, with FALSE dropped and TRUE absorbing."""
    out: list[Node] = []
    for i in items:
        if i is TRUE:
            return TRUE
        if i is FALSE:
            continue
        out.extend(i.args if i.op == "or" else (i,))
    out = list(dict.fromkeys(out))
    if not out:
        return FALSE
    return out[0] if len(out) == 1 else Node("or", tuple(out), None, BOOL)


def neg_bool(n: Node) -> Node:
    if n is TRUE:
        return FALSE
    if n is FALSE:
        return TRUE
    if n.op == "not":
        return n.args[0]
    return Node("not", (n,), None, BOOL)


def implies(a: Node, b: Node) -> Node:
    if a is TRUE:
        return b
    if a is FALSE or b is TRUE:
        return TRUE
    return Node("implies", (a, b), None, BOOL)


def ite(c: Node, a: Node, b: Node) -> Node:
    if c is TRUE:
        return a
    if c is FALSE:
        return b
    if a is b:
        return a
    return Node("ite", (c, a, b), None, a.type)


def cmp(op: str, a: Node, b: Node) -> Node:
    return Node(op, (a, b), None, BOOL)


def show(n: Node, limit: int = 2000) -> str:
    """Readable infix text of a node (for messages and `says` fallbacks), iteratively built
    and cut at `limit` characters."""
    out: dict[Node, str] = {}
    stack = [(n, False)]
    while stack:
        m, ready = stack.pop()
        if m in out:
            continue
        if m.args and not ready:
            stack.append((m, True))
            stack.extend((a, False) for a in m.args if a not in out)
            continue
        a = [out[x] for x in m.args]
        op = m.op
        if op == "const":
            s = repr(m.value) if isinstance(m.value, str) else str(m.value)
        elif op in ("var", "aux"):
            s = str(m.value)
        elif op == "param":
            s = f"P.{m.value}"
        elif op == "field":
            s = f"{m.value[0]}.{m.value[2]}"
        elif op in QUANTIFIERS:
            fn = {"qmin": "min", "qmax": "max"}.get(op, op)
            s = f"{fn}({a[0]} for {m.value[0]} in {m.value[1]})"
        elif op in SYMBOL:
            s = f"({a[0]} {SYMBOL[op]} {a[1]})"
        elif op == "pow":
            s = f"{a[0]}**{m.value}"
        elif op == "neg":
            s = f"-{a[0]}"
        elif op == "not":
            s = f"not {a[0]}"
        elif op in ("and", "or"):
            s = "(" + f" {op} ".join(a) + ")"
        elif op == "ite":
            s = f"({a[1]} if {a[0]} else {a[2]})"
        else:
            s = f"{op}({', '.join(a)})"
        out[m] = s if len(s) <= limit else s[:limit] + "..."
    return out[n]


__all__ = ["Node", "const", "var", "aux", "field", "quantifier", "QUANTIFIERS", "show", "TRUE", "FALSE", "ZERO", "ONE", "conj", "disj",
           "neg_bool", "implies", "ite", "cmp", "interned", "ARITH", "COMPARE", "LOGIC", "LEAVES",
           "FLIP", "SYMBOL", "BOOL", "INT", "REAL"]
