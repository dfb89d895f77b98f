"""One iterative, memoising post-order walker; backends are tables of handlers.

Nodes are hash-consed, so a memo keyed on nodes holds one entry per distinct
subexpression however often a walker is asked; nothing here recurses, so depth is
bounded only by memory."""
from __future__ import annotations

from typing import Callable, Iterator

from .nodes import Node


class UnsupportedOperatorError(Exception):
    def __init__(self, backend: str, op: str):
        super().__init__(f"backend {backend!r} has no handler for operator {op!r}")
        self.backend, self.op = backend, op


def fold(fn: Callable) -> Callable:
    """A handler for an n-ary op from a binary function: fn(fn(a, b), c) ..."""
    def go(self, n, *args):
        out = args[0]
        for a in args[1:]:
            out = fn(out, a)
        return out
    return go


class Walker:
    """Subclasses map op -> handler(node, *arg_results) as `walk_<op>` methods (or a `TABLE`
    of op -> function(*arg_results) for the plain operators). `children(node)` says which
    operands to visit first (default: all)."""
    name = "walker"
    TABLE: dict[str, Callable] = {}

    def __init__(self) -> None:
        self.memo: dict[Node, object] = {}

    def handler(self, op: str) -> Callable:
        fn = getattr(self, "walk_" + op, None)
        if fn is not None:
            return fn
        plain = self.TABLE.get(op)
        if plain is not None:
            return lambda n, *a: plain(*a)
        raise UnsupportedOperatorError(self.name, op)

    def children(self, node: Node) -> tuple[Node, ...]:
        return node.args

    def walk(self, root: Node):
        memo = self.memo
        if root in memo:
            return memo[root]
        stack = [(root, False)]
        children = self.children
        while stack:
            node, ready = stack.pop()
            if node in memo:
                continue
            kids = children(node)
            if ready or not kids:
                memo[node] = self.handler(node.op)(node, *(memo[a] for a in kids))
            else:
                stack.append((node, True))
                stack.extend((a, False) for a in kids if a not in memo)
        return memo[root]


def iter_nodes(root: Node, seen: set[Node] | None = None) -> Iterator[Node]:
    """Every distinct node under root (pre-order, each once); nodes already in `seen` (a set
    shared across calls) and what lies under them are skipped."""
    seen = set() if seen is None else seen
    stack = [root]
    while stack:
        n = stack.pop()
        if n in seen:
            continue
        seen.add(n)
        yield n
        stack.extend(n.args)


def post_order(roots, done: set[Node] | None = None) -> list[Node]:
    """Every distinct node under the roots, children before parents; nodes already in
    `done` (a set shared across calls) and what lies under them are left out."""
    out: list[Node] = []
    done = set() if done is None else done
    stack = [(r, False) for r in reversed(list(roots))]
    while stack:
        n, ready = stack.pop()
        if n in done:
            continue
        if ready or not n.args:
            done.add(n)
            out.append(n)
        else:
            stack.append((n, True))
            stack.extend((a, False) for a in reversed(n.args) if a not in done)
    return out


def depth(root: Node) -> int:
    """The longest path from root to a leaf."""
    d: dict[Node, int] = {}
    for n in post_order([root]):
        d[n] = 1 + max((d[a] for a in n.args), default=0)
    return d[root]


def variables(root: Node) -> frozenset[str]:
    """Names of the state variables a node reads."""
    return frozenset(n.value for n in iter_nodes(root) if n.op == "var")


def parameters(root: Node) -> frozenset[str]:
    return frozenset(n.value for n in iter_nodes(root) if n.op == "param")


def substitute(root: Node, mapping: dict[Node, Node]) -> Node:
    """root with every node in mapping replaced (iteratively, sharing kept)."""
    out: dict[Node, Node] = {}
    for n in post_order([root]):
        if n in mapping:
            out[n] = mapping[n]
        elif n.args:
            args = tuple(out[a] for a in n.args)
            out[n] = n if args == n.args else Node(n.op, args, n.value, n.type)
        else:
            out[n] = n
    return out[root]
