"""cdr_design.synthesis.enclosure: certified discs around the eigenvalues of Lbar and L.

Every test compares the discs with eigenvalues known another way: exactly (a
triangular matrix's diagonal, closed forms, an integer similarity of a Jordan block)
or from a dense eigensolver on a well-conditioned matrix, whose eigenvalues are
accurate to a few eps times their condition number; the allowance used for those,
1e-12, is a thousand times that and still far below any radius that would matter.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
import scipy.sparse as sp

from cdr_design.synthesis import enclosure
from cdr_design.synthesis.enclosure import (Enclosure, bauer_fike, coarsened, cover, follower_enclosure,
                                         laplacian_enclosure)
from cdr_design.synthesis.graph import follower_block, laplacian
from cdr_design.rules import EPS, SQRT_EPS

pytestmark = pytest.mark.numerics

#: How far a dense eigenvalue of a well-conditioned test matrix may be from the truth.
DENSE_ALLOWANCE = 1e-12


def _lbar(n_agents: int, edges) -> sp.csr_array:
    """Lbar of a graph given as (from, to, weight) with agents 0..n-1 and agent 0 the leader."""
    rows = [t for _, t, _ in edges]
    cols = [f for f, _, _ in edges]
    adj = sp.csr_array((np.array([w for *_, w in edges], float), (rows, cols)), shape=(n_agents, n_agents))
    return follower_block(laplacian(adj), 0)[0]


def _gap(points, enc: Enclosure) -> np.ndarray:
    """For each point: distance to the union of the discs (<= 0 inside)."""
    pts = np.asarray(points, dtype=complex).reshape(-1)
    return (np.abs(pts[:, None] - enc.centers[None, :]) - enc.radii[None, :]).min(axis=1)


def test_triangular_digraph_gives_the_exact_diagonal():
    # a DAG: every agent receives from agents of smaller index only -> all singletons
    rng = np.random.default_rng(7)
    edges = [(int(j), i, float(rng.uniform(0.1, 3.0))) for i in range(1, 40)
             for j in rng.choice(i, size=min(i, 3), replace=False)]
    lbar = _lbar(40, edges)
    enc = follower_enclosure(lbar)
    assert enc.certified and enc.components == 39 and enc.largest == 1
    assert "39 singletons" in enc.method
    diag = lbar.diagonal()
    assert np.array_equal(np.sort(enc.centers.real), np.unique(diag))
    assert np.all(enc.centers.imag == 0)
    # radius: the degree rounding 2 r eps d, at most 3 roundings per row here
    assert np.all(enc.radii <= 2 * 3 * EPS * enc.centers.real)
    # a permuted triangular matrix: LAPACK isolates the diagonal exactly (maths.md, M6 a)
    assert np.all(_gap(np.linalg.eigvals(lbar.toarray()), enc) <= DENSE_ALLOWANCE)


def test_two_strong_components_block_triangular():
    # followers 1,2,3 form a cycle fed by the leader; 4,5 a pair fed by 3; 6 a singleton fed by 5
    edges = [(0, 1, 1.0), (1, 2, 2.0), (2, 3, 0.5), (3, 1, 1.5), (3, 4, 1.0), (4, 5, 2.5),
             (5, 4, 0.7), (5, 6, 1.25)]
    lbar = _lbar(7, edges)
    enc = follower_enclosure(lbar)
    assert enc.certified and enc.components == 3 and enc.largest == 3
    assert "1 singletons" in enc.method and "Bauer-Fike" in enc.method
    dense = np.linalg.eigvals(lbar.toarray())
    assert np.all(_gap(dense, enc) <= DENSE_ALLOWANCE)
    assert np.all(np.abs(enc.centers[:, None] - dense[None, :]).min(axis=1) <= 1e-10)  # no stray disc
    assert enc.radii.max() < 1e-10
    # the pair's block [[1.7, -0.7], [-2.5, 2.5]] in closed form: trace 4.2, determinant 2.5
    t, d = 4.2, 2.5
    pair = [(t + s * math.sqrt(t * t - 4 * d)) / 2 for s in (-1, 1)]
    assert np.all(_gap(pair, enc) <= 4 * EPS * 4)  # the closed form itself rounds to a few ulps


def test_strongly_connected_digraph():
    # one strong component of 6 followers (ring plus chords, weights), fed by the leader
    edges = [(0, 1, 1.0)] + [(i, i % 6 + 1, 1.0 + 0.1 * i) for i in range(1, 7)] + [(2, 5, 0.3), (6, 3, 2.0)]
    lbar = _lbar(7, edges)
    enc = follower_enclosure(lbar)
    assert enc.certified and enc.components == 1 and enc.largest == 6
    dense = np.linalg.eigvals(lbar.toarray())
    assert np.any(np.abs(dense.imag) > 0.1)  # a genuinely complex spectrum
    assert np.all(_gap(dense, enc) <= DENSE_ALLOWANCE)
    assert enc.radii.max() < 1e-10
    assert enc.least_real_part <= dense.real.min() + DENSE_ALLOWANCE


def _jordan_chain(k: int) -> np.ndarray:
    """leader -> a1; a_i <-> b_i (weight 1); b_i -> a_{i+1}: every block [[2, -1], [-1, 1]]."""
    lbar = np.zeros((2 * k, 2 * k))
    for i in range(k):
        a, b = 2 * i, 2 * i + 1
        lbar[a, b] = lbar[b, a] = -1.0
        if i:
            lbar[a, 2 * i - 1] = -1.0
    lbar += np.diag(-lbar.sum(axis=1))
    lbar[0, 0] += 1.0  # the leader's edge
    return lbar


def test_jordan_chain_dense_eigenvalues_miss_but_the_enclosure_does_not():
    lbar = _jordan_chain(5)
    exact = np.array([(3 - math.sqrt(5)) / 2, (3 + math.sqrt(5)) / 2])  # each in a Jordan block of size 5
    dense = np.linalg.eigvals(lbar)
    miss = np.abs(dense[:, None] - exact[None, :]).min(axis=0)
    # perturbation theory: a size-5 block moves by ~eps^(1/5) = 7e-4; a sqrt(eps) error
    # bar around the dense eigenvalues would therefore be unsound
    assert miss.max() > 100 * SQRT_EPS
    enc = follower_enclosure(sp.csr_array(lbar))
    assert enc.certified and enc.components == 5 and "5 of size 2" in enc.method
    assert enc.radii.max() < 1e-12
    # (3 +- sqrt 5) / 2 in floating point is within two ulps of the exact value
    assert np.all(_gap(exact, enc) <= 2 * EPS * 3)
    assert enc.discs == 2


def test_bauer_fike_on_an_exactly_defective_matrix():
    # B = X J X^-1 with J a Jordan block of size 3 at 2 and X unimodular: every entry an integer
    J = np.array([[2.0, 1.0, 0.0], [0.0, 2.0, 1.0], [0.0, 0.0, 2.0]])
    X = np.array([[1.0, 1.0, 0.0], [0.0, 1.0, 1.0], [1.0, 1.0, 1.0]])
    Xinv = np.round(np.linalg.inv(X))
    assert np.array_equal(X @ Xinv, np.eye(3))
    B = X @ J @ Xinv
    assert np.array_equal(B, np.round(B))
    computed = np.linalg.eigvals(B)
    assert np.abs(computed - 2.0).min() > 100 * SQRT_EPS  # ~eps^(1/3): the dense values miss
    centers, radii, ok = bauer_fike(B, 0.0)
    assert ok[0]
    assert (np.abs(2.0 - centers[0]) - radii[0]).min() <= 0  # the exact eigenvalue is enclosed
    assert radii.max() < 1e-2  # honest (~eps^(1/3) cond), not absurd


def _unimodular(rng: np.random.Generator, m: int) -> np.ndarray:
    """An integer matrix with determinant 1 (a product of unit triangular integer matrices)."""
    X = np.eye(m, dtype=np.int64)
    for _ in range(2):
        X = X @ (np.triu(rng.integers(-2, 3, (m, m)), 1) + np.eye(m, dtype=np.int64))
        X = X @ (np.tril(rng.integers(-2, 3, (m, m)), -1) + np.eye(m, dtype=np.int64))
    return X


@pytest.mark.parametrize("seed", range(40))
def test_bauer_fike_encloses_exact_eigenvalues_of_integer_similarities(seed):
    # B = X J X^-1 exactly (integers), J with random Jordan blocks at integer eigenvalues:
    # the exact spectrum is known, defective or not, and each must lie in some disc
    rng = np.random.default_rng(seed)
    m = int(rng.integers(2, 7))
    J = np.diag(rng.integers(-3, 6, m)).astype(np.int64)
    for i in range(m - 1):  # join neighbours with equal eigenvalue into one Jordan block, or force it
        if rng.random() < 0.5:
            J[i + 1, i + 1] = J[i, i]
            J[i, i + 1] = 1
    X = _unimodular(rng, m)
    Xinv = np.round(np.linalg.inv(X.astype(float))).astype(np.int64)
    assert np.array_equal(X @ Xinv, np.eye(m, dtype=np.int64))
    B = X @ J @ Xinv
    assert np.abs(B).max() < 2**50  # every entry (and J's product) exact in floating point
    centers, radii, _ = bauer_fike(B.astype(float), 0.0)
    exact = np.diag(J).astype(float)
    gap = (np.abs(exact[:, None] - centers[0][None, :]) - radii[0][None, :]).min(axis=1)
    assert np.all(gap <= 4 * EPS * np.maximum(1.0, np.abs(exact)))  # the test's own |.| rounds


def test_bauer_fike_falls_back_to_gershgorin_when_the_eigenvectors_are_singular():
    J = np.array([[2.0, 1.0, 0.0], [0.0, 2.0, 1.0], [0.0, 0.0, 2.0]])  # V has three parallel columns
    centers, radii, ok = bauer_fike(J, 1e-3)
    assert not ok[0]
    # Gershgorin: centre b_ii, radius off-diagonal row sum + ||E||_inf
    assert np.all(centers[0] == 2.0) and radii[0] == pytest.approx([1.001, 1.001, 0.001], rel=1e-12)


def test_bauer_fike_counts_the_perturbation():
    # B + E with ||E||_inf <= p: the radius grows by at least p for a normal B (||V|| ||V^-1|| >= 1)
    B = np.diag([1.0, 3.0])
    _, r0, _ = bauer_fike(B, 0.0)
    _, r1, _ = bauer_fike(B, 1e-6)
    assert r0.max() < 1e-14 and r1.min() >= 1e-6
    # the eigenvalue of B + E is in the disc for the worst E of that size
    _, r, _ = bauer_fike(B, 0.25)
    assert r.min() >= 0.25


def test_leaderless_enclosure_excludes_exactly_the_zero_eigenvalue():
    # configs/yf22_leaderless.yaml: ring 1->2->3->4->5->1, chord 1->3: eig 0, 1 +- j, 2, 2 (Jordan)
    edges = [(1, 2), (2, 3), (3, 4), (4, 5), (5, 1), (1, 3)]
    adj = sp.csr_array((np.ones(6), ([t - 1 for _, t in edges], [f - 1 for f, _ in edges])), shape=(5, 5))
    enc = laplacian_enclosure(laplacian(adj))
    assert enc.certified and "source, grounded reduction" in enc.method
    assert np.all(_gap([1 + 1j, 1 - 1j, 2.0], enc) <= 0)
    assert _gap([0.0], enc)[0] > 0.5  # the zero eigenvalue is not in any disc
    # the double eigenvalue 2 is defective: its discs are ~sqrt(eps) wide, not eps
    assert enc.radii.max() < 1e-5
    assert enc.least_real_part > 0.99


def test_not_certified_cases_say_why(monkeypatch):
    # two source components: L has a double zero eigenvalue
    adj = sp.csr_array((np.ones(2), ([1, 3], [0, 2])), shape=(4, 4))
    enc = laplacian_enclosure(laplacian(adj))
    assert not enc.certified and "2 source components" in enc.why and enc.discs == 0
    # a component above the dense limit
    monkeypatch.setattr(enclosure, "CERTIFIED_LIMIT", 3)
    lbar = _lbar(7, [(0, 1, 1.0)] + [(i, i % 6 + 1, 1.0) for i in range(1, 7)])
    enc = follower_enclosure(lbar)
    assert not enc.certified and "of 6 agents, above the limit 3 of certified spectra" in enc.why
    # a negative weight: not a Laplacian
    enc = follower_enclosure(sp.csr_array(np.array([[1.0, 0.5], [0.0, 1.0]])))
    assert not enc.certified and "Z-matrix" in enc.why


def test_enclosure_is_frozen_and_validated():
    enc = Enclosure([1.0, 2.0 + 1j], [0.0, 0.1], "test", 2, 1, True)
    with pytest.raises(ValueError):
        enc.centers[0] = 5.0
    with pytest.raises(ValueError):
        Enclosure([1.0], [-1.0], "test", 1, 1, True)
    with pytest.raises(ValueError):
        Enclosure([1.0, 2.0], [0.0], "test", 1, 1, True)
    assert enc.least_real_part < 1.0 and enc.least_real_part > 1.0 - 4 * EPS


def test_coarsened_is_a_superset_with_at_most_the_discs_asked_for():
    rng = np.random.default_rng(3)
    centers = rng.uniform(0.5, 6.0, 5000) + 1j * rng.choice([0.0, 1.0], 5000) * rng.uniform(-2, 2, 5000)
    radii = rng.uniform(0, 1e-3, 5000)
    enc = Enclosure(centers, radii, "random discs", 5000, 1, True)
    small = coarsened(enc, 64)
    assert small.certified and small.discs <= 64 and "coarsened to" in small.method
    # every original disc inside some new disc: |c_i - C_j| + r_i <= R_j
    inside = (np.abs(centers[:, None] - small.centers[None, :]) + radii[:, None] <= small.radii[None, :]).any(axis=1)
    assert inside.all()
    assert coarsened(enc, 5000) is enc
    real = Enclosure(np.linspace(1, 2, 1000), np.zeros(1000), "real", 1000, 1, True)
    assert np.all(coarsened(real, 100).centers.imag == 0) and coarsened(real, 100).discs <= 100


def test_cover_contains_its_discs_after_rounding():
    centers = np.array([1e8 + 0.1, 1e8 + 0.3 + 1e-9j, 1e8 - 0.7])
    radii = np.array([1e-9, 0.0, 1e-12])
    c, r = cover(centers, radii)
    assert np.all(np.abs(centers - c) + radii <= r)


def test_formation_of_100000_followers_is_three_discs():
    lbar = _formation_lbar(100_000)
    enc = follower_enclosure(lbar)
    assert enc.certified and enc.components == 99_999 and "99,999 singletons" in enc.method
    assert enc.discs == 3  # unit weights: in-degrees 1, 2, 3
    assert enc.centers.real.min() == 1.0 and enc.radii.max() < 1e-14


def formation_edges(N: int, seed: int = 0) -> list:
    """The bench's formation (directed): each follower receives from 1-3 agents of smaller index."""
    from cdr_design.sweep.graphs import generate

    return list(generate("formation", N, seed, undirected=False, in_degree=3))


@functools.lru_cache(maxsize=1)
def _formation_lbar(N: int) -> sp.csr_array:
    """Lbar of the unit-weight formation (cached: test_exact uses the same 100,000 followers)."""
    e = np.array(formation_edges(N))
    adj = sp.csr_array((np.ones(len(e)), (e[:, 1] - 1, e[:, 0] - 1)), shape=(N, N))
    return follower_block(laplacian(adj), 0)[0]
