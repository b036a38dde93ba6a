"""Figures (matplotlib, Agg backend: no display needed)."""

from __future__ import annotations

import io

import numpy as np


def monitor_figure(times: np.ndarray, signals: dict[str, np.ndarray], rho: np.ndarray,
                   title: str) -> bytes:
    """PNG bytes: the trace's signals above, the robustness signal below (zero line and
    the satisfied region shaded)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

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
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    return buf.getvalue()
