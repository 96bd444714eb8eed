"""Integrators of the fixed-gain closed loop ``X' = X M' + L X C'`` (:mod:`.operator`), and the choice between them.

Every route fills one preallocated array ``out`` of shape ``(T, N, d)`` (the result's
x, w, chi, z are views of it) and returns a :class:`Propagation`-like label and accuracy.

Routes
------
``"expm"``
    Dense ``scipy.linalg.expm(A_cl h)`` of the assembled closed loop for the output step
    ``h``, then repeated products: exact, for small networks (:data:`EXPM_MAX_STATES`).
``"series"``
    The Laplacian series (docs/maths.md, M17), on the structured operator (never assembled).  Because
    ``I (x) M`` and ``L (x) C`` multiply as ``L^k (x) (words in M and C)``,
    ``expm(h (I (x) M + L (x) C)) = sum_k L^k (x) Phi_k(h)`` where ``Phi_k`` is the
    coefficient of ``lambda^k`` in ``expm(h (M + lambda C))``: ``d x d`` matrices, computed
    once, exactly (scaling and squaring in the algebra of matrix polynomials truncated
    after ``lambda^Kmax``).  The local dynamics ``M``, however fast, are inside the
    ``Phi_k``; only the coupling is expanded.  With the shift ``sigma = max_i l_ii``,
    ``L = sigma I + L_s`` and ``||L_s||_inf = max_i l_ii = sigma`` (half of ``||L||_inf``),
    so the series is taken in ``L_s`` with ``M_s = M + sigma C``.  One step is then
    Horner's rule, ``Y = X Phi_K'; Y = L_s Y + X Phi_k'`` for ``k = K-1..0``: K sparse
    products with the (N, d) matrix and K + 1 small dense ones.  The truncation is the
    route's error control: ``||sum_{k>K} L_s^k (x) Phi_k||_inf <= sum_{k>K} ||L_s||^k
    ||Phi_k||_inf``, evaluated from the computed ``Phi_k`` up to ``Kmax``; K is the
    least order whose remainder is below :data:`SERIES_RTOL` divided by the number of
    steps, with :data:`SERIES_MARGIN` computed terms beyond it that are all below it.
``"sparse"``
    ``scipy.sparse.linalg.expm_multiply`` on the assembled sparse matrix: kept as a
    choice (``--method sparse``) and as the bench's baseline; ``"auto"`` no longer picks it.
``"stiff"``
    The stiff route: :func:`stiff_propagate` on the assembled sparse matrix, the rational
    propagator of :mod:`cdr_design.simulation.stiff` (docs/maths.md, M18), with BDF as its
    fallback.
``"bdf"``
    ``solve_ivp`` BDF with the sparse matrix as its exact Jacobian, rtol :data:`BDF_RTOL`
    (:func:`bdf_propagate`): the fallback, and a choice (``--method bdf``).

:func:`choose_integrator` picks one from the operator's measured properties.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
import scipy.integrate
import scipy.linalg
import scipy.sparse as sp
import scipy.sparse.linalg

from cdr_design.errors import SimulationError
from cdr_design.rules import stiff_resolvable
from cdr_design.threads import one_blas_thread
from cdr_design.simulation.operator import ClosedLoop

__all__ = ["Propagation", "Progress", "EXPM_MAX_STATES", "SERIES_MAX_STRENGTH_TIME", "SERIES_RTOL",
           "SERIES_MARGIN", "SERIES_MAX_TERMS", "SERIES_STEP_STRENGTH", "BDF_RTOL", "BDF_ATOL_SCALE",
           "ROUTE_RTOL", "choose_integrator", "coupling_strength", "integrate", "stiff_propagate",
           "series_terms"]

#: A callback told the fraction of the run done, in [0, 1] (``None``: no progress).
Progress = Callable[[float], None]

#: Largest closed-loop state count ``N d`` for which ``"auto"`` uses the dense ``expm``:
#: one dense ``expm`` of a 600 x 600 matrix and T dense products cost about 0.1 s, which
#: the series route's planning alone comes close to; beyond, the dense cost grows as
#: ``(N d)^3`` (and ``(N d)^2`` memory) while the series grows as ``N``.
EXPM_MAX_STATES: int = 600
#: ``"auto"`` takes the series route while ``kappa * horizon`` is at most this, where
#: ``kappa = ||L_s||_inf ||C||_inf`` (:func:`coupling_strength`, per second) is the size
#: of what the series expands in: its cost grows about linearly with ``kappa * horizon``
#: (substeps of ``kappa h <= SERIES_STEP_STRENGTH``, each of about 20-35 sparse
#: products), while the stiff route's barely depends on it.  Measured with the stiff
#: route (YF-22 formation, 1,000 followers, 40 s, 401 samples, the gains of the
#: default design with c varied; one run each, this 2-core machine, lightly loaded):
#: kappa T = 43,000 (c = 20) series 2.3 s, stiff 4.1 s; 130,000 (c = 60) 6.7 s and
#: 4.2 s; 324,000 (c = 150) 16.8 s and 4.2 s.  Both costs grow linearly in N on a
#: formation, so the crossover, near 80,000, does not move with N; the stiff route's
#: LU fill and its Pade fallback (stiff and fast-oscillating modes) make it the less
#: predictable of the two, so the series keeps the middle.
SERIES_MAX_STRENGTH_TIME: float = 8e4
#: Largest ``kappa h`` of one series step: a longer output step is split into
#: substeps.  The terms of a step of ``kappa h`` about x shrink like ``x^k / k!`` times
#: the transient growth of ``expm(t M)``, so a longer step needs more terms per second
#: simulated less (YF-22, c = 1.1: 21 terms at h = 0.1 s, 29 at h = 0.2 s, so one step
#: of 0.2 s is cheaper than two of 0.1 s) but may lose digits to cancellation: the
#: terms' bound peaks near ``e^x / sqrt(2 pi x)`` (4e5 at x = 16, so at worst 1e-10 of
#: rounding).  Measured at kappa h = 12 (10,000 followers, h = 0.2 s): 6e-13 from
#: expm_multiply over the run, relative to the largest state.
SERIES_STEP_STRENGTH: float = 16.0
#: The series route's truncation budget over the whole run, relative to the state's
#: inf-norm at each step: each of the S steps truncates at most ``SERIES_RTOL / S``.
SERIES_RTOL: float = 1e-9
#: Computed terms beyond the chosen order that must all be below the budget (the
#: remainder is then a sum of terms that decay factorially; see the module docstring).
SERIES_MARGIN: int = 6
#: Most terms computed; a step that needs more is halved.
SERIES_MAX_TERMS: int = 64
#: Most substeps per output step before the series gives up (a SimulationError): only
#: numbers far outside any design reach it (kappa h / SERIES_STEP_STRENGTH is the
#: count the strength asks for; halving beyond it means the local block's terms grow).
SERIES_MAX_SUBSTEPS: int = 2 ** 16
#: Relative tolerance of the BDF fallback (absolute: BDF_ATOL_SCALE * max |y0|).  BDF's
#: error control is local: it does not bound the global error, which grows with the
#: horizon and the unstable modes.  Measured against dense expm on small stiff cases
#: (6 agents, c = 50, 2 s, errors relative to the largest state over the run): rtol
#: 1e-8 gave up to 5e-5, 1e-10 up to 1.1e-6, 1e-11 up to 1.6e-7.  So 1e-11, and the
#: route claims :data:`BDF_CLAIM`.  It is the fallback only (the rational propagator
#: is the stiff route), so its cost matters less than its honesty.
BDF_RTOL: float = 1e-11
#: BDF's absolute tolerance, times max |y0|.  Known limit: on a diverging trajectory
#: (an uncontrolled, unstable leader) BDF grinds once eps max |y| passes it, until the
#: growth stop (rules.resolvable_growth at BDF_RTOL) ends the run; a larger atol (1e-7)
#: would cure that but failed the 1e-6 accuracy contract.  BDF is the fallback only:
#: the stiff route's rational propagator handles unstable modes.
BDF_ATOL_SCALE: float = 1e-14
#: The accuracy the BDF route claims (relative to the largest state): the accuracy
#: contract, six times the worst global error measured above.
BDF_CLAIM: float = 1e-6
#: Relative accuracy of each route (what the verdicts treat as noise).  The exact
#: routes are accurate to rounding accumulated over a few hundred steps (1e-12); the
#: series to its truncation budget plus that; BDF to :data:`BDF_CLAIM`.
ROUTE_RTOL = {"expm": 1e-12, "series": SERIES_RTOL + 1e-12, "sparse": 1e-12, "bdf": BDF_CLAIM}


@dataclass(frozen=True)
class Propagation:
    """What the stiff engine returns: trajectories ``y`` (T, states), a label, its rtol."""

    y: np.ndarray
    label: str
    rtol: float


# --------------------------------------------------------------------------- choice


def _shift(L: sp.csr_matrix) -> tuple[float, sp.csr_matrix, float]:
    """``sigma = max_i l_ii``, ``L_s = L - sigma I`` and ``||L_s||_inf``."""
    sigma = float(L.diagonal().max()) if L.shape[0] else 0.0
    Ls = (L - sigma * sp.identity(L.shape[0], format="csr")).tocsr()
    Ls.eliminate_zeros()
    norm = float(np.asarray(abs(Ls).sum(axis=1)).max()) if Ls.nnz else 0.0
    return sigma, Ls, norm


def _inf(a: np.ndarray) -> float:
    return float(np.abs(a).sum(axis=-1).max())


def coupling_strength(op: ClosedLoop) -> float:
    """``kappa = ||L - sigma I||_inf ||C||_inf`` (1/s): what the series route expands in."""
    return _shift(op.laplacian)[2] * _inf(op.coupling_block())


def choose_integrator(states: int, strength: float, horizon: float) -> str:
    """The route of ``method="auto"``, from the operator's measured properties.

    Parameters
    ----------
    states : int
        ``N d``, the closed loop's state count.
    strength : float
        :func:`coupling_strength` ``kappa`` of the operator.
    horizon : float
        Seconds simulated.

    Returns
    -------
    ``"expm"`` up to :data:`EXPM_MAX_STATES` states (exact, and cheapest there);
    ``"series"`` while ``kappa * horizon <= SERIES_MAX_STRENGTH_TIME`` (its cost grows
    with that product, not with the speed of the local dynamics); ``"stiff"`` (the rational
    propagator, with BDF as its fallback) beyond, where a large coupling gain makes the
    closed loop stiff.
    """
    if states <= EXPM_MAX_STATES:
        return "expm"
    return "series" if strength * horizon <= SERIES_MAX_STRENGTH_TIME else "stiff"


# --------------------------------------------------------------------------- series


def _poly_mul(P: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """Product of matrix polynomials (coefficients (K+1, d, d)) truncated after lambda^K."""
    out = np.empty_like(P)
    for k in range(P.shape[0]):
        out[k] = np.einsum("kij,kjl->il", P[:k + 1], Q[k::-1])
    return out


def series_terms(Ms: np.ndarray, C: np.ndarray, h: float, terms: int, weight: float) -> np.ndarray:
    """``Phi_k``, ``k = 0..terms-1``: the coefficients of ``lambda^k`` in ``expm(h (Ms + lambda C))``.

    Scaling and squaring in the algebra of matrix polynomials truncated after
    ``lambda^(terms-1)`` (truncation commutes with products, so the kept coefficients
    are exact): the weighted norm ``sum_k weight^k ||P_k||_inf`` is submultiplicative, so
    scaling ``h (||Ms|| + weight ||C||)`` to at most 1/2 and a degree-18 Taylor
    polynomial leave a relative error below ``0.5^19 / 19! e^0.5``, about 1e-23.
    """
    d = Ms.shape[0]
    size = h * (_inf(Ms) + weight * _inf(C))
    if not math.isfinite(size) or size > 2.0 ** 62:  # 63 squarings and more: no design has such numbers
        raise FloatingPointError(f"the Laplacian series does not converge for these numbers (step {h:.3g} s, "
                                 f"h (||M_s|| + w ||C||) = {size:.3g})")
    q = max(0, math.ceil(math.log2(size / 0.5))) if size > 0.5 else 0
    Z0, Z1 = Ms * (h / 2 ** q), C * (h / 2 ** q)
    eye = np.zeros((terms, d, d))
    eye[0] = np.eye(d)
    E = eye.copy()
    for j in range(18, 0, -1):  # Horner: E = I + Z E / j
        ZE = np.empty_like(E)
        ZE[:] = Z0 @ E
        ZE[1:] += Z1 @ E[:-1]
        E = eye + ZE / j
    for _ in range(q):
        E = _poly_mul(E, E)
    return E


@dataclass(frozen=True)
class SeriesPlan:
    """One series step: ``substeps`` steps of ``h`` per output step, ``Phi`` (K+1, d, d)."""

    sigma: float
    Ls: sp.csr_matrix
    Phi: np.ndarray
    h: float
    substeps: int
    remainder: float

    @property
    def order(self) -> int:
        return self.Phi.shape[0] - 1


def plan_series(op: ClosedLoop, h_out: float, steps: int) -> SeriesPlan:
    """Substeps and truncation order for output step ``h_out`` over ``steps`` steps (see the module docstring)."""
    sigma, Ls, weight = _shift(op.laplacian)
    C = op.coupling_block()
    Ms = op.M + sigma * C
    kappa = weight * _inf(C)
    # Expand in the normalised L_s / w (inf-norm 1) with C scaled by w: the same series
    # (L_s^k (x) Phi_k = (L_s / w)^k (x) w^k Phi_k), with no power of w ever formed, so only
    # c L matters and not how it is split between c and the edge weights.
    if weight > 0:
        Ls, C = (Ls / weight).tocsr(), C * weight
    substeps = max(1, math.ceil(h_out * kappa / SERIES_STEP_STRENGTH))
    while True:
        h = h_out / substeps
        budget = SERIES_RTOL / (steps * substeps)
        if substeps > SERIES_MAX_SUBSTEPS:
            raise FloatingPointError(
                f"the Laplacian series would need more than {SERIES_MAX_SUBSTEPS} substeps per sample "
                f"(step {h:.3g} s; coupling strength {kappa:.3g} per second): use --method stiff")
        Phi = series_terms(Ms, C, h, SERIES_MAX_TERMS, 1.0)
        if not np.all(np.isfinite(Phi)):
            # an ArithmeticError: the simulator reports it as a SimulationError (exit 1)
            raise FloatingPointError(
                f"the Laplacian series does not converge for these numbers (step {h:.3g} s, "
                f"{substeps} substeps per sample, terms not finite)")
        sizes = np.array([_inf(Phi[k]) for k in range(Phi.shape[0])])
        # remainder[k] = sum of the computed terms after k
        remainder = np.append(np.cumsum(sizes[::-1])[::-1][1:], 0.0)
        for K in range(SERIES_MAX_TERMS - SERIES_MARGIN):
            if remainder[K] <= budget and np.all(sizes[K + 1:K + 1 + SERIES_MARGIN] <= budget):
                return SeriesPlan(sigma, Ls, np.ascontiguousarray(Phi[:K + 1]), h, substeps, float(remainder[K]))
        substeps *= 2


def _error_coordinates(op: ClosedLoop) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``T`` with ``T q = [x, w, x - chi, w - z]`` (``T = T^-1``), and the columns ``J`` the
    coupling reads and the rows ``I`` it writes in those coordinates.

    In ``[x, w, e]`` the observer errors ``e = [x - chi, w - z]`` obey
    ``e_x' = A e_x + B F e_w + (D - B F) w - c G_x (L e_x)``, ``e_w' = S e_w - c G_w (L e_x)``:
    the coupling reads ``e_x`` only, and the rows that feed ``e`` are ``e`` itself (and
    ``w`` when D differs from B F at all: decided exactly, no tolerance).  It writes ``e``,
    which feeds ``x``; ``w`` never sees it.  So every term ``Phi_k``, ``k >= 1``, of the
    series is zero outside rows I = (x, e) and columns J = (e) or (w, e): those terms
    need the powers ``L_s^k`` of the N x |J| matrix only (6 columns instead of 12 for
    the YF-22 plant).
    """
    n, s, d = op.n, op.s, op.d
    T = np.eye(d)
    T[n + s:, :n + s] = np.eye(n + s)
    T[n + s:, n + s:] = -np.eye(n + s)
    mismatch = bool(np.any(op.M[:n, n:n + s] + op.M[:n, 2 * n + s:] != 0))  # D - B F, exactly
    J = np.arange(n if mismatch else n + s, d)
    I = np.concatenate([np.arange(n), np.arange(n + s, d)])
    return T, J, I


