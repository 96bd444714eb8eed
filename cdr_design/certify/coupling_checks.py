"""Re-check a cdr-gains/2 document's coupling claims, decay rate and gain bound (docs/maths.md, M12).

Every claimed route is judged on its own, from the embedded spec and the stored
gains, never trusting another route: a claim that does not hold fails even when
another route would certify c.

* ``lemma3``: its c_min is ``certificates.graph``'s (re-checked there) and c beats it.
* ``spectral``: the verifier re-derives the certified lower bound on min Re(lambda)
  (:mod:`cdr_design.synthesis.spectrum`) and demands that it is at least the stored one
  (which the design stores a little lower, ``rules.spectral_lower_stored``), then
  ``c lower > 1`` beyond rounding.
* ``exact``: the verifier re-derives the certified eigenvalue enclosure and proves,
  by the robust Lyapunov test of :mod:`cdr_design.synthesis.exact`, that every block
  ``A_H - c lambda G H`` has abscissa ``<= -rate`` over it, at the stored rate.
* the route is the requested one, or (``auto``) the one :func:`routes.auto_route` names,
  and under ``auto`` a route left out must not certify c here;
  ``gains.c`` is what ``design.c`` gives (a number, 1.1 x the route's c_min, or the
  fastest c, whose numeric rate must reach a fresh search's best numeric rate on the
  stored interval, once that interval is shown to be the grid's: numeric with numeric,
  ``rules.fastest_reached``; its certified rate is the exact claim's, proven on its own).
* ``decay``: the error rate is the best claim's, the feedback rate is proven from the
  stored K by a Lyapunov matrix of A - BK + r I, and the rate meets ``design.decay_rate``.
"""

from __future__ import annotations

import numpy as np

from cdr_design.certify.evidence import Check
from cdr_design.synthesis.coupling import DEFAULT_C_FACTOR, c_rtol, default_c
from cdr_design.synthesis.enclosure import follower_enclosure, laplacian_enclosure
from cdr_design.synthesis.observer import lmi_matrix
from cdr_design.synthesis.exact import certified_rate, feedback_rate_holds, rate_estimate
from cdr_design.synthesis.fastest import fastest_c, grid_threshold
from cdr_design.synthesis.routes import auto_route, spectral_evidence
from cdr_design.rules import (EPS, FASTEST_RTOL, SPECTRAL_STORE_RTOL, coupling, digits, fastest_reached, gain_norm,
                              lmi_rate, reproduced, stored_rate)
from cdr_design.spec import Coupling, Mode

__all__ = ["coupling_checks", "gain_checks", "observer_rate_checks"]


def observer_rate_checks(doc: dict, Q: np.ndarray, A_H: np.ndarray, H: np.ndarray, beta: float) -> list[Check]:
    """``certificates.observer``: decay_target is the spec's beta, and the stored rate is proven by Q."""
    ob = doc["certificates"]["observer"]
    target = float(ob["decay_target"])
    checks = [Check.of("observer.decay_target", "certificates.observer.decay_target is design.decay_rate",
                       target == beta, target, beta, None,
                       f"stored {target!r}, design.decay_rate {beta!r} (0 when not set)")]
    proven = lmi_rate(Q, lmi_matrix(Q, A_H, H, beta), beta)
    stored = float(ob["rate"])
    v = stored_rate(stored, proven)
    near = reproduced(stored, proven.value, max(1.0, abs(proven.value)))
    checks.append(Check.of("observer.rate_reproduced", "certificates.observer.rate is the design's number",
                           near.holds, stored, proven.value, near.margin,
                           f"stored {digits(stored)}, proven {digits(proven.value)} (a lower rate is sound but "
                           "not what the design certifies)"))
    checks.append(Check.of("observer.rate", "certificates.observer.rate proven by Q", v.holds, stored, proven.value,
                           v.margin, f"stored rate {digits(stored)}; Q proves every error mode with c Re(lambda) >= 1 "
                                     f"decays at least at {digits(proven.value)} (beta + -lambda_max(M_beta) / "
                                     "(2 lambda_max(Q)), less rounding)"))
    return checks


