"""Rules of the agent and its observer: Assumption 1 (D = B F), observability (PBH),
the stored Q and G, the LQR gain, and the decay-rate and gain-bound objectives of the
observer LMI (docs/maths.md, M2, M4, M10)."""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg as sla

from cdr_design.rules.core import EPS, Verdict, eig_rounding, singular_value_rounding, sym_eig_extremes, symmetrise

__all__ = ["MATCHED_RTOL", "matched_residual", "STRUCTURE_RTOL", "pbh_margin", "imaginary_axis_bound", "imaginary_axis_frequencies", "Q_SYMMETRY_SPACINGS", "q_symmetry", "observer_gain_residual", "STORED_RTOL", "stored_eigenvalue", "LQR_RTOL", "GAIN_SLACK", "RATE_SEARCH_RTOL", "gain_target", "rate_search_margin", "gain_norm", "STORED_ROUNDINGS", "lmi_rate"]

# ---------------------------------------------------------------- D = B F

#: ``D = B F`` holds when ``||D - B F||_F`` is at most this fraction of the scale of
#: the product.  Matrices typed with ten significant digits agree to about 1e-10.
MATCHED_RTOL = 1e-9


def matched_residual(B: np.ndarray, F: np.ndarray, D: np.ndarray) -> Verdict:
    """Assumption 1, ``D = B F``: relative residual ``||D - B F||_F / max(||D||_F, ||B||_F ||F||_F)``.

    Relative to the larger of ``D`` and the product's natural scale, so scaling B,
    F and D together cannot change the verdict; ``D = B F = 0`` (no disturbance) is
    residual 0.  Holds iff the relative residual is at most ``MATCHED_RTOL``.
    """
    resid = float(np.linalg.norm(np.asarray(D) - np.asarray(B) @ np.asarray(F), "fro"))
    scale = max(float(np.linalg.norm(D, "fro")),
                float(np.linalg.norm(B, "fro")) * float(np.linalg.norm(F, "fro")))
    rel = resid / scale if scale > 0 else 0.0
    return Verdict(bool(rel <= MATCHED_RTOL), rel, MATCHED_RTOL, MATCHED_RTOL - rel)


# ----------------------------------------------------------- observability

#: Relative threshold of the structural tests: "on the imaginary axis", "distinct",
#: PBH rank.  Eigenvalues of a nearly defective S are only accurate to about sqrt(eps),
#: so a structural claim closer than 1e-8 (relative) is not trusted either way.
STRUCTURE_RTOL = 1e-8


def _unit(mat: np.ndarray) -> np.ndarray:
    norm = float(np.linalg.norm(mat, 2))
    return mat / norm if norm > 0 else mat


def _pbh_least(S: np.ndarray, C: np.ndarray) -> float:
    k = S.shape[0]
    s_norm = float(np.linalg.norm(S, 2))
    scale = s_norm if s_norm > 0 else 1.0
    c_unit = _unit(C).astype(complex)
    worst = np.inf
    # S and C are real: the stacked matrix at conj(lambda) is the conjugate of the one at lambda,
    # with the same singular values, and LAPACK returns a real matrix's complex eigenvalues in
    # exactly conjugate pairs, so the lower half plane adds nothing (half the SVDs at k = 96)
    for lam in (lam for lam in np.linalg.eigvals(S) if lam.imag >= 0):
        stacked = np.vstack([(lam * np.eye(k) - S) / scale, c_unit])
        worst = min(worst, float(np.linalg.svd(stacked, compute_uv=False)[-1]))
    return worst


def pbh_margin(S: np.ndarray, C: np.ndarray) -> Verdict:
    """PBH observability of ``(S, C)``, scale-free: ``min_lambda sigma_min([(lambda I - S) / ||S||; C / ||C||])``.

    Observability cannot change when S or C is multiplied by a nonzero number, so
    both blocks are normalised to unit 2-norm before the least singular value is
    taken over the eigenvalues lambda of S (a zero block stays zero).  Nor can it
    change under a change of state coordinates ``(T^-1 S T, C T)``: the margin is
    the larger of the one in the given coordinates and the one after LAPACK's
    diagonal balancing of S (``gebal``: T a diagonal of powers of two, so the
    transformed pair is exact and an unobservable pair stays exactly
    unobservable).  Balancing is what makes A_H = [[A, D], [0, S]] with D x 1e8 or
    A x 1e4 judged like the unscaled problem: the plain margin would fall with the
    ratio of the blocks although observability is the same (``docs/maths.md``, M10).
    The margin is a relative distance to an unobservable pair in those
    coordinates; at most ``STRUCTURE_RTOL`` means unobservable or numerically
    ill-conditioned.
    """
    S = np.asarray(S, dtype=float)
    C = np.asarray(C, dtype=float)
    if S.size == 0:
        return Verdict(True, np.inf, STRUCTURE_RTOL, np.inf)
    plain = _pbh_least(S, C)
    _, (t, _) = sla.matrix_balance(S, permute=False, separate=True)
    balanced = _pbh_least(S * (t[None, :] / t[:, None]), C * t[None, :])
    worst = max(plain, balanced)
    return Verdict(bool(worst > STRUCTURE_RTOL), worst, STRUCTURE_RTOL, worst - STRUCTURE_RTOL)


