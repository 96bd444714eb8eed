"""The observer LMI (4): residuals re-checked in numpy, G = Q^-1 H', the Riccati route."""

import numpy as np
import pytest
import scipy.linalg
from numpy.testing import assert_allclose

import re

from cdr_design.errors import DesignError, SpecError
from cdr_design.synthesis.observer import augmented, lmi_matrix, riccati_observer
from cdr_design.synthesis.observer_sdp import least_gain_bound, lmi_observer
from cdr_design.rules import gain_norm, lmi_rate

A = np.array([[-0.284, -23.096, 2.420, 9.913], [0, -4.117, 0.843, 0.272],
              [0, -33.884, -8.263, -19.543], [0, 0, 1, 0]])
B = np.array([[20.168], [0.544], [-39.085], [0]])
S = np.array([[0, 2.0], [-2.0, 0]])
D = B @ np.array([[1.0, 0.0]])


@pytest.mark.numerics
@pytest.mark.parametrize("route", [lmi_observer, riccati_observer])
def test_lmi_holds_with_margin_and_gain_is_q_inverse_h(route):
    A_H, H = augmented(A, D, S)
    ob = route(A_H, H)
    Q = ob.Q
    assert_allclose(Q, Q.T, rtol=0, atol=0)
    assert np.linalg.eigvalsh(Q).min() > 1e-3
    M = Q @ A_H + A_H.T @ Q - 2 * H.T @ H
    assert np.linalg.eigvalsh((M + M.T) / 2).max() < -1e-3
    assert_allclose(Q @ ob.G, H.T, atol=1e-12)
    assert ob.G_x.shape == (4, 4) and ob.G_w.shape == (2, 4)
    # c lambda = 1 closes a Hurwitz observer (the LMI says so)
    assert np.linalg.eigvals(A_H - ob.G @ H).real.max() < 0


@pytest.mark.numerics
@pytest.mark.parametrize("route", [lmi_observer, riccati_observer])
def test_certified_decay_rate_holds_along_trajectories(route):
    """The claim behind decay_rate: V = e'Qe obeys V(t) <= exp(-rate t) V(0) along
    e(t) = expm((A_H - G H) t) e0.  Judged on trajectories from random e0 (and from the
    slowest direction, the top generalised eigenvector of (M, Q)), not by re-running
    the formula; 1e-9 relative slack for expm's rounding."""
    A_H, H = augmented(A, D, S)
    ob = route(A_H, H)
    Q, rate = ob.Q, ob.lyapunov_rate
    assert rate > 0
    M = Q @ (A_H - ob.G @ H)
    M = M + M.T  # dV/dt = e' M e
    vals, vecs = scipy.linalg.eigh(M, Q)  # generalised: the slowest initial decay is -vals[-1]
    assert -vals[-1] >= rate * (1 - 1e-9)  # rate is a lower bound on every direction
    rng = np.random.default_rng(1)
    starts = [vecs[:, -1]] + [rng.standard_normal(6) for _ in range(5)]
    h = 0.5
    step = scipy.linalg.expm((A_H - ob.G @ H) * h)  # e(t + h) = step e(t), 40 steps to t = 20
    for e0 in starts:
        V0, e = e0 @ Q @ e0, e0
        for k in range(1, 41):
            e = step @ e
            assert e @ Q @ e <= np.exp(-rate * k * h) * V0 * (1 + 1e-9)


@pytest.mark.numerics
def test_scalar_example_in_closed_form():
    """A_H = [[1]], H = [[1]]: maximise mu with mu <= q <= 1 and 2 q - 2 <= -mu gives
    q = mu = 2/3, G = 1/q = 3/2, A_H - G H = -1/2, M = 2 q - 2 = -2/3 and a decay rate
    -M / q = 1: V = q e^2 decays exactly like exp(-t).  Solver accuracy: 1e-6."""
    ob = lmi_observer(np.array([[1.0]]), np.array([[1.0]]))
    assert_allclose(ob.Q, [[2 / 3]], rtol=1e-6)
    assert_allclose(ob.target_margin, 2 / 3, rtol=1e-6)
    assert_allclose(ob.G, [[1.5]], rtol=1e-6)
    assert_allclose(ob.lmi_max_eig, -2 / 3, rtol=1e-6)
    assert_allclose(ob.lyapunov_rate, 1.0, rtol=1e-6)
    assert_allclose(ob.unit_abscissa, -0.5, rtol=1e-6)


@pytest.mark.numerics
def test_lmi_margin_formulation_is_balanced():
    A_H, H = augmented(A, D, S)
    ob = lmi_observer(A_H, H)
    # maximise mu with mu I <= Q <= I and M <= -mu I: both margins equal mu at the optimum
    assert_allclose(ob.Q_min_eig, ob.target_margin, rtol=1e-5)
    assert_allclose(-ob.lmi_max_eig, ob.target_margin, rtol=1e-5)
    assert ob.Q_max_eig <= 1 + 1e-7


