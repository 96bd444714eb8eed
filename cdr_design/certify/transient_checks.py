"""Re-check ``certificates.transient`` (docs/maths.md, M21): every transient and string claim
of a leader-follower document, from the embedded spec and the stored gains, without the
solver.

* the follower classes (distinct in-degrees of Lbar) and the depth are recomputed;
* each class's gamma is proven by the bounded-real inequality with the verifier's own X
  (the Riccati solution at the stored gamma, or the closed form ``(gamma / k) Q``) for the
  deployed G and c, and is the design's number (its rule reproduced);
* the amplification bound is at least the verifier's own path-gain vector, which it proves
  to be a strict supersolution;
* each transient claim (``peak``, ``settle``) is re-proven by its method; the stored rho and
  time to the tolerance are at least what the proof gives (the claim) and are the design's
  numbers (an edited larger bound, though true, is not what was certified).

A document without the section (a cdr-gains/2 file written before it) claims nothing here.
"""

from __future__ import annotations

import math

import numpy as np

from cdr_design.certify.evidence import Check
from cdr_design.rules import digits
from cdr_design.rules.transient import TRANSIENT_STORE, stored_above
from cdr_design.synthesis.link_gain import design_gamma, imaginary_frequencies, proven_kappa, rebuilt_x
from cdr_design.synthesis.network_lyapunov import agent_weights, prove_lyapunov, rounded_shift
from cdr_design.synthesis.string_gain import path_gains
from cdr_design.synthesis.transient import (RATE_GRID, depths, dissipation_weights, follower_classes, prove_dissipation,
                                            time_to)

__all__ = ["transient_checks"]


#: Relative agreement demanded of a stored number the verifier re-derives by the design's own
#: rule: the gains from a Hamiltonian bisection (``rtol`` 1e-7, and another machine's
#: eigenvalue bits) to 1e-5; everything computed in closed form or by one solve to 1e-8.
#: Only to expose an edited number: whether a claim holds is decided by its proof.
NUMERIC_RTOL = 1e-5
CLOSED_RTOL = 1e-8
#: The agent weights: one sparse solve (triangular on a DAG), each weight judged against itself.
WEIGHTS_RTOL = 1e-6


def _near(stored: float, expected, rtol: float) -> bool:
    return expected is not None and math.isfinite(expected) and abs(stored - expected) <= rtol * abs(expected)


def _gain_checks(key, rows, Q, A_H, H, G, S, ks, beta) -> tuple[list[Check], np.ndarray]:
    """Each class's stored gain at rate beta: proven by the bounded-real inequality with the
    verifier's own X, and the design's number (its rule reproduced)."""
    gam = np.array([np.inf if r["gamma"] is None else float(r["gamma"]) for r in rows])
    finite = np.isfinite(gam)
    _, proven = rebuilt_x(Q, A_H, H, G, ks[finite], gam[finite], beta)
    failed = ks[finite][~proven]
    out = [Check.of(f"{key}.gain", "each per-link gain is proven by the bounded-real inequality", bool(proven.all()),
                    int(proven.sum()), int(finite.sum()), None,
                    f"{int(proven.sum())} of {int(finite.sum())} classes proven at rate {digits(beta)}"
                    + ("" if not failed.size else f"; not at k = {failed[0]:.6g}"))]
    bad = [float(ks[j]) for j in np.flatnonzero(finite)
           if not _near(gam[j], design_gamma(Q, A_H, H, G, S, float(ks[j]), beta, gam[j]), NUMERIC_RTOL)]
    # a gain left out (null) is no claim, but not the design's either when its rule gives one
    # that the bounded-real inequality proves (the design stores every gain it proves)
    for j in np.flatnonzero(~finite):
        rule = design_gamma(Q, A_H, H, G, S, float(ks[j]), beta, 1.0)
        if rule is not None and rebuilt_x(Q, A_H, H, G, ks[j:j + 1], np.array([rule]), beta)[1][0]:
            bad.append(float(ks[j]))
    out.append(Check.of(f"{key}.gain_reproduced", "each per-link gain is the design's number", not bad, len(bad), 0,
                        None, "every class's gain is the numeric norm x 1.001 or the closed form k / (k - kappa)"
                        + ("" if not bad else f"; not at k = {bad[0]:.6g}")))
    return out, np.where(finite, gam, np.inf) if proven.all() else np.full(gam.shape, np.inf)


