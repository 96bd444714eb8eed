"""A certified transient bound for the leader-follower error dynamics (docs/maths.md, M21).

``||e(t)|| <= rho exp(-beta t) ||e(0)||`` for ``e' = (I (x) A_H - c Lbar (x) G H) e``, from
one Lyapunov matrix of the whole network, block diagonal by agent.

* *Dissipation* (the first method): each follower class (in-degree d, ``k = c d``) has a
  bounded-real certificate ``(gamma_beta, X)`` of its link at rate beta
  (:mod:`cdr_design.synthesis.link_gain`), so ``d/dt (e_i' X e_i) + 2 beta e_i' X e_i <=
  gamma_i^2 |u_i|^2 - |y_i|^2``.  Weights with ``w_j >= sum_(i <- j) w_i gamma_i^2 a_ij / d_i``
  (one sparse solve, triangular on a DAG: O(edges)) make ``V = sum w_i e_i' X_i e_i`` decay
  like ``exp(-2 beta t)``; ``rho = sqrt(cond blkdiag(w_i X_i))``.  On a cycle of followers the
  weights need ``gamma^2 < 1`` around it, which the floor gamma >= 1 forbids; then
* *Lyapunov* (:mod:`cdr_design.synthesis.network_lyapunov`): ``P = blkdiag(w_i Q)`` with an
  M-matrix argument.

The design searches beta for the least certified time to a tolerance, ``ln(rho / tol) /
beta``; the verifier re-proves the stored claim with :func:`prove_dissipation` or
:func:`cdr_design.synthesis.network_lyapunov.prove_lyapunov`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from cdr_design.rules import EPS
from cdr_design.rules.transient import (TRANSIENT_STORE, brl_holds, dissipation_weights_hold, laplacian_links,
                                        network_condition)
from cdr_design.synthesis.lemma3 import sparse_solve, triangular_order
from cdr_design.synthesis.link_gain import class_certificates, proven_kappa
from cdr_design.synthesis.network_lyapunov import agent_weights, prove_lyapunov, rounded_shift

__all__ = ["TransientBound", "transient_bounds", "RATE_GRID", "prove_dissipation", "dissipation_weights", "follower_classes",
           "depths", "numeric_peak", "PEAK_LIMIT", "time_to"]

#: The numeric peak ``sup_t ||exp(M t)||`` is sampled densely up to this many error states
#: (``followers x (n + s)``); above it the report says "not computed".
PEAK_LIMIT = 240
#: The rates tried: ``j / RATE_GRID`` of the error dynamics' certified rate, j = 1 .. RATE_GRID - 1.
RATE_GRID = 10


@dataclass(frozen=True)
class TransientBound:
    """A certified ``||e(t)|| <= rho exp(-rate t) ||e(0)||`` and what proves it.

    Attributes
    ----------
    method : str
        ``"dissipation"`` or ``"lyapunov"`` (M21).
    rate : float
        beta.
    weights : ndarray (followers,)
        The agent weights (the largest is 1).
    gammas, Xs : ndarray or None
        Dissipation: each class's gain at rate beta and its X (classes as
        :func:`follower_classes`).
    kappa : float or None
        Lyapunov: the kappa of its step 1.
    rho : float
        The stored constant (the proven one times ``1 + TRANSIENT_STORE``).
    tolerance, time : float
        ``simulation.tolerance`` and ``max(0, ln(rho / tol) / rate)``.
    """

    method: str
    rate: float
    weights: np.ndarray
    gammas: np.ndarray | None
    Xs: np.ndarray | None
    kappa: float | None
    rho: float
    tolerance: float
    time: float


def time_to(rho: float, tol: float, rate: float) -> float:
    """``max(0, ln(rho / tol) / rate)``: when the bound ``rho exp(-rate t)`` reaches tol."""
    if not (rate > 0 and math.isfinite(rho)):
        return math.inf
    return max(0.0, math.log(rho / tol) / rate)


def follower_classes(lbar: sp.sparray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(d, index, count)``: the distinct in-degrees (ascending), each follower's class, and
    followers per class."""
    d = sp.csr_array(lbar, dtype=float).diagonal()
    classes, inverse, counts = np.unique(d, return_inverse=True, return_counts=True)
    return classes, inverse.astype(np.int64), counts.astype(np.int64)


