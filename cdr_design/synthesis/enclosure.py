"""Certified eigenvalue enclosures of Lbar, and of the nonzero eigenvalues of L, at any N.

docs/maths.md, M6 (a): in the order of its strongly connected components the matrix
is block lower triangular, so its eigenvalues are those of the diagonal blocks.  Each
block is enclosed on its own, by discs whose radii are proofs, never noise margins:
every eigenvalue of the EXACT matrix (the stored off-diagonal weights, and the exact
degree sums that the stored diagonal rounds) lies in the union of the closed discs.

* **singleton** (not the source of L): the eigenvalue is the exact degree; the disc
  is the stored diagonal entry with the rounding of its degree sum as radius
  (``spectrum._degree_rounding``).  Identical discs are merged (a disc per distinct
  centre, the largest radius), so 100,000 unit-weight followers give three discs.
  O(N + E).
* **non-singleton** component up to ``SMALL_BLOCK`` agents: a dense eigen-decomposition
  with a rigorous Bauer-Fike radius (:func:`bauer_fike`), which stays honest for a
  defective eigenvalue: the computed eigenvectors are then ill-conditioned and the
  radius grows like ``eps^(1/m)`` for a Jordan block of size m, as the true error
  does.  Blocks of one size are processed as one stack (one LAPACK call per stack).
  When the eigenvectors are too ill-conditioned for the inverse to be certified, the
  block's Gershgorin discs are used: always sound, maybe useless (``method`` says so).
* a larger component, up to ``CERTIFIED_LIMIT`` agents: one real Schur form and a
  certified disc per eigenvalue (:meth:`DenseBlock.discs`, docs/maths.md, M20), the
  same Gershgorin fallback.
* **source** component of L (leaderless; the one that receives from no one): its
  nonzero eigenvalues are exactly those of the grounded block ``R_ij = l_ij - l_1j``
  (i, j >= 2; ``spectrum.py`` has the argument), kept as ``L_g - 1 l_1^T``, then the
  same discs from its one Schur form (shared with the spectral route's bound).  A
  symmetric source above ``DENSE_LIMIT`` agents (up to ``SYMMETRIC_LIMIT``): its
  eigenvalues are real and lie in ``[lambda_2 floor, Gershgorin ceiling]``, the floor
  proven by a Cholesky factorisation; :func:`interval_discs` covers that interval.  A
  singleton source contributes nothing (its eigenvalue is 0).
* a component above those limits is not enclosed: the enclosure is then not
  certified, and ``why`` names the component's size.

Every bound is relative to the block it encloses (its own entries and eigenvectors),
never to the largest entry of the whole matrix, which would hide the small ones.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from cdr_design.synthesis.bauer_fike import _gershgorin, bauer_fike
from cdr_design.synthesis.factorised import component_block, source_block, symmetric_ceiling, symmetric_floor
from cdr_design.synthesis.spectrum import (BACKOFF_FACTOR, BACKOFF_START, BACKOFF_STEPS, SMALL_BLOCK, _rows,
                                           _thousands)
from cdr_design.rules import CERTIFIED_LIMIT, DENSE_LIMIT, EPS, SYMMETRIC_LIMIT, exactly_symmetric, rounded_up

__all__ = ["merged", "Enclosure", "follower_enclosure", "laplacian_enclosure", "coarsened", "clusters", "cover",
           "bauer_fike", "BATCH_ENTRIES"]

#: Blocks of one size are decomposed as stacks of at most this many matrix entries
#: (``blocks x m x m``).  Memory only (16 MiB of complex entries): the bound is the same.
BATCH_ENTRIES = 1 << 20

_BAUER_FIKE = "Bauer-Fike, certified inverse"
_DISCS = "certified discs from one Schur form"
_DISCS_FAILED = "Gershgorin: eigenvectors too ill-conditioned for certified discs"
#: Discs that cover a symmetric component's certified interval [lambda_2 floor, ceiling],
#: geometrically spaced (fine near lambda_2, where the rate is usually decided).
INTERVAL_PIECES = 64
_GERSHGORIN = "Gershgorin: eigenvectors too ill-conditioned for a smaller Bauer-Fike radius"


@dataclass(frozen=True)
class Enclosure:
    """Certified discs around the eigenvalues of Lbar (or the nonzero ones of L).

    Claim, when ``certified``: every eigenvalue of the matrix (all of Lbar's; L's
    without its one zero eigenvalue) lies in the union of the closed discs
    ``|z - centers[i]| <= radii[i]``.  The arrays are read-only copies.

    Attributes
    ----------
    centers : ndarray of complex, shape (k,)
    radii : ndarray of float >= 0, shape (k,)
    method : str
        How each kind of component was enclosed, with counts.
    components : int
        Strongly connected components considered.
    largest : int
        Agents in the largest one.
    certified : bool
    why : str
        Empty when certified; otherwise which component could not be enclosed and why.
    """

    centers: np.ndarray
    radii: np.ndarray
    method: str
    components: int
    largest: int
    certified: bool
    why: str = ""

    def __post_init__(self) -> None:
        centers = np.array(self.centers, dtype=complex).reshape(-1)
        radii = np.array(self.radii, dtype=float).reshape(-1)
        if centers.shape != radii.shape:
            raise ValueError(f"{centers.size} centers but {radii.size} radii")
        if np.any(~(radii >= 0)):
            raise ValueError("every radius must be a number >= 0")
        centers.setflags(write=False)
        radii.setflags(write=False)
        object.__setattr__(self, "centers", centers)
        object.__setattr__(self, "radii", radii)

    @property
    def discs(self) -> int:
        return int(self.centers.size)

    @property
    def least_real_part(self) -> float:
        """A lower bound on the real parts of the enclosed eigenvalues: ``min(Re c_i - r_i)``,
        each difference rounded down (one correctly rounded subtraction, then one ulp
        down); ``-inf`` when not certified, ``inf`` when there are no discs."""
        if not self.certified:
            return -np.inf
        if not self.discs:
            return np.inf
        return float(np.nextafter(self.centers.real - self.radii, -np.inf).min())


# ------------------------------------------------------------ the components


@dataclass(frozen=True)
class _Layout:
    """Components made contiguous: the within-component entries and each row's rank in its component."""

    order: np.ndarray
    starts: np.ndarray
    rank: np.ndarray
    row: np.ndarray   # within-component entries (row, col, value), all of them
    col: np.ndarray
    val: np.ndarray


