"""Time: `held_for`, `within`, `earlier`, `rate` and `previous_decision` lowered to ordinary IR
over the controller's memory (docs/time.md).

Each operator instance (hash-consed: the same `held_for(C, T)` in two constraints, or in a
constraint and a claim, is one instance) gets a few memory cells, O(1) per operator:

  held_for(C, T)  run (C held at the last tick), start (when that run began), tainted (an
                  unknown tick came just before it), unknown (C was unknown at the last tick)
  within(C, T)    seen / last (the last tick C held), unknown / last_unknown (the last tick
                  C could not be read), pending (the last tick's time was unusable)
  earlier(C, T)   the same cells as within: C at an earlier tick in [t - T, t), i.e. within
                  without the tick itself (what the memory says before this tick's update)
  rate(x)         valid, value, time (the last usable sample)
  the clock       started, last (the last time that advanced)
  previous_decision

The rewrite turns each operator into IR over the tick's readings, its time `t`, the flag
`~okt` (the tick's time is usable: a valid reading, and the interval since the last tick in
[time] dt) and the memory cells (`memory.<cell>` variables). What cannot be known (the tick
time is unusable, or an unknown tick lies inside the operator's window) is a `guard` whose
condition fails: the constraint is then undefined, so violated (fail-safe), whichever way the
operator is used. `update` gives each cell's next value as IR over the memory, `t`, the
status of each operator's argument at this tick (`~kt.k` known true, `~ku.k` unknown; for
rate `~x.k` and `~xk.k`) and the decision: the runtime generates its memory update from it,
and the prover unrolls it as the transition relation. Nothing here evaluates anything."""
from __future__ import annotations

from dataclasses import dataclass, field

from ..nodes import (BOOL, FALSE, REAL, TRUE, Node, cmp, conj, const, disj, implies, ite, neg_bool,
                     var)
from ..types import Type
from ..walk import iter_nodes, post_order, substitute
from .prepare import Prepare, fold_value

OPS = ("held_for", "within", "earlier", "rate")
WINDOWS = ("within", "earlier")           # the operators that remember when C last held
PREVIOUS = "previous_decision"
T_MAX = 1e12                  # |t| beyond this (about 31,700 years) is a bad reading of t
JITTER = 1e-6                 # a tick interval may miss [time] dt by this relative amount
TIME = "t"
OKT = "~okt"
OK_T = "~ok.t"
MEMORY = "memory."
_ZERO = const(0.0)
_ONE = const(1.0)


def uses_time(node: Node, memo: dict[Node, bool] | None = None) -> bool:
    """Whether an expression reads the state over time. `memo` (shared across calls) keeps
    the answer for every subterm, so many expressions over shared definitions cost one walk."""
    memo = {} if memo is None else memo
    stack = [(node, False)]
    while stack:
        n, ready = stack.pop()
        if n in memo:
            continue
        if ready or not n.args:
            memo[n] = n.op in OPS or (n.op == "var" and n.value == PREVIOUS) or \
                any(memo[a] for a in n.args)
        else:
            stack.append((n, True))
            stack.extend((a, False) for a in n.args if a not in memo)
    return memo[node]


def durations(node: Node, params: dict) -> list[tuple[Node, float | None]]:
    """(operator, its duration T in seconds, None where it is not a number) for every
    held_for / within under node."""
    prep = Prepare(params, fold=True)
    out = []
    for n in iter_nodes(node):
        if n.op == "held_for" or n.op in WINDOWS:
            d = prep(n.args[1])
            out.append((n, float(d.value) if d.op == "const" and d.type.numeric else None))
    return out


@dataclass(frozen=True)
class Cell:
    """One memory cell: `memory.<name>` in the IR, its type, and its value before any tick."""
    name: str
    type: Type
    initial: object

    @property
    def node(self) -> Node:
        return var(MEMORY + self.name, self.type)


@dataclass
class Operator:
    """One temporal operator instance and its cells."""
    kind: str
    index: int
    node: Node                      # the operator as parsed
    arg: Node                       # its argument (C or x), as parsed
    duration: Node | None           # T, as parsed (a number or parameters)
    cells: dict[str, Cell]
    claim_only: bool = False        # read only by [[properties]]: the controller keeps no memory
    value: Node | None = None       # the rewrite (ordinary IR)
    argument: Node | None = None    # the rewritten argument

    @property
    def label(self) -> str:
        return f"{self.kind}{self.index}"

    def cell(self, name: str) -> Node:
        return self.cells[name].node

    def status(self, what: str) -> Node:
        """The argument's status at this tick: kt (known to hold), ku (unknown), x (value),
        xk (value known)."""
        t = REAL if what == "x" else BOOL
        return var(f"~{what}.{self.index}", t)