def gain_checks(doc: dict, spec, G: np.ndarray) -> list[Check]:
    """``certificates.gain``: the bound is the spec's, ||G||_2 <= g is proven, norm_G reproduced."""
    gain = doc["certificates"]["gain"]
    g = spec.design.gain_bound
    checks = [Check.of("gain.bound", "certificates.gain.bound is design.gain_bound", float(gain["bound"]) == g,
                       gain["bound"], g, None, f"stored {gain['bound']!r}, design.gain_bound {g!r}")]
    v = gain_norm(G, g)
    checks.append(Check.of("gain.norm", "||G||_2 <= design.gain_bound", v.holds, v.value, v.bound, v.margin,
                           f"||G||_2 = {v.value:.6g} (with its rounding) against g = {g:g}"))
    r = reproduced(float(gain["norm_G"]), float(np.linalg.norm(G, 2)))
    checks.append(Check.of("gain.norm_G", "certificates.gain.norm_G reproduced", r.holds, gain["norm_G"],
                           None, r.margin, f"stored {gain['norm_G']!r}, recomputed {np.linalg.norm(G, 2):.9g}"))
    return checks


def _c_check(c: float, c_min: float, mode: Mode, route: Coupling, what: str) -> Check:
    required = c_rtol(mode, route)
    v = coupling(c, c_min, required)
    return Check.of(f"coupling.{route.value}.c", f"{route.value} route: c > c_min = {what}", v.holds, v.value,
                    required, v.margin, f"c = {digits(c)}, c_min = {digits(c_min)}, c / c_min - 1 = {v.value:.3e} "
                                        f"(must exceed {required:.2g})")


def _lemma3_claim(claim, c, mode, lemma3_c_min, stored_graph_c_min) -> list[Check]:
    if lemma3_c_min is None:
        return [Check.of("coupling.lemma3", "lemma3 claim", False, None, None, None,
                         "claimed, but Lemma 3 / Theorem 4 gives no c_min on this graph")]
    stored = float(claim["c_min"])
    same = stored == float(stored_graph_c_min)
    what = "2 p_max / r0" if mode is Mode.LEADER_FOLLOWER else "1 / alpha"
    return [Check.of("coupling.lemma3.c_min", "coupling claim lemma3: c_min is certificates.graph.c_min", same,
                     stored, stored_graph_c_min, None, f"stored {stored!r}, certificates.graph.c_min "
                                                       f"{stored_graph_c_min!r}"),
            _c_check(c, lemma3_c_min, mode, Coupling.LEMMA3, what)]


def _spectral_claim(claim, c, mode, bound) -> list[Check]:
    stored = float(claim["lower"])
    if not bound.certified:
        return [Check.of("coupling.spectral.lower", "coupling claim spectral: min Re(lambda) >= lower", False,
                         stored, None, None, f"the bound could not be certified here: {bound.why}")]
    checks = [Check.of("coupling.spectral.lower", "coupling claim spectral: min Re(lambda) >= lower",
                       bool(0 < stored <= bound.lower), stored, bound.lower, bound.lower - stored,
                       f"stored lower {digits(stored)}; re-derived certified bound {digits(bound.lower)} ({bound.method})")]
    # The design stores the certified bound times (1 - SPECTRAL_STORE_RTOL): a stored bound far lower is
    # sound but not the design's number.
    near = stored >= bound.lower * (1.0 - 10.0 * SPECTRAL_STORE_RTOL)
    checks.append(Check.of("coupling.spectral.reproduced", "coupling claim spectral: lower reproduced", near,
                           stored, bound.lower, None, f"stored {digits(stored)}, re-derived {digits(bound.lower)} "
                                                      f"(the design stores it {SPECTRAL_STORE_RTOL:g} lower)"))
    c_min = float(claim["c_min"])
    gap = abs(c_min * stored - 1.0)
    checks.append(Check.of("coupling.spectral.c_min", "coupling claim spectral: c_min = 1 / lower", gap <= 4.0 * EPS,
                           c_min, 1.0 / stored, None, f"c_min x lower - 1 = {gap:.2e}"))
    same = (claim["components"], claim["largest"]) == (bound.components, bound.largest)
    checks.append(Check.of("coupling.spectral.components", "coupling claim spectral: strong components reproduced",
                           same, None, None, None, f"stored {claim['components']} components, largest "
                                                   f"{claim['largest']}; re-derived {bound.components}, largest "
                                                   f"{bound.largest} ({bound.method})"))
    checks.append(_c_check(c, 1.0 / stored, mode, Coupling.SPECTRAL, "1 / lower"))
    return checks


def _enclosure(mode, matrix):
    return follower_enclosure(matrix) if mode is Mode.LEADER_FOLLOWER else laplacian_enclosure(matrix)


