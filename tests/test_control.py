"""python-control interop (cdr_design.interop.control): StateSpace models in, closed loops out.

The poles python-control reports are checked against the design's own certified data and
against numpy on the simulator's assembled operator; the network's responses against the
toolkit's simulator.
"""

from __future__ import annotations

import sys

import numpy as np
import pytest
import scipy.linalg as sla
import yaml
from scipy.optimize import linear_sum_assignment

control = pytest.importorskip("control")

from cdr_design.synthesis.graph import follower_block, laplacian  # noqa: E402
from cdr_design.synthesis.observer import augmented  # noqa: E402
from cdr_design.errors import InputError, SpecError  # noqa: E402
from cdr_design.interop.control import (STATESPACE_MAX_STATES, observer_error_eigenvalues,  # noqa: E402
                                        statespace_matrices, to_statespace)
from cdr_design.pipeline import design  # noqa: E402
from cdr_design.simulation.operator import closed_loop  # noqa: E402
from cdr_design.spec import Mode, load_spec, parse_spec  # noqa: E402

EPS = np.finfo(float).eps
CONFIGS = ["configs/yf22.yaml", "configs/yf22_leaderless.yaml"]


@pytest.fixture(scope="module")
def designs():
    return {path: design(load_spec(path)) for path in CONFIGS}


def _doc(path: str) -> dict:
    with open(path) as fh:
        return yaml.safe_load(fh)


def _constant_disturbance(path: str):
    """The config with S = [[0]], F = [[1]] (s = 1): w is constant; (S, D = B) is observable."""
    doc = _doc(path)
    doc["system"]["S"], doc["system"]["F"] = [[0.0]], [[1.0]]
    return design(parse_spec(doc))


def _leader(d):
    return d.spec.design.leader if d.mode is Mode.LEADER_FOLLOWER else None


def _matched_gap(p: np.ndarray, q: np.ndarray) -> float:
    """The largest distance in the best one-to-one matching of two multisets of eigenvalues."""
    assert p.size == q.size
    cost = np.abs(p[:, None] - q[None, :])
    rows, cols = linear_sum_assignment(cost)
    return float(cost[rows, cols].max())


def _simulate(d, w0: np.ndarray, horizon: float, samples: int):
    """``cdr.simulate`` of the design from x0 = 0 (the observers start at zero)."""
    import cdr_design as cdr

    return cdr.simulate(d, horizon=horizon, samples=samples, x0=np.zeros((d.spec.graph.N, d.spec.system.n)), w0=w0)


def _disagreement(run) -> np.ndarray:
    """(T, N, n): x_i - x_leader, or x_i - mean_j x_j, from the simulator's plant states."""
    x = np.asarray(run.x)
    ref = x[:, [run.leader], :] if run.leader is not None else x.mean(axis=1, keepdims=True)
    return x - ref


# ------------------------------------------------------------------------------ poles


