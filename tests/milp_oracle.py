"""An independent oracle for linear counterfactuals: random linear envelopes described as
data, rendered to TOML for certexplain, and the same question written directly as a MILP
for HiGHS (big-M disjunctions from the ranges, slack variables for |x - x0|) — no code of
certexplain's IR, lowering or backends is used to build it."""
from __future__ import annotations

import math
import random
from dataclasses import dataclass

import highspy
import numpy as np

LO, HI = -20.0, 20.0


@dataclass
class Case:
    names: list[str]             # variables, "g.xi"
    actionable: list[bool]
    cost: list[float]
    constraints: list[list[tuple[list[float], float]]]   # each: OR of atoms a.x >= b
    state: list[float]

    def toml(self) -> str:
        lines = ['[envelope]', 'id = "oracle"', 'version = "1"']
        groups: dict[str, list[int]] = {}
        for i, n in enumerate(self.names):
            groups.setdefault(n.split(".")[0], []).append(i)
        for g, idx in groups.items():
            lines.append(f"[state.{g}]")
            for i in idx:
                lines.append(f'{self.names[i].split(".")[1]} = {{ type = "real", range = [{LO}, {HI}], '
                             f'actionable = {str(self.actionable[i]).lower()}, cost = {self.cost[i]} }}')
        for k, atoms in enumerate(self.constraints):
            text = " or ".join("(" + " + ".join(f"{a!r}*{n}" for a, n in zip(coef, self.names) if a)
                               + f" >= {b!r})" for coef, b in atoms)
            lines += [f"[constraints.c{k}]", f'holds = "{text}"']
        req = ", ".join(f'"c{k}"' for k in range(len(self.constraints)))
        lines += ["[behaviours]", f'go = {{ requires = [{req}], fallback = "stop" }}',
                  "stop = { terminal = true }", "[policy]", 'nominal = "go"']
        return "\n".join(lines) + "\n"

    def state_dict(self) -> dict:
        return dict(zip(self.names, self.state))


def random_case(rng: random.Random) -> Case:
    n = rng.randint(2, 4)
    names = [f"{rng.choice(['human', 'env', 'robot'])}.x{i}" for i in range(n)]
    actionable = [rng.random() < 0.8 for _ in range(n)]
    if not any(actionable):
        actionable[0] = True
    cost = [rng.choice([0.5, 1.0, 2.0]) for _ in range(n)]
    constraints = []
    for _ in range(rng.randint(1, 3)):
        atoms = []
        for _ in range(rng.choice([1, 1, 2])):
            coef = [rng.choice([0, 0, 1, -1, 2, -2, 1.5, -1.5, 3]) for _ in range(n)]
            if not any(coef):
                coef[rng.randrange(n)] = 1
            atoms.append((coef, round(rng.uniform(-15, 35), 1)))
        constraints.append(atoms)
    state = [round(rng.uniform(LO, HI), 2) for _ in range(n)]
    return Case(names, actionable, cost, constraints, state)


def oracle(case: Case, metric: str, *, count_limit: int | None = None):
    """(status, cost) of the question, by one HiGHS solve; l0: (status, (count, l1))."""
    n = len(case.names)
    h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    h.setOptionValue("mip_rel_gap", 0.0)
    h.setOptionValue("mip_abs_gap", 1e-10)
    h.setOptionValue("primal_feasibility_tolerance", 1e-10)
    h.setOptionValue("mip_feasibility_tolerance", 1e-10)
    inf = highspy.kHighsInf
    x = []
    for i in range(n):
        if case.actionable[i]:
            x.append(h.addVariable(LO, HI))
        else:
            x.append(h.addVariable(case.state[i], case.state[i]))
    d = [h.addVariable(0, inf) for _ in range(n)]
    for i in range(n):
        h.addConstr(d[i] - x[i] >= -case.state[i])
        h.addConstr(d[i] + x[i] >= case.state[i])
    for atoms in case.constraints:
        ys = [h.addBinary() for _ in atoms]
        h.addConstr(sum(ys) >= 1)
        for (coef, b), y in zip(atoms, ys):
            lo = sum(min(a * LO, a * HI) for a in coef)           # least value of a.x
            big = b - lo
            h.addConstr(sum(a * xi for a, xi in zip(coef, x)) - big * y >= b - big)
    if metric == "l0":
        c = [h.addBinary() for _ in range(n)]
        for i in range(n):
            h.addConstr(d[i] - 2 * (HI - LO) * c[i] <= 0)
        h.minimize(sum(c))
        if h.getModelStatus() != highspy.HighsModelStatus.kOptimal:
            return "infeasible", None
        k = round(h.getInfo().objective_function_value)
        h.addConstr(sum(c) <= k)
        h.minimize(sum(w * di for w, di in zip(case.cost, d)))
        return "optimal", (k, h.getInfo().objective_function_value)
    if metric == "linf":
        t = h.addVariable(0, inf)
        for i in range(n):
            h.addConstr(t - case.cost[i] * d[i] >= 0)
        h.minimize(t)
    else:
        h.minimize(sum(w * di for w, di in zip(case.cost, d)))
    if h.getModelStatus() != highspy.HighsModelStatus.kOptimal:
        return "infeasible", None
    return "optimal", h.getInfo().objective_function_value


def permitted_now(case: Case) -> bool:
    s = case.state
    return all(any(sum(a * v for a, v in zip(coef, s)) >= b for coef, b in atoms)
               for atoms in case.constraints)


__all__ = ["Case", "random_case", "oracle", "permitted_now", "math", "np"]
