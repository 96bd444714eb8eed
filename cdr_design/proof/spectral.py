"""Exact lower bounds on the real parts of the eigenvalues of Lbar (or the nonzero ones of L).

docs/maths.md, M6 (a): in the order of its strongly connected components the matrix
is block lower triangular, so its eigenvalues are those of the diagonal blocks.  The
components are combinatorial (the pattern of the exact matrix), so the reduction is
exact.  ``Re(lambda) >= a`` is then decided block by block, every decision in exact
rationals (a float only suggests the witness vector or matrix):

* **singleton** component: the eigenvalue is the exact diagonal (an exact degree sum);
  ``d_i < a`` refutes the claim, since ``d_i`` is itself an eigenvalue.
* **non-source** block ``B`` (a Z-matrix, ``B = s I - N`` with ``N >= 0``): the least real
  part of its eigenvalues is ``tau(B) = s - rho(N)``, itself a real eigenvalue.  For any
  rational ``w > 0``, Collatz-Wielandt gives ``min_i (Bw)_i / w_i <= tau(B) <= max_i
  (Bw)_i / w_i``.  ``(Bw)_i >= a w_i`` for every i proves the claim (w from a float solve
  of ``(B - a I) w = 1``); ``(Bw)_i < a w_i`` for every i refutes it (w the float Perron
  vector).  O(nnz) per block.
* **source** block of L (leaderless): its nonzero eigenvalues are those of the exact
  grounded reduction ``R_ij = l_ij - l_1j`` (``i, j >= 2``; ``V = [1, e_2, ...]`` is an exact
  similarity).  A rational symmetric ``X > 0`` with ``X (R - aI) + (R - aI)' X > 0`` proves
  ``Re(lambda) > a`` (for an eigenpair, ``2 Re(lambda - a) v^*Xv > 0``); X comes from a float
  Lyapunov solve.  A refutation: ``(a - delta) I - R`` is not Hurwitz (Lienard-Chipart,
  exact) for some rational ``delta > 0``, so some eigenvalue has ``Re <= a - delta < a``.
  Dense, so only up to :data:`SOURCE_CAP` agents.
"""

from __future__ import annotations

import warnings

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.csgraph as csg
from flint import fmpq, fmpq_mat

from cdr_design.synthesis.spectrum import positive_solution
from cdr_design.proof.linalg import hurwitz, positive_definite, q, shifted, show
from cdr_design.proof.outcome import ProofOutcome

__all__ = ["Components", "components", "Bound", "prove_lower", "block_matrix", "grounded", "SOURCE_CAP",
           "DENSE_WITNESS"]

#: The largest source component (agents) whose grounded reduction gets a dense exact
#: Lyapunov certificate (a charpoly of order m - 1; cost, not soundness).
SOURCE_CAP = 61
#: Non-source blocks up to this order may get a dense float eigenvector (a witness only)
#: when the first solve (:func:`design.spectrum.positive_solution`) does not decide.
DENSE_WITNESS = 400


@dataclass(frozen=True)
class Components:
    """The strongly connected components of an exact matrix given by rows ({col: value})."""

    rows: list
    labels: np.ndarray
    members: list          # component -> sorted row indices
    source: list           # component -> receives nothing from outside (leaderless only)
    z_matrix: bool         # every off-diagonal entry <= 0 exactly
    leaderless: bool       # L (the source's zero eigenvalue is excluded), not Lbar

    @property
    def singletons(self) -> list[int]:
        return [k for k, m in enumerate(self.members) if len(m) == 1]


def components(rows: list[dict], leaderless: bool) -> Components:
    """The components of the pattern of ``rows`` (nonzero off-diagonal entries; row = receiver)."""
    n = len(rows)
    r, c = [], []
    z = True
    for i, row in enumerate(rows):
        for j, v in row.items():
            if j != i and v != 0:
                r.append(i)
                c.append(j)
                z = z and v < 0
    pattern = sp.csr_array((np.ones(len(r)), (np.asarray(r, int), np.asarray(c, int))), shape=(n, n))
    ncomp, labels = csg.connected_components(pattern, directed=True, connection="strong")
    members: list[list[int]] = [[] for _ in range(ncomp)]
    for i, k in enumerate(labels):
        members[k].append(i)
    fed = [False] * ncomp
    for i, j in zip(r, c):
        if labels[i] != labels[j]:
            fed[labels[i]] = True
    source = [leaderless and not f for f in fed]
    return Components(rows, labels, members, source, z, leaderless)


