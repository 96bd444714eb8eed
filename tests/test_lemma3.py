"""Lemma 3: the paper's numbers, the counterexample of NOTES item 2, the recipes."""

import numpy as np
import pytest
import scipy.sparse as sp
from numpy.testing import assert_allclose

from cdr_design.errors import DesignError
from cdr_design.design.lemma3 import certified_r0, lemma3

PAPER_ADJ = np.array([[0, 0, 0, 0, 0], [1, 0, 1, 0, 0], [0, 0, 0, 0, 1],
                      [0, 1, 0, 0, 0], [0, 0, 0, 1, 0]], float)


def lbar_of(adj):
    lap = np.diag(adj.sum(1)) - adj
    return sp.csr_array(lap[1:, 1:])


def counterexample_adj():
    # edges from -> to (NOTES item 2); a[to, from] = 1
    edges = [(1, 2), (2, 3), (2, 5), (3, 2), (3, 4), (3, 5), (3, 6), (6, 2), (6, 5)]
    adj = np.zeros((6, 6))
    for f, t in edges:
        adj[t - 1, f - 1] = 1.0
    return adj


def test_paper_recipe_reproduces_section_vii():
    chosen, tried = lemma3(lbar_of(PAPER_ADJ), "auto")
    assert chosen.recipe == "paper" and len(tried) == 1
    assert_allclose(1.0 / chosen.p, [4, 7, 5, 6], rtol=1e-12)
    assert_allclose(chosen.r0, 0.053689, atol=5e-7)
    assert_allclose(chosen.c_min, 9.3130, atol=5e-5)  # the paper's 9.3110 rounds r0 first
    assert_allclose(2 * 0.25 / 0.0537, 9.3110, atol=1e-4)


def test_counterexample_paper_recipe_fails_and_auto_falls_back():
    lbar = lbar_of(counterexample_adj())
    chosen, tried = lemma3(lbar, "auto")
    assert [t.recipe for t in tried] == ["paper", "transpose"]
    assert not tried[0].valid
    assert_allclose(tried[0].lambda_min, -0.0813, atol=5e-5)
    assert chosen.recipe == "transpose" and chosen.valid
    assert_allclose(chosen.r0, 1.575, atol=5e-4)
    assert_allclose(chosen.c_min, 17.35, atol=5e-3)
    with pytest.raises(DesignError, match="'paper' recipe is not valid"):
        lemma3(lbar, "paper")


@pytest.mark.parametrize("recipe, c_min", [("transpose", 7.78), ("qu", 8.15), ("optimal", 6.658)])
def test_other_recipes_on_the_paper_graph(recipe, c_min):
    chosen, _ = lemma3(lbar_of(PAPER_ADJ), recipe)
    assert chosen.valid
    assert_allclose(chosen.c_min, c_min, atol=6e-3)
    # the certificate itself: P Lbar + Lbar' P - r0 I is positive semidefinite
    lb = lbar_of(PAPER_ADJ).toarray()
    sym = np.diag(chosen.p) @ lb + lb.T @ np.diag(chosen.p)
    assert np.linalg.eigvalsh(sym - chosen.r0 * np.eye(4)).min() > 0


def test_transpose_recipe_r0_at_least_one_on_random_digraphs():
    rng = np.random.default_rng(7)
    for _ in range(20):
        n = 12
        adj = np.zeros((n, n))
        for i in range(1, n):  # spanning tree from agent 0, plus random extra edges
            adj[i, rng.integers(0, i)] = 1.0
        extra = rng.random((n, n)) < 0.15
        adj[1:][extra[1:]] = 1.0
        np.fill_diagonal(adj, 0.0)
        chosen, _ = lemma3(lbar_of(adj), "transpose")
        assert chosen.r0 >= 1.0 - 1e-9


def test_gershgorin_bound_is_below_lambda_min_and_sparse_path_used_when_large():
    # a long directed chain: Lbar is bidiagonal; followers 1..2000 > DENSE_LIMIT
    n = 2001
    rows = np.arange(1, n)
    adj = sp.csr_array((np.ones(n - 1), (rows, rows - 1)), shape=(n, n))
    lap = sp.diags_array(np.asarray(adj.sum(axis=1)).ravel()) - adj
    lbar = sp.csr_array(lap)[1:, 1:]
    chosen, _ = lemma3(lbar, "transpose")
    assert chosen.r0_method == "gershgorin"
    assert chosen.r0 >= 1.0 - 1e-9
    # for a small chain the dense lambda_min is at least the Gershgorin bound
    small = sp.csr_array(lbar[:50, :50])
    p = np.linalg.solve(small.toarray().T, np.ones(50))
    lam_bound, method, lam = certified_r0(small, p)
    assert method == "eigvalsh" and lam >= 1.0 - 1e-9 and lam_bound < lam
