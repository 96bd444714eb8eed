"""The state-feedback gain K of (10), (26), (43): A - BK must be Hurwitz; with a decay-rate
target beta (``design.decay_rate``) its abscissa must also be below -beta.

The plants obey ``x_i' = (A - BK) x_i + B [K, F] e_i`` (17), so the disagreement decays
at the slower of A - BK and the error dynamics (``docs/maths.md``, M9): a decay-rate
target asks both.  For K, LQR on ``A + beta I`` (prescribed degree of stability) gives
``A + beta I - B K`` Hurwitz, i.e. ``abscissa(A - BK) < -beta``; a given K (or zero) is
judged by :func:`cdr_design.rules.hurwitz` on ``A - BK + beta I``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from cdr_design.spec import KChoice
from cdr_design.errors import DesignError, SpecError
from cdr_design.synthesis.exact import certified_feedback_rate
from cdr_design.rules import hurwitz

__all__ = ["Feedback", "choose_feedback"]


@dataclass(frozen=True)
class Feedback:
    """K (m, n), how it was chosen, and the spectral abscissa of A - BK (< 0).

    ``decay_target`` is beta (0: none); ``rate`` the certified feedback rate: a number r
    (above beta when a rate is asked for) with ``abscissa(A - BK) < -r`` proven by a
    Lyapunov matrix of ``A - BK + r I`` (:func:`cdr_design.synthesis.exact.certified_feedback_rate`),
    not by computed eigenvalues, which an ill-conditioned closed loop moves far beyond any
    rounding margin.
    """

    K: np.ndarray
    source: str
    abscissa: float
    decay_target: float
    rate: float


def _shift(A: np.ndarray, beta: float) -> np.ndarray:
    return A if beta == 0 else A + beta * np.eye(A.shape[0])


def _lqr(A: np.ndarray, B: np.ndarray, beta: float = 0.0) -> np.ndarray:
    n, m = B.shape
    try:
        X = sla.solve_continuous_are(_shift(A, beta), B, np.eye(n), np.eye(m))
    except (np.linalg.LinAlgError, ValueError) as exc:
        if beta == 0:
            raise DesignError(
                "design.K",
                f"LQR (Q = I, R = I) has no stabilising solution, so (A, B) is probably "
                f"not stabilisable ({exc}); give K as an m x n matrix."
            ) from None
        raise DesignError(
            "design.decay_rate",
            f"LQR on A + {beta:g} I (Q = I, R = I) for design.K has no stabilising solution, so "
            f"(A + {beta:g} I, B) is probably not stabilisable, i.e. some mode of A that B cannot "
            f"move is not faster than -{beta:g} (A's slowest mode is "
            f"{float(np.linalg.eigvals(A).real.max()):.6g}; scipy: {exc}). Lower decay_rate."
        ) from None
    return B.T @ X


def choose_feedback(A: np.ndarray, B: np.ndarray, choice: KChoice | np.ndarray, *,
                    decay_rate: float = 0.0) -> Feedback:
    """K from ``design.K``: ``auto`` (zero when A is Hurwitz, else LQR), ``zero``, ``lqr`` or a matrix.

    With ``decay_rate`` beta > 0: ``auto`` is zero when A itself meets the rate
    (``hurwitz(A + beta I)``), else LQR on ``A + beta I``; ``lqr`` is LQR on ``A + beta I``;
    zero or a given K must satisfy ``hurwitz(A - BK + beta I)``.

    Raises
    ------
    DesignError
        When A - BK is not Hurwitz beyond rounding (:func:`cdr_design.rules.hurwitz`,
        relative to ``||A - BK||_1``, so scaling A and B together cannot flip it;
        names ``design.K``); when it does not reach the decay rate beyond rounding
        (names ``design.decay_rate`` and the slowest mode it reaches).
    SpecError
        An unknown ``design.K`` choice, or a negative or non-finite decay rate.
    """
    beta = float(decay_rate)
    if not (math.isfinite(beta) and beta >= 0):
        raise SpecError("design.decay_rate", f"expected a finite number >= 0, found {decay_rate!r}")
    n, m = B.shape
    if isinstance(choice, np.ndarray):
        K, source = np.array(choice, dtype=float), "given"
        choice = None
    else:
        try:
            choice = KChoice(choice)
        except ValueError:
            raise SpecError("design.K", f"expected auto, zero, lqr or an m x n matrix, found {choice!r}") from None
    lqr = "lqr (Q = I, R = I)" if beta == 0 else f"lqr on A + {beta:g} I (Q = I, R = I)"
    if choice is None:
        pass
    elif choice is KChoice.ZERO:
        K, source = np.zeros((m, n)), "zero"
    elif choice is KChoice.LQR:
        K, source = _lqr(A, B, beta), lqr
    elif beta == 0:  # KChoice.AUTO
        if hurwitz(A).holds:  # the same rule as A - BK below
            K, source = np.zeros((m, n)), "auto: zero (A is Hurwitz)"
        else:
            K, source = _lqr(A, B), "auto: lqr (Q = I, R = I), A is not Hurwitz"
    elif hurwitz(_shift(A, beta)).holds:  # KChoice.AUTO, with a rate: the rule judged below
        K, source = np.zeros((m, n)), f"auto: zero (A meets decay rate {beta:g})"
    else:
        K, source = _lqr(A, B, beta), f"auto: {lqr}, A does not meet decay rate {beta:g}"
    verdict = hurwitz(A - B @ K)
    if not verdict.holds:
        raise DesignError(
            "design.K",
            f"A - BK is not Hurwitz with K {source}: its spectral abscissa is "
            f"{verdict.value:.6g} (must be below -{-verdict.bound:.2g}, the rounding margin). "
            "Choose K = lqr or give a stabilising K.",
        )
    shifted = hurwitz(_shift(A - B @ K, beta))
    rate = certified_feedback_rate(A, B, K)  # proven by a Lyapunov matrix, not by eigenvalues
    if not np.isfinite(rate):
        raise DesignError(
            "design.K",
            f"A - BK is Hurwitz by its computed eigenvalues (abscissa {verdict.value:.6g}) with K {source}, but no "
            "Lyapunov matrix proves it beyond the rounding of forming A - BK: the closed loop is too close to "
            "the imaginary axis or too ill-conditioned at this scale. Choose K = lqr or a better conditioned K.")
    if beta > 0 and not (shifted.holds and rate > beta):
        part = "A's slowest mode" if not np.any(K) else "A - BK's slowest mode"
        raise DesignError(
            "design.decay_rate",
            f"the plants cannot decay at rate {beta:g} with K {source}: {part} is "
            f"{verdict.value:.6g}, which does not reach -{beta:g} (a Lyapunov matrix proves the rate "
            f"{rate:.6g}); the disagreement decays at the slower of A - BK and the "
            "observer (docs/maths.md, M9). Choose K = lqr or auto (LQR on A + beta I), give a "
            "faster K, or lower decay_rate.",
        )
    return Feedback(K=K, source=source, abscissa=verdict.value, decay_target=beta, rate=rate)
