"""The dense factorisations of one matrix (L or Lbar), computed once per matrix object (docs/maths.md, M20).

The design passes one Laplacian (or Lbar) object to every step that needs its
spectrum: the numeric eigenvalues (alpha), the spectral route's certified bound, the
exact route's certified discs and the conservatism report.  Each large component's
factorisation (:class:`~cdr_design.synthesis.dense_block.DenseBlock`, or a symmetric
component's Cholesky bound) is kept here, keyed by the identity of that object, and
forgotten with it.  The certificate re-check rebuilds its own Laplacian from the
embedded spec, so it gets factorisations of its own and shares nothing with the design.
"""

from __future__ import annotations

import weakref

import numpy as np
import scipy.sparse as sp

from cdr_design.synthesis.dense_block import DenseBlock, _threads
from cdr_design.synthesis.arpack import nearest_zero
from cdr_design.rules import EPS, cholesky_above, rounded_up

__all__ = ["store", "source_block", "component_block", "nearest_two", "symmetric_floor", "symmetric_ceiling"]

_STORES: dict[int, tuple[weakref.ref, dict]] = {}


def store(matrix) -> dict:
    """The factorisations kept for ``matrix`` (a fresh dict for a new object)."""
    key = id(matrix)
    entry = _STORES.get(key)
    if entry is None or entry[0]() is not matrix:
        entry = (weakref.ref(matrix, lambda _, k=key: _STORES.pop(k, None)), {})
        _STORES[key] = entry
    return entry[1]


def _sub(csr: sp.csr_array, idx: np.ndarray) -> sp.csr_array:
    return sp.csr_array(csr[idx][:, idx])


def source_block(matrix, csr: sp.csr_array, idx: np.ndarray, err: np.ndarray) -> DenseBlock:
    """The grounded block ``R = L_g - 1 l_1^T`` of the source component ``idx`` (its first agent
    grounded): its eigenvalues are the component's nonzero ones (docs/maths.md, M6 (a))."""
    memo = store(matrix)
    key = ("source", int(idx[0]), int(idx.size))
    if key not in memo:
        sub = _sub(csr, idx)
        memo[key] = DenseBlock(sub[1:, 1:], np.ones(idx.size - 1), sub[[0], 1:].toarray().ravel(), err[idx[1:]])
    return memo[key]


def component_block(matrix, csr: sp.csr_array, idx: np.ndarray, err: np.ndarray) -> DenseBlock:
    """A non-source component's diagonal block, factorised once."""
    memo = store(matrix)
    key = ("block", int(idx[0]), int(idx.size))
    if key not in memo:
        memo[key] = DenseBlock(_sub(csr, idx), None, None, err[idx])
    return memo[key]


def nearest_two(matrix, sub: sp.csr_array, first: int) -> np.ndarray:
    """The two eigenvalues nearest 0 of the symmetric component ``sub`` of ``matrix`` whose least
    agent is ``first``, ascending (shift-invert ARPACK, an estimate), computed once: the numeric
    alpha and the Cholesky proof's first shift read the same numbers."""
    memo = store(matrix)
    key = ("nearest", int(first), int(sub.shape[0]))
    if key not in memo:
        memo[key] = np.sort(nearest_zero(sub, 2, True).real)
    return memo[key]


def symmetric_floor(matrix, csr: sp.csr_array, idx: np.ndarray, err: np.ndarray,
                    backoff: tuple[float, float, int]) -> tuple[float, float, str]:
    """A certified lower bound on lambda_2 of the symmetric source component ``idx``: ``(a, the
    computed lambda_2, how)`` (``a = -inf`` when none is proven).

    ``lambda_min(L_c + beta 1 1^T) > a`` implies ``x^T L_c x > a |x|^2`` on ``1``-perp, which is
    invariant under the exact symmetric ``L_c`` (``L_c 1 = 0``) and holds its other
    eigenvalues: so ``lambda_2 > a``.  Proven by :func:`rules.cholesky_above`, with the
    perturbation ``u ||M||_F`` (one rounding per entry of ``M = fl(L_c + beta 1 1^T)``) plus
    ``max err_i`` (the stored diagonal's distance to the exact degrees).  ``beta m = 2
    max(a, mean degree)`` keeps the eigenvalue along ``1`` clear of a.  The first shift
    is below the computed lambda_2 (shift-invert ARPACK, an estimate) by twice the
    Cholesky test's own margin, then backs off geometrically (``backoff = (start,
    factor, steps)``).
    """
    memo = store(matrix)
    key = ("floor", int(idx[0]), int(idx.size))
    if key in memo:
        return memo[key]
    sub = _sub(csr, idx)
    estimate = float(nearest_two(matrix, sub, int(idx[0]))[1])
    dense = sub.toarray()
    m = dense.shape[0]
    mean = float(np.trace(dense)) / m
    start, factor, steps = backoff
    a = estimate
    beta = 2.0 * max(abs(estimate), mean) / m
    M = dense + beta
    del dense
    pert = rounded_up(EPS / 2.0 * float(np.linalg.norm(M, "fro")) + float(err[idx].max(initial=0.0)), m + 4)
    trace = float(np.abs(np.diagonal(M)).sum())
    own = (m + 1) * EPS * (trace + m * abs(estimate))  # about the margin cholesky_above adds
    delta = max(start * abs(estimate), 2.0 * (own + pert))
    out = (-np.inf, estimate, f"no Cholesky factorisation proved lambda_2 > a for a from {estimate - delta:.6g} down")
    for _ in range(steps):
        a = estimate - delta
        with _threads(m):
            holds = cholesky_above(M, a, pert).holds
        if holds:
            out = (a, estimate, f"a Cholesky factorisation of L_c + beta 1 1^T - a I proves lambda_2 > {a:.6g} (computed "
                      f"lambda_2 {estimate:.6g}; the proof's rounding allowance {own + pert:.3g}, relative to the "
                      "trace)")
            break
        delta *= factor
    memo[key] = out
    return out


def symmetric_ceiling(csr: sp.csr_array, idx: np.ndarray, err: np.ndarray) -> float:
    """An upper bound on lambda_max of the symmetric component ``idx``: Gershgorin, ``max_i (d_i +
    sum_j |l_ij|)`` for the exact matrix (the stored diagonal plus ``err_i``), rounded up."""
    sub = _sub(csr, idx)
    rows = np.asarray(abs(sub).sum(axis=1)).ravel() + err[idx]
    return float(rounded_up(float(rows.max(initial=0.0)) + float(err[idx].max(initial=0.0)), sub.shape[0] + 3))
