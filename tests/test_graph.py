"""Sparse graph algebra: spanning trees, connectivity alpha, Lbar."""

import numpy as np
import pytest
import scipy.sparse as sp
from numpy.testing import assert_allclose

from cdr_design.synthesis.graph import (DENSE_LIMIT, follower_block, laplacian, nonsingular_spectrum, nonzero_spectrum,
                              source_components, unreached_from)

PAPER_ADJ = sp.csr_array(np.array([[0, 0, 0, 0, 0], [1, 0, 1, 0, 0], [0, 0, 0, 0, 1],
                                   [0, 1, 0, 0, 0], [0, 0, 0, 1, 0]], float))


@pytest.mark.numerics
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


def _ring_eigenvalues(n, weight=1.0):
    """Directed ring, a_{i, i-1} = weight: L = weight (I - P) with P the cyclic shift,
    so its eigenvalues are weight (1 - exp(2 pi i k / n)), k = 0..n-1, in closed form."""
    return weight * (1.0 - np.exp(2j * np.pi * np.arange(n) / n))


@pytest.mark.numerics
@pytest.mark.parametrize("weight", [1.0, 1e3])
def test_a_digraph_above_the_dense_limit_is_computed_by_its_component(weight):
    # 1,600 agents: above DENSE_LIMIT, so no dense eigvals of the whole L; the one strong
    # component's grounded block has one Schur form.  The reference is the closed form.
    n = 1600
    assert n > DENSE_LIMIT
    lap = laplacian(weight * _directed_ring(n))
    spec = nonzero_spectrum(lap)
    assert spec.complete and spec.method == "dense" and spec.covered and spec.eigenvalues.size == n - 1
    alpha = weight * (1 - np.cos(2 * np.pi / n))  # 7.7e-6 x weight: a hard, tiny alpha
    # a normal matrix: every computed eigenvalue within a few hundred ulps of ||L||
    assert_allclose(spec.least_real_part, alpha, rtol=1e-7)
    dist = np.abs(spec.eigenvalues[:, None] - _ring_eigenvalues(n, weight)[None, 1:]).min(axis=1)
    assert dist.max() <= 1e-10 * weight


@pytest.mark.numerics
def test_ring_connectivity_formula():
    n = 40
    spec = nonzero_spectrum(laplacian(_directed_ring(n)))
    assert spec.complete
    assert_allclose(spec.least_real_part, 1 - np.cos(2 * np.pi / n), rtol=1e-10)
    dist = np.abs(spec.eigenvalues[:, None] - _ring_eigenvalues(n)[None, 1:]).min(axis=1)
    assert dist.max() <= 1e-12


def test_a_strong_component_above_the_limit_is_refused_with_the_alternatives():
    """A directed ring of CERTIFIED_LIMIT + 1 agents: one strong component too large for a
    dense factorisation.  The design refuses (exit 1: a DesignError on field graph) before
    any O(N^3) work, naming the size, the limit and the alternatives."""
    from cdr_design.errors import DesignError
    from cdr_design.pipeline import design
    from cdr_design.rules import CERTIFIED_LIMIT
    from cdr_design.spec import parse_spec

    import yaml
    from conftest import CONFIGS

    n = CERTIFIED_LIMIT + 1
    doc = yaml.safe_load((CONFIGS / "yf22_leaderless.yaml").read_text())
    doc["graph"] = {"agents": n, "edges": [[i, i % n + 1] for i in range(1, n + 1)]}
    with pytest.raises(DesignError) as err:
        design(parse_spec(doc))
    text = str(err.value)
    assert err.value.field == "graph" and f"{n}-agent digraph" in text
    assert f"{n:,} agents, above the limit {CERTIFIED_LIMIT:,}" in text
    assert "leader-follower" in text and "decompose" in text and "smaller network" in text


@pytest.mark.numerics
def test_error_dynamics_spectrum_with_a_defective_double_eigenvalue(config_designs):
    """yf22_leaderless: L has eigenvalues 0, 1 +- i and a defective double 2 (rank(L - 2I)
    = 4).  The claim of docs/maths.md M4 — the eigenvalues of I (x) A_H - c L (x) G H are
    the union over the eigenvalues lambda of L of those of A_H - c lambda G H — is
    checked against the full 30 x 30 Kronecker matrix, and the exact abscissa against its
    disagreement part (lambda = 0 contributes A_H's own eigenvalues, the consensus
    motion).  Tolerance: a defective pair's eigenvalues are only accurate to about
    sqrt(eps ||.||), so matched eigenvalues must agree to 1e-6 of the matrix norm."""
    from scipy.optimize import linear_sum_assignment

    from cdr_design.synthesis.coupling import error_abscissa
    from cdr_design.synthesis.observer import augmented

    d = config_designs["yf22_leaderless"]
    sysm = d.spec.system
    A_H, H = augmented(sysm.A, sysm.D, sysm.S)
    GH = d.observer.G @ H
    L = laplacian(d.spec.graph.adjacency()).toarray()
    N = L.shape[0]
    lam_L = np.linalg.eigvals(L)
    assert np.sum(np.abs(lam_L - 2.0) < 1e-6) == 2 and np.linalg.matrix_rank(L - 2 * np.eye(N)) == N - 1
    assert np.sum(np.abs(lam_L - (1 + 1j)) < 1e-9) == 1
    full = np.kron(np.eye(N), A_H) - d.c * np.kron(L, GH)
    got = np.linalg.eigvals(full)
    exact_lam = np.array([0.0, 1 + 1j, 1 - 1j, 2.0, 2.0])
    union = np.concatenate([np.linalg.eigvals(A_H - d.c * lam * GH) for lam in exact_lam])
    rows, cols = linear_sum_assignment(np.abs(got[:, None] - union[None, :]))
    assert np.abs(got[rows] - union[cols]).max() <= 1e-6 * np.linalg.norm(full, 2)
    # the exact abscissa over the nonzero eigenvalues, as the design computed it
    nonzero = exact_lam[1:]
    want = max(np.linalg.eigvals(A_H - d.c * lam * GH).real.max() for lam in nonzero)
    assert d.error_abscissa == pytest.approx(want, abs=1e-6 * np.linalg.norm(full, 2))
    assert error_abscissa(A_H, d.observer.G, H, d.c, nonzero) == pytest.approx(want, rel=1e-9)
    assert d.error_abscissa < 0
