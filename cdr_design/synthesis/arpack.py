"""Shift-invert ARPACK near zero: the estimates (never certificates) of the eigenvalues of a
Laplacian-like matrix nearest 0 (docs/maths.md, M6 (b))."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

__all__ = ["ARPACK_MAXITER", "shift", "nearest_zero"]


#: Most implicit restarts ARPACK may take per call: it converges in tens on the graphs
#: it can resolve at all; beyond this the call gives up (ArpackNoConvergence) rather
#: than spin for minutes, and the caller refuses to certify.
ARPACK_MAXITER = 1000


def shift(mat: sp.sparray) -> float:
    """The shift sigma of shift-invert: ``-1e-3 x`` the median nonzero diagonal entry of L.

    ``L - sigma I`` is then a strictly diagonally dominant (nonsingular) M-matrix for
    any ``sigma < 0``, so it factorises.  The eigenvalues nearest 0 are resolved when
    sigma is on their scale: the median degree, not the largest, so that one heavy
    edge (a weight of 1e6 in a ring of unit weights) does not push sigma a thousand
    times further from them than they are from each other.
    """
    diag = np.abs(np.asarray(mat.diagonal(), dtype=float))
    diag = diag[diag > 0]
    return -1e-3 * (float(np.median(diag)) if diag.size else 1.0)


def nearest_zero(mat: sp.sparray, k: int, symmetric: bool) -> np.ndarray:
    """The k eigenvalues of a Laplacian-like matrix nearest zero (shift-invert)."""
    sigma = shift(mat)
    if symmetric:
        vals = spla.eigsh(mat, k=k, sigma=sigma, which="LM", return_eigenvectors=False,
                          maxiter=ARPACK_MAXITER)
        return np.asarray(vals, dtype=complex)
    return spla.eigs(mat, k=k, sigma=sigma, which="LM", return_eigenvectors=False, maxiter=ARPACK_MAXITER)