def test_unobservable_pair_is_refused():
    # S has a mode the disturbance matrix cannot see: D = 0 in the second disturbance
    S2 = np.array([[0, 0], [0, 0.0]])
    D2 = np.hstack([B, np.zeros((4, 1))])
    A_H, H = augmented(A, D2, S2)
    with pytest.raises(DesignError):
        lmi_observer(A_H, H)


def test_lmi_matrix_against_a_hand_computed_value():
    # Q A_H = [[-2, -1], [-6, -8]], plus its transpose, minus 2 H'H = diag(2, 0):
    # M = [[-6, -7], [-7, -16]]; integers, so exact in floating point
    Q = np.array([[2.0, 1.0], [1.0, 3.0]])
    A_H = np.array([[0.0, 1.0], [-2.0, -3.0]])
    H = np.array([[1.0, 0.0]])
    assert np.array_equal(lmi_matrix(Q, A_H, H), np.array([[-6.0, -7.0], [-7.0, -16.0]]))


def test_lmi_matrix_symmetric():
    A_H, H = augmented(A, D, S)
    rng = np.random.default_rng(0)
    X = rng.standard_normal((6, 6))
    Q = X @ X.T
    M = lmi_matrix(Q, A_H, H)
    assert_allclose(M, M.T, atol=0)


def _fake_solve(status, Q_value=None, mu_value=None, raises=None):
    """A stand-in for cvxpy.Problem.solve that sets the status (and values) it is given."""

    def solve(self, *args, **kwargs):
        if raises is not None:
            raise raises
        self._status = status
        for var in self.variables():
            var.value = Q_value if var.shape else mu_value
        return None

    return solve


@pytest.mark.parametrize("status, phrase", [
    ("infeasible", r"infeasible: \(A_H, H\) is not observable, or .*ill-conditioned"),
    ("infeasible_inaccurate", "infeasible \\(inaccurate\\)"),
    ("unbounded", "unbounded: impossible for mu I <= Q <= I"),
    ("user_limit", "stopped at a user limit"),
    ("solver_error", "no solution"),
])
def test_each_solver_status_is_a_design_error_naming_it(monkeypatch, status, phrase):
    import cvxpy as cp

    monkeypatch.setattr(cp.Problem, "solve", _fake_solve(status))
    A_H, H = augmented(A, D, S)
    with pytest.raises(DesignError, match=rf"Clarabel status '{status}' \({phrase}"):
        lmi_observer(A_H, H)


def test_optimal_inaccurate_with_a_bad_q_is_refused_by_the_recheck(monkeypatch):
    import cvxpy as cp

    A_H, H = augmented(A, D, S)
    bad = np.eye(6)  # Q = I: Q A_H + A_H' Q - 2 H'H is indefinite for the YF-22 A_H
    assert np.linalg.eigvalsh(lmi_matrix(bad, A_H, H)).max() > 0
    monkeypatch.setattr(cp.Problem, "solve", _fake_solve("optimal_inaccurate", bad, 0.5))
    with pytest.raises(DesignError, match=r"status optimal_inaccurate\) returned a Q that does not satisfy the LMI"):
        lmi_observer(A_H, H)


def test_optimal_inaccurate_with_a_good_q_is_accepted(monkeypatch):
    import cvxpy as cp

    A_H, H = augmented(A, D, S)
    good = riccati_observer(A_H, H).Q
    monkeypatch.setattr(cp.Problem, "solve", _fake_solve("optimal_inaccurate", good, 0.01))
    ob = lmi_observer(A_H, H)
    assert ob.status == "optimal_inaccurate" and np.array_equal(ob.Q, good)


def test_solver_exception_is_a_design_error_naming_the_scale(monkeypatch):
    import cvxpy as cp

    monkeypatch.setattr(cp.Problem, "solve", _fake_solve(None, raises=cp.error.SolverError("boom")))
    A_H, H = augmented(A, D, S)
    with pytest.raises(DesignError, match=r"Clarabel failed \(boom\).*ill-conditioned at this scale "
                                          r"\(\|\|A\|\|_2 = 43\.3, \|\|D\|\|_2 = 44, \|\|S\|\|_2 = 2\)"):
        lmi_observer(A_H, H)


# ------------------------------------------------ decay-rate target and gain bound


def _todays_q(A_H, H):
    """The margin SDP exactly as it was before the decay-rate and gain-bound objectives."""
    import cvxpy as cp

    k = A_H.shape[0]
    Q, mu = cp.Variable((k, k), symmetric=True), cp.Variable()
    M = Q @ A_H + A_H.T @ Q - 2.0 * H.T @ H
    cp.Problem(cp.Maximize(mu), [Q >> mu * np.eye(k), Q << np.eye(k),
                                 (M + M.T) / 2 << -mu * np.eye(k)]).solve(solver=cp.CLARABEL)
    return Q.value


