"""Expression text -> typed IR, via Python's `ast` and a whitelist. Nothing is evaluated.

Every node is type-checked as it is built; a problem raises ExprError naming the
smallest offending subexpression, which the spec loader turns into a SpecError.
Resources are bounded before any work grows with them: the text length, the nesting
depth (a chain such as `a + b + c + ...` or `a and b and ...` is flat, however long),
the number of nodes and the size of exponents (see LIMITS).
"""
from __future__ import annotations

import ast
import weakref
from dataclasses import dataclass, field
from typing import Callable

from ..errors import CertexplainError
from .nodes import Node, const, field as member_field, quantifier
from .types import BOOL, INT, REAL, STR, Type, join_numeric
from .walk import iter_nodes, substitute

FUNCTIONS = ("abs", "min", "max", "sqrt", "implies", "all", "any", "count", "sum",
             "held_for", "within", "rate", "earlier")
TEMPORAL = frozenset({"held_for", "within", "rate", "earlier"})       # read the state over time
QUANTIFIER_OF = {"all": "all", "any": "any", "count": "count", "sum": "sum", "min": "qmin",
                 "max": "qmax"}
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
class MemberScope:
    """What the parser knows of a collection: its members' fields and per-member
    definitions (IR over the binder `self`, substituted for the binder at each use)."""
    fields: dict[str, Type]
    defines: dict[str, Node] = field(default_factory=dict)


