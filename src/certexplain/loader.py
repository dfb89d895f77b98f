"""TOML envelope spec -> typed `Spec`. Every problem is a SpecError naming file, place, text."""
from __future__ import annotations

import dataclasses
import math
import re
import tomllib
from pathlib import Path

from .digest import digests
from .errors import SpecError
from .ir import (BOOL, INT, QUANTIFIERS, REAL, ExprError, Node, Scope, enum, fields, parameters,
                 parse, variables)
from .ir.parse import MemberScope, names_used
from .spec import (Assumption, Behaviour, Collection, Constraint, Parameter, Problem, Property,
                   Spec, Variable)
from .template import placeholders

SECTIONS = {"envelope", "parameters", "state", "define", "constraints", "behaviours", "policy",
            "properties", "assumptions", "lexicon", "collections", "time"}
COLLECTION_KEYS = {"max", "doc", "vars", "define", "absent"}
MAX_MEMBERS = 256             # the largest `max` of a collection (docs/limits.md)
VAR_KEYS = {"type", "unit", "range", "values", "actionable", "cost", "doc", "uncertainty"}
PARAM_KEYS = {"value", "unit", "range", "doc", "type"}
CONSTRAINT_KEYS = {"holds", "says", "about", "doc"}
BEHAVIOUR_KEYS = {"requires", "fallback", "terminal", "doc"}
RESERVED = {"P", "decision", "candidate", "abs", "min", "max", "sqrt", "implies", "True", "False",
            "previous_decision"}
NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
# how many of each a spec may declare (docs/limits.md): far above any real cell, low enough
# that every engine's work stays bounded
MAX_COUNT = {"behaviours": 256, "constraints": 2048, "define": 4096, "variables": 1024,
             "properties": 256, "assumptions": 256, "collections": 64}


def canonical_digest(data: dict) -> str:
    """sha256 of the spec's safety content in canonical JSON (formatting, comments and the
    dialogue vocabulary don't count; see certexplain.digest)."""
    return digests(data)[0]


class _Locator:
    """Finds the line of a section/key in the TOML text, for file:line:col messages."""

    def __init__(self, text: str):
        self.lines = text.splitlines()

    def find(self, header: str | None, key: str | None = None, nth: int = 0,
             needle: str | None = None) -> tuple[int | None, int | None]:
        line, col = self._find(header, key, nth, needle)
        if line is None and key is not None:              # at least the section
            line, col = self._find(header, None, nth, None)
        if line is None and header and "." in header:     # or its parent table
            line, col = self._find(header.rsplit(".", 1)[0], header.rsplit(".", 1)[1], 0, None)
        if line is None and needle:
            for i, raw in enumerate(self.lines):
                if needle in raw:
                    return i + 1, raw.index(needle) + 1
        return line, col

    def _find(self, header, key, nth, needle):
        current, count = None, -1
        for i, raw in enumerate(self.lines):
            line = raw.strip()
            if line.startswith("["):
                current = line.strip("[]").split("#")[0].strip().strip("[]").strip()
                if current == header:
                    count += 1
                    if count == nth and key is None:
                        return i + 1, 1
                continue
            in_section = (header is None and current is None) or (current == header and count == nth)
            if in_section and key is not None and re.match(rf"^\"?{re.escape(key)}\"?\s*=", line):
                col = None
                if needle and needle in raw:
                    col = raw.index(needle) + 1
                return i + 1, col or (raw.index(line[0]) + 1)
        return None, None