def imaginary_axis_bound(S: np.ndarray) -> float:
    """Largest real part an eigenvalue of S may have and still count as on the imaginary
    axis, and least separation between two that count as distinct: ``STRUCTURE_RTOL max(1, ||S||_2)``.

    Relative to ``||S||`` (eigenvalues scale with S), with a floor of 1 so that S = 0
    (a constant disturbance) is judged in absolute terms.
    """
    return STRUCTURE_RTOL * max(1.0, float(np.linalg.norm(np.asarray(S, dtype=float), 2)))

def imaginary_axis_frequencies(S: np.ndarray) -> list[float]:
    """The distinct frequencies |Im lambda| of S's eigenvalues on the imaginary axis (real part
    within :func:`imaginary_axis_bound`): where every per-link gain of the observer error is at
    least 1 (docs/maths.md, M21).  The one home of "S has imaginary-axis eigenvalues"."""
    S = np.asarray(S, dtype=float)
    if S.size == 0:
        return []
    bound = imaginary_axis_bound(S)
    return sorted({float(abs(e.imag)) for e in np.linalg.eigvals(S) if abs(e.real) <= bound})


# ------------------------------------------------------------- stored numbers

#: ``Q`` is stored symmetric: ``||Q - Q'||_1`` may be this many spacings of ``||Q||_1``.
Q_SYMMETRY_SPACINGS = 100.0


def q_symmetry(Q: np.ndarray) -> Verdict:
    """``||Q - Q'||_1 <= 100 spacing(||Q||_1)`` (scipy.linalg's own symmetry test)."""
    asym = float(np.linalg.norm(Q - Q.T, 1))
    tol = Q_SYMMETRY_SPACINGS * float(np.spacing(np.linalg.norm(Q, 1)))
    return Verdict(bool(asym <= tol), asym, tol, tol - asym)


def observer_gain_residual(Q: np.ndarray, G: np.ndarray, H: np.ndarray) -> Verdict:
    """``G = Q^-1 H'``: ``||Q G - H'||_F / (||Q||_F ||G||_F) <= 16 k eps`` (k = n + s).

    A backward-stable solve leaves a residual of a few ``eps ||Q|| ||G||``.
    """
    k = Q.shape[0]
    resid = float(np.linalg.norm(Q @ G - H.T, "fro"))
    scale = float(np.linalg.norm(Q, "fro") * np.linalg.norm(G, "fro"))
    rel = resid / scale if scale > 0 else np.inf
    tol = 16.0 * k * EPS
    return Verdict(bool(rel <= tol), rel, tol, tol - rel)


#: Stored eigenvalue summaries (lambda_min(Q), lambda_max(M)) must be reproduced to
#: this relative accuracy plus the rounding bound of the matrix.
STORED_RTOL = 1e-9


def stored_eigenvalue(stored: float, recomputed: float, rounding: float) -> Verdict:
    """``|stored - recomputed| <= STORED_RTOL |recomputed| + rounding``."""
    gap = abs(stored - recomputed)
    tol = STORED_RTOL * abs(recomputed) + rounding
    return Verdict(bool(gap <= tol), gap, tol, tol - gap)


#: An LQR gain recomputed on another machine (another BLAS kernel) agrees to about
#: cond(ARE) x eps relative to max(1, |K|): measured up to 3.5e-8 between the AVX-512
#: and Haswell kernels on random, moderately ill-conditioned problems.  1e-6 leaves
#: about thirty times that; an edit of K larger than that is caught, and a smaller one
#: cannot matter, because A - BK Hurwitz, which is what the theorems need, is
#: re-checked from the stored K itself.
LQR_RTOL = 1e-6
# ---- decay-rate and gain-bound objectives
# Added for design.decay_rate (beta) and design.gain_bound (g): the rules that certify a
# decay-rate LMI's exponent and an observer gain's norm from the returned numbers
# (``docs/maths.md``, M2, M4).

