"""IR nodes: one immutable node type, `Node(op, args, value, type)`.

Ops
  const(value)  var(value=name)  param(value=name)
  add sub mul div neg abs sqrt min max  pow(value=int exponent)
  lt le gt ge eq ne                      (binary comparisons)
  and or (n-ary)  not  implies  ite(cond, then, else)
Derived forms (chained comparisons, `a if c else b`) are rewritten at construction.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from .types import BOOL, INT, REAL, Type

ARITH = frozenset({"add", "sub", "mul", "div", "neg", "abs", "sqrt", "min", "max", "pow"})
COMPARE = frozenset({"lt", "le", "gt", "ge", "eq", "ne"})
LOGIC = frozenset({"and", "or", "not", "implies"})
FLIP = {"lt": "ge", "le": "gt", "gt": "le", "ge": "lt", "eq": "ne", "ne": "eq"}
SYMBOL = {"add": "+", "sub": "-", "mul": "*", "div": "/", "lt": "<", "le": "<=", "gt": ">",
          "ge": ">=", "eq": "==", "ne": "!="}


@dataclass(frozen=True, slots=True, eq=False)
class Node:
    """One IR node; identity is the node object (walkers memoise by id)."""
    op: str
    args: tuple["Node", ...] = ()
    value: object = None
    type: Type = REAL
    text: str = field(default="", compare=False)   # source text, for messages

    def __repr__(self) -> str:
        return show(self)


def const(value, type_: Type | None = None) -> Node:
    if type_ is None:
        type_ = BOOL if isinstance(value, bool) else INT if isinstance(value, int) else REAL
    return Node("const", (), value, type_)


TRUE = const(True)
FALSE = const(False)


def show(n: Node) -> str:
    """Readable infix text of a node (for messages and `says` fallbacks)."""
    op = n.op
    if op == "const":
        return repr(n.value) if isinstance(n.value, str) else str(n.value)
    if op == "var":
        return str(n.value)
    if op == "param":
        return f"P.{n.value}"
    if op in SYMBOL:
        return f"({show(n.args[0])} {SYMBOL[op]} {show(n.args[1])})"
    if op == "pow":
        return f"{show(n.args[0])}**{n.value}"
    if op == "neg":
        return f"-{show(n.args[0])}"
    if op == "not":
        return f"not {show(n.args[0])}"
    if op in ("and", "or"):
        return "(" + f" {op} ".join(show(a) for a in n.args) + ")"
    if op == "ite":
        return f"({show(n.args[1])} if {show(n.args[0])} else {show(n.args[2])})"
    return f"{op}({', '.join(show(a) for a in n.args)})"
