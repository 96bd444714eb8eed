"""Certified lower bounds on the real parts of the eigenvalues of Lbar and L at any N.

docs/maths.md, M6 (a): in the order of its strongly connected components the
matrix is block lower triangular, so its eigenvalues are those of the diagonal
blocks (the component-induced principal submatrices).  Each block is bounded on
its own, with a certificate that never relies on the accuracy of a computed
eigenvalue (so it stays honest for defective eigenvalues, M6 (c)):

* **singleton** component: the eigenvalue is the diagonal entry itself; only the
  rounding of the degree sum is accounted for (:func:`_degree_rounding`).  Every
  DAG (formation, platoon) consists of singletons and is bounded in O(N + E).
* **non-source** component with two or more agents (every component of Lbar, and
  every component of L that receives from outside): ``B`` is a Z-matrix, so with
  ``B = s I - N``, ``N >= 0``, each eigenvalue satisfies ``Re(lambda) >= s - rho(N)
  = tau(B)``.  For any ``w > 0`` the Collatz-Wielandt bound ``rho(N) <= max_i
  (N w)_i / w_i`` gives ``tau(B) >= min_i (B w)_i / w_i``: that minimum, less the
  rounding of ``B w`` (:func:`_collatz_wielandt`), is the certified bound.  ``w`` is
  the solution of ``(B - a I) w = 1`` with ``a`` just below an estimate of tau
  (then ``w`` is close to the Perron vector and the bound is within about
  ``tau - a`` of tau); if that ``w`` is not positive, ``a`` backs off geometrically.
* **source** component of L (the one that receives from no one; it holds the
  zero eigenvalue): its other eigenvalues are those of the grounded block
  ``R_ij = l_ij - l_1j`` (i, j >= 2), because with ``V = [1, e_2, ..., e_m]``,
  ``V^-1 L_c V = [[0, *], [0, R]]`` (``L_c 1 = 0``).  Unlike an orthonormal basis of
  ``1``-perp, ``V`` is exact, and R is kept as ``L_g - 1 l_1^T`` of stored entries.  R is
  factorised once (one real Schur form, :mod:`cdr_design.synthesis.dense_block`, M20):
  its certified discs give the bound when they stay off the imaginary axis; otherwise
  (a strongly non-normal ring) ``Re(lambda) > a`` is certified by a Lyapunov matrix,
  ``X > 0`` with ``X (R - aI) + (R - aI)' X > 0``, built on the Schur form and proven by
  two Cholesky factorisations.  Up to ``CERTIFIED_LIMIT`` agents in that component.  A
  symmetric source block uses ``eigvalsh`` and Weyl's inequality up to ``DENSE_LIMIT``
  agents and a Cholesky proof of ``lambda_2 > a`` up to ``SYMMETRIC_LIMIT``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.csgraph as csg
import scipy.sparse.linalg as spla

from cdr_design.synthesis.factorised import component_block, source_block, symmetric_floor
from cdr_design.rules import CERTIFIED_LIMIT, DENSE_LIMIT, EPS, SYMMETRIC_LIMIT, eig_rounding, exactly_symmetric

__all__ = ["SpectralBound", "ComponentNote", "follower_bound", "laplacian_bound", "positive_solution", "BACKOFF_START", "BACKOFF_FACTOR",
           "BACKOFF_STEPS", "SMALL_BLOCK"]

#: The first shift below the estimated tau: ``a = tau - max(BACKOFF_START |tau|, BACKOFF_START ||B||_F eps^(1/2))``.
#: Relative to tau because the bound's loss is about ``tau - a``; 1e-9 keeps it far
#: inside the 1e-6 relative accuracy the report needs, and far above the error of a
#: simple, reasonably conditioned computed eigenvalue (a few ulps times kappa), which
#: is what the estimate of a component's least eigenvalue is (tau of an irreducible
#: Z-matrix is simple).  Not a soundness parameter: the certificate below never uses it.
BACKOFF_START = 1e-9
#: The first shift for a component whose eigenvectors could not be certified (strongly
#: non-normal): ``tau - NON_NORMAL_START |tau|``; a Lyapunov matrix within 1e-6 of such a tau is
#: too large for its own rounding (measured: 4e-6 on a weighted ring of 1,400).  Speed only.
NON_NORMAL_START = 1e-6
#: Each failed attempt multiplies the distance ``tau - a`` by this.
BACKOFF_FACTOR = 16.0
#: Attempts before giving up (``16^12 ~ 3e14``: from 1e-9 |tau| past |tau| itself).
BACKOFF_STEPS = 12
#: Blocks up to this order get a dense tau estimate and a dense solve; larger ones ARPACK
#: and sparse LU.  Speed only (a dense eigvals at 1,500 costs ~0.6 s, ARPACK ~0.1 s):
#: the certificate is the same Collatz-Wielandt bound either way.
SMALL_BLOCK = 64


@dataclass(frozen=True)
class SpectralBound:
    """A certified lower bound on the real parts of a set of eigenvalues.

    Attributes
    ----------
    lower : float
        Every eigenvalue considered has ``Re(lambda) >= lower`` (when ``certified``;
        otherwise ``-inf``).
    method : str
        How each kind of component was bounded, with counts.
    components : int
        Strongly connected components considered.
    largest : int
        Agents in the largest one.
    certified : bool
        False when some component could not be certified; ``why`` says which.
    why : str
        Empty when certified.
    """

    lower: float
    method: str
    components: int
    largest: int
    certified: bool
    why: str = ""

    limiting: ComponentNote | None = None

    @property
    def c_bound(self) -> float | None:
        """``1 / lower`` when certified with ``0 < lower < inf`` (the spectral coupling bound, M4)."""
        return 1.0 / self.lower if self.certified and 0 < self.lower < np.inf else None

    def failure(self, names=None) -> str:
        """Why no positive lower bound is available, naming what failed ('' when one is).

        ``names[i]`` is the agent of matrix row i (rows of Lbar are the followers).  Not
        "min Re eig is not positive": the eigenvalues may well have positive real parts (they
        do whenever Assumption 3 or 6 holds); what failed is the certificate of a bound.
        """
        if self.certified and 0 < self.lower:
            return ""
        note = self.limiting
        if note is None:
            return self.why or f"the certified bound {self.lower:.3g} is not positive"
        who = names[note.first] if names is not None else note.first + 1
        what = f"the strongly connected component of agent {who} (size {note.size}; {note.kind})"
        seen = (f"the computed least real part of its {'nonzero ' if 'source' in note.kind else ''}"
                f"eigenvalues is {note.estimate:.3g}, but " if np.isfinite(note.estimate) else "")
        return f"no positive lower bound on min Re eig could be certified for {what}: {seen}{note.how}"


@dataclass(frozen=True)
class ComponentNote:
    """The strongly connected component whose bound limits a :class:`SpectralBound` (the least one).

    ``first`` is its least matrix row, ``estimate`` the computed least real part of its
    eigenvalues (``nan`` when none was computed), ``lower`` its certified bound (``-inf``
    when none), ``how`` how it was bounded and what limited the bound.
    """

    first: int
    size: int
    kind: str
    estimate: float
    lower: float
    how: str


# ----------------------------------------------------------------- rounding


def _degree_rounding(roundings: np.ndarray) -> np.ndarray:
    """Relative rounding of a stored degree: ``d_exact >= d (1 - 2 r eps)`` for ``r`` additions.

    ``d = fl(sum of k positive weights)`` with ``r = k - 1`` roundings errs by at most
    ``gamma_r = r u / (1 - r u)`` relatively (Higham, recursive summation; ``u =
    eps / 2``), so ``d_exact >= d / (1 + gamma_r) >= d (1 - 0.51 r eps)``; the factor
    ``2 r`` also covers the rounding of the product ``d (1 - 2 r eps)`` itself
    (``(1 - 2r eps)(1 + u) <= 1 - 0.51 r eps`` for ``r >= 1``).  ``r = 0`` is exact.
    The bound is relative to the row's own degree, not the matrix's largest.
    """
    return 2.0 * EPS * roundings


def _roundings(diag: np.ndarray, nnz: np.ndarray, single: np.ndarray) -> np.ndarray:
    """Additions that produced each degree (an upper bound), from the stored row.

    A row of Lbar with ``k`` off-diagonal entries had ``k`` or ``k + 1`` terms (the
    leader's edge is not in Lbar), so ``r <= k``.  A row with one off-diagonal entry
    whose degree equals that entry's weight had one term and is exact: either there
    is no leader edge, or its weight was absorbed by rounding down, and the stored
    degree is then below the exact one, which is the safe side.  No entry: exact.
    """
    r = nnz.astype(float)
    r[(nnz == 1) & (diag == single)] = 0.0
    return r


# --------------------------------------------------------- the components


@dataclass(frozen=True)
class _Rows:
    """Per-row data of the whole matrix, shared by the component bounds."""

    csr: sp.csr_array
    diag: np.ndarray
    roundings: np.ndarray   # r_i of _roundings
    labels: np.ndarray      # strongly connected component of each row
    fed: np.ndarray         # per component: receives an edge from another component
    err: np.ndarray         # per row, two-sided: |stored - exact diagonal| (a bound)


def _rows(mat) -> _Rows:
    csr = sp.csr_array(mat, dtype=float)
    csr.eliminate_zeros()
    n = csr.shape[0]
    coo = csr.tocoo()
    off = coo.row != coo.col
    rows, cols, vals = coo.row[off], coo.col[off], coo.data[off]
    nnz = np.bincount(rows, minlength=n)
    single = np.bincount(rows, weights=np.abs(vals), minlength=n)
    diag = csr.diagonal().astype(float)
    pattern = sp.csr_array((np.ones(rows.size), (rows, cols)), shape=(n, n))
    # Strong components are the same for the graph and its reverse: the orientation
    # (row = receiver) matters only for which component is fed, below.
    ncomp, labels = csg.connected_components(pattern, directed=True, connection="strong")
    crossing = labels[rows] != labels[cols]
    fed = np.zeros(ncomp, dtype=bool)
    fed[labels[rows[crossing]]] = True
    if np.any(vals > 0):
        raise ValueError("not a Z-matrix: positive off-diagonal entry (a negative edge weight)")
    roundings = _roundings(diag, nnz, single)
    # |stored - exact diagonal|, row by row, two-sided: an enclosure must contain the exact
    # eigenvalue on either side, so every off-diagonal term counts as an addition (_roundings
    # may count zero where a leader's weight was absorbed by rounding down, which is safe only
    # for a lower bound): the row's off-diagonal entries bound the additions of L's degree
    # (r - 1) and of Lbar's (r, with the leader's term).
    err = _degree_rounding(np.maximum(roundings, nnz.astype(float))) * np.abs(diag)
    return _Rows(csr, diag, roundings, labels, fed, err)


def _collatz_wielandt(B: sp.csr_array, w: np.ndarray, diag: np.ndarray, roundings: np.ndarray) -> float:
    """``min_i (B w)_i / w_i`` less rounding: a certified lower bound on tau(B) for ``w > 0``.

    Rounding of the sparse product: row i has ``k_i`` stored entries, and a sum of
    ``k_i`` products errs by at most ``gamma_{k_i} (|B| |w|)_i <= 0.51 k_i eps (|B||w|)_i``;
    ``(k_i + 3) eps (|B||w|)_i`` covers it, the rounding of forming that allowance,
    and the subtraction.  The exact matrix's diagonal may exceed the stored one
    by ``2 r_i eps d_i`` (:func:`_degree_rounding`), which can only lower tau by as
    much; it is subtracted too.  The final division and subtraction each round by
    ``u`` relatively; ``(1 - 2 eps)`` (or ``1 + 2 eps`` for a negative result) absorbs them.
    Each row is judged on its own magnitudes (not the matrix's largest entry).
    """
    Bw = B @ w
    absBw = abs(B) @ w
    k = np.diff(B.indptr).astype(float)
    slack = (k + 3.0) * EPS * absBw + _degree_rounding(roundings) * diag * w
    low = float(np.min((Bw - slack) / w))
    return low * (1.0 - 2.0 * EPS) if low > 0 else low * (1.0 + 2.0 * EPS)


def _tau_estimate(B: sp.csr_array) -> float:
    """The least real part of eig(B): dense up to ``SMALL_BLOCK`` agents, else ARPACK shift-invert at 0.

    For a Z-matrix tau is also the eigenvalue of least modulus (``|lambda| >= s - |mu|
    >= tau``), so the eigenvalue nearest 0 is the one wanted.  An estimate only; if
    ARPACK fails, dense up to ``DENSE_LIMIT``.
    """
    m = B.shape[0]
    if m <= SMALL_BLOCK:
        return float(np.linalg.eigvals(B.toarray()).real.min())
    try:
        val = spla.eigs(sp.csc_array(B), k=1, sigma=0.0, which="LM", return_eigenvectors=False)
        return float(val.real.min())
    except (RuntimeError, ValueError, spla.ArpackError):
        if m > DENSE_LIMIT:
            raise
        return float(np.linalg.eigvals(B.toarray()).real.min())


def positive_solution(B: sp.csr_array, a: float) -> np.ndarray | None:
    """``w = (B - a I)^-1 1`` (dense for small blocks, sparse LU otherwise), or None if singular."""
    m = B.shape[0]
    try:
        if m <= SMALL_BLOCK:
            w = np.linalg.solve(B.toarray() - a * np.eye(m), np.ones(m))
        else:
            w = spla.splu(sp.csc_array(B - a * sp.identity(m, format="csr"))).solve(np.ones(m))
    except (RuntimeError, np.linalg.LinAlgError):  # exactly singular at this shift
        return None
    return w if np.all(np.isfinite(w)) and np.all(w > 0) else None


def _mmatrix_bound(B: sp.csr_array, diag: np.ndarray, roundings: np.ndarray) -> tuple[float, str, float, str]:
    """Certified tau(B) for a Z-matrix block: (bound, note, the estimate of tau, how it was bounded)."""
    m = B.shape[0]
    fallback = _collatz_wielandt(B, np.ones(m), diag, roundings)  # w = 1: the least row sum
    rows = (f"the least row sum less its rounding ({fallback:.3g}; a row sum is the weight the row "
            "receives from upstream)")
    try:
        tau = _tau_estimate(B)
    except (RuntimeError, ValueError, np.linalg.LinAlgError, spla.ArpackError) as exc:
        return fallback, f"no tau estimate ({type(exc).__name__}); least row sum", np.nan, rows
    delta = max(BACKOFF_START * abs(tau), BACKOFF_START * np.sqrt(EPS) * float(spla.norm(B)))
    first = tau - delta
    for _ in range(BACKOFF_STEPS):
        w = positive_solution(B, tau - delta)
        if w is not None:
            cw = _collatz_wielandt(B, w, diag, roundings)
            how = (f"the Collatz-Wielandt bound min_i (B w)_i / w_i with w = (B - a I)^-1 1, a = {tau - delta:.3g}, "
                   f"less the rounding of B w (relative to |B| w, with weights up to {float(abs(B).max()):.3g}), "
                   f"is {cw:.3g}")
            return max(fallback, cw), "", tau, how if cw >= fallback else rows
        delta *= BACKOFF_FACTOR
    return fallback, "no positive vector near tau; least row sum", tau, \
        f"no w = (B - a I)^-1 1 was positive for a from {first:.3g} " \
        f"down to {tau - delta / BACKOFF_FACTOR:.3g}, and {rows}"


def _source_bound(mat, rows: _Rows, idx: np.ndarray, Lc: sp.csr_array,
                  at: float | None = None) -> tuple[float, str, str, float, str]:
    """Certified lower bound on the nonzero eigenvalues of the source block ``Lc`` (agents ``idx``):
    (bound, kind, why-not, the computed least real part, how it was bounded).

    Symmetric: ``eigvalsh`` and Weyl up to ``DENSE_LIMIT`` agents, a Cholesky proof above
    (:func:`factorised.symmetric_floor`).  Otherwise the grounded block's one Schur form
    (:func:`factorised.source_block`): its certified discs when they exist and keep off
    the imaginary axis, else a Lyapunov matrix at shifts backing off from the computed
    least real part (docs/maths.md, M20).  ``at`` given: the Lyapunov matrix is tried at
    that shift only (the re-check of a stored bound does not repeat the design's search).
    """
    m = Lc.shape[0]
    if m == 1:
        return np.inf, "", "", np.nan, ""
    diag_err = float(rows.err[idx].max(initial=0.0))
    if exactly_symmetric(Lc):
        if m > SYMMETRIC_LIMIT:
            return _too_large(m, SYMMETRIC_LIMIT, "undirected")
        if m > DENSE_LIMIT:
            low, est, how = symmetric_floor(mat, rows.csr, idx, rows.err, (BACKOFF_START, BACKOFF_FACTOR, BACKOFF_STEPS))
            if low == -np.inf:
                return low, "", f"no Cholesky proof for the source component ({m} agents)", est, how
            return low, "symmetric (Cholesky)", "", est, how
        # Symmetric: lambda_2 moves by <= eig_rounding (eigensolver) + diag_err (stored vs exact
        # diagonal) by Weyl's inequality.
        dense = Lc.toarray()
        lam = sla.eigvalsh(dense)
        low = float(lam[1]) - eig_rounding(dense) - diag_err
        return low, "symmetric (eigvalsh + Weyl)", "", float(lam[1]), \
            (f"lambda_2 less the symmetric eigensolver's rounding bound 16 n eps ||L_c||_F = {eig_rounding(dense):.3g} "
             f"(weights up to {float(abs(dense).max()):.3g}) and the degree rounding {diag_err:.3g} is {low:.3g}")
    if m > CERTIFIED_LIMIT:
        return _too_large(m, CERTIFIED_LIMIT, "directed")
    block = source_block(mat, rows.csr, idx, rows.err)
    tau = float(block.eigenvalues.real.min())
    centers, radii, certified, _ = block.discs()
    if certified:
        low = float(np.nextafter(centers.real - radii, -np.inf).min())
        if low > 0:
            return low, "certified discs", "", tau, \
                (f"the least real part over certified discs around each eigenvalue of its grounded block (one Schur "
                 f"form; radii up to {float(radii.max()):.3g}) is {low:.3g}")
    why = "a Lyapunov matrix of the grounded block, from its one Schur form, proven by two Cholesky factorisations"
    if at is not None:
        if block.lyapunov_holds(at):
            return float(at), "Lyapunov certificate", "", tau, f"{why} proves Re(lambda) > {at:.3g} (the stored bound)"
        return -np.inf, "", f"no Lyapunov certificate at the stored bound {at:.6g} for the source component", tau, \
            f"no Lyapunov matrix of its grounded block proves Re(lambda) > {at:.6g}, the stored bound"
    delta = max(BACKOFF_START * abs(tau), BACKOFF_START * np.sqrt(EPS) * block._frobenius())
    if not certified:  # numerically singular eigenvectors: a shift within 1e-6 cannot be proven
        delta = max(delta, NON_NORMAL_START * abs(tau))
    first = tau - delta
    for _ in range(BACKOFF_STEPS):
        a = tau - delta
        proven, need = block.lyapunov_test(a)
        if proven:
            return a, "Lyapunov certificate", "", tau, \
                f"the strongest bound tried that {why} proves is Re(lambda) > {a:.3g}"
        # X solves the equation with right side I, so S_X is about I and the test fails when the
        # rounding allowance passes 1; that allowance grows like ||X||, about 1 / (tau - a):
        # back off at once by as much (a speed choice; every shift is proven or refused)
        delta *= max(BACKOFF_FACTOR, 4.0 * need) if np.isfinite(need) else BACKOFF_FACTOR
    return -np.inf, "", f"no Lyapunov certificate for the source component ({m} agents)", tau, \
        (f"no Lyapunov matrix of its grounded block proves Re(lambda) > a for any a from {first:.3g} down to "
         f"{tau - delta / BACKOFF_FACTOR:.3g}")


def _too_large(m: int, limit: int, kind: str) -> tuple[float, str, str, float, str]:
    text = (f"the source component has {m:,} agents, above the limit {limit:,} of certified spectra of "
            f"{kind} components (one dense factorisation each)")
    return -np.inf, "", text, np.nan, text


def nonzero_eigenvalues(lap) -> tuple[np.ndarray, str]:
    """The eigenvalues of a digraph's L other than its zero one, component by component: ``(values,
    "")``, or ``(empty, why)`` when a component is above ``CERTIFIED_LIMIT`` agents.

    Numeric (the computed eigenvalues): a singleton's is its diagonal entry, a source
    component's are those of its grounded block, every other component's those of its
    diagonal block, each from the one factorisation the certified bounds reuse
    (:mod:`cdr_design.synthesis.factorised`).  Expects one source component (Assumption 3,
    checked combinatorially first); with more, the others' zero eigenvalues are kept.
    """
    rows = _rows(lap)
    labels = rows.labels
    counts = np.bincount(labels)
    order = np.argsort(labels, kind="stable")
    starts = np.concatenate(([0], np.cumsum(counts)))
    source = ~rows.fed
    if source.sum() != 1:
        source[:] = False
    vals = [rows.diag[(counts[labels] == 1) & ~source[labels]].astype(complex)]
    for k in np.flatnonzero(counts > 1):
        idx = order[starts[k]:starts[k + 1]]
        if idx.size > CERTIFIED_LIMIT:
            return np.zeros(0, complex), (f"its strongly connected component of agent {int(idx[0]) + 1} has "
                                          f"{idx.size:,} agents, above the limit {CERTIFIED_LIMIT:,} of certified "
                                          "spectra (one dense factorisation per component)")
        if source[k]:
            vals.append(source_block(lap, rows.csr, idx, rows.err).eigenvalues)
        elif idx.size <= SMALL_BLOCK:
            vals.append(np.linalg.eigvals(sp.csr_array(rows.csr[idx][:, idx]).toarray()))
        else:
            vals.append(component_block(lap, rows.csr, idx, rows.err).eigenvalues)
    return np.concatenate(vals), ""


def _thousands(k: int) -> str:
    return f"{k:,}"


def _bound(mat, leaderless: bool, at: float | None = None) -> SpectralBound:
    try:
        rows = _rows(mat)
    except ValueError as exc:
        return SpectralBound(-np.inf, "none", 0, 0, False, str(exc))
    labels, csr, diag, rnd = rows.labels, rows.csr, rows.diag, rows.roundings
    n = labels.size
    if n == 0:
        return SpectralBound(np.inf, "empty matrix", 0, 0, True)
    counts = np.bincount(labels)
    ncomp = counts.size
    source = ~rows.fed if leaderless else np.zeros(ncomp, dtype=bool)
    if leaderless and source.sum() != 1:
        return SpectralBound(-np.inf, "components", ncomp, int(counts.max()), False,
                             f"{int(source.sum())} source components: L has a "
                             f"{int(source.sum())}-fold zero eigenvalue (Assumption 3 fails)")

    # Singletons (not the source): the diagonal entry, less the rounding of the degree sum.
    singleton = (counts[labels] == 1) & ~source[labels]
    single_low = diag[singleton] * (1.0 - _degree_rounding(rnd[singleton]))
    lower = float(single_low.min()) if single_low.size else np.inf
    notes = [f"{_thousands(int(singleton.sum()))} singletons (exact diagonal)"] if singleton.any() else []
    limiting = None
    if single_low.size:
        row = int(np.flatnonzero(singleton)[int(np.argmin(single_low))])
        limiting = ComponentNote(row, 1, "a singleton", float(diag[row]), lower,
                                 f"its eigenvalue is its diagonal entry (the weight it receives), less the "
                                 f"rounding of that sum: {lower:.3g}")

    order = np.argsort(labels, kind="stable")
    starts = np.concatenate(([0], np.cumsum(counts)))
    todo = np.flatnonzero((counts > 1) | source)
    permuted = sp.csr_array(csr[order][:, order]) if todo.size else csr  # components contiguous
    kinds: dict[str, list[int]] = {}
    why = []
    for k in todo:
        idx = order[starts[k]:starts[k + 1]]
        block = sp.csr_array(permuted[starts[k]:starts[k + 1], starts[k]:starts[k + 1]])
        if source[k]:
            low, kind, whynot, estimate, how = _source_bound(mat, rows, idx, block, at)
            note = ComponentNote(int(idx.min()), idx.size, "the source component of L", estimate, low, how)
            if whynot:
                why.append(whynot)
                if lower > -np.inf:  # the first component that could not be certified
                    limiting = note
                lower = -np.inf
                continue
            if not kind:
                continue  # a singleton source: only the zero eigenvalue
            kind = f"source, {kind}"
        else:
            low, whynot, estimate, how = _mmatrix_bound(block, diag[idx], rnd[idx])
            note = ComponentNote(int(idx.min()), idx.size, "a Z-matrix block", estimate, low, how)
            kind = "M-matrix certificate" if not whynot else f"M-matrix, {whynot}"
        kinds.setdefault(kind, []).append(idx.size)
        if low < lower:
            limiting = note
        lower = min(lower, low)
    for kind, sizes in kinds.items():
        size = f"size {sizes[0]}" if min(sizes) == max(sizes) else f"sizes {min(sizes)}..{max(sizes)}"
        notes.append(f"{_thousands(len(sizes))} of {size} ({kind})")
    method = "components: " + ", ".join(notes) if notes else "components: none"
    certified = not why
    return SpectralBound(lower if certified else -np.inf, method, ncomp, int(counts.max()), certified,
                         "; ".join(why), limiting)


def follower_bound(lbar) -> SpectralBound:
    """Certified ``min Re eig(Lbar)`` from below (leader-follower; docs/maths.md, M6 (a)).

    Every component is a Z-matrix block; singletons are their diagonal entries.
    """
    return _bound(lbar, leaderless=False)


def laplacian_bound(lap, at: float | None = None) -> SpectralBound:
    """Certified lower bound on the real parts of the nonzero eigenvalues of L (leaderless; M6 (a)).

    Not certified when L has other than one source component, or when the source
    component is above the limits of certified spectra.  ``at`` given (a re-check of a
    stored bound): the source component is proven at that value, not searched.
    """
    return _bound(lap, leaderless=True, at=at)
