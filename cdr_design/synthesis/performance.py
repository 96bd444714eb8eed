"""What a user sees before the asymptotic rate: the transient bound, the string gains and
the numeric peak of a leader-follower design, in one place (docs/maths.md, M21).

:func:`performance` is the design's step; the document stores its claims
(``certificates.transient``) and the verifier re-proves them
(:mod:`cdr_design.certify.transient_checks`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import scipy.sparse as sp

from cdr_design.rules.transient import ASTRONOMICAL, TRANSIENT_WARN
from cdr_design.synthesis.string_gain import StringGains, four_digits_up, least_c, string_gains, worst_gain
from cdr_design.synthesis.transient import TransientBound, numeric_peak, transient_bounds

__all__ = ["Performance", "performance", "amplification_warning", "claim_json", "string_gain_floor", "settle_floor"]


@dataclass(frozen=True)
class Performance:
    """The transient and string claims of a leader-follower design.

    Attributes
    ----------
    peak, settle : TransientBound or None
        The least certified rho (a bound on ``sup_t ||e(t)|| / ||e(0)||``) and the least
        certified time to the simulation's tolerance (None: not certified, see ``why``).
    string : StringGains
    numeric_peak, numeric_peak_time : float or None
        ``max_t ||exp(M t)||`` on a grid over the horizon (numeric; None when too large).
    why : str
    """

    peak: TransientBound | None
    settle: TransientBound | None
    string: StringGains
    numeric_peak: float | None
    numeric_peak_time: float | None
    why: str

    @property
    def depth(self) -> int | None:
        d = self.string.depth
        return None if d is None else int(d.max(initial=0))


def performance(Q, A_H, H, G, S, lbar, c: float, error_rate: float, tol: float, horizon: float) -> Performance:
    """The design's transient and string claims for gains (Q, G, c) on ``lbar``."""
    L = sp.csr_array(lbar, dtype=float)
    string = string_gains(Q, A_H, H, G, S, L, c)
    bounds = transient_bounds(Q, A_H, H, G, S, L, c, error_rate, tol)
    peak = numeric_peak(A_H, H, G, L, c, horizon)
    why = ""
    if bounds is None:
        why = "no rate below the error dynamics' certified rate gave a proof"
        scale = _overflow(string)
        if scale:
            why += f" ({scale})"
    if string.amplification is None and _overflow(string):
        string = replace(string, why=_overflow(string))
    return Performance(peak=None if bounds is None else bounds[0], settle=None if bounds is None else bounds[1],
                       string=string, numeric_peak=None if peak is None else peak[0],
                       numeric_peak_time=None if peak is None else peak[1], why=why)


def _overflow(s: StringGains) -> str:
    """When a chain is deep enough that ``gamma^depth`` leaves floating point: the size in words
    (an estimate from the certified gains, not a certificate), else ''."""
    if s.depth is None or not s.gammas.size or not np.all(np.isfinite(s.gammas)):
        return ""
    depth = int(s.depth.max(initial=0))
    worst = float(s.gammas.max())
    exponent = depth * math.log10(worst) if worst > 1 else 0.0
    if exponent < 250:
        return ""
    return (f"astronomically large: of the order of 10^{exponent:.0f}, the per-link gain {worst:.4g} compounded over depth "
            f"{depth}, beyond floating point")


def _words(x: float) -> str:
    return f"{x:.3g}" + (" (astronomically large)" if x > ASTRONOMICAL else "")


def amplification_warning(p: Performance, c: float, string_gain: float | None = None) -> str | None:
    """A warning when the observer error is amplified beyond :data:`TRANSIENT_WARN`: the
    numeric peak when it was computed (the certified bound is conservative on long chains,
    M21), else the certified bound; with the numbers and the remedies (None otherwise)."""
    certified = p.peak.rho if p.peak is not None else math.inf
    numeric = p.numeric_peak
    judged = numeric if numeric is not None else certified
    if judged <= TRANSIENT_WARN:
        return None
    num = (f"numeric peak {numeric:.3g} at t = {p.numeric_peak_time:.3g} s" if numeric is not None
           else "numeric peak not computed (network too large)")
    depth = p.depth
    s = p.string
    worst = float(np.max(s.gammas)) if s.gammas.size else math.nan  # inf: some class not certified
    return (f"warning: the observer error grows before it decays: {num}, certified peak bound "
            f"{_words(certified)}; depth {depth if depth is not None else 'unbounded (a cycle of followers)'}, "
            f"worst certified per-link gain {worst:.4g}"
            + (f", amplification bound along the network {_words(s.amplification)}" if s.amplification else "")
            + f" at c = {c:.6g}. Remedies: "
            + ("a smaller design.string_gain, " if string_gain is not None else
               "design.string_gain (a c whose per-link gains stay below it), ")
            + "a larger c, or fewer links in series (docs/maths.md, M21).")


