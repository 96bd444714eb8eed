"""The integrators of the fixed-gain closed loop (cdr_design.simulation.integrators).

The accuracy contract (each route against the dense exact expm, 1e-6 relative to the
largest state over the run) is tested in tests/test_simulate.py; here the parts of the
series route and the stiff route's interface.  Tolerances: the series' coefficients
and its propagation are exact up to rounding (their error budget SERIES_RTOL is 1e-9),
so 1e-8 relative to the largest value is a wide margin that a missing or wrong term
(O(1e-3) and more) cannot pass."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
import scipy.sparse as sp

from cdr_design.simulation import integrators as ig
from cdr_design.simulation.operator import closed_loop
from cdr_design.simulation.simulator import simulate


def _plant(seed: int, n: int = 3, s: int = 2, m: int = 2, mismatch: float = 0.0):
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n)) - 2.0 * np.eye(n)
    B, S = rng.standard_normal((n, m)), np.array([[0.0, 1.5], [-1.5, 0.0]])[:s, :s]
    F, K = rng.standard_normal((m, s)), 0.3 * rng.standard_normal((m, n))
    D = B @ F + mismatch * rng.standard_normal((n, s))
    return dict(A=A, B=B, D=D, S=S, K=K, F=F, G_x=0.5 * rng.standard_normal((n, n)),
                G_w=0.5 * rng.standard_normal((s, n)))


def _digraph(N: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    adj = np.zeros((N, N))
    for i in range(1, N):
        for j in rng.choice(i, size=min(i, 2), replace=False):
            adj[i, j] = rng.uniform(0.5, 1.5)
    return adj


@pytest.mark.numerics
def test_series_terms_are_the_block_row_of_the_bidiagonal_exponential():
    """Phi_k = block (0, k) of expm(h [[M, C, 0..], [0, M, C, ..], ...]) (docs of the module)."""
    rng = np.random.default_rng(1)
    d, terms, h = 5, 7, 0.3
    M, C = rng.standard_normal((d, d)), rng.standard_normal((d, d))
    big = np.kron(np.eye(terms), M) + np.kron(np.eye(terms, k=1), C)
    want = scipy.linalg.expm(h * big)[:d]
    got = ig.series_terms(M, C, h, terms, weight=2.0)
    for k in range(terms):
        block = want[:, k * d:(k + 1) * d]
        assert np.abs(got[k] - block).max() <= 1e-10 * max(np.abs(block).max(), 1e-300) + 1e-15


@pytest.mark.numerics
@pytest.mark.parametrize("mismatch", [0.0, 0.2])
@pytest.mark.parametrize("leader", [None, 0])
def test_series_route_matches_dense_expm(mismatch, leader):
    """Leaderless and leader-follower, with D = B F exactly and with D != B F (then the
    series reads w too): the series against the dense expm, 1e-8 of the largest state."""
    p = _plant(2, mismatch=mismatch)
    N = 9
    adj = _digraph(N, 3)
    if leader is None:
        adj[0, 1] = 1.0  # agent 0 receives too: a leaderless network
    rng = np.random.default_rng(4)
    kw = dict(mode="leaderless" if leader is None else "leader-follower", A=p["A"], B=p["B"], S=p["S"],
              F=p["F"], D=p["D"], adjacency=adj, K=p["K"], G_x=p["G_x"], G_w=p["G_w"], c=4.0, c0=None,
              leader=leader, x0=rng.standard_normal((N, 3)), w0=rng.standard_normal((N, 2)),
              horizon=5.0, samples=26)
    dense, series = simulate(**kw, method="expm"), simulate(**kw, method="series")
    assert series.method.startswith("series:")
    for name in ("x", "w", "chi", "z"):
        a, b = getattr(series, name), getattr(dense, name)
        assert np.abs(a - b).max() <= 1e-8 * np.abs(dense.x).max(), name
    if leader is not None:
        assert np.all(series.chi[:, leader] == 0.0) and np.all(series.z[:, leader] == 0.0)


def test_error_coordinates():
    """T is its own inverse and maps q to [x, w, x - chi, w - z]; the coupling reads w only
    when D differs from B F."""
    for mismatch, reads_w in ((0.0, False), (1e-3, True)):
        p = _plant(5, mismatch=mismatch)
        op = closed_loop(**p, laplacian=sp.csr_matrix((2, 2)), c=1.0)
        T, J, I = ig._error_coordinates(op)
        n, s = 3, 2
        assert np.array_equal(T @ T, np.eye(2 * (n + s)))
        q = np.arange(1.0, 11.0)
        assert np.array_equal(T @ q, np.concatenate([q[:5], q[:3] - q[5:8], q[3:5] - q[8:]]))
        assert (n in J) is reads_w and list(I) == [0, 1, 2, 5, 6, 7, 8, 9]


def test_plan_keeps_the_remainder_within_budget_and_splits_strong_steps():
    p = _plant(6)
    L = sp.csr_matrix(np.diag(_digraph(30, 7).sum(axis=1)) - _digraph(30, 7))
    for c, h in ((1.0, 0.1), (200.0, 0.5)):
        op = closed_loop(**p, laplacian=L, c=c)
        plan = ig.plan_series(op, h, 100)
        assert plan.remainder <= ig.SERIES_RTOL / (100 * plan.substeps)
        kappa = ig.coupling_strength(op)
        assert plan.substeps >= kappa * h / ig.SERIES_STEP_STRENGTH
        assert plan.h * plan.substeps == pytest.approx(h, rel=1e-15)
    assert plan.substeps > 1  # the strong coupling (c = 200) took substeps


@pytest.mark.numerics
def test_bdf_propagate_returns_a_propagation_that_matches_expm():
    rng = np.random.default_rng(8)
    A = sp.csr_matrix(rng.standard_normal((12, 12)) - 4.0 * np.eye(12))
    y0 = rng.standard_normal(12)
    t = np.linspace(0.0, 2.0, 11)
    prop = ig.bdf_propagate(A, y0, t)
    want = np.array([scipy.linalg.expm(A.toarray() * tk) @ y0 for tk in t])
    assert prop.y.shape == (11, 12) and prop.rtol == ig.BDF_CLAIM and prop.label.startswith("bdf:")
    # BDF at rtol 1e-8 over 20 time constants: 1e-6 of the largest state (the contract)
    assert np.abs(prop.y - want).max() <= 1e-6 * np.abs(want).max()


@pytest.mark.parametrize("method", ["expm", "series", "stiff", "bdf"])
def test_every_route_reports_progress_up_to_one(method):
    p = _plant(9)
    adj = _digraph(8, 10)
    rng = np.random.default_rng(11)
    seen: list[float] = []
    simulate(mode="leader-follower", A=p["A"], B=p["B"], S=p["S"], F=p["F"], adjacency=adj, K=p["K"],
             G_x=p["G_x"], G_w=p["G_w"], c=2.0, c0=None, leader=0, x0=rng.standard_normal((8, 3)),
             w0=rng.standard_normal((8, 2)), horizon=2.0, samples=11, method=method, progress=seen.append)
    assert seen and all(0.0 <= f <= 1.0 for f in seen)
    if method != "bdf":  # BDF reports the times it evaluates, which need not be monotone
        assert seen == sorted(seen) and seen[-1] == 1.0


def test_a_series_that_cannot_converge_is_a_simulation_error():
    """Terms that overflow (a local block of 1e200) are exit 1 naming the route, not a hang."""
    from cdr_design.errors import SimulationError

    p = _plant(12)
    p["A"] = p["A"] * 1e200
    adj = _digraph(8, 13)
    with pytest.raises(SimulationError, match="the series integration failed on these numbers: "
                                              "FloatingPointError: the Laplacian series does not converge"):
        with np.errstate(all="ignore"):  # as the console scripts run
            simulate(mode="leader-follower", A=p["A"], B=p["B"], S=p["S"], F=p["F"], adjacency=adj, K=p["K"],
                     G_x=p["G_x"], G_w=p["G_w"], c=1.0, c0=None, leader=0, x0=np.ones((8, 3)),
                     w0=np.ones((8, 2)), horizon=1.0, samples=3, method="series")


def test_the_result_carries_the_stiff_engines_own_accuracy(monkeypatch):
    """The stiff route's rtol is what its Propagation says (the engine is swapped in one
    place, stiff_propagate), not a table entry; the series' is ROUTE_RTOL["series"]."""
    real = ig.stiff_propagate

    def engine(op, y0, t, *, progress=None, growth=None):
        prop = real(op, y0, t, progress=progress, growth=growth)
        return ig.Propagation(prop.y, "stiff: test engine", 3e-7)

    monkeypatch.setattr(ig, "stiff_propagate", engine)
    p = _plant(14)
    rng = np.random.default_rng(15)
    kw = dict(mode="leader-follower", A=p["A"], B=p["B"], S=p["S"], F=p["F"], adjacency=_digraph(6, 16),
              K=p["K"], G_x=p["G_x"], G_w=p["G_w"], c=2.0, c0=None, leader=0, x0=rng.standard_normal((6, 3)),
              w0=rng.standard_normal((6, 2)), horizon=1.0, samples=5)
    stiff = simulate(**kw, method="stiff")
    assert (stiff.method, stiff.rtol) == ("stiff: test engine", 3e-7)
    assert np.all(stiff.chi[:, 0] == 0.0)  # the leader's observer, zeroed after any engine
    assert simulate(**kw, method="series").rtol == ig.ROUTE_RTOL["series"]


