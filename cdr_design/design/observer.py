"""The observer LMI (4): Q > 0 with Q A_H + A_H' Q - 2 H'H < 0, and G = Q^-1 H'.

(4) is not homogeneous in Q: the constant term -2 H'H fixes the scale, and the
feasible set shrinks towards 0 (if Q is feasible, so is s Q for 0 < s < 1), so a
tiny epsilon in "Q > 0, M < 0" proves little (``docs/maths.md``, M2).  The design fixes the
scale with Q <= I and maximises one margin for both inequalities::

    maximise mu  subject to  mu I <= Q <= I,  Q A_H + A_H' Q - 2 H'H <= -mu I

solved with cvxpy + Clarabel (imported lazily).  Whatever the solver's status, the
result is accepted only when the inequalities re-check in numpy with a margin above
rounding, and only when the observer it defines, ``A_H - G H``, is Hurwitz beyond the
rounding of its own eigenvalues (:func:`cdr_design.rules.hurwitz`): a decay rate
below that is not one, and the message then says the problem is numerically
ill-conditioned at its scale (the norms of A, D and S), never "not observable".
``riccati_observer`` is the solver-free route of ``docs/maths.md``, M3, run beside the
LMI as an independent cross-check and reported in the margins.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from cdr_design.errors import DesignError
from cdr_design.rules import hurwitz, negative_definite, positive_definite, sym_eig_extremes, symmetrise

__all__ = ["augmented", "ObserverDesign", "lmi_observer", "riccati_observer", "lmi_matrix"]


def augmented(A: np.ndarray, D: np.ndarray, S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``A_H = [[A, D], [0, S]]`` (n+s, n+s) and ``H = [I_n, 0]`` (n, n+s) of Lemma 1."""
    n, s = A.shape[0], S.shape[0]
    a_h = np.block([[A, D], [np.zeros((s, n)), S]])
    h = np.hstack([np.eye(n), np.zeros((n, s))])
    return a_h, h


def lmi_matrix(Q: np.ndarray, A_H: np.ndarray, H: np.ndarray) -> np.ndarray:
    """``M = Q A_H + A_H' Q - 2 H'H`` (symmetric by construction)."""
    return symmetrise(Q @ A_H + A_H.T @ Q - 2.0 * H.T @ H)


@dataclass(frozen=True)
class ObserverDesign:
    """A certified solution of (4) and the observer gain it defines.

    Attributes
    ----------
    Q : ndarray (n+s, n+s)
        Symmetric positive definite.
    G : ndarray (n+s, n)
        ``Q^-1 H'``; ``G_x = G[:n]`` (n, n), ``G_w = G[n:]`` (s, n).
    lmi_max_eig : float
        lambda_max(M) < 0, with ``M = Q A_H + A_H' Q - 2 H'H``.
    Q_min_eig, Q_max_eig : float
    decay_rate : float
        ``-lambda_max(M) / lambda_max(Q)``: V = e'Qe certifies dV/dt <= -rate V
        for one agent's error with c lambda = 1 (``docs/maths.md``, M2).
    unit_abscissa : float
        Spectral abscissa of ``A_H - G H`` (c lambda = 1).
    method : str
        ``"lmi"`` or ``"riccati"``.
    solver, status : str
        The solver and its raw status (``"none"`` for Riccati): a hint, not a proof.
    target_margin : float
        The mu the SDP reported (the Riccati route: lambda of its W).
    """

    Q: np.ndarray
    G: np.ndarray
    n: int
    lmi_max_eig: float
    Q_min_eig: float
    Q_max_eig: float
    decay_rate: float
    unit_abscissa: float
    method: str
    solver: str
    status: str
    target_margin: float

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


