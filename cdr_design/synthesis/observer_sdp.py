"""The observer LMI (4) by SDP (cvxpy, imported lazily): the margin formulation, a decay-rate
target beta and a bound g on ||G||_2 (docs/maths.md, M2, M4, M15).  Every answer is
certified by :func:`cdr_design.synthesis.observer.certify` whatever the solver said.

**Decay rate beta** (``design.decay_rate``).  The same SDP on ``A_H + beta I``: with
``M_beta = Q (A_H + beta I) + (A_H + beta I)' Q - 2 H'H < 0``, the identity of
``docs/maths.md``, M4, applied to ``A_H + beta I`` gives every block
``A_H - c lambda G H`` with ``c Re(lambda) >= 1`` an abscissa below ``-beta``.  It is
always feasible when (A_H, H) is observable (so is (A_H + beta I, H); M3 on the shifted
matrix constructs a member).  The design reports the exponent it certifies,
``rate = beta - lambda_max(M_beta) / (2 lambda_max(Q))`` less rounding
(:func:`cdr_design.rules.lmi_rate`), and re-checks that the unit observer
``A_H - G H + beta I`` is Hurwitz beyond rounding.

**Gain bound g** (``design.gain_bound``).  The convex constraint ``Q >= I / g'`` with
``g' = g (1 - GAIN_SLACK)`` (:func:`cdr_design.rules.gain_target`) gives
``||G||_2 = ||Q^-1 H'||_2 <= ||Q^-1||_2 ||H||_2 <= g'`` (``||H||_2 = 1``).  This is a
*sufficient* condition for ``||G||_2 <= g``, not a necessary one: the returned
``norm_G`` is usually below g' and the least bound reported is that of this
formulation.  The claim is re-checked from G itself (:func:`cdr_design.rules.gain_norm`).
The normalisation ``Q <= I`` cannot hold with ``Q >= I / g'`` when ``g' < 1``, and some
upper cap is needed because the LMI's feasible set is closed under ``Q -> s Q``
(0 < s < 1), so the SDP alone would not fix the scale.  With a gain bound the cap is
``q_cap = max(1, GAIN_ROOM / g')``: Q ranges over ``[I / g', q_cap I]``, i.e. its
condition number may reach ``max(GAIN_ROOM, g')``.  ``GAIN_ROOM`` is a room knob, not
a tolerance: a larger room certifies smaller gain bounds at a worse-conditioned Q
(at decay rate 0 on a Hurwitz A the least bound falls without limit as the room
grows, because a slow enough observer needs almost no gain).  For ``g' >= GAIN_ROOM``
the cap is 1, today's normalisation.  The family of feasible sets so defined grows
with g (scale a feasible Q by ``g' / g''`` for a larger ``g''``, or towards ``Q <= I``),
so the least feasible bound is a threshold: when a bound cannot be met, a second SDP
finds it (minimise g over ``I <= g Q <= GAIN_ROOM I`` and, above ``GAIN_ROOM``, maximise
t over ``t I <= Q <= I``, with the rate target raised by a small margin
:func:`cdr_design.rules.rate_search_margin` so that its answer re-checks), and the
DesignError names that number and the ||G||_2 of the Q that attains it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cdr_design.errors import DesignError
from cdr_design.rules import gain_target, rate_search_margin, symmetrise

from cdr_design.synthesis.observer import (ObserverDesign, at_rate, certify, check_objectives, numerical_note,
                                           rate_field, shifted)

__all__ = ["lmi_observer", "GAIN_ROOM", "least_gain_bound", "LeastGainBound", "CLARABEL_MAX_ORDER", "SCS_EPS",
           "sdp_solvers"]

#: With a gain bound g, Q is sought in ``[I / g', max(1, GAIN_ROOM / g') I]``: the
#: condition number of Q may reach ``max(GAIN_ROOM, g')``.  A room knob (the price is
#: a worse-conditioned Q, whose certificate is still judged beyond rounding), not a
#: tolerance.  1000 keeps the LMI's rounding bound (about 1e-13 cond(Q) ||A_H||) far
#: below the margins the SDP finds.
GAIN_ROOM = 1000.0


#: Orders n + s up to which the SDPs use Clarabel (an interior-point method: accurate,
#: and under a second there); above it SCS (first order), whose cost grows far more slowly.
#: Measured on this 2-core machine (one BLAS thread), the margin SDP on seeded plants with
#: oscillator exosystems: k = 24 Clarabel 0.35 s, SCS 0.04-0.09 s; k = 48 Clarabel 6.4 s, SCS
#: 0.4 s; k = 96 Clarabel over 150 s, SCS 7.1 s; SCS's lambda_max(M) agreed with Clarabel's to
#: 1e-8 at k = 48.  The answer is judged by the same re-check whatever the solver, and a
#: SCS answer that does not re-check is solved again with Clarabel.  The paper's example
#: (k = 6) and every shipped config stay on Clarabel, so their numbers do not move.
CLARABEL_MAX_ORDER = 24

#: SCS's stopping tolerances (absolute and relative).  Not an acceptance rule: the returned
#: Q is re-checked beyond rounding like any other; tighter than SCS's default so that the
#: margin it returns is within 1e-6 of the optimum.
SCS_EPS = 1e-6


def sdp_solvers(k: int) -> tuple[str, ...]:
    """The solvers tried, in order, for an SDP in a k x k Q (:data:`CLARABEL_MAX_ORDER`)."""
    return ("CLARABEL",) if k <= CLARABEL_MAX_ORDER else ("SCS", "CLARABEL")


class _Infeasible(DesignError):
    """A solver's 'infeasible' status: an answer about the problem, not a solver failure, so
    another solver is not asked again."""


def _solve(prob, what: str, field: str, numerical: str, cap_text: str, solver: str = "CLARABEL"):
    """Solve with ``solver``; map every status other than a solution to a DesignError."""
    import cvxpy as cp

    opts = {"eps_abs": SCS_EPS, "eps_rel": SCS_EPS} if solver == "SCS" else {}
    name = {"CLARABEL": "Clarabel"}.get(solver, solver)
    try:
        prob.solve(solver=solver, **opts)
    except cp.error.SolverError as exc:
        raise DesignError(field, f"{what}: {name} failed ({exc}). {numerical}; no gains written.") from None
    status = str(prob.status)
    accepted = {cp.OPTIMAL, cp.OPTIMAL_INACCURATE}
    if status not in accepted or any(v.value is None for v in prob.variables()):
        meaning = {
            cp.INFEASIBLE: f"infeasible: (A_H, H) is not observable, or {numerical}",
            cp.INFEASIBLE_INACCURATE: f"infeasible (inaccurate): {numerical}",
            cp.UNBOUNDED: f"unbounded: impossible for {cap_text}, so the formulation or the solver is broken",
            cp.UNBOUNDED_INACCURATE: f"unbounded (inaccurate): {numerical}",
            cp.USER_LIMIT: f"stopped at a user limit: {numerical}",
        }.get(status, f"no solution: {numerical}")
        kind = _Infeasible if status == cp.INFEASIBLE else DesignError
        raise kind(field, f"{what}: {name} status '{status}' ({meaning}); no gains written.")
    return status


def _solve_first(prob, what: str, field: str, numerical: str, cap_text: str, k: int):
    """:func:`_solve` with each of :func:`sdp_solvers` in turn until one returns a solution:
    ``(status, solver)``; the last solver's error if none does (an 'infeasible' at once)."""
    solvers = sdp_solvers(k)
    for i, solver in enumerate(solvers):
        try:
            return _solve(prob, what, field, numerical, cap_text, solver), solver
        except _Infeasible:
            raise
        except DesignError:
            if i == len(solvers) - 1:
                raise
    raise AssertionError("unreachable")


