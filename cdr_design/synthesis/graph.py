"""Graph algebra on the sparse Laplacian: spanning trees, connectivity, Lbar.

Conventions follow the paper (Section II): ``a_ij > 0`` when agent ``i`` receives
the relative state of agent ``j`` (row = receiver), ``L = diag(A 1) - A``.
Everything here is linear in the number of edges except the spectra: a digraph's
component by component (one dense factorisation each, up to ``CERTIFIED_LIMIT`` agents),
an undirected graph's dense up to ``DENSE_LIMIT`` agents and from shift-invert ARPACK
above it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.csgraph as csg

from cdr_design.synthesis.factorised import nearest_two
from cdr_design.synthesis.spectrum import nonzero_eigenvalues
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
    why : str
        Why not, when not covered.
    """

    eigenvalues: np.ndarray
    least_real_part: float
    complete: bool
    method: str
    covered: bool = True
    why: str = ""


def _dense_eigenvalues(mat: sp.sparray, symmetric: bool) -> np.ndarray:
    dense = mat.toarray()
    if symmetric:
        return sla.eigvalsh(dense).astype(complex)
    return sla.eigvals(dense)


def _sparse_spectrum(mat: sp.sparray) -> Spectrum:
    """A symmetric (undirected) L above ``DENSE_LIMIT``: the two eigenvalues nearest zero are 0 and
    alpha (shift-invert ARPACK, an estimate: the certified routes prove their own bound)."""
    vals = nearest_two(mat, sp.csr_array(mat), 0).astype(complex)  # shared with the Cholesky proof
    kept = vals[1:]
    return Spectrum(kept, float(kept.real.min()), False, "arpack-shift-invert", True)


def nonzero_spectrum(lap: sp.sparray, symmetric: bool | None = None) -> Spectrum:
    """The eigenvalues of L other than its (single) zero eigenvalue.

    A digraph's are computed component by component, the source's from its grounded
    block (the zero eigenvalue removed exactly), each from the factorisation the
    certified bounds reuse (:func:`cdr_design.synthesis.spectrum.nonzero_eigenvalues`); a
    component above ``CERTIFIED_LIMIT`` agents is refused (``covered`` False, ``why``).
    An undirected graph's: dense ``eigvalsh`` up to ``DENSE_LIMIT`` agents (the eigenvalue
    of least modulus taken as the zero one; callers check the spanning tree
    combinatorially first, so that one is simple), shift-invert ARPACK above (the two
    nearest zero: an estimate, which the certified routes do not use).  ``symmetric``
    None: decided from L.
    """
    n = lap.shape[0]
    if symmetric is None:
        symmetric = edge_asymmetry(lap) is None
    if not symmetric:
        vals, why = nonzero_eigenvalues(lap)
        if why:
            return Spectrum(vals, float("nan"), False, "dense", False, why)
        return Spectrum(vals, float(vals.real.min()) if vals.size else float("inf"), True, "dense")
    if n <= DENSE_LIMIT:
        vals = _dense_eigenvalues(lap, symmetric)
        vals = np.delete(vals, np.argmin(np.abs(vals)))
        return Spectrum(vals, float(vals.real.min()), True, "dense")
    return _sparse_spectrum(lap)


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
