"""SMT-LIB2 text backend: lowered IR -> solver-neutral text that z3 and cvc5 both parse.

Pure translation (the same lowered IR the z3 backend translates): reals are exact
rationals, enums are datatypes with one constructor per value (named by index, so any
value text is safe), auxiliaries are declared constants, and every subterm shared in the
DAG becomes one `define-fun`, so the text grows with the number of distinct
subexpressions, never with their repetitions."""
from __future__ import annotations

from fractions import Fraction

from ..ir import Node
from ..ir.passes import Lowered
from ..ir.passes.intervals import MAXF
from ..ir.walk import post_order


def sym(name: str) -> str:
    """A quoted symbol; names with | or \\ (which SMT-LIB cannot quote) are escaped."""
    if "|" in name or "\\" in name:
        name = name.replace("\\", "\\x5c").replace("|", "\\x7c")
    return f"|{name}|"


def rational(value) -> str:
    f = Fraction(value)
    num = f"(- {abs(f.numerator)}.0)" if f.numerator < 0 else f"{f.numerator}.0"
    return num if f.denominator == 1 else f"(/ {num} {f.denominator}.0)"


def integer(value: int) -> str:
    return f"(- {abs(value)})" if value < 0 else str(value)


def _chain(op: str, args) -> str:
    return f"({op} {' '.join(args)})"


def _minmax(cmp: str, args) -> str:
    out = args[0]
    for b in args[1:]:
        out = f"(ite ({cmp} {out} {b}) {out} {b})"
    return out


_MAXF = rational(MAXF)
TABLE = {
    "add": lambda a, b: f"(+ {a} {b})", "sub": lambda a, b: f"(- {a} {b})",
    "mul": lambda a, b: f"(* {a} {b})", "div": lambda a, b: f"(/ {a} {b})",
    "neg": lambda a: f"(- {a})", "to_real": lambda a: f"(to_real {a})",
    "strict": lambda a: f"(ite (= {a} 0.0) {rational(-5e-324)} {a})",
    "finite": lambda a: f"(and (<= (- {_MAXF}) {a}) (<= {a} {_MAXF}))",
    "lt": lambda a, b: f"(< {a} {b})", "le": lambda a, b: f"(<= {a} {b})",
    "gt": lambda a, b: f"(> {a} {b})", "ge": lambda a, b: f"(>= {a} {b})",
    "eq": lambda a, b: f"(= {a} {b})", "ne": lambda a, b: f"(not (= {a} {b}))",
    "not": lambda a: f"(not {a})", "implies": lambda a, b: f"(=> {a} {b})",
    "ite": lambda c, a, b: f"(ite {c} {a} {b})",
    "and": lambda *a: _chain("and", a), "or": lambda *a: _chain("or", a),
    "min": lambda *a: _minmax("<=", a), "max": lambda *a: _minmax(">=", a),
}


