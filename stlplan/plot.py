"""Figures (matplotlib, Agg backend: no display needed), and the pieces every figure
module shares: ``pyplot``, ``png``, ``workspace_frame``."""

from __future__ import annotations

import io

import numpy as np


def pyplot():
    """``matplotlib.pyplot`` on the Agg backend (figures are written as files)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def png(fig, dpi: int = 110) -> bytes:
    """The figure as PNG bytes; the figure is closed."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    pyplot().close(fig)
    return buf.getvalue()


def workspace_frame(ax, mission) -> None:
    """The workspace outline, the axes limited to it, equal scales."""
    from matplotlib.patches import Polygon as Patch
    ws = mission.workspace.polygon
    ax.add_patch(Patch(list(ws.exterior.coords), fill=False, lw=1.5, color="black"))
    xmin, ymin, xmax, ymax = ws.bounds
    ax.set_xlim(xmin, xmax)
    ax.set_ylim(ymin, ymax)
    ax.set_aspect("equal")


def monitor_figure(times: np.ndarray, signals: dict[str, np.ndarray], rho: np.ndarray,
                   title: str) -> bytes:
    """PNG bytes: the trace's signals above, the robustness signal below (zero line and
    the satisfied region shaded)."""
    plt = pyplot()

    fig, (top, bottom) = plt.subplots(2, 1, sharex=True, figsize=(8, 5.5))
    for name, values in signals.items():
        top.plot(times, values, label=name, lw=1.2)
    top.set_ylabel("signal")
    if len(signals) <= 12:
        top.legend(loc="upper right", fontsize=8)
    top.set_title(title, fontsize=9)
    t = times[: len(rho)]
    finite = np.where(np.isfinite(rho), rho, np.nan)
    bottom.plot(t, finite, color="black", lw=1.4, label="robustness")
    bottom.axhline(0.0, color="grey", lw=0.8)
    bottom.fill_between(t, 0, np.nan_to_num(finite, nan=0.0), where=np.nan_to_num(finite) > 0,
                        color="tab:green", alpha=0.25, label="satisfied")
    bottom.fill_between(t, 0, np.nan_to_num(finite, nan=0.0), where=np.nan_to_num(finite) <= 0,
                        color="tab:red", alpha=0.25, label="violated")
    bottom.set_xlabel("time")
    bottom.set_ylabel("robustness")
    bottom.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    return png(fig)


def formula_windows(f, horizon: float, offset: tuple[float, float] = (0.0, 0.0)
                    ) -> list[tuple[str, float, float]]:
    """The absolute time windows (time units) in which the formula's temporal operators
    look, evaluated at t = 0: ``G[0,10] F[0,2] A`` gives G's [0, 10] and F's [0, 12]
    (the inner window slides over the outer one). Unbounded ends stop at ``horizon``."""
    from stlplan.logic import ast
    from stlplan.logic.printer import to_text

    out = []
    lo, hi = offset
    if isinstance(f, ast.Eventually | ast.Always | ast.Until | ast.Release):
        a = f.interval.lo
        b = horizon if f.interval.hi is None or not np.isfinite(f.interval.hi) else f.interval.hi
        lo, hi = lo + a, min(hi + b, horizon)
        text = to_text(f)
        out.append((text if len(text) <= 40 else text[:37] + "...", lo, hi))
        if isinstance(f, ast.Until | ast.Release):     # the left operand is read from t on
            return (out + formula_windows(f.lhs, horizon, (offset[0], hi))
                    + formula_windows(f.rhs, horizon, (lo, hi)))
    for c in ast.children(f):
        out += formula_windows(c, horizon, (lo, hi))
    return out


def time_figure(mission, plan) -> bytes:
    """PNG bytes: every agent's states and inputs against time (one panel each for
    states and inputs per agent), with the windows of the formula's temporal operators
    (``formula_windows``) shaded and named, except those that span the whole horizon."""
    plt = pyplot()

    windows, spans = [], set()
    for r in mission.requirements:           # a window spanning the horizon says nothing
        for w in formula_windows(r.formula, mission.horizon):
            if w[1:] not in spans and w[1:] != (0.0, mission.horizon):
                spans.add(w[1:])
                windows.append(w)
    windows = windows[:8]
    colours = plt.get_cmap("tab10")
    panels = [(tr, kind) for tr in plan.trajectories for kind in ("states", "inputs")
              if getattr(tr, kind).shape[1]]
    fig, axes = plt.subplots(len(panels), 1, sharex=True, squeeze=False,
                             figsize=(8, 1.9 * len(panels) + 0.8))
    for ax, (tr, kind) in zip(axes[:, 0], panels, strict=True):
        names = tr.state_names if kind == "states" else tr.input_names
        values = getattr(tr, kind)
        t = tr.times if kind == "states" else tr.times[:-1]
        for j, name in enumerate(names):
            if kind == "states":
                ax.plot(t, values[:, j], lw=1.2, label=name)
            else:
                ax.step(t, values[:, j], where="post", lw=1.2, label=name)
        for k, (_, a, b) in enumerate(windows):
            ax.axvspan(a, b, color=colours(k), alpha=0.08, lw=0)
        ax.set_ylabel(f"{tr.agent} {kind}", fontsize=8)
        ax.legend(loc="upper right", fontsize=7, ncol=min(len(names), 5))
    top = axes[0, 0]
    for k, (text, a, b) in enumerate(windows):
        top.annotate(f"{text}  [{a:g}, {b:g}]", xy=(0.01, 1.02 + 0.09 * k),
                     xycoords="axes fraction", fontsize=7, color=colours(k))
    axes[-1, 0].set_xlabel("time")
    fig.tight_layout()
    return png(fig)


def plan_figure(mission, plan) -> bytes:
    """PNG bytes: workspace, regions (blue), obstacles (grey; moving ones drawn at a few
    of the times the agents pass, doors hatched), trajectories with time marks."""
    from matplotlib.patches import Polygon as Patch
    plt = pyplot()

    fig, ax = plt.subplots(figsize=(6.5, 6.5))
    workspace_frame(ax, mission)
    times = plan.trajectories[0].times
    for r in mission.regions.values():
        if not r.obstacle:
            ax.add_patch(Patch(list(r.shape.polygon.exterior.coords), color="tab:blue",
                               alpha=0.3))
            cx, cy = r.shape.polygon.centroid.coords[0]
            ax.annotate(r.name, (cx, cy), ha="center", va="center", fontsize=9)
            continue
        moments = times[:: max(1, len(times) // 5)] if r.velocity else times[:1]
        for k, t in enumerate(moments):
            poly = r.at(float(t)) if r.velocity else r.shape.polygon
            if poly is None:
                continue
            ax.add_patch(Patch(list(poly.exterior.coords), color="grey",
                               alpha=0.6 if k == 0 else 0.25,
                               hatch="//" if r.closed else None))
        cx, cy = r.shape.polygon.centroid.coords[0]
        ax.annotate(r.name, (cx, cy), ha="center", va="center", fontsize=8, color="white")
    for tr in plan.trajectories:
        x, y = tr.states[:, tr.state_names.index("x")], tr.states[:, tr.state_names.index("y")]
        ax.plot(x, y, "-o", ms=2.5, lw=1.3, label=tr.agent)
        step = max(1, len(tr.times) // 8)
        for k in range(0, len(tr.times), step):
            ax.annotate(f"{tr.times[k]:g}", (x[k], y[k]), fontsize=7, xytext=(3, 3),
                        textcoords="offset points")
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title(f"{mission.name}: robustness {plan.robustness:.3g} ({plan.status})", fontsize=9)
    fig.tight_layout()
    return png(fig)