@pytest.mark.numerics
@pytest.mark.parametrize("path", CONFIGS)
def test_observer_error_poles_give_the_certified_abscissa(designs, path):
    d = designs[path]
    systems = to_statespace(d, "observer_error")
    lams = observer_error_eigenvalues(d)
    k = d.spec.system.n + d.spec.system.s
    assert len(systems) == len(lams)
    assert [s.nstates for s in systems] == [k if lam.imag == 0 else 2 * k for lam in lams]
    # every eigenvalue of the coupling matrix once, against numpy on the whole matrix
    # (distinct or simple here but for yf22_leaderless's lambda = 2 twice: sqrt(eps) room)
    lap = laplacian(d.spec.graph.adjacency())
    whole = np.linalg.eigvals((follower_block(lap, _leader(d))[0] if _leader(d) is not None else lap).toarray())
    if _leader(d) is None:
        whole = np.delete(whole, np.argmin(np.abs(whole)))
    listed = np.array([z for lam in lams for z in ((lam,) if lam.imag == 0 else (lam, lam.conjugate()))])
    assert _matched_gap(listed, whole) <= 10 * np.sqrt(EPS)
    largest = max(float(control.poles(s).real.max()) for s in systems)
    ref = d.error_abscissa
    assert ref is not None and ref < 0
    # Both sides are eigenvalues of the same small blocks A_H - c lambda G H (k = 6), from
    # LAPACK on two routes.  A simple eigenvalue of a nonnormal block is found to about
    # kappa eps ||block||, far below 1e-9 relative to max(1, |abscissa|) at these norms
    # (c ||G|| <= 87).  A repeated graph eigenvalue (yf22_leaderless: lambda = 2 twice) is
    # itself known only to about sqrt(eps) (docs/maths.md M6 c), which moves the block's
    # eigenvalues by up to about c ||G|| sqrt(eps) (times their condition, allowed 10).
    lam_all = np.asarray(d.spectrum.eigenvalues)
    gaps = np.abs(lam_all[:, None] - lam_all[None, :]) + np.eye(lam_all.size)
    repeated = gaps.min() < 1e-6
    tol = 1e-9 * max(1.0, abs(ref)) + (10 * d.c * np.linalg.norm(d.observer.G, 2) * np.sqrt(EPS) if repeated else 0)
    assert abs(largest - ref) <= tol, (largest, ref, tol)
    # and each block is Hurwitz at the certified rate: no pole right of -rate
    rate = d.coupling.exact.rate
    assert largest < -rate + tol


@pytest.mark.numerics
def test_a_complex_pair_is_the_real_form_of_its_upper_member(designs):
    """[Re e; Im e] of e' = (A_H - c lambda G H) e, for the pair lambda = 1.22 +- 0.91 i of yf22."""
    d = designs[CONFIGS[0]]
    lams = observer_error_eigenvalues(d)
    index = next(i for i, lam in enumerate(lams) if lam.imag > 0)
    system = to_statespace(d, "observer_error")[index]
    sysm = d.spec.system
    A_H, H = augmented(sysm.A, sysm.D, sysm.S)
    M = A_H - d.c * lams[index] * (d.observer.G @ H)
    e0 = np.random.default_rng(1).standard_normal(M.shape[0]) * (1 + 1j)
    t = np.linspace(0.0, 1.0, 11)
    got = control.initial_response(system, T=t, X0=np.concatenate([e0.real, e0.imag])).outputs
    want = np.stack([sla.expm(M * tk) @ e0 for tk in t], axis=1)
    # two matrix exponentials of one 12 x 12 system; c ||G|| = 87 sets the scale of their
    # rounding (about 1e-12 relative): 1e-8 of the largest error state
    scale = float(np.abs(want).max())
    assert np.abs(got - np.concatenate([want.real, want.imag])).max() <= 1e-8 * scale