def _integrate_series(op: ClosedLoop, out: np.ndarray, t: np.ndarray, progress: Progress | None) -> str:
    """The Laplacian series (module docstring), on the structured operator.

    In the coordinates of :func:`_error_coordinates` one step is
    ``X~ <- X~ Phi~_0' + [sum_{k=1..K} Z_k Psi_k'] on the columns I``, with
    ``Z_k = L_s^k X~_J`` (K sparse products with an N x |J| matrix) and
    ``Psi_k = Phi~_k[I, J]``; the trajectories are stored in the original coordinates.
    """
    steps = t.size - 1
    plan = plan_series(op, float(t[1] - t[0]), steps)
    K = plan.order
    T, J, I = _error_coordinates(op)
    tilde = np.einsum("ij,kjl,lm->kim", T, plan.Phi, T)  # Phi~_k = T Phi_k T^-1, T^-1 = T
    Phi0T = np.ascontiguousarray(tilde[0].T)
    PsiT = np.ascontiguousarray(np.transpose(tilde[1:][:, I][:, :, J], (0, 2, 1)))  # (K, |J|, |I|)
    Ls = plan.Ls
    n, s = op.n, op.s
    j0, d = int(J[0]), op.d  # J = j0..d-1 and I = (0..n-1, n+s..d-1): slices, not index arrays
    Xt = np.ascontiguousarray(out[0] @ T.T)
    Xnext = np.empty_like(Xt)  # two buffers: no fresh N x d allocation per step
    acc = np.empty((Xt.shape[0], I.size))
    part = np.empty_like(acc)
    for k in range(1, t.size):
        for _ in range(plan.substeps):
            Z = Xt[:, j0:]
            acc[:] = 0.0
            for j in range(K):  # acc = sum_k Z_k Psi_k', Z_k = L_s Z_(k-1)
                Z = Ls @ Z
                np.matmul(Z, PsiT[j], out=part)
                acc += part
            np.matmul(Xt, Phi0T, out=Xnext)
            Xnext[:, :n] += acc[:, :n]
            Xnext[:, n + s:] += acc[:, n:]
            if op.leader is not None:  # the leader runs no observer: chi = z = 0 exactly
                Xnext[op.leader, n + s:] = Xnext[op.leader, :n + s]
            Xt, Xnext = Xnext, Xt
        # back to [x, w, chi, z]: chi = x - e_x, z = w - e_w (T^-1 = T)
        out[k, :, :n + s] = Xt[:, :n + s]
        np.subtract(Xt[:, :n + s], Xt[:, n + s:], out=out[k, :, n + s:])
        if op.leader is not None:
            out[k, op.leader, n + s:] = 0.0
        if progress is not None:
            progress(k / steps)
    return (f"series: Laplacian series on the structured operator, order {K}, {plan.substeps} "
            f"step(s) of {plan.h:.4g} s per sample, remainder <= {plan.remainder:.1e} per step")