class _Loader:
    def __init__(self, text: str, file: str, lenient: bool):
        self.text, self.file, self.lenient = text, file, lenient
        self.loc = _Locator(text)
        self.problems: list[Problem] = []

    # errors ----------------------------------------------------------------
    def error(self, message: str, where: str, header: str | None = None, key: str | None = None,
              nth: int = 0, expr: str | None = None, needle: str | None = None) -> SpecError:
        line, col = self.loc.find(header, key, nth, needle or expr)
        if line is None:                        # nothing to point at: where it belongs, the end
            line, col = max(len(self.loc.lines), 1), 1
        return SpecError(message, file=self.file, where=where, line=line, col=col, expr=expr)

    def structural(self, check: str, subject: str, message: str, where: str, header=None, key=None):
        """A fault that `check` reports as a finding; a strict load refuses it."""
        if not self.lenient:
            raise self.error(message, where, header, key)
        self.problems.append(Problem(check, subject, message))

    def expr(self, text, scope: Scope, where: str, header: str, key: str, nth: int = 0) -> Node:
        try:
            return parse(text, scope)
        except ExprError as e:
            line, col = self.loc.find(header, key, nth)
            if line is not None and e.segment:
                raw = self.loc.lines[line - 1]
                pos = raw.find(e.segment)
                col = pos + 1 if pos >= 0 else col
            raise SpecError(e.message, file=self.file, where=where, line=line, col=col,
                            expr=e.segment if e.segment and e.segment != str(text).strip()
                            else str(text).strip()) from None

    # sections --------------------------------------------------------------
    def load(self, data: dict) -> Spec:
        unknown = set(data) - SECTIONS
        if unknown:
            name = sorted(unknown)[0]
            raise self.error(f"unknown section [{name}] (known: {', '.join(sorted(SECTIONS))})",
                             f"[{name}]", name)
        self.counts(data)
        env = self.table(data, "envelope", required=True)
        for k in ("id", "version"):
            if not isinstance(env.get(k), str) or not env.get(k):
                raise self.error(f"[envelope].{k} is required and must be a string",
                                 "[envelope]", "envelope", None)
        params = self.parameters(self.table(data, "parameters"))
        variables_ = self.variables(self.table(data, "state"))
        if not variables_:
            raise self.error("the envelope declares no state variables ([state.<group>])", "[state]")
        scope = Scope({v.name: v.type for v in variables_.values()},
                      {p.name: p.type for p in params.values()})
        collections = self.collections(self.table(data, "collections"), scope, variables_)
        self.collections_seen = collections
        scope.collections = {c.name: MemberScope({f: v.type for f, v in c.fields.items()},
                                                 c.defines) for c in collections.values()}
        scope.extras = self.previous_decision(data)
        defines, define_text = self.defines(self.table(data, "define"), scope, variables_)
        scope.define = lambda name: defines.get(name)
        constraints = self.constraints(self.table(data, "constraints"), scope, params, variables_,
                                       defines)
        behaviours = self.behaviours(self.table(data, "behaviours"), constraints)
        policy = self.table(data, "policy")
        nominal = policy.get("nominal")
        if not isinstance(nominal, str) or nominal not in behaviours:
            raise self.error(f"[policy].nominal must name a behaviour (one of: "
                             f"{', '.join(behaviours)}), got {_text(nominal)}", "[policy].nominal",
                             "policy", "nominal")
        extra = set(policy) - {"nominal", "doc"}
        if extra:
            raise self.error(f"unknown key {sorted(extra)[0]!r} in [policy]", "[policy]", "policy")
        btype = enum("behaviour", list(behaviours))
        pscope = Scope(scope.variables, scope.parameters, scope.define,
                       {"decision": btype, "candidate": btype, **scope.extras},
                       collections=scope.collections)
        properties = self.properties(data.get("properties", []), pscope)
        assumptions = self.assumptions(data.get("assumptions", []), scope)
        self.integers(scope, params, variables_, defines, constraints, properties, collections)
        dt = self.time(data, params, variables_, defines, constraints, properties)
        lexicon = data.get("lexicon", {})
        if not isinstance(lexicon, dict):
            raise self.error("[lexicon] must be a table", "[lexicon]", "lexicon")
        return Spec(id=env["id"], version=env["version"], description=env.get("description", ""),
                    file=self.file, digest=canonical_digest(data),
                    vocabulary_digest=digests(data)[1], parameters=params,
                    variables=variables_, defines=defines, define_text=define_text,
                    constraints=constraints, behaviours=behaviours, nominal=nominal,
                    properties=properties, assumptions=assumptions, lexicon=lexicon,
                    problems=self.problems, raw=data, source=self.text, collections=collections,
                    dt=dt)

    # time (docs/spec.md, "Time") ---------------------------------------------------------
    def previous_decision(self, data: dict) -> dict:
        """`previous_decision` names a behaviour (read from [behaviours] before they load)."""
        table = data.get("behaviours")
        names = [b for b in table if isinstance(b, str)] if isinstance(table, dict) else []
        return {"previous_decision": enum("behaviour", names)} if names else {}

    def time(self, data, params, variables_, defines, constraints, properties):
        """[time] dt = [min, max] (seconds between ticks), required once anything reads the
        state over time; every duration T of held_for / within / earlier a finite number >= 0."""
        from .ir.passes.temporal import durations, uses_time
        table = self.table(data, "time")
        extra = set(table) - {"dt"}
        if extra:
            raise self.error(f"unknown key {sorted(extra)[0]!r} in [time] (known: dt)", "[time]", "time")
        dt = None
        if "dt" in table:
            rng = table["dt"]
            ok = (isinstance(rng, list) and len(rng) == 2 and all(
                not isinstance(x, bool) and isinstance(x, (int, float)) and math.isfinite(x) and x > 0
                for x in rng))
            if not ok:
                raise self.error(f"dt must be [min, max] seconds between ticks, positive finite "
                                 f"numbers, got {_text(rng)}", "[time].dt", "time", "dt")
            if rng[0] > rng[1]:
                raise self.error(f"dt = [{rng[0]}, {rng[1]}] is empty (min > max)", "[time].dt", "time", "dt")
            dt = (float(rng[0]), float(rng[1]))
        items = [(f"[define].{k}", "define", k, n) for k, n in defines.items()]
        items += [(f"[constraints.{c.id}] holds", f"constraints.{c.id}", "holds", c.holds)
                  for c in constraints.values()]
        items += [(f"[[properties]] ({p.id}) claim", "properties", "claim", p.claim) for p in properties]
        values = {p.name: p.value for p in params.values()}
        seen: dict = {}
        timed = [it for it in items if uses_time(it[3], seen)]
        for where, header, key, node in timed:
            for op, value in durations(node, values):
                if value is None or not (math.isfinite(value) and value >= 0):
                    raise self.error(f"the duration of {op.op} must be a finite number of seconds "
                                     f">= 0, got {_text(value)}", where, header, key)
        if timed:
            where, header, key, _ = timed[0]
            if dt is None:
                raise self.error("this reads the state over time (held_for, within, earlier, rate "
                                 "or previous_decision): declare the tick intervals, [time] dt = "
                                 "[min, max] in seconds (the controller treats any other interval "
                                 "as a bad reading of t; prove covers exactly these)", where, header, key)
            groups = {v.group for v in variables_.values()}
            if "memory" in groups:
                raise self.error("the state group [state.memory] is reserved for the controller's "
                                 "memory in a spec that reads the state over time", "[state.memory]",
                                 "state.memory")
        return dt

    def integers(self, scope, params, variables_, defines, constraints, properties,
                 collections=None) -> None:
        """Integer arithmetic must stay within 2**53 over the declared ranges: beyond, the
        float64 controller and the exact solvers would compute different numbers."""
        from .ir.passes.intervals import Intervals
        from .ir import iter_nodes
        ranges = {v.name: v.range for v in variables_.values() if v.range is not None}
        for c in (collections or {}).values():
            ranges.update({v.name: v.range for v in c.fields.values() if v.range is not None})
        iv = Intervals(ranges, {p.name: p.value for p in params.values()},
                       {c.name: c.max for c in (collections or {}).values()})
        items = [(f"[define].{k}", "define", k, n) for k, n in defines.items()]
        items += [(f"[constraints.{c.id}] holds", f"constraints.{c.id}", "holds", c.holds)
                  for c in constraints.values()]
        items += [(f"[[properties]] ({p.id}) claim", "properties", "claim", p.claim)
                  for p in properties]
        degree: dict = {}
        counted: set = set()
        seen: set = set()
        for where, header, key, node in items:
            d = _degree(node, degree, counted)
            if d > MAX_DEGREE:
                raise self.error(f"this expression has polynomial degree {d} in the state "
                                 f"variables; the limit is {MAX_DEGREE} (higher degrees defeat "
                                 "the solvers; docs/limits.md)", where, header, key)
            for n in iter_nodes(node, seen):      # each shared subterm checked once
                if n.type.kind == "int" and n.op not in ("const", "var"):
                    r = iv.walk(n)
                    if r is not None and max(abs(r[0]), abs(r[1])) > 2 ** 53:
                        raise self.error("integer arithmetic here can exceed 2**53 over the "
                                         "declared ranges, where float64 (what the controller "
                                         "computes in) is no longer exact", where, header, key)

    def counts(self, data: dict) -> None:
        for section, limit in MAX_COUNT.items():
            if section == "variables":
                groups = data.get("state")
                n = sum(len(t) for t in groups.values() if isinstance(t, dict)) \
                    if isinstance(groups, dict) else 0
                header = "state"
            else:
                t = data.get(section)
                n = len(t) if isinstance(t, (dict, list)) else 0
                header = section
            if n > limit:
                raise self.error(f"the spec declares {n} {section}; the limit is {limit} "
                                 "(docs/limits.md)", f"[{header}]", header)

    def table(self, data: dict, name: str, required: bool = False) -> dict:
        if name not in data:
            if required:
                raise self.error(f"missing section [{name}]", f"[{name}]")
            return {}
        t = data[name]
        if not isinstance(t, dict):
            raise self.error(f"[{name}] must be a table", f"[{name}]", None, name)
        return t

    def check_name(self, name: str, where: str, header: str | None, key: str | None):
        if not isinstance(name, str) or not NAME.fullmatch(name) or name in RESERVED:
            raise self.error(f"{name!r} is not a usable name (letters, digits, _; not one of "
                             f"{', '.join(sorted(RESERVED))})", where, header, key)

    def parameters(self, table: dict) -> dict[str, Parameter]:
        out = {}
        for name, spec in table.items():
            where = f"[parameters].{name}"
            self.check_name(name, where, "parameters", name)
            if not isinstance(spec, dict):
                spec = {"value": spec}
            bad = set(spec) - PARAM_KEYS
            if bad:
                raise self.error(f"unknown key {sorted(bad)[0]!r} (known: "
                                 f"{', '.join(sorted(PARAM_KEYS))})", where, "parameters", name)
            value = spec.get("value")
            kind = spec.get("type")
            if kind is not None and kind not in ("real", "int", "bool"):
                raise self.error(f"a parameter's type is real, int or bool; got {_text(kind)}",
                                 where, "parameters", name)
            if isinstance(value, bool):
                t = BOOL
            elif isinstance(value, int):
                if abs(value) > 2 ** 53:
                    raise self.error(f"parameter value {_text(value)} is beyond 2**53, where "
                                     "float64 is no longer exact", where, "parameters", name)
                t = INT if kind == "int" else REAL
            elif isinstance(value, float) and math.isfinite(value):
                t = REAL
            else:
                raise self.error(f"parameter value must be a finite number or bool, got "
                                 f"{_text(value)}", where, "parameters", name)
            if kind is not None and kind != t.kind:
                raise self.error(f"type = {kind!r} but the value {_text(value)} is "
                                 f"{'a bool' if t.kind == 'bool' else 'a number' if kind == 'bool' else 'not an integer'}",
                                 where, "parameters", name)
            self.text_field(spec, "unit", where, "parameters", name)
            self.text_field(spec, "doc", where, "parameters", name)
            rng = self.range(spec.get("range"), where, "parameters", name) if "range" in spec else None
            if rng is not None and not (rng[0] <= value <= rng[1]):
                self.structural("parameter_out_of_range", name,
                                f"P.{name} = {value} lies outside its declared range "
                                f"[{rng[0]}, {rng[1]}]", where, "parameters", name)
            out[name] = Parameter(name, value, t, spec.get("unit"), rng, spec.get("doc", ""))
        return out

    def text_field(self, spec: dict, key: str, where, header, name) -> None:
        if key in spec and not isinstance(spec[key], str):
            raise self.error(f"{key} must be a string, got {_text(spec[key])}", where, header, name)

    def range(self, rng, where, header, key) -> tuple[float, float]:
        def ok(x) -> bool:
            if isinstance(x, bool) or not isinstance(x, (int, float)):
                return False
            return abs(x) <= 2 ** 53 if isinstance(x, int) else math.isfinite(x)
        if not isinstance(rng, list) or len(rng) != 2 or not all(ok(x) for x in rng):
            raise self.error(f"range must be [low, high] with finite float64 numbers (integers "
                             f"within 2**53), got {_text(rng)}", where, header, key)
        if rng[0] > rng[1]:
            raise self.error(f"range [{rng[0]}, {rng[1]}] is empty (low > high)", where, header, key)
        return (rng[0], rng[1])

    def variables(self, groups: dict, header_of=lambda group: f"state.{group}") -> dict[str, Variable]:
        out = {}
        for group, table in groups.items():
            header = header_of(group)
            self.check_name(group, f"[{header}]", header, None)
            if not isinstance(table, dict):
                raise self.error("a state group must be a table of variables", f"[{header}]", header)
            for name, spec in table.items():
                where = f"[{header}].{name}"
                self.check_name(name, where, header, name)
                if not isinstance(spec, dict):
                    raise self.error("a variable is declared as { type = ..., ... }", where, header, name)
                bad = set(spec) - VAR_KEYS
                if bad:
                    raise self.error(f"unknown key {sorted(bad)[0]!r} (known: "
                                     f"{', '.join(sorted(VAR_KEYS))})", where, header, name)
                kind = spec.get("type")
                rng = None
                if kind in ("real", "int"):
                    if "range" not in spec:
                        raise self.error(f"a {kind} variable needs a range = [low, high]",
                                         where, header, name)
                    rng = self.range(spec["range"], where, header, name)
                    t = REAL if kind == "real" else INT
                    if kind == "int" and not all(float(x).is_integer() for x in rng):
                        raise self.error("an int variable's range must be integers", where, header, name)
                elif kind == "bool":
                    t = BOOL
                elif kind == "enum":
                    values = spec.get("values")
                    if (not isinstance(values, list) or not values
                            or not all(isinstance(v, str) for v in values)
                            or len(set(values)) != len(values)):
                        raise self.error("an enum variable needs values = [distinct strings]",
                                         where, header, name)
                    t = enum(f"{group}.{name}", values)
                else:
                    raise self.error(f"type must be one of real, int, bool, enum; got {_text(kind)}",
                                     where, header, name)
                self.text_field(spec, "unit", where, header, name)
                self.text_field(spec, "doc", where, header, name)
                cost = spec.get("cost", 1.0)
                if isinstance(cost, bool) or not isinstance(cost, (int, float)) or not cost > 0 \
                        or not math.isfinite(cost):
                    raise self.error(f"cost must be a positive number, got {_text(cost)}", where, header, name)
                act = spec.get("actionable", False)
                if not isinstance(act, bool):
                    raise self.error(f"actionable must be true or false, got {_text(act)}", where, header, name)
                full = f"{group}.{name}"
                out[full] = Variable(full, group, t, spec.get("unit"), rng, act, float(cost),
                                     spec.get("doc", ""), self.uncertainty(spec, kind, rng, where,
                                                                           header, name))
        return out

    def collections(self, table: dict, scope: Scope, variables_) -> dict[str, Collection]:
        """`[collections.NAME]`: max, doc, vars (as a state group's), per-member define."""
        out: dict[str, Collection] = {}
        groups = {v.group for v in variables_.values()}
        mscopes: dict[str, MemberScope] = {}
        for name, spec in table.items():
            header, where = f"collections.{name}", f"[collections.{name}]"
            self.check_name(name, where, header, None)
            if name in groups:
                raise self.error(f"collection {name!r} has the name of a state group", where, header)
            if not isinstance(spec, dict):
                raise self.error("a collection is a table with max, vars and define", where, header)
            bad = set(spec) - COLLECTION_KEYS
            if bad:
                raise self.error(f"unknown key {sorted(bad)[0]!r} (known: "
                                 f"{', '.join(sorted(COLLECTION_KEYS))})", where, header)
            size = spec.get("max")
            if isinstance(size, bool) or not isinstance(size, int) or not 0 <= size <= MAX_MEMBERS:
                raise self.error(f"max (the most members a state may hold) must be an integer "
                                 f"from 0 to {MAX_MEMBERS}, got {_text(size)}", where, header, "max")
            self.text_field(spec, "doc", where, header, None)
            absent = spec.get("absent", "missing")
            if absent not in ("missing", "empty"):
                raise self.error(f"absent must be \"missing\" (a state without the list is a bad "
                                 f"reading: fail-safe) or \"empty\" (no members), got {_text(absent)}",
                                 where, header, "absent")
            vars_ = spec.get("vars", {})
            if not isinstance(vars_, dict):
                raise self.error("vars must be a table of variables", where, f"{header}.vars")
            for f in vars_:
                if f == "id":
                    raise self.error("`id` names the member itself (its key in a state); give "
                                     "the field another name", f"[{header}.vars].id",
                                     f"{header}.vars", "id")
            fields_ = self.variables({name: vars_}, lambda g: f"collections.{g}.vars")
            fields_ = {v.name.split(".", 1)[1]: v for v in fields_.values()}
            for f, v in fields_.items():
                if v.uncertainty:
                    raise self.error("uncertainty on a member's field is not supported (the "
                                     "robust controller boxes the spec's own readings only); "
                                     "declare it on a state variable", f"[{header}.vars].{f}",
                                     f"{header}.vars", f)
            mscopes[name] = MemberScope({f: v.type for f, v in fields_.items()})
            out[name] = Collection(name, size, fields_, {}, {}, spec.get("doc", ""), absent)
        for name, spec in table.items():         # every collection's fields are known now
            header, where = f"collections.{name}", f"[collections.{name}]"
            fields_, mscope = out[name].fields, mscopes[name]
            dtable = spec.get("define", {})
            if not isinstance(dtable, dict):
                raise self.error("define must be a table of expressions", where, f"{header}.define")
            dheader = f"{header}.define"
            for d, text in dtable.items():
                self.check_name(d, f"[{dheader}].{d}", dheader, d)
                if d in fields_ or d == "id":
                    raise self.error(f"per-member definition {d!r} has the name of a field",
                                     f"[{dheader}].{d}", dheader, d)
                if not isinstance(text, str):
                    raise self.error("a definition is an expression string", f"[{dheader}].{d}",
                                     dheader, d)
            order = self.order({d: names_used(t) | _attributes(t) for d, t in dtable.items()},
                               dtable, dheader)
            sub = Scope(scope.variables, scope.parameters, collections=mscopes,
                        binders={"self": name})
            for d in order:
                mscope.defines[d] = self.expr(dtable[d], sub, f"[{dheader}].{d}", dheader, d)
            out[name] = dataclasses.replace(out[name], defines={d: mscope.defines[d] for d in dtable},
                                            define_text=dict(dtable))
        return out

    def order(self, uses: dict[str, set], table: dict, header: str) -> list[str]:
        """Names in dependency order (iteratively); a cycle is an error naming it."""
        uses = {name: uses[name] & table.keys() for name in table}
        order: list[str] = []
        state: dict[str, int] = {}
        for start in table:
            if state.get(start):
                continue
            path = [(start, iter(sorted(uses[start])))]
            state[start] = 1
            while path:
                name, it = path[-1]
                nxt = next(it, None)
                if nxt is None:
                    path.pop()
                    state[name] = 2
                    order.append(name)
                elif state.get(nxt) == 1:
                    names = [p[0] for p in path]
                    cycle = " -> ".join(names[names.index(nxt):] + [nxt])
                    raise self.error(f"definition refers to itself ({cycle})", f"[{header}].{nxt}",
                                     header, nxt, expr=table[nxt])
                elif not state.get(nxt):
                    state[nxt] = 1
                    path.append((nxt, iter(sorted(uses[nxt]))))
        return order

    def uncertainty(self, spec: dict, kind, rng, where, header, name) -> float:
        """`uncertainty = U`: plus or minus U (a finite number >= 0; an integer for an int
        variable), on real and int variables only."""
        if "uncertainty" not in spec:
            return 0.0
        u = spec["uncertainty"]
        if kind not in ("real", "int"):
            raise self.error(f"uncertainty applies to real and int variables, not to a {kind} "
                             "variable", where, header, name)
        if isinstance(u, bool) or not isinstance(u, (int, float)) or not math.isfinite(u) or u < 0:
            raise self.error(f"uncertainty must be a finite number >= 0, got {_text(u)}",
                             where, header, name)
        if kind == "int" and not float(u).is_integer():
            raise self.error(f"the uncertainty of an int variable must be an integer, got {_text(u)}",
                             where, header, name)
        if abs(u) > 2 ** 53:
            raise self.error(f"uncertainty {_text(u)} is beyond 2**53", where, header, name)
        return float(u)

    def defines(self, table: dict, scope: Scope, variables_) -> tuple[dict[str, Node], dict[str, str]]:
        done: dict[str, Node] = {}
        groups = {v.group for v in variables_.values()}

        for name in table:
            self.check_name(name, f"[define].{name}", "define", name)
            if name in groups:
                raise self.error(f"definition {name!r} has the name of a state group",
                                 f"[define].{name}", "define", name)
            if name in scope.collections:
                raise self.error(f"definition {name!r} has the name of a collection",
                                 f"[define].{name}", "define", name)
            if not isinstance(table[name], str):
                raise self.error("a definition is an expression string", f"[define].{name}",
                                 "define", name)

        # parse in dependency order (iteratively: a long chain of definitions costs no stack)
        order = self.order({name: names_used(table[name]) for name in table}, table, "define")
        sub = Scope(scope.variables, scope.parameters, done.get, scope.extras,
                    collections=scope.collections)
        for name in order:
            done[name] = self.expr(table[name], sub, f"[define].{name}", "define", name)
        return {name: done[name] for name in table}, dict(table)

    def constraints(self, table, scope, params, variables_, defines) -> dict[str, Constraint]:
        out = {}
        if not table:
            raise self.error("the envelope declares no constraints", "[constraints]")
        for cid, spec in table.items():
            header, where = f"constraints.{cid}", f"[constraints.{cid}]"
            self.check_name(cid, where, header, None)
            if cid in defines:
                raise self.error(f"constraint id {cid!r} is also a definition name", where, header)
            if not isinstance(spec, dict) or "holds" not in spec:
                raise self.error("a constraint needs holds = \"<condition>\"", where, header)
            bad = set(spec) - CONSTRAINT_KEYS
            if bad:
                raise self.error(f"unknown key {sorted(bad)[0]!r} (known: "
                                 f"{', '.join(sorted(CONSTRAINT_KEYS))})", where, header)
            node = self.expr(spec["holds"], scope, where + " holds", header, "holds")
            if node.type.kind != "bool":
                raise self.error(f"holds must be a condition, got a {node.type} expression",
                                 where + " holds", header, "holds", expr=spec["holds"])
            binders = outer_binders(node)
            says = spec.get("says")
            if says is not None:
                if not isinstance(says, str):
                    raise self.error("says must be a string template", where + " says", header, "says")
                try:
                    for name, fmt in placeholders(says):
                        if self.member_placeholder(name, binders, where, header, says):
                            continue
                        if (name not in variables_ and name not in defines
                                and not (name.startswith("P.") and name[2:] in params)):
                            raise self.error(f"template names {{{name}}}, which is no variable, "
                                             "parameter (P.name) or definition", where + " says",
                                             header, "says", expr=says)
                except ValueError as e:
                    raise self.error(f"bad template: {e}", where + " says", header, "says",
                                     expr=says) from None
            about = spec.get("about", [])
            if not isinstance(about, list) or not all(isinstance(a, str) for a in about):
                raise self.error("about must be a list of variable or definition names",
                                 where + " about", header, "about")
            for a in about:
                if a not in variables_ and a not in defines:
                    raise self.error(f"about names {a!r}, which is no variable or definition",
                                     where + " about", header, "about", needle=a)
            out[cid] = Constraint(cid, node, spec["holds"], says, tuple(about), spec.get("doc", ""),
                                  variables(node), parameters(node), fields(node), binders)
        return out

    def member_placeholder(self, name: str, binders, where, header, says) -> bool:
        """`{w}` (the binding member's id) or `{w.field}` of a member the constraint's
        outermost quantifiers bind; False when name is no member's."""
        head, _, attr = name.partition(".")
        bound = dict(binders)
        if head not in bound:
            return False
        coll = self.collections_seen.get(bound[head])
        if attr and (coll is None or (attr not in coll.fields and attr not in coll.defines)):
            known = ", ".join([*coll.fields, *coll.defines]) if coll else ""
            raise self.error(f"template names {{{name}}}, but `{attr}` is no field or definition "
                             f"of {bound[head]}'s members (known: {known})", where + " says",
                             header, "says", expr=says)
        return True

    def behaviours(self, table: dict, constraints) -> dict[str, Behaviour]:
        if not table:
            raise self.error("the envelope declares no behaviours", "[behaviours]")
        out = {}
        for bid, spec in table.items():
            where = f"[behaviours].{bid}"
            self.check_name(bid, where, "behaviours", bid)
            if not isinstance(spec, dict):
                raise self.error("a behaviour is { requires = [...], fallback = ... }", where,
                                 "behaviours", bid)
            bad = set(spec) - BEHAVIOUR_KEYS
            if bad:
                raise self.error(f"unknown key {sorted(bad)[0]!r} (known: "
                                 f"{', '.join(sorted(BEHAVIOUR_KEYS))})", where, "behaviours", bid)
            req = spec.get("requires", [])
            if not isinstance(req, list) or not all(isinstance(r, str) for r in req):
                raise self.error("requires must be a list of constraint ids", where, "behaviours", bid)
            for r in req:
                if r not in constraints:
                    raise self.error(f"requires unknown constraint {r!r} (known: "
                                     f"{', '.join(constraints)})", where, "behaviours", bid, needle=r)
            if len(set(req)) != len(req):
                raise self.error("requires lists a constraint twice", where, "behaviours", bid)
            terminal = spec.get("terminal", False)
            if not isinstance(terminal, bool):
                raise self.error("terminal must be true or false", where, "behaviours", bid)
            fb = spec.get("fallback")
            if fb is not None and not isinstance(fb, str):
                raise self.error("fallback must name a behaviour", where, "behaviours", bid)
            if terminal and fb is not None:
                raise self.error("a terminal behaviour has no fallback", where, "behaviours", bid)
            out[bid] = Behaviour(bid, tuple(req), fb, terminal, spec.get("doc", ""))
        terminals = [b for b in out.values() if b.terminal]
        if len(terminals) != 1:
            raise self.error(f"exactly one behaviour must be terminal = true, found "
                             f"{len(terminals)}", "[behaviours]", "behaviours")
        for b in out.values():
            where = f"[behaviours].{b.id}"
            if b.fallback is not None and b.fallback not in out:
                self.structural("fallback_dangling", b.id,
                                f"{b.id} falls back to {b.fallback!r}, which is no behaviour "
                                f"(known: {', '.join(out)})", where, "behaviours", b.id)
            elif b.fallback is None and not b.terminal:
                self.structural("fallback_dangling", b.id,
                                f"{b.id} is not terminal and has no fallback: its chain never "
                                "reaches the terminal behaviour", where, "behaviours", b.id)
        state: dict[str, int] = {}              # 1: on the walk in progress, 2: settled
        for b in out.values():                  # every behaviour walked once: linear
            path, cur = [], b.id
            while cur in out and cur not in state:
                state[cur] = 1
                path.append(cur)
                cur = out[cur].fallback
            if cur in out and state.get(cur) == 1:   # the walk met itself: a loop
                loop = path[path.index(cur):]
                for x in loop:
                    cyc = " -> ".join(loop[loop.index(x):] + loop[:loop.index(x)] + [x])
                    self.structural("fallback_cycle", x, f"fallback chain loops: {cyc}",
                                    f"[behaviours].{x}", "behaviours", x)
            for x in path:
                state[x] = 2
        return out

    def properties(self, items, scope: Scope) -> list[Property]:
        if not isinstance(items, list):
            raise self.error("properties is written as [[properties]] tables", "[[properties]]")
        out, seen = [], set()
        for i, p in enumerate(items):
            where = f"[[properties]] #{i + 1}"
            if not isinstance(p, dict) or not isinstance(p.get("id"), str) or "claim" not in p:
                raise self.error("a property needs id = \"...\" and claim = \"...\"", where,
                                 "properties", None, nth=i)
            if p["id"] in seen:
                raise self.error(f"duplicate property id {p['id']!r}", where, "properties", "id", nth=i)
            seen.add(p["id"])
            node = self.expr(p["claim"], scope, f"{where} ({p['id']}) claim", "properties", "claim", i)
            if node.type.kind != "bool":
                raise self.error("claim must be a condition", where, "properties", "claim", nth=i)
            out.append(Property(p["id"], node, p["claim"], p.get("doc", "")))
        return out

    def assumptions(self, items, scope: Scope) -> list[Assumption]:
        if not isinstance(items, list):
            raise self.error("assumptions are written as [[assumptions]] tables", "[[assumptions]]")
        pscope = Scope(scope.variables, scope.parameters, allow_state=False)
        out, seen = [], set()
        for i, a in enumerate(items):
            where = f"[[assumptions]] #{i + 1}"
            if not isinstance(a, dict) or not isinstance(a.get("id"), str) or "holds" not in a:
                raise self.error("an assumption needs id = \"...\" and holds = \"...\"", where,
                                 "assumptions", None, nth=i)
            if a["id"] in seen:
                raise self.error(f"duplicate assumption id {a['id']!r}", where, "assumptions", "id", nth=i)
            seen.add(a["id"])
            node = self.expr(a["holds"], pscope, f"{where} ({a['id']}) holds", "assumptions", "holds", i)
            if node.type.kind != "bool":
                raise self.error("holds must be a condition", where, "assumptions", "holds", nth=i)
            out.append(Assumption(a["id"], node, a["holds"], a.get("doc", "")))
        return out


