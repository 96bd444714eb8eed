"""Rules every step shares: machine precision, the Verdict a rule returns, and the rounding
bounds of symmetric and nonsymmetric eigenvalues and of singular values (backward
stability and Weyl's inequality), with the tests built on them."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

__all__ = ["EPS", "DENSE_LIMIT", "SQRT_EPS", "Verdict", "digits", "symmetrise", "sym_eig_extremes", "spectral_abscissa", "eig_rounding", "positive_definite", "negative_definite", "hurwitz_margin", "hurwitz", "REPRODUCED_RTOL", "reproduced", "singular_value_rounding", "hermitian_positive_definite"]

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

def singular_value_rounding(mat: np.ndarray) -> float:
    """Rounding bound on the computed singular values of ``mat``: ``16 k eps ||M||_F``, k the larger side.

    LAPACK's SVD is backward stable: the computed singular values are exact for
    ``M + E`` with ``||E||_2 <= p(k) eps ||M||_2``, and by Weyl's inequality for
    singular values each moves by at most ``||E||_2``; ``16 k`` is a generous
    ``p(k)`` and ``||M||_2 <= ||M||_F`` (the argument of :func:`eig_rounding`).
    """
    mat = np.asarray(mat)
    return 16.0 * max(max(mat.shape, default=1), 1) * EPS * float(np.linalg.norm(mat, "fro"))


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

