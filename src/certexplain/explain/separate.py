"""A counterfactual's lower bound proved member by member.

On a state's instance (members.py) the requirements are one conjunction of atoms, and most
atoms read one member's fields: `all(w.sep >= d for w in workers)` unrolls into an atom per
worker. Put two members in one *part* when some atom reads the actionable fields of both;
the actionable variables of no member (`robot.speed`) are *shared*. Each atom then reads
one part's fields and maybe shared variables (or only shared ones).

The l1 cost is a sum over variables, the l2 cost the root of a sum of squares; write it
cost = shared + sum_p part_p. Give each part p a share l_p >= 0 of the shared cost, with
sum_p l_p <= 1. For every state x that meets the requirements

  cost(x) >= sum_p ( l_p * shared(x_S) + part_p(x_p) ) >= sum_p L_p

where L_p is a proved lower bound of part p's own question: its atoms and the atoms of the
shared variables only, over its fields and its *own copy* of the shared variables, at the
cost l_p * shared + part_p. (Each copy may take the value of x_S; the bound is a
relaxation.) For l2 the same holds for the squares, and the root of the sum of the parts'
bounds squared bounds the cost. Each part's question is tiny — one member's two
coordinates, perhaps the robot's speed — where the whole one (every member at once) is
beyond z3's nonlinear engine within seconds; each is proved by `cost < b` unsat, and a
part whose moves are free of the others' (no shared variable) may improve the candidate
with its own model.

The shares decide how tight the bound is, never whether it is sound. With no shared
variable the bound meets the optimum. With one: equal shares among the parts the
candidate moves, while it leaves the shared variables where they were (no part would pay
its share to move them); where it moves them, each part's share is its pull on them from
the first-order conditions at the candidate (at an optimum the pulls add up to the shared
cost's gradient). If the parts do not meet the candidate, it is polished — with the shared
variables held, each part's own optimum replaces the optimiser's rounded one — and the
parts are asked again. Otherwise the bound stays below the tolerance and the caller goes
on (or says `feasible`): a proved lower bound is only ever what the parts proved. l0 is
decomposed only with no shared variable (the count is then a sum too); linf is not (its
search is already fast).

For l1, a part's question is split into one case per direction of each of its moves
(x >= x0 or x <= x0, at most 2^4 cases): the cost is then linear with no |.| and no slack
variable, and nlsat decides each case in milliseconds where the one with slacks takes
seconds."""
from __future__ import annotations

import copy
import itertools
import math
from dataclasses import dataclass
from fractions import Fraction

from ..ir import REAL, Node, cmp, conj, const, variables
from ..ir.passes import Lowered
from ..ir.passes.cost import Cost, _sum
from ..solve import SAT, UNKNOWN, UNSAT, Deadline
from .problem import Problem, Search, tolerance

MAX_SIGNS = 4            # l1: direction cases for at most this many numeric moves of a part


@dataclass
class Part:
    """One part of a separable question: its free variables (its members' fields and the
    shared variables its atoms read), its atoms, and its share of the shared cost."""
    free: list[str]
    atoms: list[Node]
    shared: list[str]
    share: Fraction = Fraction(0)


def split(prob: Problem, search: Search) -> tuple[list[Part], list[str], list[Node]] | None:
    """(parts, shared variables, atoms of the shared variables only) of the question as
    `search` asks it (pinned and held readings substituted), or None when it does not
    separate into at least two parts over the members of an instance."""
    layout = getattr(prob.spec, "layout", None)
    if layout is None or prob.metric == "linf":
        return None
    keys = {k for s in layout.slots.values() for k in s.keys}
    free = list(search.free)
    owner = {v: prob.spec.variables[v].group for v in free if prob.spec.variables[v].group in keys}
    shared = [v for v in free if v not in owner]
    if prob.metric == "l2" and any(not prob.spec.variables[v].type.numeric for v in free):
        return None                       # sqrt(squares) + discrete terms: not a sum of parts
    if prob.metric == "l0" and shared:
        return None
    body = search.body
    atoms = list(body.args) if body.op == "and" else [body]
    parent = {k: k for k in set(owner.values())}

    def find(k):
        while parent[k] != k:
            parent[k] = k = parent[parent[k]]
        return k
    reads = []
    for a in atoms:
        vs = variables(a)
        ms = sorted({owner[v] for v in vs if v in owner})
        for m in ms[1:]:
            parent[find(m)] = find(ms[0])
        reads.append((a, vs, ms))
    parts: dict[str, Part] = {}
    common = []
    for a, vs, ms in reads:
        if not ms:
            common.append(a)
            continue
        p = parts.setdefault(find(ms[0]), Part([], [], []))
        p.atoms.append(a)
        p.shared.extend(v for v in shared if v in vs and v not in p.shared)
    if len(parts) < 2:
        return None
    for v in free:
        if v in owner and find(owner[v]) in parts:
            parts[find(owner[v])].free.append(v)
    out = list(parts.values())
    held_common = [a for a in common if variables(a) & set(free)]
    if held_common and not any(p.shared for p in out):    # the shared variables' own part
        out.append(Part([], [], []))
    for p in out:
        if p.shared or not p.free:
            p.atoms.extend(held_common)
            p.shared.extend(v for a in held_common for v in shared
                            if v in variables(a) and v not in p.shared)
        p.free.extend(v for v in p.shared if v not in p.free)
    return out, shared, common


