"""Rules of the coupling gain: c against c_min, the rates and bounds a document stores,
``c: fastest``, the error dynamics' abscissa, and the proof steps of the exact route
(docs/maths.md, M4, M6, M10, M12)."""

from __future__ import annotations

import math

import numpy as np

from cdr_design.rules.core import EPS, SQRT_EPS, Verdict, eig_rounding

__all__ = ["LEADERLESS_C_RTOL", "LEADER_FOLLOWER_C_RTOL", "coupling", "SPECTRAL_STORE_RTOL", "EXACT_STORE_RTOL", "exact_rate_stored", "spectral_lower_stored", "FASTEST_RTOL", "fastest_reached", "stored_rate", "suggest_c", "abscissa_rounding", "stored_abscissa", "dot_rounding", "rounded_up", "affine_rounding", "robust_lyapunov", "robust_lyapunov_many", "block_abscissa_rounding"]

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




def abscissa_rounding(A_H: np.ndarray, G: np.ndarray, H: np.ndarray, c: float,
                      eigenvalues) -> float:
    """Rounding bound for the eigenvalues of ``A_H - c lambda G H``: ``1e3 eps max(1, ||A_H||_1 + c max|lambda| ||G H||_1)``.

    The matrices judged have norm at most ``||A_H|| + c |lambda| ||G H||``; the bound
    is :func:`hurwitz_margin` on that scale.
    """
    lam_max = float(np.abs(np.asarray(eigenvalues)).max()) if np.size(eigenvalues) else 0.0
    scale = float(np.linalg.norm(A_H, 1)) + c * lam_max * float(np.linalg.norm(G @ H, 1))
    return 1e3 * EPS * max(1.0, scale)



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


# ---- exact route (enclosures, Lyapunov rate certificates)
# Rounding bounds and the one acceptance rule of the exact coupling route:
# cdr_design/synthesis/enclosure.py (certified eigenvalue discs of Lbar and L) and
# cdr_design/synthesis/exact.py (a certified decay rate of every block A_H - c mu G H,
# mu in a disc).  docs/maths.md, M6 and M4.  Every bound here is a proof step, not a
# noise margin: an inequality that these functions accept holds for the exact matrices.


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
    if np.ndim(w_abs) or np.ndim(beta):  # a stack of corners
        total = float(a_fro) + np.asarray(w_abs, dtype=float) * float(g_fro) + np.abs(np.asarray(beta, dtype=float)) * math.sqrt(int(k))
        return rounded_up(2.0 * EPS * np.asarray(total, dtype=float), 8)
    total = float(a_fro) + float(w_abs) * float(g_fro) + abs(float(beta)) * math.sqrt(int(k))
    return rounded_up(2.0 * EPS * total, 8)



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




def robust_lyapunov_many(X: np.ndarray, Ms: np.ndarray, perturbations: np.ndarray) -> np.ndarray:
    """:func:`robust_lyapunov` on stacks: ``X`` (b, k, k) exactly Hermitian, ``Ms`` (b, c, k, k) and
    ``perturbations`` (b, c); True where X_i proves every ``Ms[i, j]`` (with its perturbation) Hurwitz.

    The same rule, entry for entry: ``X > eig_rounding(X)`` (16 k eps ||X||_F), and for every
    M, ``lambda_min(S) > eig_rounding(S) + 2 dot_rounding(k) ||X||_F ||M||_F + 2 (lambda_max(X) +
    eig_rounding(X)) perturbation``, rounded up, with ``S = -(X M + (X M)^*)``; batched LAPACK
    calls instead of one Python-level call per matrix.
    """
    X = np.asarray(X)
    Ms = np.asarray(Ms)
    perts = np.asarray(perturbations, dtype=float)
    b, k = X.shape[0], X.shape[-1]
    finite = (np.all(np.isfinite(X), axis=(1, 2)) & np.all(np.isfinite(Ms), axis=(1, 2, 3))
              & np.all(np.isfinite(perts), axis=1))
    safe = np.where(finite[:, None, None], X, np.eye(k)[None])
    x_eig = np.linalg.eigvalsh(safe)
    x_fro = np.linalg.norm(safe, axis=(1, 2))
    x_round = 16.0 * k * EPS * x_fro
    ok = finite & (x_eig[:, 0] > x_round)
    x2 = x_eig[:, -1] + x_round
    Msafe = np.where(finite[:, None, None, None], Ms, 0.0)
    P = safe[:, None] @ Msafe
    S = -(P + np.conj(np.swapaxes(P, -1, -2)))
    lo = np.linalg.eigvalsh(S)[..., 0]
    need = rounded_up(16.0 * k * EPS * np.linalg.norm(S, axis=(2, 3))
                      + 2.0 * dot_rounding(k) * x_fro[:, None] * np.linalg.norm(Msafe, axis=(2, 3))
                      + 2.0 * x2[:, None] * np.where(finite[:, None], perts, 0.0), 6)
    return ok & np.all(lo > need, axis=1)


def block_abscissa_rounding(A_H: np.ndarray, G: np.ndarray, H: np.ndarray, c: float, eigenvalues) -> np.ndarray:
    """Rounding bound of each block's computed abscissa: ``1e3 eps max(1, ||A_H||_1 + c |lambda| ||G H||_1)``, one per lambda.

    :func:`cdr_design.rules.core.hurwitz_margin` on the scale of the block
    ``A_H - c lambda G H`` alone, whose 1-norm is at most ``||A_H||_1 + c |lambda| ||G H||_1``.
    Each block's eigenvalues are computed by a QR iteration of its own (a batched LAPACK
    call treats every matrix of the stack separately), so their backward error is relative
    to that block, not to the largest block of the network: :func:`abscissa_rounding`,
    which bounds the whole network matrix, would judge a block with ``|lambda| = 1e-5`` by
    the rounding of one with ``|lambda| = 1e5``.  A computed abscissa inside ``[-bound,
    bound]`` is not a verdict either way: rounding cannot decide it (``docs/maths.md``, M10, M12).
    """
    lam = np.abs(np.asarray(eigenvalues, dtype=complex)).ravel()
    scale = float(np.linalg.norm(A_H, 1)) + float(c) * lam * float(np.linalg.norm(np.asarray(G) @ np.asarray(H), 1))
    return 1e3 * EPS * np.maximum(1.0, scale)
