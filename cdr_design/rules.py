"""Every tolerance and acceptance rule that the design, the certificate check and the
simulation share: one home, so that they cannot disagree.

Each rule is a small function whose docstring states the bound, what it is relative
to and why that is sound; ``docs/maths.md`` (M10) gives the longer argument.  A rule
returns the number it judged and the bound it applied, so that callers can print the
digits that decide.  The README's "What the checks demand" lists these rules one to one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

__all__ = [
    "EPS", "SQRT_EPS", "DENSE_LIMIT", "Verdict",
    "symmetrise", "sym_eig_extremes", "spectral_abscissa",
    "eig_rounding", "positive_definite", "negative_definite",
    "hurwitz_margin", "hurwitz",
    "EDGE_SYMMETRY_ULPS", "edge_asymmetry", "Asymmetry",
    "MATCHED_RTOL", "matched_residual",
    "STRUCTURE_RTOL", "pbh_margin", "imaginary_axis_bound",
    "LEADERLESS_C_RTOL", "LEADER_FOLLOWER_C_RTOL", "coupling", "suggest_c",
    "eigenvalue_rtol", "abscissa_rounding", "gershgorin_slack",
    "Q_SYMMETRY_SPACINGS", "q_symmetry", "observer_gain_residual",
    "STORED_RTOL", "stored_eigenvalue", "LQR_RTOL", "RECIPE_RTOL",
    "digits",
    "REPRODUCED_RTOL", "reproduced", "OPTIMAL_RECIPE_RTOL", "no_worse_than", "stored_abscissa",
]

EPS = float(np.finfo(float).eps)

#: Largest matrix order (agents, or followers) for which spectra are computed densely
#: (all eigenvalues, O(N^3)); above it sparse methods with containment arguments are
#: used.  One home, because the design, the verifier and the memory estimate must agree.
DENSE_LIMIT = 1500
SQRT_EPS = math.sqrt(EPS)


@dataclass(frozen=True)
class Verdict:
    """A rule applied: ``holds`` iff ``value`` is on the right side of ``bound``.

    ``margin`` is the signed distance to the bound in the units of ``value``
    (positive when the rule holds with room to spare).
    """

    holds: bool
    value: float
    bound: float
    margin: float


def digits(x: float) -> str:
    """``x`` with the shortest repr that round-trips (the digits that decide); ``1``, not ``1.0``."""
    text = repr(float(x))
    return text[:-2] if text.endswith(".0") else text


# --------------------------------------------------------------- linear algebra


def symmetrise(mat: np.ndarray) -> np.ndarray:
    """``(M + M') / 2``: the symmetric part, as stored in certificates."""
    mat = np.asarray(mat, dtype=float)
    return (mat + mat.T) / 2.0


def sym_eig_extremes(mat: np.ndarray) -> tuple[float, float]:
    """``(lambda_min, lambda_max)`` of a symmetric matrix."""
    vals = sla.eigvalsh(np.asarray(mat, dtype=float))
    return float(vals[0]), float(vals[-1])


def spectral_abscissa(mat: np.ndarray) -> float:
    """Largest real part of the eigenvalues of a square matrix (-inf when empty)."""
    mat = np.asarray(mat)
    if mat.size == 0:
        return -np.inf
    return float(np.linalg.eigvals(mat).real.max())


# ------------------------------------------------------- symmetric definiteness


def eig_rounding(mat: np.ndarray) -> float:
    """Rounding bound on the computed eigenvalues of the symmetric ``mat``: ``16 n eps ||M||_F``.

    LAPACK's symmetric eigensolvers are backward stable: the computed eigenvalues
    are exact for ``M + E`` with ``||E||_2 <= p(n) eps ||M||_2``, and by Weyl's
    inequality each eigenvalue moves by at most ``||E||_2``.  ``16 n`` is a generous
    ``p(n)`` and ``||M||_2 <= ||M||_F``.  Relative to the whole matrix, which is what
    a backward error is relative to.
    """
    mat = np.asarray(mat)
    return 16.0 * max(mat.shape[0], 1) * EPS * float(np.linalg.norm(mat, "fro"))


def positive_definite(mat: np.ndarray) -> Verdict:
    """``lambda_min(M) > eig_rounding(M)``: positive definite beyond rounding."""
    lo, _ = sym_eig_extremes(symmetrise(mat))
    bound = eig_rounding(mat)
    return Verdict(bool(lo > bound), lo, bound, lo - bound)


def negative_definite(mat: np.ndarray) -> Verdict:
    """``lambda_max(M) < -eig_rounding(M)``: negative definite beyond rounding."""
    _, hi = sym_eig_extremes(symmetrise(mat))
    bound = -eig_rounding(mat)
    return Verdict(bool(hi < bound), hi, bound, bound - hi)


# -------------------------------------------------------------------- Hurwitz


def hurwitz_margin(mat: np.ndarray) -> float:
    """Rounding bound below which a computed spectral abscissa is not trusted to be negative.

    ``1e3 eps max(1, ||M||_1)``: the nonsymmetric QR algorithm is backward stable
    with a backward error of a modest multiple of ``eps ||M||``; a nonnormal matrix
    can move its eigenvalues further, so this is a margin against rounding noise,
    not an enclosure (``docs/maths.md``, M10).
    """
    return 1e3 * EPS * max(1.0, float(np.linalg.norm(np.asarray(mat), 1)))


def hurwitz(mat: np.ndarray) -> Verdict:
    """Spectral abscissa of ``mat`` below ``-hurwitz_margin(mat)``."""
    absc = spectral_abscissa(mat)
    bound = -hurwitz_margin(mat)
    return Verdict(bool(absc < bound), absc, bound, bound - absc)


# ---------------------------------------------------------------------- graph

#: Two weights of one undirected edge may differ by this many units in the last place
#: of the larger one: the same decimal read twice, or summed in another order.
EDGE_SYMMETRY_ULPS = 4


@dataclass(frozen=True)
class Asymmetry:
    """The worst edge whose two directions disagree: agent ``i`` receives ``a_ij`` from
    ``j`` and ``j`` receives ``a_ji`` from ``i`` (0 when the edge is one-way)."""

    i: int
    j: int
    a_ij: float
    a_ji: float
    relative_gap: float
    bound: float


def edge_asymmetry(adjacency) -> Asymmetry | None:
    """The edge that most violates ``a_ij = a_ji``, judged per edge, or None.

    Per edge, ``|a_ij - a_ji| <= EDGE_SYMMETRY_ULPS eps max(a_ij, a_ji)``: each edge
    against its own weights, never against the largest weight of the graph (a
    one-way edge of weight 1e-4 beside a 1e9 chord is a directed graph).  A one-way
    edge has relative gap 1.
    """
    adj = sp.csr_array(adjacency, dtype=float)
    if adj.nnz == 0:
        return None
    coo = sp.coo_array(adj)
    rows, cols, a = coo.row, coo.col, coo.data
    back = np.asarray(adj[cols, rows]).ravel()  # a_ji for each stored a_ij
    gap = np.abs(a - back)
    scale = np.maximum(np.abs(a), np.abs(back))
    rel = np.where(scale > 0, gap / np.where(scale > 0, scale, 1.0), 0.0)
    bound = EDGE_SYMMETRY_ULPS * EPS
    k = int(np.argmax(rel))
    if not rel[k] > bound:
        return None
    i, j = int(rows[k]), int(cols[k])
    return Asymmetry(i, j, float(a[k]), float(back[k]), float(rel[k]), bound)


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


# ------------------------------------------------------------ c against c_min

#: Leaderless: ``c alpha - 1`` must exceed sqrt(eps); alpha is an eigenvalue of L, and
#: a double (defective) eigenvalue is only accurate to about sqrt(eps).
LEADERLESS_C_RTOL = SQRT_EPS
#: Leader-follower: ``c / c_min - 1`` must exceed 16 eps; c_min = 2 p_max / r0 is a
#: division and a max of stored numbers, a few roundings.
LEADER_FOLLOWER_C_RTOL = 16.0 * EPS


def coupling(c: float, c_min: float, required: float) -> Verdict:
    """``c / c_min - 1 > required``: c beats c_min beyond the rounding of c_min.

    A zero margin always fails, and a margin inside ``[-required, required]`` is
    "within rounding" whichever side of c_min the computed value falls.
    """
    margin = c / c_min - 1.0
    return Verdict(bool(margin > required), margin, required, margin - required)


#: A stored spectral lower bound on min Re(lambda) is the certified one times
#: ``1 - SPECTRAL_STORE_RTOL``.  The verifier re-derives the certified bound on its own
#: machine (another LU, another BLAS kernel: the Collatz-Wielandt vector and the
#: Lyapunov matrix differ in their last bits, which moves the bound by far less than
#: 1e-9 relatively, spectrum.BACKOFF_START) and demands that it is at least the stored
#: one.  Storing a bound lower than proven is always sound; 1e-6 costs a c_min one
#: millionth larger and leaves a thousand times the cross-machine difference.
SPECTRAL_STORE_RTOL = 1e-6


#: A stored exact-route rate is the certified one less ``EXACT_STORE_RTOL`` (relative).
#: The search ends where the Lyapunov test only just passes (a bisection in the rate),
#: and a test at that very rate on another machine, with a Lyapunov matrix that
#: differs in its last bits, could fail.  The test's margin grows like the distance
#: of the rate from the spectral abscissa, which the search leaves at 1e-9 to 1e-4 of
#: the rate (synthesis/exact.py), so 1e-5 more leaves at least a tenth of it as room; a
#: rate one part in 10^5 lower is not a loss anyone can measure.
EXACT_STORE_RTOL = 1e-5


def exact_rate_stored(rate: float) -> float:
    """The rate a document stores for a certified exact-route ``rate > 0``."""
    return float(rate) * (1.0 - EXACT_STORE_RTOL)


def spectral_lower_stored(lower: float) -> float:
    """The lower bound a document stores for a certified ``lower > 0`` (``SPECTRAL_STORE_RTOL``)."""
    return float(lower) * (1.0 - SPECTRAL_STORE_RTOL)


#: ``design.c: fastest``: the NUMERIC rate at the stored c must reach a fresh search's best
#: NUMERIC rate to this relative accuracy (:func:`fastest_reached`).  Both numbers are the
#: same function, ``min_z -abscissa(A_H - c z G H)`` over the enclosure's centres
#: (``exact.rate_estimate``), so they differ only by another machine's rounding of those
#: eigenvalues (a few ulps times their condition numbers; about sqrt(eps) at a double
#: eigenvalue) and by where the golden-section search stops (a bracket of about 4e-9
#: in log c).  The rate can peak at a cusp (an exceptional point, a double eigenvalue
#: of one block, where it falls like the square root of the distance in c: on the paper's
#: plant a c moved by 1e-8 of itself past the cusp loses 1.2e-4 of the rate, by 1e-6
#: 1.2e-3), so 1e-3 accepts where another machine's search stops and still exposes a c
#: moved by 1e-6 past a cusp or a few percent off a smooth peak.  The certified rate is
#: NOT compared with it: it sits below the numeric one by what the enclosure's discs and
#: the Lyapunov test's rounding allowance cost, which is a property of the graph (2e-3 on
#: weights spanning 1e10), not of the search; it is proven on its own by the exact claim.
FASTEST_RTOL = 1e-3


def fastest_reached(rate_at_c: float, best: float) -> Verdict:
    """``rate_at_c >= best - FASTEST_RTOL |best|``: the numeric rate at the stored c reaches a fresh
    search's best numeric rate (like with like; :data:`FASTEST_RTOL` says why the tolerance is
    relative to ``|best|``).  ``value`` is the rate at c, ``bound`` the least rate accepted."""
    bound = float(best) - FASTEST_RTOL * abs(float(best)) if np.isfinite(best) else float(best)
    return Verdict(bool(rate_at_c >= bound), float(rate_at_c), bound, float(rate_at_c) - bound)


def stored_rate(stored: float, proven: Verdict) -> Verdict:
    """A stored decay rate against the rate the verifier proves from the stored numbers
    (``proven``, from :func:`lmi_rate` with one rounding): ``stored <= proven.value``.
    The design stored it with :data:`STORED_ROUNDINGS` roundings, so it sits below."""
    return Verdict(bool(stored <= proven.value), stored, proven.value, proven.value - stored)


def suggest_c(c_min: float, required: float) -> float:
    """A round number (6 significant digits) that passes :func:`coupling` with room."""
    target = c_min * (1.0 + 4.0 * required) * (1.0 + 1e-6)
    exponent = math.floor(math.log10(target)) - 5
    step = 10.0 ** exponent
    out = math.ceil(target / step) * step
    out = float(f"{out:.6g}")
    while not coupling(out, c_min, required).holds:  # float formatting may round down
        out = float(f"{out + step:.6g}")
    return out


# ------------------------------------------------------------ eigenvalue accuracy


def eigenvalue_rtol(scale: float) -> float:
    """How far a recomputed eigenvalue of L may be from a stored one: ``sqrt(eps) max(1, |scale|)``.

    Eigenvalues are reproduced by another LAPACK call (another machine, another
    kernel); a simple eigenvalue agrees to a few ulps times its condition number, a
    double defective one to about sqrt(eps).
    """
    return SQRT_EPS * max(1.0, abs(scale))


def abscissa_rounding(A_H: np.ndarray, G: np.ndarray, H: np.ndarray, c: float,
                      eigenvalues) -> float:
    """Rounding bound for the eigenvalues of ``A_H - c lambda G H``: ``1e3 eps max(1, ||A_H||_1 + c max|lambda| ||G H||_1)``.

    The matrices judged have norm at most ``||A_H|| + c |lambda| ||G H||``; the bound
    is :func:`hurwitz_margin` on that scale.
    """
    lam_max = float(np.abs(np.asarray(eigenvalues)).max()) if np.size(eigenvalues) else 0.0
    scale = float(np.linalg.norm(A_H, 1)) + c * lam_max * float(np.linalg.norm(G @ H, 1))
    return 1e3 * EPS * max(1.0, scale)


def gershgorin_slack(abs_row_sums: np.ndarray, terms_per_row: np.ndarray) -> np.ndarray:
    """Rounding of Gershgorin's row bound ``2 m_ii - sum_j |m_ij|``: ``4 k eps sum_j |m_ij|`` per row.

    ``k`` is the number of stored entries in the row.  Each entry
    ``m_ij = p_i l_ij + l_ji p_j`` carries two roundings, and a sum of ``k`` terms
    errs by at most ``(k - 1) eps`` times the sum of their magnitudes (Higham's
    gamma_{k-1}), so the computed bound errs by at most ``(k + 3) eps sum_j |m_ij|``;
    ``4 k`` covers that for every ``k >= 1``.  Relative to the row's own magnitudes,
    not the matrix's largest, so that a light row is judged on its own scale
    (Lemma 3's sparse certificate, ``docs/maths.md``, M5).
    """
    return 4.0 * EPS * np.asarray(abs_row_sums, dtype=float) * np.asarray(terms_per_row, dtype=float)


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
#: A Lemma 3 P re-derived from its recipe by a direct or iterative solve agrees to
#: this relative accuracy (the iterative solves stop at 1e-12).
RECIPE_RTOL = 1e-9


# ------------------------------------------ re-derived claims (gains.json re-check)
# Added for the strict gains reader: the rules that judge a stored number against the
# verifier's own recomputation of it, where no acceptance decision rests on the number.

#: Relative agreement demanded of a stored number that the verifier re-derives.
REPRODUCED_RTOL = SQRT_EPS


def reproduced(stored: float, recomputed: float, scale: float = 1.0) -> Verdict:
    """``|stored - recomputed| <= sqrt(eps) max(|recomputed|, scale)``.

    For numbers that a document reports and the verifier re-derives from the spec
    (an assumption's margin, a rejected Lemma 3 recipe's r0 and c_min): relative to
    the larger of the number and ``scale``, the magnitude of what it was computed
    from (1 for the scale-free margins; ``max(1, ||S||)`` for eigenvalues of S).
    sqrt(eps) because such numbers may come from an eigenvalue that is only
    accurate to about sqrt(eps) (a double eigenvalue) or from an iterative solve
    stopped at 1e-12; the verdicts themselves are re-decided from the recomputed
    numbers by the rules above, so this tolerance only has to expose an edited
    number, never to decide whether a certificate holds.
    """
    gap = abs(float(stored) - float(recomputed))
    tol = REPRODUCED_RTOL * max(abs(float(recomputed)), float(scale))
    return Verdict(bool(gap <= tol), gap, tol, tol - gap)


#: How far (relative) the 'optimal' Lemma 3 recipe's c_min may exceed a closed-form
#: recipe's: the SDP is solved to an interior-point tolerance of about 1e-8 and its P is
#: then certified with one more rounding of slack, which costs well under 1e-6.
OPTIMAL_RECIPE_RTOL = 1e-6


def no_worse_than(c_min: float, closed_form_c_min: float) -> Verdict:
    """``c_min <= closed_form_c_min (1 + OPTIMAL_RECIPE_RTOL)``: a P labelled 'optimal'
    is at least as good as every valid closed-form recipe (a necessary condition of
    optimality that needs no solver)."""
    bound = closed_form_c_min * (1.0 + OPTIMAL_RECIPE_RTOL)
    return Verdict(bool(c_min <= bound), c_min, bound, bound - c_min)


def stored_abscissa(stored: float, recomputed: float, A_H: np.ndarray, G: np.ndarray, H: np.ndarray,
                    c: float, eigenvalues) -> Verdict:
    """A stored error-dynamics spectral abscissa against the recomputed one:
    ``|stored - recomputed| <= sqrt(eps) max(1, ||A_H||_1 + c max|lambda| ||G H||_1)``.

    The scale is that of :func:`abscissa_rounding`, at sqrt(eps) instead of 1e3 eps:
    the eigenvalues lambda of L are recomputed on the verifier's machine, and a
    defective one (yf22_leaderless has a double eigenvalue 2) is only accurate to
    about sqrt(eps), which moves the abscissa by up to c ||G H|| times that.  Whether
    the error dynamics are Hurwitz is decided from the recomputed abscissa by
    :func:`abscissa_rounding`; this only exposes an edited stored number.
    """
    scale = abscissa_rounding(A_H, G, H, c, eigenvalues) / (1e3 * EPS)  # max(1, the norm sum)
    gap = abs(float(stored) - float(recomputed))
    tol = SQRT_EPS * scale
    return Verdict(bool(gap <= tol), gap, tol, tol - gap)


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



# ---- decay-rate and gain-bound objectives
# Added for design.decay_rate (beta) and design.gain_bound (g): the rules that certify a
# decay-rate LMI's exponent and an observer gain's norm from the returned numbers
# (``docs/maths.md``, M2, M4).

__all__ += ["STORED_ROUNDINGS", "GAIN_SLACK", "RATE_SEARCH_RTOL", "gain_target", "rate_search_margin",
            "singular_value_rounding", "gain_norm", "lmi_rate"]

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


def singular_value_rounding(mat: np.ndarray) -> float:
    """Rounding bound on the computed singular values of ``mat``: ``16 k eps ||M||_F``, k the larger side.

    LAPACK's SVD is backward stable: the computed singular values are exact for
    ``M + E`` with ``||E||_2 <= p(k) eps ||M||_2``, and by Weyl's inequality for
    singular values each moves by at most ``||E||_2``; ``16 k`` is a generous
    ``p(k)`` and ``||M||_2 <= ||M||_F`` (the argument of :func:`eig_rounding`).
    """
    mat = np.asarray(mat)
    return 16.0 * max(max(mat.shape, default=1), 1) * EPS * float(np.linalg.norm(mat, "fro"))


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


# ---- exact route (enclosures, Lyapunov rate certificates)
# Rounding bounds and the one acceptance rule of the exact coupling route:
# cdr_design/synthesis/enclosure.py (certified eigenvalue discs of Lbar and L) and
# cdr_design/synthesis/exact.py (a certified decay rate of every block A_H - c mu G H,
# mu in a disc).  docs/maths.md, M6 and M4.  Every bound here is a proof step, not a
# noise margin: an inequality that these functions accept holds for the exact matrices.

__all__ += ["dot_rounding", "rounded_up", "affine_rounding",
            "hermitian_positive_definite", "robust_lyapunov"]


def dot_rounding(k: int) -> float:
    """Relative rounding of a computed sum of ``k`` products, real or complex: ``(k + 2) eps``.

    Higham (2002), Sec. 3.1 and 3.6: a computed inner product of length ``k`` errs by
    at most ``gamma_k sum_i |x_i| |y_i|`` in real arithmetic, and complex
    multiplication adds ``sqrt(2) gamma_2``, so the error is below ``(k + 2) u (1 +
    O(k u)) sum_i |x_i||y_i|`` with ``u = eps / 2``.  ``(k + 2) eps`` is twice that
    first-order constant; the factor two also absorbs the rounding of forming the
    bound itself (``|X| |Y|`` in floating point, relative ``(k + 1) u``) while ``k eps
    << 1``.  Relative to ``|X| |Y|`` entry by entry, the magnitudes actually
    multiplied, never the largest entry of the whole matrix.  One more term (``k + 1``)
    covers a subtraction after the product (``B V - V Lambda``, ``I - Y V``).
    """
    return (int(k) + 2) * EPS


def rounded_up(x, ops: int):
    """An upper bound on the exact value of a nonnegative quantity computed with ``ops``
    roundings: ``x (1 + (ops + 1) eps)`` (elementwise for arrays).

    Each correctly rounded operation on nonnegative numbers errs by at most ``u =
    eps / 2`` relatively, so the exact value is at most ``x (1 + u)^ops <= x (1 +
    ops eps)`` for ``ops eps << 1``; the extra ``eps`` covers the rounding of this
    multiplication itself.  Relative to the quantity itself.
    """
    factor = 1.0 + (int(ops) + 1) * EPS
    return np.asarray(x, dtype=float) * factor if isinstance(x, np.ndarray) else float(x) * factor


def affine_rounding(a_fro: float, w_abs: float, g_fro: float, beta: float, k: int) -> float:
    """Rounding of forming ``M = A - w G + beta I`` (k x k, w complex): ``||fl(M) - M||_F`` is at most
    ``2 eps (||A||_F + |w| ||G||_F + |beta| sqrt(k))``, rounded up.

    Entry by entry: ``w g_ij`` rounds once (complex times real: each component
    correctly rounded, ``u |w g_ij|``), the subtraction from ``a_ij`` once, the shift
    of the diagonal once, each relative ``u = eps / 2`` to magnitudes at most
    ``|a_ij| + |w||g_ij| + |beta|``: under ``4 u = 2 eps`` of those in all (with the
    product of ``w = c z`` itself, one more ``u |w||g_ij|``).  Relative to the
    magnitudes of the terms, not of the result (which may cancel).
    """
    total = float(a_fro) + float(w_abs) * float(g_fro) + abs(float(beta)) * math.sqrt(int(k))
    return rounded_up(2.0 * EPS * total, 8)


def hermitian_positive_definite(mat: np.ndarray) -> Verdict:
    """``lambda_min(X) > eig_rounding(X)`` for a Hermitian, possibly complex, ``X``.

    :func:`positive_definite` symmetrises in real arithmetic and would drop an
    imaginary part; this one reads the matrix as given (it must be exactly
    Hermitian, as ``(X + X^*) / 2`` is in floating point).  The bound is
    :func:`eig_rounding`'s: LAPACK's Hermitian eigensolver is backward stable, and
    Weyl's inequality holds for Hermitian perturbations.
    """
    mat = np.asarray(mat)
    lo = float(np.linalg.eigvalsh(mat)[0]) if mat.size else np.inf
    bound = eig_rounding(mat)
    return Verdict(bool(lo > bound), lo, bound, lo - bound)


def robust_lyapunov(X: np.ndarray, Ms, perturbations) -> Verdict:
    """One Lyapunov matrix proves every ``M + P``, ``||P||_2 <= perturbation``, Hurwitz, for each given M.

    ``X`` must be exactly Hermitian (any Hermitian matrix: it need not solve
    anything); ``Ms`` is one square matrix or a sequence of them, ``perturbations``
    one bound or one per matrix.  With ``S = -(X M + (X M)^*)`` computed in floating
    point, the rule holds iff ``X > 0`` beyond rounding
    (:func:`hermitian_positive_definite`) and, for every M::

        lambda_min(S) > eig_rounding(S) + 2 dot_rounding(k) ||X||_F ||M||_F
                        + 2 (lambda_max(X) + eig_rounding(X)) perturbation

    Why it is sound: the first term bounds the eigensolver's error on S; the
    second, the rounding of the product ``X M`` (``dot_rounding(k) |X||M|`` entry by
    entry, ``|| |X||M| ||_F <= ||X||_F ||M||_F``, twice for ``S = -(P + P^*)`` with
    its addition); so ``S_exact = -(X M + M^* X) > 2 ||X||_2 perturbation I``.  Then
    ``-(X (M + P) + (M + P)^* X) >= S_exact - 2 ||X||_2 ||P||_2 I > 0`` (Weyl), and for
    an eigenpair ``(lambda, v)`` of ``M + P``, ``2 Re(lambda) v^* X v < 0`` with ``v^* X v
    > 0``: ``Re(lambda) < 0``.  Relative to ``||X||`` and ``||M||``, the matrices whose
    product is rounded.  ``value`` is ``lambda_min(S)`` and ``bound`` the right side,
    for the M with the least margin (``bound = inf`` when ``X`` is not positive
    definite or anything is not finite).
    """
    X = np.asarray(X)
    Ms = [np.asarray(Ms)] if np.ndim(Ms) == 2 else [np.asarray(M) for M in Ms]
    perts = np.broadcast_to(np.asarray(perturbations, dtype=float), (len(Ms),))
    if not (np.all(np.isfinite(X)) and all(np.all(np.isfinite(M)) for M in Ms) and np.all(np.isfinite(perts))):
        return Verdict(False, -np.inf, np.inf, -np.inf)
    x_eig = np.linalg.eigvalsh(X)
    x_round = eig_rounding(X)
    if not x_eig[0] > x_round:
        return Verdict(False, -np.inf, np.inf, -np.inf)
    x2 = float(x_eig[-1]) + x_round
    x_fro = float(np.linalg.norm(X, "fro"))
    k = X.shape[0]
    worst = None
    for M, pert in zip(Ms, perts):
        P = X @ M
        S = -(P + P.conj().T)
        lo = float(np.linalg.eigvalsh(S)[0])
        need = rounded_up(eig_rounding(S) + 2.0 * dot_rounding(k) * x_fro * float(np.linalg.norm(M, "fro"))
                          + 2.0 * x2 * float(pert), 6)
        verdict = Verdict(bool(lo > need), lo, need, lo - need)
        if worst is None or verdict.margin < worst.margin:
            worst = verdict
        if not verdict.holds:
            break
    return worst


# ---- the stiff LTI propagator (cdr_design.simulation.stiff)
# Added for the constant-step rational propagator: when a time grid counts as uniform,
# and when its a-posteriori error estimate lets it claim a relative accuracy.

__all__ += ["GRID_STEP_ULPS", "uniform_grid", "STIFF_TARGET", "STIFF_SAFETY", "STIFF_RTOL_FLOOR",
            "stiff_accepted", "stiff_rtol"]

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

__all__ += ["STIFF_PHASE_LIMIT", "STIFF_NEGLIGIBLE_DECAY", "stiff_resolvable"]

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


# ---- per-block verdicts of the error dynamics (the exact grid threshold, design.c: fastest)
# Added for graphs whose weights span many decades: each block A_H - c lambda G H is judged
# on its own scale, and a verdict that rounding cannot give is not read as "not Hurwitz".

__all__ += ["block_abscissa_rounding"]


def block_abscissa_rounding(A_H: np.ndarray, G: np.ndarray, H: np.ndarray, c: float, eigenvalues) -> np.ndarray:
    """Rounding bound of each block's computed abscissa: ``1e3 eps max(1, ||A_H||_1 + c |lambda| ||G H||_1)``, one per lambda.

    :func:`hurwitz_margin` on the scale of the block ``A_H - c lambda G H`` alone, whose
    1-norm is at most ``||A_H||_1 + c |lambda| ||G H||_1``.  Each block's eigenvalues are
    computed by a QR iteration of its own (a batched LAPACK call treats every matrix of
    the stack separately), so their backward error is relative to that block, not to the
    largest block of the network: :func:`abscissa_rounding`, which bounds the whole
    network matrix, would judge a block with ``|lambda| = 1e-5`` by the rounding of one
    with ``|lambda| = 1e5``.  A computed abscissa inside ``[-bound, bound]`` is not a
    verdict either way: rounding cannot decide it (``docs/maths.md``, M10, M12).
    """
    lam = np.abs(np.asarray(eigenvalues, dtype=complex)).ravel()
    scale = float(np.linalg.norm(A_H, 1)) + float(c) * lam * float(np.linalg.norm(np.asarray(G) @ np.asarray(H), 1))
    return 1e3 * EPS * np.maximum(1.0, scale)
