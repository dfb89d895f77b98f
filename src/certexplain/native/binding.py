"""The compiled controller from Python (ctypes): `env.native()` (docs/native.md).

`NativeEnvelope` has the Envelope's `decide`, `decide_batch` and `controller()` with the
same argument and result types; the decision is taken by the C. What is Python here is
the reading of a state into the C readings struct (as the runtime reads it: the same
tests of type, then the C tests value and range) and the building of the result objects
(their input errors explained by the envelope's own code)."""
from __future__ import annotations

import ctypes
import struct


from ..backends.runtime import _ids_ok, _unknown
from ..decision import BatchDecision, Decision
from ..errors import StateError
from ..robust import has_interval
from ..state import is_integral, is_number, normalize, plain, reading
from ..temporal.controller import Controller, _memory_given
from .build import build
from .generate import VERSION, Layout, source

_NINF = float("-inf")
_CT = {"real": ctypes.c_double, "int": ctypes.c_longlong, "bool": ctypes.c_int, "enum": ctypes.c_int}
_M = object()
_I64 = 2 ** 62


def structs(lay: Layout):
    """(readings, memory, decision) ctypes structures of a layout (the header's)."""
    fields = []
    for _, kind, cf in lay.readings:
        fields += [(cf, _CT[kind]), (f"{cf}_ok", ctypes.c_int)]
    for _, cf, mx, fs, _ in lay.collections:
        inner = [("n", ctypes.c_int), ("ok", ctypes.c_int)]
        for _, kind, ff in fs:
            inner += [(ff, _CT[kind] * mx), (f"{ff}_ok", ctypes.c_int * mx)]
        fields.append((cf, type(f"_{cf}", (ctypes.Structure,), {"_fields_": inner})))
    if lay.timed:
        fields += [("t", ctypes.c_double), ("t_ok", ctypes.c_int)]
    if not fields:
        fields = [("unused", ctypes.c_int)]
    readings = type("Readings", (ctypes.Structure,), {"_fields_": fields})
    mem = [(cf, _CT[kind]) for _, kind, cf in lay.cells] or [("unused", ctypes.c_int)]
    memory = type("Memory", (ctypes.Structure,), {"_fields_": mem})
    nc, nr = max(1, len(lay.constraints)), max(1, len(lay.checked))
    decision = type("NDecision", (ctypes.Structure,), {"_fields_": [
        ("behaviour", ctypes.c_int), ("candidate", ctypes.c_int), ("okt", ctypes.c_int),
        ("margin_lo", ctypes.c_double * nc), ("margin_hi", ctypes.c_double * nc),
        ("status", ctypes.c_int * nc), ("active", ctypes.c_int * nc), ("n_active", ctypes.c_int),
        ("binding", ctypes.c_int * nc), ("n_binding", ctypes.c_int), ("bad", ctypes.c_int * nr),
        ("n_bad", ctypes.c_int)]})
    return readings, memory, decision


def _set(kind: str, src: str, dst: str, okdst: str, ind: str, k: str, enum: str) -> list[str]:
    """Python lines reading value `src` into `dst` (and its flag), as the runtime's type
    tests read it (_valid_code); the C tests the value's range."""
    zero = "0.0" if kind == "real" else "0"
    if kind == "real":
        return [f"{ind}c = {src}.__class__",
                f"{ind}if c is float:", f"{ind}    {dst} = {src}; {okdst} = 1",
                f"{ind}elif c is not bool and _num({src}):", f"{ind}    {dst}, {okdst} = _real({src}, {k})",
                f"{ind}else:", f"{ind}    {dst} = {zero}; {okdst} = 0"]
    if kind == "int":
        return [f"{ind}if {src}.__class__ is int and -_I64 < {src} < _I64:", f"{ind}    {dst} = {src}; {okdst} = 1",
                f"{ind}elif {src}.__class__ is not bool and _int({src}) and -_I64 < {src} < _I64:",
                f"{ind}    {dst} = int({src}); {okdst} = 1", f"{ind}else:", f"{ind}    {dst} = {zero}; {okdst} = 0"]
    if kind == "bool":
        return [f"{ind}if {src} is True:", f"{ind}    {dst} = 1; {okdst} = 1",
                f"{ind}elif {src} is False:", f"{ind}    {dst} = 0; {okdst} = 1",
                f"{ind}else:", f"{ind}    {dst} = {zero}; {okdst} = 0"]
    return [f"{ind}e = {enum}.get({src}) if {src}.__class__ is str else None",
            f"{ind}if e is None:", f"{ind}    {dst} = {zero}; {okdst} = 0", f"{ind}else:",
            f"{ind}    {dst} = e; {okdst} = 1"]


