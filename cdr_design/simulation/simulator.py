"""Closed-loop simulation of the three consensus disturbance rejection designs, from plain arrays.

The *true* network is simulated in physical coordinates: plant states ``x_i``,
disturbance (exosystem) states ``w_i`` and observer states ``chi_i``, ``z_i`` of
Ding (IEEE TIE, 2015).  With ``D = B F``, ``L = diag(adjacency @ 1) - adjacency`` and
``zeta_i = sum_j l_ij x_j = sum_j a_ij (x_i - x_j)``, every agent runs

* plant and exosystem (1), (2): ``x_i' = A x_i + B u_i + D w_i``, ``w_i' = S w_i``;
* control (10), (26), (43): ``u_i = -K chi_i - F z_i``;

and the observers of the chosen design:

``"leaderless"`` (Theorem 4, (11), (12))
    ``chi_i' = (A - B K) chi_i + c G_x (zeta_i - sum_j l_ij chi_j)`` and
    ``z_i' = S z_i + c G_w (zeta_i - sum_j l_ij chi_j)``.
``"leader-follower"`` (Theorem 6, (43)-(45))
    the leader receives from no one, takes no control (``u_leader = 0``) and runs no
    observer (its ``chi``, ``z`` are reported as zero), so its own disturbance is not
    rejected: the followers track the *disturbed* leader (``docs/maths.md``, M7).  Followers
    run (11), (12) with the sum over ``chi_j`` restricted to followers (``Lbar``),
    while ``zeta_i`` includes the leader's state.
``"adaptive"`` (Theorem 5, (27)-(29), undirected graph)
    ``rho_i = x_i - chi_i``; one gain ``c_e`` per undirected edge ``e = {i, j}``, so
    ``c_ij = c_ji`` by construction (``docs/maths.md``, M8), ``c_e(0) = c0``;
    ``chi_i' = (A - B K) chi_i + G_x sum_j c_ij a_ij (rho_i - rho_j)``,
    ``z_i' = S z_i + G_w sum_j c_ij a_ij (rho_i - rho_j)`` and
    ``c_e' = |rho_i - rho_j|^2`` (unweighted, as in the paper).

Observers start at zero.

Where each part lives
---------------------
The arguments are validated by :mod:`cdr_design.simulation.problem` (a bad argument is
a ``SpecError`` naming it, a bad method an ``InputError`` from
:func:`cdr_design.simulation.methods.check_method`).  All three designs share one
closed-loop operator (:mod:`cdr_design.simulation.operator`): on the (N, d) state matrix
``X`` (``d = 2(n + s)``, one row ``[x, w, chi, z]`` per agent),
``X' = X M' + (Lw (X R')) P'``.  The trajectories fill one (T, N, d) array; the result's
x, w, chi, z are read-only views of it (:mod:`cdr_design.simulation.result`).

The fixed-gain designs are linear time-invariant, and :mod:`cdr_design.simulation.integrators`
integrates them along one of its routes, ``"auto"`` choosing from the operator's size and
coupling strength (:func:`~cdr_design.simulation.choice.choose_route`): dense ``expm``
of the assembled matrix for small networks, the Laplacian ``series`` on the structured
operator (the default beyond), and the ``stiff`` route (rational steps with a sparse LU,
:mod:`cdr_design.simulation.stiff`, falling back to ``bdf``) when a large c makes the
coupling stiff, unless the Laplacian's modes (:mod:`cdr_design.simulation.spectral`:
circulant, symmetric, or a dense Schur form) are expected to be faster; ``sparse``
(``expm_multiply``) and ``bdf`` on request.  A run whose time estimate
(:mod:`cdr_design.simulation.estimate`) exceeds ``max_seconds`` is refused before it starts.  The adaptive design
is nonlinear: :mod:`cdr_design.simulation.adaptive`.  ``make bench`` times the routes
against scipy.

This module is the array-level entry.  A design, a gains document or a file is simulated
through :func:`cdr_design.simulation.run.simulate` (``cdr.simulate``), which validates
the options, builds these arrays from the spec and judges the result.
"""

from __future__ import annotations

