"""Sparse graph algebra: spanning trees, connectivity alpha, Lbar."""

import numpy as np
import scipy.sparse as sp
from numpy.testing import assert_allclose

from cdr_design.design.graph import (follower_block, laplacian, nonsingular_spectrum, nonzero_spectrum,
                              source_components, unreached_from)

PAPER_ADJ = sp.csr_array(np.array([[0, 0, 0, 0, 0], [1, 0, 1, 0, 0], [0, 0, 0, 0, 1],
                                   [0, 1, 0, 0, 0], [0, 0, 0, 1, 0]], float))


def test_paper_laplacian_spectrum_and_alpha():
    lap = laplacian(PAPER_ADJ)
    assert_allclose(lap.toarray().sum(axis=1), 0, atol=0)
    spec = nonzero_spectrum(lap)
    vals = np.sort_complex(spec.eigenvalues)
    want = np.sort_complex(np.array([0.18083, 1.21945 + 0.91447j, 1.21945 - 0.91447j, 2.38028]))
    assert_allclose(vals, want, atol=1e-5)
    assert_allclose(spec.least_real_part, 0.18083, atol=1e-5)
    assert spec.complete


def test_spanning_tree_by_components():
    assert [list(g) for g in source_components(PAPER_ADJ)] == [[0]]
    # two agents that listen only to each other, and one isolated: 2 source groups
    adj = sp.csr_array(np.array([[0, 1, 0], [1, 0, 0], [0, 0, 0]], float))
    assert len(source_components(adj)) == 2
    assert list(unreached_from(PAPER_ADJ, 0)) == []
    assert list(unreached_from(PAPER_ADJ, 1)) == [0]


def test_follower_block_is_lbar():
    lbar, followers = follower_block(laplacian(PAPER_ADJ), 0)
    assert list(followers) == [1, 2, 3, 4]
    assert_allclose(lbar.toarray(), laplacian(PAPER_ADJ).toarray()[1:, 1:])
    assert nonsingular_spectrum(lbar).least_real_part > 0


def _directed_ring(n):
    rows = np.arange(n)
    return sp.csr_array((np.ones(n), (rows, (rows - 1) % n)), shape=(n, n))


def test_sparse_spectrum_agrees_with_dense_above_the_limit():
    # a directed ring with chords, 1,600 agents: above DENSE_LIMIT, so ARPACK is used
    n = 1600
    rng = np.random.default_rng(3)
    adj = _directed_ring(n).tolil()
    for i in rng.integers(0, n, 200):
        adj[i, (i + 7) % n] = 1.0
    adj = sp.csr_array(adj)
    lap = laplacian(adj)
    sparse = nonzero_spectrum(lap)
    assert not sparse.complete and sparse.method == "arpack-shift-invert"
    dense = np.linalg.eigvals(lap.toarray())
    dense = np.delete(dense, np.argmin(np.abs(dense)))
    assert_allclose(sparse.least_real_part, dense.real.min(), rtol=1e-7)


def test_ring_connectivity_formula():
    n = 40
    spec = nonzero_spectrum(laplacian(_directed_ring(n)))
    assert_allclose(spec.least_real_part, 1 - np.cos(2 * np.pi / n), rtol=1e-10)
