"""The exact asymptotic decay rate of the disagreement, and the time it predicts (``docs/maths.md``, M9).

In the fixed-gain designs the disagreement (x_i - x_leader, or x_i - mean x) is driven
by two linear systems in cascade: the observer error obeys ``I (x) A_H - c L (x) G H``
(L less its zero eigenvalue leaderless, Lbar leader-follower), whose eigenvalues are
those of ``A_H - c lambda G H`` over the eigenvalues lambda (M4), and it feeds
``x' = (A - B K) x + ...``.  So the disagreement decays like ``exp(-rate t)`` with::

    rate = min(-abscissa(A - B K), -error_abscissa)

The time to shrink by ``tol`` is then ``ln(1 / tol) / rate``, *asymptotically*: it
ignores the transient constant (initial conditions, non-normality, the coupling
between the two systems) and any polynomial factor ``t^k`` of a Jordan block (a
defective Lbar, as in a chain, or a repeated rate), each of which makes the true
time longer.  Nothing here is a certificate; it explains a verdict.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cdr_design.spec import Mode, Spec

__all__ = ["DecayRate", "decay_rate"]


@dataclass(frozen=True)
class DecayRate:
    """The exact decay rate of the disagreement, or why it is unknown.

    Attributes
    ----------
    rate : float or None
        ``min(plant_rate, error_rate)`` in 1/s; None when unknown.
    plant_rate : float or None
        ``-abscissa(A - B K)``.
    error_rate : float or None
        ``-max_lambda abscissa(A_H - c lambda G H)``.
    reason : str
        What limits the rate, or why it is unknown.
    """

    rate: float | None
    plant_rate: float | None
    error_rate: float | None
    reason: str

    @property
    def known(self) -> bool:
        return self.rate is not None and math.isfinite(self.rate) and self.rate > 0

    def time_to(self, tolerance: float) -> float | None:
        """``ln(1 / tolerance) / rate`` seconds (asymptotic, see the module), or None."""
        if not self.known:
            return None
        return math.log(1.0 / tolerance) / self.rate


def _unknown(reason: str, plant_rate: float | None = None) -> DecayRate:
    return DecayRate(None, plant_rate, None, reason)


def decay_rate(spec: Spec, gains: dict) -> DecayRate:
    """The exact decay rate for ``spec`` with the (verified) ``gains`` of a gains document.

    Dense spectra only: above ``DENSE_LIMIT`` agents (followers) the rate is
    reported unknown rather than guessed from the eigenvalues nearest zero.
    """
    from cdr_design.synthesis.coupling import error_abscissa
    from cdr_design.synthesis.graph import DENSE_LIMIT, follower_block, laplacian, nonsingular_spectrum, nonzero_spectrum
    from cdr_design.synthesis.observer import augmented
    from cdr_design.rules import spectral_abscissa

    system, mode = spec.system, spec.design.mode
    K = np.array(gains["K"], dtype=float)
    plant_rate = -spectral_abscissa(system.A - system.B @ K)
    if mode is Mode.ADAPTIVE:
        return _unknown("the adaptive gains c_ij(t) vary in time: no fixed decay rate", plant_rate)
    lap = laplacian(spec.graph.adjacency())
    if mode is Mode.LEADER_FOLLOWER:
        lbar, _ = follower_block(lap, spec.design.leader)
        spectrum = nonsingular_spectrum(lbar)
        what = "Lbar"
    else:
        spectrum = nonzero_spectrum(lap)
        what = "L"
    if spectrum is None or not spectrum.complete:
        return _unknown(f"the spectrum of {what} is not computed above {DENSE_LIMIT} agents", plant_rate)
    A_H, H = augmented(system.A, system.D, system.S)
    G = np.vstack([np.array(gains["G_x"], dtype=float), np.array(gains["G_w"], dtype=float)])
    error_rate = -error_abscissa(A_H, G, H, float(gains["c"]), spectrum.eigenvalues)
    rate = min(plant_rate, error_rate)
    limit = ("A - B K (the agents' own closed loop)" if plant_rate <= error_rate
             else f"the error dynamics A_H - c lambda G H over eig({what})")
    return DecayRate(rate, plant_rate, error_rate, f"limited by {limit}")