def claim_json(t: TransientBound) -> dict:
    """One transient claim as stored in ``certificates.transient``: the numbers, not the
    matrices X (the verifier finds its own, :func:`cdr_design.synthesis.link_gain.rebuilt_x`)."""
    out = {"method": t.method, "rate": t.rate, "rho": t.rho, "weights": t.weights.tolist()}
    if t.method == "dissipation":
        out["classes"] = [{"gamma": float(g)} for g in t.gammas]
    else:
        out["kappa"] = t.kappa
    return out


def string_gain_floor(spec, Q, A_H, H, G, lbar, c: float) -> float | None:
    """``design.string_gain``: None when the design's c already meets it; else the least c that
    does (:func:`least_c`).

    Raises
    ------
    DesignError
        ``design.string_gain`` (exit 1): a c given as a number does not meet it (naming the
        worst gain there and the c that would), or no c up to the search's cap does.
    """
    from cdr_design.errors import DesignError
    from cdr_design.spec.fields import MAX_GAIN

    g = spec.design.string_gain
    S = spec.system.S
    worst = worst_gain(Q, A_H, H, G, S, lbar, c)
    if worst <= g:
        return None
    cap = MAX_GAIN
    need = least_c(g, Q, A_H, H, G, S, lbar, c, cap)
    if spec.design.c_value is not None:
        then = f"c >= {need:.6g} meets it (or omit design.c to have it chosen)" if need is not None else \
            f"no c up to {cap:g} meets it"
        raise DesignError("design.string_gain",
                          f"the worst certified per-link gain at c = {c:.6g} is {worst:.10g}, above design.string_gain "
                          f"= {g:.10g}: {then}.")
    if need is None:
        best = worst_gain(Q, A_H, H, G, S, lbar, cap)
        if not math.isfinite(best):
            raise DesignError("design.string_gain",
                              f"no c up to {cap:g} brings every certified per-link gain to {g:.10g}: the gains tend to "
                              "the floor 1 as c grows, and this close to it the certificates lose their precision "
                              "before they reach it; ask for a bound further from 1 (1.001 or more).")
        raise DesignError("design.string_gain",
                          f"no c up to {cap:g} brings every certified per-link gain to {g:.10g}; the least reached is "
                          f"{best:.10g} (at c = {cap:g}). Ask for string_gain >= {best:.6g}.")
    return need


def settle_floor(spec, Q, A_H, H, G, lbar, c: float, coupling_at) -> float | None:
    """``design.settle: T``: None when the design's c already has a certified time to the
    tolerance of at most T; else the least c found that does: doubling from c, then bisection
    in log c between the last c that misses and the first that meets (four digits, rounded up).
    ``coupling_at(c)`` certifies c and returns its coupling result (its error rate sets the
    transient search's rates).

    Raises
    ------
    DesignError
        ``design.settle`` (exit 1): a c given as a number misses it, or no c up to the cap
        meets it (naming the best time found and its c).
    """
    from cdr_design.errors import DesignError
    from cdr_design.spec.fields import MAX_GAIN

    T, sysm, tol = spec.design.settle, spec.system, spec.simulation.tolerance

    def time_at(x: float) -> float:
        cr = coupling_at(x)
        got = transient_bounds(Q, A_H, H, G, sysm.S, lbar, cr.c, cr.error_rate, tol)
        return got[1].time if got is not None else math.inf

    now = time_at(c)
    if now <= T:
        return None
    if spec.design.c_value is not None:
        raise DesignError("design.settle", f"the certified time to the tolerance {tol:g} at c = {c:.6g} is "
                                           f"{now:.4g} s, above design.settle = {T:g} s; omit design.c to have c raised "
                                           "until it holds, or ask for a longer time.")
    best = (now, c)
    lo, hi = c, c
    while True:
        hi = min(hi * 2.0, MAX_GAIN)
        t = time_at(hi)
        best = min(best, (t, hi))
        if t <= T:
            break
        if hi >= MAX_GAIN or hi > 1e6 * c:
            raise DesignError("design.settle", f"no c up to {hi:.3g} certifies a time to the tolerance {tol:g} of "
                                               f"at most {T:g} s; the least found is {best[0]:.4g} s at c = "
                                               f"{best[1]:.4g}. Ask for settle >= {best[0]:.4g} s.")
        lo = hi
    for _ in range(30):
        if hi / lo <= 1.0 + 1e-3:
            break
        mid = math.sqrt(lo * hi)
        if time_at(mid) <= T:
            hi = mid
        else:
            lo = mid
    clean = four_digits_up(hi)
    return clean if time_at(clean) <= T else hi