# --------------------------------------------------------------------- assembled


def _integrate_expm(A_cl: sp.csr_matrix, out: np.ndarray, t: np.ndarray, progress: Progress | None) -> str:
    """Exact propagation: one dense ``Phi = expm(A_cl h)``, then ``y_k = Phi y_{k-1}``."""
    h = t[1] - t[0]
    phi = scipy.linalg.expm(A_cl.toarray() * h)
    flat = out.reshape(t.size, -1)
    for k in range(1, t.size):
        flat[k] = phi @ flat[k - 1]
        if progress is not None:
            progress(k / (t.size - 1))
    return f"expm: scipy.linalg.expm(A_cl*h), h={h:.6g}, repeated products (exact)"


def _integrate_sparse(A_cl: sp.csr_matrix, out: np.ndarray, t: np.ndarray, progress: Progress | None) -> str:
    """``scipy.sparse.linalg.expm_multiply`` on the uniform output grid (Al-Mohy and
    Higham's truncated Taylor series, error control to double precision)."""
    flat = out.reshape(t.size, -1)
    flat[:] = scipy.sparse.linalg.expm_multiply(
        A_cl, flat[0].copy(), start=t[0], stop=t[-1], num=t.size, endpoint=True,
        traceA=float(A_cl.diagonal().sum()))
    return "sparse: scipy.sparse.linalg.expm_multiply on the output grid (exact to double precision)"


