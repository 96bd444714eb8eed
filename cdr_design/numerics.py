"""Small numerical helpers shared by the design and the certificate checker.

Tolerances scale with the data, in the manner of scipy.linalg: a computed
symmetric eigenvalue is trusted to ``eig_rounding(M)``, a bound on the rounding
error of LAPACK's symmetric eigensolvers (backward stable: the computed
eigenvalues are exact for ``M + E`` with ``||E||_2 <= p(n) eps ||M||_2``).  A margin
that is not larger than that bound is treated as zero.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

__all__ = ["EPS", "eig_rounding", "symmetrise", "sym_eig_extremes", "spectral_abscissa"]

EPS = float(np.finfo(float).eps)


def eig_rounding(mat: np.ndarray) -> float:
    """Rounding bound for the eigenvalues of the symmetric ``mat``: 16 n eps ||mat||_F."""
    mat = np.asarray(mat)
    return 16.0 * max(mat.shape[0], 1) * EPS * float(np.linalg.norm(mat, "fro"))


def symmetrise(mat: np.ndarray) -> np.ndarray:
    """``(M + M') / 2``: the symmetric part, as stored in certificates."""
    mat = np.asarray(mat, dtype=float)
    return (mat + mat.T) / 2.0


def sym_eig_extremes(mat: np.ndarray) -> tuple[float, float]:
    """``(lambda_min, lambda_max)`` of a symmetric matrix."""
    vals = sla.eigvalsh(np.asarray(mat, dtype=float))
    return float(vals[0]), float(vals[-1])


def spectral_abscissa(mat: np.ndarray) -> float:
    """Largest real part of the eigenvalues of a square matrix."""
    mat = np.asarray(mat)
    if mat.size == 0:
        return -np.inf
    return float(np.linalg.eigvals(mat).real.max())
