"""Lemma 3: the paper's numbers, the counterexample of docs/maths.md M5, the recipes."""

import numpy as np
import pytest
import scipy.linalg
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.testing import assert_allclose

from cdr_design.errors import DesignError
from cdr_design.synthesis.lemma3 import certified_r0, lemma3
from cdr_design.rules import EPS

PAPER_ADJ = np.array([[0, 0, 0, 0, 0], [1, 0, 1, 0, 0], [0, 0, 0, 0, 1],
                      [0, 1, 0, 0, 0], [0, 0, 0, 1, 0]], float)


def lbar_of(adj):
    lap = np.diag(adj.sum(1)) - adj
    return sp.csr_array(lap[1:, 1:])


def counterexample_adj():
    # edges from -> to (docs/maths.md, M5); a[to, from] = 1
    edges = [(1, 2), (2, 3), (2, 5), (3, 2), (3, 4), (3, 5), (3, 6), (6, 2), (6, 5)]
    adj = np.zeros((6, 6))
    for f, t in edges:
        adj[t - 1, f - 1] = 1.0
    return adj


@pytest.mark.numerics
def test_paper_recipe_reproduces_section_vii():
    chosen, tried = lemma3(lbar_of(PAPER_ADJ), "auto")
    assert chosen.recipe == "paper" and len(tried) == 1
    assert_allclose(1.0 / chosen.p, [4, 7, 5, 6], rtol=1e-12)
    assert_allclose(chosen.r0, 0.053689, atol=5e-7)
    assert_allclose(chosen.c_min, 9.3130, atol=5e-5)  # the paper's 9.3110 rounds r0 first
    assert_allclose(2 * 0.25 / 0.0537, 9.3110, atol=1e-4)


@pytest.mark.numerics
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


@pytest.mark.numerics
@pytest.mark.parametrize("recipe, c_min", [("transpose", 7.78), ("qu", 8.15), ("optimal", 6.658)])
def test_other_recipes_on_the_paper_graph(recipe, c_min):
    chosen, _ = lemma3(lbar_of(PAPER_ADJ), recipe)
    assert chosen.valid
    assert_allclose(chosen.c_min, c_min, atol=6e-3)
    # the certificate itself, judged without eigvalsh: P Lbar + Lbar' P - r0 I, built by
    # hand here, has a Cholesky factor (it is positive definite) ...
    lb = lbar_of(PAPER_ADJ).toarray()
    sym = np.diag(chosen.p) @ lb + lb.T @ np.diag(chosen.p)
    np.linalg.cholesky(sym - chosen.r0 * np.eye(4))
    # ... and r0 is not needlessly conservative: within two rounding bounds (16 n eps
    # ||.||_F each, the slack _result stores) plus 1e-9 of lambda_min computed by
    # another LAPACK driver
    lam = scipy.linalg.eigh(sym, eigvals_only=True, driver="evx", subset_by_index=[0, 0])[0]
    slack = lam - chosen.r0
    rounding = 16 * 4 * EPS * np.linalg.norm(sym, "fro")
    assert rounding <= slack <= 3 * rounding + 1e-9 * abs(lam)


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
    # the true lambda_min of the 2,000 x 2,000 sparse P Lbar + Lbar' P (ARPACK,
    # shift-invert at 0: the matrix is positive definite) is at least the bound
    sym = sp.diags_array(chosen.p) @ lbar + lbar.T @ sp.diags_array(chosen.p)
    lam = spla.eigsh(sp.csc_array(sym), k=1, sigma=0.0, which="LM", return_eigenvectors=False)[0]
    assert chosen.r0 <= lam


def _random_rooted(n, seed, density=0.15):
    rng = np.random.default_rng(seed)
    adj = np.zeros((n, n))
    for i in range(1, n):
        adj[i, rng.integers(0, i)] = rng.uniform(0.2, 3.0)
    extra = rng.random((n, n)) < density
    adj[1:][extra[1:]] = rng.uniform(0.2, 3.0, size=int(extra[1:].sum()))
    np.fill_diagonal(adj, 0.0)
    return adj


@pytest.mark.numerics
@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("recipe", ["paper", "transpose", "qu"])
def test_gershgorin_path_is_below_the_true_lambda_min(monkeypatch, seed, recipe):
    """The sparse path forced on small graphs (DENSE_LIMIT lowered), so that the
    Gershgorin bound can be compared with the dense lambda_min it must not exceed."""
    from cdr_design.synthesis import lemma3 as lemma3_module
    from cdr_design.synthesis.lemma3 import recipe_p

    adj = counterexample_adj() if seed == 0 else _random_rooted(30, seed)
    lbar = lbar_of(adj)
    p = recipe_p(recipe, lbar)
    if not np.all(p > 0):
        pytest.skip("recipe gives a non-positive P on this graph")
    dense_bound, dense_method, lam = certified_r0(lbar, p)
    assert dense_method == "eigvalsh"
    monkeypatch.setattr(lemma3_module, "DENSE_LIMIT", 2)
    bound, method, none = certified_r0(lbar, p)
    assert method == "gershgorin" and none is None
    sym = np.diag(p) @ lbar.toarray() + lbar.toarray().T @ np.diag(p)
    true_min = np.linalg.eigvalsh(sym)[0]
    assert bound <= true_min and dense_bound <= true_min
    if recipe == "transpose":
        # the recipe's Gershgorin guarantee: each row's bound is at least (Lbar' p)_i = 1
        # plus the solve's residual, less the stored rounding slack (both ~1e-12 here)
        resid = float(np.abs(lbar.toarray().T @ p - 1.0).max())
        assert bound >= 1.0 - resid - 1e-10


def test_leader_follower_design_above_the_dense_limit_is_certified_by_components():
    """1,601 agents in a chain from the leader: Lemma 3 by Gershgorin (no dense spectrum),
    and the exact and spectral routes from the strong components (1,600 singletons, every
    eigenvalue exactly 1, one Jordan block of size 1,600): docs/maths.md, M6 (a), M12."""
    import yaml

    from cdr_design.synthesis.graph import DENSE_LIMIT
    from cdr_design.pipeline import design
    from cdr_design.spec import Coupling, parse_spec
    from conftest import CONFIGS

    n = 1601
    doc = yaml.safe_load((CONFIGS / "yf22.yaml").read_text())
    doc["graph"] = {"agents": n, "edges": [[i, i + 1] for i in range(1, n)]}
    doc["design"].pop("c")
    doc["design"]["recipe"] = "transpose"  # r0 >= 1 by Gershgorin (auto would take 'paper': r0 ~ 4e-7)
    d = design(parse_spec(doc))
    assert n - 1 > DENSE_LIMIT
    assert d.lemma3.r0_method == "gershgorin" and d.lemma3.r0 >= 1.0 - 1e-9
    assert d.spectrum is None  # no dense eigenvalues above the limit
    assert d.coupling.of(Coupling.SPECTRAL).c_min == pytest.approx(1.0, rel=1e-5)
    assert d.lemma3.c_min > 1000 * d.coupling.of(Coupling.SPECTRAL).c_min
    # c omitted: 1.1 x the spectral c_min, so the route named is spectral; exact certifies it too
    assert d.coupling.route is Coupling.SPECTRAL and Coupling.EXACT in d.coupling.claims
    assert d.coupling.enclosure.discs == 1
    assert "1,600 singletons" in d.coupling.enclosure.method
    assert d.certificate.ok