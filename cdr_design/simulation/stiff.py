"""A constant-step rational propagator for stiff linear time-invariant systems ``y' = A y``.

The fixed-gain closed loops are LTI, ``A`` sparse, and very stiff at a large coupling
gain: observer-error modes decay at ``c lambda(L) ||G H||`` (880 to 19,000 per second at
the Lemma 3 gain c = 745 on the YF-22 formation), while the plant and the exosystem keep
slow modes, undamped oscillators among them (``+-2 i``), and the uncontrolled leader may
have unstable ones.  :func:`propagate` advances ``y`` over a uniform output grid (step
``H``) with ``m`` constant substeps ``h = H / m`` per output step, each an approximation
``y <- r(h A) y`` of ``exp(h A)`` by a rational function in partial fractions::

    r(h A) y = sum_k c_k (h A - z_k I)^-1 y = 2 Re sum_{Im z_k > 0} c_k (h A - z_k I)^-1 y + (real poles)

A and h are constant, so each ``h A - z_k I`` is factorised ONCE (SuperLU, minimum-degree
ordering of ``A + A'``: :data:`ORDERING`); every step is then only triangular solves.
Two rational functions:

``UNIFORM``: the Caratheodory-Fejer type (14, 14) approximation of ``exp`` on the negative
    real axis (Trefethen, Weideman and Schmelzer, BIT 46, 2006: near-best; computed here
    from its definition, an FFT and an SVD, not copied from a table).  Accurate to 1.1e-13
    on ALL of ``(-inf, 0]`` (measured on import, ``UNIFORM.real_axis_error``), to 1e-12
    at ``|h lambda| <= 0.2`` on the imaginary axis, and it damps complex stiff modes up to
    75 degrees off the axis to below 1e-10 once ``|h lambda| >= 100`` (5e-11 at 75 degrees).  So stiff modes are
    *resolved* whatever ``h lambda`` is: no reliance on damping and no "intermediate"
    band ``|h lambda| ~ 1-10`` where a low-order method is neither accurate nor damping.
    It is not A-stable (``|r(iy)|`` reaches 2.7 near ``y = 10``).  7 complex solves a step.
``PADE``: the (4, 5) Pade approximation: A- and L-stable (``|r| <= 1`` on the left
    half-plane, ``r(-inf) = 0``), error 2e-14 at ``|h lambda| = 0.2`` (poles and residues
    in ball arithmetic), but ``r(-88) = 0.03`` where ``exp(-88) = 6e-39``: a single step
    cannot take a stiff transient.  One real and two complex solves a step.

Routes (:data:`LADDER`, tried in order until the a-posteriori estimate passes
:func:`cdr_design.rules.stiff_accepted`):

``Route.UNIFORM`` (m = 1, 2, 4, 8)
    ``UNIFORM`` propagates the stiff transient; at output steps 1, 2, 4, 8, ... a ``PADE``
    step from the same state is probed, and once it agrees to :data:`SWITCH_TOL` (the
    stiff and intermediate components have died out) the rest of the run uses ``PADE``,
    three times cheaper, and L-stability keeps the dead components dead.
``Route.PADE`` (m = 16 ... 256)
    ``PADE`` throughout, for modes that are stiff AND fast-oscillating (a directed ring
    at c = 745: ``H lambda ~ -29 - 184 i``), where ``UNIFORM`` is inaccurate and can
    amplify at every step it tries, while ``PADE`` damps them at any step and resolves
    the transient over m substeps.

The accuracy claim is evidence: a-posteriori differences, each per output step and
relative to ``max |y|`` up to the time it is measured (the issue's contract is relative
to the largest state; an error made while the state was small grows with it if it
grows, so it is judged on the scale of its own time, which can only overestimate it on
the scale of the whole run):

* ``start_error``: the first output interval redone with substeps :data:`START_REFINE`
  (uniform route) or 2 (Pade route) times smaller;
* ``switch_error``: the Pade probe against the uniform step at the switch;
* ``end_error``: the last output interval redone with the uniform step (uniform route)
  or half the substep (Pade route).

``error_estimate = start_error x (steps before the switch) + max(switch_error,
end_error) x (Pade steps)``; the claimed ``rtol`` is :func:`cdr_design.rules.stiff_rtol`
of it (ten times it, at least 1e-10).  Measured against dense ``expm(A H)`` products
(``tests/test_stiff.py``: 20-40 agents at c = 745 and 5000, leaderless undirected, a
directed ring, intermediate c = 20, non-stiff c = 1.1, an unstable plant): errors 4e-12
to 6e-11 of ``max |y|``, estimates 3e-10 to 9e-10, claims 3e-9 to 9e-9.

Limit: a mode far outside every step's accurate region is damped to nothing by the step
and by its refinement alike, and no a-posteriori check can see that it should have
survived; for an undamped mode that happens beyond ``|Im(H lambda)| ~ 150`` (omega =
1,500 rad/s at H = 0.1 s).  :func:`cdr_design.rules.stiff_resolvable` states the a-priori
condition the caller (who knows the slow modes: eig S, eig A, eig(A - BK)) must check.

Why this method (measured on this 2-core machine, shared with other work, on the
1,000-agent YF-22 formation, leader-follower, c = 745, M = 11,994, 40 s, 401 samples;
``bench/stiff.py``; SuperLU is single-threaded, so CPU seconds are what an unshared
core would take):

* ``solve_ivp(BDF)`` with the sparse Jacobian, rtol 1e-8 (today's route): 45-124 s
  idle, 195 s at load 8; it differs from the result below by 3.3e-7 of ``max |y|``
  (its own error).
* ``expm_multiply``: cost grows with ``||A||_1 t`` (1.4e5 per second here): 16-28 s for
  the first second alone.
* ``UNIFORM`` throughout (7 complex solves of 3 ms a step): 11.9 CPU s.
* the uniform route as above (9 ``UNIFORM`` steps, then ``PADE`` at 7 ms a step):
  4.4 CPU s, 17 factorisations of 0.11 s included (wall 4.4 s idle; 10.8 s best of 3 at
  load 8, when BDF took 195 s).  Estimate 7.2e-10, claim 7e-9.  Measured: 3.8e-12 of
  ``max |y|`` from ``expm_multiply`` over the first second (the whole stiff
  transient); 8.7e-12 from the Pade route at 16 substeps (6,400 steps of another
  rational function) and 5.5e-12 from the uniform route at 4 substeps, over the whole
  40 s.
* Memory: the LU factors held at once, 6.05 million nonzeros (~115 MiB), plus ``y``
  (401 x 11,994 doubles, 38 MB); peak RSS grew by 284 MiB in the bench.

Rounding: the partial fractions amplify ``eps`` by ``sum |c_k / z_k|`` (66 for
``UNIFORM``, 102 for ``PADE``), so a step is accurate to about 1e-14 and a thousand
steps to about 1e-11; the claim never goes below :data:`cdr_design.rules.STIFF_RTOL_FLOOR`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from enum import Enum
from typing import Callable

import numpy as np
import scipy.linalg
import scipy.sparse as sp
import scipy.sparse.linalg

from cdr_design.errors import SimulationError
from cdr_design.rules import stiff_accepted, stiff_rtol, uniform_grid

from cdr_design.simulation.approximants import PADE, UNIFORM, Rational

__all__ = ["Rational", "UNIFORM", "PADE", "Route", "SWITCH_TOL", "START_REFINE", "LADDER", "MAX_SUBSTEPS",
           "Propagation", "propagate"]


class Route(Enum):
    """How a run propagates (module docstring, "Routes")."""

    UNIFORM = "uniform"  # the uniform approximation through the stiff transient, then Pade
    PADE = "pade"  # Pade throughout, checked by step doubling
    NONE = "none"  # y0 = 0: nothing to propagate


#: The Pade probe must agree with the uniform step to this (relative to max |y| so
#: far, per output step) before the run switches: over 400 steps that adds about
#: 1e-9, a tenth of :data:`cdr_design.rules.STIFF_TARGET`; ``end_error`` checks it at the end.
SWITCH_TOL = 2.5e-12
#: The uniform route's start check redoes the first output interval with substeps this
#: many times smaller: it resolves the transient 16 times more finely, and a mode that
#: the step h damps out wrongly (an undamped oscillation with ``|h lambda|`` up to about
#: 150, where ``r(h lambda)`` is near 0 but ``r(h lambda / 16)`` is not) shows up as a
#: difference.  A step-doubling check (h against h/2) would miss it: both damp it to
#: nothing and agree.
START_REFINE = 16
#: The attempts, in order: the uniform route (uniform start, then Pade) with 1, 2, 4 and
#: 8 substeps per output step; then the Pade route (Pade throughout, A-stable, checked by
#: step doubling) with 16 to 256.  The uniform approximation is not A-stable: modes that
#: are stiff AND fast-oscillating (a directed ring at c = 745 has ``H lambda ~ -29 - 184
#: i``, 81 degrees from the negative axis) are inside its accurate region only at ``|h
#: lambda| >~ 100`` or ``<~ 1``, and between those it can amplify (``|r(iy)|`` reaches
#: 2.7); Pade, ``|r| <= 1`` on the whole left half-plane, damps them at any step.
LADDER: tuple[tuple[Route, int], ...] = (tuple((Route.UNIFORM, m) for m in (1, 2, 4, 8))
                                         + tuple((Route.PADE, m) for m in (16, 32, 64, 128, 256)))
#: The most substeps per output step any attempt uses; beyond it the run fails.
MAX_SUBSTEPS = LADDER[-1][1]
#: Seconds between two progress reports.
PROGRESS_EVERY = 0.1
#: SuperLU's column ordering: minimum degree on ``A + A'``.  Measured on the 1,000-agent
#: formation (complex ``h A - z I``): 0.11 s a factorisation and 3 ms a solve, against
#: 0.9 s / 3 ms for COLAMD and 3.9 s / 6 ms for the natural order.
ORDERING = "MMD_AT_PLUS_A"


# ---------------------------------------------------------------- one factorised step


class _Step:
    """``y -> r(h A) y`` with every ``h A - z_k I`` factorised once (not frozen: holds LU objects)."""

    def __init__(self, A: sp.csc_matrix, h: float, r: Rational):
        keep = r.poles.imag >= 0
        self.h, self.rational = h, r
        eye = sp.identity(A.shape[0], format="csc")
        hA = (h * A).tocsc()
        self.terms = []
        for z, c in zip(r.poles[keep], r.residues[keep]):
            if z.imag == 0:
                lu = _factor((hA - z.real * eye).tocsc(), z)
                self.terms.append((lu, float(c.real), False))
            else:
                lu = _factor((hA.astype(complex) - z * eye).tocsc(), z)
                self.terms.append((lu, complex(c), True))
        self.nonzeros = sum(lu.nnz for lu, _, _ in self.terms)

    def __call__(self, y: np.ndarray, times: int = 1) -> np.ndarray:
        for _ in range(times):
            out, yc = np.zeros_like(y), y.astype(complex)
            for lu, c, pair in self.terms:
                if pair:
                    out += 2.0 * (c * lu.solve(yc)).real
                else:
                    out += c * lu.solve(y)
            y = out
        return y


def _factor(mat: sp.csc_matrix, z: complex):
    try:
        return scipy.sparse.linalg.splu(mat, permc_spec=ORDERING)
    except RuntimeError as exc:  # SuperLU: "Factor is exactly singular"
        raise SimulationError(
            "simulation",
            f"the stiff propagator could not factorise h A - z I at the pole z = {z:.6g} of its "
            f"rational step ({exc}): h A has that eigenvalue, so this step size cannot be used; "
            "use another integrator (--method) or another number of samples") from None


# ---------------------------------------------------------------------- result


@dataclass(frozen=True)
class Propagation:
    """A propagated trajectory and the evidence for its accuracy (``y`` is read-only).

    Attributes
    ----------
    y : ndarray, shape (T, M)
        ``y[k]`` approximates ``exp(A (t_k - t_0)) y0``.
    label : str
        One line: method, step, accuracy claim.
    rtol : float
        Claimed accuracy, relative to ``max |y|`` over the run.
    route : Route
        ``UNIFORM`` (uniform start, then Pade) or ``PADE`` (Pade throughout); see
        :data:`LADDER`.
    substeps : int
        Constant substeps per output step (``h = H / substeps``).
    step : float
        The substep ``h``.
    uniform_steps : int
        Output steps taken with :data:`UNIFORM` (the rest with :data:`PADE`; 0 on the
        Pade route).
    start_error, switch_error, end_error : float
        The a-posteriori differences (see the module docstring), relative to ``max |y|``
        up to their time;
        ``switch_error`` is 0 when the run never switched.
    error_estimate : float
        Their sum over the steps each stands for.
    attempts : int
        Runs made (each halving the substep).
    lu_nonzeros : int
        Nonzeros of the LU factors held at once (memory: about 20 bytes each, complex
        value and index).
    seconds : float
        Wall-clock seconds of the whole propagation.
    """

    y: np.ndarray
    label: str
    rtol: float
    route: Route
    substeps: int
    step: float
    uniform_steps: int
    start_error: float
    switch_error: float
    end_error: float
    error_estimate: float
    attempts: int
    lu_nonzeros: int
    seconds: float


# ------------------------------------------------------------------- the run


class _Progress:
    """Throttled, monotone progress reports (a retry does not move the bar back)."""

    def __init__(self, report: Callable[[float], None] | None):
        self.report, self.last_time, self.last = report, -math.inf, 0.0

    def __call__(self, fraction: float, force: bool = False) -> None:
        if self.report is None:
            return
        now = time.monotonic()
        fraction = max(self.last, min(1.0, fraction))
        if force or now - self.last_time >= PROGRESS_EVERY:
            self.last_time, self.last = now, fraction
            self.report(fraction)


def _checked(A, y0, t) -> tuple[sp.csc_matrix, np.ndarray, np.ndarray]:
    """Cheap validation (caller bugs are ``ValueError``s, not ``SimulationError``s)."""
    if not sp.issparse(A) or A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise ValueError(f"A: expected a square scipy.sparse matrix, found {type(A).__name__} {getattr(A, 'shape', '')}")
    if A.dtype.kind == "c" or np.iscomplexobj(y0):
        raise ValueError("A, y0: expected real entries")
    A = sp.csc_matrix(A, dtype=float)
    y0 = np.asarray(y0, dtype=float)
    if y0.shape != (A.shape[0],):
        raise ValueError(f"y0: expected shape ({A.shape[0]},), found {y0.shape}")
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 2 or not np.all(np.isfinite(t)) or not t[-1] > t[0]:
        raise ValueError(f"t: expected an increasing 1-D grid of at least 2 finite times, found shape {t.shape}")
    if not (np.all(np.isfinite(A.data)) and np.all(np.isfinite(y0))):
        raise ValueError("A, y0: entries must be finite")
    grid = uniform_grid(t)
    if not grid.holds:
        raise ValueError(f"t: the stiff propagator needs a uniform grid; a step differs from the mean step "
                         f"by {grid.value:.3g}, more than {grid.bound:.3g} (rule cdr_design.rules.uniform_grid)")
    return A, y0, t


def propagate(A: sp.spmatrix, y0: np.ndarray, t: np.ndarray, *,
              progress: Callable[[float], None] | None = None) -> Propagation:
    """``y(t_k) = exp(A (t_k - t_0)) y0`` on a uniform grid, for stiff or non-stiff real ``A``.

    Parameters
    ----------
    A : scipy.sparse matrix, shape (M, M)
        Real and finite.
    y0 : ndarray, shape (M,)
    t : ndarray, shape (T,)
        Uniform (:func:`cdr_design.rules.uniform_grid`), increasing, T >= 2.
    progress : callable, optional
        Called with fractions in ``[0, 1]``, nondecreasing, at most every
        :data:`PROGRESS_EVERY` seconds, ending with exactly 1.0.

    Returns
    -------
    Propagation

    Raises
    ------
    ValueError
        A malformed argument (a caller bug).
    cdr_design.errors.SimulationError
        A singular factorisation, a non-finite result, or no substep up to
        :data:`MAX_SUBSTEPS` that meets :func:`cdr_design.rules.stiff_accepted`.
    """
    started = time.perf_counter()
    A, y0, t = _checked(A, y0, t)
    H = (t[-1] - t[0]) / (t.size - 1)
    bar = _Progress(progress)
    bar(0.0, force=True)
    if not np.any(y0):
        y = np.zeros((t.size, y0.size))
        y.flags.writeable = False
        bar(1.0, force=True)
        return Propagation(y, "stiff: y0 = 0, so y = 0 (exact)", stiff_rtol(0.0), Route.NONE, 1, H, 0, 0.0, 0.0,
                           0.0, 0.0, 0, 0, time.perf_counter() - started)
    attempts, worst = 0, math.nan
    for route, m in LADDER:
        attempts += 1
        with np.errstate(over="ignore", invalid="ignore"):  # an overflow is reported by _finite
            run = _run(A, y0, t.size, H, m, route, bar)
        if "y" in run and stiff_accepted(run["estimate"]).holds:
            break
        worst = run["estimate"]
    else:
        raise SimulationError(
            "simulation",
            f"the stiff propagator could not reach its accuracy target: with {MAX_SUBSTEPS} substeps per "
            f"output step its a-posteriori error estimate is {worst:.3g} "
            "of max |y| (rule cdr_design.rules.stiff_accepted); A has modes it cannot resolve at this step "
            "(fast oscillations or fast growth): use more samples or another integrator")
    bar(1.0, force=True)
    y = run["y"]
    y.flags.writeable = False
    rtol = stiff_rtol(run["estimate"])
    h = H / m
    if route is Route.PADE:
        method = f"{PADE.name} throughout (checked by step doubling)"
    elif run["uniform_steps"] < t.size - 1:
        method = f"{UNIFORM.name} for {run['uniform_steps']} output step(s), then {PADE.name}"
    else:
        method = f"{UNIFORM.name} throughout"
    label = (f"stiff: constant-step rational exp(hA), {method}, partial fractions on sparse LU, h={h:.3g} "
             f"({m} per output step), a-posteriori error {run['estimate']:.1e}, claims rtol {rtol:.0e}")
    return Propagation(
        y=y, label=label, rtol=rtol, route=route, substeps=m, step=h, uniform_steps=run["uniform_steps"],
        start_error=run["start"], switch_error=run["switch"], end_error=run["end"],
        error_estimate=run["estimate"], attempts=attempts, lu_nonzeros=run["nonzeros"],
        seconds=time.perf_counter() - started)


def _finite(y: np.ndarray, k: int) -> np.ndarray:
    if not np.all(np.isfinite(y)):
        raise SimulationError("simulation", f"the stiff propagation overflowed by output step {k}: the "
                              "trajectory grows beyond floating point (an unstable mode over a long horizon)")
    return y


def _run(A: sp.csc_matrix, y0: np.ndarray, T: int, H: float, m: int, route: Route, bar: _Progress) -> dict:
    """One attempt, ``m`` substeps per output step (only ``estimate`` when the start check fails).

    ``Route.UNIFORM``: the first output interval is computed twice, with the uniform
    approximation at ``h`` and at ``h / START_REFINE``; the run goes on with it, probing
    Pade at output steps 1, 2, 4, ..., and switches once the probe agrees.
    ``Route.PADE``: Pade throughout, the first and last output intervals redone at
    ``h / 2``.  Each difference is per output step and relative to ``max |y|`` so far.
    """
    h = H / m
    lead, ratio = (UNIFORM, START_REFINE) if route is Route.UNIFORM else (PADE, 2)
    y = np.empty((T, y0.size))
    y[0] = y0
    fine = _Step(A, h / ratio, lead)
    y[1] = _finite(fine(y0, ratio * m), 1)
    nonzeros = fine.nonzeros
    if route is Route.UNIFORM:
        del fine  # freed before the run's own factors are made
        nonzeros = 0
    main = _Step(A, h, lead)
    nonzeros += main.nonzeros
    start_abs = float(np.abs(_finite(main(y0, m), 1) - y[1]).max())
    scale = max(float(np.abs(y0).max()), float(np.abs(y[1]).max()))
    start = start_abs / scale
    if not stiff_accepted(start).holds:
        return {"estimate": start}
    pade, switch, switched_at, probe_at = None, 0.0, None, 1
    if route is Route.PADE:
        pade, switched_at = main, 1
    for k in range(1, T - 1):
        bar(k / (T - 1))
        if switched_at is None:
            y[k + 1] = _finite(main(y[k], m), k + 1)
            if k == probe_at:
                probe_at *= 2
                if pade is None:
                    pade = _Step(A, h, PADE)
                    nonzeros += pade.nonzeros
                diff = float(np.abs(pade(y[k], m) - y[k + 1]).max())
                scale = max(scale, float(np.abs(y[: k + 2]).max()))
                if diff <= SWITCH_TOL * scale:
                    switched_at, switch = k + 1, diff / scale
        else:
            y[k + 1] = _finite(pade(y[k], m), k + 1)
    end_abs = 0.0
    if switched_at is not None and switched_at < T - 1:
        check = main(y[T - 2], m) if route is Route.UNIFORM else fine(y[T - 2], ratio * m)
        end_abs = float(np.abs(check - y[T - 1]).max())
    lead_steps = T - 1 if switched_at is None else switched_at
    end = end_abs / float(np.abs(y).max())
    estimate = start * lead_steps + max(switch, end) * (T - 1 - lead_steps)
    return {"y": y, "start": start, "switch": switch, "end": end, "estimate": estimate,
            "uniform_steps": lead_steps if route is Route.UNIFORM else 0, "nonzeros": nonzeros}
