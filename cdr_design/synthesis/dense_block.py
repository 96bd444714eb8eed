"""One large strongly connected component, factorised once: every bound of it from one real Schur form.

docs/maths.md, M20.  The block is ``B = S - u l^T`` (``S`` sparse: a component of L or
Lbar, or the grounded block of the source component, ``S = L_g``, ``u = 1``, ``l`` the
first row), stored exactly apart from its diagonal, which differs from the exact degree
sums by at most ``err_i`` in row i.  One dense real Schur form ``B = U T U^T`` is computed
(:class:`DenseBlock`), and then:

* **eigenvalues** (numeric): the diagonal blocks of T;
* **a certified lower bound on Re(lambda)** (:meth:`DenseBlock.lower`): a Lyapunov matrix
  ``X = U Xt U^T``, ``Xt`` solving ``(T - aI)^T Xt + Xt (T - aI) = I`` on the triangular
  form (:func:`lyapunov_quasi`, gemm-rich), proven by two Cholesky factorisations
  (:func:`cdr_design.rules.cholesky_above`): ``X > 0`` and ``X (B - aI) + (B - aI)^T X``
  positive definite beyond the rounding of forming it, for the exact matrix.  Any
  symmetric X will do, so nothing about the Schur form needs to be accurate;
* **certified discs around every eigenvalue** (:meth:`DenseBlock.discs`): eigenvectors of
  the complex Schur form by blocked back-substitution, then Gershgorin's theorem for
  ``V^-1 B V = Lambda + F`` with ``|F|`` bounded row by row from the residual ``B V - V
  Lambda`` (computed from the sparse S, with its rounding) and a numerical inverse of V
  (the ``I - Y V`` argument of :func:`cdr_design.synthesis.enclosure.bauer_fike`).  Each
  eigenvalue gets its own radius, so one ill-conditioned pair does not widen the others;
  when V is numerically singular (a defective or strongly non-normal block) the discs
  are not certified and the caller falls back to Gershgorin's discs of B.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla
import scipy.linalg.lapack as lapack
import scipy.sparse as sp

from cdr_design.rules import EPS, cholesky_above, dot_rounding, rounded_up
from cdr_design.threads import all_blas_threads, one_blas_thread

__all__ = ["DenseBlock", "lyapunov_quasi", "BASE_BLOCK"]

#: Sylvester and Lyapunov subproblems up to this order go to LAPACK's ``dtrsyl``; larger
#: ones are split (the splitting turns the work into matrix products).  Speed only.
BASE_BLOCK = 64
#: Blocks from this order up run their dense work on every core (``threads.all_blas_threads``):
#: products and factorisations of order in the thousands, where threads pay.  Speed only.
THREADED_FROM = 256


def _threads(m: int):
    return all_blas_threads() if m >= THREADED_FROM else one_blas_thread()


def _split(T: np.ndarray) -> int:
    """A split point of a quasi-triangular T that does not cut a 2 x 2 block."""
    k = T.shape[0] // 2
    return k + 1 if T[k, k - 1] != 0 else k


def _sylvester(A: np.ndarray, B: np.ndarray, C: np.ndarray) -> np.ndarray | None:
    """``A^T Y + Y B = C`` for quasi-upper-triangular A, B (None when LAPACK scales or perturbs)."""
    p, q = A.shape[0], B.shape[0]
    if p <= BASE_BLOCK and q <= BASE_BLOCK:
        Y, scale, info = lapack.dtrsyl(A, B, C, trana="T", tranb="N", isgn=1)
        return Y if info == 0 and scale == 1.0 else None
    if p >= q:
        k = _split(A)
        top = _sylvester(A[:k, :k], B, C[:k])
        if top is None:
            return None
        bottom = _sylvester(A[k:, k:], B, C[k:] - A[:k, k:].T @ top)
        return None if bottom is None else np.vstack((top, bottom))
    k = _split(B)
    left = _sylvester(A, B[:k, :k], C[:, :k])
    if left is None:
        return None
    right = _sylvester(A, B[k:, k:], C[:, k:] - left @ B[:k, k:])
    return None if right is None else np.hstack((left, right))


def lyapunov_quasi(T: np.ndarray, C: np.ndarray) -> np.ndarray | None:
    """``T^T X + X T = C`` for a quasi-upper-triangular T and symmetric C, by recursive blocking.

    With ``T = [[T11, T12], [0, T22]]``: ``T11^T X11 + X11 T11 = C11``, then the Sylvester
    equation ``T11^T X12 + X12 T22 = C12 - X11 T12``, then ``T22^T X22 + X22 T22 = C22 -
    T12^T X12 - X12^T T12``.  None when a LAPACK subproblem had to scale or perturb (near
    singular).  Accuracy does not matter to the callers, which verify what they get.
    """
    n = T.shape[0]
    if n <= BASE_BLOCK:
        X, scale, info = lapack.dtrsyl(T, T, C, trana="T", tranb="N", isgn=1)
        return X if info == 0 and scale == 1.0 else None
    k = _split(T)
    T11, T12, T22 = T[:k, :k], T[:k, k:], T[k:, k:]
    X11 = lyapunov_quasi(T11, C[:k, :k])
    if X11 is None:
        return None
    X12 = _sylvester(T11, T22, C[:k, k:] - X11 @ T12)
    if X12 is None:
        return None
    corr = T12.T @ X12
    X22 = lyapunov_quasi(T22, C[k:, k:] - corr - corr.T)
    if X22 is None:
        return None
    return np.block([[X11, X12], [X12.T, X22]])


def _quasi_eigenvalues(T: np.ndarray) -> np.ndarray:
    """The eigenvalues of a real quasi-triangular T (1 x 1 and standardised 2 x 2 blocks)."""
    n = T.shape[0]
    out = np.diag(T).astype(complex)
    sub = np.flatnonzero(np.diag(T, -1) != 0)
    for k in sub:
        out[k:k + 2] = np.linalg.eigvals(T[k:k + 2, k:k + 2])
    return out[:n]


def _eigenvectors(Tc: np.ndarray, block: int = 64) -> np.ndarray | None:
    """Unit upper triangular W with ``Tc W = W diag(Tc)`` (Tc complex upper triangular), by
    back-substitution, the rows in blocks (a matrix product per block); None once an entry
    passes ``1 / (n eps)`` (or overflows): V would then be too ill-conditioned to certify."""
    n = Tc.shape[0]
    lam = np.diag(Tc).copy()
    tiny = EPS * max(float(np.abs(Tc).max(initial=0.0)), np.finfo(float).tiny)
    W = np.eye(n, dtype=complex)
    with np.errstate(all="ignore"):
        for i1 in range(n, 0, -block):
            i0 = max(0, i1 - block)
            G = Tc[i0:i1, i1:] @ W[i1:, i0:] if i1 < n else np.zeros((i1 - i0, n - i0), complex)
            for i in range(i1 - 1, i0 - 1, -1):
                j = i + 1
                if j >= n:
                    continue
                acc = Tc[i, j:i1] @ W[j:i1, j:] + G[i - i0, j - i0:]
                d = Tc[i, i] - lam[j:]
                d = np.where(np.abs(d) < tiny, tiny, d)
                W[i, j:] = -acc / d
            # an entry past 1 / (n eps) makes cond(V) too large to certify (see discs): stop early
            if not float(np.abs(W[i0:i1]).max()) * n * EPS < 1.0:
                return None
    return W


class DenseBlock:
    """``B = S - u l^T`` with one dense real Schur form (module docstring).

    Parameters
    ----------
    S : sparse (m, m)
    u, l : ndarray (m,) or None
        The rank-one part (the grounded source block); None for none.
    err : ndarray (m,)
        Per row, a bound on ``|B_exact - B|`` (diagonal: the rounding of the degree sums).
    """

    def __init__(self, S, u=None, l=None, err=None):
        self.S = sp.csr_array(S, dtype=float)
        m = self.S.shape[0]
        self.m = m
        self.u = None if u is None else np.asarray(u, dtype=float)
        self.l = None if l is None else np.asarray(l, dtype=float)
        self.err = np.zeros(m) if err is None else np.asarray(err, dtype=float)
        dense = self.S.toarray()
        if self.u is not None:
            dense -= np.outer(self.u, self.l)
        with _threads(m):
            self.T, self.U = sla.schur(dense, output="real", overwrite_a=True, check_finite=False)
        self.eigenvalues = _quasi_eigenvalues(self.T)
        self._discs = None

    # --------------------------------------------------------------- products with B

    def _times(self, V: np.ndarray) -> np.ndarray:
        """``B V`` from the sparse S and the rank-one part."""
        out = self.S @ V
        if self.u is not None:
            out -= np.outer(self.u, self.l @ V)
        return out

    def _terms(self) -> int:
        """The most products summed in an entry of ``B V`` (or ``X B``), plus the two
        operations that follow (a subtraction, a shift)."""
        k = int(np.diff(self.S.indptr).max(initial=0)) + 2
        return k + (int(np.count_nonzero(self.l)) + 1 if self.u is not None else 0)

    def _abs_times(self, x: np.ndarray) -> np.ndarray:
        """``|B|_majorant x`` for ``x >= 0``: ``|S| x + |u| (|l| . x)``."""
        out = abs(self.S) @ x
        if self.u is not None:
            out = out + np.abs(self.u) * float(np.abs(self.l) @ x)
        return out

    def _frobenius(self, sparse_only: bool = False) -> float:
        """An upper bound on ``||B||_F``: ``||S||_F + ||u|| ||l||`` (``||S||_F`` alone with ``sparse_only``)."""
        f = float(np.sqrt((self.S.data ** 2).sum()))
        if self.u is not None and not sparse_only:
            f += float(np.linalg.norm(self.u) * np.linalg.norm(self.l))
        return rounded_up(f, self.m + 4)

    # -------------------------------------------------------------- Lyapunov bound

    def lyapunov_holds(self, a: float) -> bool:
        """See :meth:`lyapunov_test`."""
        return self.lyapunov_test(a)[0]

    def lyapunov_test(self, a: float) -> tuple[bool, float]:
        """``(proven, need)``: :meth:`_lyapunov_holds` (on every core for a large block) and the
        rounding allowance it had to beat (``inf`` when X was not positive definite)."""
        with _threads(self.m):
            return self._lyapunov_holds(a)

    def _lyapunov_holds(self, a: float) -> tuple[bool, float]:
        """True when a Lyapunov matrix proves ``Re(lambda) > a`` for every eigenvalue of the exact B.

        ``X = U Xt U^T`` (symmetrised; any symmetric X would do) with ``Xt`` from
        :func:`lyapunov_quasi`.  Proven: ``X > 0`` and ``S_X = X (B - aI) + (B - aI)^T X >
        need``, each by :func:`rules.cholesky_above`; ``need = 2 (dot_rounding(k_c) ||X||_F
        (||S||_F + |a| sqrt m) + dot_rounding(m + 3) ||X||_F ||u|| ||l||) + 2 ||X||_2 max_i
        err_i`` covers the rounding of the product ``X S - a X - (X u) l^T`` (``k_c`` the most
        entries in a column of S, plus the shift and the subtractions; ``X u`` a dense sum of
        m products; each term entrywise ``|X| |.|``, whose Frobenius norm is at most the
        product of the two) and the distance to the exact B (``||X E + E X||_2 <= 2 ||X||_2
        ||E||_2``, E diagonal).  Then for an
        eigenpair of the exact B, ``2 Re(lambda - a) v^* X v = v^* S_exact v > 0``.
        """
        m, a = self.m, float(a)
        Xt = lyapunov_quasi(self.T - a * np.eye(m), np.eye(m))
        if Xt is None:
            return False, np.inf
        X = self.U @ Xt @ self.U.T
        X = (X + X.T) / 2.0
        if not np.all(np.isfinite(X)) or not cholesky_above(X, 0.0).holds:
            return False, np.inf
        P = (self.S.T @ X).T - a * X   # X S - a X (X symmetric)
        if self.u is not None:
            P -= np.outer(X @ self.u, self.l)
        Sx = P + P.T
        xf = rounded_up(float(np.linalg.norm(X, "fro")), m + 2)
        x2 = rounded_up(min(xf, float(np.abs(X).sum(axis=0).max())), m + 2)
        # X S sums over a column of S's entries; the shift adds one product and a subtraction
        kc = int(np.bincount(self.S.indices, minlength=m).max(initial=0)) + 4
        sparse = dot_rounding(kc) * xf * rounded_up(self._frobenius(sparse_only=True) + abs(a) * np.sqrt(m), 4)
        rank_one = 0.0
        if self.u is not None:  # (X u) l^T: a dense sum of m products, then one more product
            rank_one = dot_rounding(m + 3) * xf * rounded_up(float(np.linalg.norm(self.u) * np.linalg.norm(self.l)), 6)
        need = rounded_up(2.0 * (sparse + rank_one) + 2.0 * x2 * float(self.err.max(initial=0.0)), 6)
        return cholesky_above(Sx, need).holds, need

    # ------------------------------------------------------------------- the discs

    def discs(self) -> tuple[np.ndarray, np.ndarray, bool, str]:
        """See :meth:`_discs_now` (computed once, on every core for a large block)."""
        if self._discs is None:
            with _threads(self.m):
                self._discs = self._discs_now()
        return self._discs

    def _discs_now(self) -> tuple[np.ndarray, np.ndarray, bool, str]:
        """``(centers, radii, certified, why)``: discs whose union contains every eigenvalue of the exact B.

        With ``Lambda = diag(centers)`` (exact floats) and V the computed eigenvectors, ``G
        = B_exact V - V Lambda`` has row sums ``|G| 1 <= h``: the computed residual's, its
        rounding ``dot_rounding(k) (|B| |V| 1 + |V| |lambda|)``, and ``err_i ||V||_inf`` for
        the diagonal's distance to the exact one.  Y is a numerical inverse and ``C = I -
        Y V``, with ``|C| 1 <= |fl(C)| 1 + dot_rounding(m + 1) |Y| |V| 1 =: c`` and ``delta =
        max c < 1``.  Then ``V^-1 = (I - C)^-1 Y`` and ``F = V^-1 G`` has ``|F| 1 <= g + c
        max(g) / (1 - delta)``, ``g = |Y| h`` (the Neumann series of ``(I - C)^-1``), and
        every eigenvalue of ``Lambda + F`` is in some Gershgorin disc ``|z - lambda_j| <=
        (|F| 1)_j``.  Not certified (empty arrays) when V is too ill-conditioned for that
        (the back-substitution passes ``1 / (m eps)``, or ``delta >= 1``).
        """
        m = self.m
        Tc, Uc = sla.rsf2csf(self.T, self.U, check_finite=False)
        # rsf2csf's rotations may round away a tiny imaginary part of a 2 x 2 block (a nearly
        # defective pair): the diagonal becomes the eigenvalues of the real blocks, matched by the
        # sign of the imaginary part.  Any Lambda is sound below; this one keeps the pair apart.
        lam = np.diag(Tc).copy()
        for k in np.flatnonzero(np.diag(self.T, -1) != 0):
            pair = self.eigenvalues[k:k + 2]
            if (lam[k].imag >= lam[k + 1].imag) != (pair[0].imag >= pair[1].imag):
                pair = pair[::-1]
            lam[k:k + 2] = pair
        Tc[np.diag_indices(m)] = lam
        W = _eigenvectors(Tc)
        fail = (np.zeros(0, complex), np.zeros(0), False)
        if W is None:
            return (*fail, "its eigenvectors grow past 1 / (m eps) in back-substitution (a strongly "
                           "non-normal or defective component)")
        # W D (D normalising the columns) has (W D)^-1_jj = ||w_j||, so cond(V) >= max_j ||w_j||:
        # past 1 / (m eps) the inverse below cannot be certified, and is not attempted.
        norms = np.linalg.norm(W, axis=0)
        if float(norms.max()) * m * EPS >= 1.0:
            return (*fail, f"its eigenvectors have condition number at least {float(norms.max()):.3g} "
                           "(a defective or strongly non-normal component)")
        # Y, a numerical inverse of V = Uc W D^-1: D W^-1 Uc^H (W unit upper triangular).  Only
        # its product with V below is trusted, so how it was formed does not matter.
        Winv, info = lapack.ztrtri(W, lower=0, unitdiag=1)
        if info != 0 or not np.all(np.isfinite(Winv)):
            return (*fail, "its eigenvector matrix is singular (a defective component)")
        Winv *= norms[:, None]
        kappa = float(np.abs(Winv).sum(axis=1).max()) * float((np.abs(W) / norms[None, :]).sum(axis=1).max())
        if not kappa * m * EPS < 1.0:  # an estimate of cond(V) (Uc is unitary): only to skip what cannot certify
            return (*fail, f"its eigenvector matrix is numerically singular (condition number about {kappa:.3g}: "
                           "a defective or strongly non-normal component)")
        V = (Uc @ W) / norms[None, :]
        Y = Winv @ Uc.conj().T
        absV, absY = np.abs(V), np.abs(Y)
        absV1 = rounded_up(absV.sum(axis=1), m + 1)
        res = self._times(V) - V * lam[None, :]
        bound = self._abs_times(absV1) + absV @ np.abs(lam)
        h = rounded_up(np.abs(res).sum(axis=1) + rounded_up(dot_rounding(self._terms()) * bound, 3), m + 2)
        h = rounded_up(h + self.err * float(absV1.max()), 2)
        C = np.eye(m) - Y @ V
        c = rounded_up(np.abs(C).sum(axis=1) + dot_rounding(m + 1) * (absY @ absV1), m + 3)
        delta = float(c.max())
        if not (np.isfinite(delta) and delta < 1.0):
            return (*fail, f"its eigenvector matrix is numerically singular (||I - Y V||_inf bound "
                           f"{delta:.3g} >= 1: a defective or strongly non-normal component)")
        g = rounded_up(absY @ h, m + 1)
        radii = rounded_up(g + c * rounded_up(float(g.max()) / (1.0 - delta), 3), 2)
        if not np.all(np.isfinite(radii)):
            return (*fail, "its eigenvector residuals are not finite")
        return lam, radii, True, ""