def _certify(Q: np.ndarray, A_H: np.ndarray, H: np.ndarray, method: str, solver: str,
             status: str, target: float) -> ObserverDesign:
    """Re-check (4) from the numbers; raise DesignError unless both margins beat rounding."""
    Q = symmetrise(Q)
    if not np.all(np.isfinite(Q)):
        raise DesignError(f"observer LMI (4): the {method} route returned non-finite Q (status {status})")
    q_min, q_max = sym_eig_extremes(Q)
    M = lmi_matrix(Q, A_H, H)
    _, m_max = sym_eig_extremes(M)
    if not (positive_definite(Q).holds and negative_definite(M).holds):
        raise DesignError(
            f"observer LMI (4): the {method} route (solver {solver}, status {status}) returned a Q "
            f"that does not satisfy the LMI when re-checked: lambda_min(Q) = {q_min:.3e}, "
            f"lambda_max(Q A_H + A_H' Q - 2 H'H) = {m_max:.3e} (both margins must exceed rounding)."
        )
    n = H.shape[0]
    G = np.linalg.solve(Q, H.T)
    unit = hurwitz(A_H - G @ H)
    if not unit.holds:
        raise DesignError(
            f"observer LMI (4): the {method} route (solver {solver}, status {status}) certified (4), but "
            f"the problem is numerically ill-conditioned at this scale: the observer A_H - G H has "
            f"spectral abscissa {unit.value:.3e} (certified decay rate {-m_max / q_max:.3e}), not below "
            f"-{-unit.bound:.2g}, the rounding margin of its eigenvalues, with {scale_note(A_H, n)}. "
            "Rescale the states, the disturbance or time so that these norms are comparable."
        )
    return ObserverDesign(
        Q=Q, G=G, n=n, lmi_max_eig=m_max, Q_min_eig=q_min, Q_max_eig=q_max,
        decay_rate=-m_max / q_max, unit_abscissa=unit.value,
        method=method, solver=solver, status=status, target_margin=target,
    )


def lmi_observer(A_H: np.ndarray, H: np.ndarray) -> ObserverDesign:
    """Solve (4) by SDP with the margin formulation above (cvxpy + Clarabel).

    Raises
    ------
    DesignError
        On any status other than a solution that re-checks.
    """
    import cvxpy as cp  # lazy: `--help` and the certificate path never import it

    k = A_H.shape[0]
    eye = np.eye(k)
    Q = cp.Variable((k, k), symmetric=True)
    mu = cp.Variable()
    M = Q @ A_H + A_H.T @ Q - 2.0 * H.T @ H
    constraints = [Q >> mu * eye, Q << eye, (M + M.T) / 2 << -mu * eye]
    prob = cp.Problem(cp.Maximize(mu), constraints)
    n = H.shape[0]
    numerical = (f"(A_H, H) passes the observability test (Lemma 1) before this step, so this is "
                 f"numerical: the problem is ill-conditioned at this scale ({scale_note(A_H, n)}); "
                 "rescale the states, the disturbance or time so that these norms are comparable")
    try:
        prob.solve(solver=cp.CLARABEL)
    except cp.error.SolverError as exc:
        raise DesignError(f"observer LMI (4): Clarabel failed ({exc}). {numerical}; no gains written.") from None
    status = str(prob.status)
    accepted = {cp.OPTIMAL, cp.OPTIMAL_INACCURATE}
    if status not in accepted or Q.value is None or mu.value is None:
        meaning = {
            cp.INFEASIBLE: f"infeasible: (A_H, H) is not observable, or {numerical}",
            cp.INFEASIBLE_INACCURATE: f"infeasible (inaccurate): {numerical}",
            cp.UNBOUNDED: "unbounded: impossible for mu I <= Q <= I, so the formulation or the solver is broken",
            cp.UNBOUNDED_INACCURATE: f"unbounded (inaccurate): {numerical}",
            cp.USER_LIMIT: f"stopped at a user limit: {numerical}",
        }.get(status, f"no solution: {numerical}")
        raise DesignError(f"observer LMI (4): Clarabel status '{status}' ({meaning}); no gains written.")
    return _certify(np.asarray(Q.value), A_H, H, "lmi", "CLARABEL", status, float(mu.value))


def riccati_observer(A_H: np.ndarray, H: np.ndarray, weight: float = 1.0) -> ObserverDesign:
    """``docs/maths.md``, M3: Q = Y^-1 with A_H Y + Y A_H' - Y H'H Y + W = 0, W = weight I.

    Then Q A_H + A_H' Q - 2 H'H = -Q (W + Y H'H Y) Q < 0.  No SDP solver needed.
    """
    k = A_H.shape[0]
    try:
        Y = sla.solve_continuous_are(A_H.T, H.T, weight * np.eye(k), np.eye(H.shape[0]))
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise DesignError(f"observer Riccati route: no stabilising solution ({exc})") from None
    return _certify(np.linalg.inv(symmetrise(Y)), A_H, H, "riccati", "scipy.solve_continuous_are",
                    "none", weight)