_CODE = {ctypes.c_double: "d", ctypes.c_longlong: "q", ctypes.c_int: "i"}


def packing(struct_type) -> struct.Struct:
    """The struct module's format of a ctypes structure (its leaves in memory order, with
    the C compiler's padding as ctypes computes it): one pack / unpack per call."""
    leaves: list[tuple[int, str]] = []

    def walk(t, base: int) -> None:
        for name, ft in t._fields_:
            off = base + getattr(t, name).offset
            if isinstance(ft, type) and issubclass(ft, ctypes.Structure):
                walk(ft, off)
            elif isinstance(ft, type) and issubclass(ft, ctypes.Array):
                size = ctypes.sizeof(ft._type_)
                leaves.extend((off + i * size, _CODE[ft._type_]) for i in range(ft._length_))
            else:
                leaves.append((off, _CODE[ft]))
    walk(struct_type, 0)
    fmt, at = "=", 0
    for off, code in sorted(leaves):
        fmt += "x" * (off - at) + code
        at = off + struct.calcsize("=" + code)
    fmt += "x" * (ctypes.sizeof(struct_type) - at)
    assert struct.calcsize(fmt) == ctypes.sizeof(struct_type)
    return struct.Struct(fmt)


def _real_of(ranges):
    def real(v, k):
        """A numeric reading of a real variable that is not a float: its float64, and
        whether it is valid where float64 cannot judge it (an int beyond 2^53)."""
        try:
            f = float(v)
        except OverflowError:
            return 0.0, 0
        if f == v or f != f:
            return f, 1
        lo, hi = ranges[k]
        return f, 1 if lo <= v <= hi else 0
    return real


def _extension(nat, lay: Layout, header: str, src: str, original):
    """The fast path's `tick(state, request, memory, first)` (pyext.py), or None."""
    import importlib.machinery
    import importlib.util
    from .build import build_extension
    from .pyext import pyext_source, setup_args
    module = f"_cx_{lay.name}"
    path = build_extension(lay.name, module, header, src, pyext_source(lay, original, module),
                           nat.env.digest, VERSION)
    if path is None:
        return None
    loader = importlib.machinery.ExtensionFileLoader(module, str(path))
    spec = importlib.util.spec_from_file_location(module, str(path), loader=loader)
    mod = importlib.util.module_from_spec(spec)
    loader.exec_module(mod)
    mod.setup(*setup_args(lay, original, nat.temporal))
    return mod.tick


def filler(lay: Layout, original, pack: struct.Struct, buf):
    """`fill(state)`: the generated reader of one state into the C readings struct (packed
    into `buf` in one call)."""
    ns: dict = {"_M": _M, "_num": is_number, "_int": is_integral, "_I64": _I64, "_reading": reading,
                "_unknown": _unknown, "_ids_ok": _ids_ok, "_pack": pack.pack_into, "_buf": buf}
    ranges = {}
    leaves: list[str] = []
    lines = ["def fill(s):", "    g = s.get"]
    for i, (v, kind, cf) in enumerate(lay.readings):
        var = original.variables[v]
        if kind == "enum":
            ns[f"_E{i}"] = {x: j for j, x in enumerate(var.type.values)}
        if kind == "real":
            ranges[i] = (float(var.range[0]), float(var.range[1]))
        lines.append(f"    v = g({v!r}, _M)")
        lines += _set(kind, "v", f"x{i}", f"k{i}", "    ", str(i), f"_E{i}")
        leaves += [f"x{i}", f"k{i}"]
    for k, (c, cf, mx, fs, empty) in enumerate(lay.collections):
        coll = original.collections[c]
        ns[f"_K{k}"] = frozenset(f for f, _, _ in fs) | {"id"}
        lines += [f"    ws = g({c!r}, {'[]' if empty else '_M'})"]
        for j, (f, kind, ff) in enumerate(fs):
            lines.append(f"    a{k}_{j} = [{'0.0' if kind == 'real' else '0'}] * {mx}; b{k}_{j} = [0] * {mx}")
            if kind == "enum":
                ns[f"_E{k}_{j}"] = {x: q for q, x in enumerate(coll.fields[f].type.values)}
            if kind == "real":
                ranges[f"{k}_{j}"] = (float(coll.fields[f].range[0]), float(coll.fields[f].range[1]))
        lines += [f"    if ws.__class__ is not list or len(ws) > {mx}:", f"        o{k} = 0; n{k} = 0",
                  "    else:", "        okl = 1", "        ids = None",
                  "        for i, m in enumerate(ws):", "            if m.__class__ is not dict:",
                  "                okl = 0", "                break",
                  f"            if not _K{k}.issuperset(m):", f"                _unknown({c!r}, m, _K{k})",
                  "            if 'id' in m:", "                if ids is None:", "                    ids = []",
                  "                ids.append(m['id'])"]
        for j, (f, kind, ff) in enumerate(fs):
            lines.append(f"            v = m.get({f!r}, _M)")
            if kind in ("real", "int"):
                lines += ["            if v.__class__ is not float and v.__class__ is not int:",
                          "                v = _reading(v)"]
            lines += _set(kind, "v", f"a{k}_{j}[i]", f"b{k}_{j}[i]", "            ", repr(f"{k}_{j}"),
                          f"_E{k}_{j}")
        lines += ["        if okl and ids is not None and not _ids_ok(ids):", "            okl = 0",
                  f"        o{k} = okl", f"        n{k} = len(ws) if okl else 0"]
        leaves += [f"n{k}", f"o{k}"]
        for j, _ in enumerate(fs):
            leaves += [f"*a{k}_{j}", f"*b{k}_{j}"]
    if lay.timed:
        lines += ["    v = g('t', _M)"] + _set("real", "v", "xt", "kt", "    ", "'t'", "")
        ranges["t"] = (-1e12, 1e12)
        leaves += ["xt", "kt"]
    if not leaves:
        leaves = ["0"]
    lines.append(f"    _pack(_buf, 0, {', '.join(leaves)})")
    ns["_real"] = _real_of(ranges)
    exec(compile("\n".join(lines), f"<certexplain-native-fill:{lay.name}>", "exec"), ns)
    return ns["fill"]


