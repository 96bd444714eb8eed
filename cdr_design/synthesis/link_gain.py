"""Per-link gains of the observer error, certified class by class (docs/maths.md, M21).

A follower with in-degree d (the leader's weight included) and ``k = c d`` obeys
``e' = (A_H - k G H) e + k G u``, ``y = H e``: the map from the weighted average u of what
its neighbours relay to its own output error is ``T_k(s) = k H (sI - A_H + k G H)^-1 G``.
At a decay rate beta, the shifted map (``A_H + beta I``) is what the transient bound sums.

Each class gets a gain gamma and a matrix X of the bounded-real inequality
(:func:`cdr_design.rules.transient.brl_holds`):

* *Riccati* (up to :data:`CLASS_LIMIT` classes): gamma is the numeric H-infinity norm
  (:func:`hinf_norm`) times ``1 + 1e-3``, X the stabilising solution of the bounded-real
  Riccati equation with ``H'H + 1e-6 I`` (strict by construction);
* *closed form* (every class, and the fallback): ``X = (gamma / k) Q`` with ``gamma = k / (k -
  kappa)``, where ``Q (A_H + beta I) + (.)' Q - 2 kappa H'H < 0`` (:func:`proven_kappa`).

Whichever is used, the inequality is proven afterwards on the deployed G.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg as sla

from cdr_design.rules import EPS, imaginary_axis_frequencies, symmetrise
from cdr_design.rules.transient import block_margin, brl_holds

__all__ = ["CLASS_LIMIT", "kappa_star", "proven_kappa", "hinf_norm", "class_certificates", "imaginary_frequencies",
           "closed_form", "rebuilt_x", "design_gamma"]

#: Classes (distinct in-degrees) that get a Riccati certificate and a numeric norm; above,
#: the closed form alone (a bound that is looser, computed in O(classes)).
CLASS_LIMIT = 64
_RICCATI_FACTOR = 1.001
_RICCATI_EPS = 1e-6


def kappa_star(Q: np.ndarray, A_H: np.ndarray, H: np.ndarray, beta: float) -> float:
    """The least kappa with ``Q (A_H + beta I) + (.)' Q - 2 kappa H'H < 0`` (numeric, no margin).

    ``H = [I_n, 0]``, so by the Schur complement on the exosystem's block: kappa* =
    ``lambda_max(N_11 - N_12 N_22^-1 N_21) / 2`` when ``N_22 < 0``, inf otherwise."""
    n = H.shape[0]
    k = A_H.shape[0]
    A_b = A_H + beta * np.eye(k)
    N = symmetrise(Q @ A_b + A_b.T @ Q)
    N11, N12, N22 = N[:n, :n], N[:n, n:], N[n:, n:]
    if N22.size:
        if not np.all(np.isfinite(N22)) or np.linalg.eigvalsh(N22)[-1] >= 0:
            return math.inf
        N11 = N11 - N12 @ np.linalg.solve(N22, N12.T)
    return float(np.linalg.eigvalsh(symmetrise(N11))[-1]) / 2.0


def proven_kappa(Q, A_H, H, beta: float) -> tuple[float, float] | None:
    """``(kappa, mu)``: a kappa a little above :func:`kappa_star` for which
    :func:`block_margin` proves ``N <= -mu I``; None when none of the tries proves."""
    k0 = kappa_star(Q, A_H, H, beta)
    if not math.isfinite(k0):
        return None
    scale = max(abs(k0), 1e-3 * float(np.linalg.norm(Q, 2)) * float(np.linalg.norm(A_H, 2)), 1e-300)
    for rel in (1e-6, 1e-4, 1e-2):
        kappa = k0 + rel * scale
        v = block_margin(Q, A_H, H, beta, kappa)
        if v.holds:
            return kappa, v.margin
    return None


def imaginary_frequencies(S: np.ndarray) -> list[float]:
    """:func:`cdr_design.rules.imaginary_axis_frequencies` (where every gain is >= 1)."""
    return imaginary_axis_frequencies(S)


def _sigma_max(A, B, C, w: float) -> float:
    n = A.shape[0]
    T = C @ np.linalg.solve(1j * w * np.eye(n) - A, B)
    return float(np.linalg.svd(T, compute_uv=False)[0])


def hinf_norm(A: np.ndarray, B: np.ndarray, C: np.ndarray, frequencies=(), rtol: float = 1e-7) -> float:
    """``||C (sI - A)^-1 B||_inf`` for a Hurwitz A, by the Hamiltonian test: gamma exceeds the
    norm iff ``[[A, B B' / gamma^2], [-C'C, -A']]`` has no imaginary-axis eigenvalue.  The
    lower bound starts at the largest gain over ``frequencies`` (and 0), and each step takes
    the midpoints of the imaginary eigenvalues found (Bruinsma and Steinbuch's iteration).
    Numeric: the result is a gain attained at some frequency (a lower bound on the norm), and
    the norm is below it times ``1 + 2 rtol`` (the last Hamiltonian test)."""
    lo = max([_sigma_max(A, B, C, 0.0)] + [_sigma_max(A, B, C, float(w)) for w in frequencies])
    scale = max(1.0, float(np.linalg.norm(A, 1)))
    for _ in range(60):
        g = lo * (1.0 + 2.0 * rtol)
        ham = np.block([[A, (B @ B.T) / g ** 2], [-C.T @ C, -A.T]])
        ev = np.linalg.eigvals(ham)
        im = np.sort(np.abs(ev[np.abs(ev.real) < 1e-8 * scale].imag))
        if im.size == 0:
            return lo
        mids = [0.5 * (im[i] + im[i + 1]) for i in range(im.size - 1)] + [float(x) for x in im]
        new = max(_sigma_max(A, B, C, m) for m in mids)
        if new <= lo * (1.0 + rtol):
            return max(lo, new)
        lo = new
    return lo


def _riccati(A_k, B, H, gamma):
    dim = A_k.shape[0]
    try:
        X = sla.solve_continuous_are(A_k, B, H.T @ H + _RICCATI_EPS * np.eye(dim), -gamma ** 2 * np.eye(B.shape[1]))
    except (np.linalg.LinAlgError, ValueError):
        return None
    X = symmetrise(X)
    return X if np.all(np.isfinite(X)) else None


def closed_form(Q, ks: np.ndarray, kappa: float) -> tuple[np.ndarray, np.ndarray]:
    """``gamma = k / (k - kappa)`` (times ``1 + 1e-9``: room in the proof; inf where k <= kappa)
    and ``X = (gamma / k) Q`` per class."""
    ks = np.asarray(ks, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        g = np.where(ks > kappa, ks / (ks - kappa) * (1.0 + 1e-9 + 8.0 * EPS), np.inf)
    Qs = symmetrise(np.asarray(Q, dtype=float))
    scale = np.where(np.isfinite(g), g / ks, 1.0)
    return g, scale[:, None, None] * Qs[None]


def class_certificates(Q, A_H, H, G, S, ks, beta: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per class (``ks`` ascending): ``(gamma, X, numeric norm)``, every pair proven by
    :func:`brl_holds` at rate beta (gamma inf where neither route proves; numeric nan where
    not computed)."""
    ks = np.asarray(ks, dtype=float)
    dim = A_H.shape[0]
    pk = proven_kappa(Q, A_H, H, beta)
    if pk is None:
        gam = np.full(ks.shape, np.inf)
        Xs = np.broadcast_to(np.eye(dim), (ks.size, dim, dim)).copy()
    else:
        gam, Xs = closed_form(Q, ks, pk[0])
    numeric = np.full(ks.shape, np.nan)
    freqs = imaginary_frequencies(S)
    GH = G @ H
    for j in range(min(ks.size, CLASS_LIMIT)):
        A_k = A_H + beta * np.eye(dim) - ks[j] * GH
        if not np.linalg.eigvals(A_k).real.max() < 0:
            continue
        numeric[j] = hinf_norm(A_k, ks[j] * G, H, freqs)
        g = numeric[j] * _RICCATI_FACTOR  # above the norm: it is below numeric x (1 + 2e-7)
        if g >= gam[j]:
            continue
        X = _riccati(A_k, ks[j] * G, H, g)
        if X is not None and brl_holds(X[None], A_H, H, G, ks[j:j + 1], [g], beta)[0]:
            gam[j], Xs[j] = g, X
    proven = brl_holds(Xs, A_H, H, G, ks, gam, beta)
    gam = np.where(proven, gam, np.inf)
    return gam, Xs, numeric


def rebuilt_x(Q, A_H, H, G, ks, gammas, beta: float) -> tuple[np.ndarray, np.ndarray]:
    """The verifier's own X for stored ``(k, gamma)`` pairs at rate beta: the bounded-real
    Riccati solution at the stored gamma where it exists and proves, else the closed form
    ``(gamma / k) Q``; and which pairs are proven (:func:`brl_holds`).  Nothing is read from
    the design but the numbers: X is a witness the verifier finds for itself."""
    ks = np.asarray(ks, dtype=float)
    gammas = np.asarray(gammas, dtype=float)
    dim = A_H.shape[0]
    Qs = symmetrise(np.asarray(Q, dtype=float))
    with np.errstate(all="ignore"):
        scale = np.where(np.isfinite(gammas) & (ks > 0), gammas / ks, 1.0)
    Xs = scale[:, None, None] * Qs[None]
    proven = brl_holds(Xs, A_H, H, G, ks, gammas, beta)
    GH = G @ H
    for j in np.flatnonzero(~proven & np.isfinite(gammas))[:CLASS_LIMIT]:
        A_k = A_H + beta * np.eye(dim) - ks[j] * GH
        if not np.linalg.eigvals(A_k).real.max() < 0:
            continue
        X = _riccati(A_k, ks[j] * G, H, float(gammas[j]))
        if X is not None and brl_holds(X[None], A_H, H, G, ks[j:j + 1], gammas[j:j + 1], beta)[0]:
            Xs[j], proven[j] = X, True
    return Xs, proven


def design_gamma(Q, A_H, H, G, S, k: float, beta: float, stored: float) -> float | None:
    """The gain the design would store for class k at rate beta, the one of its two rules
    nearest ``stored``: the closed form ``k / (k - kappa)`` (times ``1 + 1e-9``), or the numeric
    norm times 1.001; None when neither applies.  For the verifier's reproduction check."""
    out = []
    pk = proven_kappa(Q, A_H, H, beta)
    if pk is not None:
        g, _ = closed_form(Q, np.array([k]), pk[0])
        out.append(float(g[0]))
    A_k = A_H + beta * np.eye(A_H.shape[0]) - k * (G @ H)
    if np.linalg.eigvals(A_k).real.max() < 0:
        out.append(hinf_norm(A_k, k * G, H, imaginary_frequencies(S)) * _RICCATI_FACTOR)
    out = [g for g in out if math.isfinite(g)]
    return min(out, key=lambda g: abs(g - float(stored))) if out else None