def dissipation_weights(lbar: sp.sparray, gamma_agent: np.ndarray) -> np.ndarray | None:
    """``w`` with ``w_j = 1 + sum_(i <- j) w_i gamma_i^2 (1 + 1e-6) a_ij / d_i`` (one sparse solve;
    triangular on a DAG), scaled so that the largest is 1; None unless finite and positive.
    The ``1 + 1e-6`` leaves each agent a slack relative to its own weight."""
    L = sp.csr_array(lbar, dtype=float)
    n = L.shape[0]
    rec, snd, a = laplacian_links(L)
    d = L.diagonal()
    vals = gamma_agent[rec] ** 2 * (1.0 + 1e-6) * a / d[rec]
    M = sp.csr_array((np.concatenate([np.ones(n), -vals]),
                      (np.concatenate([np.arange(n), snd]), np.concatenate([np.arange(n), rec]))), shape=(n, n))
    with np.errstate(all="ignore"):
        w = sparse_solve(M, np.ones(n), False)
    if not (np.all(np.isfinite(w)) and np.all(w > 0)):
        return None
    return w / float(w.max())


def prove_dissipation(A_H, H, G, lbar, c: float, beta: float, gammas, Xs, w) -> tuple[float, str]:
    """The constant ``rho`` that the dissipation claim ``(beta, gammas, Xs, w)`` proves for the
    deployed G and c (inf when it proves nothing), and why."""
    L = sp.csr_array(lbar, dtype=float)
    classes, index, _ = follower_classes(L)
    gammas, Xs, w = (np.asarray(x, dtype=float) for x in (gammas, Xs, w))
    dim = A_H.shape[0]
    if not (math.isfinite(beta) and beta > 0 and math.isfinite(c) and c > 0):
        return math.inf, "the rate and c must be finite and positive"
    if gammas.shape != classes.shape or Xs.shape != (classes.size, dim, dim) or w.shape != (L.shape[0],):
        return math.inf, (f"expected one gain and one {dim} x {dim} X per class ({classes.size} classes) and one "
                          f"weight per follower ({L.shape[0]})")
    ok = brl_holds(Xs, A_H, H, G, c * classes, gammas, beta)
    if not np.all(ok):
        j = int(np.flatnonzero(~ok)[0])
        return math.inf, f"the bounded-real inequality at rate {beta:.6g} fails for in-degree {classes[j]:.6g}"
    v = dissipation_weights_hold(L, w, gammas[index])
    if not v.holds:
        return math.inf, f"the weights do not pay for the links' supply (least slack {v.value:.3g})"
    cond = network_condition(Xs, w, index)
    return math.sqrt(cond) * (1.0 + 4.0 * EPS), "dissipation"


def depths(lbar: sp.csr_array) -> np.ndarray | None:
    """Each follower's depth (links on the longest path from the leader; 1 for an agent
    that hears only the leader), or None when the followers have a cycle.  O(edges), in
    a topological order (:func:`triangular_order`)."""
    n = lbar.shape[0]
    tri = triangular_order(lbar)
    if tri is None:
        return None if n else np.zeros(0, dtype=np.int64)
    perm, lower = tri
    order = perm if lower else perm[::-1]
    L = sp.csr_array(lbar)
    indptr, indices = L.indptr.tolist(), L.indices.tolist()
    depth = [0] * n
    for i in order.tolist():
        best = 0
        for j in indices[indptr[i]:indptr[i + 1]]:
            if j != i and depth[j] > best:
                best = depth[j]
        depth[i] = best + 1
    return np.asarray(depth, dtype=np.int64)


def _norm2(P: np.ndarray, v: np.ndarray) -> tuple[float, np.ndarray]:
    """``||P||_2`` by power iteration on ``P'P`` from ``v`` (a lower estimate, converged from the
    previous time's top vector in a few steps), and the new top vector."""
    for _ in range(6):
        u = P @ v
        v = P.T @ u
        nv = float(np.linalg.norm(v))
        if not (nv > 0 and math.isfinite(nv)):
            return (0.0 if nv == 0 else math.inf), v
        v = v / nv
    return float(np.linalg.norm(P @ v)), v