def bdf_propagate(A_sparse: sp.spmatrix, y0: np.ndarray, t: np.ndarray, *,
                  progress: Progress | None = None, growth: float | None = None) -> Propagation:
    """``solve_ivp`` BDF with ``A`` as its exact Jacobian, rtol :data:`BDF_RTOL`: the stiff
    route's fallback (and ``--method bdf``), claiming :data:`BDF_CLAIM`.  It is slow: at
    rtol 1e-8 a 1,000-agent, 40 s run at c = 745 took 195 s on a loaded machine where
    the rational propagator took 4-11 s.

    ``growth``: stop with a SimulationError once ``max |y|`` passes ``growth`` times its
    initial size (:func:`cdr_design.rules.resolvable_growth`): BDF's absolute tolerance
    is fixed at the start, and a diverging trajectory (an uncontrolled, unstable leader)
    makes it grind on ever smaller steps for a disagreement it can no longer resolve.
    """
    A_csc = sp.csc_matrix(A_sparse)
    atol = BDF_ATOL_SCALE * max(float(np.abs(y0).max()), 1.0)  # see BDF_ATOL_SCALE
    span = float(t[-1] - t[0])

    def rhs(time: float, y: np.ndarray) -> np.ndarray:
        if progress is not None:
            progress((time - t[0]) / span)
        return A_csc @ y

    events = []
    if growth is not None:
        limit = growth * max(1.0, float(np.abs(y0).max()))

        def grown(_time: float, y: np.ndarray) -> float:
            return limit - float(np.abs(y).max())

        grown.terminal = True
        events = [grown]
    sol = scipy.integrate.solve_ivp(rhs, (t[0], t[-1]), y0, method="BDF", t_eval=t, jac=A_csc,
                                    rtol=BDF_RTOL, atol=atol, events=events or None)
    if sol.status == 1:
        raise SimulationError(
            "simulation", f"the states grew to {growth:g} times their initial size by t = "
                          f"{float(sol.t_events[0][0]):.3g} s, beyond which BDF's accuracy ({BDF_CLAIM:g}) "
                          "cannot resolve the consensus tolerance: the network diverges (its common or "
                          "leader trajectory follows an unstable A). Shorten simulation.horizon (--horizon), "
                          "or use --method expm or series")
    if not sol.success:
        raise SimulationError("simulation", f"BDF integration failed: {sol.message}")
    return Propagation(sol.y.T, f"bdf: solve_ivp BDF, sparse Jacobian, rtol={BDF_RTOL:g}, atol={atol:.1e} "
                                f"(accurate to about {BDF_CLAIM:g})", BDF_CLAIM)


