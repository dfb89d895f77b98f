"""Expression text -> typed IR, via Python's `ast` and a whitelist. Nothing is evaluated.

Every node is type-checked as it is built; a problem raises ExprError naming the
smallest offending subexpression, which the spec loader turns into a SpecError.
Resources are bounded before any work grows with them: the text length, the nesting
depth (a chain such as `a + b + c + ...` or `a and b and ...` is flat, however long),
the number of nodes and the size of exponents (see LIMITS).
"""
from __future__ import annotations

import ast
from dataclasses import dataclass, field
from typing import Callable

from ..errors import CertexplainError
from .nodes import Node, const
from .types import BOOL, INT, REAL, STR, Type, join_numeric

FUNCTIONS = ("abs", "min", "max", "sqrt", "implies", "held_for", "within", "rate")
TEMPORAL = frozenset({"held_for", "within", "rate"})       # read the state over time
_BINOP = {ast.Add: "add", ast.Sub: "sub", ast.Mult: "mul", ast.Div: "div"}
_CMP = {ast.Lt: "lt", ast.LtE: "le", ast.Gt: "gt", ast.GtE: "ge", ast.Eq: "eq", ast.NotEq: "ne"}
_CHAIN = {ast.Add: "sum", ast.Sub: "sum", ast.Mult: "product", ast.Div: "product"}


@dataclass(frozen=True)
class Limits:
    """What one expression may cost (documented in docs/limits.md)."""
    text: int = 20_000           # characters
    depth: int = 64              # nesting levels (a flat chain counts once)
    nodes: int = 20_000          # syntax nodes
    exponent: int = 32           # |k| in x ** k


LIMITS = Limits()


class ExprError(CertexplainError):
    def __init__(self, message: str, segment: str | None = None, col: int | None = None):
        super().__init__(message)
        self.message, self.segment, self.col = message, segment, col


@dataclass
class Scope:
    """What names an expression may use."""
    variables: dict[str, Type]
    parameters: dict[str, Type]
    define: Callable[[str], Node | None] = lambda name: None     # resolves a defined name
    extras: dict[str, Type] = field(default_factory=dict)          # e.g. decision, candidate
    allow_state: bool = True


def parse(text: str, scope: Scope, limits: Limits = LIMITS) -> Node:
    """Parse one expression of the envelope language into a typed IR node."""
    tree = syntax(text, limits)
    return _Builder(text.strip(), scope, limits).build(tree.body)


def syntax(text: str, limits: Limits = LIMITS) -> ast.Expression:
    """The checked syntax tree of an expression (size and depth within limits)."""
    if not isinstance(text, str):
        raise ExprError(f"expected an expression string, got {type(text).__name__}")
    text = text.strip()
    if len(text) > limits.text:
        raise ExprError(f"expression is {len(text)} characters long; the limit is {limits.text}",
                        text[:60] + "...", 0)
    if "\x00" in text:
        raise ExprError("expression contains a NUL character", None, text.index("\x00"))
    try:
        tree = ast.parse(text, mode="eval")
    except SyntaxError as e:
        raise ExprError(f"syntax error: {e.msg}", text, (e.offset or 1) - 1) from None
    except (RecursionError, MemoryError):
        raise ExprError(f"expression nests too deeply (the limit is {limits.depth} levels)",
                        text[:60] + ("..." if len(text) > 60 else ""), 0) from None
    _check_shape(tree.body, text, limits)
    return tree