MAX_DEGREE = 32


def _degree(root: Node, memo: dict, done: set) -> int:
    """The polynomial degree of an expression in the state variables (a quotient counts
    both parts, a square root its argument), iteratively over the shared DAG; `memo` and
    `done` are shared across calls, so each node is counted once per spec; it stops
    counting far above MAX_DEGREE."""
    from .ir import post_order
    for n in post_order([root], done):
        a = [memo[x] for x in n.args]
        if n.op in ("var", "field"):
            d = 1 if n.type.numeric else 0
        elif n.op in ("mul", "div"):
            d = a[0] + a[1]
        elif n.op == "pow":
            d = a[0] * n.value
        elif n.op == "ite":
            d = max(a[1], a[2])
        else:
            d = max(a, default=0)
        memo[n] = min(d, 10 ** 6)
    return memo[root]


def outer_binders(root: Node) -> tuple[tuple[str, str], ...]:
    """(member name, collection) of the quantifiers not inside another quantifier, in the
    order they are met."""
    out: dict[tuple[str, str], None] = {}
    stack, seen = [root], set()
    while stack:
        n = stack.pop()
        if n in seen:
            continue
        seen.add(n)
        if n.op in QUANTIFIERS:
            out[n.value] = None
            continue
        stack.extend(reversed(n.args))
    return tuple(out)


