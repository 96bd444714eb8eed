"""The rules of the transient bound and the string gains (docs/maths.md, M21).

Each proof step is a rule with its rounding argument, so that the design and the
verifier apply the same test:

* :func:`block_margin`: ``lambda_max(Q (A_H + beta I) + (A_H + beta I)' Q - 2 kappa H'H) < -mu``;
* :func:`weights_psd`: ``W (Lbar - s I) + (Lbar - s I)' W >= 0`` by one 2 x 2 inequality
  per link (the agent weights of a network Lyapunov matrix ``blkdiag(w_i Q)``);
* :func:`coupling_residual`, :func:`perturbation_room`: what the deployed G (not exactly
  ``Q^-1 H'``) costs the network inequality;
* :func:`brl_holds`: the bounded-real inequality that proves a per-link gain (and the
  dissipation inequality of each agent), :func:`dissipation_weights_hold` and
  :func:`network_condition`: the network's weights and the conditioning of its Lyapunov matrix;
* :func:`condition_bound`: ``lambda_max / lambda_min`` of Q from above.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp

from cdr_design.rules.core import EPS, Verdict, eig_rounding, symmetrise
from cdr_design.rules.coupling_gain import dot_rounding, rounded_up

__all__ = ["laplacian_links", "TRANSIENT_WARN", "TRANSIENT_STORE", "ASTRONOMICAL", "block_margin", "weights_psd", "coupling_residual", "dissipation_weights_hold", "network_condition",
           "perturbation_room", "brl_holds", "condition_bound", "stored_above"]

#: A certified or numeric peak of the error above this is reported as amplification,
#: with the remedies (issue 18: "say 10").  A report threshold, not a tolerance.
TRANSIENT_WARN = 10.0
#: A stored upper bound (rho, gamma, the path gain) is the certified one times
#: ``1 + TRANSIENT_STORE``: the verifier recomputes the bound on its own machine (other
#: eigenvalue bits), and a larger constant is a weaker claim, so the slack is sound and
#: leaves room for another BLAS kernel.  Far above any rounding of the bound (1e-13).
TRANSIENT_STORE = 1e-6
#: A bound above this is "astronomically large": reported in words with the depth that
#: causes it (it is still a valid bound; a float holds it).
ASTRONOMICAL = 1e12


def _fro(a) -> float:
    return float(np.linalg.norm(np.asarray(a), "fro"))


def block_margin(Q: np.ndarray, A_H: np.ndarray, H: np.ndarray, beta: float, kappa: float) -> Verdict:
    """``N = Q (A_H + beta I) + (A_H + beta I)' Q - 2 kappa H'H <= -mu I`` with ``mu = margin > 0``.

    ``N`` is formed in floating point; the exact N differs by at most ``2 dot_rounding(k)
    ||Q||_F (||A_H||_F + |beta| sqrt(k)) + 4 eps |kappa| ||H'H||_F`` in the 2-norm (the
    products entry by entry, Higham 3.1, bounded in Frobenius norm, and the subtraction),
    and the computed ``lambda_max`` by :func:`eig_rounding` (Weyl).  ``value`` is the
    computed lambda_max, ``bound`` minus the two allowances; the margin is what is left:
    ``lambda_max(N_exact) <= -margin``.  Relative to ``||Q|| ||A_H||``, the magnitudes
    multiplied.
    """
    Q, A_H, H = (np.asarray(x, dtype=float) for x in (Q, A_H, H))
    k = Q.shape[0]
    A_b = A_H + float(beta) * np.eye(k) if beta else A_H
    HtH = H.T @ H
    N = symmetrise(Q @ A_b + A_b.T @ Q - 2.0 * float(kappa) * HtH)
    if not np.all(np.isfinite(N)):
        return Verdict(False, np.inf, -np.inf, -np.inf)
    top = float(np.linalg.eigvalsh(N)[-1])
    formed = rounded_up(2.0 * dot_rounding(k + 2) * _fro(Q) * (_fro(A_H) + abs(float(beta)) * math.sqrt(k))
                        + 4.0 * EPS * abs(float(kappa)) * _fro(HtH), 4)
    bound = -(eig_rounding(N) + formed)
    return Verdict(bool(top < bound), top, bound, bound - top)


def condition_bound(Q: np.ndarray) -> float:
    """An upper bound on ``lambda_max(Q) / lambda_min(Q)`` (inf if Q is not proven positive
    definite): each computed extreme eigenvalue moved by :func:`eig_rounding` against us."""
    Q = symmetrise(np.asarray(Q, dtype=float))
    if not np.all(np.isfinite(Q)):
        return np.inf
    ev = np.linalg.eigvalsh(Q)
    r = eig_rounding(Q)
    if not ev[0] > r:
        return np.inf
    return rounded_up((ev[-1] + r) / (ev[0] - r), 4)


def coupling_residual(Q: np.ndarray, G: np.ndarray, H: np.ndarray) -> float:
    """An upper bound on ``||Q G - H'||_2`` for the stored G: the computed residual's
    Frobenius norm plus the rounding of the product (``dot_rounding(k) |Q||G|``, entry by
    entry) and of the subtraction."""
    Q, G, H = (np.asarray(x, dtype=float) for x in (Q, G, H))
    E = Q @ G - H.T
    if not np.all(np.isfinite(E)):
        return np.inf
    return rounded_up(_fro(E) + dot_rounding(Q.shape[0] + 1) * _fro(np.abs(Q) @ np.abs(G)) + EPS * _fro(H), 4)


def laplacian_links(lbar: sp.sparray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The links of a Laplacian block: ``(receiver, sender, weight)`` arrays, one entry per stored
    off-diagonal ``l_ij = -a_ij`` in CSR order (the order every rule here indexes links by)."""
    coo = sp.csr_array(lbar, dtype=float).tocoo()
    off = coo.row != coo.col
    return coo.row[off], coo.col[off], -coo.data[off]