class _PartCost(Cost):
    """The cost of one part: its fields at their weights, the shared variables at `share`
    of theirs (rounded down, so that the shares never sum above one); `signs`: for l1, the
    direction of each numeric move (the cost linear, no |.|)."""

    def __init__(self, spec, state, free, metric, shared, share: Fraction, signs=None):
        super().__init__(spec, state, free, metric)
        self.signs = signs or {}
        base = dict(self.weight)
        scale = {v: _down(share) for v in shared if v in self.free}
        zero = const(0.0)
        if metric == "l2":                      # numeric only (split() sees to it)
            sq = []
            for v in self.numeric:
                m = Node("mul", (const(float(base[v])), self.delta[v]), None, REAL)
                m2 = Node("mul", (m, m), None, REAL)
                sq.append(Node("mul", (const(scale[v]), m2), None, REAL) if v in scale else m2)
            self.squares = _sum(sq)
            self.objective = Node("sqrt", (self.squares,), None, REAL)
            return
        for v, k in scale.items():
            w = _down(base[v] * Fraction(k))
            self.weight[v] = Fraction(w)
            self.term[v] = Node("mul", (const(w), Node("abs", (self.delta[v],), None, REAL)), None, REAL) \
                if v in self.numeric else Node("ite", (self.changed[v], const(w), zero), None, REAL)
        self.l1 = self.objective = _sum([self.term[v] for v in self.free])

    def linear(self) -> Lowered:
        if not self.signs:
            return super().linear()
        terms = []
        for v in self.free:
            if v in self.signs:
                d = self.delta[v] if self.signs[v] > 0 else Node("neg", (self.delta[v],), None, REAL)
                terms.append(Node("mul", (const(float(self.weight[v])), d), None, REAL))
            else:
                terms.append(self.term[v])
        return Lowered(_sum(terms), ())

    def directions(self) -> list[Node]:
        """The direction of each signed move, as conditions."""
        zero = const(0.0)
        return [cmp("ge" if s > 0 else "le", self.delta[v], zero) for v, s in self.signs.items()]


def _down(x: Fraction) -> float:
    """The largest float64 <= x."""
    f = float(x)
    while Fraction(f) > x:
        f = math.nextafter(f, -math.inf)
    return f


class _PartQuestion:
    """One part's question: `below(b, count)` — is there a state of the part's atoms with
    the part's cost < b? (For l1, asked in one case per direction of the moves.)"""

    def __init__(self, prob: Problem, part: Part, deadline: Deadline):
        self.prob, self.part, self.deadline = prob, part, deadline
        self.checks = 0
        numeric = [v for v in part.free if prob.spec.variables[v].type.numeric]
        if prob.metric == "l1" and 0 < len(numeric) <= MAX_SIGNS:
            cases = [dict(zip(numeric, s)) for s in itertools.product((1, -1), repeat=len(numeric))]
        else:
            cases = [None]
        self.searches = [self._search(signs) for signs in cases]
        self.cost = self.searches[0].prob.cost
        self.model: dict | None = None

    def _search(self, signs) -> Search:
        prob, part = self.prob, self.part
        sub = copy.copy(prob)
        sub.free = list(part.free)
        sub.numeric = [v for v in part.free if prob.spec.variables[v].type.numeric]
        sub.discrete = [v for v in part.free if not prob.spec.variables[v].type.numeric]
        sub.pinned = list(prob.pinned) + [v for v in prob.free if v not in part.free]
        sub.cost = _PartCost(prob.spec, prob.state, sub.free, prob.metric, part.shared, part.share,
                             signs)
        sub.formula = conj(list(part.atoms) + (sub.cost.directions() if signs else []))
        sub.linear = False
        return Search(sub, self.deadline)

    def cost_of(self, vals: dict) -> Fraction:
        return self.searches[0].prob.cost_of(vals)

    def below(self, bound: Fraction, count: int | None = None) -> str:
        unknown = False
        for s in self.searches:
            r = s.check(objective_below=bound, count_at_most=count)
            self.checks = sum(x.checks for x in self.searches)
            if r == SAT:
                self.model = {v: s.model_vals[v] for v in self.part.free}
                return SAT
            unknown |= r == UNKNOWN
        return UNKNOWN if unknown else UNSAT


