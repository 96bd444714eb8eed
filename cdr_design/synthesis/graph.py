"""Graph algebra on the sparse Laplacian: spanning trees, connectivity, Lbar.

Conventions follow the paper (Section II): ``a_ij > 0`` when agent ``i`` receives
the relative state of agent ``j`` (row = receiver), ``L = diag(A 1) - A``.
Everything here is linear in the number of edges except the spectra, which are
dense only below ``DENSE_LIMIT`` agents and come from shift-invert ARPACK above it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.csgraph as csg
import scipy.sparse.linalg as spla

from cdr_design.rules import DENSE_LIMIT, edge_asymmetry

__all__ = [
    "DENSE_LIMIT",
    "laplacian",
    "source_components",
    "unreached_from",
    "follower_block",
    "Spectrum",
    "nonzero_spectrum",
    "nonsingular_spectrum",
]



def laplacian(adjacency: sp.sparray) -> sp.csr_array:
    """``L = diag(A 1) - A`` as a CSR array (N, N)."""
    adj = sp.csr_array(adjacency, dtype=float)
    degree = np.asarray(adj.sum(axis=1)).ravel()
    return sp.csr_array(sp.diags_array(degree) - adj)


def source_components(adjacency: sp.sparray) -> list[np.ndarray]:
    """Strongly connected components that receive from no agent outside themselves.

    The graph has a directed spanning tree (Assumption 3: L has a single zero
    eigenvalue) exactly when there is one such component.  O(N + E).

    Returns
    -------
    list of ndarray of int
        The agents of each source component, in order of their smallest index.
    """
    adj = sp.coo_array(adjacency)
    n = adj.shape[0]
    # csgraph reads [i, j] as an edge i -> j; information flows from j to i.
    _, labels = csg.connected_components(adj.T, directed=True, connection="strong")
    receivers, senders = adj.row, adj.col
    crossing = labels[receivers] != labels[senders]
    fed = np.zeros(labels.max() + 1 if n else 0, dtype=bool)
    fed[labels[receivers[crossing]]] = True
    sources = np.flatnonzero(~fed)
    groups = [np.flatnonzero(labels == k) for k in sources]
    return sorted(groups, key=lambda g: g[0])


def unreached_from(adjacency: sp.sparray, root: int) -> np.ndarray:
    """Agents that the root's information never reaches (sorted indices)."""
    adj = sp.csr_array(adjacency)
    order = csg.breadth_first_order(adj.T.tocsr(), root, directed=True, return_predecessors=False)
    seen = np.zeros(adj.shape[0], dtype=bool)
    seen[order] = True
    return np.flatnonzero(~seen)


def follower_block(lap: sp.sparray, leader: int) -> tuple[sp.csr_array, np.ndarray]:
    """``Lbar``: L without the leader's row and column, and the follower indices."""
    n = lap.shape[0]
    followers = np.delete(np.arange(n), leader)
    lap = sp.csr_array(lap)
    return sp.csr_array(lap[followers][:, followers]), followers


@dataclass(frozen=True)
class Spectrum:
    """Eigenvalues of L (less its zero) or of Lbar, with how they were found.

    Attributes
    ----------
    eigenvalues : ndarray of complex, shape (k,)
        All of them when ``complete``; otherwise the ``k`` nearest zero.
    least_real_part : float
        The connectivity alpha (least real part) over ``eigenvalues``.
    complete : bool
        True when every eigenvalue was computed (dense path).
    method : str
        ``"dense"`` or ``"arpack-shift-invert"``.
    covered : bool
        True when the least real part is known to be among ``eigenvalues``.
    """

    eigenvalues: np.ndarray
    least_real_part: float
    complete: bool
    method: str
    covered: bool = True


def _dense_eigenvalues(mat: sp.sparray, symmetric: bool) -> np.ndarray:
    dense = mat.toarray()
    if symmetric:
        return sla.eigvalsh(dense).astype(complex)
    return sla.eigvals(dense)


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


def _nearest_zero(mat: sp.sparray, k: int, symmetric: bool) -> np.ndarray:
    """The k eigenvalues of a Laplacian-like matrix nearest zero (shift-invert)."""
    sigma = shift(mat)
    if symmetric:
        vals = spla.eigsh(mat, k=k, sigma=sigma, which="LM", return_eigenvectors=False,
                          maxiter=ARPACK_MAXITER)
        return np.asarray(vals, dtype=complex)
    return spla.eigs(mat, k=k, sigma=sigma, which="LM", return_eigenvectors=False, maxiter=ARPACK_MAXITER)


