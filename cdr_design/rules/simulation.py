"""Rules of the simulation: how closely a trajectory must show what the certificates
claim, and when the stiff propagator's grid and error estimate may be trusted
(docs/maths.md, M10, M18)."""

from __future__ import annotations

import numpy as np

from cdr_design.rules.core import EPS, Verdict

__all__ = ["LEADER_RTOL", "SETTLE_FRACTION", "GAIN_SETTLE_RTOL", "nondecreasing_slack", "resolvable_growth", "GRID_STEP_ULPS", "uniform_grid", "STIFF_TARGET", "STIFF_SAFETY", "STIFF_RTOL_FLOOR", "stiff_accepted", "stiff_rtol", "STIFF_PHASE_LIMIT", "STIFF_NEGLIGIBLE_DECAY", "stiff_resolvable", "SPECTRAL_CLUSTER_RTOLS", "SPECTRAL_MAX_COND", "SPECTRAL_SAFETY", "spectral_basis", "spectral_rtol"]

# ------------------------------------------------------- simulation verdicts
# The simulator is not a proof; these say how closely a trajectory must show what the
# certificates claim.  They are relative to the integrator's own accuracy.

#: The leader's simulated (x, w) must match an independent expm of its open-loop
#: dynamics to this, relative to max(1, max |state|).  The exact routes (dense expm,
#: expm_multiply) agree to about 1e-12; BDF at rtol 1e-8 is accurate to about 1e-6
#: over a 40 s horizon on a 1,000-agent network.  A leader that took any control would
#: move by the order of its disturbance, so 1e-4 is still a sharp test.
LEADER_RTOL = 1e-4
#: Adaptive gains are "settled" when they change by less than GAIN_SETTLE_RTOL
#: (relative to max(1, max c_ij)) over the last SETTLE_FRACTION of the horizon: c_ij'
#: = |rho_i - rho_j|^2 decays like the squared disagreement, so a gain still moving by
#: 0.1 % is not yet at its limit.
SETTLE_FRACTION = 0.1
GAIN_SETTLE_RTOL = 1e-3


def nondecreasing_slack(gains_max: float, integrator_rtol: float) -> float:
    """How far below zero a step-to-step change of an adaptive gain may be: ``10 rtol max(1, |c|)``.

    c_ij' = |rho_i - rho_j|^2 >= 0 exactly, so every decrease is integrator error,
    which is controlled to ``rtol`` relative to the gain; ten times that is noise.
    """
    return 10.0 * integrator_rtol * max(1.0, abs(gains_max))


def resolvable_growth(tolerance: float, integrator_rtol: float) -> float:
    """How much the states may grow before a simulated disagreement stops meaning anything.

    An integrator with relative accuracy ``rtol`` makes errors of ``rtol max |y|`` in
    every state, and a disagreement is a difference of states: once ``max |y|`` is
    ``G`` times its initial size, a disagreement below ``rtol G`` of the initial scale
    is noise.  The verdict compares with ``tolerance`` times the initial disagreement,
    so the trajectory is trusted while ``rtol G <= tolerance / 10``:
    ``G = tolerance / (10 rtol)``.  A network whose common mode diverges (an unstable
    A under a protocol that feeds back relative states only) passes that bound in
    finite time; the simulator stops there instead of grinding on.
    """
    return float(tolerance) / (10.0 * float(integrator_rtol))



# ---- the stiff LTI propagator (cdr_design.simulation.stiff)
# Added for the constant-step rational propagator: when a time grid counts as uniform,
# and when its a-posteriori error estimate lets it claim a relative accuracy.

#: A uniform grid's steps may differ from its mean step by this many units of
#: roundoff of its largest time.
GRID_STEP_ULPS = 64.0


