"""The figure of a coordinated execution (matplotlib, Agg): virtual times, the
coordination error against time with the topology switches marked, the number of
links over time, and the executed paths."""

from __future__ import annotations

from stlplan.control.coordination import CoordinationResult


def coordination_figure(result: CoordinationResult) -> bytes:
    """A PNG: gamma_i(t) - t (each agent's lead on the wall clock); max |gamma_i -
    gamma_j| (log scale) with the topology switches as vertical lines; which links are
    up over time (one row per link, after drop-outs); the executed x-y paths."""
    import numpy as np

    from stlplan.plot import png, pyplot
    plt = pyplot()

    top = result.topology
    fig, ax = plt.subplots(2, 2, figsize=(11, 7.5))
    for i, a in enumerate(result.agents):
        ax[0, 0].plot(result.times, result.gamma[:, i] - result.times, label=a)
    ax[0, 0].set(xlabel="time", ylabel="gamma_i(t) - t",
                 title="virtual times against the wall clock")
    ax[0, 0].legend(fontsize=8)
    err = np.maximum(result.error, 1e-12)
    ax[0, 1].semilogy(result.times, err, label="max |gamma_i - gamma_j|")
    for t in result.network.switch_times:
        ax[0, 1].axvline(t, color="0.8", lw=0.6)
    ax[0, 1].set(xlabel="time", ylabel="coordination error",
                 title=f"coordination error ({len(result.network.switch_times)} switches; "
                       f"{'guaranteed' if result.guaranteed else 'NOT guaranteed'})")
    ax[0, 1].legend(fontsize=8)
    # one row per link that is ever scheduled: dark where it is up
    pairs = [(i, j) for i in range(top.n) for j in range(top.n) if i != j
             and (top.directed or i < j) and top.scheduled[:, i, j].any()]
    op = "->" if top.directed else "-"
    if pairs:
        up = np.array([top.adjacency[:, i, j] for i, j in pairs])
        ax[1, 0].imshow(up, aspect="auto", cmap="Greys", vmin=0, vmax=1, interpolation="none",
                        extent=(0, top.steps * top.dt, len(pairs) - 0.5, -0.5))
        ax[1, 0].set_yticks(range(len(pairs)),
                            [f"{top.agents[j]} {op} {top.agents[i]}" if top.directed
                             else f"{top.agents[i]} - {top.agents[j]}" for i, j in pairs])
    ax[1, 0].set(xlabel="time", title=f"links up (mu = {result.network.mu:.3g} over T = "
                                      f"{result.network.window:g})")
    for tr in result.executed:
        ax[1, 1].plot(tr.states[:, 0], tr.states[:, 1], label=tr.agent)
        ax[1, 1].plot(tr.states[0, 0], tr.states[0, 1], "o", color="k", ms=3)
    ax[1, 1].set(xlabel="x (m)", ylabel="y (m)", title="executed paths", aspect="equal")
    ax[1, 1].legend(fontsize=8)
    fig.suptitle(f"{result.mission}: arrival spread {result.arrival_spread:.3g}, "
                 f"{result.messages} messages")
    fig.tight_layout()
    return png(fig, dpi=90)
