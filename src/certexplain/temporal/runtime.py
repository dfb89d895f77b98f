"""The controller's tick as generated straight-line Python, from the tick spec's IR (the
runtime backend's code generator, with the time and the memory cells as locals).

`step(s, M) -> (margins, bad, okt, M')`: `s` the state (readings and `t`), `M` the memory
tuple (`cells` order, previous_decision last when the spec reads it); margins as the
runtime computes them (a bad reading makes every constraint that reads it -inf, and an
unusable `t` every constraint that reads the time); `bad` the names of unusable readings
(`t` among them) or None; `okt` whether the tick's time is usable; `M'` the next memory
without previous_decision (the caller appends the decision it takes).

The monitor variant (`claims`) takes the decision and the candidate too, also returns each
claim's verdict (None where a reading it needs is unusable) and keeps the memory of the
claims' own operators: it replays counterexample runs exactly as the controller runs.

The fast variant (`chain`, the code of one candidate's fallback chain) is the controller's
whole tick for the common case, `tick(s, M) -> (margins, okt, M', behaviour, active,
binding)` with M' the full next memory; it returns None, to leave the tick to the step above
and the controller's general path, unless every reading and `t` is valid and of a plain
Python type (no numpy scalar, nothing to convert). It reads only memory the controller
itself keeps (in its cells' declared ranges), so a value whose interval enclosure cannot
overflow needs no finiteness check there."""
from __future__ import annotations

from ..backends.runtime import (GLOBALS, MemberReaders, _Codegen, _guard, _member_deps, _shared,
                                _strict_nodes, _valid_code)
from ..ir import Node, variables
from ..ir.parse import may_be_infinite
from ..ir.passes import Lowering
from ..ir.passes.intervals import may_overflow
from ..ir.passes.temporal import MEMORY, OKT, OK_T, PREVIOUS, TIME, T_MAX