import numpy as np
import scipy.integrate  # noqa: F401 - tests patch the integrators' scipy through this module
import scipy.linalg  # noqa: F401
import scipy.sparse.linalg  # noqa: F401 - likewise (expm_multiply)

from cdr_design.errors import SimulationError
from cdr_design.rules import resolvable_growth, spectral_abscissa
from cdr_design.simulation.adaptive import ADAPTIVE_RTOL, simulate_adaptive
from cdr_design.simulation.choice import check_max_seconds, choose_route
from cdr_design.simulation.integrators import BDF_RTOL, EXPM_MAX_STATES, SERIES_MAX_STRENGTH_TIME, Progress, integrate
from cdr_design.simulation.methods import METHODS, check_method
from cdr_design.simulation.operator import ClosedLoop, closed_loop
from cdr_design.simulation.problem import MODES, Problem, numerical_failures, trajectory_array, validate
from cdr_design.simulation.result import SimulationResult
from cdr_design.spec import Mode
from cdr_design.spec.model import DEFAULT_TOLERANCE

__all__ = ["MODES", "METHODS", "EXPM_MAX_STATES", "SERIES_MAX_STRENGTH_TIME", "SimulationResult", "simulate"]


def _operator(p: Problem, c: float) -> ClosedLoop:
    return closed_loop(p.A, p.B, p.D, p.S, p.K, p.F, p.G_x, p.G_w, p.L, c, p.leader)


def _simulate_lti(p: Problem, method: str, progress: Progress | None,
                  tolerance: float, max_seconds: float) -> tuple[np.ndarray, str, float]:
    """Fixed-gain designs: trajectories (T, N, d), the label and the route's relative accuracy.

    The route and its time estimate come first (:func:`~cdr_design.simulation.choice.choose_route`):
    a run expected to exceed ``max_seconds`` is refused before any work.  A trajectory
    that leaves the floating-point range (a diverging network over a long horizon) is a
    SimulationError that says when, not a verdict judged on inf and nan.
    """
    op = _operator(p, p.c)
    choice = choose_route(op, p.t, method, max_seconds)
    out = trajectory_array(p)
    with numerical_failures(choice.route):
        label, rtol = integrate(op, choice.route, out, p.t, progress,
                                growth=resolvable_growth(tolerance, BDF_RTOL), modes=choice.modes)
    for k in range(p.t.size):  # one sample at a time: no full-size temporary
        if not np.isfinite(out[k]).all():
            raise SimulationError(
                "simulation", f"the states left the floating-point range by t = {p.t[k]:.4g} s: the network "
                              f"diverges (A's spectral abscissa is {spectral_abscissa(p.A):.3g}; an uncontrolled "
                              "leader, or the common trajectory, follows A). Shorten simulation.horizon "
                              "(--horizon).")
    return out, label, rtol




def _frozen(a: np.ndarray | None) -> np.ndarray | None:
    """The array made read-only, without a copy; None passes."""
    if a is None:
        return None
    a = a.view()
    a.flags.writeable = False
    return a