class NativeEnvelope:
    """An envelope whose controller runs as compiled C (docs/native.md)."""

    def __init__(self, env, *, extension: bool = True):
        """`extension`: read states with the CPython fast path where it can be built (else,
        and for what it leaves, the ctypes binding reads them in Python)."""
        self.env = env
        header, src, lay = source(env)
        self.layout, self.header, self.c_source = lay, header, src
        from .columns import columns_source
        self.library = build(lay.name, header, src, env.digest, VERSION,
                             {f"{lay.name}_columns.c": columns_source(lay)})
        self._lib = ctypes.CDLL(str(self.library))
        self.Readings, self.Memory, self.NDecision = structs(lay)
        step = getattr(self._lib, f"{lay.name}_step")
        step.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.POINTER(self.Memory), ctypes.c_void_p]
        step.restype = ctypes.c_int
        self._c_step = step
        init = getattr(self._lib, f"{lay.name}_init")
        init.argtypes = [ctypes.POINTER(self.Memory)]
        init.restype = None
        self._c_init = init
        batch = getattr(self._lib, f"{lay.name}_step_batch")
        batch.argtypes = [ctypes.c_int, ctypes.c_void_p, ctypes.c_int, ctypes.c_void_p]
        batch.restype = ctypes.c_int
        self._c_batch = batch
        cols = getattr(self._lib, f"{lay.name}_step_columns")
        cols.argtypes = [ctypes.c_int, ctypes.c_void_p, ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p,
                         ctypes.c_void_p]
        cols.restype = ctypes.c_int
        self._c_columns = cols
        codes = getattr(self._lib, f"{lay.name}_enum_codes")
        codes.argtypes = [ctypes.c_int, ctypes.c_void_p, ctypes.c_int, ctypes.c_void_p, ctypes.c_int,
                          ctypes.c_int, ctypes.c_void_p]
        codes.restype = None
        self._c_codes = codes
        self.temporal = getattr(env, "temporal", None)
        original = self.temporal.spec if self.temporal is not None else env.spec
        self._rbuf = bytearray(ctypes.sizeof(self.Readings))
        self._dbuf = bytearray(ctypes.sizeof(self.NDecision))
        self._rptr = ctypes.addressof((ctypes.c_char * len(self._rbuf)).from_buffer(self._rbuf))
        self._dptr = ctypes.addressof((ctypes.c_char * len(self._dbuf)).from_buffer(self._dbuf))
        self.fill = filler(lay, original, packing(self.Readings), self._rbuf)
        self._dunpack = packing(self.NDecision).unpack_from
        self._mpack = packing(self.Memory)
        self._behaviours = lay.behaviours
        self._bindex = {b: i for i, b in enumerate(lay.behaviours)}
        self._ids = env.constraint_ids
        self._checked = lay.checked
        self._rdtype = self._ddtype = None
        self._m = self.Memory()
        nc, nr = max(1, len(lay.constraints)), max(1, len(lay.checked))
        k = len(self._ids)
        self._slots = (3, 3 + k, 3 + 3 * nc, 3 + 4 * nc, 4 + 4 * nc, 4 + 5 * nc, 5 + 5 * nc, 5 + 5 * nc + nr)
        cells = self.temporal.cells if self.temporal is not None else []
        conv = ", ".join(f"_V{j}[u[{j}]]" if kind == "enum" else f"u[{j}] == 1" if kind == "bool" else f"u[{j}]"
                         for j, (_, kind, _) in enumerate(lay.cells))
        back = ", ".join(f"_X{j}[m[{j}]]" if kind == "enum" else f"1 if m[{j}] else 0" if kind == "bool"
                         else f"m[{j}]" for j, (_, kind, _) in enumerate(lay.cells))
        ns = {}
        for j, (_, kind, _) in enumerate(lay.cells):
            if kind == "enum":
                ns[f"_V{j}"] = cells[j].type.values
                ns[f"_X{j}"] = {v: i for i, v in enumerate(cells[j].type.values)}
        exec(f"def to_tuple(u):\n    return ({conv}{',' if len(lay.cells) == 1 else ''})\n"
             f"def from_tuple(m):\n    return ({back}{',' if len(lay.cells) == 1 else ''})\n", ns)
        self._to_tuple, self._from_tuple = ns["to_tuple"], ns["from_tuple"]
        self._tick = _extension(self, lay, header, src, original) if extension else None
        self._mbuf = bytearray(ctypes.sizeof(self.Memory))
        init = self.Memory()
        self._c_init(init)
        self._minit = bytes(init)

    def __repr__(self) -> str:
        return f"<NativeEnvelope {self.env.id} {self.library}>"

    # memory ------------------------------------------------------------------------------
    def memory_struct(self, memory: tuple, into=None):
        """A memory tuple (the Python controller's) as the C memory struct."""
        m = into if into is not None else self.Memory()
        if self.layout.cells:
            self._mpack.pack_into(m, 0, *self._from_tuple(memory))
        return m

    def memory_tuple(self, m) -> tuple:
        """The C memory struct as the Python controller's memory tuple."""
        return self._to_tuple(self._mpack.unpack_from(m)) if self.layout.cells else ()

    # one tick ----------------------------------------------------------------------------
    def _request(self, request) -> int:
        if request is None:
            return -1
        return self._bindex[self.env.check_behaviour(request, "request")]

    def _run(self, state: dict, req: int, mem) -> tuple:
        """(behaviour, active, binding, margins, bad names or None, okt) of one C step."""
        self.fill(state)
        e = self._c_step(self._rptr, req, mem, self._dptr)
        if e:
            raise StateError(f"the native step refused its arguments (error {e})")
        u = self._dunpack(self._dbuf)
        ids = self._ids
        lo, hi, act, nact, bnd, nbnd, bad0, nbad = self._slots
        na, nb, nd = u[nact], u[nbnd], u[nbad]
        bad = [self._checked[i] for i in u[bad0:bad0 + nd]] if nd else None
        active = tuple(ids[i] for i in u[act:act + na]) if na else ()
        binding = (active if u[bnd:bnd + nb] == u[act:act + na] else tuple(ids[i] for i in u[bnd:bnd + nb])) \
            if nb else ()
        return self._behaviours[u[0]], active, binding, u[lo:hi], bad, u[2]

    def decide(self, state: dict, request: str | None = None) -> Decision:
        """As Envelope.decide, decided by the C."""
        env = self.env
        if self.temporal is not None:
            return self._decide_tick(state, request)
        tick = self._tick
        if tick is not None:
            req = -1 if request is None else self._bindex.get(request)
            r = tick(state, req, self._mbuf, 1) if req is not None else None
            if r is not None:
                behaviour, active, binding, m, bad, _, _ = r
                errors = env._errors(state, list(bad) if bad else None, m) \
                    if bad is not None or _NINF in m else []
                return Decision(behaviour, env.spec.nominal if request is None else request, request,
                                active, binding, self._ids, m, state, errors, env.margin_units)
        if state.__class__ is not dict or not env._varset.issuperset(state) or not env._plain(state):
            state = normalize(env.spec, state)
            if has_interval(state):
                return env.decide(state, request)
        req = self._request(request)
        self._c_init(self._m)
        behaviour, active, binding, m, bad, _ = self._run(state, req, self._m)
        errors = env._errors(state, bad, m) if bad is not None or _NINF in m else []
        candidate = env.spec.nominal if request is None else request
        return Decision(behaviour, candidate, request, active, binding, self._ids, m, state, errors,
                        env.margin_units)

    def _decide_tick(self, state: dict, request) -> Decision:
        env = self.env
        tick = self._tick
        if tick is not None:
            req = -1 if request is None else self._bindex.get(request)
            if req is not None:
                self._mbuf[:] = self._minit
                r = tick(state, req, self._mbuf, 1)
                if r is not None:
                    behaviour, active, binding, m, bad, okt, _ = r
                    errors = env.tick_errors(state, list(bad) if bad else None, okt, m, env._initial) \
                        if bad is not None or not okt or _NINF in m else []
                    return Decision(behaviour, env.spec.nominal if request is None else request, request,
                                    active, binding, self._ids, m, state, errors, env.margin_units,
                                    (), (), ())
        s, given = env.split(state)
        if env._uncertain or has_interval(s):
            return env.decide(state, request)
        first = given is None
        memory = env.memory_tuple(given) if given is not None else env._initial
        run = s if "t" in s or not first else {**s, "t": 0.0}
        req = self._request(request)
        mem = self.memory_struct(memory, self._m)
        behaviour, active, binding, m, bad, okt = self._run(run, req, mem)
        okt = bool(okt)
        errors = env.tick_errors(s, bad, okt, m, memory) if bad is not None or not okt or _NINF in m else []
        candidate = env.spec.nominal if request is None else request
        return Decision(behaviour, candidate, request, active, binding, self._ids, m, s, errors,
                        env.margin_units, () if first else memory, () if first else env._cell_names, ())

    def controller(self) -> "NativeController":
        return NativeController(self)

    # batches -----------------------------------------------------------------------------
    def decide_batch(self, columns: dict, request: str | None = None, *, points: bool = False) -> BatchDecision:
        """As Envelope.decide_batch (every row a first tick), decided by the C."""
        from .batch import decide_batch
        return decide_batch(self, columns, request, points=points)