def _margin_sdp(A_H: np.ndarray, H: np.ndarray, beta: float, g_target: float | None, solver: str):
    """maximise mu s.t. mu I <= Q <= q_cap I, M_beta(Q) <= -mu I (and Q >= I / g'): (Q, mu, status)."""
    import cvxpy as cp  # lazy: `--help` and the certificate path never import it

    k = A_H.shape[0]
    eye = np.eye(k)
    A_b = shifted(A_H, beta)
    Q = cp.Variable((k, k), symmetric=True)
    mu = cp.Variable()
    M = Q @ A_b + A_b.T @ Q - 2.0 * H.T @ H
    cap = 1.0 if g_target is None else max(1.0, GAIN_ROOM / g_target)
    constraints = [Q >> mu * eye, Q << cap * eye, (M + M.T) / 2 << -mu * eye]
    if g_target is not None:
        constraints.append(Q >> eye / g_target)
    prob = cp.Problem(cp.Maximize(mu), constraints)
    cap_text = "mu I <= Q <= I" if cap == 1.0 else f"mu I <= Q <= {cap:g} I"
    status = _solve(prob, f"observer LMI (4){at_rate(beta)}", rate_field(beta), numerical_note(A_H, H.shape[0]), cap_text,
                    solver)
    return np.asarray(Q.value), float(mu.value), status