@pytest.mark.numerics
def test_decay_rate_zero_is_todays_design():
    """Relative 1e-6: the solver's accuracy (1e-8) with room for another BLAS kernel."""
    A_H, H = augmented(A, D, S)
    ref = _todays_q(A_H, H)
    ob = lmi_observer(A_H, H, decay_rate=0.0)
    assert np.linalg.norm(ob.Q - ref) <= 1e-6 * np.linalg.norm(ref)
    assert ob.decay_target == 0.0 and ob.gain_bound is None
    assert ob.lmi_rate_max_eig == ob.lmi_max_eig
    # the certified exponent is half V's rate at beta = 0 (less rounding)
    assert ob.lyapunov_rate / 2 * (1 - 1e-9) < ob.rate < ob.lyapunov_rate / 2


@pytest.mark.numerics
def test_decay_rate_beta_is_the_margin_sdp_on_the_shifted_matrix():
    A_H, H = augmented(A, D, S)
    ref = _todays_q(A_H + 1.0 * np.eye(6), H)
    ob = lmi_observer(A_H, H, decay_rate=1.0)
    assert np.linalg.norm(ob.Q - ref) <= 1e-6 * np.linalg.norm(ref)


@pytest.mark.numerics
@pytest.mark.parametrize("route", [lmi_observer, riccati_observer])
@pytest.mark.parametrize("beta", [0.5, 1.0, 2.0])
def test_every_error_block_decays_faster_than_beta(route, beta):
    """c lambda in {1, 2, 3 + 4j} all have c Re(lambda) >= 1, so each block
    A_H - c lambda G H must have abscissa <= -rate < -beta (docs/maths.md, M4).
    Eigenvalues of these 6 x 6 matrices are accurate to about 1e-12 (relative to
    their norm, below 100): 1e-9 is slack for rounding only."""
    A_H, H = augmented(A, D, S)
    ob = route(A_H, H, decay_rate=beta)
    assert ob.decay_target == beta and ob.rate > beta
    for c_lam in (1.0, 2.0, 3.0 + 4.0j):
        absc = np.linalg.eigvals(A_H - c_lam * ob.G @ H).real.max()
        assert absc < -beta
        assert absc <= -ob.rate + 1e-9
    # the stored (4) numbers keep their meaning: they are of the unshifted M
    assert_allclose(ob.lmi_max_eig, np.linalg.eigvalsh(lmi_matrix(ob.Q, A_H, H)).max(), rtol=1e-9)
    assert_allclose(ob.lmi_rate_max_eig, np.linalg.eigvalsh(lmi_matrix(ob.Q, A_H, H, beta)).max(),
                    rtol=1e-9)
    assert_allclose(lmi_matrix(ob.Q, A_H, H, beta) - lmi_matrix(ob.Q, A_H, H), 2 * beta * ob.Q,
                    atol=1e-12 * np.abs(ob.Q).max() * 100)
    assert_allclose(ob.norm_G, np.linalg.svd(ob.G, compute_uv=False)[0], rtol=1e-12)


@pytest.mark.numerics
def test_a_binding_gain_bound_is_met():
    """At beta = 1 the unconstrained G has ||G||_2 = 10.9; g = 5 is feasible (the least
    bound is about 2.9) and binding."""
    A_H, H = augmented(A, D, S)
    free = lmi_observer(A_H, H, decay_rate=1.0)
    assert free.norm_G > 5
    ob = lmi_observer(A_H, H, decay_rate=1.0, gain_bound=5.0)
    assert np.linalg.svd(ob.G, compute_uv=False)[0] <= 5.0
    assert ob.gain_bound == 5.0 and ob.rate > 1.0
    assert np.linalg.eigvals(A_H - 2.0 * ob.G @ H).real.max() < -1.0


def _least_in(message):
    found = re.search(r"the least bound this formulation certifies at that rate is ([0-9.e+-]+)", message)
    assert found, message
    return float(found.group(1))


@pytest.mark.numerics
def test_an_infeasible_gain_bound_names_an_achievable_and_tight_least_bound():
    A_H, H = augmented(A, D, S)
    with pytest.raises(DesignError, match=r"\|\|G\|\|_2 <= 1 cannot be met together with decay_rate 2") as info:
        lmi_observer(A_H, H, decay_rate=2.0, gain_bound=1.0)
    assert info.value.field == "design.gain_bound"
    least = _least_in(info.value.message)
    assert 1.0 < least < 14.11  # below the unconstrained design's ||G||_2 at beta = 2
    ob = lmi_observer(A_H, H, decay_rate=2.0, gain_bound=1.01 * least)  # achievable
    assert np.linalg.svd(ob.G, compute_uv=False)[0] <= 1.01 * least and ob.rate > 2.0
    with pytest.raises(DesignError, match="cannot be met"):  # and not far from tight
        lmi_observer(A_H, H, decay_rate=2.0, gain_bound=0.9 * least)


