"""Tests of ``cdr_design.simulation.stiff``: the constant-step rational propagator.

The reference is the dense exact route: ``Phi = scipy.linalg.expm(A H)`` for the output
step ``H`` and repeated products ``y_k = Phi y_{k-1}``, accurate to about 1e-13 per
step.  "Error" below is ``max |y - y_ref| / max |y_ref|`` over the whole run: relative
to the largest state, as the issue's accuracy contract (1e-6) is stated.  Every
comparison also asserts that the error is below the propagator's own claim ``rtol``
(at least 1e-10, far above the reference's rounding and any BLAS-kernel difference),
so the claim is tested as well as the contract.

Networks: the paper's YF-22 plant and its designed gains (``configs/yf22.yaml``) on a
formation of N agents, each follower receiving from 1-3 agents of smaller index
(seeded), closed by the simulator's own sparse assembly.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import scipy.linalg
import scipy.sparse as sp

from cdr_design import rules
from cdr_design.errors import SimulationError
from cdr_design.simulation import adaptive, problem
from cdr_design.simulation import simulator as sim
from cdr_design.simulation import stiff
from cdr_design.simulation.stiff import PADE, UNIFORM, Propagation, Route, propagate

pytestmark = pytest.mark.numerics

CONTRACT = 1e-6  # the accuracy contract, relative to max |y|


def formation(N: int, undirected: bool | str = False, seed: int = 0) -> np.ndarray:
    """Adjacency (row = receiver): agent i receives from 1-3 agents of smaller index
    (``undirected``: from one, both ways; ``"ring"``: a directed ring, i from i - 1)."""
    rng = np.random.default_rng(seed)
    adj = np.zeros((N, N))
    if undirected == "ring":
        adj[np.arange(N), np.arange(N) - 1] = 1.0
        return adj
    for i in range(1, N):
        for j in rng.integers(0, i, size=1 if undirected else rng.integers(1, 4)):
            adj[i, j] = 1.0
            if undirected:
                adj[j, i] = 1.0
    return adj


def closed_loop(gains, N: int, mode: str, c: float, *, A=None, undirected=False, horizon=40.0, samples=401):
    """(A_cl, y0, t) of the YF-22 network with the designed gains, the simulator's assembly."""
    sys_ = gains["system"]
    A = sys_.A if A is None else A
    rng = np.random.default_rng(1)
    p = problem.validate(mode, A, sys_.B, sys_.S, gains["F"], formation(N, undirected), gains["K"], gains["G_x"],
                      gains["G_w"], c, None, 0 if mode == "leader-follower" else None,
                      rng.standard_normal((N, A.shape[0])), rng.standard_normal((N, sys_.S.shape[0])),
                      horizon, samples)
    op = sim._operator(p, p.c)
    return op.assembled(), problem.trajectory_array(p)[0].ravel(), p.t


def exact(A_cl, y0, t) -> np.ndarray:
    phi = scipy.linalg.expm(A_cl.toarray() * (t[1] - t[0]))
    out = np.empty((t.size, y0.size))
    out[0] = y0
    for k in range(1, t.size):
        out[k] = phi @ out[k - 1]
    return out


def relative_error(y, ref) -> float:
    return float(np.abs(y - ref).max() / np.abs(ref).max())


@pytest.fixture(scope="module")
def gains(yf22_design):
    g = yf22_design.document()["gains"]
    return {"system": yf22_design.spec.system, "K": np.array(g["K"]), "F": np.array(g["F"]),
            "G_x": np.array(g["G_x"]), "G_w": np.array(g["G_w"])}


# ------------------------------------------------------------ accuracy against expm