def stiff_propagate(op: ClosedLoop, y0: np.ndarray, t: np.ndarray, *,
                    progress: Progress | None = None, growth: float | None = None) -> Propagation:
    """THE stiff route, on the assembled sparse closed loop: ``y' = A y``, ``y(t0) = y0``.

    The rational propagator (:func:`cdr_design.simulation.stiff.propagate`: constant
    substeps, LU factorisations made once, its accuracy claim backed by a-posteriori
    checks) where :func:`cdr_design.rules.stiff_resolvable` trusts it on the slow modes,
    the eigenvalues of the local block M (those of A, S and A - BK; the coupling only
    adds decay to the observer error, docs/maths.md, M4); otherwise, or when it reports
    a failure, :func:`bdf_propagate`, and the label says why.
    """
    from cdr_design.simulation.stiff import propagate

    A_cl = op.assembled()
    H = float(t[1] - t[0])
    fit = stiff_resolvable(np.linalg.eigvals(op.M), H)
    if fit.holds:
        try:
            return propagate(A_cl, y0, t, progress=progress)
        except SimulationError as exc:
            why = f"the rational propagator failed: {exc.message}"
    else:
        why = (f"a local mode turns {fit.value:.3g} rad per output step, beyond the rational "
               f"propagator's {fit.bound:g} (rules.stiff_resolvable)")
    prop = bdf_propagate(A_cl, y0, t, progress=progress, growth=growth)
    return Propagation(prop.y, f"{prop.label} ({why})", prop.rtol)


