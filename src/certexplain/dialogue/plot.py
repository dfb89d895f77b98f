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
    """Top-down map of the state at `at` from the lexicon's [lexicon.map] (or every group with
    .x/.y): the robot with its heading, the other points, the zones around the robot (turned
    with its heading), and the counterfactual positions for `target`, if asked."""
    from .lexicon import lexicon_of
    from .maplayout import default_map
    lex = lexicon_of(env)
    anchor = next((a.anchor[0].split(".")[0] for a in lex.actions.values()
                   if a.move is not None and isinstance(a.anchor[0], str)), None)
    layout = lex.map or default_map(env.spec, anchor)
    if layout is None:
        raise QueryError(f"--map needs positions: {env.id} declares none (add [lexicon.map] with the "
                         "robot's x, y and heading, see docs/dialogue.md)")
    rec = trace.at(at) if at is not None else trace.last()
    if rec is None:
        raise QueryError("no decision recorded at that time")
    values = env.values(rec["state"])
    pts = layout.positions(values)
    missing = [label for label, x, y in pts if x is None or y is None]
    (rlabel, rx, ry) = pts[0]
    if rx is None or ry is None:
        raise QueryError(f"--map: the robot's position is unusable at t = {rec['t']:g} "
                         f"({layout.robot.x}, {layout.robot.y})")
    heading = layout.resolve(values, layout.heading)
    heading = 0.0 if heading is None else heading
    fig, ax = plt.subplots(figsize=(7.5, 7))
    centres = {"robot": (rx, ry)}
    centres.update({p.name: (layout.resolve(values, p.x), layout.resolve(values, p.y))
                    for p in layout.points if p.collection is None})
    drawn = []
    for i, z in enumerate(layout.zones):
        r = layout.resolve(values, z.radius)
        cx, cy = centres.get(z.around, (None, None))
        if r is None or cx is None or cy is None:
            continue
        colour = PALETTE[(i + 3) % len(PALETTE)]
        drawn.append({"label": z.label, "radius": r, "around": z.around,
                      "from": None if z.start is None else heading + z.start,
                      "to": None if z.end is None else heading + z.end})
        if z.start is None:
            ax.add_patch(Circle((cx, cy), r, fill=False, ls="--", lw=1.5, color=colour, label=f"{z.label} ({r:g} m)"))
        else:
            ax.add_patch(Wedge((cx, cy), r, heading + z.start, heading + z.end, color=colour, alpha=0.25,
                               label=f"{z.label} ({r:g} m)"))
    ax.plot([rx], [ry], marker="s", ms=14, color="#37474f", ls="", label=rlabel)
    a = math.radians(heading)
    ax.annotate("", (rx + 0.8 * math.cos(a), ry + 0.8 * math.sin(a)), (rx, ry),
                arrowprops={"arrowstyle": "->", "color": "#37474f", "lw": 2})
    info = {"out": str(out), "kind": "map", "t": rec["t"], "behaviour": rec["behaviour"],
            "heading": heading, "points": {}, "zones": drawn, "missing": missing}
    shown = [(rx, ry)]
    for j, (label, x, y) in enumerate(pts[1:]):
        if x is None or y is None:
            continue
        ax.plot([x], [y], marker="o", ms=12, color=PALETTE[(j + 2) % len(PALETTE)], ls="", label=label)
        d = math.hypot(x - rx, y - ry)
        ax.plot([rx, x], [ry, y], color="#777", lw=1)
        ax.annotate(f"{d:.2f} m", ((rx + x) / 2, (ry + y) / 2), fontsize=9, color="#444",
                    xytext=(4, 4), textcoords="offset points")
        info["points"][label] = {"x": x, "y": y, "distance": d}
        shown.append((x, y))
    if target is not None:
        env.check_behaviour(target, "target")
        cf = env.counterfactual(rec["state"], target)
        info["counterfactual"] = {"status": cf.status, "changes": cf.changes}
        if cf.state:
            after = layout.positions(env.values(cf.state))
            for (label, x0, y0), (_, x1, y1) in zip(pts, after):
                if None in (x0, y0, x1, y1) or (x0, y0) == (x1, y1):
                    continue
                ax.plot([x1], [y1], marker="o", ms=12, mfc="none", mec="#2e7d32", mew=2.5, ls="",
                        label=f"{label} for {target} ({cf.status})")
                ax.annotate("", (x1, y1), (x0, y0), arrowprops={"arrowstyle": "->", "color": "#2e7d32", "lw": 1.5})
                shown.append((x1, y1))
    caption = f"t = {rec['t']:g} s  decision: {rec['behaviour']}"
    shown_vars = [c for c in layout.caption if values.get(c) not in (None, "none")]
    if shown_vars:
        caption += "\n" + ", ".join(f"{c.split('.')[-1]}: {_show(values[c])}" for c in shown_vars)
    ax.set_title(caption, fontsize=10, loc="left")
    reach = [layout.resolve(values, z.radius) or 0.0 for z in layout.zones]
    r = max([3.0] + [math.hypot(x - rx, y - ry) + 1.0 for x, y in shown] + [x + 0.5 for x in reach])
    ax.set_xlim(rx - r, rx + r)
    ax.set_ylim(ry - r, ry + r)
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(loc="upper right", fontsize=8, framealpha=0.9)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return info


def _show(v) -> str:
    if isinstance(v, float):
        return f"{v:.2f}"
    return str(v).lower() if isinstance(v, bool) else str(v)
