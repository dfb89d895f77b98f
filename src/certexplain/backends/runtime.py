"""Runtime evaluator: IR -> generated straight-line Python (the per-tick hot path).

The generated code is built from the checked IR (names are mangled to locals, numbers
are printed with repr, which round-trips float64 exactly); spec text never reaches it.
"""
from __future__ import annotations

import math
from typing import Callable

from ..ir import Node, Walker, iter_nodes, margin, variables
from ..state import is_integral, is_number

NEG_INF = float("-inf")
TINY = -5e-324                      # the margin of a strict comparison at equality
EVAL_ERRORS = (ZeroDivisionError, ValueError, OverflowError, TypeError)
_MISSING = object()


def _strict(d):
    return d if d != 0 else TINY


def _min(*a):
    """min() that propagates NaN wherever it stands (Python's min drops a NaN that is not first)."""
    r = min(a)
    return r if r == r and not any(x != x for x in a) else NAN


def _max(*a):
    r = max(a)
    return r if r == r and not any(x != x for x in a) else NAN


NAN = float("nan")


_BIN = {"add": "+", "sub": "-", "mul": "*", "div": "/", "lt": "<", "le": "<=", "gt": ">",
        "ge": ">=", "eq": "==", "ne": "!="}


class PythonCode(Walker):
    """IR -> Python expression text; variables and defines map to given local names."""
    name = "runtime"

    def __init__(self, locals_: dict[str, str], params: dict[str, object]):
        super().__init__()
        self.locals, self.params = locals_, params

    def walk_const(self, n):
        return repr(n.value)

    def walk_var(self, n):
        return self.locals[n.value]

    def walk_param(self, n):
        return repr(self.params[n.value])

    def _bin(self, n, a, b):
        return f"({a} {_BIN[n.op]} {b})"

    walk_add = walk_sub = walk_mul = walk_div = _bin
    walk_lt = walk_le = walk_gt = walk_ge = walk_eq = walk_ne = _bin

    def walk_neg(self, n, a):
        return f"(-{a})"

    def walk_pow(self, n, a):
        k = n.value
        if k == 0:
            return "1"
        if k <= 3:
            return "(" + "*".join([a] * k) + ")"
        return f"({a} ** {k})"

    def walk_abs(self, n, a):
        return f"abs({a})"

    def walk_sqrt(self, n, a):
        return f"_sqrt({a})"

    def walk_min(self, n, *a):
        return f"_min({', '.join(a)})"

    def walk_max(self, n, *a):
        return f"_max({', '.join(a)})"

    def walk_strict(self, n, a):
        return f"_strict({a})"

    def walk_and(self, n, *a):
        return "(" + " and ".join(a) + ")"

    def walk_or(self, n, *a):
        return "(" + " or ".join(a) + ")"

    def walk_not(self, n, a):
        return f"(not {a})"

    def walk_implies(self, n, a, b):
        return f"((not {a}) or {b})"

    def walk_ite(self, n, c, a, b):
        return f"({a} if {c} else {b})"


GLOBALS = {"_sqrt": math.sqrt, "_strict": _strict, "_E": EVAL_ERRORS, "_NINF": NEG_INF,
           "_INF": float("inf"), "_min": _min, "_max": _max, "_num": is_number, "_int": is_integral,
           "_M": _MISSING, "__builtins__": {"min": min, "max": max, "abs": abs, "zip": zip,
                                            "float": float, "int": int, "str": str}}


def _valid_code(var, local: str) -> str:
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
    return f"{local}.__class__ is str and {local} in _S{local[1:]}"


def _strict_nodes(root: Node) -> set[int]:
    """Nodes that evaluating root always evaluates (everything but numeric-ite branches)."""
    seen, stack = set(), [root]
    while stack:
        n = stack.pop()
        if id(n) in seen:
            continue
        seen.add(id(n))
        stack.extend(n.args[:1] if n.op == "ite" else n.args)
    return seen


