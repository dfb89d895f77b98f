"""One iterative, memoising post-order walker; backends are tables of handlers."""
from __future__ import annotations

from typing import Callable

from .nodes import Node


class UnsupportedOperatorError(Exception):
    def __init__(self, backend: str, op: str):
        super().__init__(f"backend {backend!r} has no handler for operator {op!r}")


def fold(fn: Callable) -> Callable:
    """A handler for an n-ary op from a binary function: fn(fn(a, b), c) ..."""
    def go(self, n, *args):
        out = args[0]
        for a in args[1:]:
            out = fn(out, a)
        return out
    return go


class Walker:
    """Subclasses map op -> handler(node, *arg_results) in `handlers` (or define walk_<op>)."""
    name = "walker"

    def __init__(self) -> None:
        self.memo: dict[int, object] = {}
        self._keep: list[Node] = []      # keeps memoised nodes alive so ids stay unique

    def handler(self, op: str) -> Callable:
        fn = getattr(self, "walk_" + op, None)
        if fn is None:
            raise UnsupportedOperatorError(self.name, op)
        return fn

    def walk(self, root: Node):
        memo = self.memo
        if id(root) in memo:
            return memo[id(root)]
        stack = [(root, False)]
        while stack:
            node, ready = stack.pop()
            if id(node) in memo:
                continue
            if ready or not node.args:
                memo[id(node)] = self.handler(node.op)(node, *(memo[id(a)] for a in node.args))
                self._keep.append(node)
            else:
                stack.append((node, True))
                stack.extend((a, False) for a in node.args if id(a) not in memo)
        return memo[id(root)]


def iter_nodes(root: Node):
    """Every distinct node under root (pre-order, each once)."""
    seen: set[int] = set()
    stack = [root]
    while stack:
        n = stack.pop()
        if id(n) in seen:
            continue
        seen.add(id(n))
        yield n
        stack.extend(n.args)


def variables(root: Node) -> frozenset[str]:
    """Names of the state variables a node reads (after definitions are inlined)."""
    return frozenset(n.value for n in iter_nodes(root) if n.op == "var")


def parameters(root: Node) -> frozenset[str]:
    return frozenset(n.value for n in iter_nodes(root) if n.op == "param")