def _attributes(text: str) -> set[str]:
    """`self.NAME` attribute names an expression mentions (per-member definition order)."""
    import ast as _ast
    from .ir.parse import syntax
    try:
        tree = syntax(text)
    except ExprError:
        return set()
    return {n.attr for n in _ast.walk(tree) if isinstance(n, _ast.Attribute)
            and isinstance(n.value, _ast.Name) and n.value.id == "self"}


def _text(value, limit: int = 60) -> str:
    """A value for a message: huge integers by their size (their decimal text may not even
    be computable), containers item by item, everything cut at `limit` characters."""
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, int) and value.bit_length() > 200:
        return f"<an integer of {value.bit_length()} bits>"
    if isinstance(value, list):
        out = "[" + ", ".join(_text(v, limit) for v in value[:8]) + (", ..." if len(value) > 8 else "") + "]"
    elif isinstance(value, dict):
        out = "{" + ", ".join(f"{k} = {_text(v, limit)}" for k, v in list(value.items())[:8]) + "}"
    else:
        out = repr(value) if isinstance(value, str) else str(value)
    return out if len(out) <= limit else out[:limit] + "..."


def load_spec(path: str | Path, *, lenient: bool = False) -> Spec:
    """Read and check a spec file. lenient=True records structural faults instead of raising."""
    file = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as e:
        raise SpecError(f"cannot read spec: {e.strerror}", file=file) from None
    except UnicodeDecodeError:
        raise SpecError("spec is not UTF-8 text", file=file) from None
    return load_text(text, file, lenient=lenient)


def load_text(text: str, file: str = "<spec>", *, lenient: bool = False) -> Spec:
    try:
        data = tomllib.loads(text)
    except (ValueError, RecursionError) as e:
        if not isinstance(e, tomllib.TOMLDecodeError):
            line = next((i + 1 for i, raw in enumerate(text.splitlines())
                         if re.search(r"[0-9a-fA-F_]{1000}", raw)), None)
            raise SpecError(f"TOML: {str(e)[:200]}", file=file, line=line) from None
        m = re.search(r"\(at line (\d+), column (\d+)\)", str(e))
        msg = re.sub(r"\s*\(at (line \d+, column \d+|end of document)\)", "", str(e))
        end = max(len(text.splitlines()), 1)      # "at end of document": the last line
        raise SpecError(f"TOML syntax: {msg}", file=file,
                        line=int(m.group(1)) if m else end,
                        col=int(m.group(2)) if m else None) from None
    return _Loader(text, file, lenient).load(data)