def uniform_grid(t: np.ndarray) -> Verdict:
    """``max_k |t_{k+1} - t_k - h| <= GRID_STEP_ULPS eps max|t|`` with ``h = (t[-1] - t[0]) / (T - 1)``.

    ``np.linspace`` (or ``t0 + k h``) rounds each time to within a couple of ulps of
    the largest time, so a difference of two of them is off by a few ulps of
    ``max |t|``, not of ``h``: the bound is relative to the times that were rounded.
    64 ulps is generous for that and still far below any grid a caller meant to be
    non-uniform (a step off by 1e-12 of 40 s is 5e-14 s).  ``value`` is the worst
    deviation, ``bound`` the allowance.
    """
    t = np.asarray(t, dtype=float)
    h = (t[-1] - t[0]) / (t.size - 1)
    dev = float(np.abs(np.diff(t) - h).max())
    bound = GRID_STEP_ULPS * EPS * float(np.abs(t).max())
    return Verdict(bool(dev <= bound), dev, bound, bound - dev)


#: The stiff propagator accepts a run whose a-posteriori global error estimate is at
#: most this, relative to ``max |y|`` over the run; else it halves its substep.
STIFF_TARGET = 1e-8
#: It then claims ``STIFF_SAFETY`` times the estimate (an estimate from half-step and
#: cross-method differences can be low by a small factor), ...
STIFF_SAFETY = 10.0
#: ... and never less than this: the rounding of about a thousand partial-fraction
#: steps, each amplifying ``eps`` by the sum of |residue / pole| (about 70).
STIFF_RTOL_FLOOR = 1e-10


def stiff_accepted(estimate: float) -> Verdict:
    """``estimate <= STIFF_TARGET``: the run's estimated error (relative to max |y|) is small enough.

    The claim made from it (:func:`stiff_rtol`) is then at most ``STIFF_SAFETY x
    STIFF_TARGET = 1e-7``, a decade inside the 1e-6 the simulation verdicts assume
    of an exact route's noise.
    """
    estimate = float(estimate)
    ok = bool(np.isfinite(estimate) and estimate <= STIFF_TARGET)
    return Verdict(ok, estimate, STIFF_TARGET, STIFF_TARGET - estimate)


def stiff_rtol(estimate: float) -> float:
    """The relative accuracy claimed for an accepted run: ``max(STIFF_SAFETY estimate, STIFF_RTOL_FLOOR)``."""
    return max(STIFF_SAFETY * float(estimate), STIFF_RTOL_FLOOR)

#: The stiff propagator's start check sees a mode that its step damps wrongly only
#: while ``|Im(H lambda)|`` is at most about 150 (``H`` the output step); this limit
#: leaves a margin.
STIFF_PHASE_LIMIT = 100.0
#: A mode that decays by ``exp(-23) = 1e-10`` or more within one output step is
#: negligible after it, however it is propagated (its error is at most 1e-10 of the
#: state it started from, a hundredth of STIFF_TARGET).
STIFF_NEGLIGIBLE_DECAY = 23.0


def stiff_resolvable(eigenvalues, H: float) -> Verdict:
    """The stiff propagator can be trusted on modes with these eigenvalues at output step ``H``.

    Every rational step of a bounded number of substeps damps a mode far outside its
    accurate region to nothing, and a refined rerun damps it too: the two agree, and no
    a-posteriori check can see that the mode should have survived.  For the propagator
    (:mod:`cdr_design.simulation.stiff`) that happens beyond ``|Im(H lambda)| ~ 150``
    (measured: its start check still sees a difference at 150, none at 200).  So a mode
    is resolvable iff it is negligible after one output step (``Re(H lambda) <=
    -STIFF_NEGLIGIBLE_DECAY``) or ``|Im(H lambda)| <= STIFF_PHASE_LIMIT``.  The caller,
    who knows the slow modes (the exosystem S, the plant A, A - BK: cheap small
    eigenproblems), applies this before choosing that route.  ``value`` is the worst
    ``|Im(H lambda)|`` among the modes that are not negligible, ``bound`` the limit.
    """
    z = np.asarray(eigenvalues, dtype=complex).ravel() * float(H)
    live = z[z.real > -STIFF_NEGLIGIBLE_DECAY]
    worst = float(np.abs(live.imag).max()) if live.size else 0.0
    return Verdict(bool(worst <= STIFF_PHASE_LIMIT), worst, STIFF_PHASE_LIMIT, STIFF_PHASE_LIMIT - worst)