@dataclass
class Scope:
    """What names an expression may use."""
    variables: dict[str, Type]
    parameters: dict[str, Type]
    define: Callable[[str], Node | None] = lambda name: None     # resolves a defined name
    extras: dict[str, Type] = field(default_factory=dict)          # e.g. decision, candidate
    allow_state: bool = True
    collections: dict[str, MemberScope] = field(default_factory=dict)
    binders: dict[str, str] = field(default_factory=dict)          # bound member -> collection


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
        self.binders = dict(scope.binders)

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
        if name in self.binders:
            coll = self.scope.collections[self.binders[name]]
            self.fail(node, f"`{name}` is a member of {self.binders[name]}; name one of its "
                            f"fields ({', '.join(f'{name}.{f}' for f in [*coll.fields, *coll.defines])})")
        if name in self.scope.collections:
            self.fail(node, f"`{name}` is a collection; quantify over its members, e.g. "
                            f"all(... for w in {name})")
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
        if group in self.binders:
            return self.member(node, group, attr)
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

    def member(self, node: ast.Attribute, binder: str, attr: str) -> Node:
        """`w.field` or `w.definition` of the member bound to w."""
        cname = self.binders[binder]
        coll = self.scope.collections[cname]
        if attr in coll.fields:
            return member_field(binder, cname, attr, coll.fields[attr])
        if attr in coll.defines:
            body = coll.defines[attr]
            if binder == "self":
                return body
            inner = {n.value for n in iter_nodes(body) if n.op in QUANTIFIER_NAMES}
            if (binder, cname) in inner:
                self.fail(node, f"`{binder}` also names a member inside {cname}'s definition "
                                f"`{attr}`; choose another name here")
            return substitute(body, {n: member_field(binder, cname, n.value[2], n.type)
                                     for n in iter_nodes(body)
                                     if n.op == "field" and n.value[:2] == ("self", cname)})
        known = [*coll.fields, *coll.defines]
        self.fail(node, f"`{attr}` is not a field of {cname}'s members (known: "
                        f"{', '.join(known) or 'none'})")

    # operators ------------------------------------------------------------
    def numeric(self, node: ast.AST, n: Node) -> Node:
        if not n.type.numeric:
            self.fail(node, f"expected a number, got {n.type}")
        return n

    def finite(self, node: ast.AST, n: Node) -> Node:
        """A number arithmetic may use: not a min/max over members, which is +-inf when
        there are none (compared directly it is exact; arithmetic on it is undefined)."""
        self.numeric(node, n)
        if may_be_infinite(n):
            self.fail(node, f"`{self.seg(node)[:60]}` is infinite when the collection has no "
                            "members (min is +inf, max is -inf), so arithmetic on it is "
                            "undefined; compare it directly (min(...) >= P.d) or move the "
                            "arithmetic inside (min(P.k * w.d for w in C))")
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
        acc = self.finite(spine[-1].left, self.build(spine[-1].left))
        for step in reversed(spine):
            op = _BINOP.get(type(step.op))
            if op is None:
                self.fail(step, f"operator `{type(step.op).__name__}` is not allowed")
            b = self.finite(step.right, self.build(step.right))
            t = REAL if op == "div" else join_numeric(acc.type, b.type)
            acc = Node(op, (acc, b), None, t)
        return acc

    def power(self, node: ast.BinOp) -> Node:
        base = self.finite(node.left, self.build(node.left))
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
            self.finite(node.operand, a)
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
            if may_be_infinite(a) or may_be_infinite(b):
                return split_comparison(op, a, b)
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
        if fn in QUANTIFIER_OF and len(args) == 1 and isinstance(args[0], ast.GeneratorExp):
            return self.quantify(node, QUANTIFIER_OF[fn], args[0])
        if any(isinstance(a, (ast.ListComp, ast.SetComp, ast.GeneratorExp)) for a in args):
            self.fail(node, f"write a quantifier as {fn}(E for w in COLLECTION): one generator, "
                            "no brackets")
        if fn in ("all", "any", "count", "sum"):
            self.fail(node, f"{fn}(...) takes one generator over a collection's members, e.g. "
                            f"{fn}(w.x > 0 for w in workers)")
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
            self.finite(args[0], built[0])
            if len(args) != 1:
                self.fail(node, f"{fn}(x) takes exactly one argument")
            return Node(fn, tuple(built), None, REAL if fn == "sqrt" else built[0].type)
        if len(args) < 2:
            self.fail(node, f"{fn}(...) needs at least two arguments")
        t = INT if all(n.type.kind == "int" for n in built) else REAL
        return Node(fn, tuple(built), None, t)

    def temporal(self, node: ast.Call, fn: str, args, built) -> Node:
        """held_for(C, T), within(C, T), earlier(C, T) (C a condition, T seconds: a number or
        an expression of parameters), rate(x) (x a number): lowered by ir/passes/temporal.py."""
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
        if any(n.op == "var" or n.op in TEMPORAL for n in _nodes(t)):
            self.fail(args[1], f"the duration of {fn} must be a number or an expression of "
                               "parameters (seconds), not a reading")
        return Node(fn, (c, t), None, BOOL)



    def quantify(self, node: ast.Call, op: str, gen: ast.GeneratorExp) -> Node:
        """all / any / count / sum / min / max (E for w in C): E over the member bound to w."""
        if len(gen.generators) != 1:
            self.fail(node, "a quantifier has one `for`: nest them as all(all(... for b in B) "
                            "for a in A)")
        comp = gen.generators[0]
        if comp.ifs:
            self.fail(node, "a quantifier takes no `if` filter: write the condition into it, "
                            "e.g. all(implies(F, E) for w in C) or count(F and E for w in C)")
        if not isinstance(comp.target, ast.Name):
            self.fail(comp.target, "bind one member name: `for w in COLLECTION`")
        if not isinstance(comp.iter, ast.Name) or comp.iter.id not in self.scope.collections:
            known = ", ".join(self.scope.collections) or "none"
            self.fail(comp.iter, f"`{self.seg(comp.iter)[:40]}` is not a collection (known: {known})")
        w, cname = comp.target.id, comp.iter.id
        self.check_binder(comp.target, w)
        self.binders[w] = cname
        try:
            body = self.build(gen.elt)
        finally:
            del self.binders[w]
        if op in ("all", "any", "count"):
            self.boolean(gen.elt, body)
            return quantifier(op, body, w, cname, INT if op == "count" else BOOL)
        if op == "sum":
            self.finite(gen.elt, body)
        else:
            self.numeric(gen.elt, body)
        return quantifier(op, body, w, cname, body.type)

    def check_binder(self, node: ast.AST, w: str) -> None:
        s = self.scope
        taken = None
        if w in self.binders:
            taken = f"it already names a member of {self.binders[w]} here"
        elif w in s.collections:
            taken = "it is a collection"
        elif w == "P" or w in s.extras or w in FUNCTIONS or w in ("True", "False", "self"):
            taken = "it is reserved"
        elif s.define(w) is not None:
            taken = "it is a definition"
        elif any(v.startswith(w + ".") for v in s.variables):
            taken = "it is a state group"
        if taken:
            self.fail(node, f"cannot name a member `{w}`: {taken}")


