"""The closed-loop operator shared by the three designs: per-agent blocks coupled through a Laplacian.

Every agent ``i`` carries ``q_i = [x_i; w_i; chi_i; z_i]`` (``d = 2(n + s)`` numbers), one
row of the state matrix ``X`` (shape ``(N, d)``).  Each design's closed loop
(``docs/maths.md``, M1, M7, M8) is

``X' = X M' + (Lw (X R')) P'``

with

* ``M`` (d x d) the local block: ``x' = A x + D w - B K chi - B F z``, ``w' = S w``,
  ``chi' = (A - B K) chi``, ``z' = S z``;
* ``R = [I, 0, -I, 0]`` (n x d): ``rho_i = x_i - chi_i``, the only quantity agents exchange;
* ``P = [0; 0; G_x; G_w]`` (d x n): where the exchanged quantity enters (the observers);
* ``Lw`` (N x N) the Laplacian that couples the rows: ``c L`` for the fixed-gain designs
  (:meth:`ClosedLoop.apply`), the gain-weighted ``inc' diag(c_e a_e) inc`` of the adaptive
  design (its right-hand side passes that product itself to :meth:`ClosedLoop.local`).

The fixed-gain coupling ``L kron (c P R)`` is the Kronecker form that the series route
(:mod:`cdr_design.simulation.integrators`) exponentiates without ever assembling it.  In the
leader-follower design the leader's row of ``L`` is zero (it receives from no one), so the
same operator applies: its observer starts at zero and stays zero.

Costs at N = 10,000 (YF-22, d = 12, 30,000 Laplacian entries; best of 20): ``X M'`` 0.06 ms,
``L (X R')`` 0.15 ms, one product with the assembled sparse ``A_cl`` (1.6 million
entries) 1.0 ms.  :meth:`ClosedLoop.assembled` is built only where it is needed: the
dense ``expm`` of small networks, the stiff route's LU, and ``expm_multiply`` when asked for.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

__all__ = ["ClosedLoop", "closed_loop"]


@dataclass(frozen=True)
class ClosedLoop:
    """``X' = X M' + (scale Lw (X R')) P'`` on the (N, d) state matrix (see the module docstring).

    Attributes
    ----------
    M : ndarray, shape (d, d)
        Local block of every agent.
    P : ndarray, shape (d, n)
        ``[0; 0; G_x; G_w]`` times the coupling gain ``c`` (1 for the adaptive design).
    laplacian : scipy.sparse.csr_matrix, shape (N, N)
        ``L`` (unscaled); the adaptive design's fixed topology.
    n, s : int
        Plant and exosystem orders.
    leader : int or None
        The agent that runs no observer (leader-follower design; its row of L is zero).
    """

    M: np.ndarray
    P: np.ndarray
    laplacian: sp.csr_matrix
    n: int
    s: int
    leader: int | None = None

    @property
    def N(self) -> int:
        return self.laplacian.shape[0]

    @property
    def d(self) -> int:
        return 2 * (self.n + self.s)

    @property
    def states(self) -> int:
        return self.N * self.d

    def rho(self, X: np.ndarray) -> np.ndarray:
        """``X R'``: ``x_i - chi_i`` per agent, shape (N, n)."""
        n, s = self.n, self.s
        return X[:, :n] - X[:, n + s:2 * n + s]

    def local(self, X: np.ndarray, flow: np.ndarray) -> np.ndarray:
        """``X M' + flow P'``: the derivative given the coupling ``flow = Lw rho`` (N, n)."""
        return X @ self.M.T + flow @ self.P.T

    def apply(self, X: np.ndarray) -> np.ndarray:
        """The fixed-gain derivative ``X M' + (L (X R')) P'``, shape (N, d)."""
        return self.local(X, self.laplacian @ self.rho(X))

    def coupling_block(self) -> np.ndarray:
        """``C = P R`` (d x d): the block that ``l_ij`` multiplies, ``A_cl = I (x) M + L (x) C``."""
        n, s = self.n, self.s
        R = np.zeros((n, self.d))
        R[:, :n] = np.eye(n)
        R[:, n + s:2 * n + s] = -np.eye(n)
        return self.P @ R

    def assembled(self) -> sp.csr_matrix:
        """``I (x) M + L (x) C`` as a sparse matrix on the agent-major state ``X.ravel()``."""
        eye = sp.identity(self.N, format="csr")
        out = (sp.kron(eye, sp.csr_matrix(self.M)) + sp.kron(self.laplacian, sp.csr_matrix(self.coupling_block()))).tocsr()
        out.eliminate_zeros()
        return out


def closed_loop(A, B, D, S, K, F, G_x, G_w, laplacian: sp.csr_matrix, c: float,
                leader: int | None = None) -> ClosedLoop:
    """The closed loop of the designs, in the layout ``[x; w; chi; z]`` per agent.

    ``c`` is the fixed coupling gain (``1.0`` for the adaptive design, whose gains sit
    in its weighted Laplacian).
    """
    n, s = A.shape[0], S.shape[0]
    d = 2 * (n + s)
    ix, iw = slice(0, n), slice(n, n + s)
    ic, iz = slice(n + s, 2 * n + s), slice(2 * n + s, d)
    M = np.zeros((d, d))
    M[ix, ix], M[ix, iw], M[iw, iw] = A, D, S
    M[ix, ic], M[ix, iz] = -B @ K, -B @ F
    M[ic, ic], M[iz, iz] = A - B @ K, S
    P = np.zeros((d, n))
    P[ic], P[iz] = c * G_x, c * G_w
    return ClosedLoop(M, P, sp.csr_matrix(laplacian, dtype=float), n, s, leader)
