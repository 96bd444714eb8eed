"""Certified lower bounds on Re eig(Lbar) and the nonzero eig(L) by components (docs/maths.md, M6 (a))."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from cdr_design.synthesis import spectrum
from cdr_design.synthesis.graph import DENSE_LIMIT, follower_block, laplacian
from cdr_design.synthesis.spectrum import SMALL_BLOCK, follower_bound, laplacian_bound
from cdr_design.rules import SQRT_EPS
from cdr_design.spec import load_spec

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))
from workloads import formation_edges  # noqa: E402

#: A certified bound against a dense reference: below it, and within this relative
#: distance (the module backs off 1e-9 |tau| from its estimate; 1e-6 leaves room for
#: a few back-off steps and the eigensolver's error on a simple eigenvalue).
CLOSE = 1e-6


def _adjacency(edges, n: int, weights=None) -> sp.csr_array:
    """Edges (from, to), 0-based: row = receiver."""
    e = np.asarray(edges, dtype=int)
    w = np.ones(len(e)) if weights is None else np.asarray(weights, float)
    return sp.csr_array((w, (e[:, 1], e[:, 0])), shape=(n, n))


def _lbar(adj, leader=0):
    return follower_block(laplacian(adj), leader)[0]


def _dense_min_re(mat) -> float:
    return float(np.linalg.eigvals(mat.toarray()).real.min())


def _config_bound(name: str):
    spec = load_spec(ROOT / "configs" / f"{name}.yaml")
    lap = laplacian(spec.graph.adjacency())
    if spec.design.leader is None:
        return laplacian_bound(lap)
    return follower_bound(follower_block(lap, spec.design.leader)[0])


def test_predecessor_chain_is_exactly_one():
    # leader -> 1 -> 2 -> ... -> 40, unit weights: Lbar lower bidiagonal, eigenvalue 1 in one
    # Jordan block of size 40.  Every degree is a single weight (no rounding), so the
    # certified bound is the diagonal itself: exactly 1, by construction, not by an eigensolver.
    b = follower_bound(_lbar(_adjacency([(i, i + 1) for i in range(40)], 41)))
    assert b.certified and b.lower == 1.0
    assert b.components == 40 and b.largest == 1
    assert "40 singletons" in b.method


@pytest.mark.parametrize("followers", [1_000, 100_000])
def test_seeded_formation_bound_is_the_least_in_degree(followers):
    n = followers + 1
    edges = [(j - 1, i - 1) for j, i in formation_edges(n, undirected=False)]
    adj = _adjacency(edges, n)
    t0 = time.perf_counter()
    b = follower_bound(_lbar(adj))
    elapsed = time.perf_counter() - t0
    print(f"follower_bound, {followers:,} followers: {elapsed:.3f} s ({b.method})")
    in_degree = np.bincount(np.array(edges)[:, 1], minlength=n)[1:]
    assert in_degree.min() == 1  # the formation's least in-degree (several agents hear one sender)
    assert b.certified and b.lower == 1.0  # single-term degrees are exact (see the chain test)
    assert b.components == followers and b.largest == 1


def test_two_strong_components_against_dense_eigenvalues():
    # followers 1..3 a weighted directed 3-cycle fed by the leader at 1; followers 4, 5 a
    # 2-cycle fed by 3 (so Lbar is block lower triangular with two non-singleton blocks)
    edges = [(0, 1), (1, 2), (2, 3), (3, 1), (3, 4), (4, 5), (5, 4)]
    adj = _adjacency(edges, 6, [1.0, 2.0, 0.5, 3.0, 0.7, 1.3, 0.4])
    lbar = _lbar(adj)
    b = follower_bound(lbar)
    exact = _dense_min_re(lbar)
    assert b.certified and b.components == 2 and b.largest == 3
    assert b.lower <= exact and b.lower >= exact * (1 - CLOSE)
    assert "2 of sizes 2..3 (M-matrix certificate)" in b.method


@pytest.mark.parametrize("n", [30, 200])  # below and above SMALL_BLOCK (dense / ARPACK + sparse LU)
def test_strongly_connected_digraph_against_dense_eigenvalues(n):
    rng = np.random.default_rng(7)
    # leader 0 feeds follower 1; followers form a random strongly connected digraph
    ring = [(i, i % (n - 1) + 1) for i in range(1, n)]
    extra = [(int(a), int(c)) for a, c in rng.integers(1, n, size=(2 * n, 2)) if a != c]
    edges = sorted(set([(0, 1)] + ring + extra))
    adj = _adjacency(edges, n, rng.uniform(0.1, 5.0, len(edges)))
    lbar = _lbar(adj)
    b = follower_bound(lbar)
    exact = _dense_min_re(lbar)
    assert (n - 1 > SMALL_BLOCK) == (n == 200)
    assert b.certified and b.components == 1 and b.largest == n - 1
    assert b.lower <= exact and b.lower >= exact * (1 - CLOSE)


def _chained_cycles(k: int) -> sp.csr_array:
    """k directed 3-cycles, each agent fed (weight 1) by its twin in the previous cycle.

    Every block is ``2 I - C`` (C the cyclic shift), eigenvalues ``1, 2.5 +- (sqrt 3 / 2) i``,
    and the blocks are coupled by ``-I``: each eigenvalue sits in one Jordan block of
    size k, which no permutation triangularises (LAPACK's balancing cannot isolate it).
    """
    edges = []
    for c in range(k):
        base = 1 + 3 * c
        for i in range(3):
            edges.append((base + i, base + (i + 1) % 3))
            edges.append((0 if c == 0 else base - 3 + i, base + i))
    return _adjacency(edges, 1 + 3 * k)


def test_jordan_block_breaks_sqrt_eps_but_not_the_certificate():
    lbar = _lbar(_chained_cycles(6))
    perm = np.random.default_rng(3).permutation(lbar.shape[0])  # labels in no useful order
    lbar = sp.csr_array(lbar[perm][:, perm])
    exact = np.array([1.0, 2.5 + np.sqrt(3) / 2 * 1j, 2.5 - np.sqrt(3) / 2 * 1j])  # by hand, above
    vals = np.linalg.eigvals(lbar.toarray())
    err = np.abs(vals[:, None] - exact[None, :]).min(axis=1).max()
    # a size-6 Jordan block moves by about eps^(1/6) ~ 2e-3 (M6 (c)); 100 sqrt(eps) = 1.5e-6
    # is far below that on any BLAS, so a "computed eigenvalue +- sqrt(eps)" bound is unsound here
    assert err > 100 * SQRT_EPS
    b = follower_bound(lbar)
    assert b.certified and b.components == 6 and b.largest == 3
    assert b.lower <= 1.0 and b.lower >= 1.0 - CLOSE


def test_large_strong_component_uses_the_sparse_estimate():
    # a 2,000-agent directed ring of followers (above DENSE_LIMIT), fed by the leader at one
    # agent, with chords: one strong component.  Reference: the Collatz-Wielandt upper bound
    # tau <= max_i (B w)_i / w_i for a positive w from an independent inverse iteration.
    n = 2001
    assert n - 1 > DENSE_LIMIT
    ring = [(i, i % (n - 1) + 1) for i in range(1, n)]
    chords = [(i, (i + 7) % (n - 1) + 1) for i in range(1, n, 5)]
    lbar = _lbar(_adjacency([(0, 1)] + ring + chords, n))
    b = follower_bound(lbar)
    lu = spla.splu(sp.csc_array(lbar))
    w = np.ones(n - 1)
    for _ in range(200):
        w = lu.solve(w / np.linalg.norm(w))
    assert np.all(w > 0)
    upper = float(np.max((lbar @ w) / w))
    assert b.certified and b.largest == n - 1
    assert b.lower <= upper and b.lower >= upper * (1 - CLOSE)


@pytest.mark.parametrize("name, low, high", [
    ("yf22", 5.53, 5.54),                   # docs/maths.md, table: 1 / min Re eig(Lbar) = 5.5301
    ("lemma3_counterexample", 5.045, 5.055),  # M5: 5.049 <= 12.70
])
def test_shipped_leader_follower_graphs(name, low, high):
    b = _config_bound(name)
    assert b.certified
    assert low <= b.c_bound <= high


def test_shipped_leaderless_graph():
    # ring 1..5 with chord 1->3: nonzero eigenvalues 1 +- i, 2, 2, the 2 defective (M6 (c)); the
    # source is the whole graph, bounded by certified discs around its grounded block's
    # eigenvalues (one Schur form, M20): the defective 2 gets a wide disc, 1 +- i a tight one
    b = _config_bound("yf22_leaderless")
    assert b.certified and "certified discs" in b.method
    assert 1.0 - CLOSE <= b.lower <= 1.0


def test_leaderless_with_downstream_components():
    # source: undirected pair {0, 1} (eigenvalues 0, 2); 2 hears 1 (singleton, degree 0.5);
    # {3, 4} a 2-cycle fed by 2: block [[1.5, -1], [-1, 1]] + ..., compare with dense
    edges = [(0, 1), (1, 0), (1, 2), (2, 3), (3, 4), (4, 3)]
    adj = _adjacency(edges, 5, [1.0, 1.0, 0.5, 0.5, 1.0, 1.0])
    lap = laplacian(adj)
    vals = np.linalg.eigvals(lap.toarray())
    nonzero = vals[np.abs(vals) > 1e-9]
    b = laplacian_bound(lap)
    assert b.certified and b.components == 3
    assert "source, symmetric" in b.method
    exact = float(nonzero.real.min())
    assert b.lower <= exact and b.lower >= exact * (1 - CLOSE)


def test_refusals_are_honest(monkeypatch):
    # two source components: a double zero eigenvalue, nothing to bound
    two = laplacian(_adjacency([(0, 1), (2, 3)], 4))
    b = laplacian_bound(two)
    assert not b.certified and b.lower == -np.inf and "2 source components" in b.why
    # a directed source ring above the limit of certified spectra: refused, with the reason,
    # before any factorisation (the limit lowered to 40 here)
    monkeypatch.setattr(spectrum, "CERTIFIED_LIMIT", 40)
    n = 41
    ring = laplacian(_adjacency([(i, (i + 1) % n) for i in range(n)], n))
    b = laplacian_bound(ring)
    assert not b.certified and b.c_bound is None and "41 agents, above the limit 40 of certified spectra" in b.why


def test_design_reports_the_certified_bound(config_designs):
    d = config_designs["yf22"]
    m = d.margins
    assert 5.53 <= m["spectral_c_bound"] <= 5.54
    assert "M-matrix certificate" in m["spectral_bound_method"]
    # never larger than Lemma 3's bound (M5)
    assert m["spectral_c_bound"] <= d.lemma3.c_min
    claim = d.document()["certificates"]["coupling"]["claims"]["spectral"]
    assert claim["method"] == "components: 1 of size 4 (M-matrix certificate)"
    from cdr_design.report import format_report

    line = next(x for x in format_report(d).splitlines() if x.strip().startswith("spectral: 1 / min Re eig"))
    assert float(line.split()[-3]) == pytest.approx(5.5301, abs=1e-4)  # printed to 6 digits


def test_a_degree_rounded_up_is_not_trusted():
    from fractions import Fraction

    from cdr_design.rules import EPS

    # follower 2 hears the leader (weight 1) and follower 1 (weight 0.75 eps): the stored
    # degree fl(1 + 0.75 eps) = 1 + eps is above the exact one, so the diagonal alone would
    # overstate the eigenvalue; follower 1 (degree 2) does not decide the minimum
    t = 0.75 * EPS
    adj = _adjacency([(0, 1), (0, 2), (1, 2)], 3, [2.0, 1.0, t])
    lbar = _lbar(adj)
    exact = Fraction(1) + Fraction(t)
    assert Fraction(float(lbar.diagonal()[1])) > exact
    b = follower_bound(lbar)
    assert b.certified and Fraction(b.lower) <= exact


def test_leaderless_design_reports_the_certified_bound(config_designs):
    m = config_designs["yf22_leaderless"].margins
    assert 1.0 <= m["spectral_c_bound"] <= 1.0 + CLOSE
    assert m["spectral_c_bound"] >= m["c_min"] * (1 - CLOSE)  # the same alpha, certified
    assert "certified discs" in m["spectral_bound_method"]


def test_a_negative_weight_is_not_a_z_matrix():
    # the component certificates need l_ij <= 0 off the diagonal; a negative edge weight breaks it
    b = follower_bound(_lbar(_adjacency([(0, 1), (1, 2), (2, 1)], 3, [1.0, 1.0, -0.5])))
    assert not b.certified and b.c_bound is None and "Z-matrix" in b.why


# ------------------------------- a bound that cannot be certified positive says what failed

#: A directed ring of 210 agents, i -> i + 1 (0-based), with 106 unit links, one link of weight
#: 1e5 and a weak chain of 103 links of weight 1e-3: strongly connected, least real part of a
#: nonzero eigenvalue of L 1.8543e-6 (a ring of unit weights has 1 - cos(2 pi / 210) = 4.5e-4).
RING_WEIGHTS = np.r_[np.ones(106), 1e5, np.full(103, 1e-3)]


def _ring(weights, extra: float = 0.0) -> sp.csr_array:
    """The ring's L (``extra = 0``), or its Lbar when a leader feeds agent 0 with weight ``extra``."""
    n = len(weights)
    lap = laplacian(_adjacency([(i, (i + 1) % n) for i in range(n)], n, weights))
    return sp.csr_array(lap + sp.diags_array([extra] + [0.0] * (n - 1))) if extra else lap


def least_root60(weights, extra: float = 0.0) -> float:
    """Re of the least nonzero eigenvalue of the ring's L (or Lbar), at 60 digits (python-flint).

    A weighted directed cycle has ``det(lambda I - L) = prod (d_i - lambda) - prod w_i`` (the
    identity and the N-cycle are the only permutations with nonzero products), with d_i the
    weight agent i receives (plus ``extra`` for agent 0).  So an eigenvalue solves ``F(lambda) =
    sum_i log(1 - lambda / d_i) - log(prod w / prod d) - 2 pi i m = 0``; near 0 the roots are
    ordered by |m|, and the least real part is at m = 0 when ``extra > 0`` (Lbar) and at m = 1
    (and its conjugate, m = -1) otherwise, L's m = 0 root being its zero eigenvalue.  Newton's
    method from the first-order root ``-(log(prod w / prod d) + 2 pi i m) / sum 1 / d_i``.
    """
    from flint import acb, arb, ctx

    old = ctx.dps
    ctx.dps = 60
    try:
        w = [arb(float(x)) for x in weights]
        d = [w[-1] + arb(float(extra))] + w[:-1]
        c0 = acb(w[-1] / d[0]).log() if extra else acb(0, 2) * arb.pi()  # m = 0, or m = 1
        lam = -c0 / sum((1 / di for di in d), arb(0))
        for _ in range(100):
            f = sum(((1 - lam / di).log() for di in d), acb(0)) - c0
            lam -= f / sum((-1 / (di - lam) for di in d), acb(0))
        return float(lam.real.mid())
    finally:
        ctx.dps = old


@pytest.mark.numerics
def test_leaderless_bound_with_a_heavy_link():
    """A ring of 210 with weights 1, 1e5 and 1e-3: the least real part is 1.8543e-6 > 0 (60
    digits).  The grounded block is kept as L_g - 1 l^T of stored entries (M20), so the Lyapunov
    certificate pays only for the rounding of its own products: it proves a positive bound below
    the true value (before issue 22 it paid eps ||R||_F ~ 3e-11 for a rounded dense R and proved
    only Re > -3.6e-7).  With the heavy link at 1e7 (true value 1.8543e-6 still) the proof's
    rounding wins: a proven bound, not a positive one, and the message says what failed."""
    lap = _ring(RING_WEIGHTS)
    true = least_root60(RING_WEIGHTS)
    assert true == pytest.approx(1.8543109775831662e-06, rel=1e-12)
    nz = np.linalg.eigvals(lap.toarray())
    nz = nz[np.abs(nz) > 1e-9]
    assert nz.real.min() == pytest.approx(true, rel=1e-3)  # dense eigensolver agrees
    bound = laplacian_bound(lap)
    assert bound.certified and 0.5 * true < bound.lower < true and "Lyapunov certificate" in bound.method
    heavy = RING_WEIGHTS.copy()
    heavy[106] = 1e7
    true = least_root60(heavy)
    bound = laplacian_bound(_ring(heavy))
    assert bound.certified and bound.lower <= 0 < true  # a proven bound, just not a positive one
    msg = bound.failure()
    assert msg.startswith("no positive lower bound on min Re eig could be certified for the strongly "
                          "connected component of agent 1 (size 210; the source component of L)")
    assert "the computed least real part of its nonzero eigenvalues is 1.85e-06" in msg
    assert "Lyapunov matrix of the grounded block" in msg
    assert bound.failure([f"a{i}" for i in range(210)]).count("agent a0 (size 210") == 1


@pytest.mark.numerics
def test_follower_bound_not_positive_says_what_failed():
    """The same ring as followers of a leader that feeds one of them with weight 1e-7 (and the heavy
    link at 1e7): every eigenvalue of Lbar has positive real part (an irreducible, diagonally
    dominant Z-matrix with a strict row: a nonsingular M-matrix), the least 9.7e-10 at 60 digits;
    the Collatz-Wielandt bound less the rounding of B w (2e-8 on the heavy row) is not positive."""
    weights = RING_WEIGHTS.copy()
    weights[106] = 1e7
    lbar = _ring(weights, extra=1e-7)
    true = least_root60(weights, extra=1e-7)
    assert 9.6e-10 < true < 9.8e-10
    assert np.linalg.eigvals(lbar.toarray()).real.min() == pytest.approx(true, rel=1e-2)
    bound = follower_bound(lbar)
    assert bound.certified and bound.lower <= 0 < true
    msg = bound.failure()
    assert msg.startswith("no positive lower bound on min Re eig could be certified for the strongly "
                          "connected component of agent 1 (size 210; a Z-matrix block)")
    assert "the computed least real part of its eigenvalues is 9.7e-10" in msg
    assert "Collatz-Wielandt" in msg or "least row sum" in msg
