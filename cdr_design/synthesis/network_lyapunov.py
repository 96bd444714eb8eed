"""The transient bound's second method, for followers with a cycle: one Lyapunov matrix
``P = blkdiag(w_i Q)`` of the network with the observer's own Q (docs/maths.md, M21 (b)).

1. ``N = Q (A_H + beta I) + (A_H + beta I)' Q - 2 kappa H'H <= -mu I`` (one small matrix);
2. ``W (Lbar - s I) + (Lbar - s I)' W >= 0`` with ``s >= kappa / c``, one 2 x 2 inequality
   per link, for weights from one sparse solve (an M-matrix argument: it needs no gain
   below 1 around a cycle, which the dissipation method of :mod:`.transient` does);
3. the deployed G is not exactly ``Q^-1 H'``: its residual is paid for agent by agent.

Then ``rho = sqrt(w_max / w_min cond Q)``.  The verifier re-proves the stored
``(beta, kappa, w)`` with :func:`prove_lyapunov`, choosing its own link multipliers.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp

from cdr_design.rules import EPS
from cdr_design.rules.transient import (block_margin, condition_bound, coupling_residual, laplacian_links,
                                        perturbation_room, weights_psd)
from cdr_design.synthesis.lemma3 import sparse_solve

__all__ = ["rounded_shift", "link_thetas", "agent_weights", "prove_lyapunov"]


def rounded_shift(kappa: float, c: float) -> float:
    """``s >= kappa / c`` exactly: the quotient rounded up (a larger s is a stronger test)."""
    s = kappa / c
    return s + 2.0 * EPS * abs(s) + 5e-324


def link_thetas(lbar: sp.csr_array, s: float, method: str) -> np.ndarray | None:
    """One positive multiplier per link (CSR order of Lbar's off-diagonal entries) for
    :func:`weights_psd`: ``"links"``, ``theta = (d_i - s) / a_i`` at the receiver i (a_i its
    links' total weight); ``"m-matrix"``, ``theta_ij = x_j / x_i`` with ``x = (Lbar - s I)^-1 1``."""
    rec, snd, a = laplacian_links(lbar)
    d = lbar.diagonal()
    n = lbar.shape[0]
    if method == "links":
        a_in = np.bincount(rec, weights=a, minlength=n)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (d - s) / a_in
        theta = t[rec]
    else:
        M = sp.csr_array(lbar - s * sp.eye_array(n, format="csr"))
        with np.errstate(all="ignore"):
            x = sparse_solve(M, np.ones(n), False)
            theta = x[snd] / x[rec]
    if not (np.all(np.isfinite(theta)) and np.all(theta > 0)):
        return None
    return theta


def agent_weights(lbar: sp.csr_array, s: float) -> list[tuple[str, np.ndarray]]:
    """Candidate weights w > 0 for ``W (Lbar - s I) + (.)' W >= 0`` (M21), each with its method.

    ``"links"``: with theta at each receiver as in :func:`link_thetas`, the per-agent
    residual is ``w_i alpha_i - sum_(k<-i) w_k a_ki a_k / (d_k - s)``, ``alpha_i = d_i - s``
    (``2 (d_i - s)`` for an agent that hears only the leader); setting it to 1 is one
    sparse solve, triangular on a DAG.  ``"m-matrix"``: ``w = y / x`` with ``x = M^-1 1``,
    ``y = M^-T 1``, ``M = Lbar - s I`` (a nonsingular M-matrix for s below its least
    eigenvalue; Berman and Plemmons, 6.2.3)."""
    n = lbar.shape[0]
    rec, snd, a = laplacian_links(lbar)
    d = lbar.diagonal()
    out = []
    a_in = np.bincount(rec, weights=a, minlength=n)
    with np.errstate(all="ignore"):
        tau = a_in / (d - s)
        alpha = np.where(a_in > 0, d - s, 2.0 * (d - s))
        if np.all(alpha > 0):
            # row i: alpha_i w_i - sum over links k <- i of a_ki tau_k w_k
            Mw = sp.csr_array((np.concatenate([alpha, -a * tau[rec]]),
                               (np.concatenate([np.arange(n), snd]), np.concatenate([np.arange(n), rec]))),
                              shape=(n, n))
            w = sparse_solve(Mw, np.ones(n), False)
            if np.all(np.isfinite(w)) and np.all(w > 0):
                out.append(("links", w))
        M = sp.csr_array(lbar - s * sp.eye_array(n, format="csr"))
        x = sparse_solve(M, np.ones(n), False)
        y = sparse_solve(M, np.ones(n), True)
        w = y / x
        if np.all(np.isfinite(w)) and np.all(w > 0) and np.all(x > 0):
            out.append(("m-matrix", w))
    return out


def prove_lyapunov(Q, A_H, H, G, lbar, c: float, beta: float, kappa: float, w) -> tuple[float, str]:
    """The constant ``rho`` that the triple ``(beta, kappa, w)`` proves for the deployed G and c
    (inf when it proves nothing), and why (the failing step, or the method that proved
    step 2).  Both the design and the verifier call this; nothing is trusted from the caller
    but the numbers, and the link multipliers are chosen here."""
    w = np.asarray(w, dtype=float)
    if not (math.isfinite(beta) and beta > 0 and math.isfinite(kappa) and math.isfinite(c) and c > 0):
        return math.inf, "the rate, kappa and c must be finite, with rate > 0 and c > 0"
    if w.shape != (lbar.shape[0],) or not (np.all(np.isfinite(w)) and np.all(w > 0)):
        return math.inf, "the agent weights must be positive and finite, one per follower"
    blk = block_margin(Q, A_H, H, beta, kappa)
    if not blk.holds:
        return math.inf, (f"step 1 fails: lambda_max(Q (A_H + beta I) + (.)' Q - 2 kappa H'H) = {blk.value:.6g} "
                          f"is not below {blk.bound:.3g}")
    s = rounded_shift(kappa, c)
    proved = None
    for method in ("links", "m-matrix"):
        theta = link_thetas(lbar, s, method)
        if theta is not None and weights_psd(lbar, s, w, theta).holds:
            proved = method
            break
    if proved is None:
        return math.inf, "step 2 fails: W (Lbar - s I) + (Lbar - s I)' W >= 0 is not shown by either link multiplier"
    room = perturbation_room(lbar, w, blk.margin, c, coupling_residual(Q, G, H))
    if not room.holds:
        return math.inf, (f"step 3 fails: the deployed G's residual Q G - H' costs more than the block margin "
                          f"at some agent (least slack {room.value:.3g})")
    cq = condition_bound(Q)
    ratio = float(w.max()) / float(w.min()) * (1.0 + 4.0 * EPS)
    rho = math.sqrt(ratio * cq) * (1.0 + 4.0 * EPS)
    return rho, proved
