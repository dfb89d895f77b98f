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
        ys = [float("nan") if y is None else y for y in ys]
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
    """Top-down map of the state at `at`: robot, worker, the d_min circle, the guidance zone,
    and the counterfactual worker position for `target`, if asked."""
    spec = env.spec
    for v in ("human.x", "human.y", "robot.x", "robot.y"):
        if v not in spec.variables:
            raise QueryError(f"--map needs positions: {v} is not a variable of {env.id}")
    rec = trace.at(at) if at is not None else trace.last()
    if rec is None:
        raise QueryError("no decision recorded at that time")
    s = rec["state"]
    rx, ry, hx, hy = s["robot.x"], s["robot.y"], s["human.x"], s["human.y"]
    fig, ax = plt.subplots(figsize=(7.5, 7))
    P = {p: q.value for p, q in spec.parameters.items()}
    if "d_min" in P:
        ax.add_patch(Circle((rx, ry), P["d_min"], fill=False, ls="--", lw=1.5, color="#c62828",
                            label=f"d_min = {P['d_min']:g} m"))
    if "guide_radius" in P:
        ax.add_patch(Wedge((rx, ry), P["guide_radius"], 180, 360, color="#42a5f5", alpha=0.25,
                           label=f"guidance zone ({P['guide_radius']:g} m, right side for heading +x)"))
        if "guide_min" in P:
            ax.add_patch(Circle((rx, ry), P["guide_min"], fill=False, ls=":", color="#1565c0",
                                label=f"guide clearance {P['guide_min']:g} m"))
    ax.plot([rx], [ry], marker="s", ms=14, color="#37474f", ls="", label="robot")
    ax.plot([hx], [hy], marker="o", ms=12, color="#ef6c00", ls="", label="worker")
    sep = math.hypot(hx - rx, hy - ry)
    ax.plot([rx, hx], [ry, hy], color="#777", lw=1)
    ax.annotate(f"{sep:.2f} m", ((rx + hx) / 2, (ry + hy) / 2), fontsize=9, color="#444",
                xytext=(4, 4), textcoords="offset points")
    pts = [(rx, ry), (hx, hy)]
    info = {"out": str(out), "kind": "map", "t": rec["t"], "behaviour": rec["behaviour"],
            "separation": sep}
    if target is not None:
        from . import grounding
        env.check_behaviour(target, "target")
        cf = grounding.counterfactual(env, s, target)
        info["counterfactual"] = {"status": cf.get("status"), "changes": cf.get("changes")}
        st = cf.get("state")
        if st:
            tx, ty = st["human.x"], st["human.y"]
            ax.plot([tx], [ty], marker="o", ms=12, mfc="none", mec="#2e7d32", mew=2.5, ls="",
                    label=f"worker for {target} ({cf.get('status')})")
            ax.annotate("", (tx, ty), (hx, hy), arrowprops={"arrowstyle": "->", "color": "#2e7d32", "lw": 1.5})
            pts.append((tx, ty))
    occ = [f"{k.split('.')[-1]}: {v}" for k, v in s.items() if k.startswith("env.") and isinstance(v, str) and v != "none"]
    vis = s.get("env.visibility")
    caption = f"t = {rec['t']:g} s  decision: {rec['behaviour']}"
    if vis is not None:
        caption += f"  visibility {vis:.2f}"
    if occ:
        caption += "\n" + ", ".join(occ)
    ax.set_title(caption, fontsize=10, loc="left")
    r = max(3.0, max(math.hypot(x - rx, y - ry) for x, y in pts) + 1.0)
    ax.set_xlim(rx - r, rx + r)
    ax.set_ylim(ry - r, ry + r)
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.set_xlabel("x (m, east)")
    ax.set_ylabel("y (m, north)")
    ax.legend(loc="upper right", fontsize=8, framealpha=0.9)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return info
