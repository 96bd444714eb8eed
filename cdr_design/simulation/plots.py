"""PNG figures of a simulation, after the paper's Figs. 1-3 (matplotlib, Agg backend).

``fig1_first_state.png``  the first state of every agent (the paper's speeds, Fig. 1)
``fig2_states.png``       every state, one panel each, labelled by ``system.states`` (Fig. 2)
``fig3_inputs.png``       the consensus disturbance-rejection inputs u_i (Fig. 3)
``fig4_disagreement.png`` disagreement and observer error on a log scale
``fig5_gains.png``        the adaptive gains c_ij (adaptive design only)
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Iterator

import numpy as np

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["FIGURES", "write_figures", "iter_figures"]

#: Every figure's file name, in the order they are drawn (fig5 only for the adaptive design).
FIGURES = ("fig1_first_state.png", "fig2_states.png", "fig3_inputs.png", "fig4_disagreement.png",
           "fig5_gains.png")


def _agent_label(names, i, leader):
    return f"agent {names[i]}" + (" (leader)" if leader == i else "")


def _per_agent(ax, t, series, names, leader):
    for i in range(series.shape[1]):
        ax.plot(t, series[:, i], lw=1.6 if i == leader else 1.0,
                ls="--" if i == leader else "-", label=_agent_label(names, i, leader))


def iter_figures(spec, sim) -> Iterator[tuple[str, "Figure"]]:
    """``(file name, matplotlib Figure)`` of each figure, one at a time (a figure of
    10^5 agents holds 10^5 lines: the writer saves and drops each before the next).
    The object API only: no pyplot, no window, nothing shown."""
    from matplotlib.figure import Figure

    names, leader = spec.graph.agents, sim.leader
    states = spec.system.states or tuple(f"x{k + 1}" for k in range(spec.system.n))
    inputs = spec.system.inputs or tuple(f"u{k + 1}" for k in range(spec.system.m))
    many = len(names) > 12  # legends only for small networks
    t = sim.t

    failed = [c.key for c in getattr(sim, "checks", ()) if c.failed]

    def finished(fig):
        if failed:  # never mistaken for the record of a verified run
            fig.suptitle(f"FAILED RUN: {', '.join(failed)}", color="red", fontsize=10, fontweight="bold")
        fig.tight_layout()
        return fig

    fig = Figure(figsize=(7, 4))
    ax = fig.add_subplot()
    _per_agent(ax, t, sim.x[:, :, 0], names, leader)
    ax.set(xlabel="t (s)", ylabel=states[0], title=f"{spec.name}: {states[0]} of every agent")
    if not many:
        ax.legend(fontsize=8)
    yield "fig1_first_state.png", finished(fig)

    def panels(series, labels, title):
        """One panel per component of ``series`` (T, N, k), every agent in each."""
        k = series.shape[2]
        fig = Figure(figsize=(7, 2.0 * k + 0.8))
        axes = fig.subplots(k, 1, sharex=True, squeeze=False)
        for j in range(k):
            _per_agent(axes[j, 0], t, series[:, :, j], names, leader)
            axes[j, 0].set_ylabel(labels[j])
        axes[0, 0].set_title(f"{spec.name}: {title}")
        axes[-1, 0].set_xlabel("t (s)")
        if not many:
            axes[0, 0].legend(fontsize=7, ncol=3)
        return finished(fig)

    yield "fig2_states.png", panels(sim.x, states, "all states")
    yield "fig3_inputs.png", panels(sim.u, inputs, "disturbance-rejection inputs u_i")

    fig = Figure(figsize=(7, 4))
    ax = fig.add_subplot()
    floor = np.finfo(float).tiny
    ref = "leader" if leader is not None else "network mean"
    ax.semilogy(t, np.maximum(sim.disagreement, floor), label=f"max_i ||x_i - x_{ref}||")
    ax.semilogy(t, np.maximum(sim.observer_error, floor), label="observer-error disagreement")
    ax.axhline(spec.simulation.tolerance * sim.disagreement[0], color="k", ls=":", lw=1,
               label="tolerance x initial disagreement")
    ax.set(xlabel="t (s)", title=f"{spec.name}: disagreement (log scale)")
    ax.legend(fontsize=8)
    yield "fig4_disagreement.png", finished(fig)

    if leader is not None and len(names) > 1:
        yield "fig6_string.png", finished(_string_figure(spec, sim))

    if sim.gains is not None:
        fig = Figure(figsize=(7, 4))
        ax = fig.add_subplot()
        ax.plot(t, sim.gains, lw=1.0)
        ax.set(xlabel="t (s)", ylabel="c_ij", title=f"{spec.name}: adaptive gains, one per edge")
        yield "fig5_gains.png", finished(fig)


def _string_figure(spec, sim):
    """Each follower's peak observer error over ``||e(0)||`` against its depth (links from the
    leader), with the certified transient bound drawn when the run has one (docs/maths.md M21)."""
    from matplotlib.figure import Figure

    from cdr_design.synthesis.graph import follower_block, laplacian
    from cdr_design.synthesis.transient import depths

    lbar, followers = follower_block(laplacian(spec.graph.adjacency()), sim.leader)
    dep = depths(lbar)
    norm, peak = sim.error_transient
    start = float(norm[0]) if norm[0] > 0 else 1.0
    fig = Figure(figsize=(7, 4))
    ax = fig.add_subplot()
    x = dep if dep is not None else np.arange(1, followers.size + 1)
    ax.semilogy(x, np.maximum(peak[followers] / start, np.finfo(float).tiny), "o", ms=3,
                label="measured max_t ||e_i(t)|| / ||e(0)||")
    check = next((c for c in sim.checks if c.key == "sim.transient" and c.bound is not None), None)
    if check is not None:
        ax.axhline(check.bound, color="r", ls="--", lw=1, label=f"certified bound rho = {check.bound:.3g}")
    from matplotlib.ticker import MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(integer=True))  # depths and follower numbers are whole
    ax.set(xlabel="depth (links from the leader)" if dep is not None else "follower (the followers have a cycle)",
           ylabel="peak observer error / ||e(0)||", title=f"{spec.name}: observer error along the network")
    ax.legend(fontsize=8, loc="best")
    return fig


def write_figures(spec, sim, folder: str | Path, out=None) -> list[Path]:
    """Write the figures into ``folder`` (created if needed); returns their paths, and
    adds each to ``out`` (a :class:`cdr_design.files.OutputSet`) as soon as it is in place,
    so that an interrupted run can take them back.  Each goes through
    :func:`cdr_design.files.write_bytes_atomic`: the output-path rule, and never a
    half-written PNG."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from cdr_design.files import write_bytes_atomic

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, fig in iter_figures(spec, sim):
        FigureCanvasAgg(fig)
        path = write_bytes_atomic(folder / name, lambda fh, f=fig: f.savefig(fh, dpi=110, format="png"), "--plots")
        paths.append(out.add(path) if out is not None else path)
    return paths