@pytest.mark.numerics
@pytest.mark.parametrize("path", CONFIGS)
def test_network_poles_are_the_derived_union_and_the_operators(designs, path):
    d = designs[path]
    sysm, N = d.spec.system, d.spec.graph.N
    n, s = sysm.n, sysm.s
    net = to_statespace(d)
    leader = _leader(d)
    lap = laplacian(d.spec.graph.adjacency())
    A_H, H = augmented(sysm.A, sysm.D, sysm.S)
    GH = d.observer.G @ H
    ABK = np.linalg.eigvals(sysm.A - sysm.B @ d.feedback.K)
    if leader is not None:
        lams = np.linalg.eigvals(follower_block(lap, leader)[0].toarray())
        controlled, uncontrolled = N - 1, np.linalg.eigvals(sysm.A)  # the leader's open loop (M7)
        assert net.nstates == n + (N - 1) * (2 * n + s)
    else:
        lams = np.linalg.eigvals(lap.toarray())
        lams = np.delete(lams, np.argmin(np.abs(lams)))
        controlled, uncontrolled = N, np.linalg.eigvals(A_H)  # the common error (M4)
        assert net.nstates == N * (2 * n + s)
    assert (net.ninputs, net.noutputs) == (N * s, N * n)
    derived = np.concatenate([np.tile(ABK, controlled), uncontrolled]
                             + [np.linalg.eigvals(A_H - d.c * lam * GH) for lam in lams])
    poles = control.poles(net)
    # Eigenvalues of a nonnormal matrix with repeated ones: yf22_leaderless's L has lambda = 2
    # twice and the network then has Jordan blocks of size 2, whose eigenvalues a backward
    # stable solver finds only to about sqrt(eps ||A|| gamma), the coupling gamma of order
    # ||A||: 10 sqrt(eps) max(1, ||A||_2) bounds it (measured: 3.5e-7 against 8.7e-6 here;
    # 2e-12 against 4.8e-4 on yf22's simple spectrum).  A wrong sign, gain or block moves
    # a pole by O(0.1) or more.
    scale = max(1.0, float(np.linalg.norm(net.A, 2)))
    tol = 10 * np.sqrt(EPS) * scale
    assert _matched_gap(poles, derived) <= tol
    # numpy on the simulator's whole operator [x; w; chi; z]: the network's poles plus the
    # exosystems' modes (N copies of eig(S)) and, leader-follower, the leader's observer
    # that does not run (eig(A - B K) and eig(S), unreachable from zero)
    op = closed_loop(sysm.A, sysm.B, sysm.D, sysm.S, d.feedback.K, sysm.F, d.observer.G_x, d.observer.G_w,
                     lap, d.c, leader)
    full = np.linalg.eigvals(op.assembled().toarray())
    extra = [np.tile(np.linalg.eigvals(sysm.S), N)]
    if leader is not None:
        extra += [ABK, np.linalg.eigvals(sysm.S)]
    assert _matched_gap(full, np.concatenate([poles, *extra])) <= tol


# -------------------------------------------------------------------------- responses


@pytest.mark.numerics
@pytest.mark.parametrize("path", CONFIGS)
def test_step_response_is_the_simulated_disagreement(path):
    """S = [[0]]: w is constant, so a step of size w0_j in input j from zero states IS the
    closed-loop run with x0 = 0 and w0.  (Equal steps in every input give zero disagreement
    (L 1 = 0 and the leader's own run is the followers'), so w0 differs per agent.)"""
    d = _constant_disturbance(path)
    N, n = d.spec.graph.N, d.spec.system.n
    w0 = np.linspace(-1.0, 1.0, N).reshape(N, 1)
    run = _simulate(d, w0, horizon=10.0, samples=201)
    expected = _disagreement(run)
    step = control.step_response(to_statespace(d), T=np.asarray(run.t))
    # outputs (N n, N s, T): the response to each input, superposed with weights w0
    got = np.einsum("ojt,j->to", step.outputs, w0.ravel()).reshape(-1, N, n)
    largest = float(np.abs(expected).max())
    assert largest > 0.1  # a real transient, not 0 against 0
    # both are exact matrix exponentials of the same LTI system (the simulator's expm
    # route, python-control's for a constant input): 1e-6 of the largest output is far
    # above their rounding (measured 2e-14) and far below any modelling difference
    assert np.abs(got - expected).max() <= 1e-6 * largest


@pytest.mark.numerics
@pytest.mark.parametrize("path", CONFIGS)
def test_forced_response_with_the_oscillator_is_the_simulation(designs, path):
    """The YF-22 exosystem (omega = 2): the input w(t) = expm(S t) w0 per agent."""
    d = designs[path]
    N, n, S = d.spec.graph.N, d.spec.system.n, d.spec.system.S
    w0 = np.random.default_rng(0).standard_normal((N, d.spec.system.s))
    run = _simulate(d, w0, horizon=2.0, samples=4001)
    t = np.asarray(run.t)
    step = sla.expm(S * (t[1] - t[0]))  # w_i(t_k) = expm(S h)^k w0_i: k eps ~ 1e-12 of rounding
    W = np.empty((t.size, N, S.shape[0]))
    W[0] = w0
    for k in range(1, t.size):
        W[k] = W[k - 1] @ step.T
    U = W.reshape(t.size, -1).T  # (N s, T), agent-major
    got = control.forced_response(to_statespace(d), T=t, U=U).outputs.T.reshape(-1, N, n)
    expected = _disagreement(run)
    largest = float(np.abs(expected).max())
    assert largest > 0.1
    # forced_response interpolates U linearly between samples: a sinusoid of frequency omega
    # is then off by at most h^2 omega^2 / 8 of its amplitude (measured h^2 omega^2 / 12 of the
    # output, relative), 1.3e-7 at h = 5e-4, omega = 2: 1e-6 has room for the filter's gain
    assert np.abs(got - expected).max() <= 1e-6 * largest