@pytest.mark.parametrize("N, mode, c, undirected, horizon", [
    (40, "leader-follower", 745.0, False, 40.0),   # the stiff case: rates up to ~2e4 / s
    (20, "leader-follower", 5000.0, False, 20.0),  # stiffer still
    (20, "leaderless", 745.0, True, 20.0),         # a zero-mean mode and undirected coupling
    (12, "leaderless", 745.0, "ring", 20.0),       # complex Laplacian eigenvalues: stiff AND oscillating
    (20, "leader-follower", 20.0, False, 20.0),    # intermediate rates, |H lambda| ~ 1-50
    (20, "leader-follower", 1.1, False, 20.0),     # not stiff: the engine must still be right
])
def test_matches_dense_expm(gains, N, mode, c, undirected, horizon):
    A_cl, y0, t = closed_loop(gains, N, mode, c, undirected=undirected, horizon=horizon,
                              samples=int(10 * horizon) + 1)
    out = propagate(A_cl, y0, t)
    err = relative_error(out.y, exact(A_cl, y0, t))
    assert err <= CONTRACT
    assert err <= out.rtol, f"measured {err:.3g} above the claim {out.rtol:.3g}"
    assert out.rtol <= 1e-7  # the claim itself is a decade inside the contract
    assert out.error_estimate <= 1e-8


def test_stiff_case_is_stiff_and_switches_to_pade(gains):
    """The c = 745 network has stiff rates (|h lambda| >> 1) and slow undamped ones, and
    the run spends a few steps resolving the transient before the cheap Pade steps."""
    A_cl, y0, t = closed_loop(gains, 20, "leader-follower", 745.0, horizon=20.0, samples=201)
    lam = np.linalg.eigvals(A_cl.toarray())
    H = t[1] - t[0]
    assert (-lam.real).max() * H > 50  # stiff
    assert np.abs(lam.real).min() < 1e-9 and np.abs(lam.imag).max() > 1.0  # undamped oscillators
    out = propagate(A_cl, y0, t)
    assert out.route is Route.UNIFORM and out.substeps == 1
    assert 1 <= out.uniform_steps < t.size - 1
    assert out.start_error > 0 and out.switch_error > 0
    assert "Pade (4,5)" in out.label and "claims rtol" in out.label


def test_stiff_oscillating_ring_takes_the_pade_route(gains):
    """A directed 20-ring at c = 745 has observer modes ~80 degrees from the negative
    axis (H lambda ~ -29 - 184 i): the uniform route cannot resolve them up to 8
    substeps, the A-stable Pade route can, and its step-doubling checks say so."""
    A_cl, y0, t = closed_loop(gains, 20, "leaderless", 745.0, undirected="ring", horizon=2.0, samples=21)
    lam = np.linalg.eigvals(A_cl.toarray()) * (t[1] - t[0])
    stiff_oscillating = lam[(lam.real < -20) & (lam.real > -40)]
    assert np.abs(stiff_oscillating.imag / stiff_oscillating.real).max() > 5
    out = propagate(A_cl, y0, t)
    assert out.route is Route.PADE and out.substeps >= 16 and out.attempts > len(
        [r for r, _ in stiff.LADDER if r is Route.UNIFORM])
    err = relative_error(out.y, exact(A_cl, y0, t))
    assert err <= CONTRACT and err <= out.rtol
    assert "Pade (4,5) throughout" in out.label


def test_unstable_mode(gains):
    """A shifted plant (A + 0.4 I: the uncontrolled leader and the followers grow)."""
    A_unstable = gains["system"].A + 0.4 * np.eye(4)
    assert np.linalg.eigvals(A_unstable).real.max() > 0.1
    A_cl, y0, t = closed_loop(gains, 20, "leader-follower", 745.0, A=A_unstable, horizon=20.0, samples=201)
    ref = exact(A_cl, y0, t)
    assert np.abs(ref).max() > 100 * np.abs(y0).max()  # it really grows
    out = propagate(A_cl, y0, t)
    err = relative_error(out.y, ref)
    assert err <= CONTRACT and err <= out.rtol


