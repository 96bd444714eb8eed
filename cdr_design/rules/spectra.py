"""Rules of the certified spectra of large strongly connected components (docs/maths.md, M20).

* :data:`CERTIFIED_LIMIT`, :data:`SYMMETRIC_LIMIT`: the largest component whose spectrum is
  certified from one dense factorisation (a directed one, an undirected one);
* :func:`cholesky_above`: ``lambda_min(A) > t`` proven by one floating-point Cholesky
  factorisation, the definiteness test of every large certificate.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg.lapack as lapack

from cdr_design.rules.core import EPS, Verdict

__all__ = ["CERTIFIED_LIMIT", "SYMMETRIC_LIMIT", "cholesky_above"]

#: Agents in the largest strongly connected component of a digraph whose spectrum is
#: certified (one dense real Schur form, O(m^3): about 35 s at 5,000 on two cores).  Above
#: it the design refuses with the alternatives.  Cost, not soundness.
CERTIFIED_LIMIT = 5000
#: The same for an undirected component (symmetric: one dense Cholesky factorisation per
#: bound, O(m^3 / 3), about 4 s and 0.8 GB at 10,000).
SYMMETRIC_LIMIT = 10_000

_TINY = 5e-324  # the least subnormal: the underflow term of the Cholesky bound


def cholesky_above(A: np.ndarray, t: float, perturbation: float = 0.0) -> Verdict:
    """``lambda_min(A + E) > t`` for every symmetric ``E`` with ``||E||_2 <= perturbation``,
    proven by one Cholesky factorisation of ``fl(A - s I)``, ``s = t + margin``.

    ``A`` (n x n) must be exactly symmetric; only its lower triangle is read.  The argument
    (Demmel; Higham, *Accuracy and Stability*, Thm 10.3; Rump, BIT 46 (2006), the same
    idea): if floating-point Cholesky of ``B = fl(A - s I)`` runs to completion, the
    computed ``R`` satisfies ``R^T R = B + D`` with ``|D| <= g |R^T| |R|``, ``g =
    gamma_{n+1} = (n+1) u / (1 - (n+1) u)``, for any order of the inner products (so for
    LAPACK's blocked factorisation too).  Then ``||D||_2 <= g ||R||_F^2`` and ``||R||_F^2 =
    tr(B + D) <= tr(B) / (1 - g)``, so ``||D||_2 <= g / (1 - g) tr(B)``; ``B`` differs from
    ``A - s I`` by the rounding of its diagonal, at most ``u (|a_ii| + |s|)``.  So ``A - s I
    >= -(g / (1 - g) tr(B) + u max(|a_ii| + |s|)) I``, and with ``margin`` above that plus
    ``perturbation``, an underflow term ``4 n (2 n + max |a_ii|) tiny`` and the rounding of
    ``s = t + margin`` itself (``2 eps |t|``), ``A + E - t I > 0``.  A matrix or factor with a
    NaN or an infinity proves nothing (LAPACK's pivot test ``<= 0`` lets a NaN through).  ``tr(B) <= sum |a_ii| + n |s|``.  Relative to the diagonal of ``A``: the trace of
    a matrix bounds its Cholesky factor's size.

    ``value`` is ``t``, ``bound`` the margin spent (``s - t``).
    """
    A = np.asarray(A, dtype=float)
    n = A.shape[0]
    if n == 0:
        return Verdict(True, float(t), 0.0, np.inf)
    if not (np.all(np.isfinite(A)) and np.isfinite(t) and np.isfinite(perturbation)):
        return Verdict(False, float(t), np.inf, -np.inf)
    u = EPS / 2.0
    g = (n + 1) * u / (1.0 - (n + 1) * u)
    d = np.abs(np.diagonal(A))
    dsum, dmax = float(d.sum()) * (1.0 + n * EPS), float(d.max())
    t = float(t)
    # margin >= k1 (dsum + n |t + margin|) + u (dmax + |t + margin|) + perturbation + underflow:
    # solve for margin with |t + margin| <= |t| + margin, then round up.
    k1 = g / (1.0 - g) * (1.0 + 4.0 * EPS)
    # the last term: s = fl(t + margin) may lose u |s| <= u (|t| + margin), paid for in advance
    fixed = (k1 * (dsum + n * abs(t)) + u * (dmax + abs(t)) + float(perturbation)
             + 4.0 * n * (2.0 * n + dmax) * _TINY + 2.0 * EPS * abs(t))
    slope = k1 * n + u
    if not (np.isfinite(fixed) and slope < 0.5):
        return Verdict(False, t, np.inf, -np.inf)
    margin = fixed / (1.0 - slope) * (1.0 + 8.0 * EPS)
    s = t + margin
    B = A - s * np.eye(n)
    R, info = lapack.dpotrf(B, lower=1, overwrite_a=1, clean=0)
    # LAPACK tests a pivot by "<= 0", which a NaN passes: an overflow (inf - inf) anywhere in a
    # row reaches its diagonal, so a finite diagonal is demanded as well
    ok = info == 0 and bool(np.isfinite(s)) and bool(np.all(np.isfinite(np.diagonal(R))))
    return Verdict(ok, t, margin, margin if ok else -np.inf)
