"""Which route simulates a fixed-gain closed loop, and whether it may start: the one rule.

``method="auto"`` takes :func:`cdr_design.simulation.integrators.choose_integrator`'s
route (dense ``expm`` for small networks, the Laplacian ``series``, the ``stiff``
propagator at a large coupling), unless the Laplacian has a spectral basis
(:func:`cdr_design.simulation.modes.spectral_kind`) and the spectral route's estimate
(:mod:`cdr_design.simulation.estimate`) is lower: then the basis is computed, and if it
is refused (an ill-conditioned Schur basis) the first route stays.  A route asked for by
name is taken as asked, and ``spectral`` on a network it cannot treat is refused with the
reason.  Every route then meets the time limit: a run expected to take longer than
``max_seconds`` is refused before it starts, with the estimate and what would fit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cdr_design.errors import InputError
from cdr_design.simulation.estimate import DEFAULT_MAX_SECONDS, Estimate, estimate
from cdr_design.simulation.integrators import EXPM_MAX_STATES, choose_integrator, coupling_strength
from cdr_design.simulation.modes import Modes, laplacian_modes, spectral_kind
from cdr_design.simulation.operator import ClosedLoop

__all__ = ["Choice", "choose_route", "check_max_seconds", "SPECTRAL_KINDS"]

#: The bases :func:`cdr_design.simulation.modes.spectral_kind` names.
SPECTRAL_KINDS = ("fft", "eigh", "schur")
#: The dense ``expm`` route is offered as an alternative while its matrix has at most this
#: many states (a 2 GB matrix beyond, and hours of flops).
_EXPM_OFFERED = 16 * EXPM_MAX_STATES


@dataclass(frozen=True)
class Choice:
    """The route, its basis (spectral route only) and its time estimate."""

    route: str
    modes: Modes | None
    estimate: Estimate


def check_max_seconds(value, field: str = "max_seconds") -> float:
    """``value`` as the time limit in seconds: a positive number (``inf``: no limit);
    None gives :data:`DEFAULT_MAX_SECONDS`.

    Raises
    ------
    InputError
        Field ``field``: a boolean, a non-number, NaN, zero or a negative number.
    """
    if value is None:
        return DEFAULT_MAX_SECONDS
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InputError(field, f"expected a positive number of seconds, found {value!r}")
    try:
        value = float(value)
    except OverflowError:  # a Python int past the largest float
        raise InputError(field, "expected a positive number of seconds (inf for no limit), found an integer "
                                "too large for a float") from None
    if math.isnan(value) or value <= 0:
        raise InputError(field, f"expected a positive number of seconds (inf for no limit), found {value:g}")
    return value


#: N x N float64 matrices the spectral route holds at once, per basis: eigh (L dense, V,
#: LAPACK's work), the Schur route (L, T, U, V, W and the copy of its condition number's SVD).
_DENSE_COPIES = {"fft": 0, "eigh": 3, "schur": 6}


def _fits(kind: str, op: ClosedLoop, samples: int) -> str:
    """``kind`` when its basis and its modes fit in this machine's memory, else why not."""
    from cdr_design.spec.limits import available_memory, format_bytes

    if kind not in SPECTRAL_KINDS:
        return kind
    need = 8 * _DENSE_COPIES[kind] * op.N ** 2 + samples * op.states * (16 if kind == "fft" else 8)
    have = available_memory()
    if have is not None and need > have:
        return (f"its {kind} basis and modes need an estimated {format_bytes(need)} (N = {op.N}), more than "
                f"the {format_bytes(have)} available")
    return kind


def _seconds(x: float) -> str:
    if not math.isfinite(x):
        return "without end"
    if x < 120:
        return f"about {x:.2g} s"
    if x < 7200:
        return f"about {x / 60:.3g} minutes"
    return f"about {x / 3600:.3g} hours"


