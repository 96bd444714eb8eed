"""Initial states of a simulation: as the spec gives them, or drawn from its seed."""

from __future__ import annotations

import numpy as np

from cdr_design.spec import Spec

__all__ = ["initial_states"]


def initial_states(spec: Spec) -> tuple[np.ndarray, np.ndarray]:
    """``(x0 (N, n), w0 (N, s))``: as given in ``simulation``, else standard normal from its seed.

    The seed draws x0 first, then w0, each from one ``numpy.random.default_rng(seed)``.
    """
    sim, N, sysm = spec.simulation, spec.graph.N, spec.system
    rng = np.random.default_rng(sim.seed)
    x0 = rng.standard_normal((N, sysm.n))
    w0 = rng.standard_normal((N, sysm.s))
    return (np.array(sim.x0) if sim.x0 is not None else x0,
            np.array(sim.w0) if sim.w0 is not None else w0)
