"""The coupling gain c: the design's policy (default, refusal) and the exact error-dynamics abscissa.

The rule that judges c against c_min is :func:`cdr_design.rules.coupling`; this
module decides which tolerance applies to a mode, what c is when the spec omits it,
and how a refusal reads.
"""

from __future__ import annotations

import numpy as np

from cdr_design.errors import DesignError
from cdr_design.rules import (LEADER_FOLLOWER_C_RTOL, LEADERLESS_C_RTOL, coupling, digits,
                              suggest_c)
from cdr_design.spec import Coupling, Mode, Spec

__all__ = ["DEFAULT_C_FACTOR", "default_c", "c_rtol", "choose_c", "error_abscissa"]

#: Default coupling gain: this factor times the certified minimum.
DEFAULT_C_FACTOR = 1.1


def default_c(c_min: float) -> float:
    """The coupling gain when ``design.c`` is omitted: ``DEFAULT_C_FACTOR x c_min``."""
    return DEFAULT_C_FACTOR * c_min


def c_rtol(mode: Mode, route: Coupling = Coupling.LEMMA3) -> float:
    """How far beyond c_min (relative) c must be.

    lemma3 route: sqrt(eps) leaderless (c_min = 1/alpha with alpha a computed
    eigenvalue, accurate to about sqrt(eps) when L is defective), 16 eps
    leader-follower (two flops from stored P and r0).  spectral route: 16 eps (c_min
    is the reciprocal of a stored, certified lower bound: one division).
    """
    if Coupling(route) is Coupling.SPECTRAL:
        return LEADER_FOLLOWER_C_RTOL
    return LEADERLESS_C_RTOL if Mode(mode) is Mode.LEADERLESS else LEADER_FOLLOWER_C_RTOL


def choose_c(spec: Spec, c_min: float, what: str) -> float:
    """``design.c``, or ``DEFAULT_C_FACTOR x c_min``; refused unless it beats c_min beyond rounding.

    Parameters
    ----------
    what : str
        How c_min was obtained, for the message (e.g. ``"1 / alpha"``).

    Raises
    ------
    DesignError
        Field ``design.c``: below c_min, or within rounding of it (one message,
        whichever side the rounding falls), with the digits that decide and a c
        that passes.
    """
    c = spec.design.c
    if c is None:
        return default_c(c_min)
    required = c_rtol(spec.design.mode)
    verdict = coupling(c, c_min, required)
    if verdict.holds:
        return float(c)
    where = "is within rounding of" if abs(verdict.value) <= required else "is below"
    raise DesignError(
        "design.c",
        f"the coupling gain c = {digits(c)} {where} the certified minimum c_min = {what} = "
        f"{digits(c_min)}: c / c_min - 1 = {verdict.value:.3g}, and the rule demands more than "
        f"{required:.2g}; use c >= {suggest_c(c_min, required):g} "
        f"(or omit c for {DEFAULT_C_FACTOR} x c_min).",
    )


def error_abscissa(A_H: np.ndarray, G: np.ndarray, H: np.ndarray, c: float,
                   eigenvalues: np.ndarray) -> float:
    """max over lambda of the spectral abscissa of ``A_H - c lambda G H`` (``docs/maths.md``, M4).

    The error dynamics ``I (x) A_H - c L (x) G H`` are block-triangular in a Schur
    basis of L (or Lbar), so their eigenvalues are exactly the union over the
    eigenvalues lambda of L of those of ``A_H - c lambda G H``.
    """
    lam = np.asarray(eigenvalues, dtype=complex)
    if lam.size == 0:
        return -np.inf
    gh = (G @ H).astype(complex)
    worst = -np.inf
    for start in range(0, lam.size, 512):  # batched: one LAPACK call per chunk
        chunk = lam[start:start + 512]
        stack = A_H[None, :, :] - c * chunk[:, None, None] * gh[None, :, :]
        worst = max(worst, float(np.linalg.eigvals(stack).real.max()))
    return worst