def lmi_observer(A_H: np.ndarray, H: np.ndarray, *, decay_rate: float = 0.0,
                 gain_bound: float | None = None) -> ObserverDesign:
    """Solve (4) on ``A_H + decay_rate I`` by SDP with the margin formulation above
    (cvxpy + Clarabel), with ``Q >= I / g'`` when ``gain_bound`` is given.

    Raises
    ------
    DesignError
        On any status other than a solution that re-checks (field ``design.decay_rate``
        when a decay rate is asked for); with a gain bound that cannot be met, field
        ``design.gain_bound`` and the least bound this formulation certifies at that rate.
    """
    beta, g = check_objectives(decay_rate, gain_bound)
    g_target = None if g is None else gain_target(g)
    if g is None:
        return _margin_design(A_H, H, beta, None, None)
    try:
        return _margin_design(A_H, H, beta, g_target, g)
    except DesignError as exc:
        failure = exc
    least = least_gain_bound(A_H, H, decay_rate=beta)  # raises, mapped, if it cannot be found
    if g >= least.bound:
        raise DesignError(
            "design.gain_bound",
            f"||G||_2 <= {g:g} is above the least bound this formulation certifies at decay rate "
            f"{beta:g} ({least.bound:.4g}), but the design did not certify: {failure}"
        ) from None
    raise DesignError(
        "design.gain_bound",
        f"||G||_2 <= {g:g} cannot be met together with decay_rate {beta:g}: the least bound this "
        f"formulation certifies at that rate is {least.bound:.4g} (with a rate margin of "
        f"{least.margin:.2g}; its Q gives ||G||_2 = {least.norm_G:.4g}; Q >= I/g with "
        f"cond(Q) <= {GAIN_ROOM:g}, docs/maths.md, M2, M4). Raise gain_bound or lower decay_rate."
    ) from None


def _margin_design(A_H: np.ndarray, H: np.ndarray, beta: float, g_target: float | None,
                   g: float | None) -> ObserverDesign:
    """The margin SDP solved and certified with each of :func:`sdp_solvers` in turn: the
    first certified answer, or the last solver's DesignError."""
    solvers = sdp_solvers(A_H.shape[0])
    for i, solver in enumerate(solvers):
        try:
            Q, mu, status = _margin_sdp(A_H, H, beta, g_target, solver)
            return certify(Q, A_H, H, "lmi", solver, status, mu, beta=beta, gain_bound=g)
        except _Infeasible:
            raise
        except DesignError:  # inaccurate, or an answer that does not re-check: ask the next solver
            if i == len(solvers) - 1:
                raise
    raise AssertionError("unreachable")


@dataclass(frozen=True)
class LeastGainBound:
    """The least ``design.gain_bound`` the formulation above meets at a decay rate.

    ``bound`` is rounded up to 4 significant digits and includes the SDP's slack
    (:func:`cdr_design.rules.gain_target`), so ``gain_bound = bound`` is meant to
    succeed; ``norm_G`` is ``||Q^-1 H'||_2`` of the Q that attains it (at most the
    bound: the formulation is sufficient, not necessary); ``margin`` the rate margin
    delta it was found with; ``regime`` ``"room"`` (``I <= g Q <= GAIN_ROOM I``) or
    ``"unit cap"`` (``I / g <= Q <= I``).
    """

    bound: float
    norm_G: float
    margin: float
    regime: str


