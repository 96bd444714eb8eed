"""The shared closed-loop operator (cdr_design.simulation.operator) against per-agent loops.

Tolerances: products of O(1) random numbers summed over a handful of terms agree to a few
ulps; 1e-12 relative to the largest entry of the result is far above that and far below
any wrong coefficient (O(1))."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from cdr_design.simulation.operator import closed_loop

N, n, s, m = 6, 3, 2, 2


@pytest.fixture
def parts():
    rng = np.random.default_rng(3)
    A, B, S = rng.standard_normal((n, n)), rng.standard_normal((n, m)), rng.standard_normal((s, s))
    F, K = rng.standard_normal((m, s)), rng.standard_normal((m, n))
    D = B @ F + 0.1 * rng.standard_normal((n, s))  # a spec's own D need not be B F exactly
    Gx, Gw = rng.standard_normal((n, n)), rng.standard_normal((s, n))
    adj = rng.uniform(0.5, 2.0, (N, N)) * (rng.random((N, N)) < 0.5)
    np.fill_diagonal(adj, 0.0)
    adj[0] = 0.0  # agent 0 receives from no one (a leader)
    L = np.diag(adj.sum(axis=1)) - adj
    return dict(A=A, B=B, D=D, S=S, K=K, F=F, G_x=Gx, G_w=Gw), L


def naive(p, L, c, X):
    """(1), (2), (10)-(12) agent by agent: x' = A x + B u + D w, chi' = (A - BK) chi + c G_x
    sum_j l_ij (x_j - chi_j), z' = S z + c G_w sum_j l_ij (x_j - chi_j)."""
    out = np.zeros_like(X)
    for i in range(N):
        x, w, chi, z = X[i, :n], X[i, n:n + s], X[i, n + s:2 * n + s], X[i, 2 * n + s:]
        zeta = sum(L[i, j] * (X[j, :n] - X[j, n + s:2 * n + s]) for j in range(N))
        u = -p["K"] @ chi - p["F"] @ z
        out[i, :n] = p["A"] @ x + p["B"] @ u + p["D"] @ w
        out[i, n:n + s] = p["S"] @ w
        out[i, n + s:2 * n + s] = (p["A"] - p["B"] @ p["K"]) @ chi + c * p["G_x"] @ zeta
        out[i, 2 * n + s:] = p["S"] @ z + c * p["G_w"] @ zeta
    return out


def test_apply_and_the_assembled_matrix_match_per_agent_loops(parts):
    p, L = parts
    op = closed_loop(**p, laplacian=sp.csr_matrix(L), c=2.5)
    X = np.random.default_rng(4).standard_normal((N, 2 * (n + s)))
    want = naive(p, L, 2.5, X)
    scale = np.abs(want).max()
    assert np.abs(op.apply(X) - want).max() <= 1e-12 * scale
    assert np.abs((op.assembled() @ X.ravel()).reshape(X.shape) - want).max() <= 1e-12 * scale


def test_coupling_block_reads_rho_and_writes_the_observers(parts):
    """C = P R: nonzero only in the chi, z rows and the x, chi columns, with C[:, chi] = -C[:, x]."""
    p, L = parts
    C = closed_loop(**p, laplacian=sp.csr_matrix(L), c=1.0).coupling_block()
    assert np.all(C[:n + s] == 0) and np.all(C[:, n:n + s] == 0) and np.all(C[:, 2 * n + s:] == 0)
    assert np.array_equal(C[:, n + s:2 * n + s], -C[:, :n])
    assert np.array_equal(C[n + s:2 * n + s, :n], p["G_x"])


def test_an_agent_that_receives_from_no_one_keeps_a_zero_observer_exactly(parts):
    p, L = parts
    op = closed_loop(**p, laplacian=sp.csr_matrix(L), c=3.0, leader=0)
    X = np.random.default_rng(5).standard_normal((N, 2 * (n + s)))
    X[0, n + s:] = 0.0
    assert np.all(op.apply(X)[0, n + s:] == 0.0)