def _alternatives(op: ClosedLoop, t: np.ndarray, kappa: float, spectral, limit: float, taken: str) -> str:
    """What would fit: another route within the limit, else a horizon that would (with the
    same number of samples: the command line cannot change them), else neither.
    ``spectral()``: the Laplacian's modes, or why there are none (computed only if needed)."""
    from cdr_design.spec.fields import MIN_HORIZON

    routes = ["series", "stiff"] + (["spectral"] if taken != "spectral" else [])
    if op.states <= _EXPM_OFFERED:
        routes.append("expm")
    others = []
    for r in (r for r in routes if r != taken):
        if r == "spectral":
            modes = spectral()
            if isinstance(modes, str):
                continue  # not offered where it would be refused
            others.append(estimate(op, r, t, kappa, modes=modes))
        else:
            others.append(estimate(op, r, t, kappa))
    fits = sorted((e for e in others if e.seconds <= limit and not e.fails), key=lambda e: e.seconds)
    if fits:
        return "; " + "; ".join(f"the {e.route} route would take {_seconds(e.seconds)}" for e in fits[:2])
    listed = ", ".join(f"{e.route} {_seconds(e.seconds)}" for e in others)
    taken_modes = spectral() if taken == "spectral" else None
    horizon = float(t[-1] - t[0])
    for k in range(1, 41):  # the longest horizon H 2^-k that fits, the samples kept
        shorter = horizon * 2.0 ** -k
        if shorter < MIN_HORIZON:
            break
        grid = np.linspace(float(t[0]), float(t[0]) + shorter, t.size)
        for route in [taken] + [e.route for e in others if not e.fails]:
            modes = taken_modes if route == taken else (spectral() if route == "spectral" else None)
            e = estimate(op, route, grid, kappa, modes=None if isinstance(modes, str) else modes)
            if not e.fails and e.seconds <= limit:
                return (f"; no other route fits ({listed}): a horizon of {shorter:.3g} s would fit by the "
                        f"{route} route ({_seconds(e.seconds)}, the same {t.size} samples)")
    return (f"; no other route fits ({listed}), nor any shorter horizon: fewer samples "
            "(simulation.samples), a smaller network, or a longer limit")


def choose_route(op: ClosedLoop, t: np.ndarray, method: str, max_seconds: float,
                 field: str = "method", limit_field: str = "max_seconds") -> Choice:
    """The route for ``method`` (module docstring) and its estimate, within ``max_seconds``.

    Raises
    ------
    InputError
        Field ``field``: ``spectral`` on a network without a basis it can use (the reason
        is said).  Field ``limit_field``: the run is expected to take longer than
        ``max_seconds`` (the estimate, and the routes or sizes that would fit).
    """
    kappa = coupling_strength(op)
    horizon = float(t[-1] - t[0])
    kind = spectral_kind(op.laplacian) if op.states > EXPM_MAX_STATES or method == "spectral" else "small"
    kind = _fits(kind, op, t.size)
    found: list = []

    def spectral():
        """The Laplacian's modes, or why there are none: computed once, when first asked."""
        if not found:
            found.append(laplacian_modes(op.laplacian) if kind in SPECTRAL_KINDS else kind)
        return found[0]

    modes = None
    if method == "spectral":
        modes = spectral()
        if isinstance(modes, str):
            raise InputError(field, f"the spectral route cannot simulate this network: {modes}; use auto, "
                                    "series or stiff")
        route = "spectral"
    elif method == "auto":
        route = choose_integrator(op.states, kappa, horizon)
        if route != "expm" and kind in SPECTRAL_KINDS:
            other = estimate(op, route, t, kappa).seconds
            # the guess first (the basis costs seconds at 2,000 agents), then its real blocks
            if estimate(op, "spectral", t, kappa, kind).seconds < other:
                got = spectral()
                if not isinstance(got, str) and estimate(op, "spectral", t, kappa, modes=got).seconds < other:
                    route, modes = "spectral", got
    else:
        route = method
    cost = estimate(op, route, t, kappa, kind, modes=modes)
    if cost.seconds > max_seconds and not cost.fails:  # a route that cannot plan says why itself
        raise InputError(limit_field, f"this simulation would take {_seconds(cost.seconds)} by the {route} route "
                                      f"({cost.detail}; an estimate), more than the limit of {max_seconds:g} s"
                                      f"{_alternatives(op, t, kappa, spectral, max_seconds, route)}")
    return Choice(route, modes, cost)