# ------------------------------------------------------------------ the agent model in


def test_statespace_matrices_round_trip():
    A = np.array([[0.0, 1.0], [-2.0, -3.0]])
    B = np.array([[0.0], [1.0]])
    sys_ = control.ss(A, B, np.eye(2), np.zeros((2, 1)))
    got_A, got_B = statespace_matrices(sys_, F=[[1.0, 0.0]], D=B @ [[1.0, 0.0]])
    assert np.array_equal(got_A, A) and np.array_equal(got_B, B)
    got_A[0, 0] = 5.0  # a copy: the StateSpace is not changed through it
    assert sys_.A[0, 0] == 0.0
    # dt = None (unspecified time base) is taken as continuous
    assert np.array_equal(statespace_matrices(control.ss(A, B, np.eye(2), 0, dt=None))[0], A)


def _sys(A=None, B=None, dt=0):
    A = np.array([[0.0, 1.0], [-2.0, -3.0]]) if A is None else A
    B = np.array([[0.0], [1.0]]) if B is None else B
    return control.ss(A, B, np.eye(A.shape[0]), np.zeros((A.shape[0], B.shape[1])), dt=dt)


@pytest.mark.parametrize("call, field, words", [
    (lambda: statespace_matrices(_sys(), F=[[1.0], [2.0]]), "system.F", "m = 1"),
    (lambda: statespace_matrices(_sys(), D=[[1.0]]), "system.D", "n = 2"),
    (lambda: statespace_matrices(_sys(dt=0.1)), "system.A", "discrete-time"),
    (lambda: statespace_matrices(_sys(dt=0.1), where="system"), "system", "dt = 0.1"),
    (lambda: statespace_matrices(_sys(A=np.array([[0.0, 1.0], [np.nan, -3.0]]))), "system.A", "row 2, column 1"),
    (lambda: statespace_matrices(_sys(B=np.array([[0.0], [np.inf]]))), "system.B", "inf"),
    (lambda: statespace_matrices(np.eye(2)), "system.A", "found numpy.ndarray"),
    (lambda: statespace_matrices(control.tf([1.0], [1.0, 1.0])), "system.A", "control.ss"),
    (lambda: statespace_matrices(_sys(B=np.zeros((2, 0)))), "system.B", "no inputs"),
])
def test_statespace_matrices_refusals_name_the_field(call, field, words):
    with pytest.raises(SpecError) as info:
        call()
    assert info.value.field == field
    assert words in info.value.message
    assert info.value.exit_code == 2


def test_without_python_control_the_error_says_how_to_install(monkeypatch, designs):
    monkeypatch.setitem(sys.modules, "control", None)  # `import control` raises ImportError
    for call in (lambda: statespace_matrices(object()), lambda: to_statespace(designs[CONFIGS[0]])):
        with pytest.raises(InputError) as info:
            call()
        assert info.value.field == "control"
        assert "pip install -e '.[control]'" in info.value.message
        assert info.value.exit_code == 2


# --------------------------------------------------------------------- refusals out


def test_to_statespace_refusals(designs):
    with pytest.raises(InputError) as info:
        to_statespace(designs[CONFIGS[0]], kind="bode")
    assert info.value.field == "kind" and "expected network or observer_error, found 'bode'" in info.value.message
    adaptive = design(load_spec("configs/yf22_adaptive.yaml"))
    for kind in ("network", "observer_error"):
        with pytest.raises(InputError) as info:
            to_statespace(adaptive, kind)
        assert info.value.field == "kind" and "nonlinear" in info.value.message