def _exact_claim(claim, c, mode, A_H, H, G, enc) -> list[Check]:
    rate = float(claim["rate"])
    if not enc.certified:
        return [Check.of("coupling.exact", "coupling claim exact", False, rate, None, None,
                         f"the eigenvalue enclosure could not be certified here: {enc.why}")]
    cert = certified_rate(A_H, G, H, c, enc, target=rate)
    checks = [Check.of("coupling.exact.rate", "coupling claim exact: every block has abscissa <= -rate",
                       bool(cert.certified and rate > 0), rate, None, None,
                       f"rate {digits(rate)} over {cert.discs} certified discs ({enc.method}): "
                       + ("proven by the robust Lyapunov test" if cert.certified else f"NOT proven: {cert.why}"))]
    same = (claim["components"], claim["largest"]) == (enc.components, enc.largest)
    checks.append(Check.of("coupling.exact.components", "coupling claim exact: strong components reproduced", same,
                           None, None, None, f"stored {claim['components']} components, largest {claim['largest']}; "
                                             f"re-derived {enc.components}, largest {enc.largest} ({enc.method})"))
    r = reproduced(float(claim["abscissa"]), cert.abscissa, max(1.0, abs(cert.abscissa)))
    checks.append(Check.of("coupling.exact.abscissa", "coupling claim exact: numeric abscissa reproduced", r.holds,
                           claim["abscissa"], cert.abscissa, r.margin,
                           f"stored {digits(float(claim['abscissa']))}, recomputed {digits(cert.abscissa)}"))
    return checks


def _unclaimed_checks(claims, c, mode, lower, lemma3_c_min, A_H, H, G, enc) -> list[Check]:
    """``auto`` claims every route that certifies c: a route left out must not certify it here."""
    checks = []
    for route in (Coupling.LEMMA3, Coupling.SPECTRAL, Coupling.EXACT):
        if route.value in claims:
            continue
        if route is Coupling.LEMMA3:
            holds = lemma3_c_min is not None and coupling(c, lemma3_c_min, c_rtol(mode, route)).holds
        elif route is Coupling.SPECTRAL:
            holds = lower is not None and coupling(c, 1.0 / lower, c_rtol(mode, route)).holds
        else:
            holds = enc.certified and certified_rate(A_H, G, H, c, enc).certified
        checks.append(Check.of(f"coupling.unclaimed.{route.value}", f"auto: the {route.value} route, not claimed, "
                               "does not certify c", not holds, None, None, None,
                               f"the {route.value} route {'certifies' if holds else 'does not certify'} "
                               f"c = {digits(c)} here; design.coupling auto claims every route that does"))
    return checks


