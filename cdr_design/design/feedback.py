"""The state-feedback gain K of (10), (26), (43): A - BK must be Hurwitz."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from cdr_design.spec import KChoice
from cdr_design.errors import DesignError, SpecError
from cdr_design.rules import hurwitz

__all__ = ["Feedback", "choose_feedback"]


@dataclass(frozen=True)
class Feedback:
    """K (m, n), how it was chosen, and the spectral abscissa of A - BK (< 0)."""

    K: np.ndarray
    source: str
    abscissa: float


def _lqr(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    n, m = B.shape
    try:
        X = sla.solve_continuous_are(A, B, np.eye(n), np.eye(m))
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise DesignError(
            "design.K",
            f"LQR (Q = I, R = I) has no stabilising solution, so (A, B) is probably "
            f"not stabilisable ({exc}); give K as an m x n matrix."
        ) from None
    return B.T @ X


def choose_feedback(A: np.ndarray, B: np.ndarray, choice: KChoice | np.ndarray) -> Feedback:
    """K from ``design.K``: ``auto`` (zero when A is Hurwitz, else LQR), ``zero``, ``lqr`` or a matrix.

    Raises
    ------
    DesignError
        When A - BK is not Hurwitz beyond rounding (:func:`cdr_design.rules.hurwitz`,
        relative to ``||A - BK||_1``, so scaling A and B together cannot flip it;
        names ``design.K``).
    SpecError
        An unknown ``design.K`` choice.
    """
    n, m = B.shape
    if isinstance(choice, np.ndarray):
        K, source = np.array(choice, dtype=float), "given"
        choice = None
    else:
        try:
            choice = KChoice(choice)
        except ValueError:
            raise SpecError("design.K", f"expected auto, zero, lqr or an m x n matrix, found {choice!r}") from None
    if choice is None:
        pass
    elif choice is KChoice.ZERO:
        K, source = np.zeros((m, n)), "zero"
    elif choice is KChoice.LQR:
        K, source = _lqr(A, B), "lqr (Q = I, R = I)"
    else:  # KChoice.AUTO
        if hurwitz(A).holds:  # the same rule as A - BK below
            K, source = np.zeros((m, n)), "auto: zero (A is Hurwitz)"
        else:
            K, source = _lqr(A, B), "auto: lqr (Q = I, R = I), A is not Hurwitz"
    verdict = hurwitz(A - B @ K)
    if not verdict.holds:
        raise DesignError(
            "design.K",
            f"A - BK is not Hurwitz with K {source}: its spectral abscissa is "
            f"{verdict.value:.6g} (must be below -{-verdict.bound:.2g}, the rounding margin). "
            "Choose K = lqr or give a stabilising K.",
        )
    return Feedback(K=K, source=source, abscissa=verdict.value)