# ---- the spectral route (cdr_design.simulation.modes, cdr_design.simulation.spectral)
# When a basis of the Laplacian may carry the simulation, and what the route then claims
# (docs/maths.md, M19).

#: Eigenvalues of a non-normal Laplacian within this much of each other, relative to
#: ``max(1, ||L||_1)``, are kept in one block of the Schur route: a Jordan block of size k
#: is computed as k eigenvalues about ``eps^(1/k) ||L||`` apart (1.5e-8 at k = 2, 6e-6
#: at k = 3, 1.2e-4 at k = 4), and separating them would need a Sylvester solution of
#: about their inverse distance.  Tried in order: the fine one first (one heavy link makes
#: ``||L||_1`` large, and 1e-3 of it would merge eigenvalues that are well apart), then the
#: coarse one; the first whose blocks and basis pass (:data:`SPECTRAL_MAX_COND`) is used.
#: Any split is safe: one that should not have been made shows as a large cond(V), refused.
SPECTRAL_CLUSTER_RTOLS = (1e-6, 1e-3)
#: Largest condition number of the Schur route's basis ``V``: the initial modes
#: ``V^-1 X0`` are computed to about ``N eps cond(V)`` of the state, which at N = 2,000
#: and 1e4 is 4e-9, a decade below the claims of the stiff route.
SPECTRAL_MAX_COND = 1e4
#: The route claims this many times its rounding estimate (:func:`spectral_rtol`).
SPECTRAL_SAFETY = 10.0


def spectral_basis(cond: float) -> Verdict:
    """``cond_2(V) <= SPECTRAL_MAX_COND``: the basis may carry the simulation."""
    cond = float(cond)
    ok = bool(np.isfinite(cond) and cond <= SPECTRAL_MAX_COND)
    return Verdict(ok, cond, SPECTRAL_MAX_COND, SPECTRAL_MAX_COND - cond)


def spectral_rtol(steps: int, block_states: int, transform: float, cond: float, cancellation: float,
                  generator: float) -> float:
    """The spectral route's claimed accuracy, relative to the largest state (docs/maths.md, M19).

    Rounding: each of ``steps`` products of a mode block by its exponential rounds by
    about ``block_states eps`` of the block; the transforms X -> Z -> X by ``transform
    eps`` (N for a dense product, log2 N for the FFT).  An error in the modes returns in
    X through ``|V|``: ``cancellation = max_i (|V| zhat)_i / max |x|``, with ``zhat`` each
    mode's largest size over the run, measured on the run (about 1 when one mode
    dominates, up to sqrt(N) when all modes are alike, large when an ill-conditioned
    basis carries large modes that cancel); the initial modes are off by up to
    ``transform cond eps``.  SPECTRAL_SAFETY times that.

    The exponentials: scaling and squaring is backward stable, exact for a generator off
    by about ``eps ||h A_b||_1``, and that error repeats at every step; ``generator =
    max_i (|V| (g zhat))_i / max |x|`` with ``g_b = ||h A_b||_1`` per mode (large where
    ``c lambda`` is).  Counted once, without the safety factor: measured against
    exponentials in 300-bit ball arithmetic (python-flint, the 1,600-agent ring's modes at
    ``||h A_b||`` from 600 to 1.2e6), scipy's error was 0.1 to 0.25 of ``eps ||h A_b||``.
    Never below 1e-12 (the exact routes' claim).
    """
    rounding = SPECTRAL_SAFETY * ((steps * block_states + transform) * cancellation + transform * cond)
    return max(1e-12, EPS * float(rounding + steps * generator))
