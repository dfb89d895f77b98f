"""Pictures of a trace (matplotlib, Agg): constraint margins over time with the behaviour
as coloured bands and the asked time marked; and a top-down map of one state."""
from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import Circle, Patch, Wedge  # noqa: E402

from ..errors import QueryError  # noqa: E402

PALETTE = ["#4caf50", "#ffc107", "#ff7043", "#e53935", "#42a5f5", "#ab47bc", "#8d6e63", "#26c6da"]
MAX_POINTS = 20_000


def _records(trace) -> list[dict]:
    """The trace's records, thinned evenly to at most MAX_POINTS (behaviour changes kept)."""
    recs = []
    n = 0
    for r in trace:
        recs.append({"t": r["t"], "behaviour": r["behaviour"], "margins": r["margins"]})
        n += 1
        if len(recs) > 2 * MAX_POINTS:
            keep = [recs[0]] + [x for i, x in enumerate(recs[1:], 1)
                                if i % 2 == 0 or x["behaviour"] != recs[i - 1]["behaviour"]]
            recs = keep
    if not recs:
        raise QueryError(f"{trace.path}: the trace has no decisions to plot")
    return recs


def _bands(recs):
    out, start = [], 0
    for i in range(1, len(recs) + 1):
        if i == len(recs) or recs[i]["behaviour"] != recs[start]["behaviour"]:
            end = recs[i]["t"] if i < len(recs) else recs[-1]["t"]
            out.append((recs[start]["t"], end, recs[start]["behaviour"]))
            start = i
    return out


def plot_timeline(trace, out: str, at: float | None = None, env=None) -> dict:
    """Constraint margins over time, one row each, on the behaviour bands."""
    recs = _records(trace)
    cids = list(recs[0]["margins"])
    behaviours = list(env.spec.behaviours) if env is not None else list(dict.fromkeys(r["behaviour"] for r in recs))
    colour = {b: PALETTE[i % len(PALETTE)] for i, b in enumerate(behaviours)}
    ts = [r["t"] for r in recs]
    bands = _bands(recs)
    rows = len(cids) + 1
    fig, axes = plt.subplots(rows, 1, figsize=(11, 1.05 * rows + 1.2), sharex=True,
                             gridspec_kw={"height_ratios": [0.8] + [1] * len(cids)})
    top = axes[0]
    for a, b, name in bands:
        top.axvspan(a, b, color=colour.get(name, "#999"), alpha=0.9, lw=0)
        if b - a > (ts[-1] - ts[0]) * 0.04:
            top.text((a + b) / 2, 0.5, name, ha="center", va="center", fontsize=9, weight="bold")
    top.set_yticks([])
    top.set_ylabel("behaviour", rotation=0, ha="right", va="center", fontsize=9)
    title = f"{trace.header.get('envelope')} {trace.header.get('version')}: constraint margins (>= 0 holds)"
    top.set_title(title, fontsize=11, loc="left", pad=16)
    for ax, cid in zip(axes[1:], cids):
        ys = [r["margins"].get(cid) for r in recs]
        ys = [float("nan") if y is None else float(y) for y in ys]   # "Infinity" / "-Infinity" too
        for a, b, name in bands:
            ax.axvspan(a, b, color=colour.get(name, "#999"), alpha=0.15, lw=0)
        ax.axhline(0, color="black", lw=0.8)
        ax.plot(ts, ys, color="#1a237e", lw=1.4)
        neg = [y if y < 0 else float("nan") for y in ys]
        ax.plot(ts, neg, color="#c62828", lw=2.2)
        ax.set_ylabel(cid, rotation=0, ha="right", va="center", fontsize=9)
        ax.tick_params(labelsize=8)
        ax.grid(axis="y", alpha=0.3)
    if at is not None:
        for ax in axes:
            ax.axvline(at, color="black", ls="--", lw=1.2)
        rec = trace.at(at)
        axes[0].annotate(f"asked: t = {at:g} ({rec['behaviour'] if rec else '-'})", (at, 1.02),
                         xycoords=("data", "axes fraction"), fontsize=9, ha="center", va="bottom")
    axes[-1].set_xlabel("time (s)")
    handles = [Patch(color=colour[b], label=b) for b in behaviours if any(x[2] == b for x in bands)]
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=9, frameon=False)
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return {"out": str(out), "kind": "timeline", "records": len(recs), "constraints": cids,
            "bands": [{"from": a, "to": b, "behaviour": n} for a, b, n in bands]}