def _string_checks(sec, Q, A_H, H, G, S, lbar, c) -> tuple[list[Check], np.ndarray | None]:
    classes, index, counts = follower_classes(lbar)
    rows = sec["string"]["classes"]
    stored_d = np.array([r["in_degree"] for r in rows], dtype=float)
    stored_n = [r["agents"] for r in rows]  # Python ints: an absurd count is compared, not overflowed
    same = (stored_d.shape == classes.shape and bool(np.all(stored_d == classes))
            and stored_n == [int(k) for k in counts])
    checks = [Check.of("transient.classes", "the follower classes are Lbar's distinct in-degrees", same,
                       len(rows), int(classes.size), None,
                       f"stored {len(rows)} classes, Lbar has {classes.size} distinct in-degrees (with their counts)")]
    if not same:
        return checks, None
    ks = c * classes
    stored_k = np.array([r["k"] for r in rows], dtype=float)
    k_ok = bool(np.all(np.abs(stored_k - ks) <= 4e-16 * np.abs(ks) + 1e-300))
    checks.append(Check.of("transient.k", "each class's k is c times its in-degree", k_ok, None, None, None,
                           "k = c d, the link's gain in T_k(s) = k H (sI - A_H + k G H)^-1 G"))
    more, gam = _gain_checks("transient.string", rows, Q, A_H, H, G, S, ks, 0.0)
    checks.extend(more)
    floor = bool(imaginary_frequencies(S))
    stored_floor = sec["string"]["floor"]
    low = gam[np.isfinite(gam) & (gam < 1.0)]
    ok = stored_floor is floor and not (floor and low.size)
    checks.append(Check.of("transient.floor", "gamma >= 1 where S has imaginary-axis eigenvalues", ok,
                           stored_floor, floor, None,
                           f"stored floor {stored_floor}, S has imaginary-axis eigenvalues: {floor}"
                           + (f"; a class claims gamma = {low[0]:.6g} < 1" if low.size else "")))
    g, why = path_gains(lbar, gam[index])
    amp = sec["string"]["amplification"]
    mine = float(g.max(initial=0.0)) if g is not None else None
    if amp is None:
        checks.append(Check.of("transient.amplification", "no amplification bound claimed (none proven)", mine is None,
                               None, mine, None, "not claimed" + (f"; the verifier proves {digits(mine)}" if mine else
                                                                  f": {why}")))
    else:
        v = stored_above(amp, mine if mine is not None else math.inf)
        ok = v.holds and _near(amp, None if mine is None else mine * (1.0 + TRANSIENT_STORE), CLOSED_RTOL)
        checks.append(Check.of("transient.amplification", "the amplification bound along the network", ok,
                               amp, v.bound, v.margin,
                               f"stored {digits(amp)}, proven path gain {digits(v.bound)}, stored with the room 1 + "
                               f"{TRANSIENT_STORE:g}" + (f" ({why})" if why else "")))
    return checks, gam


def _weights_check(name: str, w, candidates) -> Check:
    """The stored weights are the design's (its solve reproduced to ``WEIGHTS_RTOL`` per agent):
    any positive weights that pass the proof are sound, but an edited witness is not the one
    the design certified."""
    w = np.asarray(w, dtype=float)
    ok = any(m.shape == w.shape and bool(np.all(np.abs(w - m) <= WEIGHTS_RTOL * np.abs(m))) for m in candidates)
    return Check.of(f"transient.{name}.weights", "the agent weights are the design's", ok, None, None, None,
                    f"each weight within {WEIGHTS_RTOL:g} of the design's solve, relative to itself"
                    if ok else "some weight differs from the design's solve (relative to itself)")


def _claim_checks(name, claim, sec, Q, A_H, H, G, S, lbar, c, tol) -> list[Check]:
    beta, w = float(claim["rate"]), claim["weights"]
    out = []
    if claim["method"] == "dissipation":
        rows = claim.get("classes")
        classes, _, _ = follower_classes(lbar)
        if rows is None or len(rows) != classes.size:
            return [Check.of(f"transient.{name}", f"transient bound ({name})", False, None, None, None,
                             f"a dissipation claim needs one gain per class ({classes.size})")]
        more, gam = _gain_checks(f"transient.{name}", rows, Q, A_H, H, G, S, c * classes, beta)
        out.extend(more)
        Xs, _ = rebuilt_x(Q, A_H, H, G, c * classes, gam, beta)
        rho, how = prove_dissipation(A_H, H, G, lbar, c, beta, gam, Xs, w)
        index = follower_classes(lbar)[1]
        mine = dissipation_weights(lbar, gam[index]) if np.all(np.isfinite(gam)) else None
        out.append(_weights_check(name, w, [] if mine is None else [mine]))
    else:
        kappa = claim.get("kappa")
        if kappa is None:
            rho, how = math.inf, "a lyapunov claim needs its kappa"
        else:
            rho, how = prove_lyapunov(Q, A_H, H, G, lbar, c, beta, float(kappa), w)
            mine = [v / float(v.max()) for _, v in agent_weights(lbar, rounded_shift(float(kappa), c))]
            out.append(_weights_check(name, w, mine))
            pk = proven_kappa(Q, A_H, H, beta)
            out.append(Check.of(f"transient.{name}.kappa", "kappa is the design's number", _near(float(kappa), pk and pk[0],
                                                                                                CLOSED_RTOL),
                                kappa, pk and pk[0], None, f"stored {digits(float(kappa))}, the design's rule gives "
                                f"{digits(pk[0]) if pk else 'none'}"))
    v = stored_above(claim["rho"], rho)
    ok = v.holds and _near(claim["rho"], rho * (1.0 + TRANSIENT_STORE), CLOSED_RTOL)
    out.append(Check.of(f"transient.{name}", f"transient bound ({name}): ||e(t)|| <= rho exp(-rate t) ||e(0)||", ok,
                        claim["rho"], rho, v.margin,
                        f"stored rho {digits(claim['rho'])} at rate {digits(beta)}; "
                        + (f"proven {digits(rho)} ({how}), stored with the room 1 + {TRANSIENT_STORE:g}"
                           if math.isfinite(rho) else f"not proven: {how}")))
    if name == "settle" and "time" in sec:  # time without settle is refused by transient.claims
        t = stored_above(sec["time"], time_to(rho, tol, beta))
        ok = t.holds and _near(sec["time"], time_to(claim["rho"], tol, beta), CLOSED_RTOL)
        out.append(Check.of("transient.time", "certified time to the tolerance", ok, sec["time"], t.bound,
                            t.margin, f"stored {digits(sec['time'])} s; ln(rho / tol) / rate = {digits(t.bound)} s"))
    return out