#: Most eigenvalues asked of ARPACK for a large digraph before giving up.
MAX_ARPACK_K = 64


def _sparse_spectrum(mat: sp.sparray, symmetric: bool, drop_zero: bool) -> Spectrum:
    """Enough eigenvalues near zero to be sure the least real part is among them.

    Symmetric (undirected) L: the two eigenvalues nearest zero are 0 and alpha.
    Directed: every eigenvalue of a matrix with nonnegative diagonal d_i and
    off-diagonal absolute row sums at most d_i lies in the disc |lambda - d| <= d,
    d = max d_i, so Re(lambda) >= |lambda|^2 / (2 d).  Shift-invert at sigma < 0
    returns the k eigenvalues nearest sigma; with R the farthest of them from sigma,
    every unseen eigenvalue has Re(mu) >= (R^2 - sigma^2) / (2 (d + |sigma|)), so once
    that exceeds alpha_found no unseen eigenvalue has a smaller real part
    (docs/maths.md, M6(b)).  A run that did not converge covers nothing.  ``covered`` is False when that could not
    be shown with ``MAX_ARPACK_K`` eigenvalues (or ARPACK did not converge).
    """
    n = mat.shape[0]
    if symmetric:
        vals = np.sort(_nearest_zero(mat, 2, True).real).astype(complex)
        kept = vals[1:] if drop_zero else vals
        return Spectrum(kept, float(kept.real.min()), False, "arpack-shift-invert", True)
    d = float(mat.diagonal().max())
    sigma = shift(mat)
    k = min(8, n - 2)
    while True:
        converged = True
        try:
            vals = _nearest_zero(mat, k, symmetric)
        except spla.ArpackNoConvergence as exc:
            # partial results need not be the nearest eigenvalues: never "covered"
            converged = False
            vals = np.asarray(exc.eigenvalues, dtype=complex)
            if vals.size < 2:
                return Spectrum(vals, float("nan"), False, "arpack-shift-invert", False)
        vals = vals[np.argsort(np.abs(vals))]
        kept = vals[1:] if drop_zero else vals
        alpha = float(kept.real.min())
        # every unseen mu has |mu - sigma| >= R (ARPACK returns those nearest sigma), and
        # |mu - sigma|^2 <= 2 (d + |sigma|) Re(mu) + sigma^2 by the disc argument
        # (docs/maths.md, M6(b)): Re(mu) >= (R^2 - sigma^2) / (2 (d + |sigma|)).
        R = float(np.abs(vals - sigma).max())
        unseen_floor = (R * R - sigma * sigma) / (2.0 * (d + abs(sigma)))
        covered = converged and unseen_floor > alpha
        if covered or k >= min(MAX_ARPACK_K, n - 2):
            return Spectrum(kept, alpha, False, "arpack-shift-invert", bool(covered))
        k = min(2 * k, MAX_ARPACK_K, n - 2)


def nonzero_spectrum(lap: sp.sparray, symmetric: bool | None = None) -> Spectrum:
    """The eigenvalues of L other than its (single) zero eigenvalue.

    The eigenvalue of least modulus is taken as the zero one; callers check the
    spanning tree combinatorially first, so that one is simple.  ``symmetric``
    None: decided from L (an undirected graph gets the symmetric solvers).
    """
    n = lap.shape[0]
    if symmetric is None:
        symmetric = edge_asymmetry(lap) is None
    if n <= DENSE_LIMIT:
        vals = _dense_eigenvalues(lap, symmetric)
        vals = np.delete(vals, np.argmin(np.abs(vals)))
        return Spectrum(vals, float(vals.real.min()), True, "dense")
    return _sparse_spectrum(lap, symmetric, drop_zero=True)


def nonsingular_spectrum(lbar: sp.sparray) -> Spectrum | None:
    """All eigenvalues of the nonsingular M-matrix Lbar (leader-follower), or None.

    Only the exact error-dynamics abscissa uses them; Lemma 3's certificate does
    not, so above ``DENSE_LIMIT`` followers they are not computed (a triangular
    Lbar, common in formations, has highly repeated eigenvalues that ARPACK
    resolves slowly).
    """
    if lbar.shape[0] <= DENSE_LIMIT:
        vals = _dense_eigenvalues(lbar, symmetric=False)
        return Spectrum(vals, float(vals.real.min()), True, "dense")
    return None