def test_fast_oscillation_halves_the_substep():
    """omega H = 2.5: the first try's error estimate fails, the substep is halved, and the
    accepted result meets its claim (exact solution: a rotation)."""
    omega, H = 25.0, 0.1
    A = sp.csr_matrix(np.array([[-0.01, omega], [-omega, -0.01]]))
    t = np.linspace(0.0, 10.0, 101)
    out = propagate(A, np.array([1.0, 0.0]), t)
    ref = np.exp(-0.01 * t)[:, None] * np.column_stack([np.cos(omega * t), -np.sin(omega * t)])
    assert out.substeps > 1 and out.attempts > 1
    assert out.step == pytest.approx(H / out.substeps)
    err = relative_error(out.y, ref)
    assert err <= out.rtol <= 1e-7


def test_unresolved_oscillation_is_a_simulation_error():
    """omega H = 150: seen by the start check (at h / 16 the mode is not damped as it is
    at h), but not resolved even at MAX_SUBSTEPS (Pade's error at omega h = 0.6 i, over
    the run's 2,560 substeps, is above the target)."""
    A = sp.csr_matrix(np.array([[0.0, 1500.0], [-1500.0, 0.0]]))
    with pytest.raises(SimulationError) as err:
        propagate(A, np.array([1.0, 0.0]), np.linspace(0.0, 1.0, 11))
    assert err.value.field == "simulation" and "accuracy target" in err.value.message


def test_resolvable_rule_marks_what_no_check_can_see():
    """Far beyond the limit (omega H = 400) every refinement damps the mode out and the
    checks agree: only the caller's a-priori rule can refuse it."""
    H = 0.1
    assert rules.stiff_resolvable([2j, -2j, -0.284], H).holds  # the YF-22 exosystem and plant
    assert rules.stiff_resolvable([-1e4 + 4000j], H).holds  # decays by exp(-1000) in a step
    fast = rules.stiff_resolvable([4000j, -4000j], H)
    assert not fast.holds and fast.value == pytest.approx(400.0)
    out = propagate(sp.csr_matrix(np.array([[0.0, 4000.0], [-4000.0, 0.0]])), np.array([1.0, 0.0]),
                    np.linspace(0.0, 1.0, 11))
    assert np.abs(out.y[-1]).max() < 1e-6  # wrongly damped, and nothing inside could tell


# ------------------------------------------------------------------ the two functions


def test_uniform_approximation_is_accurate_on_the_whole_negative_axis_and_near_zero():
    assert UNIFORM.real_axis_error <= 1e-12
    x = -np.logspace(-3, 6, 500)
    assert np.abs(UNIFORM(x) - np.exp(x)).max() <= 1e-12
    z = np.concatenate([1j * np.linspace(-0.2, 0.2, 41), np.linspace(0.0, 0.05, 11)])
    assert np.abs(UNIFORM(z) - np.exp(z)).max() <= 1e-11
    assert UNIFORM.poles.size == 14 and np.all(UNIFORM.poles.imag != 0)


def test_pade_is_accurate_near_zero_and_l_stable():
    z = 0.2 * np.exp(1j * np.linspace(0, 2 * np.pi, 64))
    assert np.abs(PADE(z) - np.exp(z)).max() <= 1e-11
    assert np.abs(PADE(1j * np.linspace(-1e3, 1e3, 20001))).max() <= 1.0 + 1e-10  # A-stable
    assert abs(PADE(-1e8)) <= 1e-7  # r(-inf) = 0: L-stable
    assert np.sum(PADE.poles.imag == 0) == 1  # one real solve, two complex


# ---------------------------------------------------------------------- interface


def test_progress_is_monotone_and_ends_at_one(gains, monkeypatch):
    monkeypatch.setattr(stiff, "PROGRESS_EVERY", 0.0)  # report at every step
    A_cl, y0, t = closed_loop(gains, 10, "leader-follower", 745.0, samples=41, horizon=4.0)
    seen = []
    propagate(A_cl, y0, t, progress=seen.append)
    assert len(seen) >= 10
    assert all(0.0 <= a <= b <= 1.0 for a, b in zip(seen, seen[1:]))
    assert seen[-1] == 1.0 and seen.count(1.0) == 1


