"""choose_feedback with a decay-rate target: LQR on A + beta I, and a K that cannot reach
the rate refused with the slowest mode it does reach (docs/maths.md, M9)."""

import numpy as np
import pytest
import scipy.linalg
from numpy.testing import assert_allclose

from cdr_design.synthesis.feedback import choose_feedback
from cdr_design.errors import DesignError, SpecError

from conftest import load_config

_SYSTEM = load_config("yf22")["system"]  # the paper's Section VII plant, as shipped
A = np.array(_SYSTEM["A"], dtype=float)
B = np.array(_SYSTEM["B"], dtype=float)


def _abscissa(mat):
    return np.linalg.eigvals(mat).real.max()


def test_zero_k_cannot_reach_half_and_the_message_names_the_slowest_mode():
    with pytest.raises(DesignError) as info:
        choose_feedback(A, B, "zero", decay_rate=0.5)
    assert info.value.field == "design.decay_rate"
    assert "K zero: A's slowest mode is -0.284, which does not reach -0.5" in info.value.message


def test_a_given_slow_k_is_refused_naming_a_minus_bk():
    # LQR at beta = 0 stabilises A - BK only to about -0.043 on this plant (slower than A)
    K = choose_feedback(A, B, "lqr").K
    slow = _abscissa(A - B @ K)
    assert -0.5 < slow < 0
    with pytest.raises(DesignError, match=r"K given: A - BK's slowest mode is -0\.04") as info:
        choose_feedback(A, B, K, decay_rate=0.5)
    assert info.value.field == "design.decay_rate"


@pytest.mark.numerics
@pytest.mark.parametrize("beta", [0.5, 1.0, 2.0])
def test_auto_and_lqr_with_a_rate_give_an_lqr_k_that_meets_it(beta):
    fb = choose_feedback(A, B, "auto", decay_rate=beta)
    assert fb.source.startswith("auto: lqr on A + ") and np.any(fb.K)
    absc = _abscissa(A - B @ fb.K)
    assert absc < -beta
    # the certified rate is at least beta and no more than what the spectrum shows
    assert beta <= fb.rate <= -absc and fb.decay_target == beta
    # the same K as LQR on A + beta I computed here (same LAPACK call: 1e-10 relative
    # leaves room for nothing but a different formula)
    X = scipy.linalg.solve_continuous_are(A + beta * np.eye(4), B, np.eye(4), np.eye(1))
    assert_allclose(fb.K, B.T @ X, rtol=1e-10)
    assert_allclose(choose_feedback(A, B, "lqr", decay_rate=beta).K, fb.K, rtol=0, atol=0)


def test_lqr_with_rate_zero_is_todays_lqr():
    X = scipy.linalg.solve_continuous_are(A, B, np.eye(4), np.eye(1))
    fb = choose_feedback(A, B, "lqr", decay_rate=0.0)
    assert_allclose(fb.K, B.T @ X, rtol=1e-10)
    assert fb.source == "lqr (Q = I, R = I)"  # today's label, which the report prints
    assert fb.decay_target == 0.0 and 0 < fb.rate <= -_abscissa(A - B @ fb.K)


def test_auto_keeps_zero_when_a_already_meets_the_rate():
    fb = choose_feedback(A, B, "auto", decay_rate=0.2)  # A's slowest mode is -0.284
    assert not np.any(fb.K) and fb.source == "auto: zero (A meets decay rate 0.2)"
    assert 0.2 < fb.rate <= 0.284


def test_an_uncontrollable_slow_mode_cannot_be_sped_up_by_lqr():
    A2 = np.diag([-1.0, -0.1])  # the -0.1 mode is not moved by B
    B2 = np.array([[1.0], [0.0]])
    assert choose_feedback(A2, B2, "lqr").abscissa == pytest.approx(-0.1, rel=1e-9)
    for choice in ("lqr", "auto"):
        with pytest.raises(DesignError, match=r"\(A \+ 0\.5 I, B\) is probably not stabilisable") as info:
            choose_feedback(A2, B2, choice, decay_rate=0.5)
        assert info.value.field == "design.decay_rate"


@pytest.mark.parametrize("bad", [-0.1, float("nan"), float("inf")])
def test_a_bad_decay_rate_is_a_spec_error(bad):
    with pytest.raises(SpecError) as info:
        choose_feedback(A, B, "auto", decay_rate=bad)
    assert info.value.field == "design.decay_rate"


def test_a_given_fast_enough_k_is_kept_with_its_certified_rate():
    K = choose_feedback(A, B, "lqr", decay_rate=1.0).K  # abscissa below -1
    fb = choose_feedback(A, B, K, decay_rate=0.5)
    assert fb.source == "given" and np.array_equal(fb.K, K)
    assert 1.0 < fb.rate <= -_abscissa(A - B @ K)