def compile_step(model, lowering: Lowering | None = None, *, claims: tuple = (), chain=None):
    """(step function, its source); see the module doc. `chain(result) -> lines`: the body
    of a fallback chain over the margins `m0, m1, ...` (Envelope.chain_code)."""
    spec = model.tick
    low = lowering or Lowering(spec, "exact")
    temporal = model.lowering
    monitor = bool(claims)
    fast = chain is not None
    readings = list(model.spec.variables)
    cells = temporal.cells(claims=monitor)
    ops = [op for op in temporal.operators if monitor or not op.claim_only]
    loc: dict[str, str] = {r: f"v{i}" for i, r in enumerate(readings)}
    ok: dict[str, str] = {r: f"ok{i}" for i, r in enumerate(readings)}
    loc[TIME], ok[TIME] = "vt", "okT"
    loc[OKT], loc[OK_T] = "okt", "okT"
    for j, c in enumerate(cells):
        loc[MEMORY + c.name] = f"c{j}"
    for op in ops:
        for what in ("kt", "ku", "x", "xk"):
            loc[op.status(what).value] = f"{what}{op.index}"
    loc["decision"], loc["candidate"] = "dec", "cand"
    members = MemberReaders(spec, ok)                    # as the runtime reads them
    gen = _Codegen(loc, _guard(low), lazy=False, columns=members.columns, sizes=members.sizes)
    lines = gen.lines
    lines += ["def tick(s, M):" if fast else "def step(s, M, dec=None, cand=None):", "    g = s.get"]
    valid = _plain_code if fast else _valid_code
    for i, r in enumerate(readings):
        lines.append(f"    v{i} = g({r!r}, _M)")
        lines.append(f"    ok{i} = {valid(spec.variables[r], f'v{i}', f'_S{i}')}")
    lines += members.lines()
    number = "(vt.__class__ is float or vt.__class__ is int)" if fast else \
        "(vt.__class__ is float or vt.__class__ is int or _num(vt))"
    lines += ["    vt = g('t', _M)", f"    okT = {number} and {-T_MAX!r} <= vt <= {T_MAX!r}"]
    oks = [ok[r] for r in readings] + [ok[n] for n in members.names] + ["okT"]
    names = tuple(readings) + tuple(members.names) + ("t",)
    if fast:                                    # every reading valid: no flag to test below
        lines += [f"    if not ({' and '.join(oks)}):", "        return None"]
    else:
        lines += ["    if not okT:", "        vt = 0.0",
                  f"    bad = None if ({' and '.join(oks)}) else "
                  f"[n for n, k in zip({names!r}, ({', '.join(oks)},)) if not k]"]
    if cells:
        lines.append(f"    {', '.join(f'c{j}' for j in range(len(cells)))}, = M")
    if fast:
        name = gen.value(low.prepare(temporal.okt_ir()), {}, "    ")
        lines.append(f"    okt = {name}")
    else:
        lines.append("    if okT:")
        name = gen.value(low.prepare(temporal.okt_ir()), {}, "        ")
        lines += [f"        okt = {name}", "    else:", "        okt = False"]

    def deps(node: Node) -> list[str]:
        return [] if fast else [ok[v] for v in sorted(variables(node)) if v in ok] + _member_deps(node, ok)

    margins = {cid: low.margin(c.holds) for cid, c in spec.constraints.items()}
    hidden: dict[str, Node] = {}
    for op in ops:
        if op.kind == "rate":
            hidden[f"~x{op.index}"] = low.prepare(op.argument)
        else:
            hidden[f"~a{op.index}"] = low.margin(op.argument)
    before = {k: v for k, v in hidden.items() if not _reads_decision(v)}
    after = {k: v for k, v in hidden.items() if k not in before}
    shared = _shared({**margins, **before}) if before or margins else []
    avail: dict[Node, str] = {}
    flags: dict[Node, str] = {}
    for j, node in enumerate(shared):
        dd = deps(node) + [flags[h] for h in shared[:j] if h in _strict_nodes(node)]
        lines += [f"    if {' and '.join(dd) or 'True'}:", "        try:"]
        inner = dict(avail)
        nm = gen.value(node, inner, "            ")
        lines += [f"            h{j} = True", "        except _E:", f"            h{j} = False",
                  "    else:", f"        h{j} = False"]
        avail[node] = nm
        flags[node] = f"h{j}"

    done: dict[tuple, str] = {}
    enclosure = low.intervals.walk

    def emit(target: str, node: Node, fail: str, finite: bool, use_shared: bool = True) -> None:
        key = (node, fail, finite, use_shared)
        if key in done:                          # the same code: the same value
            lines.append(f"    {target} = {done[key]}")
            return
        done[key] = target
        if fast:            # memory the controller keeps lies in its cells' declared ranges
            finite = finite and may_overflow(enclosure(node))
        strict = _strict_nodes(node)
        dd = deps(node) + ([flags[h] for h in shared if h in strict] if use_shared else [])
        lines.extend([f"    if {' and '.join(dd) or 'True'}:", "        try:"])
        pool = {h: avail[h] for h in shared if h in strict} if use_shared else {}
        nm = gen.value(node, pool, "            ")
        lines.extend([f"            {target} = {nm}", "        except _E:", f"            {target} = {fail}"])
        if finite:                        # an empty all() / min() over members is +inf: it holds
            top = "<=" if may_be_infinite(node) else "<"
            lines.extend([f"        if not -_INF < {target} {top} _INF:", f"            {target} = {fail}"])
        lines.extend(["    else:", f"        {target} = {fail}"])

    outs = []
    for k, (cid, m) in enumerate(margins.items()):
        emit(f"m{k}", m, "_NINF", True)
        outs.append(f"m{k}")

    def statuses(items: dict[str, Node], use_shared: bool) -> None:
        for key, node in items.items():
            i = key[2:]
            if key.startswith("~x"):
                emit(f"x{i}", node, "_NAN", True, use_shared)
                lines.extend([f"    xk{i} = x{i} == x{i}", f"    if not xk{i}:", f"        x{i} = 0.0"])
            else:
                emit(f"a{i}", node, "_NINF", True, use_shared)
                lines.extend([f"    kt{i} = a{i} >= 0", f"    ku{i} = a{i} == _NINF"])

    statuses(before, True)
    if monitor:
        statuses(after, False)
    update = temporal.update(claims=monitor)
    nxt = _next_memory(gen, low, cells, update)
    tail = f"({', '.join(outs)}{',' if len(outs) == 1 else ''}), bad, okt, " \
           f"({', '.join(nxt)}{',' if len(nxt) == 1 else ''})"
    if fast:
        assert tuple(spec.constraints) == tuple(model.spec.constraints)
        then = nxt if temporal.previous is None else nxt + ["{}"]
        memory = f"({', '.join(then)}{',' if len(then) == 1 else ''})"
        lines.append(f"    m = ({', '.join(outs)}{',' if len(outs) == 1 else ''})")
        lines += chain(lambda b, a, bi: f"m, okt, {memory.replace('{}', b)}, {b}, {a}, {bi}")
        tail = None
    if monitor:
        verdicts = []
        lazy = _Codegen(loc, _guard(low), lazy=True)
        lazy.count = gen.count + 1000
        for q, claim in enumerate(claims):
            dd = deps(claim)
            lazy.lines = []
            nm = lazy.value(claim, {}, "            ")
            lines += [f"    if {' and '.join(dd) or 'True'}:", "        try:"] + lazy.lines
            lines += [f"            q{q} = True if {nm} else False", "        except _E:", f"            q{q} = False",
                      "    else:", f"        q{q} = None"]
            verdicts.append(f"q{q}")
        tail += f", ({', '.join(verdicts)}{',' if len(verdicts) == 1 else ''})"
    if tail is not None:
        lines.append(f"    return {tail}")
    source = "\n".join(lines)
    ns = dict(GLOBALS)
    ns["_NAN"] = float("nan")
    ns["_pick"] = lambda m, idx: tuple(spec_ids[i] for i in idx if not m[i] >= 0)
    spec_ids = tuple(spec.constraints)
    for i, r in enumerate(readings):
        if spec.variables[r].type.kind == "enum":
            ns[f"_S{i}"] = frozenset(spec.variables[r].type.values)
    members.install(ns)
    exec(compile(source, f"<certexplain-tick:{model.spec.id}>", "exec"), ns)
    return ns["tick" if fast else "step"], source