def simulate(
    *,
    mode: str,
    A,
    B,
    S,
    F,
    adjacency,
    K,
    G_x,
    G_w,
    c: float | None,
    c0: float | None,
    leader: int | None,
    x0,
    w0,
    horizon: float,
    samples: int,
    method: str = "auto",
    D=None,
    tolerance: float = DEFAULT_TOLERANCE,
    progress: Progress | None = None,
    max_seconds: float | None = None,
) -> SimulationResult:
    """Simulate the true closed-loop network of one design.

    Parameters
    ----------
    mode : {"leaderless", "adaptive", "leader-follower"}
        Theorem 4, Theorem 5 or Theorem 6 of the paper.
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    S : array_like, shape (s, s)
        Exosystem matrix.
    F : array_like, shape (m, s)
        Matched disturbance, ``D = B F``.
    adjacency : scipy.sparse matrix or array_like, shape (N, N)
        ``a_ij > 0`` when agent i receives agent j (row = receiver); nonnegative,
        zero diagonal.  Symmetric for ``"adaptive"``; the leader's row is zero for
        ``"leader-follower"``.
    K : array_like, shape (m, n)
        State feedback, ``A - B K`` Hurwitz.
    G_x : array_like, shape (n, n)
    G_w : array_like, shape (s, n)
        Observer gain ``G = [G_x; G_w]``.
    c : float or None
        Coupling gain (> 0) of the fixed-gain designs; None for ``"adaptive"``.
    c0 : float or None
        Initial value (>= 0) of every adaptive gain; None for the fixed-gain designs.
    leader : int or None
        Leader index for ``"leader-follower"``; None otherwise.
    x0 : array_like, shape (N, n)
        Initial plant states.
    w0 : array_like, shape (N, s)
        Initial disturbance states.  Observers start at zero.
    horizon : float
        Final time (> 0).
    samples : int
        Number (>= 2) of output times ``linspace(0, horizon, samples)``.
    D : array_like, shape (n, s), optional
        The plant's disturbance matrix; default ``B F``.  Pass the spec's own D
        when it was given (it equals B F only to the Assumption 1 tolerance).
    tolerance : float, optional
        The consensus tolerance the result will be judged against (adaptive design:
        the integration stops once the states have grown too far to resolve it, see
        :func:`cdr_design.rules.resolvable_growth`).
    method : {"auto", "expm", "series", "sparse", "stiff", "bdf", "spectral"}
        Integrator of the fixed-gain designs (:mod:`cdr_design.simulation.integrators`):
        dense ``expm`` of the output step, the Laplacian ``series`` on the structured
        operator, sparse ``expm_multiply``, the stiff route (``stiff``: rational steps with
        sparse LU, on the assembled matrix), ``bdf`` (solve_ivp BDF, its fallback) or
        ``spectral`` (the Laplacian's modes, :mod:`cdr_design.simulation.spectral`);
        ``"auto"`` is :func:`~cdr_design.simulation.choice.choose_route`.
        The adaptive design accepts only ``"auto"`` (it always uses ``solve_ivp``).
    progress : callable or None
        Called with the fraction of the run done (in [0, 1]) as it goes.
    max_seconds : float or None
        Refuse a fixed-gain run whose time estimate (:mod:`cdr_design.simulation.estimate`)
        is longer (default :data:`~cdr_design.simulation.estimate.DEFAULT_MAX_SECONDS`;
        ``inf``: no limit).  The adaptive design's nonlinear run has no estimate.

    Returns
    -------
    SimulationResult

    Raises
    ------
    cdr_design.errors.SpecError
        A wrong shape or value (a ``ValueError`` too); ``field`` is the argument's
        name and the message starts with it, e.g. ``"x0: expected (5, 4), found (4, 4)"``.
    cdr_design.errors.InputError
        Field ``method``: not one of :data:`METHODS`, not ``"auto"`` for the adaptive design,
        or ``spectral`` on a network without a usable basis (the reason is said).  Field
        ``max_seconds``: not a positive number, or the run is expected to take longer.
    cdr_design.errors.SimulationError
        The integration failed on valid numbers (exit 1).
    """
    p = validate(mode, A, B, S, F, adjacency, K, G_x, G_w, c, c0, leader, x0, w0, horizon, samples, D)
    check_method(p.mode, method)
    limit = check_max_seconds(max_seconds)
    gains = edges = None
    if p.mode is Mode.ADAPTIVE:
        states, gains, edges, label = simulate_adaptive(p, tolerance, progress)
        rtol = ADAPTIVE_RTOL
    else:
        states, label, rtol = _simulate_lti(p, method, progress, tolerance, limit)
    n, s = p.n, p.s
    states.flags.writeable = False  # x, w, chi, z below are views of this one array
    return SimulationResult(
        mode=p.mode.value,
        t=_frozen(p.t),
        x=states[..., :n],
        w=states[..., n:n + s],
        chi=states[..., n + s:2 * n + s],
        z=states[..., 2 * n + s:],
        gains=_frozen(gains),
        edges=_frozen(edges),
        leader=p.leader,
        method=label,
        rtol=rtol,
        K=_frozen(p.K),
        F=_frozen(p.F),
    )