def plot_map(env, trace, out: str, at: float | None = None, target: str | None = None) -> dict:
    """Top-down map of the state at `at`: the drawing model (`certexplain.view.scene`, the same
    the `view` page draws) rendered with matplotlib: the robot with its heading, the points,
    the members of every collection, the occluder, the zones (turned with the heading), and
    the counterfactual positions for `target`, if asked."""
    from ..view.scene import scene
    rec = trace.at(at) if at is not None else trace.last()
    if rec is None:
        raise QueryError("no decision recorded at that time")
    sc = scene(env, rec, target=target)
    fig, ax = plt.subplots(figsize=(7.5, 7))
    info = {"out": str(out), "kind": "map", "t": rec["t"], "behaviour": rec["behaviour"],
            "heading": sc.heading, "points": {}, "zones": [], "missing": sc.missing,
            "entities": sc.names()}
    robot = sc.get("robot")
    for e in sc.entities:
        _draw(ax, e, robot, sc.heading, info)
    if sc.counterfactual is not None:
        info["counterfactual"] = {"status": sc.counterfactual["status"], "changes": sc.counterfactual["changes"]}
    ax.set_title("\n".join(sc.caption), fontsize=10, loc="left")
    x0, x1, y0, y1 = sc.bounds
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(loc="upper right", fontsize=8, framealpha=0.9)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return info


def _draw(ax, e, robot, heading: float, info: dict) -> None:
    """One entity of the scene on the axes (and in the JSON summary)."""
    if e.kind == "zone":
        info["zones"].append({"label": e.label, "radius": e.radius, "around": e.around,
                              "from": e.start, "to": e.end})
        if e.start is None:
            ax.add_patch(Circle((e.x, e.y), e.radius, fill=False, ls="--", lw=1.5, color=e.colour,
                                label=f"{e.label} ({e.radius:g} m)"))
        else:
            ax.add_patch(Wedge((e.x, e.y), e.radius, e.start, e.end, color=e.colour, alpha=0.25,
                               label=f"{e.label} ({e.radius:g} m)"))
    elif e.kind == "robot":
        ax.plot([e.x], [e.y], marker="s", ms=14, color=e.colour, ls="", label=e.label)
        a = math.radians(heading)
        ax.annotate("", (e.x + 0.8 * math.cos(a), e.y + 0.8 * math.sin(a)), (e.x, e.y),
                    arrowprops={"arrowstyle": "->", "color": e.colour, "lw": 2})
    elif e.kind == "occluder":
        ax.plot([e.x], [e.y], marker="X", ms=16, color=e.colour, ls="", label=e.label)
    elif e.kind in ("point", "member"):
        ax.plot([e.x], [e.y], marker="o", ms=12 if e.kind == "point" else 10, color=e.colour, ls="",
                label=e.label)
        ax.plot([robot.x, e.x], [robot.y, e.y], color="#777", lw=1)
        ax.annotate(f"{e.distance:.2f} m", ((robot.x + e.x) / 2, (robot.y + e.y) / 2), fontsize=9,
                    color="#444", xytext=(4, 4), textcoords="offset points")
        info["points"][e.label] = {"x": e.x, "y": e.y, "distance": e.distance}
    else:                                   # a moved position: counterfactual or what-if
        ax.plot([e.x], [e.y], marker="o", ms=12, mfc="none", mec=e.colour, mew=2.5, ls="", label=e.label)
        ax.annotate("", (e.x, e.y), (e.from_x, e.from_y),
                    arrowprops={"arrowstyle": "->", "color": e.colour, "lw": 1.5})