def _round_up(x: float, digits: int = 4) -> float:
    """The least number of ``digits`` significant digits that is >= x."""
    if not (x > 0 and math.isfinite(x)):
        return x
    step = 10.0 ** (math.floor(math.log10(x)) - digits + 1)
    out = float(f"{math.ceil(x / step) * step:.{digits}g}")
    while out < x:
        out = float(f"{out + step:.{digits}g}")
    return out


def least_gain_bound(A_H: np.ndarray, H: np.ndarray, *, decay_rate: float = 0.0) -> LeastGainBound:
    """The least g for which ``lmi_observer(A_H, H, decay_rate=beta, gain_bound=g)`` is
    feasible in this formulation, found at the rate ``beta + delta``
    (:func:`cdr_design.rules.rate_search_margin`).

    First ``minimise g s.t. I <= P <= GAIN_ROOM I, P A_b + A_b' P - 2 g H'H <= 0`` with
    ``A_b = A_H + (beta + delta) I``, the feasible set at ``g' <= GAIN_ROOM`` written in
    ``P = g' Q`` (jointly linear in P and g); if its least g' is above ``GAIN_ROOM`` (or
    it is infeasible), ``maximise t s.t. t I <= Q <= I, M_{beta+delta}(Q) <= 0``, g' = 1/t.
    The Q found satisfies ``M_beta(Q) <= -2 delta Q``, so the margin SDP at any
    ``g > bound`` has ``mu >= 2 delta / g' > 0``.

    The margin delta matters where the least bound falls with the rate margin: at
    decay rate 0 on a Hurwitz A the infimum over exact arithmetic is 0 (a slow enough
    observer needs almost no gain; on the YF-22 plant the bound found falls from
    1.4e-4 at delta = 6e-5 to 3e-6 at delta = 6e-7), so the number reported is the
    least bound *with that margin*, and a smaller g may still certify a slower
    observer.  At a positive decay rate it is insensitive to delta (YF-22, beta = 1:
    2.856 at every delta from 0 to 6e-5, and 0.99 of it fails).
    """
    import cvxpy as cp

    beta, _ = check_objectives(decay_rate, None)
    delta = rate_search_margin(A_H, beta)
    k = A_H.shape[0]
    eye = np.eye(k)
    A_b = shifted(A_H, beta + delta)
    numerical = numerical_note(A_H, H.shape[0])
    what = f"least gain bound at decay rate {beta:g}"
    P = cp.Variable((k, k), symmetric=True)
    g = cp.Variable()
    N = P @ A_b + A_b.T @ P - 2.0 * g * H.T @ H
    room = cp.Problem(cp.Minimize(g), [P >> eye, P << GAIN_ROOM * eye, (N + N.T) / 2 << 0])
    try:
        _solve_first(room, what, "design.gain_bound", numerical, "I <= P <= GAIN_ROOM I", k)
        found = float(g.value) <= GAIN_ROOM
    except DesignError:
        found = False  # no Q with cond(Q) <= GAIN_ROOM meets the rate: only the unit cap can
    if found:
        g_prime, Q, regime = float(g.value), symmetrise(P.value) / float(g.value), "room"
    else:
        Qv = cp.Variable((k, k), symmetric=True)
        t = cp.Variable()
        M = Qv @ A_b + A_b.T @ Qv - 2.0 * H.T @ H
        unit = cp.Problem(cp.Maximize(t), [Qv >> t * eye, Qv << eye, (M + M.T) / 2 << 0])
        _solve_first(unit, what, "design.gain_bound", numerical, "t I <= Q <= I", k)
        if not float(t.value) > 0:
            raise DesignError("design.gain_bound", f"{what}: the SDP found no Q > 0 (t = {float(t.value):.3e}). "
                                                   f"{numerical}.")
        g_prime, Q, regime = 1.0 / float(t.value), symmetrise(Qv.value), "unit cap"
    bound = _round_up(g_prime / gain_target(1.0))  # undo the slack: gain_target(bound) >= g'
    norm = float(np.linalg.norm(np.linalg.solve(Q, H.T), 2))
    return LeastGainBound(bound=bound, norm_G=norm, margin=delta, regime=regime)