#: The observer SDP aims at ``||G||_2 <= g (1 - GAIN_SLACK)`` instead of ``g``: Clarabel
#: meets its constraints to about 1e-8 (relative), so a Q that meets ``Q >= I / g'`` to
#: solver accuracy still proves ``||G||_2 < g`` with a margin a thousand times that; the
#: cost, 1e-5 of the bound, is below anything a user can mean by a gain bound.
GAIN_SLACK = 1e-5
#: The least-gain-bound search asks for the decay rate ``beta + delta`` with
#: ``delta = RATE_SEARCH_RTOL max(1, ||A_H||_1 + beta)``: a small, scale-relative rate
#: margin, so that the bound it reports is met by a Q with
#: ``Q (A_H + beta I) + (..)' Q - 2 H'H <= -2 delta Q``, which re-checks beyond rounding.
RATE_SEARCH_RTOL = 1e-6


def gain_target(g: float) -> float:
    """The bound the SDP aims at for ``design.gain_bound = g``: ``g (1 - GAIN_SLACK)``."""
    return float(g) * (1.0 - GAIN_SLACK)


def rate_search_margin(A_H: np.ndarray, beta: float) -> float:
    """``delta = RATE_SEARCH_RTOL max(1, ||A_H||_1 + beta)``: the rate margin of the
    least-gain-bound search, relative to the scale of the rates A_H + beta I can have
    (its eigenvalues are bounded by ``||A_H||_1 + beta``), with a floor of 1 as in
    :func:`hurwitz_margin`."""
    return RATE_SEARCH_RTOL * max(1.0, float(np.linalg.norm(np.asarray(A_H), 1)) + float(beta))


def gain_norm(G: np.ndarray, g: float) -> Verdict:
    """``||G||_2 <= g`` beyond rounding: the computed 2-norm is at most ``g - singular_value_rounding(G)``.

    Judged from G itself (the deployed floating-point gain), not from the Q it came
    from: the true largest singular value of the stored G is at most the computed
    one plus the rounding bound, so the claim holds when that sum is at most g.
    ``value`` is the computed norm, ``bound`` the largest computed norm that proves it.
    """
    G = np.asarray(G, dtype=float)
    norm = float(np.linalg.norm(G, 2)) if G.size else 0.0
    bound = float(g) - singular_value_rounding(G)
    return Verdict(bool(norm <= bound), norm, bound, bound - norm)


#: Rounding bounds a design subtracts from the LMI rate it stores; the verifier subtracts one
#: (:func:`lmi_rate`).
STORED_ROUNDINGS = 2


def lmi_rate(Q: np.ndarray, M_beta: np.ndarray, beta: float, roundings: int = 1) -> Verdict:
    """The certified exponent of ``M_beta = Q (A_H + beta I) + (A_H + beta I)' Q - 2 H'H``:
    ``rate = beta - m / (2 q)`` with ``m = lambda_max(M_beta) + eig_rounding(M_beta)`` and
    ``q = lambda_max(Q) + eig_rounding(Q)``, rounded down; holds iff ``m < 0`` (rate > beta).

    Both are upper bounds on the exact eigenvalues (:func:`eig_rounding`).  When
    ``m < 0``, ``M_beta <= m I <= (m / q) Q`` (because ``Q <= q I`` and ``m < 0``), so
    ``Q (A_H + gamma I) + (A_H + gamma I)' Q - 2 H'H <= 0`` for ``gamma = rate``, and by
    the identity of ``docs/maths.md``, M4, every eigenvalue of ``A_H - c lambda G H``
    with ``c Re(lambda) >= 1`` has real part at most ``-rate`` (V = e'Qe decays at
    ``2 rate``).  The result is moved down by two ulps so that the floating-point
    division and sum cannot round it above the exact value.  ``value`` is the rate,
    ``bound`` beta, ``margin`` the rate beyond beta.

    ``roundings``: how many rounding bounds are added to each eigenvalue.  A design
    stores the rate with 2 (:data:`STORED_ROUNDINGS`) and the verifier proves it with 1,
    so that the verifier's own eigenvalues, computed by another LAPACK, cannot put the
    stored rate above what it proves (they differ by far less than one rounding bound).
    """
    _, q_hi = sym_eig_extremes(symmetrise(Q))
    _, m_hi = sym_eig_extremes(symmetrise(M_beta))
    m = m_hi + roundings * eig_rounding(M_beta)
    q = q_hi + roundings * eig_rounding(Q)
    if not (m < 0 and q > 0):
        return Verdict(False, -np.inf, float(beta), -np.inf)
    rate = float(beta) + (-m) / (2.0 * q)
    rate = math.nextafter(math.nextafter(rate, -math.inf), -math.inf)
    return Verdict(bool(rate > beta), rate, float(beta), rate - float(beta))