def _default_c_checks(doc, spec, c, lower, lemma3_c_min, A_H, H, G, enc) -> list[Check]:
    """``gains.c`` is what ``design.c`` gives."""
    d = spec.design
    claims = doc["certificates"]["coupling"]["claims"]
    if d.c_value is not None:
        return [Check.of("gains.c", "gains.c is design.c", c == d.c_value, c, d.c_value, None,
                         f"gains.c = {c!r}, design.c = {d.c_value!r}")]
    sp_c_min = 1.0 / lower if lower is not None else None
    mins = [m for m in (sp_c_min, lemma3_c_min) if m is not None]
    grid = None
    # the grid threshold only matters to 'fastest' and to the exact route's default c: 25
    # eigenvalue problems of order n + s per centre, 0.15 s at n + s = 96, not spent otherwise
    if enc.certified and mins and (d.fastest or d.coupling is Coupling.EXACT):
        grid = grid_threshold(A_H, G, H, enc.centers, min(mins))
    if d.fastest:
        fast = doc["certificates"]["coupling"].get("fastest")
        if fast is None or "exact" not in claims or grid is None:
            return [Check.of("gains.c", "gains.c is the fastest c", False, c, None, None,
                             "design.c is 'fastest' but the document has no fastest search with an exact claim"
                             if grid is not None else "no certified spectrum to search on here")]
        if not np.isfinite(grid.threshold):
            return [Check.of("gains.c", "gains.c is the fastest c (design.c: fastest)", False, c, None, None,
                             f"the grid has no threshold here, so there is nothing to search: {grid.why or grid.label}")]
        step = (grid.hi / grid.lo) ** (1.0 / max(1, grid.points - 1))

        def near(stored, grid_c):  # a grid point whose verdict is within rounding may flip on another machine
            return any(reproduced(float(stored), grid_c * f, grid_c * f).holds for f in (1.0, step, 1.0 / step))

        lo_ok, hi_ok = near(fast["lo"], grid.threshold), near(fast["hi"], grid.top)
        searched = Check.of("coupling.fastest.bounds", "coupling.fastest search bounds reproduced",
                            lo_ok and hi_ok, None, None, None,
                            f"stored [{fast['lo']!r}, {fast['hi']!r}], re-derived [{grid.threshold!r}, {grid.top!r}] "
                            "(the grid threshold and the top of the search; a neighbouring grid point is accepted)")
        lo, hi = (float(fast["lo"]), float(fast["hi"])) if lo_ok and hi_ok else (grid.threshold, grid.top)
        best_c, best = fastest_c(A_H, G, H, enc.centers, lo, hi)
        # numeric with numeric: the search maximises the numeric rate, so the stored c is judged by the
        # same function; the certified rate (below it by what the enclosure and the Lyapunov test cost)
        # is the exact claim's, proven above
        at_c = rate_estimate(A_H, G, H, c, enc.centers)
        rate = float(claims["exact"]["rate"])
        reached = fastest_reached(at_c, best)
        ok = reached.holds and lo <= c <= hi
        return [Check.of("gains.c", "gains.c is the fastest c (design.c: fastest)", ok, at_c, best, reached.margin,
                         f"numeric rate {digits(at_c)} at the stored c = {digits(c)}; a fresh search over "
                         f"[{lo:.6g}, {hi:.6g}] finds {digits(best)} at c = {digits(best_c)} (the stored c must "
                         f"reach it to {FASTEST_RTOL:g}, rules.fastest_reached); certified at c: {digits(rate)}"),
                Check.of("coupling.fastest.rate", "coupling.fastest.rate is the exact claim's",
                         float(fast["rate"]) == rate, fast["rate"], rate, None,
                         f"stored {fast['rate']!r}, exact claim {rate!r}"), searched]
    requested = d.coupling
    if requested is Coupling.AUTO:
        base, what = (min(mins) if mins else None), "the least certified c_min"
    elif requested is Coupling.EXACT:
        base, what = (grid.threshold if grid is not None else None), "the exact grid threshold"
        if grid is not None:
            # a grid point whose verdict is within rounding may flip on another machine: accept a neighbour
            step = (grid.hi / grid.lo) ** (1.0 / max(1, grid.points - 1))
            alternatives = [grid.threshold * f for f in (1.0, step, 1.0 / step)]
            best = min(alternatives, key=lambda b: abs(c - default_c(b)))
            base = best
    elif requested is Coupling.SPECTRAL:
        base, what = sp_c_min, "the spectral c_min"
    else:
        base, what = lemma3_c_min, "lemma3's c_min"
    if base is None:
        return [Check.of("gains.c", "gains.c is what design.c gives", False, c, None, None,
                         f"design.c omitted and {what} is not available here")]
    want = default_c(base)
    r = reproduced(c, want)
    if (d.string_gain is not None or d.settle is not None) and not r.holds:
        # design.string_gain and design.settle raise an omitted c: it must be at least the default,
        # and its claims meet the objectives (certificates.transient, re-proven there); the search
        # that found the least such c is the design's, not a claim
        ok = c >= want * (1.0 - 4.0 * EPS)
        return [Check.of("gains.c", "gains.c is what design.c gives (raised for design.string_gain or settle)", ok, c,
                         want, c - want, f"gains.c = {c:.9g}, at least {DEFAULT_C_FACTOR} x {what} = {want:.9g}; the "
                                         "transient claims at c are checked against the objectives")]
    return [Check.of("gains.c", "gains.c is what design.c gives", r.holds, c, want, r.margin,
                     f"gains.c = {c:.9g}, {DEFAULT_C_FACTOR} x {what} = {want:.9g} (design.c omitted)")]


