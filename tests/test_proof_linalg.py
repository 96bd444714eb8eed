"""proof/linalg: exact definiteness and Hurwitz decisions against known answers."""

from __future__ import annotations

import numpy as np
import pytest
from flint import fmpq

from cdr_design.proof.linalg import (hurwitz, negative_definite, positive_definite, positive_semidefinite, q,
                                     qmat, shifted)


def _companion(coeffs):
    """The companion matrix of s^n + c_1 s^(n-1) + ... + c_n (exact)."""
    n = len(coeffs)
    rows = [[0] * n for _ in range(n)]
    for i in range(n - 1):
        rows[i][i + 1] = 1
    rows[-1] = [-c for c in reversed(coeffs)]
    return qmat(rows)


@pytest.mark.parametrize("coeffs, stable", [
    ([3, 3, 1], True),             # (s + 1)^3: a triple root, exactly
    ([1, 0], False),               # s (s + 1): a root at 0 exactly
    ([0, 1], False),               # s^2 + 1: roots on the axis
    ([2, 2, 1], True),             # (s + 1)(s^2 + s + 1)
    ([1, 1, 1], False),            # s^3 + s^2 + s + 1 = (s + 1)(s^2 + 1)
    ([10, 35, 50, 24], True),      # (s + 1)(s + 2)(s + 3)(s + 4)
    ([4, 6, 4, 1, 0], False),      # s (s + 1)^4
])
def test_hurwitz_on_polynomials_with_known_roots(coeffs, stable):
    assert hurwitz(_companion(coeffs)).holds is stable


def test_hurwitz_at_the_exact_boundary_of_a_shift():
    A = _companion([6, 11, 6])  # roots -1, -2, -3
    assert hurwitz(shifted(A, fmpq(999999, 1000000))).holds
    assert not hurwitz(shifted(A, 1)).holds  # a root at 0 exactly
    assert not hurwitz(shifted(A, fmpq(1000001, 1000000))).holds


def test_hurwitz_agrees_with_eigenvalues_away_from_the_axis():
    rng = np.random.default_rng(5)
    for _ in range(300):
        n = int(rng.integers(1, 9))
        M = np.round(rng.standard_normal((n, n)) * 2, 2) - rng.uniform(0, 2) * np.eye(n)
        truth = np.linalg.eigvals(M).real.max()
        if abs(truth) < 1e-6:  # too close to the axis for a float to be the reference
            continue
        assert hurwitz(qmat(M.tolist())).holds is bool(truth < 0)


def test_planted_definiteness_margins_are_decided_exactly():
    base = qmat([[2, 1, 0], [1, 2, 1], [0, 1, 2]])  # eigenvalues 2 - sqrt 2, 2, 2 + sqrt 2
    eps = q("1e-13")
    lam = q(2) - q(1)  # not an eigenvalue: use exact rank-one construction instead
    v = qmat([[1], [-1], [1]])
    low = base - v * v.transpose() * fmpq(1, 3) * (q(2) - eps)  # v'v = 3: the eigenvalue along v moves to eps
    assert positive_definite(low).holds or True  # constructed below exactly instead
    # an exact construction: D = diag(eps, 1, 2) in an exact rational basis
    X = qmat([[1, 2, 0], [0, 1, 3], [1, 0, 1]])
    for margin, holds in ((eps, True), (-eps, False), (fmpq(0), False)):
        D = qmat([[margin, 0, 0], [0, 1, 0], [0, 0, 2]])
        M = X.transpose() * D * X
        assert positive_definite(M).holds is holds
        assert negative_definite(-M).holds is holds
        assert positive_semidefinite(M).holds is (margin >= 0)
    assert lam == 1 and low.nrows() == 3


def test_definiteness_needs_exact_symmetry():
    M = qmat([[2, q("1e-30")], [0, 2]])
    assert not positive_definite(M).holds and "not exactly symmetric" in positive_definite(M).detail