def _path_design(N: int):
    doc = _doc("configs/yf22.yaml")
    doc["graph"] = {"agents": N, "edges": [[i, i + 1] for i in range(1, N)]}
    return design(parse_spec(doc))


def test_a_network_above_the_dense_limit_is_refused_with_its_size():
    # 201 agents of 2n + s = 10, less the leader's observer (6): 2004 states
    d = _path_design(201)
    with pytest.raises(InputError) as info:
        to_statespace(d, "network")
    assert info.value.field == "kind" and "2004 states" in info.value.message
    assert str(STATESPACE_MAX_STATES) in info.value.message
    # its observer-error systems are small, and built: every strong component of a directed
    # path is a singleton, whose eigenvalue is its diagonal entry (1), exactly
    assert observer_error_eigenvalues(d) == (1.0,) * 200
    systems = to_statespace(d, "observer_error")
    assert len(systems) == 200 and all(s.nstates == 6 for s in systems)


def test_observer_errors_above_the_dense_eigenvalue_limit_are_refused():
    d = _path_design(1502)  # 1501 followers: Lbar's spectrum is not computed (rules.DENSE_LIMIT)
    assert d.spectrum is None
    with pytest.raises(InputError) as info:
        to_statespace(d, "observer_error")
    assert info.value.field == "kind" and "DENSE_LIMIT = 1500" in info.value.message


def test_network_state_order_and_the_leaders_rows(designs):
    """Agent-major [x_i; chi_i; z_i], the leader (agent 1 of yf22) contributing x only; its
    disagreement rows are kept and are zero; leaderless rows remove the mean."""
    net = to_statespace(designs[CONFIGS[0]])
    xs = ["V", "alpha", "q", "theta"]
    assert net.state_labels[:4] == [f"x_{x}_1" for x in xs]
    assert net.state_labels[4:14] == ([f"x_{x}_2" for x in xs] + [f"chi_{x}_2" for x in xs]
                                      + ["z_w1_2", "z_w2_2"])
    assert net.input_labels[:4] == ["w1_1", "w2_1", "w1_2", "w2_2"]
    assert net.output_labels[4] == "e_V_2"
    assert not net.C[:4].any()  # the leader's own disagreement: identically zero
    # follower 2's first output is x_V_2 - x_V_1
    assert net.C[4, 4] == 1.0 and net.C[4, 0] == -1.0 and np.count_nonzero(net.C[4]) == 2
    free = to_statespace(designs[CONFIGS[1]])
    N = 5
    assert free.C[0, 0] == pytest.approx(1 - 1 / N) and free.C[0, 10] == pytest.approx(-1 / N)
    # a common motion is no disagreement: each row sums to 0, up to the rounding of N terms <= 1
    assert np.abs(free.C.sum(axis=1)).max() <= N * EPS


def test_chained_components_give_their_own_eigenvalues():
    """docs/maths.md M13's example: five strongly connected pairs [[2, -1], [-1, 1]] in a chain
    behind the leader.  Lbar has (3 -+ sqrt 5) / 2 five times each, in Jordan blocks of size 5
    (dense eigvals of the whole Lbar misses them by about 7.5e-4); per component they are the
    eigenvalues of one 2 x 2 block each, found to a few eps of that block's norm (<= 3)."""
    doc = _doc("configs/yf22.yaml")
    edges = [[1, 2]]
    for a in (2, 4, 6, 8, 10):
        edges += [[a + 1, a], [a, a + 1]] + ([[a, a + 2]] if a < 10 else [])
    doc["graph"] = {"agents": 11, "edges": edges}
    d = design(parse_spec(doc))
    got = np.array(observer_error_eigenvalues(d))
    exact = np.array([(3 - np.sqrt(5)) / 2] * 5 + [(3 + np.sqrt(5)) / 2] * 5)
    assert got.shape == exact.shape and np.all(got.imag == 0)
    assert np.abs(got - exact).max() <= 16 * EPS * 3
