"""Tests of ``cdr_design.simulation``: the true closed loop of the three designs.

The independent reference for the fixed-gain designs is the error-coordinate form of
the paper, assembled here with explicit loops and exponentiated densely: with
``e_i = [x_i - chi_i; w_i - z_i]``, ``A_H = [[A, D], [0, S]]``, ``H = [I, 0]``,
``G = [G_x; G_w]``, ``e' = (I kron A_H - c L kron G H) e`` (the sign of (15); docs/maths.md
M1: (14) has it wrong) and ``x_i' = (A - B K) x_i + B [K, F] e_i``; in the
leader-follower design the same holds for ``xbar_i = x_i - x_l`` and ``ebar`` with
``Lbar``, while the leader runs open loop, ``x_l' = A x_l + D w_l``.

Tolerances: "rtol r" below means ``|actual - expected| <= r * max|expected|``
elementwise (``assert_allclose`` with ``atol = r * max|expected|`` as well as
``rtol = r``), so that entries passing through zero are compared on the scale of
the whole trajectory.
"""

from __future__ import annotations

import dataclasses
import os

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg
import scipy.sparse as sp
from numpy.testing import assert_allclose

from cdr_design.errors import InputError, SimulationError, SpecError
from cdr_design.simulation import adaptive, problem
from cdr_design.simulation import simulator as sim
from cdr_design.simulation.simulator import simulate

# ------------------------------------------------------------------ test problems

YF22_A = np.array(
    [
        [-0.284, -23.096, 2.420, 9.913],
        [0.0, -4.117, 0.843, 0.272],
        [0.0, -33.884, -8.263, -19.543],
        [0.0, 0.0, 1.0, 0.0],
    ]
)
YF22_B = np.array([[20.168], [0.544], [-39.085], [0.0]])
YF22_S = np.array([[0.0, 2.0], [-2.0, 0.0]])  # omega = 2 rad/s (not given in the paper)
YF22_F = np.array([[1.0, 0.0]])
YF22_ADJ = np.array(
    [
        [0, 0, 0, 0, 0],
        [1, 0, 1, 0, 0],
        [0, 0, 0, 0, 1],
        [0, 1, 0, 0, 0],
        [0, 0, 0, 1, 0],
    ],
    dtype=float,
)


@dataclasses.dataclass(frozen=True)
class Plant:
    A: np.ndarray
    B: np.ndarray
    S: np.ndarray
    F: np.ndarray
    K: np.ndarray
    G: np.ndarray

    @property
    def n(self) -> int:
        return self.A.shape[0]

    @property
    def s(self) -> int:
        return self.S.shape[0]

    @property
    def D(self) -> np.ndarray:
        return self.B @ self.F

    @property
    def A_H(self) -> np.ndarray:
        return np.block([[self.A, self.D], [np.zeros((self.s, self.n)), self.S]])

    @property
    def H(self) -> np.ndarray:
        return np.hstack([np.eye(self.n), np.zeros((self.n, self.s))])


def observer_gain(A_H: np.ndarray, n: int) -> np.ndarray:
    """``G = Y H'`` with Y the stabilising Riccati solution (docs/maths.md, M3)."""
    H = np.hstack([np.eye(n), np.zeros((n, A_H.shape[0] - n))])
    Y = scipy.linalg.solve_continuous_are(A_H.T, H.T, np.eye(A_H.shape[0]), np.eye(n))
    return Y @ H.T


def make_plant(A, B, S, F, K) -> Plant:
    n, s = A.shape[0], S.shape[0]
    A_H = np.block([[A, B @ F], [np.zeros((s, n)), S]])
    return Plant(A, B, S, F, K, observer_gain(A_H, n))


def yf22() -> Plant:
    return make_plant(YF22_A, YF22_B, YF22_S, YF22_F, np.zeros((1, 4)))


