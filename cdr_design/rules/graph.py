"""Rules of the graph: undirected edges (Assumption 5), the accuracy of recomputed
eigenvalues of L, Lemma 3's Gershgorin certificate and its recipes (docs/maths.md, M5, M10)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from cdr_design.rules.core import EPS, SQRT_EPS, Verdict

__all__ = ["exactly_symmetric", "EDGE_SYMMETRY_ULPS", "Asymmetry", "edge_asymmetry", "eigenvalue_rtol", "gershgorin_slack", "RECIPE_RTOL", "OPTIMAL_RECIPE_RTOL", "no_worse_than"]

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

# ------------------------------------------------------------ eigenvalue accuracy


def eigenvalue_rtol(scale: float) -> float:
    """How far a recomputed eigenvalue of L may be from a stored one: ``sqrt(eps) max(1, |scale|)``.

    Eigenvalues are reproduced by another LAPACK call (another machine, another
    kernel); a simple eigenvalue agrees to a few ulps times its condition number, a
    double defective one to about sqrt(eps).
    """
    return SQRT_EPS * max(1.0, abs(scale))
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

#: A Lemma 3 P re-derived from its recipe by a direct or iterative solve agrees to
#: this relative accuracy (the iterative solves stop at 1e-12).
RECIPE_RTOL = 1e-9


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


def exactly_symmetric(mat) -> bool:
    """A sparse matrix equals its transpose exactly, entry by entry (no tolerance: the symmetric
    certificates, Weyl and Cholesky, hold only for a symmetric matrix, and the spectral
    simulation's orthonormal basis only for a normal one).  :func:`edge_asymmetry` is the
    tolerant test of an undirected graph as a user wrote it."""
    csr = sp.csr_array(mat, dtype=float)
    return (csr != csr.T).nnz == 0