def _layout(csr: sp.csr_array, labels: np.ndarray, counts: np.ndarray) -> _Layout:
    order = np.argsort(labels, kind="stable")
    starts = np.concatenate(([0], np.cumsum(counts)))
    rank = np.empty(labels.size, dtype=np.int64)
    rank[order] = np.arange(labels.size) - starts[labels[order]]
    coo = csr.tocoo()
    inside = labels[coo.row] == labels[coo.col]
    return _Layout(order, starts, rank, coo.row[inside], coo.col[inside], coo.data[inside])


def _stack(lay: _Layout, labels: np.ndarray, comps: np.ndarray, m: int, ncomp: int) -> np.ndarray:
    """The dense diagonal blocks of the components ``comps`` (all of ``m`` agents): (len, m, m)."""
    slot = np.full(ncomp, -1, dtype=np.int64)
    slot[comps] = np.arange(comps.size)
    s = slot[labels[lay.row]]
    keep = s >= 0
    out = np.zeros((comps.size, m, m))
    np.add.at(out, (s[keep], lay.rank[lay.row[keep]], lay.rank[lay.col[keep]]), lay.val[keep])
    return out


def _block_error(err: np.ndarray, labels: np.ndarray, comps: np.ndarray, ncomp: int) -> np.ndarray:
    """Per component in ``comps``: the largest diagonal rounding of its rows (``||E||_inf``, E diagonal)."""
    slot = np.full(ncomp, -1, dtype=np.int64)
    slot[comps] = np.arange(comps.size)
    s = slot[labels]
    out = np.zeros(comps.size)
    np.maximum.at(out, s[s >= 0], err[s >= 0])
    return out