def _decay_checks(doc, spec, claims_rates: dict) -> list[Check]:
    decay = doc["certificates"]["decay"]
    sysm = spec.system
    K = np.array(doc["gains"]["K"], dtype=float)
    checks = []
    best_route = max(claims_rates, key=claims_rates.get) if claims_rates else None
    error = float(decay["error_rate"])
    ok = best_route is not None and error == claims_rates[best_route] and decay["error_route"] in claims_rates \
        and claims_rates[decay["error_route"]] == error
    checks.append(Check.of("decay.error_rate", "certificates.decay.error_rate is the best claim's", ok, error,
                           claims_rates.get(best_route), None,
                           f"stored {error!r} ({decay['error_route']}); claims: "
                           + ", ".join(f"{k} {v!r}" for k, v in claims_rates.items())))
    fr = float(decay["feedback_rate"])
    holds = feedback_rate_holds(sysm.A, sysm.B, K, fr)
    checks.append(Check.of("decay.feedback_rate", "certificates.decay.feedback_rate proven: A - BK + r I Hurwitz",
                           holds, fr, None, None,
                           f"a Lyapunov matrix of A - BK + {fr:.6g} I {'proves' if holds else 'does NOT prove'} "
                           "it Hurwitz, beyond the rounding of forming it (rules.robust_lyapunov)"))
    rate = float(decay["rate"])
    checks.append(Check.of("decay.rate", "certificates.decay.rate = min(error_rate, feedback_rate)",
                           rate == min(error, fr), rate, min(error, fr), None,
                           f"stored {rate!r}, min({error!r}, {fr!r})"))
    beta = spec.design.decay_rate
    stored_req = decay["required"]
    checks.append(Check.of("decay.required", "certificates.decay.required is design.decay_rate",
                           stored_req == beta, stored_req, beta, None, f"stored {stored_req!r}, design.decay_rate {beta!r}"))
    if beta is not None:
        checks.append(Check.of("decay.meets", "the certified decay rate exceeds design.decay_rate",
                               bool(rate > beta), rate, beta, rate - beta,
                               f"certified rate {digits(rate)} (error {digits(error)}, feedback {digits(fr)}) "
                               f"against decay_rate {beta:g}"))
    return checks


def coupling_checks(doc: dict, spec, A_H: np.ndarray, H: np.ndarray, G: np.ndarray, matrix,
                    lemma3_c_min: float | None) -> list[Check]:
    """Every claim of ``certificates.coupling`` and ``certificates.decay`` (module docstring)."""
    d = spec.design
    mode = d.mode
    section = doc["certificates"]["coupling"]
    claims = section["claims"]
    c = float(doc["gains"]["c"])
    route = Coupling(section["route"])
    names = [Coupling(k) for k in claims]
    checks = []
    requested = Coupling(section["requested"])
    checks.append(Check.of("coupling.requested", "certificates.coupling.requested is design.coupling",
                           requested is d.coupling, None, None, None,
                           f"stored {requested.value!r}, design.coupling {d.coupling.value!r}"))
    if d.coupling is Coupling.AUTO:
        ok = bool(names) and route is auto_route(names, c_omitted=d.c is None)
        why = (f"route {route.value!r}; claims {[n.value for n in names]}: auto names the least conservative "
               "(exact, spectral, lemma3), or with design.c omitted the one whose c_min set c")
    else:
        ok = names == [d.coupling] and route is d.coupling
        why = f"route {route.value!r}, claims {[n.value for n in names]}; design.coupling {d.coupling.value!r}"
    checks.append(Check.of("coupling.route", "certificates.coupling.route is what design.coupling chooses", ok,
                           None, None, None, why))
    if "fastest" in section and not d.fastest:
        checks.append(Check.of("coupling.fastest", "certificates.coupling.fastest only with design.c: fastest",
                               False, None, None, None, "a fastest search is recorded but design.c is not 'fastest'"))

    enc = _enclosure(mode, matrix)
    # once: every check below judges against it; a stored spectral claim is proven at its value
    stored_lower = float(claims["spectral"]["lower"]) if "spectral" in claims else None
    bound, lower = spectral_evidence(mode, matrix, at=stored_lower)
    rates: dict = {}
    lmi = float(doc["certificates"]["observer"]["rate"])
    if "lemma3" in claims:
        checks.extend(_lemma3_claim(claims["lemma3"], c, mode, lemma3_c_min, doc["certificates"]["graph"]["c_min"]))
        rates["lemma3"] = lmi
    if "spectral" in claims:
        checks.extend(_spectral_claim(claims["spectral"], c, mode, bound))
        rates["spectral"] = lmi
    if "exact" in claims:
        checks.extend(_exact_claim(claims["exact"], c, mode, A_H, H, G, enc))
        rates["exact"] = float(claims["exact"]["rate"])
    if d.coupling is Coupling.AUTO:
        checks.extend(_unclaimed_checks(claims, c, mode, lower, lemma3_c_min, A_H, H, G, enc))
    checks.extend(_default_c_checks(doc, spec, c, lower, lemma3_c_min, A_H, H, G, enc))
    checks.extend(_decay_checks(doc, spec, rates))
    return checks