def _stiff_kw(seed: int) -> dict:
    p = _plant(seed)
    rng = np.random.default_rng(seed + 1)
    return dict(mode="leader-follower", A=p["A"], B=p["B"], S=p["S"], F=p["F"], adjacency=_digraph(6, seed + 2),
                K=p["K"], G_x=p["G_x"], G_w=p["G_w"], c=50.0, c0=None, leader=0,
                x0=rng.standard_normal((6, 3)), w0=rng.standard_normal((6, 2)), horizon=2.0, samples=11)


def test_the_stiff_route_is_the_rational_propagator_and_matches_expm():
    kw = _stiff_kw(20)
    stiff, exact = simulate(**kw, method="stiff"), simulate(**kw, method="expm")
    assert not stiff.method.startswith("bdf")
    scale = np.abs(exact.x).max()
    assert np.abs(stiff.x - exact.x).max() <= 1e-6 * scale and np.abs(stiff.chi - exact.chi).max() <= 1e-6 * scale
    assert stiff.rtol <= 1e-6


def test_the_stiff_route_falls_back_to_bdf_and_says_why(monkeypatch):
    """A failure of the rational propagator (a SimulationError: singular LU, no attempt met
    its target) and a local mode it cannot resolve both give BDF, with the reason."""
    import cdr_design.simulation.stiff as stiff_module
    from cdr_design.errors import SimulationError

    kw = _stiff_kw(22)
    exact = simulate(**kw, method="expm")

    def broken(*args, **kwargs):
        raise SimulationError("simulation", "no attempt met the target (test)")

    monkeypatch.setattr(stiff_module, "propagate", broken)
    got = simulate(**kw, method="stiff")
    assert got.method.startswith("bdf:") and "rational propagator failed: no attempt met the target" in got.method
    assert np.abs(got.x - exact.x).max() <= 1e-6 * np.abs(exact.x).max()
    monkeypatch.undo()
    fast = dict(kw, S=np.array([[0.0, 2000.0], [-2000.0, 0.0]]))  # 200 rad per 0.2 s output step
    got = simulate(**fast, method="stiff")
    assert got.method.startswith("bdf:") and "rules.stiff_resolvable" in got.method