def _grounded(csr: sp.csr_array, idx: np.ndarray, err: np.ndarray) -> tuple[np.ndarray, float]:
    """``R_ij = l_ij - l_1j`` (i, j >= 2) of a source block, and a bound on ``||R_exact - R||_inf``.

    ``l_1j`` (j >= 2) is an off-diagonal entry, stored exactly; ``l_ii`` carries the
    degree rounding ``err_i``; each subtraction rounds once (at most ``u |r_ij|`` of
    the result, below ``eps |r_ij|``).  So row i of ``R_exact - R`` has absolute sum at
    most ``eps sum_j |r_ij| + err_i``, rounded up.
    """
    dense = sp.csr_array(csr[idx][:, idx]).toarray()
    R = dense[1:, 1:] - dense[0:1, 1:]
    m = R.shape[0]
    rows = rounded_up(EPS * np.abs(R).sum(axis=1), m + 1) + err[idx[1:]]
    return R, float(rounded_up(float(rows.max(initial=0.0)), 1))


def _size_note(kind: str, sizes: list[int]) -> str:
    size = f"size {sizes[0]}" if min(sizes) == max(sizes) else f"sizes {min(sizes)}..{max(sizes)}"
    return f"{_thousands(len(sizes))} of {size} ({kind})"


def merged(centers: np.ndarray, radii: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One disc per distinct centre, with the largest radius (a superset); sorted by centre."""
    if centers.size == 0:
        return centers, radii
    uniq, inverse = np.unique(centers, return_inverse=True)
    out = np.zeros(uniq.size)
    np.maximum.at(out, inverse.reshape(-1), radii)
    return uniq, out


def interval_discs(low: float, high: float, pieces: int = INTERVAL_PIECES) -> tuple[np.ndarray, np.ndarray]:
    """Real-centred discs whose union contains ``[low, high]`` (``0 < low <= high``): the pieces
    between geometrically spaced points ``p_0 = low, ..., p_K = high``, each covered by the
    disc at its computed middle with radius ``max(c - p_i, p_{i+1} - c)`` rounded up (two
    roundings: the subtraction, and the middle's own).  Consecutive pieces share their end
    points, which are the same floats, so nothing between them is left out."""
    low, high = float(low), float(high)
    if not (0 < low <= high and np.isfinite(high / low)):
        raise ValueError(f"interval_discs: need 0 < low <= high with a finite ratio, got {low!r}, {high!r}")
    p = low * (high / low) ** (np.arange(pieces + 1) / pieces) if high > low else np.array([low, high])
    p[0], p[-1] = low, high
    p = np.maximum.accumulate(p)
    c = p[:-1] + (p[1:] - p[:-1]) / 2.0
    r = rounded_up(np.maximum(c - p[:-1], p[1:] - c), 3)
    return c.astype(complex), r


def _enclose(mat, leaderless: bool) -> Enclosure:
    try:
        rows = _rows(mat)
    except ValueError as exc:
        return Enclosure((), (), "none", 0, 0, False, str(exc))
    labels, csr, diag = rows.labels, rows.csr, rows.diag
    n = labels.size
    if n == 0:
        return Enclosure((), (), "empty matrix", 0, 0, True)
    counts = np.bincount(labels)
    ncomp, largest = counts.size, int(counts.max())
    source = ~rows.fed if leaderless else np.zeros(ncomp, dtype=bool)
    if leaderless and source.sum() != 1:
        return Enclosure((), (), "components", ncomp, largest, False,
                         f"{int(source.sum())} source components: L has a "
                         f"{int(source.sum())}-fold zero eigenvalue (Assumption 3 fails)")
    err = rows.err

    singleton = (counts[labels] == 1) & ~source[labels]
    centers = [diag[singleton].astype(complex)]
    radii = [err[singleton]]
    notes = [f"{_thousands(int(singleton.sum()))} singletons (exact diagonal)"] if singleton.any() else []
    kinds: dict[str, list[int]] = {}
    why: list[str] = []

    def add(c, r, kind, m):
        centers.append(np.asarray(c).reshape(-1))
        radii.append(np.asarray(r).reshape(-1))
        kinds.setdefault(kind, []).append(int(m))

    multi = np.flatnonzero((counts > 1) & ~source)
    for k in multi[counts[multi] > CERTIFIED_LIMIT]:
        why.append(f"a strongly connected component of {_thousands(int(counts[k]))} agents, above the limit "
                   f"{_thousands(CERTIFIED_LIMIT)} of certified spectra (one dense factorisation each)")
    small = multi[counts[multi] <= SMALL_BLOCK]
    if small.size:
        lay = _layout(csr, labels, counts)
        for m in np.unique(counts[small]):
            comps = small[counts[small] == m]
            per = max(1, BATCH_ENTRIES // int(m * m))
            for start in range(0, comps.size, per):
                chunk = comps[start:start + per]
                c, r, ok = bauer_fike(_stack(lay, labels, chunk, int(m), ncomp),
                                      _block_error(err, labels, chunk, ncomp))
                centers.append(c.reshape(-1))
                radii.append(r.reshape(-1))
                for kind, count in ((_BAUER_FIKE, int(ok.sum())), (_GERSHGORIN, int((~ok).sum()))):
                    kinds.setdefault(kind, []).extend([int(m)] * count)
    for k in multi[(counts[multi] > SMALL_BLOCK) & (counts[multi] <= CERTIFIED_LIMIT)]:
        idx = np.flatnonzero(labels == k)
        c, r, ok, _ = component_block(mat, csr, idx, err).discs()
        if ok:
            add(c, r, _DISCS, idx.size)
        else:
            dense = sp.csr_array(csr[idx][:, idx]).toarray()
            gc, gr = _gershgorin(dense[None], np.array([float(err[idx].max())]))
            add(gc, gr, _DISCS_FAILED, idx.size)

    if leaderless:
        (k,) = np.flatnonzero(source)
        m = int(counts[k])
        idx = np.flatnonzero(labels == k)
        sub = sp.csr_array(csr[idx][:, idx])
        symmetric = m > 1 and exactly_symmetric(sub)
        limit = SYMMETRIC_LIMIT if symmetric else CERTIFIED_LIMIT
        if m > limit:
            why.append(f"the source component has {_thousands(m)} agents, above the limit {_thousands(limit)} of "
                       f"certified spectra of {'undirected' if symmetric else 'directed'} components")
        elif symmetric and m > DENSE_LIMIT:
            low, _, how = symmetric_floor(mat, csr, idx, err, (BACKOFF_START, BACKOFF_FACTOR, BACKOFF_STEPS))
            high = symmetric_ceiling(csr, idx, err)
            if not (low > 0 and np.isfinite(high / low)):
                why.append(f"the source component's lambda_2 has no certified positive floor: {how}"
                           if low == -np.inf or not low > 0 else
                           f"its certified interval [{low:.3g}, {high:.3g}] spans too many decades to cover")
            else:
                c, r = interval_discs(low, high)
                add(c, r, f"source, symmetric: [lambda_2 floor (Cholesky), Gershgorin ceiling] in {c.size} discs", m)
        elif m > 1:
            c, r, ok, _ = source_block(mat, csr, idx, err).discs()
            if ok:
                add(c, r, f"source, grounded reduction, {_DISCS}", m)
            else:
                R, pert = _grounded(csr, idx, err)
                gc, gr = _gershgorin(R[None], np.array([pert]))
                add(gc, gr, f"source, grounded reduction, {_DISCS_FAILED}", m)
    notes += [_size_note(kind, sizes) for kind, sizes in kinds.items() if sizes]
    method = "components: " + ", ".join(notes) if notes else "components: none"
    if why:
        return Enclosure((), (), method, ncomp, largest, False, "; ".join(why))
    c_all, r_all = merged(np.concatenate(centers), np.concatenate(radii))
    return Enclosure(c_all, r_all, method, ncomp, largest, True)


def follower_enclosure(lbar) -> Enclosure:
    """Certified discs around every eigenvalue of ``Lbar`` (leader-follower; docs/maths.md, M6 (a)).

    Every component is a diagonal block of the block-triangular ``Lbar``; singletons
    are their diagonal entries, larger ones are enclosed by :func:`bauer_fike`.
    """
    return _enclose(lbar, leaderless=False)


def laplacian_enclosure(lap) -> Enclosure:
    """Certified discs around the nonzero eigenvalues of L (leaderless; docs/maths.md, M6 (a)).

    The one zero eigenvalue (of the source component) is excluded exactly, by the
    grounded reduction of that component.  Not certified when L has other than one
    source component (Assumption 3), or when a component too large for a dense
    enclosure has two or more agents.
    """
    return _enclose(lap, leaderless=True)


# ------------------------------------------------------------------ coarsening


def _cells(centers: np.ndarray, nx: int, ny: int) -> np.ndarray:
    """The grid cell (an integer label) of each centre on an ``nx x ny`` grid over their bounding box."""
    re, im = centers.real, centers.imag
    span_re, span_im = float(np.ptp(re)), float(np.ptp(im))
    ix = np.zeros(re.size, dtype=np.int64) if span_re == 0 else \
        np.minimum(((re - re.min()) / span_re * nx).astype(np.int64), nx - 1)
    iy = np.zeros(im.size, dtype=np.int64) if span_im == 0 else \
        np.minimum(((im - im.min()) / span_im * ny).astype(np.int64), ny - 1)
    return ix * (ny + 1) + iy


def _grid(centers: np.ndarray, most: int) -> tuple[int, int]:
    """A grid of at most ``most`` cells, with sides in proportion to the centres' spans."""
    span_re, span_im = float(np.ptp(centers.real)), float(np.ptp(centers.imag))
    if span_im == 0:
        return most, 1
    if span_re == 0:
        return 1, most
    nx = int(min(most, max(1, np.floor(np.sqrt(most * span_re / span_im)))))
    return nx, max(1, most // nx)


def clusters(centers: np.ndarray, most: int) -> np.ndarray:
    """A label per centre: the occupied cells of a grid over the centres' bounding box, at most ``most``.

    The coarsest grid with at most ``most`` cells (sides in proportion to the spans),
    refined by doublings while no more than ``most`` cells are occupied.
    Deterministic.  Labels are ``0 .. clusters - 1``.
    """
    centers = np.asarray(centers, dtype=complex)
    if centers.size == 0:
        return np.zeros(0, dtype=np.int64)
    nx, ny = _grid(centers, most)
    labels = _cells(centers, nx, ny)
    for _ in range(40):
        finer = _cells(centers, 2 * nx, 2 * ny)
        if np.unique(finer).size > most:
            break
        nx, ny, labels = 2 * nx, 2 * ny, finer
    return np.unique(labels, return_inverse=True)[1].reshape(-1)


def cover(centers: np.ndarray, radii: np.ndarray) -> tuple[complex, float]:
    """One disc that contains every given disc: centre ``C`` the middle of the centres' bounding
    box, radius ``max_i (|c_i - C| + r_i)`` rounded up.

    For ``|z - c_i| <= r_i``, ``|z - C| <= |c_i - C| + r_i``; the computed distance
    and sum carry three roundings (the subtraction, the modulus, the addition), so
    :func:`rules.rounded_up` with 3 makes the radius an upper bound.  The choice of
    ``C`` only decides how tight the cover is, never whether it is sound.
    """
    centers = np.asarray(centers, dtype=complex)
    re, im = centers.real, centers.imag
    mid = complex(re.min() + (re.max() - re.min()) / 2.0, im.min() + (im.max() - im.min()) / 2.0)
    return mid, float(rounded_up(np.abs(centers - mid) + np.asarray(radii, dtype=float), 3).max())


def coarsened(enc: Enclosure, most: int) -> Enclosure:
    """A superset enclosure with at most ``most`` discs: each cluster of nearby discs covered by one.

    Clusters are :func:`clusters` (grid cells); each is replaced by its :func:`cover`,
    which contains every member disc, so the union can only grow.  Soundness does
    not depend on the grid, which only decides how tight the superset is.  An
    enclosure that is not certified, or already has at most ``most`` discs, is
    returned unchanged.
    """
    most = int(most)
    if most < 1:
        raise ValueError("coarsened: most must be >= 1")
    if not enc.certified or enc.discs <= most:
        return enc
    labels = clusters(enc.centers, most)
    order = np.argsort(labels, kind="stable")
    bounds = np.flatnonzero(np.diff(labels[order])) + 1
    covers = [cover(enc.centers[g], enc.radii[g]) for g in np.split(order, bounds)]
    c_new, r_new = merged(np.array([c for c, _ in covers]), np.array([r for _, r in covers]))
    return Enclosure(c_new, r_new, f"{enc.method}; coarsened to {_thousands(c_new.size)} discs "
                     f"(from {_thousands(enc.discs)})", enc.components, enc.largest, True)