def test_keyboard_interrupt_propagates(gains):
    A_cl, y0, t = closed_loop(gains, 10, "leader-follower", 745.0, samples=41, horizon=4.0)

    def interrupt(fraction):
        if fraction > 0:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        propagate(A_cl, y0, t, progress=interrupt)


def test_result_is_frozen_with_evidence(gains):
    A_cl, y0, t = closed_loop(gains, 5, "leader-follower", 10.0, samples=11, horizon=1.0)
    out = propagate(A_cl, y0, t)
    assert isinstance(out, Propagation) and out.y.shape == (11, y0.size)
    assert np.array_equal(out.y[0], y0)
    with pytest.raises(ValueError):
        out.y[0, 0] = 1.0
    with pytest.raises(AttributeError):
        out.rtol = 0.0  # type: ignore[misc]
    assert out.lu_nonzeros >= A_cl.nnz and out.seconds > 0


def test_overflow_is_a_simulation_error_without_warnings():
    """exp(50 t) passes the largest double near t = 14: a SimulationError, and nothing
    printed on the way (numpy's overflow warnings would reach cdr-verify's stderr)."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(SimulationError) as err:
            propagate(sp.csr_matrix(np.array([[50.0]])), np.ones(1), np.linspace(0.0, 40.0, 401))
    assert err.value.field == "simulation" and "overflowed" in err.value.message


def test_zero_initial_state_stays_zero():
    out = propagate(sp.identity(3, format="csr") * -1e4, np.zeros(3), np.linspace(0, 1, 5))
    assert not np.any(out.y) and out.y.shape == (5, 3)


def test_singular_factorisation_is_a_simulation_error():
    """``h A - z I`` is exactly singular when ``h A`` has a pole z of the rational step as an
    eigenvalue: ``A = 16 [[Re z, Im z], [-Im z, Re z]]`` and the fine step ``h / 16`` of
    the start check (the first factorisation made) hit the first pole exactly."""
    z = UNIFORM.poles[UNIFORM.poles.imag > 0][0]
    A = sp.csr_matrix(stiff.START_REFINE * np.array([[z.real, z.imag], [-z.imag, z.real]]))
    with pytest.raises(SimulationError) as err:
        propagate(A, np.array([1.0, 1.0]), np.array([0.0, 1.0, 2.0]))
    assert err.value.field == "simulation" and "factorise" in err.value.message


@pytest.mark.parametrize("t, message", [
    (np.array([0.0, 0.1, 0.3]), "uniform grid"),
    (np.array([0.0]), "at least 2"),
    (np.array([1.0, 0.5, 0.0]), "increasing"),
])
def test_bad_grid_is_a_value_error(t, message):
    with pytest.raises(ValueError, match=message):
        propagate(sp.identity(2, format="csr"), np.ones(2), t)


def test_bad_shapes_are_value_errors():
    with pytest.raises(ValueError, match="y0"):
        propagate(sp.identity(2, format="csr"), np.ones(3), np.linspace(0, 1, 3))
    with pytest.raises(ValueError, match="square"):
        propagate(np.eye(2), np.ones(2), np.linspace(0, 1, 3))
    with pytest.raises(ValueError, match="real"):
        propagate(sp.identity(2, format="csr"), np.ones(2) * 1j, np.linspace(0, 1, 3))


def test_linspace_grid_is_uniform_to_the_rule():
    t = np.linspace(0.0, 40.0, 401)
    out = propagate(sp.identity(2, format="csr") * -1.0, np.ones(2), t)
    assert out.y[-1] == pytest.approx(np.exp(-40.0) * np.ones(2), rel=1e-9)
