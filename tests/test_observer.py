"""The observer LMI (4): residuals re-checked in numpy, G = Q^-1 H', the Riccati route."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from cdr_design.errors import DesignError
from cdr_design.design.observer import augmented, lmi_matrix, lmi_observer, riccati_observer

A = np.array([[-0.284, -23.096, 2.420, 9.913], [0, -4.117, 0.843, 0.272],
              [0, -33.884, -8.263, -19.543], [0, 0, 1, 0]])
B = np.array([[20.168], [0.544], [-39.085], [0]])
S = np.array([[0, 2.0], [-2.0, 0]])
D = B @ np.array([[1.0, 0.0]])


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
    assert_allclose(ob.decay_rate, -ob.lmi_max_eig / ob.Q_max_eig)
    # c lambda = 1 closes a Hurwitz observer (the LMI says so)
    assert np.linalg.eigvals(A_H - ob.G @ H).real.max() < 0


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


def test_lmi_matrix_symmetric():
    A_H, H = augmented(A, D, S)
    rng = np.random.default_rng(0)
    X = rng.standard_normal((6, 6))
    Q = X @ X.T
    M = lmi_matrix(Q, A_H, H)
    assert_allclose(M, M.T, atol=0)