def _put_back(parts: list[Part], best: dict, prob: Problem) -> None:
    """Each part whose atoms hold with its members where they were (the shared variables
    as the candidate has them) keeps them there: a local optimiser leaves dust."""
    from ..backends.exact import holds_exactly
    for p in parts:
        own = [v for v in p.free if v not in p.shared]
        if not any(_moved(best[v], prob.state[v]) for v in own):
            continue
        trial = dict(best)
        trial.update({v: prob.state[v] for v in own})
        if holds_exactly(conj(p.atoms), trial):
            best.update({v: prob.state[v] for v in own})


def _shares(parts: list[Part], best: dict, prob: Problem) -> None:
    """The shared cost goes to the parts that read a shared variable and whose members the
    candidate moves, in equal shares (to every part reading one, if it moves none)."""
    readers = [p for p in parts if p.shared]
    moved = [p for p in readers if any(_moved(best[v], prob.state[v])
                                       for v in p.free if v not in p.shared)]
    takers = moved or readers
    for p in parts:
        p.share = Fraction(1, len(takers)) if p in takers else Fraction(0)


def _balanced(parts: list[Part], best: dict, prob: Problem) -> None:
    """Shares from the candidate's first-order conditions, where it moves the shared
    variables: part p's pull on them is what its tight atoms, weighted by the multipliers
    that balance its members' cost gradient, ask of the shared cost's gradient; at the
    optimum the pulls add up to that gradient, and part p's share is its pull's part of
    it (then each part's own optimum leaves the shared variables where the candidate has
    them). A part the candidate does not move gets none. Derivatives are numerical (the
    shares only decide how tight the bound is, never whether it is sound)."""
    import numpy as np
    from ..backends.runtime import compile_expr
    spec, low = prob.spec, prob.low
    shared = [v for v in dict.fromkeys(v for p in parts for v in p.shared)
              if spec.variables[v].type.numeric]
    if not shared or not any(_moved(best[v], prob.state[v]) for v in shared):
        return
    x = {v: float(best[v]) if spec.variables[v].type.numeric else best[v]
         for p in parts for v in p.free}                    # an enum or bool stays itself

    def grad_cost(v):
        d, w = x[v] - float(prob.state[v]), float(spec.variables[v].cost)
        return 2 * w * w * d if prob.metric == "l2" else (w if d > 0 else -w if d < 0 else None)
    gs = np.array([grad_cost(v) or 0.0 for v in shared])
    if not gs.any():
        return

    def grad(f, names):
        out = []
        for v in names:
            h = 1e-7 * (1 + abs(x[v]))
            up, dn = dict(x), dict(x)
            up[v], dn[v] = x[v] + h, x[v] - h
            out.append((f(up) - f(dn)) / (2 * h))
        return np.array(out)
    pulls = []
    for p in parts:
        own = [v for v in p.free if v not in p.shared and spec.variables[v].type.numeric
               and grad_cost(v) is not None and abs(x[v] - float(prob.state[v])) > 1e-7]
        tight = []
        for a in p.atoms:
            try:
                f = compile_expr(low.margin(a), spec, lowering=low)
                if abs(float(f(x))) <= 1e-4:
                    tight.append(f)
            except Exception:               # not computable here: not a tight atom
                continue
        if not own or not tight:
            pulls.append(0.0)
            continue
        G = np.array([grad(f, own) for f in tight]).T           # (own, tight)
        mu = np.clip(np.linalg.lstsq(G, np.array([grad_cost(v) for v in own]), rcond=None)[0], 0, None)
        S = np.array([grad(f, shared) for f in tight]).T        # (shared, tight)
        pulls.append(max(0.0, float((S @ mu) @ gs / (gs @ gs))))
    total = sum(pulls)
    if total <= 0:
        return
    scale = max(total, 1.0)
    for p, pull in zip(parts, pulls):
        p.share = Fraction(pull / scale).limit_denominator(10 ** 12) if pull > 0 else Fraction(0)
    while sum(p.share for p in parts) > 1:
        for p in parts:
            p.share *= Fraction(999999, 1000000)
    rest = [p for p in parts if p.shared and p.free == p.shared]   # the shared variables' part
    if rest:
        rest[0].share = 1 - sum(p.share for p in parts if p is not rest[0])


def _moved(a, b) -> bool:
    if isinstance(a, (bool, str)) or isinstance(b, (bool, str)):
        return a != b
    return Fraction(a) != Fraction(b)


def _short_below(x: Fraction, slack: Fraction) -> Fraction:
    """The shortest decimal in [x - slack, x]."""
    for d in range(1, 40):
        r = Fraction(math.floor(x * 10 ** d), 10 ** d)
        if x - r <= slack:
            return r
    return x