def numeric_peak(A_H, H, G, lbar, c: float, horizon: float) -> tuple[float, float] | None:
    """``(max ||exp(M t)||_2, t)`` over 300 times in ``[0, horizon]`` (100 in its first 5%, where a
    large c peaks, then 200 evenly), M the dense error dynamics (numeric: a sampled lower
    estimate of the supremum; the 2-norm by warm-started power iteration, a full SVD every
    25 samples), None above :data:`PEAK_LIMIT`."""
    k = A_H.shape[0]
    n = lbar.shape[0]
    if n * k > PEAK_LIMIT or not (horizon > 0 and math.isfinite(horizon)):
        return None
    M = np.kron(np.eye(n), A_H) - c * np.kron(sp.csr_array(lbar).toarray(), G @ H)
    P = np.eye(n * k)
    v = np.ones(n * k) / math.sqrt(n * k)
    best, when, t, j = 1.0, 0.0, 0.0, 0
    for steps, span in ((100, 0.05 * horizon), (200, 0.95 * horizon)):
        h = span / steps
        step = sla.expm(M * h)
        for _ in range(steps):
            P = step @ P
            t += h
            j += 1
            if j % 25 == 0:
                _, _, vh = np.linalg.svd(P)
                v = vh[0]
            val, v = _norm2(P, v)
            if not math.isfinite(val):
                return best, when
            if val > best:
                best, when = val, t
    return best, when


def _dissipation(A_H, H, G, S, Q, lbar, c, beta, classes, index):
    gam, Xs, _ = class_certificates(Q, A_H, H, G, S, c * classes, beta)
    if not np.all(np.isfinite(gam)):
        return None
    w = dissipation_weights(lbar, gam[index])
    if w is None:
        return None
    return gam, Xs, w


def transient_bounds(Q, A_H, H, G, S, lbar, c: float, top_rate: float,
                     tol: float) -> tuple[TransientBound, TransientBound] | None:
    """Two certified bounds over a grid of rates below ``top_rate`` (the error dynamics'
    certified rate): the least ``rho`` (a bound on the peak, ``sup_t ||e(t)|| / ||e(0)||``) and
    the least time to ``tol``.  The dissipation method, or on a cycle of followers the
    Lyapunov one, each proven by its own ``prove_*``; None when no rate proves."""
    L = sp.csr_array(lbar, dtype=float)
    if not (top_rate > 0 and math.isfinite(top_rate)) or L.shape[0] == 0:
        return None
    classes, index, _ = follower_classes(L)
    found = []
    for j in range(1, RATE_GRID):
        beta = top_rate * j / RATE_GRID
        cert = _dissipation(A_H, H, G, S, Q, L, c, beta, classes, index)
        if cert is not None:
            gam, Xs, w = cert
            rho, _ = prove_dissipation(A_H, H, G, L, c, beta, gam, Xs, w)
            if math.isfinite(rho):
                found.append(("dissipation", beta, rho, gam, Xs, w, None))
                continue
        pk = proven_kappa(Q, A_H, H, beta)
        if pk is None:
            continue
        for _method, w in agent_weights(L, rounded_shift(pk[0], c)):
            w = w / float(w.max())
            rho, _ = prove_lyapunov(Q, A_H, H, G, L, c, beta, pk[0], w)
            if math.isfinite(rho):
                found.append(("lyapunov", beta, rho, None, None, w, pk[0]))
    if not found:
        return None

    def claim(f) -> TransientBound:
        method, beta, rho, gam, Xs, w, kappa = f
        stored = rho * (1.0 + TRANSIENT_STORE)
        return TransientBound(method=method, rate=beta, weights=w, gammas=gam, Xs=Xs, kappa=kappa, rho=stored,
                              tolerance=tol, time=time_to(stored, tol, beta))

    peak = min(found, key=lambda f: (f[2], -f[1]))
    settle = min(found, key=lambda f: time_to(f[2], tol, f[1]))
    return claim(peak), claim(settle)