def _plain_code(var, local: str, enum_set: str) -> str:
    """A valid reading of a plain Python type (the fast tick's test; numpy scalars and the
    like go to the general path, which converts them)."""
    kind = var.type.kind
    if kind == "real":
        lo, hi = var.range
        return (f"({local}.__class__ is float or {local}.__class__ is int) "
                f"and {float(lo)!r} <= {local} <= {float(hi)!r}")
    if kind == "int":
        lo, hi = var.range
        return (f"({local}.__class__ is int or {local}.__class__ is float and _int({local})) "
                f"and {int(lo)!r} <= {local} <= {int(hi)!r}")
    return _valid_code(var, local, enum_set)


def compile_update(model, lowering: Lowering | None = None):
    """`update(s, M, okt, statuses) -> M'` (without previous_decision): the memory update of
    the controller's step with the arguments' statuses given rather than computed - one
    (kt, ku) pair per held_for / within and one (x, xk) per rate, in operator order. The
    robust controller (temporal/boxes.py) computes them over the readings' boxes."""
    spec = model.tick
    low = lowering or Lowering(spec, "exact")
    temporal = model.lowering
    cells = temporal.cells()
    ops = [op for op in temporal.operators if not op.claim_only]
    loc: dict[str, str] = {TIME: "vt", OKT: "okt", OK_T: "okT"}
    for j, c in enumerate(cells):
        loc[MEMORY + c.name] = f"c{j}"
    names = []
    for op in ops:
        pair = ("x", "xk") if op.kind == "rate" else ("kt", "ku")
        for what in pair:
            loc[op.status(what).value] = f"{what}{op.index}"
            names.append(f"{what}{op.index}")
    gen = _Codegen(loc, _guard(low), lazy=False)
    lines = gen.lines
    lines += _time_head("update(s, M, okt, S)", cells, "vt = 0.0")
    if names:
        lines.append(f"    {', '.join(names)}, = S")
    update = temporal.update()
    nxt = _next_memory(gen, low, cells, update)
    lines.append(f"    return ({', '.join(nxt)}{',' if len(nxt) == 1 else ''})")
    source = "\n".join(lines)
    ns = dict(GLOBALS)
    exec(compile(source, f"<certexplain-update:{model.spec.id}>", "exec"), ns)
    return ns["update"], source


def compile_okt(model, lowering: Lowering | None = None):
    """`okt(s, M) -> (okt, okT)`: whether the tick's time is usable (okt: the interval since
    the last tick lies in [time] dt, as the step computes it) and whether `t` is a usable
    reading at all (okT). The robust tick needs only this of the exact step."""
    spec = model.tick
    low = lowering or Lowering(spec, "exact")
    temporal = model.lowering
    cells = temporal.cells()
    loc: dict[str, str] = {TIME: "vt", OKT: "okt", OK_T: "okT"}
    for j, c in enumerate(cells):
        loc[MEMORY + c.name] = f"c{j}"
    gen = _Codegen(loc, _guard(low), lazy=False)
    lines = gen.lines
    lines += _time_head("okt(s, M)", cells, "return False, False")
    name = gen.value(low.prepare(temporal.okt_ir()), {}, "    ")
    lines.append(f"    return {name}, True")
    source = "\n".join(lines)
    ns = dict(GLOBALS)
    exec(compile(source, f"<certexplain-okt:{model.spec.id}>", "exec"), ns)
    return ns["okt"], source


def _time_head(signature: str, cells, unusable: str) -> list[str]:
    """The head of a generated function over one tick's time and memory: `t` read and
    checked (okT), `unusable` run where it is not, the memory tuple M unpacked into c<j>."""
    out = [f"def {signature}:", "    vt = s.get('t', _M)",
           f"    okT = (vt.__class__ is float or vt.__class__ is int or _num(vt)) "
           f"and {-T_MAX!r} <= vt <= {T_MAX!r}",
           "    if not okT:", f"        {unusable}"]
    if cells:
        out.append(f"    {', '.join(f'c{j}' for j in range(len(cells)))}, = M")
    return out


def _next_memory(gen: _Codegen, low: Lowering, cells, update: dict) -> list[str]:
    """Emit each cell's next value (previous_decision left to the caller); their locals."""
    nxt = []
    pool: dict[Node, str] = {}
    for j, c in enumerate(cells):
        if c.name == PREVIOUS:
            continue
        nm = gen.value(low.prepare(update[c.name]), pool, "    ")
        gen.lines.append(f"    n{j} = {nm}")
        nxt.append(f"n{j}")
    return nxt


def _reads_decision(node: Node) -> bool:
    vs = variables(node)
    return "decision" in vs or "candidate" in vs


__all__ = ["compile_step", "compile_update"]