def _fields(kind: str) -> list[tuple[str, Type, object]]:
    if kind == "held_for":
        return [("run", BOOL, False), ("start", REAL, 0.0), ("tainted", BOOL, False),
                ("unknown", BOOL, False)]
    if kind in WINDOWS:
        return [("seen", BOOL, False), ("last", REAL, 0.0), ("unknown", BOOL, False),
                ("last_unknown", REAL, 0.0), ("pending", BOOL, False)]
    return [("valid", BOOL, False), ("value", REAL, 0.0), ("time", REAL, 0.0)]


class Temporal:
    """The temporal lowering of one spec: operators, memory cells, rewrite and update."""

    def __init__(self, spec, behaviour_type: Type):
        self.spec = spec
        self.btype = behaviour_type
        self.dt = spec.dt or (0.0, float("inf"))
        self.lo = self.dt[0] * (1 - JITTER)
        self.hi = self.dt[1] * (1 + JITTER)
        self.t = var(TIME, REAL)
        self.okt = var(OKT, BOOL)
        self.ok_t = var(OK_T, BOOL)
        self.decision = var("decision", behaviour_type)
        self.clock = {"started": Cell("clock.started", BOOL, False),
                      "last": Cell("clock.last", REAL, 0.0)}
        self.operators: list[Operator] = []
        self._by_node: dict[Node, Operator] = {}
        self._memo: dict[Node, Node] = {}
        self.previous = None
        roots = [c.holds for c in spec.constraints.values()]
        claims = [p.claim for p in spec.properties]
        for r in roots:
            self._collect(r, claim=False)
        for r in claims:
            self._collect(r, claim=True)
        walked: set = set()
        if any(n.op == "var" and n.value == PREVIOUS
               for r in roots + claims for n in iter_nodes(r, walked)):
            self.previous = Cell(PREVIOUS, behaviour_type, spec.terminal)
        for op in self.operators:
            op.argument = self.rewrite(op.arg)
            op.value = self._value(op)

    # operators -------------------------------------------------------------------------
    def _collect(self, root: Node, claim: bool) -> None:
        for n in post_order([root]):
            if n.op in OPS:
                op = self._by_node.get(n)
                if op is None:
                    k = len(self.operators) + 1
                    cells = {f: Cell(f"{n.op}{k}.{f}", t, v) for f, t, v in _fields(n.op)}
                    op = Operator(n.op, k, n, n.args[0], n.args[1] if n.op != "rate" else None,
                                  cells, claim_only=claim)
                    self.operators.append(op)
                    self._by_node[n] = op
                elif not claim:
                    op.claim_only = False

    @property
    def controller_operators(self) -> list[Operator]:
        return [op for op in self.operators if not op.claim_only]

    def cells(self, *, claims: bool = False) -> list[Cell]:
        """The memory cells, in a fixed order: the clock, each operator's, previous_decision."""
        out = list(self.clock.values())
        for op in self.operators:
            if claims or not op.claim_only:
                out += op.cells.values()
        if self.previous is not None:
            out.append(self.previous)
        return out

    def initial(self, *, claims: bool = False) -> dict[str, object]:
        return {c.name: c.initial for c in self.cells(claims=claims)}

    def operator(self, node: Node) -> Operator | None:
        return self._by_node.get(node)

    def operators_in(self, root: Node) -> list[Operator]:
        return [self._by_node[n] for n in post_order([root]) if n in self._by_node]

    # the rewrite -----------------------------------------------------------------------
    def rewrite(self, root: Node) -> Node:
        """root with every temporal operator replaced by its IR over the memory."""
        memo = self._memo
        if root in memo:
            return memo[root]
        for n in post_order([root]):
            if n in memo:
                continue
            if n in self._by_node:
                op = self._by_node[n]
                if op.value is None:            # an argument's inner operators come first
                    op.argument = self.rewrite(op.arg)
                    op.value = self._value(op)
                memo[n] = op.value
            elif n.op == "var" and n.value == PREVIOUS:
                memo[n] = self.previous.node
            else:
                args = tuple(memo[a] for a in n.args)
                memo[n] = n if args == n.args else Node(n.op, args, n.value, n.type)
        return memo[root]

    def _value(self, op: Operator) -> Node:
        t, okt = self.t, self.okt
        c = op.argument
        if op.kind == "held_for":
            run, s, tnt, unk = (op.cell(f) for f in ("run", "start", "tainted", "unknown"))
            start = ite(run, s, t)
            el = Node("sub", (t, start), None, REAL)
            tainted = ite(run, tnt, unk)
            known = conj([okt, disj([neg_bool(c), neg_bool(tainted), cmp("ge", el, op.duration)])])
            return conj([c, cmp("ge", guard(known, el), op.duration)])
        if op.kind == "within":
            seen, last, unk, lu, pend = (op.cell(f) for f in ("seen", "last", "unknown",
                                                               "last_unknown", "pending"))
            clear = conj([neg_bool(pend), disj([neg_bool(unk), cmp(
                "gt", Node("sub", (t, lu), None, REAL), op.duration)])])
            known = conj([okt, disj([c, clear])])
            never = Node("add", (op.duration, _ONE), None, REAL)      # margin -1: never held
            age = ite(seen, Node("sub", (t, last), None, REAL), never)
            return disj([c, cmp("le", guard(known, age), op.duration)])
        if op.kind == "earlier":                # within, but the earlier ticks alone
            seen, last, unk, lu, pend = (op.cell(f) for f in ("seen", "last", "unknown",
                                                               "last_unknown", "pending"))
            clear = conj([neg_bool(pend), disj([neg_bool(unk), cmp(
                "gt", Node("sub", (t, lu), None, REAL), op.duration)])])
            never = Node("add", (op.duration, _ONE), None, REAL)
            age = ite(seen, Node("sub", (t, last), None, REAL), never)
            return cmp("le", guard(conj([okt, clear]), age), op.duration)
        valid, value, time = (op.cell(f) for f in ("valid", "value", "time"))
        x = c if c.type.kind == "real" else Node("to_real", (c,), None, REAL)
        slope = Node("div", (Node("sub", (x, value), None, REAL),
                             Node("sub", (t, time), None, REAL)), None, REAL)
        return guard(conj([okt, valid]), slope)

    # the tick's time -------------------------------------------------------------------
    def okt_ir(self) -> Node:
        """The tick's time is usable (given that t is a valid reading): the first tick, or an
        interval since the last in [dt_min, dt_max] (within JITTER), as float64 computes it."""
        started, last = self.clock["started"].node, self.clock["last"].node
        gap = Node("sub", (self.t, last), None, REAL)
        parts = [cmp("ge", gap, const(self.lo))]
        if self.hi != float("inf"):
            parts.append(cmp("le", gap, const(self.hi)))
        return disj([neg_bool(started), conj(parts)])

    # the update ------------------------------------------------------------------------
    def update(self, *, claims: bool = False) -> dict[str, Node]:
        """cell name -> its next value (IR over memory, t, ~okt, ~ok.t, argument statuses
        and `decision`)."""
        t, okt = self.t, self.okt
        started, last = self.clock["started"].node, self.clock["last"].node
        adv = conj([self.ok_t, disj([neg_bool(started), cmp("gt", t, last)])])
        out = {"clock.started": disj([started, adv]), "clock.last": ite(adv, t, last)}
        for op in self.operators:
            if op.claim_only and not claims:
                continue
            n = op.cells
            if op.kind == "held_for":
                run, s, tnt, unk = (op.cell(f) for f in ("run", "start", "tainted", "unknown"))
                kt, ku = op.status("kt"), op.status("ku")
                run2 = conj([okt, kt])
                out[n["run"].name] = run2
                out[n["start"].name] = ite(run2, ite(run, s, t), _ZERO)
                out[n["tainted"].name] = conj([run2, ite(run, tnt, unk)])
                out[n["unknown"].name] = conj([neg_bool(run2), disj([kt, ku])])
            elif op.kind in WINDOWS:
                seen, lst, unk, lu, pend = (op.cell(f) for f in ("seen", "last", "unknown",
                                                                 "last_unknown", "pending"))
                kt, ku = op.status("kt"), op.status("ku")
                rec = conj([okt, kt])
                ug = conj([okt, disj([ku, pend])])
                out[n["seen"].name] = disj([seen, rec])
                out[n["last"].name] = ite(rec, t, lst)
                out[n["unknown"].name] = disj([unk, ug])
                out[n["last_unknown"].name] = ite(ug, t, lu)
                out[n["pending"].name] = neg_bool(okt)
            else:
                x, xk = op.status("x"), op.status("xk")
                valid = conj([okt, xk])
                out[n["valid"].name] = valid
                out[n["value"].name] = ite(valid, x, _ZERO)
                out[n["time"].name] = ite(valid, t, _ZERO)
        if self.previous is not None:
            out[self.previous.name] = self.decision
        return out

    def lemmas(self, *, claims: bool = False) -> Node:
        """What every reachable memory satisfies (inductive by construction): cells read only
        when their flag is set hold canonical values otherwise, and recorded times are at
        most the clock's last time."""
        started, last = self.clock["started"].node, self.clock["last"].node
        parts = [implies(neg_bool(started), cmp("eq", last, _ZERO))]

        def stamped(flag: Node, stamp: Node) -> list[Node]:
            return [implies(flag, conj([started, cmp("le", stamp, last)])),
                    implies(neg_bool(flag), cmp("eq", stamp, _ZERO))]

        for op in self.operators:
            if op.claim_only and not claims:
                continue
            if op.kind == "held_for":
                run, s, tnt, unk = (op.cell(f) for f in ("run", "start", "tainted", "unknown"))
                parts += stamped(run, s)
                parts += [implies(neg_bool(run), neg_bool(tnt)), implies(run, neg_bool(unk))]
            elif op.kind in WINDOWS:
                parts += stamped(op.cell("seen"), op.cell("last"))
                parts += stamped(op.cell("unknown"), op.cell("last_unknown"))
            else:
                valid = op.cell("valid")
                parts += [implies(valid, conj([started, cmp("eq", op.cell("time"), last)])),
                          implies(neg_bool(valid), conj([cmp("eq", op.cell("time"), _ZERO),
                                                         cmp("eq", op.cell("value"), _ZERO)]))]
        return conj(parts)