@pytest.mark.numerics
def test_least_gain_bound_without_a_rate_says_rate_zero():
    A_H, H = augmented(A, D, S)
    least = least_gain_bound(A_H, H)
    assert 0 < least.norm_G <= least.bound
    # at rate 0 on a Hurwitz A the least bound is only the one with the search's rate
    # margin (a slower observer needs less gain); 1e-12 is below anything that certifies
    with pytest.raises(DesignError, match="together with decay_rate 0: the least bound") as info:
        lmi_observer(A_H, H, gain_bound=1e-12)
    assert _least_in(info.value.message) == least.bound
    ob = lmi_observer(A_H, H, gain_bound=1.01 * least.bound)
    assert np.linalg.svd(ob.G, compute_uv=False)[0] <= 1.01 * least.bound and ob.rate > 0


def test_gain_bound_search_maps_solver_statuses(monkeypatch):
    import cvxpy as cp

    monkeypatch.setattr(cp.Problem, "solve", _fake_solve("infeasible"))
    A_H, H = augmented(A, D, S)
    with pytest.raises(DesignError, match=r"least gain bound at decay rate 1: Clarabel status 'infeasible'") as info:
        lmi_observer(A_H, H, decay_rate=1.0, gain_bound=3.0)
    assert info.value.field == "design.gain_bound"


@pytest.mark.parametrize("kwargs, field", [
    ({"decay_rate": -1.0}, "design.decay_rate"), ({"decay_rate": float("nan")}, "design.decay_rate"),
    ({"gain_bound": 0.0}, "design.gain_bound"), ({"gain_bound": float("inf")}, "design.gain_bound"),
])
def test_bad_objectives_are_spec_errors(kwargs, field):
    A_H, H = augmented(A, D, S)
    with pytest.raises(SpecError) as info:
        lmi_observer(A_H, H, **kwargs)
    assert info.value.field == field


def test_gain_norm_rule_demands_the_bound_beyond_rounding():
    G = np.array([[3.0, 0.0], [0.0, 1.0], [0.0, 0.0]])
    assert not gain_norm(G, 3.0).holds  # equal is not beyond rounding
    assert gain_norm(G, 3.0 * (1 + 1e-12)).holds  # rounding is 16 * 3 * eps * sqrt(10) = 3.4e-14
    assert not gain_norm(G, 2.9).holds
    assert gain_norm(G, 3.1).margin == pytest.approx(0.1, rel=1e-9)


def test_lmi_rate_rule_in_closed_form():
    """A_H = [[1]], H = [[1]], beta = 0.5, q = 1/2: M_beta = 2 q (1 + beta) - 2 = -1/2 and
    rate = beta - M_beta / (2 q) = 1, which is exact: G = 1/q = 2, A_H - G H = -1.  The
    rule must land just below 1 (rounding subtracted), never above."""
    rate = lmi_rate(np.array([[0.5]]), np.array([[-0.5]]), 0.5)
    assert rate.holds and 1 - 1e-13 < rate.value < 1 and rate.margin == pytest.approx(0.5)
    assert not lmi_rate(np.array([[0.5]]), np.array([[1e-3]]), 0.5).holds  # M_beta not < 0
    # lambda_max = -1e-16 is within the rounding of a matrix of norm 1 (16 * 2 * eps = 7e-15)
    assert not lmi_rate(np.eye(2) / 2, np.diag([-1.0, -1e-16]), 0.5).holds


def test_a_meetable_bound_that_fails_its_recheck_says_so_not_raise_the_bound(monkeypatch):
    """When g is above the least bound but the re-check of G refuses the design, the
    error must not tell the user to raise gain_bound: it names both numbers and the cause."""
    import cdr_design.synthesis.observer as observer
    from cdr_design.rules import Verdict

    monkeypatch.setattr(observer, "gain_norm", lambda G, g: Verdict(False, 9.0, g, g - 9.0))
    A_H, H = augmented(A, D, S)
    with pytest.raises(DesignError) as info:
        lmi_observer(A_H, H, decay_rate=1.0, gain_bound=5.0)
    msg = info.value.message
    assert info.value.field == "design.gain_bound"
    assert re.search(r"above the least bound this formulation certifies at decay rate 1 \(2\.8\d\d\)", msg), msg
    assert "does not prove ||G||_2 <= 5 beyond rounding" in msg and "Raise gain_bound" not in msg