def block_matrix(rows: list[dict], idx: list[int]) -> fmpq_mat:
    """The exact principal submatrix of ``rows`` on ``idx`` (dense)."""
    pos = {a: k for k, a in enumerate(idx)}
    out = fmpq_mat(len(idx), len(idx))
    for k, a in enumerate(idx):
        for j, v in rows[a].items():
            if j in pos:
                out[k, pos[j]] = v
    return out


def grounded(block: fmpq_mat) -> fmpq_mat:
    """``R_ij = l_ij - l_1j`` (i, j >= 2): the nonzero eigenvalues of a source block (exact)."""
    m = block.nrows()
    out = fmpq_mat(m - 1, m - 1)
    for i in range(1, m):
        for j in range(1, m):
            out[i - 1, j - 1] = block[i, j] - block[0, j]
    return out


def to_float(M: fmpq_mat) -> np.ndarray:
    return np.array([[float(M[i, j]) for j in range(M.ncols())] for i in range(M.nrows())], dtype=float)


@dataclass(frozen=True)
class Bound:
    """The verdict on ``Re(lambda) >= a`` for every eigenvalue considered, and why."""

    outcome: ProofOutcome
    detail: str


def _sub_rows(rows: list[dict], idx: list[int]) -> list[dict]:
    pos = {a: k for k, a in enumerate(idx)}
    return [{pos[j]: v for j, v in rows[a].items() if j in pos} for a in idx]


def _float_csr(sub: list[dict]) -> sp.csr_array:
    r, c, v = [], [], []
    for i, row in enumerate(sub):
        for j, x in row.items():
            r.append(i)
            c.append(j)
            v.append(float(x))
    m = len(sub)
    return sp.csr_array((np.asarray(v), (np.asarray(r, int), np.asarray(c, int))), shape=(m, m))


def _ratios(sub: list[dict], w: list[fmpq], a: fmpq) -> tuple[bool, bool]:
    """(every (Bw)_i >= a w_i, every (Bw)_i < a w_i), exactly."""
    all_ge, all_lt = True, True
    for i, row in enumerate(sub):
        bw = sum((x * w[j] for j, x in row.items()), fmpq(0))
        t = bw - a * w[i]
        all_ge = all_ge and t >= 0
        all_lt = all_lt and t < 0
    return all_ge, all_lt


def _rational_vector(w: np.ndarray) -> list[fmpq] | None:
    if not np.all(np.isfinite(w)) or not np.all(w > 0):
        return None
    return [q(float(x)) for x in w]


def _mmatrix(sub: list[dict], a: fmpq) -> Bound:
    """Collatz-Wielandt, exactly: prove ``tau(B) >= a`` or refute it (``tau(B) < a``)."""
    Bf = _float_csr(sub)
    m = len(sub)
    af = float(a)
    tau = None
    vec = None
    for attempt in range(2):
        # first w = (B - aI)^-1 1 (O(nnz) with a sparse LU); only if that fails, a float
        # estimate of tau and its Perron vector: a shift between a and tau, or a refutation
        if attempt == 1:
            if m > DENSE_WITNESS:
                break
            try:
                vals, vecs = np.linalg.eig(Bf.toarray())
            except np.linalg.LinAlgError:
                break
            k = int(np.argmin(vals.real))
            tau, vec = float(vals[k].real), np.abs(vecs[:, k].real)
            if not tau > af:
                break
        w = positive_solution(Bf, af if attempt == 0 else (af + tau) / 2.0)
        wq = _rational_vector(w) if w is not None else None
        if wq is not None and _ratios(sub, wq, a)[0]:
            return Bound(ProofOutcome.PROVEN, f"Collatz-Wielandt: (B w)_i >= a w_i exactly for a positive w ({m} agents)")
    if vec is not None:
        wq = _rational_vector(vec)
        if wq is not None and _ratios(sub, wq, a)[1]:
            return Bound(ProofOutcome.REFUTED, f"a component of {m} agents has tau(B) <= max_i (B w)_i / w_i < "
                                          f"{show(a)} exactly (Collatz-Wielandt, w its Perron vector); tau(B) "
                                          "is an eigenvalue")
    return Bound(ProofOutcome.NOT_PROVEN, f"Collatz-Wielandt found no positive vector deciding tau(B) >= {show(a)} "
                                     f"for a component of {m} agents (float estimate {tau})")


def _symmetric_rational(X: np.ndarray) -> fmpq_mat:
    m = X.shape[0]
    out = fmpq_mat(m, m)
    for i in range(m):
        for j in range(i, m):
            out[i, j] = out[j, i] = q(float((X[i, j] + X[j, i]) / 2.0))
    return out