def guard(condition: Node, value: Node) -> Node:
    """`value` where `condition` holds, undefined elsewhere (ir/passes/defined.py)."""
    if condition is TRUE:
        return value
    return Node("guard", (condition, value), None, value.type)


def instantiate(root: Node, values: dict[str, object]) -> Node:
    """root with the named variables fixed to constants. Numbers are computed as float64
    computes them; a guard's condition is decided where it can be (a guard that holds is
    its value). Conditions outside guards keep their structure, so that every margin is
    the one the controller computes with the same values in its memory."""
    mapping = {}
    for n in iter_nodes(root):
        if n.op == "var" and n.value in values:
            v = values[n.value]
            mapping[n] = const(float(v) if n.type.kind == "real" else v, n.type)
    sub = substitute(root, mapping)
    decided: dict[Node, Node] = {}
    out: dict[Node, Node] = {}
    for n in post_order([sub]):
        args = tuple(out[a] for a in n.args)
        if n.op == "guard":
            out[n] = guard(_decide(n.args[0], decided), args[1])
        elif n.op == "ite" and args[0].op == "const" and n.type.numeric:
            out[n] = args[1] if args[0].value else args[2]
        elif n.type.numeric and args and all(a.op == "const" for a in args):
            v = fold_value(n.op, [a.value for a in args])
            out[n] = n if v is None else const(float(v) if n.type.kind == "real" else v, n.type)
        else:
            out[n] = n if args == n.args else Node(n.op, args, n.value, n.type)
    return out[sub]


