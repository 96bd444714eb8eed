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
    value = float(value)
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


def _alternatives(op: ClosedLoop, t: np.ndarray, kappa: float, kind: str, limit: float, taken: str) -> str:
    """What would fit: another route within the limit, else the samples and horizon that would."""
    routes = ["series", "stiff"] + (["spectral"] if kind in SPECTRAL_KINDS else [])
    if op.states <= _EXPM_OFFERED:
        routes.append("expm")
    others = [estimate(op, r, t, kappa, kind) for r in routes if r != taken]
    fits = sorted((e for e in others if e.seconds <= limit and not e.fails), key=lambda e: e.seconds)
    if fits:
        return "; " + "; ".join(f"--method {e.route} would take {_seconds(e.seconds)}" for e in fits[:2])
    best = min([e for e in [estimate(op, taken, t, kappa, kind)] + others if not e.fails],
               key=lambda e: e.seconds)
    horizon = float(t[-1] - t[0]) * limit / best.seconds  # the time grows about linearly with it
    return ("; no other route fits (" + ", ".join(f"{e.route} {_seconds(e.seconds)}" for e in others)
            + f"): a horizon of about {horizon:.3g} s would fit by the {best.route} route, at the same sample "
              "step")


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
    modes = None
    if method == "spectral":
        if kind not in SPECTRAL_KINDS:
            raise InputError(field, f"the spectral route cannot simulate this network: {kind}; use auto, "
                                    "series or stiff")
        modes = laplacian_modes(op.laplacian)
        if isinstance(modes, str):
            raise InputError(field, f"the spectral route cannot simulate this network: {modes}; use auto, "
                                    "series or stiff")
        route = "spectral"
    elif method == "auto":
        route = choose_integrator(op.states, kappa, horizon)
        if route != "expm" and kind in SPECTRAL_KINDS:
            if estimate(op, "spectral", t, kappa, kind).seconds < estimate(op, route, t, kappa).seconds:
                found = laplacian_modes(op.laplacian)
                if not isinstance(found, str):
                    route, modes = "spectral", found
    else:
        route = method
    cost = estimate(op, route, t, kappa, kind)
    if cost.seconds > max_seconds and not cost.fails:  # a route that cannot plan says why itself
        raise InputError(limit_field, f"this simulation would take {_seconds(cost.seconds)} by the {route} route "
                                      f"({cost.detail}; an estimate), more than the limit of {max_seconds:g} s"
                                      f"{_alternatives(op, t, kappa, kind, max_seconds, route)}")
    return Choice(route, modes, cost)
