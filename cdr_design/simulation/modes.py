"""The Laplacian's modes: a basis in which the fixed-gain closed loop splits into small blocks.

The closed loop is ``X' = X M' + L X C'`` (:mod:`cdr_design.simulation.operator`).  If
``L V = V D`` with D block diagonal (blocks of ``m`` agents) and ``Z = V^-1 X``, then
``Z' = Z M' + D Z C'`` and every block of rows of Z evolves on its own, by the
``m d x m d`` matrix ``I (x) M + D_b (x) C`` (docs/maths.md, M19).  :func:`laplacian_modes`
finds such a basis, the best one L has:

``fft``
    L exactly circulant (every stored entry equals the first column's at its cyclic
    offset, and every nonzero offset is stored in every row): a directed or undirected
    ring with equal weights, any circulant.  The unitary DFT, ``D = diag(fft(column))``.
    Any N: nothing is assembled.
``eigh``
    L exactly symmetric (undirected): an orthonormal eigenbasis, ``D`` real diagonal.
    Up to :data:`SPECTRAL_MAX_SYMMETRIC` agents (dense).
``schur``
    Any other L (a strongly connected digraph, several components, a leader): the real
    Schur form ``L = U T U'`` (U orthogonal), then T block-diagonalised by Sylvester
    equations between groups of its eigenvalues (Bavely and Stewart's method): the
    eigenvalues within :data:`cdr_design.rules.SPECTRAL_CLUSTER_RTOLS` of each other (a
    Jordan block, a repeated eigenvalue of two copies of a component) stay together in
    one block, solved as one (a fine tolerance first, then a coarse one).  ``V = U S`` is not orthonormal; the route is offered only
    when ``cond(V)`` passes :func:`cdr_design.rules.spectral_basis`, and its accuracy
    claim is measured a posteriori from ``|V|`` and the modes
    (:mod:`cdr_design.simulation.spectral`).  Up to :data:`SPECTRAL_MAX_AGENTS` agents.

Every function returns the :class:`Modes` or a sentence saying why L has none here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.sparse as sp
import scipy.sparse.csgraph

from cdr_design.rules import SPECTRAL_CLUSTER_RTOLS, exactly_symmetric, spectral_basis
from cdr_design.threads import all_blas_threads

__all__ = ["SPECTRAL_MAX_AGENTS", "SPECTRAL_MAX_SYMMETRIC", "SPECTRAL_MAX_BLOCK", "Group", "Modes",
           "circulant_column", "is_symmetric", "spectral_kind", "laplacian_modes"]

#: Most agents of the dense real Schur route (real Schur, the Sylvester tree and the
#: condition number: about 8 s at 2,000 agents on this 2-core machine, ``make bench``).
SPECTRAL_MAX_AGENTS: int = 2000
#: Most agents of the dense symmetric route (``eigh``: 0.9 s at 2,000 agents and 107 s at
#: 10,000 on this 2-core machine; two N x N matrices, 1.6 GB at 10,000).  Beyond, a large
#: undirected network is left to the other routes.
SPECTRAL_MAX_SYMMETRIC: int = 10000
#: Most agents in one block of the Schur route (a cluster of eigenvalues solved as one:
#: an exponential of ``m d x m d``, 384 x 384 for the YF-22 agent at 32).
SPECTRAL_MAX_BLOCK: int = 32


@dataclass(frozen=True)
class Group:
    """``count`` blocks of ``size`` agents each, stored one after another from row ``start``
    of Z; ``D`` (count, size, size) their blocks of the block-diagonal Laplacian."""

    start: int
    size: int
    D: np.ndarray

    @property
    def count(self) -> int:
        return self.D.shape[0]

    @property
    def stop(self) -> int:
        return self.start + self.count * self.size


@dataclass(frozen=True)
class Modes:
    """``L V = V D``: the kind (fft, eigh, schur), the groups of D's blocks in row order,
    ``V`` and ``W = V^-1`` (None for fft; W None for eigh, where it is ``V'``), and
    ``cond = cond_2(V)`` (1 for the orthonormal kinds)."""

    kind: str
    groups: tuple[Group, ...]
    basis: np.ndarray | None
    inverse: np.ndarray | None
    cond: float

    @property
    def largest_block(self) -> int:
        return max(g.size for g in self.groups)

    @property
    def complex(self) -> bool:
        return any(np.iscomplexobj(g.D) for g in self.groups)


def circulant_column(L: sp.spmatrix) -> np.ndarray | None:
    """The first column of L when L is exactly circulant (``l_ij = a_{(i - j) mod N}`` on every
    stored entry, and every nonzero offset stored in every row), else None."""
    L = sp.coo_array(L)
    N = L.shape[0]
    if N == 0:
        return None
    L.sum_duplicates()
    offsets = (L.row - L.col) % N
    a = np.zeros(N)
    first = L.col == 0
    a[L.row[first]] = L.data[first]
    # exact: every entry is the column's value at its offset, and every nonzero offset
    # appears N times (once per row; duplicates are summed first)
    if not np.array_equal(L.data, a[offsets]):
        return None
    counts = np.bincount(offsets[L.data != 0], minlength=N)
    if not np.all(counts[np.flatnonzero(a)] == N):
        return None
    return a


def is_symmetric(L: sp.spmatrix) -> bool:
    """L equals its transpose exactly, entry by entry (:func:`rules.exactly_symmetric`)."""
    return exactly_symmetric(L)


def spectral_kind(L: sp.spmatrix) -> str:
    """Which basis :func:`laplacian_modes` would try (cheap: no decomposition), or why none
    is offered: a sentence (it has spaces, the kinds have none)."""
    N = L.shape[0]
    if circulant_column(L) is not None:
        return "fft"
    if is_symmetric(L):
        if N > SPECTRAL_MAX_SYMMETRIC:
            return (f"its symmetric Laplacian has {N} agents, more than the {SPECTRAL_MAX_SYMMETRIC} a dense "
                    "eigendecomposition is offered for")
        return "eigh"
    if N > SPECTRAL_MAX_AGENTS:
        return (f"its Laplacian is neither circulant nor symmetric and has {N} agents, more than the "
                f"{SPECTRAL_MAX_AGENTS} a dense Schur form is offered for")
    return "schur"


class _NoBasis(Exception):
    """Why the Schur route has no basis for this L (the message is the reason)."""


def laplacian_modes(L: sp.spmatrix) -> Modes | str:
    """The modes of L by the best basis it has (module docstring), or why it has none here
    (dense decompositions on every core)."""
    with all_blas_threads():
        try:
            return _modes(L)
        except np.linalg.LinAlgError as exc:  # LAPACK's iteration did not converge
            return f"its Laplacian's dense decomposition failed ({exc})"


def _modes(L: sp.spmatrix) -> Modes | str:
    kind = spectral_kind(L)
    if kind == "fft":
        lam = np.fft.fft(circulant_column(L))
        return Modes("fft", (Group(0, 1, lam[:, None, None]),), None, None, 1.0)
    if kind == "eigh":
        lam, Q = np.linalg.eigh(sp.csr_array(L, dtype=float).toarray())
        return Modes("eigh", (Group(0, 1, lam[:, None, None]),), Q, None, 1.0)
    if kind != "schur":
        return kind
    try:
        return _schur_modes(sp.csr_array(L, dtype=float).toarray())
    except _NoBasis as why:
        return str(why)


# ------------------------------------------------------------------ the Schur route


def _units(T: np.ndarray) -> list[tuple[int, int]]:
    """The diagonal blocks of a real Schur form: (start, size 1 or 2)."""
    out, i, N = [], 0, T.shape[0]
    while i < N:
        size = 2 if i + 1 < N and T[i + 1, i] != 0.0 else 1
        out.append((i, size))
        i += size
    return out


def _unit_eigenvalue(T: np.ndarray, start: int, size: int) -> complex:
    if size == 1:
        return complex(T[start, start])
    lam = np.linalg.eigvals(T[start:start + 2, start:start + 2])
    return complex(lam[np.argmax(lam.imag)])


def _clusters(lam: np.ndarray, delta: float) -> np.ndarray:
    """A cluster label per unit: units whose eigenvalues (or their conjugates) are within
    ``delta`` of each other, transitively, share one."""
    gaps = np.minimum(np.abs(lam[:, None] - lam[None, :]), np.abs(lam[:, None] - lam[None, :].conj()))
    close = sp.csr_array(gaps <= delta)
    return scipy.sparse.csgraph.connected_components(close, directed=False)[1]


def _gather(T: np.ndarray, U: np.ndarray, delta: float) -> tuple[np.ndarray, np.ndarray]:
    """Reorder the Schur form (LAPACK ``dtrexc``) so that each cluster's units are adjacent."""
    for _ in range(4 * T.shape[0]):  # each pass moves one unit; the count is a safety net
        units = _units(T)
        labels = _clusters(np.array([_unit_eigenvalue(T, *u) for u in units]), delta)
        # the first unit that is not next to the previous member of its cluster
        seen: dict[int, int] = {}
        move = None
        for k, lab in enumerate(labels):
            if lab in seen and seen[lab] != k - 1:
                move = (k, seen[lab])
                break
            seen[lab] = k
        if move is None:
            return T, U
        k, j = move  # move unit k to just after unit j
        ifst, ilst = units[k][0] + 1, units[j][0] + units[j][1] + 1  # LAPACK counts from 1
        T, U, info = scipy.linalg.lapack.dtrexc(T, U, ifst, ilst)
        if info != 0:
            raise _NoBasis("its Laplacian's Schur form could not be reordered to keep close eigenvalues "
                           "together (LAPACK dtrexc: the swap would be too ill-conditioned)")
    raise _NoBasis("its Laplacian's close eigenvalues could not be gathered in its Schur form")


def _segments(T: np.ndarray, delta: float) -> list[tuple[int, int]]:
    """Contiguous row ranges, each holding whole clusters: the blocks of D."""
    units = _units(T)
    labels = _clusters(np.array([_unit_eigenvalue(T, *u) for u in units]), delta)
    last = {lab: k for k, lab in enumerate(labels)}
    out, begin, reach = [], 0, -1
    for k, lab in enumerate(labels):
        reach = max(reach, last[lab])
        if reach == k:  # no cluster of units begin..k continues past k
            out.append((units[begin][0], units[k][0] + units[k][1]))
            begin = k + 1
    return out


def _decouple(T: np.ndarray, V: np.ndarray, W: np.ndarray, segments: list[tuple[int, int]]) -> None:
    """Block-diagonalise T between segments: ``V <- V S``, ``W <- S^-1 W`` with ``S`` the
    unit block upper triangular solution of ``T S = S D`` (a tree of Sylvester equations
    ``T11 Y - Y T22 = -T12``, LAPACK ``dtrsyl``)."""
    stack = [(0, len(segments))]
    while stack:
        lo, hi = stack.pop()
        if hi - lo < 2:
            continue
        a, c = segments[lo][0], segments[hi - 1][1]
        middle = (a + c) / 2
        mid = min(range(lo + 1, hi), key=lambda j: abs(segments[j][0] - middle))
        b = segments[mid][0]
        Y, scale, info = scipy.linalg.lapack.dtrsyl(T[a:b, a:b], T[b:c, b:c], -T[a:b, b:c], isgn=-1)
        if info != 0 or scale != 1.0 or not np.all(np.isfinite(Y)):
            raise _NoBasis("its Laplacian's eigenvalue groups are too close to be separated (LAPACK dtrsyl "
                           f"reported info={info}, scale={scale:g})")
        V[:, b:c] += V[:, a:b] @ Y
        W[a:b, :] -= Y @ W[b:c, :]
        stack += [(lo, mid), (mid, hi)]


def _schur_modes(L: np.ndarray) -> Modes:
    """One real Schur form, then the block diagonalisation at each cluster tolerance of
    :data:`~cdr_design.rules.SPECTRAL_CLUSTER_RTOLS` until one passes (the last one's
    reason otherwise)."""
    T, U = scipy.linalg.schur(L, output="real")
    scale = max(1.0, float(np.abs(L).sum(axis=0).max()))
    for k, rtol in enumerate(SPECTRAL_CLUSTER_RTOLS):
        try:
            return _decoupled(T, U, rtol * scale)
        except _NoBasis:
            if k == len(SPECTRAL_CLUSTER_RTOLS) - 1:
                raise
    raise AssertionError("unreachable")  # pragma: no cover


def _decoupled(T: np.ndarray, U: np.ndarray, delta: float) -> Modes:
    T, U = _gather(np.array(T, order="F"), np.array(U, order="F"), delta)
    segments = _segments(T, delta)
    widest = max(stop - start for start, stop in segments)
    if widest > SPECTRAL_MAX_BLOCK:
        raise _NoBasis(f"{widest} of its Laplacian's eigenvalues lie within {delta:.3g} of each other (a "
                       f"Jordan block or a repeated eigenvalue), more than the {SPECTRAL_MAX_BLOCK} one block of "
                       "the Schur route takes")
    V, W = np.array(U), np.array(U.T)
    _decouple(T, V, W, segments)
    # unit columns (rows of W scaled back): the blocks become diag(n) D diag(n)^-1
    norms = np.linalg.norm(V, axis=0)
    V /= norms
    W *= norms[:, None]
    cond = float(np.divide(*scipy.linalg.svdvals(V)[[0, -1]]))
    verdict = spectral_basis(cond)
    if not verdict.holds:
        raise _NoBasis(f"its Laplacian's block eigenvector basis has condition number {cond:.3g}, more than "
                       f"{verdict.bound:g} (nearly defective: an error in the modes would come back multiplied "
                       "by it)")
    by_size: dict[int, list[np.ndarray]] = {}
    order: dict[int, list[tuple[int, int]]] = {}
    for start, stop in segments:
        block = T[start:stop, start:stop] * norms[start:stop][:, None] / norms[start:stop][None, :]
        by_size.setdefault(stop - start, []).append(block)
        order.setdefault(stop - start, []).append((start, stop))
    # rows of Z regrouped by block size: permute V's columns and W's rows alike
    perm, groups, row = [], [], 0
    for size in sorted(by_size):
        for start, stop in order[size]:
            perm.extend(range(start, stop))
        groups.append(Group(row, size, np.array(by_size[size])))
        row += size * len(by_size[size])
    perm = np.array(perm)
    return Modes("schur", tuple(groups), np.ascontiguousarray(V[:, perm]), np.ascontiguousarray(W[perm]), cond)