def _integrate_stiff(op: ClosedLoop, out: np.ndarray, t: np.ndarray, progress: Progress | None,
                     engine: Callable[..., Propagation], growth: float | None) -> tuple[str, float]:
    flat = out.reshape(t.size, -1)
    prop = engine(op, flat[0].copy(), t, progress=progress, growth=growth)
    flat[:] = prop.y
    return prop.label, prop.rtol


_ASSEMBLED = {"expm": _integrate_expm, "sparse": _integrate_sparse}


def integrate(op: ClosedLoop, route: str, out: np.ndarray, t: np.ndarray,
              progress: Progress | None = None, growth: float | None = None, modes=None) -> tuple[str, float]:
    """Fill ``out`` (T, N, d; ``out[0]`` the initial state) along ``route``; return its
    label and relative accuracy (:data:`ROUTE_RTOL`, or what the stiff engine reports).
    ``growth``: BDF stops there (:func:`bdf_propagate`).  ``modes``: the Laplacian's
    basis (:func:`cdr_design.simulation.modes.laplacian_modes`), for ``"spectral"``."""
    if route == "spectral":  # large dense work (the basis, the back transform): every core
        from cdr_design.simulation.spectral import integrate_spectral

        label, rtol = integrate_spectral(op, modes, out, t, progress)
        if op.leader is not None:
            out[:, op.leader, op.n + op.s:] = 0.0
        return label, rtol
    # The routes multiply small dense blocks (N x d by d x (K+1)d, or a 600 x 600 matrix
    # by a vector) thousands of times; measured on this 2-core machine under load
    # (N = 10,000, d = 12, K = 23, 50 steps): 6.1 s in those products with OpenBLAS's two
    # threads, 0.23 s with one (cdr_design.threads says why).
    with one_blas_thread():
        if route == "series":
            return _integrate_series(op, out, t, progress), ROUTE_RTOL[route]
        if route == "stiff":
            label, rtol = _integrate_stiff(op, out, t, progress, stiff_propagate, growth)
        elif route == "bdf":
            label, rtol = _integrate_stiff(
                op, out, t, progress,
                lambda o, y0, tt, progress, growth: bdf_propagate(o.assembled(), y0, tt, progress=progress,
                                                                  growth=growth), growth)
        else:
            label, rtol = _ASSEMBLED[route](op.assembled(), out, t, progress), ROUTE_RTOL[route]
    if op.leader is not None:
        out[:, op.leader, op.n + op.s:] = 0.0
    return label, rtol
