"""The observer LMI (4): Q > 0 with Q A_H + A_H' Q - 2 H'H < 0, and G = Q^-1 H'; with an
optional decay-rate target beta and an optional bound g on ||G||_2.

(4) is not homogeneous in Q: the constant term -2 H'H fixes the scale, and the
feasible set shrinks towards 0 (if Q is feasible, so is s Q for 0 < s < 1), so a
tiny epsilon in "Q > 0, M < 0" proves little (``docs/maths.md``, M2).  The design fixes the
scale with Q <= I and maximises one margin for both inequalities::

    maximise mu  subject to  mu I <= Q <= I,  Q A_H + A_H' Q - 2 H'H <= -mu I

solved with cvxpy + Clarabel (imported lazily; SCS above :data:`cdr_design.synthesis.observer_sdp.CLARABEL_MAX_ORDER`).  Whatever the solver's status, the
result is accepted only when the inequalities re-check in numpy with a margin above
rounding, and only when the observer it defines, ``A_H - G H``, is Hurwitz beyond the
rounding of its own eigenvalues (:func:`cdr_design.rules.hurwitz`): a decay rate
below that is not one, and the message then says the problem is numerically
ill-conditioned at its scale (the norms of A, D and S), never "not observable".
``riccati_observer`` is the solver-free route of ``docs/maths.md``, M3: with ``W = I``
it runs beside the LMI as an independent cross-check reported in the margins; with the
weight of :mod:`cdr_design.synthesis.riccati` it is the design itself for large orders
(:mod:`cdr_design.synthesis.observer_route` chooses).

The SDPs themselves (the margin SDP, the decay-rate and gain-bound objectives, the least
gain bound) are :mod:`cdr_design.synthesis.observer_sdp`; this module holds what every
route shares: the augmented pair, the LMI's matrix, the certified :class:`ObserverDesign`
and its re-check, and the Riccati route.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from cdr_design.errors import DesignError, SpecError
from cdr_design.rules import (STORED_ROUNDINGS, gain_norm, hurwitz, lmi_rate, negative_definite,
                              positive_definite, spectral_abscissa, sym_eig_extremes, symmetrise)

__all__ = ["augmented", "ObserverDesign", "riccati_observer", "lmi_matrix", "certify", "check_objectives",
           "scale_note", "at_rate", "rate_field", "numerical_note", "shifted"]


def augmented(A: np.ndarray, D: np.ndarray, S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``A_H = [[A, D], [0, S]]`` (n+s, n+s) and ``H = [I_n, 0]`` (n, n+s) of Lemma 1."""
    n, s = A.shape[0], S.shape[0]
    a_h = np.block([[A, D], [np.zeros((s, n)), S]])
    h = np.hstack([np.eye(n), np.zeros((n, s))])
    return a_h, h


def shifted(A_H: np.ndarray, beta: float) -> np.ndarray:
    """``A_H + beta I`` (A_H itself, bit for bit, when beta = 0)."""
    return A_H if beta == 0 else A_H + float(beta) * np.eye(A_H.shape[0])


def lmi_matrix(Q: np.ndarray, A_H: np.ndarray, H: np.ndarray, beta: float = 0.0) -> np.ndarray:
    """``M_beta = Q (A_H + beta I) + (A_H + beta I)' Q - 2 H'H`` (symmetric by construction);
    beta = 0 is (4)'s ``M``."""
    A_b = shifted(A_H, beta)
    return symmetrise(Q @ A_b + A_b.T @ Q - 2.0 * H.T @ H)


