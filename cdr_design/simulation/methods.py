"""The simulator's integrator choices and the one rule on them.

Light on purpose (no numpy or scipy import): ``cdr-verify`` builds its ``--method``
choices from :data:`METHODS` without loading the simulator, and every caller
(:func:`cdr_design.simulation.run.simulate`, the array-level
:func:`cdr_design.simulation.simulator.simulate`) checks a method by
:func:`check_method`.
"""

from __future__ import annotations

from cdr_design.errors import InputError, did_you_mean

__all__ = ["METHODS", "check_method"]

#: Integrator choices: ``"auto"`` (:func:`cdr_design.simulation.choice.choose_route`),
#: dense ``expm``, the Laplacian ``series``, ``sparse`` (expm_multiply), ``stiff`` (rational
#: steps with sparse LU), ``bdf`` (solve_ivp BDF, the stiff route's fallback) and
#: ``spectral`` (the Laplacian's modes, exact per mode at any coupling gain).  The
#: adaptive design takes only ``"auto"``: it is nonlinear, and always integrated by
#: solve_ivp (:mod:`cdr_design.simulation.adaptive`).
METHODS: tuple[str, ...] = ("auto", "expm", "series", "sparse", "stiff", "bdf", "spectral")


def check_method(mode, method, field: str = "method") -> str:
    """``method`` when it is one of :data:`METHODS` and the design ``mode`` can use it
    (``mode`` None: the list alone, before the mode is known).

    Raises
    ------
    InputError
        Field ``field`` (the caller's name for the option, ``method`` or ``--method``):
        an unknown method, or a fixed integrator asked of the adaptive design.
    """
    if not isinstance(method, str) or method not in METHODS:
        raise InputError(field, f"expected one of {', '.join(METHODS)}, found {method!r}{did_you_mean(method, METHODS)}")
    if mode is not None and str(mode) == "adaptive" and method != "auto":  # a Mode prints as its word
        raise InputError(field, "the adaptive design is nonlinear and always integrated by solve_ivp; "
                                f"expected auto, found {method}")
    return method