class NativeController(Controller):
    """`ctl.step(state)` per tick, stepped by the C; explanations as the Python controller's."""

    def __init__(self, native: NativeEnvelope):
        env = native.env
        self.native = native
        self.env = env
        self._ids = env.constraint_ids
        self.temporal = native.temporal is not None
        self.last = None
        self._mem = env._initial if self.temporal else ()
        self._t = None
        self._cbuf = bytearray(native._minit)
        self._cmem = native.Memory.from_buffer(self._cbuf)

    def reset(self) -> None:
        super().reset()
        self._cbuf[:] = self.native._minit

    def step(self, state: dict, request: str | None = None) -> Decision:
        nat, env = self.native, self.env
        if not self.temporal:
            if isinstance(state, dict) and "t" in state:
                state = dict(state)
                del state["t"]
            self.last = d = nat.decide(state, request)
            return d
        tick = nat._tick
        if tick is not None:
            req = -1 if request is None else nat._bindex.get(request)
            r = tick(state, req, self._cbuf, 0) if req is not None else None
            if r is not None:
                behaviour, active, binding, m, bad, okt, nxt = r
                memory = self._mem
                self._mem = nxt
                errors = env.tick_errors(state, list(bad) if bad else None, okt, m, memory) \
                    if bad is not None or not okt or _NINF in m else []
                self.last = d = Decision(behaviour, env.spec.nominal if request is None else request,
                                         request, active, binding, self._ids, m, state, errors,
                                         env.margin_units, memory, env._cell_names, ())
                return d
        if state.__class__ is not dict or not env._keys.issuperset(state) or not plain(state):
            state, given = env.split(state)
            if given is not None:
                raise _memory_given()
        if env._uncertain or has_interval(state):
            d = self._step(state, request)          # the Python controller's boxes
            nat.memory_struct(self._mem, self._cmem)
            return d
        req = nat._request(request)
        memory = self._mem
        behaviour, active, binding, m, bad, okt = nat._run(state, req, self._cmem)
        okt = bool(okt)
        self._mem = nat.memory_tuple(self._cmem)
        errors = env.tick_errors(state, bad, okt, m, memory) if bad is not None or not okt or _NINF in m else []
        self.last = d = Decision(behaviour, env.spec.nominal if request is None else request, request,
                                 active, binding, env.constraint_ids, m, state, errors,
                                 env.margin_units, memory, env._cell_names, ())
        return d


__all__ = ["NativeEnvelope", "NativeController", "structs", "filler"]