def perturbation_room(lbar: sp.sparray, w: np.ndarray, mu: float, c: float, residual: float) -> Verdict:
    """What the deployed G costs, agent by agent: ``w_i mu > c r (w_i sum_j |l_ij| + sum_j w_j |l_ji|)``.

    With ``E = Q G - H'`` (``||E||_2 <= r``, :func:`coupling_residual`), the network inequality
    gains ``T_E = -c [(W Lbar) (x) (E H) + its transpose]``, and ``e' T_E e <= 2 c r sum_(i,j) w_i
    |l_ij| |e_i| |e_j| <= c r sum_i |e_i|^2 (w_i sum_j |l_ij| + sum_j w_j |l_ji|)`` (``2ab <= a^2 +
    b^2``, ``||H|| = 1``), which the block margin ``w_i mu |e_i|^2`` must pay for at every
    agent.  Relative to each agent's own weight, not the largest (a chain's weights span many
    orders of magnitude).  The right side is rounded up, the left down."""
    A = abs(sp.csr_array(lbar, dtype=float))
    w = np.asarray(w, dtype=float)
    if not (math.isfinite(mu) and math.isfinite(c) and math.isfinite(residual)):
        return Verdict(False, -np.inf, np.inf, -np.inf)
    rows = np.asarray(A.sum(axis=1)).ravel()
    cols = np.asarray(A.T @ w).ravel()
    k = int(max(np.diff(A.indptr).max(initial=0), np.bincount(A.indices, minlength=A.shape[0]).max(initial=0))) + 4
    cost = rounded_up(float(c) * float(residual) * (w * rows + cols), k)
    room = w * float(mu) * (1.0 - 4.0 * EPS)
    slack = room - cost
    worst = float(slack.min(initial=np.inf))
    return Verdict(bool(np.all(slack > 0)), worst, 0.0, worst)


def weights_psd(lbar: sp.sparray, s: float, w: np.ndarray, theta: np.ndarray) -> Verdict:
    """``Z = W (Lbar - s I) + (Lbar - s I)' W >= 0`` for the diagonal ``W = diag(w) > 0``.

    ``Lbar`` is a Laplacian block: off-diagonal entries ``-a_ij <= 0`` (agent i hears j
    with weight a_ij), diagonal ``d_i``.  ``y'Zy = 2 sum_i w_i (d_i - s) y_i^2 - 2 sum_(i<-j)
    w_i a_ij y_i y_j``, and ``2 y_i y_j <= theta y_i^2 + y_j^2 / theta`` for any theta > 0, so
    ``y'Zy >= sum_i r_i y_i^2`` with, per agent,
    ``r_i = 2 w_i (d_i - s) - sum_(j: i<-j) w_i a_ij theta_ij - sum_(k: k<-i) w_k a_ki / theta_ki``.
    The rule holds iff every r_i >= its rounding: ``r_i`` is a sum of ``K_i`` terms (one per
    link at i, plus the diagonal), each a product of at most three numbers, so it errs by at
    most ``dot_rounding(K_i + 2)`` times the sum of the terms' magnitudes, rounded up: relative
    to agent i's own terms, never to the largest in the network (a chain's weights span many
    orders of magnitude).  ``theta`` is one positive number per stored off-diagonal entry of
    ``lbar`` in CSR order; any positive theta gives a sound test (it only decides whether
    the test passes).  ``value`` is the least ``r_i - rounding_i`` and ``margin`` the same.
    """
    L = sp.csr_array(lbar, dtype=float)
    n = L.shape[0]
    w = np.asarray(w, dtype=float)
    theta = np.asarray(theta, dtype=float)
    if n == 0:
        return Verdict(True, np.inf, 0.0, np.inf)
    rec, snd, a = laplacian_links(L)
    if (w.shape != (n,) or theta.shape != rec.shape or not np.all(np.isfinite(w)) or not np.all(w > 0)
            or not np.all(np.isfinite(theta)) or not np.all(theta > 0) or np.any(a < 0) or not math.isfinite(s)):
        return Verdict(False, -np.inf, 0.0, -np.inf)
    d = L.diagonal()
    diag = 2.0 * w * (d - float(s))
    t_in = w[rec] * a * theta
    t_out = w[rec] * a / theta
    r = diag - np.bincount(rec, weights=t_in, minlength=n) - np.bincount(snd, weights=t_out, minlength=n)
    mag = (2.0 * w * (np.abs(d) + abs(float(s))) + np.bincount(rec, weights=t_in, minlength=n)
           + np.bincount(snd, weights=t_out, minlength=n))
    terms = 1 + np.bincount(rec, minlength=n) + np.bincount(snd, minlength=n)
    err = rounded_up(mag * dot_rounding(int(terms.max()) + 2), int(terms.max()) + 2)
    slack = r - err
    worst = float(slack.min()) if np.all(np.isfinite(slack)) else -np.inf
    return Verdict(bool(worst >= 0.0), worst, 0.0, worst)


