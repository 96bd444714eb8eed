"""cdr_design: certified consensus disturbance observers after Ding (IEEE TIE, 2015).

``import cdr_design as cdr`` gives the Python API (:mod:`cdr_design.api`)::

    spec = cdr.Spec.from_matrices(A, B, S, F=F, graph=edges, mode="leader-follower", leader=1)
    d = cdr.design(spec, c=10)    # d.gains, d.margins, d.report(), d.save(path), d.to_statespace()
    cdr.verify(path, exact=True)  # every certificate re-checked without cvxpy
    cdr.simulate(d).plot()        # trajectories, verdicts, matplotlib figures

The API is loaded on first use (``cdr.design``...): importing the package alone loads
nothing heavy, so a console script can catch Ctrl-C from its first moment.  The
package's layers are drawn in docs/architecture.md.
"""

from __future__ import annotations

__all__ = ["Spec", "load_spec", "design", "Design", "verify", "simulate", "SimulationResult", "CertificateReport",
           "CdrError", "InputError", "SpecError", "OutputError", "AssumptionError", "DesignError",
           "CertificateError", "SimulationError", "__version__"]


def __getattr__(name: str):
    if name == "__version__":  # from the installed metadata: pyproject.toml is its one home
        from cdr_design.versions import package_version

        return package_version()
    if name in __all__:
        import cdr_design.api as api

        return getattr(api, name)  # SimulationResult: loaded when asked for (cdr-verify --certificates-only never is)
    raise AttributeError(f"module 'cdr_design' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