def _decide(root: Node, memo: dict) -> Node:
    """A condition with every decidable part decided (constants folded, logic simplified)."""
    for n in post_order([root]):
        if n in memo:
            continue
        args = tuple(memo[a] for a in n.args)
        memo[n] = _simplify(n, args)
    return memo[root]


def _simplify(n: Node, args: tuple[Node, ...]) -> Node:
    op = n.op
    if op == "and":
        return conj(args)
    if op == "or":
        return disj(args)
    if op == "not":
        return neg_bool(args[0])
    if op == "implies":
        return implies(*args)
    if op == "ite":
        return ite(*args)
    if op == "guard":
        return guard(*args)
    if args and all(a.op == "const" for a in args) and op not in OPS:
        if op in ("eq", "ne") and not args[0].type.numeric:
            return TRUE if (args[0].value == args[1].value) == (op == "eq") else FALSE
        v = fold_value(op, [a.value for a in args])
        if isinstance(v, bool):
            return TRUE if v else FALSE
        if v is not None and n.type.numeric:
            return const(float(v) if n.type.kind == "real" else v, n.type)
    return n if args == n.args else Node(op, args, n.value, n.type)


__all__ = ["Temporal", "Operator", "Cell", "uses_time", "durations", "guard", "instantiate",
           "OPS", "WINDOWS", "PREVIOUS", "TIME", "OKT", "OK_T", "MEMORY", "T_MAX", "JITTER"]