@dataclass(frozen=True)
class ObserverDesign:
    """A certified solution of (4) (at decay rate beta) and the observer gain it defines.

    Attributes
    ----------
    Q : ndarray (n+s, n+s)
        Symmetric positive definite.
    G : ndarray (n+s, n)
        ``Q^-1 H'``; ``G_x = G[:n]`` (n, n), ``G_w = G[n:]`` (s, n).
    lmi_max_eig : float
        lambda_max(M) < 0, with ``M = Q A_H + A_H' Q - 2 H'H`` ((4) itself, at any beta).
    Q_min_eig, Q_max_eig : float
    lyapunov_rate : float
        ``-lambda_max(M) / lambda_max(Q)``: the decay rate of the Lyapunov function
        ``V = e'Qe`` (``dV/dt <= -lyapunov_rate V``) for one agent's error with c lambda = 1
        (``docs/maths.md``, M2), from (4) alone.  ``||e||`` decays at half of it: that is
        :attr:`rate` (less rounding), the observer's certified decay rate.
    unit_abscissa : float
        Spectral abscissa of ``A_H - G H`` (c lambda = 1).
    method : str
        ``"lmi"`` or ``"riccati"``.
    solver, status : str
        The solver and its raw status (``"none"`` for Riccati): a hint, not a proof.
    target_margin : float
        The mu the SDP reported (the Riccati route: lambda of its W).
    decay_target : float
        beta, the decay rate asked for (0: none).
    gain_bound : float or None
        g, the bound asked for on ``||G||_2`` (None: none); when given, it re-checked
        from G beyond rounding (:func:`cdr_design.rules.gain_norm`).
    norm_G : float
        ``||G||_2`` as computed.
    rate : float
        The observer's certified decay rate (of ``||e||``, not of V): every eigenvalue of ``A_H - c lambda G H`` with
        ``c Re(lambda) >= 1`` has real part at most ``-rate`` (``rate > decay_target``),
        from ``lambda_max(M_beta)`` and ``lambda_max(Q)`` less rounding
        (:func:`cdr_design.rules.lmi_rate`).
    lmi_rate_max_eig : float
        ``lambda_max(M_beta)``, ``M_beta = lmi_matrix(Q, A_H, H, decay_target)`` (equal to
        ``lmi_max_eig`` when beta = 0).
    """

    Q: np.ndarray
    G: np.ndarray
    n: int
    lmi_max_eig: float
    Q_min_eig: float
    Q_max_eig: float
    lyapunov_rate: float
    unit_abscissa: float
    method: str
    solver: str
    status: str
    target_margin: float
    decay_target: float
    gain_bound: float | None
    norm_G: float
    rate: float
    lmi_rate_max_eig: float

    @property
    def G_x(self) -> np.ndarray:
        return self.G[: self.n]

    @property
    def G_w(self) -> np.ndarray:
        return self.G[self.n :]

    @property
    def cond(self) -> float:
        return self.Q_max_eig / self.Q_min_eig


def scale_note(A_H: np.ndarray, n: int) -> str:
    """``"||A||_2 = .., ||D||_2 = .., ||S||_2 = .."``: the scale a conditioning message names."""
    blocks = {"A": A_H[:n, :n], "D": A_H[:n, n:], "S": A_H[n:, n:]}
    return ", ".join(f"||{k}||_2 = {float(np.linalg.norm(v, 2)) if v.size else 0.0:.3g}"
                     for k, v in blocks.items())


def check_objectives(decay_rate: float, gain_bound: float | None) -> tuple[float, float | None]:
    """beta finite and >= 0, g finite and > 0 (the spec parser refuses others first)."""
    beta = float(decay_rate)
    if not (math.isfinite(beta) and beta >= 0):
        raise SpecError("design.decay_rate", f"expected a finite number >= 0, found {decay_rate!r}")
    if gain_bound is None:
        return beta, None
    g = float(gain_bound)
    if not (math.isfinite(g) and g > 0):
        raise SpecError("design.gain_bound", f"expected a finite number > 0, found {gain_bound!r}")
    return beta, g


def at_rate(beta: float) -> str:
    return f" at decay_rate {beta:g}" if beta > 0 else ""


def rate_field(beta: float) -> str:
    return "design.decay_rate" if beta > 0 else ""