def brl_holds(Xs: np.ndarray, A_H: np.ndarray, H: np.ndarray, G: np.ndarray, ks, gammas, beta: float = 0.0) -> np.ndarray:
    """The bounded-real inequality, one per class: ``||k H (sI - A_H - beta I + k G H)^-1 G||_inf < gamma``.

    With ``A_k = A_H + beta I - k G H``, ``B = k G`` and the class's ``X = Xs[j]`` (symmetric)::

        [[A_k' X + X A_k + H'H, X B], [B' X, -gamma^2 I]] < 0,   X > 0

    proves the gain (Boyd et al., LMIs in System and Control Theory, 2.7.3) and the
    dissipation inequality ``d/dt (e'Xe) + 2 beta e'Xe <= gamma^2 |u|^2 - |y|^2`` that the
    transient bound sums (docs/maths.md, M21).  Formed with the stored G in floating point:
    the exact matrix differs by at most ``2 dot_rounding(k) ||X||_F (||A_H||_F + |beta| sqrt(k) +
    3 k ||G||_F ||H||_F) + eps (||H'H||_F + gamma^2 sqrt(p))`` (products entry by entry, bounded in
    Frobenius norm; the rounding of ``k = c d`` itself is inside the ``3 k`` term), and the
    computed lambda_max by the eigensolver's backward error (``16 m eps ||M||_F``, Weyl).
    X > 0 beyond :func:`eig_rounding`.  True where both hold.  Batched: one LAPACK call for
    every class.
    """
    Xs, A_H, H, G = (np.asarray(x, dtype=float) for x in (Xs, A_H, H, G))
    ks = np.atleast_1d(np.asarray(ks, dtype=float))
    gammas = np.atleast_1d(np.asarray(gammas, dtype=float))
    dim, p = A_H.shape[0], H.shape[0]
    if Xs.shape != (ks.size, dim, dim) or gammas.shape != ks.shape:
        return np.zeros(ks.shape, dtype=bool)
    ok = (np.isfinite(ks) & np.isfinite(gammas) & (ks > 0) & (gammas > 0)
          & np.all(np.isfinite(Xs), axis=(1, 2)) & np.all(Xs == np.swapaxes(Xs, 1, 2), axis=(1, 2)))
    if not (np.all(np.isfinite(G)) and math.isfinite(beta)) or ks.size == 0:
        return np.zeros(ks.shape, dtype=bool)
    ks_s, gs = np.where(ok, ks, 1.0), np.where(ok, gammas, 1.0)
    X = np.where(ok[:, None, None], Xs, np.eye(dim)[None])
    GH, HtH = G @ H, H.T @ H
    A_k = A_H[None] + float(beta) * np.eye(dim)[None] - ks_s[:, None, None] * GH[None]
    XA = X @ A_k
    top = XA + np.swapaxes(XA, 1, 2) + HtH[None]
    XB = ks_s[:, None, None] * (X @ G[None])
    low = -(gs ** 2)[:, None, None] * np.eye(p)[None]
    M = np.block([[top, XB], [np.swapaxes(XB, 1, 2), low]])
    M = 0.5 * (M + np.swapaxes(M, 1, 2))
    lam = np.linalg.eigvalsh(M)[:, -1]
    x_eig = np.linalg.eigvalsh(X)[:, 0]
    xf = np.linalg.norm(X, axis=(1, 2))
    formed = (2.0 * dot_rounding(dim + 2) * xf * (_fro(A_H) + abs(float(beta)) * math.sqrt(dim)
                                                 + 3.0 * ks_s * _fro(G) * _fro(H))
              + EPS * (_fro(HtH) + gs ** 2 * math.sqrt(p)))
    need = rounded_up(16.0 * (dim + p) * EPS * np.linalg.norm(M, axis=(1, 2)) + formed, 6)
    return ok & np.isfinite(lam) & (lam < -need) & (x_eig > 16.0 * dim * EPS * xf)


