"""The coupling gain c: the policy (default, tolerance per route, how a refusal reads) and the
numeric error-dynamics abscissa over a dense spectrum (cdr-gains/1 documents).

The rule that judges c against c_min is :func:`cdr_design.rules.coupling`; this
module decides which tolerance applies to a mode and route, what c is when the spec
omits it, and how a refusal reads.  The routes themselves are in
:mod:`cdr_design.synthesis.routes`.
"""

from __future__ import annotations

import numpy as np

from cdr_design.rules import (LEADER_FOLLOWER_C_RTOL, LEADERLESS_C_RTOL, coupling, digits,
                              suggest_c)
from cdr_design.spec import Coupling, Mode

__all__ = ["DEFAULT_C_FACTOR", "default_c", "c_rtol", "bound_verdict", "error_abscissa"]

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


def bound_verdict(c: float, c_min: float, required: float, what: str) -> tuple[bool, str]:
    """Whether c beats a certified c_min beyond rounding (:func:`rules.coupling`), and the words.

    One message whichever side the rounding falls ("is within rounding of" when
    ``|c / c_min - 1| <= required``), with the digits that decide and the threshold
    applied; a refusal adds a c that passes (:func:`rules.suggest_c`).
    """
    verdict = coupling(c, c_min, required)
    if verdict.holds:
        return True, f"c = {digits(c)} > c_min = {what} = {digits(c_min)}"
    where = "is within rounding of" if abs(verdict.value) <= required else "is below"
    return False, (f"c = {digits(c)} {where} the certified minimum c_min = {what} = {digits(c_min)}: "
                   f"c / c_min - 1 = {verdict.value:.3g}, and the rule demands more than {required:.2g}; "
                   f"use c >= {suggest_c(c_min, required):g} (or omit c for {DEFAULT_C_FACTOR} x c_min)")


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