def random_plant(seed: int) -> Plant:
    """n = 3, m = 2, s = 2, an open-loop unstable-ish A with an LQR gain K != 0."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((3, 3)) + 0.5 * np.eye(3)
    B = rng.standard_normal((3, 2))
    P = scipy.linalg.solve_continuous_are(A, B, np.eye(3), np.eye(2))
    K = B.T @ P
    S = np.array([[0.0, 1.5], [-1.5, 0.0]])
    F = rng.standard_normal((2, 2))
    return make_plant(A, B, S, F, K)


def rooted_digraph(N: int, leader: int, seed: int, extra: int = 0) -> np.ndarray:
    """Weighted digraph with a spanning tree rooted at ``leader``, who receives from no one."""
    rng = np.random.default_rng(seed)
    order = np.concatenate([[leader], rng.permutation(np.delete(np.arange(N), leader))])
    adj = np.zeros((N, N))
    for k in range(1, N):
        for j in rng.choice(order[:k], size=min(k, int(rng.integers(1, 4))), replace=False):
            adj[order[k], j] = rng.uniform(0.5, 1.5)
    followers = order[1:]
    for _ in range(extra):
        i, j = rng.choice(followers, size=2, replace=False)
        adj[i, j] = rng.uniform(0.5, 1.5)
    return adj


def undirected_graph(N: int, seed: int, weighted: bool = True) -> np.ndarray:
    """Connected undirected graph: a random tree plus N // 2 extra edges."""
    rng = np.random.default_rng(seed)
    adj = np.zeros((N, N))
    pairs = [(i, int(rng.integers(0, i))) for i in range(1, N)]
    pairs += [tuple(rng.choice(N, size=2, replace=False)) for _ in range(N // 2)]
    for i, j in pairs:
        adj[i, j] = adj[j, i] = rng.uniform(0.5, 2.0) if weighted else 1.0
    return adj


def laplacian(adj: np.ndarray) -> np.ndarray:
    return np.diag(adj.sum(axis=1)) - adj


def kwargs(plant: Plant, mode: str, adj, *, c=10.0, c0=None, leader=None, seed=0, horizon=5.0, samples=51):
    """Keyword arguments of ``simulate`` with seeded unit-scale initial states."""
    N = np.shape(adj)[0]
    rng = np.random.default_rng(seed)
    return dict(
        mode=mode,
        A=plant.A,
        B=plant.B,
        S=plant.S,
        F=plant.F,
        adjacency=sp.csr_matrix(adj),
        K=plant.K,
        G_x=plant.G[: plant.n],
        G_w=plant.G[plant.n :],
        c=None if mode == "adaptive" else c,
        c0=c0 if mode == "adaptive" else None,
        leader=leader if mode == "leader-follower" else None,
        x0=rng.standard_normal((N, plant.n)),
        w0=rng.standard_normal((N, plant.s)),
        horizon=horizon,
        samples=samples,
    )


def assert_close(actual, expected, r: float) -> None:
    """``|actual - expected| <= r * (|expected| + max|expected|)`` elementwise."""
    expected = np.asarray(expected)
    assert_allclose(actual, expected, rtol=r, atol=r * np.abs(expected).max())


def error_spectral_abscissa(plant: Plant, Lmat: np.ndarray, c: float) -> float:
    """Largest real part of eig(A_H - c lambda G H) over the nonzero eigenvalues of Lmat."""
    lams = np.linalg.eigvals(Lmat)
    lams = lams[np.abs(lams) > 1e-9]
    GH = plant.G @ plant.H
    return max(np.linalg.eigvals(plant.A_H - c * lam * GH).real.max() for lam in lams)


# ------------------------------------------------- independent error-coordinate solution


def reference_leaderless(plant: Plant, adj: np.ndarray, c: float, x0, w0, t: float):
    """(x, w, chi, z) at time t from expm of the dense (x, e, w) system, built with loops."""
    N, n, s = adj.shape[0], plant.n, plant.s
    ne = n + s
    Lmat = laplacian(adj)
    BKF = plant.B @ np.hstack([plant.K, plant.F])
    GH = plant.G @ plant.H
    dim = N * (n + ne + s)
    ox, oe, ow = 0, N * n, N * (n + ne)
    M = np.zeros((dim, dim))
    for i in range(N):
        xi, ei, wi = slice(ox + i * n, ox + (i + 1) * n), slice(oe + i * ne, oe + (i + 1) * ne), slice(ow + i * s, ow + (i + 1) * s)
        M[xi, xi] = plant.A - plant.B @ plant.K
        M[xi, ei] = BKF
        M[wi, wi] = plant.S
        M[ei, ei] += plant.A_H
        for j in range(N):
            ej = slice(oe + j * ne, oe + (j + 1) * ne)
            M[ei, ej] -= c * Lmat[i, j] * GH
    v0 = np.concatenate([x0.ravel(), np.hstack([x0, w0]).ravel(), w0.ravel()])
    v = scipy.linalg.expm(M * t) @ v0
    x = v[ox:oe].reshape(N, n)
    e = v[oe:ow].reshape(N, ne)
    w = v[ow:].reshape(N, s)
    return x, w, x - e[:, :n], w - e[:, n:]


def reference_leader_follower(plant: Plant, adj: np.ndarray, leader: int, c: float, x0, w0, t: float):
    """(x, w, chi, z) at time t from expm of the dense (x_l, w_l, xbar, ebar, wbar) system."""
    N, n, s = adj.shape[0], plant.n, plant.s
    ne = n + s
    fol = [i for i in range(N) if i != leader]
    Nf = len(fol)
    Lbar = laplacian(adj)[np.ix_(fol, fol)]
    BKF = plant.B @ np.hstack([plant.K, plant.F])
    GH = plant.G @ plant.H
    ox, oe, ow = n + s, n + s + Nf * n, n + s + Nf * (n + ne)
    dim = n + s + Nf * (n + ne + s)
    M = np.zeros((dim, dim))
    M[:n, :n], M[:n, n : n + s], M[n : n + s, n : n + s] = plant.A, plant.D, plant.S
    for a in range(Nf):
        xa, ea, wa = slice(ox + a * n, ox + (a + 1) * n), slice(oe + a * ne, oe + (a + 1) * ne), slice(ow + a * s, ow + (a + 1) * s)
        M[xa, xa] = plant.A - plant.B @ plant.K
        M[xa, ea] = BKF
        M[wa, wa] = plant.S
        M[ea, ea] += plant.A_H
        for b in range(Nf):
            M[ea, oe + b * ne : oe + (b + 1) * ne] -= c * Lbar[a, b] * GH
    xbar0, wbar0 = x0[fol] - x0[leader], w0[fol] - w0[leader]
    v0 = np.concatenate([x0[leader], w0[leader], xbar0.ravel(), np.hstack([xbar0, wbar0]).ravel(), wbar0.ravel()])
    v = scipy.linalg.expm(M * t) @ v0
    xl, wl = v[:n], v[n : n + s]
    xbar, ebar, wbar = v[ox:oe].reshape(Nf, n), v[oe:ow].reshape(Nf, ne), v[ow:].reshape(Nf, s)
    x, w, chi, z = np.zeros((N, n)), np.zeros((N, s)), np.zeros((N, n)), np.zeros((N, s))
    x[leader], w[leader] = xl, wl
    x[fol], w[fol] = xbar + xl, wbar + wl
    chi[fol], z[fol] = xbar - ebar[:, :n], wbar - ebar[:, n:]
    return x, w, chi, z


CASES = {
    "yf22": lambda: (yf22(), YF22_ADJ, 0),
    "random": lambda: (random_plant(1), rooted_digraph(7, leader=3, seed=2, extra=4), 3),
}


# ---------------------------------------------------------------------------- (1)


@pytest.mark.numerics
@pytest.mark.parametrize("method", ["expm", "series", "sparse"])
@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("mode", ["leaderless", "leader-follower"])
def test_fixed_gain_matches_independent_error_coordinates(mode, case, method):
    """Whole state at t = horizon and mid-horizon vs dense expm in (x, e, w); rtol 1e-8."""
    plant, adj, leader = CASES[case]()
    kw = kwargs(plant, mode, adj, c=10.0, leader=leader, seed=3, horizon=6.0, samples=61)
    res = simulate(**kw, method=method)
    assert res.method.startswith(method)
    for k in (30, 60):
        if mode == "leaderless":
            ref = reference_leaderless(plant, adj, 10.0, kw["x0"], kw["w0"], res.t[k])
        else:
            ref = reference_leader_follower(plant, adj, leader, 10.0, kw["x0"], kw["w0"], res.t[k])
        got = np.concatenate([res.x[k], res.w[k], res.chi[k], res.z[k]], axis=1)
        assert_close(got, np.concatenate(ref, axis=1), 1e-8)


def test_initial_state_and_time_grid():
    plant, adj, _ = CASES["random"]()
    kw = kwargs(plant, "leaderless", adj, horizon=2.5, samples=11)
    res = simulate(**kw)
    assert_allclose(res.t, np.linspace(0.0, 2.5, 11), rtol=0, atol=0)
    assert_allclose(res.x[0], kw["x0"], rtol=0, atol=0)
    assert_allclose(res.w[0], kw["w0"], rtol=0, atol=0)
    assert np.all(res.chi[0] == 0) and np.all(res.z[0] == 0)
    N, n, s, m = 7, plant.n, plant.s, plant.B.shape[1]
    assert (res.x.shape, res.w.shape, res.chi.shape, res.z.shape, res.u.shape) == (
        (11, N, n),
        (11, N, s),
        (11, N, n),
        (11, N, s),
        (11, N, m),
    )
    assert res.gains is None and res.edges is None and res.leader is None


@pytest.mark.numerics
@pytest.mark.parametrize("mode", ["leaderless", "leader-follower"])
def test_input_matches_the_independent_observer_states(mode):
    """u_i = -K chi_i - F z_i (K != 0 here), against chi, z of the independent
    error-coordinate solution (not the simulator's own chi, z); rtol 1e-8 as above.
    The leader's input is exactly zero."""
    plant, adj, leader = CASES["random"]()
    kw = kwargs(plant, mode, adj, leader=leader, seed=4, horizon=2.0, samples=21)
    res = simulate(**kw)
    assert np.abs(plant.K).max() > 0.1
    for k in (5, 20):
        if mode == "leaderless":
            _, _, chi, z = reference_leaderless(plant, adj, 10.0, kw["x0"], kw["w0"], res.t[k])
        else:
            _, _, chi, z = reference_leader_follower(plant, adj, leader, 10.0, kw["x0"], kw["w0"], res.t[k])
        want = -chi @ plant.K.T - z @ plant.F.T
        if mode == "leader-follower":
            want[leader] = 0.0
            assert np.all(res.u[k, leader] == 0.0)
        assert_close(res.u[k], want, 1e-8)


def test_result_is_frozen_and_read_only():
    plant, adj, _ = CASES["yf22"]()
    res = simulate(**kwargs(plant, "leaderless", adj, horizon=1.0, samples=5))
    with pytest.raises(dataclasses.FrozenInstanceError):
        res.mode = "adaptive"  # type: ignore[misc]
    with pytest.raises(ValueError):
        res.x[0, 0, 0] = 1.0


def test_states_are_views_of_one_array_and_u_is_computed_from_them():
    """No copies of the trajectories: x, w, chi, z share one (T, N, d) buffer; u is
    recomputed on access, -K chi - F z, exactly zero for the leader."""
    plant, adj, leader = CASES["random"]()
    res = simulate(**kwargs(plant, "leader-follower", adj, leader=leader, horizon=1.0, samples=5))
    base = res.x.base
    assert base is not None and all(getattr(res, k).base is base for k in ("w", "chi", "z"))
    assert base.shape == (5, 7, 2 * (plant.n + plant.s)) and not base.flags.writeable
    want = -(res.chi @ plant.K.T) - res.z @ plant.F.T
    want[:, leader] = 0.0
    assert np.array_equal(res.u, want) and res.u is not res.u


def test_adaptive_run_reports_progress():
    seen = []
    simulate(**_sym_base(), progress=seen.append)
    assert seen and 0.0 <= min(seen) and max(seen) <= 1.0 and max(seen) > 0.9


# ---------------------------------------------------------------------------- (2)


@pytest.mark.numerics
@pytest.mark.parametrize("mode", ["leaderless", "leader-follower"])
@pytest.mark.parametrize("method, c", [("series", 5.0), ("series", 60.0), ("sparse", 5.0), ("stiff", 60.0),
                                       ("bdf", 60.0)])
def test_sparse_routes_match_expm_on_moderate_network(mode, method, c):
    """40 agents (<= 400 states), 10 s, 101 samples: the Laplacian series (also at a
    large c, where it takes substeps), expm_multiply, and BDF with a large (stiff) c,
    each against dense expm to rtol 1e-6."""
    plant = random_plant(4)
    adj = rooted_digraph(40, leader=0, seed=5, extra=20)
    kw = kwargs(plant, mode, adj, c=c, leader=0, seed=6, horizon=10.0, samples=101)
    dense = simulate(**kw, method="expm")
    other = simulate(**kw, method=method)
    assert other.method.startswith(method)
    for name in ("x", "w", "chi", "z", "u"):
        assert_close(getattr(other, name), getattr(dense, name), 1e-6)


def test_auto_method_picks_the_stiff_route_when_the_coupling_is_strong():
    """Above EXPM_MAX_STATES the choice follows kappa * horizon (kappa the coupling strength)."""
    from cdr_design.simulation.integrators import choose_integrator

    n = sim.EXPM_MAX_STATES + 1
    limit = sim.SERIES_MAX_STRENGTH_TIME
    assert choose_integrator(n, 10.0, 0.99 * limit / 10.0) == "series"
    assert choose_integrator(n, 10.0, 1.01 * limit / 10.0) == "stiff"
    assert choose_integrator(n - 1, 10.0, 1e9) == "expm"


def test_a_large_c_sends_auto_to_the_stiff_route():
    """The same network at c = 1 and at the c that makes kappa T ten times the limit
    (kappa is linear in c): series, then the stiff route."""
    from cdr_design.simulation.integrators import coupling_strength
    from cdr_design.simulation.operator import closed_loop

    plant = random_plant(7)
    d = 2 * (plant.n + plant.s)
    adj = rooted_digraph(sim.EXPM_MAX_STATES // d + 1, leader=0, seed=8)
    L = sp.csr_matrix(np.diag(adj.sum(axis=1)) - adj)
    n = plant.n
    op = closed_loop(plant.A, plant.B, plant.D, plant.S, plant.K, plant.F, plant.G[:n], plant.G[n:], L, 1.0)
    stiff_c = 10.0 * sim.SERIES_MAX_STRENGTH_TIME / (coupling_strength(op) * 0.2)
    routes = [simulate(**kwargs(plant, "leaderless", adj, c=c, horizon=0.2, samples=3)).method.split(":")[0]
              for c in (1.0, stiff_c)]
    assert routes == ["series", "stiff"]


def test_auto_method_switches_at_expm_max_states():
    plant = random_plant(7)
    d = 2 * (plant.n + plant.s)
    small = rooted_digraph(sim.EXPM_MAX_STATES // d, leader=0, seed=8)
    large = rooted_digraph(sim.EXPM_MAX_STATES // d + 1, leader=0, seed=8)
    for adj, expected in ((small, "expm"), (large, "series")):
        res = simulate(**kwargs(plant, "leaderless", adj, horizon=0.2, samples=3))
        assert res.method.startswith(expected)


# ---------------------------------------------------------------------------- (3)


@pytest.mark.numerics
def test_yf22_gain_conditions_hold():
    """The test design is a valid one: c = 10 >= 1/alpha and >= 2 p_max / r0 (P = diag(Lbar^-T 1))."""
    Lmat = laplacian(YF22_ADJ)
    lams = np.linalg.eigvals(Lmat)
    alpha = lams[np.abs(lams) > 1e-9].real.min()
    assert_allclose(alpha, 0.18083, atol=5e-6)
    Lbar = Lmat[1:, 1:]
    P = np.diag(np.linalg.solve(Lbar.T, np.ones(4)))
    r0 = np.linalg.eigvalsh(P @ Lbar + Lbar.T @ P).min()
    assert_allclose(r0, 1.799, atol=1e-3)  # docs/maths.md, M5
    assert 10.0 >= 1.0 / alpha and 10.0 >= 2.0 * P.max() / r0
    plant = yf22()
    assert np.linalg.eigvals(plant.A).real.max() < 0  # K = 0
    assert error_spectral_abscissa(plant, Lmat, 10.0) < 0
    assert np.linalg.eigvals(np.kron(np.eye(4), plant.A_H) - 10.0 * np.kron(Lbar, plant.G @ plant.H)).real.max() < 0


@pytest.mark.parametrize(
    "mode, adj, extra",
    [
        ("leaderless", YF22_ADJ, {}),
        ("leader-follower", YF22_ADJ, {"leader": 0}),
        ("adaptive", ((YF22_ADJ + YF22_ADJ.T) > 0).astype(float), {"c0": 1.0}),
    ],
)
def test_yf22_reaches_consensus_and_observers_converge(mode, adj, extra):
    """Disagreement(T) / disagreement(0) < 1e-3; observer error(T) / error(0) < 1e-6."""
    res = simulate(**kwargs(yf22(), mode, adj, seed=11, horizon=40.0, samples=401, **extra))
    dis, err = res.disagreement, res.observer_error
    assert dis[-1] / dis[0] < 1e-3
    assert err[-1] / err[0] < 1e-6
    assert dis.shape == err.shape == res.t.shape


@pytest.mark.numerics
def test_disagreement_and_observer_error_definitions():
    plant, adj, leader = CASES["random"]()
    res = simulate(**kwargs(plant, "leader-follower", adj, leader=leader, horizon=1.0, samples=6))
    k = 3
    dis = max(np.linalg.norm(res.x[k, i] - res.x[k, leader]) for i in range(7))
    err = max(
        np.linalg.norm(
            np.concatenate([res.x[k, i] - res.x[k, leader] - res.chi[k, i], res.w[k, i] - res.w[k, leader] - res.z[k, i]])
        )
        for i in range(7)
        if i != leader
    )
    assert_allclose([res.disagreement[k], res.observer_error[k]], [dis, err], rtol=1e-12)
    res = simulate(**kwargs(plant, "leaderless", adj, horizon=1.0, samples=6))
    e = np.concatenate([res.x[k] - res.chi[k], res.w[k] - res.z[k]], axis=1)
    xm, em = res.x[k].mean(axis=0), e.mean(axis=0)
    dis = max(np.linalg.norm(res.x[k, i] - xm) for i in range(7))
    err = max(np.linalg.norm(e[i] - em) for i in range(7))
    assert_allclose([res.disagreement[k], res.observer_error[k]], [dis, err], rtol=1e-12)


# ---------------------------------------------------------------------------- (4)


@pytest.mark.numerics
@pytest.mark.parametrize("case", sorted(CASES))
def test_leader_runs_open_loop_and_keeps_its_disturbance(case):
    """u_leader == 0 exactly; x_leader = open-loop disturbed response (rtol 1e-9); followers track it."""
    plant, adj, leader = CASES[case]()
    kw = kwargs(plant, "leader-follower", adj, leader=leader, seed=12, horizon=30.0, samples=301)
    res = simulate(**kw)
    assert res.leader == leader
    assert np.all(res.u[:, leader] == 0.0)
    assert np.all(res.chi[:, leader] == 0.0) and np.all(res.z[:, leader] == 0.0)
    n, s = plant.n, plant.s
    M = np.block([[plant.A, plant.D], [np.zeros((s, n)), plant.S]])
    v0 = np.concatenate([kw["x0"][leader], kw["w0"][leader]])
    checked = np.arange(0, 301, 25)  # few dense expm calls: they are slow under BLAS contention
    open_loop = np.array([scipy.linalg.expm(M * res.t[k]) @ v0 for k in checked])
    assert_close(np.concatenate([res.x[checked, leader], res.w[checked, leader]], axis=1), open_loop, 1e-9)
    # Its disturbance is not rejected: far from the undisturbed response at the end...
    tail = np.arange(271, 301, 3)
    undisturbed = np.array([scipy.linalg.expm(plant.A * res.t[k]) @ kw["x0"][leader] for k in tail])
    gap = np.linalg.norm(res.x[tail, leader] - undisturbed, axis=1).max()
    assert gap > 0.1 * np.linalg.norm(kw["w0"][leader])
    # ... while the followers track the disturbed leader.
    assert res.disagreement[-1] < 1e-3 * gap


# ---------------------------------------------------------------------------- (5)


def naive_adaptive_rhs(plant: Plant, adj: np.ndarray, edges: list[tuple[int, int]]):
    """(27)-(29) written agent by agent and edge by edge; y as documented in simulate."""
    N, n, s, E = adj.shape[0], plant.n, plant.s, len(edges)
    Gx, Gw = plant.G[:n], plant.G[n:]
    index = {}
    for e, (i, j) in enumerate(edges):
        index[(i, j)] = index[(j, i)] = e

    def rhs(_t, y):
        x = y[: N * n].reshape(N, n)
        w = y[N * n : N * (n + s)].reshape(N, s)
        chi = y[N * (n + s) : N * (2 * n + s)].reshape(N, n)
        z = y[N * (2 * n + s) : N * 2 * (n + s)].reshape(N, s)
        c = y[N * 2 * (n + s) :]
        assert c.size == E
        dx, dw, dchi, dz, dc = (np.zeros_like(a) for a in (x, w, chi, z, c))
        for i in range(N):
            rho_i = x[i] - chi[i]
            acc = np.zeros(n)
            for j in range(N):
                if adj[i, j] != 0:
                    acc += c[index[(i, j)]] * adj[i, j] * (rho_i - (x[j] - chi[j]))
            u = -plant.K @ chi[i] - plant.F @ z[i]
            dx[i] = plant.A @ x[i] + plant.B @ u + plant.D @ w[i]
            dw[i] = plant.S @ w[i]
            dchi[i] = (plant.A - plant.B @ plant.K) @ chi[i] + Gx @ acc
            dz[i] = plant.S @ z[i] + Gw @ acc
        for e, (i, j) in enumerate(edges):
            d = (x[j] - chi[j]) - (x[i] - chi[i])
            dc[e] = d @ d
        return np.concatenate([dx.ravel(), dw.ravel(), dchi.ravel(), dz.ravel(), dc])

    return rhs


def agent_major(y: np.ndarray, N: int, n: int, s: int) -> np.ndarray:
    """``[x (N n), w (N s), chi (N n), z (N s), c]`` reordered to ``[X.ravel(), c]``, X (N, 2(n+s))."""
    cuts = np.cumsum([N * n, N * s, N * n, N * s])
    x, w, chi, z, c = np.split(y, cuts)
    X = np.concatenate([x.reshape(N, n), w.reshape(N, s), chi.reshape(N, n), z.reshape(N, s)], axis=1)
    return np.concatenate([X.ravel(), c])


def upper_edges(adj: np.ndarray) -> list[tuple[int, int]]:
    return [(i, j) for i in range(adj.shape[0]) for j in range(i + 1, adj.shape[0]) if adj[i, j] != 0]


@pytest.mark.numerics
def test_adaptive_rhs_matches_naive_loops():
    """Vectorised RHS vs per-agent / per-edge loops at random states (weighted graph); rtol 1e-12."""
    plant = random_plant(13)
    adj = undirected_graph(8, seed=14, weighted=True)
    edges, weights = adaptive._undirected_edges(sp.csr_matrix(adj))
    assert [tuple(e) for e in edges] == upper_edges(adj)
    assert_allclose(weights, [adj[i, j] for i, j in edges], rtol=0, atol=0)
    fast = adaptive._make_adaptive_rhs(
        plant.A, plant.B, plant.D, plant.S, plant.K, plant.F, plant.G[:3], plant.G[3:], edges, weights, 8
    )
    slow = naive_adaptive_rhs(plant, adj, upper_edges(adj))
    rng = np.random.default_rng(15)
    for _ in range(3):
        y = rng.standard_normal(8 * 2 * (plant.n + plant.s) + len(edges))
        y[-len(edges) :] = rng.uniform(0.1, 5.0, len(edges))
        # the simulator's state is agent-major [x, w, chi, z] per agent; the naive one block-major
        assert_close(fast(0.0, agent_major(y, 8, plant.n, plant.s)),
                     agent_major(slow(0.0, y), 8, plant.n, plant.s), 1e-12)


@pytest.mark.numerics
def test_adaptive_trajectory_matches_naive_integration():
    """simulate(mode="adaptive") vs solve_ivp of the naive RHS (same method and tolerances); rtol 1e-6."""
    plant = random_plant(16)
    adj = undirected_graph(6, seed=17, weighted=True)
    kw = kwargs(plant, "adaptive", adj, c0=0.5, seed=18, horizon=4.0, samples=41)
    res = simulate(**kw)
    assert adaptive.ADAPTIVE_METHOD in res.method
    edges = upper_edges(adj)
    N, n, s = 6, plant.n, plant.s
    y0 = np.concatenate([kw["x0"].ravel(), kw["w0"].ravel(), np.zeros(N * (n + s)), np.full(len(edges), 0.5)])
    sol = scipy.integrate.solve_ivp(
        naive_adaptive_rhs(plant, adj, edges),
        (0.0, 4.0),
        y0,
        method=adaptive.ADAPTIVE_METHOD,
        t_eval=res.t,
        rtol=adaptive.ADAPTIVE_RTOL,
        atol=adaptive.ADAPTIVE_ATOL,
    )
    Y = sol.y.T
    T = res.t.size
    cuts = np.cumsum([N * n, N * s, N * n, N * s])
    x, w, chi, z, c = np.split(Y, cuts, axis=1)
    assert_close(res.x, x.reshape(T, N, n), 1e-6)
    assert_close(res.w, w.reshape(T, N, s), 1e-6)
    assert_close(res.chi, chi.reshape(T, N, n), 1e-6)
    assert_close(res.z, z.reshape(T, N, s), 1e-6)
    assert_close(res.gains, c, 1e-6)


def test_adaptive_gains_monotone_symmetric_bounded_and_settling():
    plant = yf22()
    adj = undirected_graph(6, seed=19, weighted=False)
    res = simulate(**kwargs(plant, "adaptive", adj, c0=0.2, seed=20, horizon=40.0, samples=401))
    g = res.gains
    E = int(np.count_nonzero(np.triu(adj, 1)))
    # one gain per undirected edge, i < j, covering both directions of every link
    assert g.shape == (401, E) and res.edges.shape == (E, 2)
    assert np.all(res.edges[:, 0] < res.edges[:, 1])
    links = {(int(i), int(j)) for i, j in res.edges} | {(int(j), int(i)) for i, j in res.edges}
    assert links == {(int(i), int(j)) for i, j in zip(*np.nonzero(adj))}
    assert_allclose(g[0], 0.2, rtol=0, atol=0)
    # nondecreasing (up to interpolation rounding), bounded, settled
    assert np.all(np.diff(g, axis=0) >= -1e-9 * g.max())
    assert np.all(g[-1] > 0.2) and np.all(np.isfinite(g)) and g.max() < 1e3
    tail = g[-1] - g[int(0.9 * (g.shape[0] - 1))]
    assert np.all(tail <= 1e-6 * g[-1])
    assert res.disagreement[-1] / res.disagreement[0] < 1e-3


def test_adaptive_is_fully_distributed_regardless_of_c0():
    """Zero initial gains still reach consensus on the undirected YF-22 graph."""
    adj = ((YF22_ADJ + YF22_ADJ.T) > 0).astype(float)
    res = simulate(**kwargs(yf22(), "adaptive", adj, c0=0.0, seed=21, horizon=40.0, samples=201))
    assert res.disagreement[-1] / res.disagreement[0] < 1e-3
    assert np.all(res.gains[-1] > 0)


# ---------------------------------------------------------------------------- (6)


def _base(mode="leader-follower"):
    return kwargs(yf22(), mode, YF22_ADJ, leader=0, c0=1.0, horizon=1.0, samples=3)


def _sym_base():
    return kwargs(yf22(), "adaptive", ((YF22_ADJ + YF22_ADJ.T) > 0).astype(float), c0=1.0, horizon=1.0, samples=3)


@pytest.mark.parametrize(
    "change, message",
    [
        ({"x0": np.zeros((4, 4))}, r"^x0: expected \(5, 4\), found \(4, 4\)$"),
        ({"w0": np.zeros((5, 3))}, r"^w0: expected \(5, 2\), found \(5, 3\)$"),
        ({"A": np.zeros((4, 3))}, r"^A: expected \(4, 4\), found \(4, 3\)$"),
        ({"A": np.zeros(4)}, r"^A: expected \(\?, \?\), found \(4,\)$"),
        ({"B": np.zeros((3, 1))}, r"^B: expected \(4, \?\), found \(3, 1\)$"),
        ({"S": np.zeros((2, 3))}, r"^S: expected \(2, 2\), found \(2, 3\)$"),
        ({"F": np.zeros((2, 2))}, r"^F: expected \(1, 2\), found \(2, 2\)$"),
        ({"K": np.zeros((4, 1))}, r"^K: expected \(1, 4\), found \(4, 1\)$"),
        ({"G_x": np.zeros((4, 2))}, r"^G_x: expected \(4, 4\), found \(4, 2\)$"),
        ({"G_w": np.zeros((4, 2))}, r"^G_w: expected \(2, 4\), found \(4, 2\)$"),
        ({"A": np.full((4, 4), np.nan)}, r"^A: entries must be finite"),
        ({"adjacency": sp.csr_matrix(np.ones((5, 4)))}, r"^adjacency: expected a square"),
        ({"adjacency": sp.csr_matrix(-YF22_ADJ)}, r"^adjacency: weights must be finite and nonnegative"),
        ({"adjacency": sp.csr_matrix(YF22_ADJ + np.eye(5))}, r"^adjacency: diagonal must be zero"),
        ({"adjacency": sp.csr_matrix(YF22_ADJ.T)}, r"^adjacency: the leader \(agent 0\) must receive from no one"),
        ({"mode": "leaderfollower"}, r"^mode: expected one of"),
        ({"method": "rk4"}, r"^method: expected one of"),
        ({"c": None}, r"^c: expected a real number"),
        ({"c": -1.0}, r"^c: expected a finite positive number"),
        ({"c": float("inf")}, r"^c: expected a finite positive number"),
        ({"c0": 1.0}, r"^c0: only used by the adaptive design"),
        ({"leader": None}, r"^leader: expected an agent index in \[0, 5\)"),
        ({"leader": 5}, r"^leader: expected an agent index in \[0, 5\)"),
        ({"leader": True}, r"^leader: expected an agent index"),
        ({"horizon": 0.0}, r"^horizon: expected a finite positive number"),
        ({"samples": 1}, r"^samples: expected an integer >= 2"),
        ({"samples": 10.0}, r"^samples: expected an integer >= 2"),
    ],
)
def test_invalid_input_names_the_argument(change, message):
    kw, change = _base(), dict(change)
    method = change.pop("method", "auto")
    kw.update(change)
    with pytest.raises(InputError, match=message) as err:
        simulate(**kw, method=method)
    assert err.value.field == message.lstrip("^").split(":")[0] and err.value.exit_code == 2


@pytest.mark.parametrize(
    "mode, change, message",
    [
        ("leaderless", {"leader": 0}, r"^leader: only used by the leader-follower design"),
        ("leaderless", {"c0": 1.0}, r"^c0: only used by the adaptive design"),
        ("adaptive", {"c": 10.0}, r"^c: not used by the adaptive design"),
        ("adaptive", {"c0": -0.5}, r"^c0: expected a finite nonnegative number"),
        ("adaptive", {"adjacency": sp.csr_matrix(YF22_ADJ)}, r"^adjacency: the adaptive design needs an undirected"),
    ],
)
def test_invalid_mode_parameters(mode, change, message):
    kw = _sym_base() if mode == "adaptive" else _base(mode)
    kw.update(change)
    with pytest.raises(SpecError, match=message) as err:
        simulate(**kw)
    assert err.value.field == message.lstrip("^").split(":")[0]


@pytest.mark.parametrize("method", ["expm", "sparse"])
def test_adaptive_rejects_lti_methods(method):
    with pytest.raises(InputError, match=r"^method: the adaptive design is nonlinear"):
        simulate(**_sym_base(), method=method)


class _Failed:
    success = False
    status = -1  # solve_ivp's "integration step failed"
    message = "Required step size is less than spacing between numbers."


@pytest.mark.parametrize("mode, method", [("leaderless", "bdf"), ("adaptive", "auto")])
def test_integration_failure_is_a_simulation_error(monkeypatch, mode, method):
    """solve_ivp giving up (BDF, or the adaptive RK45) is exit 1 with its message, never a
    bare RuntimeError (exit 3)."""
    monkeypatch.setattr(sim.scipy.integrate, "solve_ivp", lambda *a, **k: _Failed())
    kw = _sym_base() if mode == "adaptive" else _base(mode)
    with pytest.raises(SimulationError, match="integration failed.*less than spacing") as err:
        simulate(**kw, method=method)
    assert err.value.exit_code == 1


@pytest.mark.parametrize("method", ["expm", "sparse", "bdf"])
def test_numerical_failure_inside_an_integrator_is_a_simulation_error(monkeypatch, method):
    def broken(*args, **kwargs):
        raise np.linalg.LinAlgError("singular matrix")

    target = {"expm": (sim.scipy.linalg, "expm"), "sparse": (sim.scipy.sparse.linalg, "expm_multiply"),
              "bdf": (sim.scipy.integrate, "solve_ivp")}[method]
    monkeypatch.setattr(*target, broken)
    with pytest.raises(SimulationError, match=rf"the {method} integration failed on these numbers: "
                                              r"LinAlgError: singular matrix"):
        simulate(**_base("leaderless"), method=method)


def test_undirected_edges_take_the_mean_of_two_weights_within_the_rule():
    adj = np.zeros((3, 3))
    adj[0, 1], adj[1, 0] = 1.0, 1.0 + 2 * np.finfo(float).eps  # within 4 ulps: undirected
    adj[1, 2] = adj[2, 1] = 0.5
    edges, weights = adaptive._undirected_edges(sp.csr_matrix(adj))
    assert [tuple(e) for e in edges] == [(0, 1), (1, 2)]
    assert weights[0] == 1.0 + np.finfo(float).eps and weights[1] == 0.5


def test_dense_adjacency_and_mode_enum_like_strings_are_accepted():
    """A dense adjacency works like a sparse one; a str subclass (str-Enum) mode is normalised."""

    class ModeStr(str):
        pass

    kw = _base()
    res_sparse = simulate(**kw)
    kw.update(adjacency=YF22_ADJ, mode=ModeStr("leader-follower"))
    res_dense = simulate(**kw)
    assert res_dense.mode == "leader-follower" and type(res_dense.mode) is str
    assert_allclose(res_dense.x, res_sparse.x, rtol=0, atol=0)


# ------------------------------------------------------------- slow: 1,000-agent timing


@pytest.mark.skipif(not os.environ.get("CDR_SLOW_TESTS"), reason="set CDR_SLOW_TESTS=1 to run")
def test_thousand_agent_leader_follower_runs_fast():
    import time

    rng = np.random.default_rng(0)
    N = 1000
    rows, cols = [], []
    for i in range(1, N):
        for j in rng.choice(i, size=min(i, int(rng.integers(1, 4))), replace=False):
            rows.append(i)
            cols.append(j)
    adj = sp.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(N, N))
    plant = yf22()
    A_H = plant.A_H
    H = plant.H
    Y = scipy.linalg.solve_continuous_are(A_H.T, H.T, 3.0 * np.eye(6), np.eye(4))
    plant = dataclasses.replace(plant, G=Y @ H.T)  # ||G|| about 9.5
    kw = kwargs(plant, "leader-follower", adj, c=10.0, leader=0, seed=0, horizon=40.0, samples=401)
    start = time.perf_counter()
    res = simulate(**kw)
    elapsed = time.perf_counter() - start
    assert res.method.startswith("series")
    assert res.disagreement[-1] / res.disagreement[0] < 1e-3
    print(f"1,000-agent leader-follower, 40 s: {elapsed:.1f} s ({res.method})")


@pytest.mark.numerics
def test_adaptive_jacobian_matches_central_differences():
    """The stiff route's exact sparse Jacobian, against central differences of the rhs."""
    rng = np.random.default_rng(1)
    N, n, s, m = 4, 2, 3, 2
    A, B, D, S = (rng.standard_normal(shape) for shape in [(n, n), (n, m), (n, s), (s, s)])
    K, F, Gx, Gw = (rng.standard_normal(shape) for shape in [(m, n), (m, s), (n, n), (s, n)])
    edges = np.array([[0, 1], [1, 2], [2, 3], [0, 3], [1, 3]])
    w = rng.uniform(0.5, 2.0, 5)
    rhs = adaptive._make_adaptive_rhs(A, B, D, S, K, F, Gx, Gw, edges, w, N)
    jac = adaptive._make_adaptive_jacobian(A, B, D, S, K, F, Gx, Gw, edges, w, N)
    y = rng.standard_normal(N * (2 * n + 2 * s) + 5)
    h = 1e-6
    fd = np.column_stack([(rhs(0, y + h * e) - rhs(0, y - h * e)) / (2 * h) for e in np.eye(y.size)])
    # central differences are exact for the bilinear terms up to rounding: eps / h ~ 1e-10
    assert_allclose(jac(0, y).toarray(), fd, atol=1e-7 * np.abs(fd).max())


def test_a_large_c0_takes_the_stiff_route_and_agrees_with_rk45():
    """Found by an adversarial test: c0 = 1e3 made RK45 crawl (a minute and more); the
    stiffness estimate sends it to BDF with the exact Jacobian, which agrees with RK45
    where both are cheap."""
    kw = _sym_base()
    kw.update(c0=50.0, horizon=5.0, samples=11)
    old = adaptive.ADAPTIVE_STIFF_NORM_TIME
    try:
        adaptive.ADAPTIVE_STIFF_NORM_TIME = np.inf  # force RK45
        ref = simulate(**kw)
        adaptive.ADAPTIVE_STIFF_NORM_TIME = 0.0  # force BDF
        stiff = simulate(**kw)
    finally:
        adaptive.ADAPTIVE_STIFF_NORM_TIME = old
    assert "RK45" in ref.method and "BDF, exact sparse Jacobian" in stiff.method
    scale = np.abs(ref.x).max()
    assert_allclose(stiff.x, ref.x, atol=1e-5 * scale)
    assert_allclose(stiff.gains, ref.gains, rtol=1e-5)