def _source(block: fmpq_mat, a: fmpq) -> Bound:
    """Every eigenvalue of the grounded reduction R has ``Re > a`` (Lyapunov, exact), or a refutation."""
    m = block.nrows()
    if m == 1:
        return Bound(ProofOutcome.PROVEN, "a single source agent (only the zero eigenvalue)")
    if m > SOURCE_CAP:
        return Bound(ProofOutcome.NOT_PROVEN, f"the source component has {m} agents, above the exact dense cap "
                                         f"{SOURCE_CAP}")
    R = grounded(block)
    Rf = to_float(R)
    af = float(a)
    try:
        alpha = float(np.linalg.eigvals(Rf).real.min())
    except np.linalg.LinAlgError:
        alpha = float("nan")  # no estimate: the Lyapunov solves below still run at a itself
    Ra = shifted(R, -a)
    shifts = [af] + ([(af + alpha) / 2.0] if alpha > af else [])
    for shift in shifts:
        try:
            with warnings.catch_warnings():  # a witness only: a near-singular solve just fails the exact test
                warnings.simplefilter("ignore", RuntimeWarning)
                X = sla.solve_continuous_lyapunov((Rf - shift * np.eye(m - 1)).T, np.eye(m - 1))
        except (np.linalg.LinAlgError, ValueError):
            continue
        if not np.all(np.isfinite(X)):
            continue
        Xq = _symmetric_rational(X)
        if not positive_definite(Xq).holds:
            continue
        S = Xq * Ra
        if positive_definite(S + S.transpose()).holds:
            return Bound(ProofOutcome.PROVEN, f"source component of {m} agents: a rational X > 0 with "
                                         "X (R - aI) + (R - aI)' X > 0 exactly (Lyapunov)")
    delta = q((af - alpha) / 2.0) if alpha < af else fmpq(0)  # False for nan: no refutation
    if delta > 0:
        probe = hurwitz(shifted(-R, a - delta), what="(a - delta) I - R")
        if not probe.holds:
            return Bound(ProofOutcome.REFUTED, f"the source component's grounded reduction R has an eigenvalue with "
                                          f"Re <= a - {show(delta)} < a: {probe.detail}")
    return Bound(ProofOutcome.NOT_PROVEN, f"no exact Lyapunov certificate of Re(lambda) > {show(a)} for the source "
                                     f"component of {m} agents (float estimate {alpha:.6g})")


def prove_lower(comps: Components, a: fmpq, what: str) -> Bound:
    """``Re(lambda) >= a`` for every eigenvalue of the matrix (every nonzero one when leaderless)."""
    rows = comps.rows
    sources = sum(comps.source)
    if not comps.z_matrix:
        return Bound(ProofOutcome.NOT_PROVEN, f"{what} has a positive off-diagonal entry (a negative edge weight): "
                                         "not a Z-matrix, the component certificates do not apply")
    if comps.leaderless and sources != 1 and a > 0:
        return Bound(ProofOutcome.REFUTED, f"L has {sources} source components, so 0 is an eigenvalue of "
                                      f"multiplicity {sources}: a nonzero-eigenvalue bound {show(a)} > 0 fails")
    notes = []
    single = [comps.members[k][0] for k in comps.singletons if not comps.source[k]]
    if single:
        least = min(single, key=lambda i: rows[i].get(i, fmpq(0)))
        d = rows[least].get(least, fmpq(0))
        if d < a:
            return Bound(ProofOutcome.REFUTED, f"the singleton component at row {least} has the eigenvalue "
                                          f"{show(d)} (its exact diagonal) < {show(a)}")
        notes.append(f"{len(single):,} singletons (exact diagonal >= a; least {show(d)})")
    counts = {"Collatz-Wielandt": 0, "Lyapunov (source)": 0}
    for k, idx in enumerate(comps.members):
        if comps.source[k]:
            b = _source(block_matrix(rows, idx), a)
            kind = "Lyapunov (source)"
        elif len(idx) > 1:
            b = _mmatrix(_sub_rows(rows, idx), a)
            kind = "Collatz-Wielandt"
        else:
            continue
        if b.outcome is not ProofOutcome.PROVEN:
            return b
        counts[kind] += 1
    notes += [f"{v} {k}" for k, v in counts.items() if v]
    return Bound(ProofOutcome.PROVEN, f"every eigenvalue of {what} has Re >= {show(a)} exactly: " + ", ".join(notes))
