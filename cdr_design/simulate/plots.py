"""PNG figures of a simulation, after the paper's Figs. 1-3 (matplotlib, Agg backend).

``fig1_first_state.png``  the first state of every agent (the paper's speeds, Fig. 1)
``fig2_states.png``       every state, one panel each, labelled by ``system.states`` (Fig. 2)
``fig3_inputs.png``       the consensus disturbance-rejection inputs u_i (Fig. 3)
``fig4_disagreement.png`` disagreement and observer error on a log scale
``fig5_gains.png``        the adaptive gains c_ij (adaptive design only)
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["write_figures"]


def _agent_label(names, i, leader):
    return f"agent {names[i]}" + (" (leader)" if leader == i else "")


def _per_agent(ax, t, series, names, leader):
    for i in range(series.shape[1]):
        ax.plot(t, series[:, i], lw=1.6 if i == leader else 1.0,
                ls="--" if i == leader else "-", label=_agent_label(names, i, leader))


def write_figures(spec, sim, folder: str | Path, written: list[Path] | None = None) -> list[Path]:
    """Write the figures into ``folder`` (created if needed); returns their paths, and
    appends each to ``written`` as soon as it is in place (so that an interrupted run
    can take them back)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    names, leader = spec.graph.agents, sim.leader
    states = spec.system.states or tuple(f"x{k + 1}" for k in range(spec.system.n))
    inputs = spec.system.inputs or tuple(f"u{k + 1}" for k in range(spec.system.m))
    many = len(names) > 12  # legends only for small networks
    t = sim.t
    paths = [] if written is None else written

    def save(fig, name):
        """Through the writer: the output-path rule, and never a half-written PNG."""
        from cdr_design.gains.writer import write_bytes_atomic

        fig.tight_layout()
        path = folder / name
        try:
            write_bytes_atomic(path, lambda fh: fig.savefig(fh, dpi=110, format="png"), "--plots")
        finally:
            plt.close(fig)
        paths.append(path)

    fig, ax = plt.subplots(figsize=(7, 4))
    _per_agent(ax, t, sim.x[:, :, 0], names, leader)
    ax.set(xlabel="t (s)", ylabel=states[0], title=f"{spec.name}: {states[0]} of every agent")
    if not many:
        ax.legend(fontsize=8)
    save(fig, "fig1_first_state.png")

    def panels(series, labels, title, name):
        """One panel per component of ``series`` (T, N, k), every agent in each."""
        k = series.shape[2]
        fig, axes = plt.subplots(k, 1, figsize=(7, 2.0 * k + 0.8), sharex=True, squeeze=False)
        for j in range(k):
            _per_agent(axes[j, 0], t, series[:, :, j], names, leader)
            axes[j, 0].set_ylabel(labels[j])
        axes[0, 0].set_title(f"{spec.name}: {title}")
        axes[-1, 0].set_xlabel("t (s)")
        if not many:
            axes[0, 0].legend(fontsize=7, ncol=3)
        save(fig, name)

    panels(sim.x, states, "all states", "fig2_states.png")
    panels(sim.u, inputs, "disturbance-rejection inputs u_i", "fig3_inputs.png")

    fig, ax = plt.subplots(figsize=(7, 4))
    floor = np.finfo(float).tiny
    ref = "leader" if leader is not None else "network mean"
    ax.semilogy(t, np.maximum(sim.disagreement(), floor), label=f"max_i ||x_i - x_{ref}||")
    ax.semilogy(t, np.maximum(sim.observer_error(), floor), label="observer-error disagreement")
    ax.axhline(spec.simulation.tolerance * sim.disagreement()[0], color="k", ls=":", lw=1,
               label="tolerance x initial disagreement")
    ax.set(xlabel="t (s)", title=f"{spec.name}: disagreement (log scale)")
    ax.legend(fontsize=8)
    save(fig, "fig4_disagreement.png")

    if sim.gains is not None:
        fig, ax = plt.subplots(figsize=(7, 4))
        ax.plot(t, sim.gains, lw=1.0)
        ax.set(xlabel="t (s)", ylabel="c_ij", title=f"{spec.name}: adaptive gains, one per edge")
        save(fig, "fig5_gains.png")
    return list(paths)
