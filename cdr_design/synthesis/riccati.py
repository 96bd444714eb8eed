"""The Riccati design route of the observer (``docs/maths.md``, M3): Q = Y^-1 from the
stabilising solution of ``A_b Y + Y A_b' - Y H'H Y + W = 0``, ``A_b = A_H + beta I``,
with ``W = w I`` and ``w = RICCATI_WEIGHT ||A_b||_2^2``.

No SDP: one Riccati solve (O(k^3); 0.05 s at k = n + s = 96 on one BLAS thread, against
minutes for the LMI's interior-point SDP).  M3 proves that every such Q satisfies (4) at
beta, with ``M_beta = -Q W Q - H'H``; the Q returned is then certified exactly like the
LMI's (:func:`cdr_design.synthesis.observer.riccati_observer` re-checks Q > 0, M < 0,
M_beta < 0 and the unit observer beyond rounding, and stores the rate with two rounding
bounds), so the weight is a design choice, never a tolerance.

**Why ``w`` scales with ``||A_b||_2^2``.**  Rescaling time by t (``A_b -> t A_b``) maps
the solution Y for W to ``t Y`` for ``t^2 W``: a weight proportional to ``||A_b||^2``
gives the same observer in every time unit.  **Why 0.1.**  Measured on seeded plants
(n = k - 4 states, two oscillator modes, bench/observer.py) at k = 24, 48, 96 and on the
shipped configs, over w / ||A_b||^2 in {0.01, 0.1, 1, 10}: 0.1 gives the least
cond(Q) at every k of the seeded family (17.7, 17.7, 20.0) and the largest certified rate
at k = 24 and 48 (0.022, 0.026; 0.020 at k = 96, where 0.01 gives 0.023 at cond 31);
larger weights make faster observers with larger gains (||G|| from 11 to 73 at k = 24)
and worse-conditioned Q.  The margin of (4) is 1e9-1e10 times its rounding bound at
every size measured, so rounding never decides.

The rate this Q certifies (``-lambda_max(M_beta) / (2 lambda_max(Q))`` beyond beta) is
smaller than the LMI's (0.02 against 0.10 at k = 48), because the SDP maximises that
margin and the Riccati solution does not: the LMI remains the route where a margin
matters to an objective (:mod:`cdr_design.synthesis.observer_route`).
"""

from __future__ import annotations

import numpy as np

from cdr_design.synthesis.observer import ObserverDesign, riccati_observer

__all__ = ["RICCATI_WEIGHT", "riccati_weight", "riccati_design"]

#: ``W = RICCATI_WEIGHT ||A_H + beta I||_2^2 I`` (module docstring: measured, and scale-free in time).
RICCATI_WEIGHT = 0.1


def riccati_weight(A_H: np.ndarray, beta: float = 0.0) -> float:
    """``w = RICCATI_WEIGHT ||A_H + beta I||_2^2`` (1 if that is 0: then (A_H, H) is
    unobservable and the Riccati solve says so)."""
    A_b = A_H + float(beta) * np.eye(A_H.shape[0]) if beta else A_H
    norm = float(np.linalg.norm(A_b, 2)) if A_b.size else 0.0
    w = RICCATI_WEIGHT * norm * norm
    return w if w > 0 and np.isfinite(w) else 1.0


def riccati_design(A_H: np.ndarray, H: np.ndarray, *, decay_rate: float = 0.0) -> ObserverDesign:
    """The observer of the Riccati route, certified (raises DesignError when its Q does not
    re-check: a stabilising solution that is not found, or margins within rounding)."""
    return riccati_observer(A_H, H, riccati_weight(A_H, decay_rate), decay_rate=decay_rate)