def compile_envelope(spec) -> tuple[Callable, tuple[str, ...], str]:
    """Generate `evaluate(state) -> (margins tuple, bad variable names or None)`.

    A bad reading (missing, wrong type, NaN, out of range) makes every constraint that reads
    it -inf (violated); so does a constraint whose evaluation fails (division by zero,
    sqrt of a negative) or overflows to a non-finite margin (NaN never slips through)."""
    names = list(spec.variables)
    vlocal = {name: f"v{i}" for i, name in enumerate(names)}
    margins = {cid: margin(c.holds) for cid, c in spec.constraints.items()}
    strict = {cid: _strict_nodes(m) for cid, m in margins.items()}
    alln = {cid: {id(x) for x in iter_nodes(m)} for cid, m in margins.items()}
    hoist = [name for name, node in spec.defines.items()
             if any(id(node) in alln[c] for c in margins)
             and all(id(node) in strict[c] for c in margins if id(node) in alln[c])]
    params = {p.name: p.value for p in spec.parameters.values()}
    lines = ["def evaluate(s):", "    g = s.get"]
    for name in names:
        v = vlocal[name]
        lines.append(f"    {v} = g({name!r}, _M)")
        lines.append(f"    ok{v[1:]} = {_valid_code(spec.variables[name], v)}")
    oks = [f"ok{i}" for i in range(len(names))]
    lines.append(f"    bad = None if ({' and '.join(oks)}) else "
                 f"[n for n, k in zip({tuple(names)!r}, ({', '.join(oks)},)) if not k]")
    code = PythonCode(dict(vlocal), params)
    dlocal, dflags = {}, {}
    for j, name in enumerate(hoist):
        node = spec.defines[name]
        deps = [f"ok{names.index(v)}" for v in sorted(variables(node))]
        deps += [dflags[d] for d in dflags if id(spec.defines[d]) in {id(x) for x in iter_nodes(node)}]
        text = code.walk(node)
        dl, df = f"d{j}", f"dk{j}"
        lines += [f"    if {' and '.join(deps) or 'True'}:", "        try:",
                  f"            {dl} = {text}", f"            {df} = True",
                  "        except _E:", f"            {df} = False",
                  "    else:", f"        {df} = False"]
        code.memo[id(node)] = dl
        dlocal[name], dflags[name] = dl, df
    outs = []
    for k, (cid, m) in enumerate(margins.items()):
        c = spec.constraints[cid]
        deps = [f"ok{names.index(v)}" for v in sorted(c.variables)]
        deps += [dflags[d] for d in hoist if id(spec.defines[d]) in alln[cid]]
        text = code.walk(m)
        lines += [f"    if {' and '.join(deps) or 'True'}:", "        try:",
                  f"            m{k} = {text}", "        except _E:", f"            m{k} = _NINF",
                  f"        if not -_INF < m{k} < _INF:", f"            m{k} = _NINF",
                  "    else:", f"        m{k} = _NINF"]
        outs.append(f"m{k}")
    lines.append(f"    return ({', '.join(outs)}{',' if len(outs) == 1 else ''}), bad")
    source = "\n".join(lines)
    ns = dict(GLOBALS)
    for i, name in enumerate(names):
        if spec.variables[name].type.kind == "enum":
            ns[f"_S{i}"] = frozenset(spec.variables[name].type.values)
    exec(compile(source, f"<certexplain:{spec.id}>", "exec"), ns)
    return ns["evaluate"], tuple(margins), source


def compile_expr(node: Node, spec) -> Callable[[dict], object]:
    """A single expression as a function of a (valid) state dict; for tests and templates."""
    names = sorted(variables(node))
    loc = {n: f"v{i}" for i, n in enumerate(names)}
    text = PythonCode(loc, {p.name: p.value for p in spec.parameters.values()}).walk(node)
    src = "def f(s):\n" + "".join(f"    {loc[n]} = s[{n!r}]\n" for n in names) + f"    return {text}\n"
    ns = dict(GLOBALS)
    exec(compile(src, "<certexplain:expr>", "exec"), ns)
    return ns["f"]