def _root_down(x: Fraction) -> Fraction:
    """A rational <= sqrt(x) within 1e-30."""
    scale = 10 ** 30
    return Fraction(math.isqrt(math.floor(x * scale * scale)), scale)


def separated_bound(prob: Problem, search: Search, best: dict, count: int | None,
                    deadline: Deadline) -> tuple[dict, Fraction] | None:
    """(the candidate, perhaps improved part by part; a proved lower bound on the cost of
    every state meeting the requirements) — or None when the question does not separate.
    The bound meets the candidate within half the tolerance when the parts prove it.

    With shared variables, if the parts do not prove it at once the candidate is polished
    and the parts asked again: with the shared variables held where the candidate has them
    the parts are independent, and each part's own optimum (to an eighth of the tolerance)
    replaces the optimiser's rounded one; the shares are computed anew there."""
    got = split(prob, search)
    if got is None:
        return None
    parts, shared, common = got
    best = dict(best)
    placed = {v for p in parts for v in p.free}
    for v in search.free:                       # read by no atom: nothing needs it moved
        if v not in placed:
            best[v] = prob.state[v]
    _put_back(parts, best, prob)
    questions: list[_PartQuestion] = []
    l2 = prob.metric == "l2"

    def total(cs):
        return _root_down(sum(c * c for c in cs)) if l2 else sum(cs)
    lower = Fraction(0)
    try:
        for polished in (False, True):
            if polished:
                if not shared or deadline.expired():
                    break
                _polish(prob, search, parts, shared, best, deadline, questions)
            _shares(parts, best, prob)
            _balanced(parts, best, prob)
            mine = [_PartQuestion(prob, p, deadline) for p in parts]
            questions += mine
            costs = [q.cost_of(best) for q in mine]

            def budget():
                c = prob.cost_of(best)
                return tolerance(c) / 2 - (c - total(costs))     # shares below one: a loss
            lower = max(lower, total(_tighten(prob, mine, parts, costs, best, budget, count,
                                              deadline, improve=not shared)))
            if prob.cost_of(best) - lower <= tolerance(prob.cost_of(best)) / 2:
                break
    finally:
        search.checks += sum(q.checks for q in questions)
    return best, lower


def _polish(prob, search, parts, shared, best, deadline, questions) -> None:
    """Each part's own optimum with the shared variables held at the candidate's values
    (float64 values, as a state holds them), into best."""
    from ..backends.exact import holds_exactly
    trial = dict(best)
    trial.update({v: Fraction(float(best[v])) for v in shared if prob.spec.variables[v].type.numeric})
    if holds_exactly(search.body, trial) is not True:
        return
    best.update(trial)
    fixed = {v: best[v] for v in shared}
    own = [Part([v for v in p.free if v not in p.shared], [prob.fix(a, fixed) for a in p.atoms], [])
           for p in parts]
    own = [p for p in own if p.free]
    mine = [_PartQuestion(prob, p, deadline) for p in own]
    questions += mine
    costs = [q.cost_of(best) for q in mine]
    _tighten(prob, mine, own, costs, best, lambda: tolerance(prob.cost_of(best)) / 8, None,
             deadline, improve=True)


def _tighten(prob, questions, parts, costs, best, budget, count, deadline, *, improve: bool):
    """Proved lower bounds of each part's cost, bisected until they are within the
    budget (split among the parts) of the part's cost in best; `improve`: a part's cheaper
    model replaces its values in best (the parts are independent). Stops at the first
    part it cannot bound (an unknown, or a cheaper model it may not take)."""
    lowers = [Fraction(0)] * len(parts)
    hopeful = [True] * len(parts)                      # first ask just below the candidate
    while not deadline.expired():
        room = budget()
        open_ = [i for i, c in enumerate(costs) if c > lowers[i]]
        if room <= 0 or not open_:
            break
        each = room / len(open_)
        todo = [i for i in open_ if costs[i] - lowers[i] > each]
        if not todo:
            break
        for i in todo:
            q = questions[i]
            mid = costs[i] - each / 2
            if not hopeful[i]:
                mid = min(mid, (lowers[i] + costs[i]) / 2)
            mid = _short_below(mid, min(each / 2, (mid - lowers[i]) / 2))   # nlsat: short is fast
            hopeful[i] = False
            r = q.below(mid, None if count is None else _count(prob, parts[i], best))
            if r == UNSAT:
                lowers[i] = mid
            elif r == SAT and improve:                    # a cheaper member move: take it
                best.update(q.model)
                costs[i] = q.cost_of(best)
            else:
                return lowers
    return lowers


def _count(prob: Problem, part: Part, best: dict) -> int:
    return sum(1 for v in part.free if _moved(best[v], prob.state[v]))


__all__ = ["split", "separated_bound", "Part"]
