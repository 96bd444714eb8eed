"""Judge a simulation: the trajectories against what the certificates claim.

``verdicts`` turns the trajectories into checks: consensus, observer-error decay, and
each mode's own claims (the leader is open-loop, adaptive gains settle); ``explain``
says why a certified design missed the tolerance (a slow decay, ``docs/maths.md``, M9).
The run itself is :func:`cdr_design.simulation.run.simulate`.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from cdr_design.certify.evidence import Check, Status
from cdr_design.rules import (GAIN_SETTLE_RTOL, LEADER_RTOL, SETTLE_FRACTION, nondecreasing_slack,
                              resolvable_growth, spectral_abscissa)
from cdr_design.simulation.adaptive import ADAPTIVE_RTOL
from cdr_design.spec import Spec

if TYPE_CHECKING:
    from cdr_design.simulation.decay import DecayRate

__all__ = ["DECAY_KEYS", "PYTHON_HORIZON", "verdicts", "explain", "SETTLE_FRACTION", "GAIN_SETTLE_RTOL", "LEADER_RTOL",
           "RERUN_FACTOR"]

#: The verdicts that a slow (certified) decay fails, and that ``explain`` explains.
DECAY_KEYS = ("sim.consensus", "sim.observer_error")



def _ratio(series: np.ndarray, floor: float) -> tuple[float, float, float]:
    """``(reference, last, last / reference)``: the reference is the value at t = 0, or
    the peak over the run when that is 0 (a network that starts at consensus and is
    pushed apart by its observers' transient).  A series that never rises above
    ``floor`` (the route's accuracy times the largest state) is zero within that
    accuracy: ratio 0."""
    first, last = float(series[0]), float(series[-1])
    ref = first if first > floor else float(np.max(series))
    if ref <= floor:
        return ref, last, 0.0
    return ref, last, last / ref


def _largest(a: np.ndarray) -> float:
    """``max |a|`` without an ``|a|`` copy (the trajectories may be gigabytes)."""
    return max(float(a.max()), -float(a.min())) if a.size else 0.0


def _floor(sim) -> float:
    """What a disagreement is indistinguishable from 0 below: rtol x the largest state."""
    return sim.rtol * max(_largest(sim.x), _largest(sim.w))


def _resolution(spec: Spec, sim) -> str:
    """Why a failed ratio may be noise: the states grew past what the route resolves."""
    start = max(float(np.abs(sim.x[0]).max()), float(np.abs(sim.w[0]).max()), 1e-300)
    growth = max(_largest(sim.x), _largest(sim.w)) / start
    limit = resolvable_growth(spec.simulation.tolerance, sim.rtol) if sim.rtol > 0 else np.inf
    if growth <= limit:
        return ""
    return (f"; not resolvable: the states grew {growth:.3g} times over the run (the common "
            f"trajectory follows A, spectral abscissa {spectral_abscissa(spec.system.A):.3g}), so a "
            f"disagreement below {sim.rtol:g} x that of the initial scale is the integrator's noise; "
            "shorten simulation.horizon (or --horizon)")


def _leader_open_loop(spec: Spec, sim) -> Check:
    """The leader takes no control: its (x, w) is exactly expm(A_H t) (x0, w0), A_H = [[A, D], [0, S]].

    Judged from the simulated trajectory, not from the reported input (which is
    zero by construction), against an independent matrix exponential.
    """
    import scipy.linalg as sla

    from cdr_design.synthesis.observer import augmented

    lead, names = sim.leader, spec.graph.agents
    A_H, _ = augmented(spec.system.A, spec.system.D, spec.system.S)
    v0 = np.concatenate([sim.x[0, lead], sim.w[0, lead]])
    # expm of the uniform sample step, then repeated products: T - 1 products add about
    # T eps relative (4e-14 at 401 samples), far below LEADER_RTOL; one expm, not T
    # (T dense expm calls took seconds on a loaded machine)
    step = sla.expm(A_H * float(sim.t[1] - sim.t[0])) if sim.t.size > 1 else np.eye(v0.size)
    want = np.empty((sim.t.size, v0.size))
    want[0] = v0
    for k in range(1, sim.t.size):
        want[k] = step @ want[k - 1]
    got = np.concatenate([sim.x[:, lead], sim.w[:, lead]], axis=1)
    dev = float(np.abs(got - want).max() / max(1.0, float(np.abs(want).max())))
    return Check.of("sim.leader_open_loop", "leader takes no control (open-loop trajectory)", dev <= LEADER_RTOL, dev, LEADER_RTOL,
                 LEADER_RTOL - dev,
                 f"agent {names[lead]}'s (x, w) against expm(A_H t)(x0, w0): max relative deviation "
                 f"{dev:.2e}")


def transient_verdict(sim, certificates) -> Check | None:
    """Leader-follower: the measured peak ratio ``max_t ||e(t)|| / ||e(0)||`` of the observer error
    beside the certified rho (``transient.peak``, docs/maths.md M21): a claim when the
    certificate holds (a measured ratio above a proven bound is a defect of one of them; the
    route's accuracy, ``sim.rtol`` of the largest state, is allowed for), else reported."""
    if sim.leader is None or sim.x.shape[1] < 2:
        return None
    norm, _ = sim.error_transient
    start = float(norm[0])
    if not start > 0:
        return None
    measured = float(norm.max()) / start
    proven = next((c for c in certificates if c.key == "transient.peak" and not c.failed and c.value is not None), None)
    if proven is None:
        return Check.info("sim.transient", "peak of the observer error (measured)", measured,
                          f"max_t ||e(t)|| / ||e(0)|| = {measured:.4g} (no certified transient bound)")
    rho = float(proven.value)
    allow = rho + sim.rtol * float(norm.max()) / start
    return Check.of("sim.transient", "observer error within its certified transient bound", measured <= allow,
                    measured, rho, allow - measured,
                    f"measured peak ratio max_t ||e(t)|| / ||e(0)|| = {measured:.4g}, certified rho = {rho:.4g}")


def verdicts(spec: Spec, sim) -> tuple[Check, ...]:
    """Judge a simulation: consensus, observer-error decay, and the mode's own claims."""
    tol = spec.simulation.tolerance
    names = spec.graph.agents
    out = []
    noise = _resolution(spec, sim)
    # an unresolvable run shows nothing either way: both decay verdicts fail, with the reason
    floor = 0.0 if noise else _floor(sim)
    first, last, ratio = _ratio(sim.disagreement, floor)
    ref = f"leader (agent {names[sim.leader]})" if sim.leader is not None else "network mean"
    ok = ratio <= tol and not noise
    out.append(Check.of("sim.consensus", "consensus reached", ok, ratio, tol, tol - ratio,
                        f"max distance to the {ref}: {first:.4g} at the start (or its peak, if 0 at "
                        f"t = 0), {last:.4g} at t = {sim.t[-1]:g} s; ratio {ratio:.3e} against tolerance "
                        f"{tol:g}" + ("" if ok else noise)))
    first, last, ratio = _ratio(sim.observer_error, floor)
    ok = ratio <= tol and not noise
    out.append(Check.of("sim.observer_error", "observer error decayed", ok, ratio, tol, tol - ratio,
                        f"max observer-error disagreement {first:.4g} at the start, {last:.4g} at the "
                        f"horizon; ratio {ratio:.3e}" + ("" if ok else noise)))
    if noise:
        out.append(Check.info("sim.resolution", "states outgrew the integrator's resolution", None,
                              noise.removeprefix("; ")))
    if sim.leader is not None:
        out.append(_leader_open_loop(spec, sim))
        lead = sim.leader
        dw = np.abs(sim.w[:, lead] @ spec.system.D.T).max()
        out.append(Check.info("sim.leader_disturbance", "leader's disturbance not rejected (reported)",
                              float(dw), f"the leader's disturbance D w reaches {dw:.4g}; it stays in the common "
                         "trajectory that the followers track (docs/maths.md, M7)"))
    if sim.gains is not None:
        g = sim.gains
        finite = bool(np.all(np.isfinite(g)))
        k = max(1, int(np.ceil(SETTLE_FRACTION * (g.shape[0] - 1))))
        change = float(np.abs(g[-1] - g[-1 - k]).max() / max(1.0, np.abs(g[-1]).max())) if finite else np.inf
        out.append(Check.of("sim.adaptive_settled", "adaptive gains bounded and settled", finite and change <= GAIN_SETTLE_RTOL, change,
                         GAIN_SETTLE_RTOL, GAIN_SETTLE_RTOL - change,
                         f"c_ij at the horizon in [{g[-1].min():.6g}, {g[-1].max():.6g}] over "
                         f"{g.shape[1]} edges; relative change over the last {SETTLE_FRACTION:.0%} of "
                         f"the horizon {change:.2e}"))
        decreasing = float(np.diff(g, axis=0).min()) if g.shape[0] > 1 else 0.0
        slack = nondecreasing_slack(float(np.abs(g).max()) if finite else np.inf, ADAPTIVE_RTOL)
        out.append(Check.of("sim.adaptive_nondecreasing", "adaptive gains nondecreasing", decreasing >= -slack,
                            decreasing, -slack, decreasing + slack,
                            f"least step-to-step change {decreasing:.3e} (integrator noise allows -{slack:.1e})"))
    return tuple(out)


#: ``explain`` suggests a rerun over this many times the predicted time: the
#: prediction is asymptotic and ignores the transient constant (``docs/maths.md``, M9).
RERUN_FACTOR = 3.0


def _g(x: float) -> str:
    return f"{x:.3g}"


#: How a Python caller changes the horizon (``cdr.simulate(..., horizon=73)``); cdr-verify
#: passes its own option, ``"--horizon {}"``.
PYTHON_HORIZON = "horizon={}"


def explain(spec: Spec, certificates: tuple[Check, ...], judged: tuple[Check, ...],
            decay: "DecayRate | None", horizon_option: str = PYTHON_HORIZON) -> str | None:
    """Why a design whose certificates hold missed the tolerance, or None.

    Only when the consensus or observer-error verdict failed and no certificate
    check failed: then the design is certified and slow, and the exact decay rate
    (``decay``, see :mod:`cdr_design.simulation.decay`) predicts how long it needs.
    ``horizon_option`` is how the caller sets the horizon (a template for the number).
    """
    option = horizon_option.format("").strip(" =")
    from cdr_design.spec.fields import MAX_HORIZON

    slow = [c for c in judged if c.failed and c.key in DECAY_KEYS]
    if not slow or any(c.failed for c in certificates):
        return None
    if any(c.key == "sim.resolution" for c in judged):
        return ("The simulated verdict failed, yet every certificate check holds: the states grew "
                "past what the integrator resolves (see 'states outgrew the integrator's resolution' "
                "above), so the simulation cannot show the disagreement decay; a longer horizon "
                f"makes it worse. Shorten simulation.horizon (or {option}).")
    sim, tol = spec.simulation, spec.simulation.tolerance
    skipped = sum(c.status is Status.SKIP for c in certificates)
    holds = ("every certificate check that ran holds "
             f"({skipped} skipped, see above)" if skipped else "every certificate check holds")
    ratios = "; ".join(f"{c.name}: ratio {_g(c.value)}" for c in slow)
    text = [f"The simulated verdict failed within the horizon of {sim.horizon:g} s ({ratios}; "
            f"tolerance {tol:g}), yet {holds}: the design is certified, and slow."]
    if decay is None or not decay.known:
        reason = decay.reason if decay is not None else "not computed"
        text.append(f"The exact decay rate is unknown ({reason}); rerun with a longer {option}.")
        return " ".join(text)
    predicted = decay.time_to(tol)
    parts = (f"A - B K: {_g(decay.plant_rate)}" + (f", error dynamics: {_g(decay.error_rate)}"
                                                   if decay.error_rate is not None else ""))
    text.append(f"The disagreement decays at the exact rate {_g(decay.rate)} 1/s ({decay.reason}; "
                f"{parts}; docs/maths.md, M9), so it reaches the tolerance {tol:g} after about "
                f"ln(1/{tol:g}) / {_g(decay.rate)} = {_g(predicted)} s.")
    text.append("That prediction is asymptotic: it ignores the transient constant and any "
                "Jordan-block polynomial factor t^k (a repeated eigenvalue, e.g. of a chain's Lbar), "
                "so for a Jordan block the true time is longer.")
    if predicted < sim.horizon:
        text.append(f"Here the horizon ({sim.horizon:g} s) already exceeds the prediction: the "
                    "transient or a Jordan-block factor dominates.")
    rerun = math.ceil(RERUN_FACTOR * max(predicted, sim.horizon))
    if rerun <= MAX_HORIZON:
        which = "the prediction" if predicted >= sim.horizon else "this horizon"
        text.append(f"Rerun with {horizon_option.format(rerun)} ({RERUN_FACTOR:g} x {which}) to see it.")
    else:
        text.append(f"That is beyond the longest horizon accepted ({MAX_HORIZON:g} s).")
    return " ".join(text)