def transient_checks(doc: dict, spec, A_H, H, G, lbar) -> list[Check]:
    """Every check of ``certificates.transient`` (none but an info entry when absent)."""
    sec = doc["certificates"].get("transient")
    if sec is None:
        return [Check.info("transient", "no transient claims", None,
                           "not claimed (a document written before certified transients)")]
    Q = np.asarray(doc["certificates"]["observer"]["Q"], dtype=float)
    c = float(doc["gains"]["c"])
    tol = spec.simulation.tolerance
    checks = [Check.of("transient.tolerance", "the tolerance is simulation.tolerance", sec["tolerance"] == tol,
                       sec["tolerance"], tol, None, f"stored {sec['tolerance']!r}, simulation.tolerance {tol!r}")]
    dep = depths(lbar)
    want = None if dep is None else int(dep.max(initial=0))
    got = sec.get("depth")
    checks.append(Check.of("transient.depth", "the depth is the longest path from the leader", got == want, got, want,
                           None, f"stored {got}, recomputed {want} (None: the followers have a cycle)"))
    more, gam = _string_checks(sec, Q, A_H, H, G, spec.system.S, lbar, c)
    checks.extend(more)
    g = spec.design.string_gain
    if g is not None:
        worst = float(np.max(gam)) if gam is not None and gam.size else math.inf
        checks.append(Check.of("transient.string_objective", "every certified per-link gain meets design.string_gain",
                               bool(worst <= g), worst, g, g - worst,
                               f"worst certified gain {digits(worst)}, design.string_gain {g:g} (each gain is proven "
                               "above; the objective compares the proven numbers)"))
    T = spec.design.settle
    if T is not None:
        got = sec.get("time")
        checks.append(Check.of("transient.settle_objective", "the certified time to the tolerance meets design.settle",
                               got is not None and got <= T, got, T, None if got is None else T - got,
                               f"certified time {digits(got) if got is not None else 'none'} s, design.settle {T:g} s "
                               "(the time is re-derived from the proven rho below)"))
    checks.append(_shape_check(sec))
    top = float(doc["certificates"]["decay"]["error_rate"])
    for name in ("peak", "settle"):
        if name in sec:
            checks.append(_grid_check(name, float(sec[name]["rate"]), top))
            checks.extend(_claim_checks(name, sec[name], sec, Q, A_H, H, G, spec.system.S, lbar, c, tol))
    return checks


def _shape_check(sec) -> Check:
    """Each claim carries what its method needs and nothing else; ``time`` goes with ``settle``."""
    wrong = []
    if ("time" in sec) != ("settle" in sec):
        wrong.append("time and settle must come together")
    if ("peak" in sec) != ("settle" in sec):
        wrong.append("peak and settle must come together")
    for name in ("peak", "settle"):
        claim = sec.get(name)
        if claim is None:
            continue
        if claim["method"] == "dissipation" and ("kappa" in claim or "classes" not in claim):
            wrong.append(f"{name}: a dissipation claim has classes and no kappa")
        if claim["method"] == "lyapunov" and ("classes" in claim or "kappa" not in claim):
            wrong.append(f"{name}: a lyapunov claim has a kappa and no classes")
    return Check.of("transient.claims", "the transient claims are complete", not wrong, None, None, None,
                    "; ".join(wrong) or "peak, settle and time together, each with its method's numbers")


def _grid_check(name: str, rate: float, top: float) -> Check:
    """The claim's rate is one of the design's grid, ``j / GRID`` of the error dynamics' certified
    rate (a rate the proof accepts is sound either way; another one is not the design's)."""
    j = rate / top * RATE_GRID if top > 0 else math.nan
    ok = math.isfinite(j) and 1 <= round(j) < RATE_GRID and abs(j - round(j)) <= 1e-9 * RATE_GRID
    return Check.of(f"transient.{name}.rate", "the claim's rate is on the design's grid", ok, rate, top, None,
                    f"rate {digits(rate)} = {j:.6g} / {RATE_GRID} of the certified error rate {digits(top)}")
