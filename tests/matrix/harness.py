"""What the matrix tests share: the envelopes, the CLI, numpy columns of states, and a grid search."""
from __future__ import annotations

import contextlib
import functools
import io
import itertools
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from . import reference as R

ROOT = Path(__file__).resolve().parents[2]


@functools.lru_cache(maxsize=None)
def envelope(name: str):
    import certexplain
    return certexplain.load(R.FAMILY[name].spec)


def cli(*args, ok=(0,), process: bool = False, stdin: str | None = None) -> tuple[int, object, str]:
    """`certexplain ARGS`: its exit code, its --json output parsed, and stderr. In this process
    by default (the command line's own `main`: an uncaught exception fails the test), or as
    `python -m certexplain` in a process of its own (with `stdin`, fed to it: its output is then
    left as text), where no traceback may be printed."""
    argv = [str(a) for a in args]
    if process:
        env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
        p = subprocess.run([sys.executable, "-m", "certexplain", *argv], capture_output=True, text=True,
                           env=env, timeout=600, cwd=ROOT, input=stdin)
        code, stdout, stderr = p.returncode, p.stdout, p.stderr
    else:
        from certexplain.cli import main
        out, err = io.StringIO(), io.StringIO()
        cwd = os.getcwd()
        try:
            os.chdir(ROOT)
            with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
                code = main(argv)
        finally:
            os.chdir(cwd)
        stdout, stderr = out.getvalue(), err.getvalue()
    assert "Traceback" not in stderr and "Traceback" not in stdout, stderr
    assert code in ok, (code, stdout[-2000:], stderr[-2000:])
    parsed = json.loads(stdout) if "--json" in argv and stdout.strip() and stdin is None else stdout
    return code, parsed, stderr


def write_state(path: Path, state: dict) -> Path:
    path.write_text(json.dumps(state, allow_nan=True))
    return path


SCALAR_COLUMNS = ("human.x", "human.y", "robot.x", "robot.y", "env.visibility")


def columns(family: R.Family, states: list[dict]) -> dict:
    """numpy columns of states (docs/collections.md's padded member layout): a missing or
    non-numeric real is NaN, an interval reading of an uncertain variable an interval column."""
    def real(v):
        return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else math.nan

    cols: dict = {}
    for k in SCALAR_COLUMNS:
        vals = [s.get(k) for s in states]
        if any(isinstance(v, dict) for v in vals):
            cols[k] = {"lo": np.array([v["lo"] if isinstance(v, dict) and "lo" in v else
                                       (v["value"] - v["pm"] if isinstance(v, dict) else real(v) - family.uncertain[k])
                                       for v in vals]),
                       "hi": np.array([v["hi"] if isinstance(v, dict) and "hi" in v else
                                       (v["value"] + v["pm"] if isinstance(v, dict) else real(v) + family.uncertain[k])
                                       for v in vals])}
        else:
            cols[k] = np.array([real(v) for v in vals])
    cols["human.zone"] = np.array([s["human.zone"] for s in states])
    cols["env.door_closed"] = np.array([s["env.door_closed"] for s in states])
    if family.members:
        w = R.MAX_CREW
        cols["crew"] = np.array([len(s.get("crew", [])) for s in states])
        for f in ("x", "y"):
            cols[f"crew.{f}"] = np.array([[real(m.get(f)) for m in s.get("crew", [])] + [math.nan] * (w - len(s.get("crew", [])))
                                          for s in states])
        cols["crew.role"] = np.array([[m["role"] for m in s.get("crew", [])] + ["picker"] * (w - len(s.get("crew", [])))
                                      for s in states])
    return cols


def batchable(family: R.Family, s: dict) -> bool:
    """States a column can hold: enums and bools present and well typed, member lists within max."""
    if s.get("human.zone") not in R.ZONES or not isinstance(s.get("env.door_closed"), bool):
        return False
    if family.members:
        crew = s.get("crew", [])
        if len(crew) > R.MAX_CREW or any(m.get("role") not in R.ROLES for m in crew):
            return False
    return True


GRID = [i / 2 for i in range(-20, 21)]


def reachable(family: R.Family, state: dict, target: str) -> dict | None:
    """A state permitting the target that differs from `state` in actionable variables only,
    found by a grid search (None when the grid has none). The actionable variables of the
    families fall apart into groups no requirement reads together: the worker's position,
    the worker's zone and the door, and each crew member's position."""
    base = dict(state)
    need = set(family.requires[target])

    def ok(s, cons):
        d = R.decide(family, s)
        return all(d.status[c] == "holds" for c in cons)

    best = dict(base)
    pos = [c for c in ("proximity",) if c in need]
    if pos and not ok(best, pos):
        for x, y in itertools.product(GRID, GRID):
            s = dict(best, **{"human.x": x, "human.y": y})
            if ok(s, pos):
                best = s
                break
    zone = [c for c in ("zone_ok", "dock_quiet") if c in need]
    if zone and not ok(best, zone):
        for z, door in itertools.product(R.ZONES, (True, False)):
            s = dict(best, **{"human.zone": z, "env.door_closed": door})
            if ok(s, zone):
                best = s
                break
    if "crew_clear" in need and not ok(best, ["crew_clear"]) and isinstance(best.get("crew", []), list):
        crew = [dict(m) for m in best.get("crew", [])]
        for i, m in enumerate(crew):
            for x, y in itertools.product(GRID, GRID):
                trial = [dict(mm) for mm in crew]
                trial[i].update(x=x, y=y)
                single = dict(best, crew=[trial[i]])
                if ok(single, ["crew_clear"]):
                    crew[i] = trial[i]
                    break
        best = dict(best, crew=crew)
    return best if R.permits(family, best, target) else None