def certify(Q: np.ndarray, A_H: np.ndarray, H: np.ndarray, method: str, solver: str,
             status: str, target: float, *, beta: float = 0.0,
             gain_bound: float | None = None) -> ObserverDesign:
    """Re-check (4) at beta (and ||G||_2 <= g) from the numbers; raise DesignError unless
    every margin beats rounding."""
    Q = symmetrise(Q)
    if not np.all(np.isfinite(Q)):
        raise DesignError(rate_field(beta), f"observer LMI (4){at_rate(beta)}: the {method} route returned "
                                        f"non-finite Q (status {status})")
    q_min, q_max = sym_eig_extremes(Q)
    M = lmi_matrix(Q, A_H, H)
    _, m_max = sym_eig_extremes(M)
    M_b = lmi_matrix(Q, A_H, H, beta) if beta > 0 else M
    _, mb_max = sym_eig_extremes(M_b)
    if not (positive_definite(Q).holds and negative_definite(M).holds and negative_definite(M_b).holds):
        at_beta = (f", lambda_max(Q (A_H + {beta:g} I) + (A_H + {beta:g} I)' Q - 2 H'H) = {mb_max:.3e}"
                   if beta > 0 else "")
        raise DesignError(
            rate_field(beta),
            f"observer LMI (4){at_rate(beta)}: the {method} route (solver {solver}, status {status}) "
            f"returned a Q that does not satisfy the LMI when re-checked: lambda_min(Q) = {q_min:.3e}, "
            f"lambda_max(Q A_H + A_H' Q - 2 H'H) = {m_max:.3e}{at_beta} (both margins must exceed "
            "rounding)."
        )
    n = H.shape[0]
    G = np.linalg.solve(Q, H.T)
    # G_x = H Q^-1 H' is symmetric in exact arithmetic; store it exactly symmetric (the mean
    # of G_x and G_x' is exactly symmetric in floating point), because the exact proof
    # (docs/maths.md, M16) needs a symmetric Q with Q G = H' for the deployed G, which
    # exists only if G' H' = G_x' is symmetric.
    n0 = H.shape[0]
    G[:n0] = (G[:n0] + G[:n0].T) / 2.0
    unit = hurwitz(shifted(A_H - G @ H, beta))
    if not unit.holds:
        raise DesignError(
            rate_field(beta),
            f"observer LMI (4){at_rate(beta)}: the {method} route (solver {solver}, status {status}) "
            f"certified (4), but the problem is numerically ill-conditioned at this scale: the "
            f"observer A_H - G H{f' + {beta:g} I' if beta > 0 else ''} has spectral abscissa "
            f"{unit.value:.3e} (Lyapunov rate of V = e'Qe {-m_max / q_max:.3e}), not below "
            f"-{-unit.bound:.2g}, the rounding margin of its eigenvalues, with {scale_note(A_H, n)}. "
            "Rescale the states, the disturbance or time so that these norms are comparable."
        )
    norm = gain_norm(G, gain_bound if gain_bound is not None else np.inf)
    if gain_bound is not None and not norm.holds:
        raise DesignError(
            "design.gain_bound",
            f"the {method} route{at_rate(beta)} returned G with ||G||_2 = {norm.value:.6g}, which does not "
            f"prove ||G||_2 <= {gain_bound:g} beyond rounding (at most {norm.bound:.6g})."
        )
    rate = lmi_rate(Q, M_b, beta, roundings=STORED_ROUNDINGS)
    if not rate.holds:  # M_beta < 0 beyond one rounding bound, but not beyond the two a document stores
        raise DesignError(
            "design.decay_rate" if beta > 0 else "",
            f"observer LMI (4): the {method} route's margin lambda_max(M) = {mb_max:.3e} is within twice its "
            f"rounding bound, so no decay rate can be stored with room for a re-check; {numerical_note(A_H, n)}.")
    return ObserverDesign(
        Q=Q, G=G, n=n, lmi_max_eig=m_max, Q_min_eig=q_min, Q_max_eig=q_max,
        lyapunov_rate=-m_max / q_max,
        unit_abscissa=unit.value if beta == 0 else spectral_abscissa(A_H - G @ H),
        method=method, solver=solver, status=status, target_margin=target,
        decay_target=beta, gain_bound=gain_bound, norm_G=norm.value, rate=rate.value,
        lmi_rate_max_eig=mb_max,
    )


def numerical_note(A_H: np.ndarray, n: int) -> str:
    return (f"(A_H, H) passes the observability test (Lemma 1) before this step, so this is "
            f"numerical: the problem is ill-conditioned at this scale ({scale_note(A_H, n)}); "
            "rescale the states, the disturbance or time so that these norms are comparable")


def riccati_observer(A_H: np.ndarray, H: np.ndarray, weight: float = 1.0, *,
                     decay_rate: float = 0.0) -> ObserverDesign:
    """``docs/maths.md``, M3, on ``A_b = A_H + decay_rate I``: Q = Y^-1 with
    A_b Y + Y A_b' - Y H'H Y + W = 0, W = weight I.

    Then ``Q A_b + A_b' Q - 2 H'H = -Q W Q - H'H < 0``.  No SDP solver needed.  ``weight``
    1 is the cross-check beside the LMI; the Riccati design route chooses its own
    (:func:`cdr_design.synthesis.riccati.riccati_design`).
    """
    beta, _ = check_objectives(decay_rate, None)
    k = A_H.shape[0]
    try:
        Y = sla.solve_continuous_are(shifted(A_H, beta).T, H.T, weight * np.eye(k), np.eye(H.shape[0]))
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise DesignError(rate_field(beta), f"observer Riccati route{at_rate(beta)}: no stabilising solution ({exc})") from None
    return certify(np.linalg.inv(symmetrise(Y)), A_H, H, "riccati", "scipy.solve_continuous_are",
                    "none", weight, beta=beta)
