"""A scenario TOML for each matrix family (docs/dialogue.md, Scenario format): a worker walks
up to the robot and away, the view dims and clears, the worker visits the dock and the cell,
and (with collections) crew members come and go. 8 ticks a second: t is exact in binary."""
from __future__ import annotations

from .reference import Family

BASE = """[scenario]
id = "matrix-{name}"
envelope = "matrix-{name}"
rate = 8
duration = 7

[[keyframes]]
t = 0
"human.x" = 6.0
"human.y" = 0.5
"human.zone" = "aisle"
"robot.x" = 0.0
"robot.y" = 0.0
"env.visibility" = 0.9
"env.door_closed" = true
{crew0}
[[keyframes]]
t = 1.5
"human.x" = 1.0
"env.visibility" = 0.9
{crew1}
[[keyframes]]
t = 2.5
"human.x" = 4.0
"env.visibility" = 0.45
"human.zone" = "dock"

[[keyframes]]
t = 3.5
"env.visibility" = 0.95
"human.zone" = "cell"
"env.door_closed" = false
{crew2}
[[keyframes]]
t = 4.5
"env.door_closed" = true
"human.zone" = "aisle"
"env.visibility" = 0.61
{crew3}
[[keyframes]]
t = 7
"human.x" = 8.0
"env.visibility" = 0.99

[[events]]
t = 2.75
say = "why did you slow down?"
"""

CREW = [
    'crew = [{ id = "ana", x = 5.0, y = 3.0, role = "picker" }]',
    'crew = [{ id = "ana", x = 1.0, y = 0.5, role = "picker" }, { id = "bo", x = -4.0, y = 2.0, role = "visitor" }]',
    'crew = [{ id = "bo", x = -4.0, y = 2.0, role = "visitor" }, { id = "cy", x = 3.0, y = -3.0, role = "visitor" }]',
    "crew = []",
]


def scenario_toml(family: Family) -> str:
    crew = {f"crew{i}": (CREW[i] + "\n" if family.members else "") for i in range(4)}
    return BASE.format(name=family.name, **crew)