def _nodes(root: Node):
    seen, stack = set(), [root]
    while stack:
        n = stack.pop()
        if n not in seen:
            seen.add(n)
            yield n
            stack.extend(n.args)


QUANTIFIER_NAMES = frozenset(QUANTIFIER_OF.values())


_INFINITE: "weakref.WeakKeyDictionary[Node, bool]" = weakref.WeakKeyDictionary()


def may_be_infinite(n: Node) -> bool:
    """Whether a number can be +-inf: a min / max over members (no members: +inf / -inf),
    or min / max / `if` over such. Each shared subterm is judged once (memoised on the
    hash-consed nodes), so a chain of definitions costs its size, not 2^depth."""
    memo = _INFINITE
    stack = [n]
    while stack:
        m = stack[-1]
        if m in memo:
            stack.pop()
            continue
        if m.op in ("min", "max"):
            kids = m.args
        elif m.op == "ite":
            kids = m.args[1:]
        else:
            memo[m] = m.op in ("qmin", "qmax")
            stack.pop()
            continue
        todo = [k for k in kids if k not in memo]
        if todo:
            stack.extend(todo)
            continue
        memo[m] = any(memo[k] for k in kids)
        stack.pop()
    return memo[n]


_SWAP = {"lt": "gt", "le": "ge", "gt": "lt", "ge": "le"}


def split_comparison(op: str, a: Node, b: Node) -> Node:
    """A comparison with a possibly infinite side as the same condition over finite
    comparisons: `min(E for w in C) >= b` is `all(E >= b for w in C)`, `min(x, y) <= b` is
    `x <= b or y <= b`, and `==` / `!=` are two orderings. Exact in float64 too (rounding is
    monotone), and margins are the same: min(E) - b is min(E - b)."""
    if op == "eq":
        return Node("and", (split_comparison("le", a, b), split_comparison("ge", a, b)), None, BOOL)
    if op == "ne":
        return Node("or", (split_comparison("lt", a, b), split_comparison("gt", a, b)), None, BOOL)
    if not may_be_infinite(a):
        if not may_be_infinite(b):
            return Node(op, (a, b), None, BOOL)
        return split_comparison(_SWAP[op], b, a)
    lower = op in ("ge", "gt")                 # a must be large: every part of a min must be
    if a.op in ("qmin", "qmax"):
        every = (a.op == "qmin") == lower
        binder, coll = a.value
        return quantifier("all" if every else "any", split_comparison(op, a.args[0], b), binder,
                          coll, BOOL)
    if a.op in ("min", "max"):
        parts = tuple(split_comparison(op, x, b) for x in a.args)
        return Node("and" if (a.op == "min") == lower else "or", parts, None, BOOL)
    c, x, y = a.args
    return Node("ite", (c, split_comparison(op, x, b), split_comparison(op, y, b)), None, BOOL)


def names_used(text: str) -> set[str]:
    """Bare names an expression mentions (to order definitions before parsing them)."""
    try:
        tree = syntax(text)
    except ExprError:
        return set()
    return {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)}