class Script:
    """Builds one SMT-LIB2 script from lowered assertions (sides first, then bodies)."""

    def __init__(self, spec, *, logic: str = "ALL", comment: str = ""):
        self.spec, self.logic, self.comment = spec, logic, comment
        self.sorts: dict[tuple, str] = {}
        self.asserts: list[Node] = []
        self.named: list[tuple[str, Node]] = []
        self.declared: dict[str, str] = {}
        self.definitions: list[str] = []

    def sort_of(self, t) -> str:
        if t.kind in ("real", "int", "bool"):
            return {"real": "Real", "int": "Int", "bool": "Bool"}[t.kind]
        key = (t.name, t.values)
        if key not in self.sorts:
            self.sorts[key] = sym(f"enum:{t.name}")
        return self.sorts[key]

    def ctor(self, t, value: str) -> str:
        """Constructors are named by the value's index (any value text is safe)."""
        self.sort_of(t)
        return sym(f"{t.name}!{t.values.index(value)}")

    def add(self, *items: Lowered | Node) -> None:
        for it in items:
            if isinstance(it, Lowered):
                self.asserts += [*it.side, it.body]
            else:
                self.asserts.append(it)

    def name(self, symbol: str, item: Lowered) -> None:
        """A named definition `(define-fun |symbol| () Sort body)`; its auxiliaries' side
        conditions are asserted (they constrain only the auxiliaries)."""
        self.asserts += list(item.side)
        self.named.append((symbol, item.body))

    def define(self, text: str) -> None:
        """A hand-written definition (e.g. a function over behaviours) placed before the
        assertions."""
        self.definitions.append(text)

    def declare(self, name: str, t) -> None:
        """Declare a constant even if no assertion mentions it."""
        self.declared[sym(name)] = f"(declare-const {sym(name)} {self.sort_of(t)})"

    def text(self) -> str:
        asserts = list(dict.fromkeys(self.asserts))
        order = post_order(asserts + [n for _, n in self.named])
        parents: dict[Node, int] = {}
        for n in order:
            for a in dict.fromkeys(n.args):
                parents[a] = parents.get(a, 0) + 1
        roots = set(asserts) | {n for _, n in self.named}
        names: dict[Node, str] = {}
        defs: list[str] = []
        decls: dict[str, str] = dict(self.declared)
        for n in order:
            if not n.args:
                names[n] = self.leaf(n, decls)
                if n.op == "const" and len(names[n]) > 40 and parents.get(n, 0) >= 2:
                    k = f"|c!{len(defs) + 1}|"
                    defs.append(f"(define-fun {k} () {self.sort_of(n.type)} {names[n]})")
                    names[n] = k
                continue
            if n.op == "abs":
                a, zero = names[n.args[0]], "0" if n.type.kind == "int" else "0.0"
                t = f"(ite (>= {a} {zero}) {a} (- {a}))"
            else:
                fn = TABLE.get(n.op)
                if fn is None:
                    raise NotImplementedError(f"smtlib backend has no translation for {n.op!r}")
                t = fn(*(names[a] for a in n.args))
            if parents.get(n, 0) >= 2 and n not in roots:
                k = f"|t!{len(defs) + 1}|"
                defs.append(f"(define-fun {k} () {self.sort_of(n.type)} {t})")
                t = k
            names[n] = t
        lines = [f"; {line}" for line in self.comment.splitlines()] if self.comment else []
        lines.append(f"(set-logic {self.logic})")
        for (tname, values), sname in self.sorts.items():
            ctors = " ".join(f"({sym(f'{tname}!{i}')})" for i in range(len(values)))
            lines.append(f"(declare-datatypes (({sname} 0)) (({ctors})))")
        lines += [decls[k] for k in sorted(decls, key=self._decl_order)]
        lines += self.definitions + defs
        lines += [f"(define-fun {sym(k)} () {self.sort_of(n.type)} {names[n]})" for k, n in self.named]
        lines += [f"(assert {names[a]})" for a in asserts]
        lines.append("(check-sat)")
        return "\n".join(lines) + "\n"

    def _decl_order(self, symbol: str):
        """State variables in spec order, then other names, then auxiliaries by number."""
        name = symbol.strip("|")
        order = self._var_order
        if name in order:
            return (0, order[name], "")
        head, _, num = name.rpartition("!")
        if num.isdigit():
            return (2, int(num), head)
        return (1, 0, name)

    @property
    def _var_order(self) -> dict[str, int]:
        return {v: i for i, v in enumerate(self.spec.variables)}

    def leaf(self, n: Node, decls: dict[str, str]) -> str:
        k = n.type.kind
        if n.op == "const":
            if k == "bool":
                return "true" if n.value else "false"
            if k == "enum":
                return self.ctor(n.type, n.value)
            if k == "int":
                return integer(n.value)
            return rational(n.value)
        if n.op in ("var", "aux"):
            s = sym(n.value)
            decls.setdefault(s, f"(declare-const {s} {self.sort_of(n.type)})")
            return s
        raise NotImplementedError(f"smtlib backend has no translation for {n.op!r}")

    def decode(self, model: dict, t, name: str):
        """A solver's model value of a declared constant as the state value of type t."""
        v = model.get(name)
        if v is None:
            return None
        if t.kind == "enum":
            name, _, index = str(v).strip("|").rpartition("!")
            if name == t.name and index.isdigit() and int(index) < len(t.values):
                return t.values[int(index)]
            return None
        if t.kind == "real":
            return Fraction(v)
        if t.kind == "int":
            return int(v)
        return bool(v)
