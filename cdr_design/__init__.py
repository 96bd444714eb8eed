"""cdr_design: certified consensus disturbance observers after Ding (IEEE TIE, 2015).

``import cdr_design as cdr`` gives the Python API (:mod:`cdr_design.api`)::

    spec = cdr.Spec.from_matrices(A, B, S, F=F, graph=edges, mode="leader-follower", leader=1)
    d = cdr.design(spec)          # d.gains, d.margins, d.report(), d.save(path), d.to_statespace()
    cdr.verify(path, exact=True)  # every certificate re-checked without cvxpy
    cdr.simulate(d).plot()        # trajectories, verdicts, matplotlib figures

The package's layers are drawn in docs/architecture.md.
"""

from __future__ import annotations

__version__ = "0.1.0"

from cdr_design.api import (AssumptionError, CdrError, CertificateError, CertificateReport, Design, DesignError,
                            InputError, OutputError, SimulationError, Spec, SpecError, design, load_spec, simulate,
                            verify)

__all__ = ["Spec", "load_spec", "design", "Design", "verify", "simulate", "SimulationResult", "CertificateReport",
           "CdrError", "InputError", "SpecError", "OutputError", "AssumptionError", "DesignError",
           "CertificateError", "SimulationError", "__version__"]


def __getattr__(name: str):
    if name == "SimulationResult":  # loaded when asked for: cdr-verify --certificates-only never loads it
        from cdr_design.simulation.simulator import SimulationResult

        return SimulationResult
    raise AttributeError(f"module 'cdr_design' has no attribute {name!r}")