def _check_shape(root: ast.AST, text: str, limits: Limits) -> None:
    """Count nodes and nesting depth without recursion; a chain of the same operator
    (sums, products, and/or, chained comparisons) is one level."""
    count = 0
    stack = [(root, 1)]
    while stack:
        node, d = stack.pop()
        count += 1
        if count > limits.nodes:
            raise ExprError(f"expression has more than {limits.nodes} parts; split it into "
                            "definitions", text[:60] + "...", 0)
        if d > limits.depth:
            raise ExprError(f"expression nests more than {limits.depth} levels deep",
                            ast.get_source_segment(text, node) or text[:60],
                            getattr(node, "col_offset", 0))
        for child in ast.iter_child_nodes(node):
            same = (isinstance(node, ast.BinOp) and isinstance(child, ast.BinOp)
                    and child is node.left and _CHAIN.get(type(node.op)) is not None
                    and _CHAIN.get(type(node.op)) == _CHAIN.get(type(child.op)))
            stack.append((child, d if same else d + 1))


class _Builder:
    def __init__(self, text: str, scope: Scope, limits: Limits):
        self.text, self.scope, self.limits = text, scope, limits

    def fail(self, node: ast.AST, message: str):
        seg = ast.get_source_segment(self.text, node) or self.text
        raise ExprError(message, seg, getattr(node, "col_offset", None))

    def seg(self, node: ast.AST) -> str:
        return ast.get_source_segment(self.text, node) or ""

    def build(self, node: ast.AST) -> Node:
        method = getattr(self, "b_" + type(node).__name__, None)
        if method is None:
            self.fail(node, f"`{type(node).__name__}` is not part of the envelope language "
                            "(allowed: numbers, names, + - * / **, comparisons, and/or/not, "
                            f"`a if c else b`, {', '.join(FUNCTIONS)})")
        return method(node)

    # leaves ---------------------------------------------------------------
    def b_Constant(self, node: ast.Constant) -> Node:
        v = node.value
        if isinstance(v, bool):
            return const(v, BOOL)
        if isinstance(v, int):
            if abs(v) > 2 ** 53:
                self.fail(node, f"integer {self.seg(node)[:40]} is beyond 2**53, where float64 "
                                "(what the controller computes in) is no longer exact")
            return const(v, INT)
        if isinstance(v, float):
            if v != v or v in (float("inf"), float("-inf")):
                self.fail(node, f"number {self.seg(node)[:40]} is not a finite float64")
            return const(v, REAL)
        if isinstance(v, str):
            return const(v, STR)
        self.fail(node, f"literal {v!r} is not allowed")

    def b_Name(self, node: ast.Name) -> Node:
        name = node.id
        if name in self.scope.extras:
            return Node("var", (), name, self.scope.extras[name])
        d = self.scope.define(name)
        if d is not None:
            return d
        if name in FUNCTIONS:
            self.fail(node, f"`{name}` is a function; call it as {name}(...)")
        hint = ""
        if name == "P" or name in {v.split(".")[0] for v in self.scope.variables}:
            hint = f"; `{name}` needs a member, e.g. {name}.something"
        self.fail(node, f"unknown name `{name}`{hint}")

    def b_Attribute(self, node: ast.Attribute) -> Node:
        if not isinstance(node.value, ast.Name):
            self.fail(node, "only `group.variable` and `P.parameter` are allowed here")
        group, attr = node.value.id, node.attr
        if group == "P":
            if attr not in self.scope.parameters:
                self.fail(node, f"unknown parameter `P.{attr}` (known: "
                                f"{', '.join(sorted(self.scope.parameters)) or 'none'})")
            return Node("param", (), attr, self.scope.parameters[attr])
        name = f"{group}.{attr}"
        if name not in self.scope.variables:
            self.fail(node, f"unknown variable `{name}`")
        if not self.scope.allow_state:
            self.fail(node, f"`{name}` is a state variable; only parameters may appear here")
        return Node("var", (), name, self.scope.variables[name])

    # operators ------------------------------------------------------------
    def numeric(self, node: ast.AST, n: Node) -> Node:
        if not n.type.numeric:
            self.fail(node, f"expected a number, got {n.type}")
        return n

    def boolean(self, node: ast.AST, n: Node) -> Node:
        if n.type.kind != "bool":
            self.fail(node, f"expected a condition (bool), got {n.type}")
        return n

    def b_BinOp(self, node: ast.BinOp) -> Node:
        if isinstance(node.op, ast.Pow):
            return self.power(node)
        # a left-leaning chain of the same kind (a + b - c + ...) is built iteratively
        spine = [node]
        kind = _CHAIN.get(type(node.op))
        while isinstance(spine[-1].left, ast.BinOp) and kind is not None \
                and _CHAIN.get(type(spine[-1].left.op)) == kind:
            spine.append(spine[-1].left)
        acc = self.numeric(spine[-1].left, self.build(spine[-1].left))
        for step in reversed(spine):
            op = _BINOP.get(type(step.op))
            if op is None:
                self.fail(step, f"operator `{type(step.op).__name__}` is not allowed")
            b = self.numeric(step.right, self.build(step.right))
            t = REAL if op == "div" else join_numeric(acc.type, b.type)
            acc = Node(op, (acc, b), None, t)
        return acc

    def power(self, node: ast.BinOp) -> Node:
        base = self.numeric(node.left, self.build(node.left))
        exp = node.right
        neg = isinstance(exp, ast.UnaryOp) and isinstance(exp.op, ast.USub)
        inner = exp.operand if neg else exp
        if not (isinstance(inner, ast.Constant) and type(inner.value) is int):
            self.fail(node, "exponents must be integer literals (use sqrt(...) for roots)")
        k = -inner.value if neg else inner.value
        if abs(k) > self.limits.exponent:
            self.fail(node, f"exponent {k} is beyond the limit of {self.limits.exponent} "
                            "(higher degrees defeat the solvers)")
        if k < 0:
            return Node("div", (const(1.0), Node("pow", (base,), -k, base.type)), None, REAL)
        return Node("pow", (base,), k, base.type)

    def b_UnaryOp(self, node: ast.UnaryOp) -> Node:
        a = self.build(node.operand)
        if isinstance(node.op, ast.Not):
            return Node("not", (self.boolean(node.operand, a),), None, BOOL)
        if isinstance(node.op, (ast.USub, ast.UAdd)):
            self.numeric(node.operand, a)
            if isinstance(node.op, ast.UAdd):
                return a
            if a.op == "const":
                return const(-a.value, a.type)
            return Node("neg", (a,), None, a.type)
        self.fail(node, f"operator `{type(node.op).__name__}` is not allowed")

    def b_BoolOp(self, node: ast.BoolOp) -> Node:
        op = "and" if isinstance(node.op, ast.And) else "or"
        return Node(op, tuple(self.boolean(v, self.build(v)) for v in node.values), None, BOOL)

    def b_Compare(self, node: ast.Compare) -> Node:
        items = [node.left, *node.comparators]
        built = [self.build(x) for x in items]
        parts = []
        for i, cmp in enumerate(node.ops):
            op = _CMP.get(type(cmp))
            if op is None:
                self.fail(node, f"comparison `{type(cmp).__name__}` is not allowed")
            parts.append(self.compare(node, op, items[i], built[i], items[i + 1], built[i + 1]))
        return parts[0] if len(parts) == 1 else Node("and", tuple(parts), None, BOOL)

    def compare(self, node, op, la, a: Node, lb, b: Node) -> Node:
        ta, tb = a.type, b.type
        if ta.numeric and tb.numeric:
            return Node(op, (a, b), None, BOOL)
        if op not in ("eq", "ne"):
            self.fail(node, f"`{self.seg(node)}` orders values of type {ta} and {tb}; "
                            "only numbers can be ordered")
        if ta.kind == "str" and tb.kind == "enum":
            a, b, la, lb, ta, tb = b, a, lb, la, tb, ta
        if ta.kind == "enum" and tb.kind == "str":
            if b.value not in ta.values:
                self.fail(lb, f"{b.value!r} is not a value of {ta.name} "
                              f"(one of: {', '.join(ta.values)})")
            return Node(op, (a, const(b.value, ta)), None, BOOL)
        if ta.kind == "enum" and tb.kind == "enum":
            if ta.values != tb.values:
                self.fail(node, f"cannot compare {ta} with {tb}")
            return Node(op, (a, b), None, BOOL)
        if ta.kind == "bool" and tb.kind == "bool":
            return Node(op, (a, b), None, BOOL)
        if ta.kind == "str" and tb.kind == "str":
            self.fail(node, "comparing two string literals says nothing about the state")
        self.fail(node, f"cannot compare {ta} with {tb}")

    def b_IfExp(self, node: ast.IfExp) -> Node:
        c = self.boolean(node.test, self.build(node.test))
        a, b = self.build(node.body), self.build(node.orelse)
        if a.type.numeric and b.type.numeric:
            t = join_numeric(a.type, b.type)
        elif a.type == b.type and a.type.kind in ("bool", "enum"):
            t = a.type
        else:
            self.fail(node, f"both branches must have the same type, got {a.type} and {b.type}")
        return Node("ite", (c, a, b), None, t)

    def b_Call(self, node: ast.Call) -> Node:
        if not isinstance(node.func, ast.Name) or node.func.id not in FUNCTIONS:
            self.fail(node, f"call to `{self.seg(node.func)[:40]}` is not allowed "
                            f"(allowed functions: {', '.join(FUNCTIONS)})")
        if node.keywords:
            self.fail(node, "keyword arguments are not allowed")
        fn, args = node.func.id, node.args
        if any(isinstance(a, ast.Starred) for a in args):
            self.fail(node, "*arguments are not allowed")
        built = [self.build(a) for a in args]
        if fn in TEMPORAL:
            return self.temporal(node, fn, args, built)
        if fn == "implies":
            if len(args) != 2:
                self.fail(node, "implies(a, b) takes exactly two conditions")
            return Node("implies", tuple(self.boolean(x, n) for x, n in zip(args, built)), None, BOOL)
        for x, n in zip(args, built):
            self.numeric(x, n)
        if fn in ("abs", "sqrt"):
            if len(args) != 1:
                self.fail(node, f"{fn}(x) takes exactly one argument")
            return Node(fn, tuple(built), None, REAL if fn == "sqrt" else built[0].type)
        if len(args) < 2:
            self.fail(node, f"{fn}(...) needs at least two arguments")
        t = INT if all(n.type.kind == "int" for n in built) else REAL
        return Node(fn, tuple(built), None, t)

    def temporal(self, node: ast.Call, fn: str, args, built) -> Node:
        """held_for(C, T), within(C, T) (C a condition, T seconds: a number or an expression
        of parameters), rate(x) (x a number): lowered by ir/passes/temporal.py."""
        if not self.scope.allow_state:
            self.fail(node, f"{fn}(...) reads the state over time; only parameters may appear here")
        if fn == "rate":
            if len(args) != 1:
                self.fail(node, "rate(x) takes exactly one argument")
            return Node("rate", (self.numeric(args[0], built[0]),), None, REAL)
        if len(args) != 2:
            self.fail(node, f"{fn}(C, T) takes a condition and a duration in seconds")
        c = self.boolean(args[0], built[0])
        t = self.numeric(args[1], built[1])
        if any(n.op in ("var", "held_for", "within", "rate") for n in _nodes(t)):
            self.fail(args[1], f"the duration of {fn} must be a number or an expression of "
                               "parameters (seconds), not a reading")
        return Node(fn, (c, t), None, BOOL)


def _nodes(root: Node):
    seen, stack = set(), [root]
    while stack:
        n = stack.pop()
        if n not in seen:
            seen.add(n)
            yield n
            stack.extend(n.args)


def names_used(text: str) -> set[str]:
    """Bare names an expression mentions (to order definitions before parsing them)."""
    try:
        tree = syntax(text)
    except ExprError:
        return set()
    return {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)}