def dissipation_weights_hold(lbar: sp.sparray, w: np.ndarray, gamma_agent: np.ndarray) -> Verdict:
    """``w_j >= sum_(i <- j) w_i gamma_i^2 sigma_i a_ij / d_i`` at every follower j, beyond rounding.

    Summing the per-agent dissipation inequalities with weights w, agent i's supply
    ``gamma_i^2 |u_i|^2``, ``u_i = sum_j (a_ij / d_i) y_j``, is at most ``gamma_i^2 sigma_i sum_j (a_ij /
    d_i) |y_j|^2`` (Cauchy-Schwarz, ``sigma_i = max(1, sum_j a_ij / d_i)``, which is 1 up to the
    rounding of the degree), and each ``|y_j|^2`` is paid for by ``w_j |y_j|^2``: so this inequality
    makes ``V = sum w_i e_i' X_i e_i`` decay like ``exp(-2 beta t)`` (docs/maths.md, M21).  Each
    side is a sum of at most ``K_j`` products of four numbers: the difference errs by at most
    ``dot_rounding(K_j + 4)`` times the sum of magnitudes, relative to agent j's own terms.
    ``value`` is the least slack."""
    L = sp.csr_array(lbar, dtype=float)
    n = L.shape[0]
    w = np.asarray(w, dtype=float)
    g = np.asarray(gamma_agent, dtype=float)
    if n == 0:
        return Verdict(True, np.inf, 0.0, np.inf)
    if (w.shape != (n,) or g.shape != (n,) or not np.all(np.isfinite(w)) or not np.all(w > 0)
            or not np.all(np.isfinite(g)) or not np.all(g > 0)):
        return Verdict(False, -np.inf, 0.0, -np.inf)
    rec, snd, a = laplacian_links(L)
    d = L.diagonal()
    if np.any(a < 0) or not np.all(d > 0):
        return Verdict(False, -np.inf, 0.0, -np.inf)
    a_in = np.bincount(rec, weights=a, minlength=n)
    sigma = np.maximum(1.0, rounded_up(a_in / d, int(np.bincount(rec, minlength=n).max(initial=0)) + 2))
    terms = w[rec] * g[rec] ** 2 * sigma[rec] * a / d[rec]
    demand = np.bincount(snd, weights=terms, minlength=n)
    k = int(np.bincount(snd, minlength=n).max(initial=0)) + 6
    err = rounded_up((w + demand) * dot_rounding(k), k)
    slack = w - demand - err
    worst = float(slack.min()) if np.all(np.isfinite(slack)) else -np.inf
    return Verdict(bool(worst >= 0.0), worst, 0.0, worst)


def network_condition(Xs: np.ndarray, w: np.ndarray, classes: np.ndarray) -> float:
    """An upper bound on ``cond(blkdiag(w_i X_(class i)))`` = max_i w_i lambda_max / min_i w_i lambda_min,
    each class's extreme eigenvalues moved by :func:`eig_rounding` against us (inf if some X
    is not proven positive definite)."""
    Xs = np.asarray(Xs, dtype=float)
    w = np.asarray(w, dtype=float)
    if Xs.ndim != 3 or not np.all(np.isfinite(Xs)):
        return np.inf
    ev = np.linalg.eigvalsh(Xs)
    r = 16.0 * Xs.shape[1] * EPS * np.linalg.norm(Xs, axis=(1, 2))
    lo, hi = ev[:, 0] - r, ev[:, -1] + r
    if not np.all(lo > 0):
        return np.inf
    top = float(np.max(w * hi[classes]))
    bottom = float(np.min(w * lo[classes]))
    return rounded_up(top / bottom, 6) if bottom > 0 else np.inf


def stored_above(stored: float, proven: float) -> Verdict:
    """A stored upper bound holds iff it is at least the bound proven here (a larger
    constant is a weaker claim).  ``margin`` is the room left."""
    stored, proven = float(stored), float(proven)
    ok = math.isfinite(proven) and stored >= proven
    return Verdict(bool(ok), stored, proven, stored - proven if ok else -np.inf)
