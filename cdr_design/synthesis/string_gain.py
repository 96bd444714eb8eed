"""String gains: per-link H-infinity gains of the observer error and their product along
the network (docs/maths.md, M21).

A follower i with in-degree ``d_i`` (leader's weight included) obeys
``e_i' = (A_H - k G H) e_i + k G u_i``, ``y_i = H e_i``, ``k = c d_i``, where ``u_i =
sum_j (a_ij / d_i) y_j`` is the weighted average of what its neighbours relay (the leader's
share is what the leader relays).  The per-link gain is ``gamma(k) = ||T_k||_inf``,
``T_k(s) = k H (sI - A_H + k G H)^-1 G``.

* Certified and numeric, per class: :mod:`cdr_design.synthesis.link_gain`.
* Along the network: ``||y_i|| <= g_i ||y_0||`` with ``g = Gamma (A g + b)`` (``Gamma =
  diag(gamma_i / d_i)``, A the followers' weights, b the leader's), solved once; it is a
  certificate when ``rho(Gamma A) < 1`` (always on a DAG; a small-gain condition on a
  cycle, which the floor gamma >= 1 defeats when a cycle's agents hear only each other).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from cdr_design.rules.coupling_gain import dot_rounding, rounded_up
from cdr_design.rules.transient import TRANSIENT_STORE, laplacian_links
from cdr_design.synthesis.lemma3 import sparse_solve
from cdr_design.synthesis.link_gain import class_certificates, imaginary_frequencies
from cdr_design.synthesis.transient import depths, follower_classes

__all__ = ["StringGains", "path_gains", "string_gains", "worst_gain", "least_c", "four_digits_up"]


@dataclass(frozen=True)
class StringGains:
    """Per-class gains and the certified amplification along the network.

    Attributes
    ----------
    ks, gammas, Xs : ndarray
        Each class's ``k = c d`` (ascending), certified gain and bounded-real X.
    counts : ndarray of int
        Followers per class.
    numeric : ndarray
        The numeric H-infinity norm per class (nan where not computed).
    amplification : float or None
        ``max_i g_i``: a certified bound on ``||y_i||_2 / ||y_leader||_2`` for every follower,
        for a perturbation relayed by the leader (None: not certified, see ``why``).
    agent_gain : ndarray or None
        ``g_i`` per follower.
    floor : bool
        S has imaginary-axis eigenvalues, so every gamma is at least 1.
    depth : ndarray of int or None
        Each follower's depth (None: the followers have a cycle).
    why : str
    """

    ks: np.ndarray
    gammas: np.ndarray
    Xs: np.ndarray
    counts: np.ndarray
    numeric: np.ndarray
    amplification: float | None
    agent_gain: np.ndarray | None
    floor: bool
    depth: np.ndarray | None
    why: str


def path_gains(lbar: sp.csr_array, gammas_agent: np.ndarray) -> tuple[np.ndarray | None, str]:
    """``g`` with ``d_i g_i / gamma_i - sum_j a_ij g_j > b_i`` for every follower, proven with its
    rounding (so that ``g`` bounds the true gains, and ``rho(Gamma A) < 1``), or None and why.
    The proven vector itself: a stored bound is its maximum times ``1 + TRANSIENT_STORE``
    (room for another machine's solve, whose bits differ)."""
    L = sp.csr_array(lbar, dtype=float)
    n = L.shape[0]
    d = L.diagonal()
    rec, snd, a = laplacian_links(L)
    b = d - np.bincount(rec, weights=a, minlength=n)  # the leader's weight (up to rounding)
    b = np.maximum(b, 0.0)
    if not np.all(np.isfinite(gammas_agent)):
        return None, "some class has no certified per-link gain"
    # solved with every gain 1e-6 larger, so that each agent's inequality is strict by a
    # margin relative to its own g_i (a constant margin is lost beside g_i ~ gamma^depth)
    M = sp.csr_array(sp.diags_array(d / (gammas_agent * (1.0 + 1e-6))) + (L - sp.diags_array(d)))
    with np.errstate(all="ignore"):
        g = sparse_solve(M, b, False)
    if not (np.all(np.isfinite(g)) and np.all(g > 0)):
        return None, ("the small-gain condition fails: the per-link gains around a cycle of followers multiply "
                      "to at least 1 (gamma >= 1, and agents that hear only each other)")
    resid_terms = d * g / gammas_agent
    lhs = resid_terms - np.bincount(rec, weights=a * g[snd], minlength=n) - (d - np.bincount(rec, weights=a, minlength=n))
    mag = resid_terms + np.bincount(rec, weights=a * g[snd], minlength=n) + d + np.bincount(rec, weights=a, minlength=n)
    k = int(np.bincount(rec, minlength=n).max(initial=0)) + 4
    err = rounded_up(mag * dot_rounding(2 * k), 2 * k)
    if not np.all(lhs > err):
        return None, "the path-gain vector is not a strict supersolution beyond rounding"
    return g, ""


def string_gains(Q, A_H, H, G, S, lbar, c: float) -> StringGains:
    """Every class's certified and numeric gain (:func:`class_certificates` at rate 0) and the
    amplification bound along the network."""
    L = sp.csr_array(lbar, dtype=float)
    classes, index, counts = follower_classes(L)
    ks = c * classes
    gammas, Xs, numeric = class_certificates(Q, A_H, H, G, S, ks, 0.0)
    g, why = path_gains(L, gammas[index])
    if not np.all(np.isfinite(gammas)):
        why = f"the bounded-real inequality is not proven for k = {ks[~np.isfinite(gammas)][0]:.6g}"
    return StringGains(ks=ks, gammas=gammas, Xs=Xs, counts=counts, numeric=numeric,
                       amplification=None if g is None else float(g.max(initial=0.0)) * (1.0 + TRANSIENT_STORE),
                       agent_gain=g,
                       floor=bool(imaginary_frequencies(S)), depth=depths(L), why=why)


def worst_gain(Q, A_H, H, G, S, lbar, c: float) -> float:
    """The largest certified per-link gain over the classes at c (inf if one is not proven)."""
    classes, _, _ = follower_classes(lbar)
    gam, _, _ = class_certificates(Q, A_H, H, G, S, c * classes, 0.0)
    return float(gam.max(initial=1.0))


def least_c(g: float, Q, A_H, H, G, S, lbar, c_start: float, c_cap: float) -> float | None:
    """The least c >= c_start (to 4 significant digits, rounded up) whose worst certified
    per-link gain is at most g, by doubling and then bisection in log c (the gains fall as
    c grows, M21); None when no c up to ``c_cap`` meets g."""
    def ok(c: float) -> bool:
        return worst_gain(Q, A_H, H, G, S, lbar, c) <= g

    if ok(c_start):
        return c_start
    lo, hi = c_start, c_start
    while True:
        hi = min(hi * 2.0, c_cap)
        if ok(hi):
            break
        if hi >= c_cap:
            return None
        lo = hi
    while hi / lo > 1.0 + 1e-5:
        mid = math.sqrt(lo * hi)
        if ok(mid):
            hi = mid
        else:
            lo = mid
    clean = four_digits_up(hi)
    return clean if ok(clean) else hi


def four_digits_up(x: float) -> float:
    """The least number of four significant digits, as written (``2.936``, not
    ``2.9360000000000004``), at least ``x > 0``: a searched c a user can read and type."""
    exponent = math.floor(math.log10(x)) - 3
    digits = math.ceil(x / 10.0 ** exponent)
    clean = float(f"{digits}e{exponent}")
    return clean if clean >= x else float(f"{digits + 1}e{exponent}")
