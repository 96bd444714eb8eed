"""The margin report printed by ``cdr-design`` (the same numbers go to ``margins``)."""

from __future__ import annotations

from cdr_design.certify.evidence import tally
from cdr_design.pipeline import Design
from cdr_design.spec import Mode

__all__ = ["format_report", "format_proofs", "short_list", "summary"]


def short_list(values, digits: int = 6, most: int = 8) -> str:
    """``0.25, 0.142857, ...`` with at most ``most`` entries shown."""
    vals = [f"{v:.{digits}g}" for v in list(values)[:most]]
    extra = len(values) - most
    return ", ".join(vals) + (f", ... ({len(values)} in all)" if extra > 0 else "")


def summary(checks) -> str:
    """``41 checks: 38 hold, 1 skipped, 2 informational`` (:func:`evidence.tally`)."""
    return f"{len(checks)} checks: {tally(checks)}"


def _row(label: str, value: str) -> str:
    return f"  {label:<44} {value}"


def _g(x, digits: int = 6) -> str:
    return "-" if x is None else f"{x:.{digits}g}"


def _coupling_lines(d: Design, m: dict) -> list[str]:
    cr = d.coupling
    lines = [f"Coupling (design.coupling {cr.requested.value}; c certified by the {cr.route.value} route)"]
    if d.mode is Mode.LEADER_FOLLOWER:
        l3 = d.lemma3
        lines += [
            _row("Lemma 3 recipe", l3.recipe.value),
            _row("P = diag(...)", f"diag({short_list(l3.p)})"),
            _row(f"r0 = lambda_min(P Lbar + Lbar' P) ({l3.r0_method})", f"{l3.r0:.3g} (= {l3.r0:.6g})"),
            _row("c_min = 2 p_max / r0", f"{l3.c_min:.3g} (= {l3.c_min:.6g})"),
        ]
        for t in d.lemma3_tried:
            if t is not l3:
                lines.append(_row(f"  rejected: {t.recipe.value} recipe", f"r0 = {t.r0:.6g} (not > 0)"))
    if d.spectrum is not None:
        which = "Lbar" if d.mode is Mode.LEADER_FOLLOWER else "L"
        lines.append(_row(f"least real part of eig({which}) ({d.spectrum.method})",
                          f"{d.spectrum.least_real_part:.6g}"))
    for e in cr.evidence:
        state = "claimed" if e.route in cr.claims else ("holds" if e.holds else "does not hold")
        if not e.available:
            state = "not available"
        lines.append(_row(f"{e.route.value} route: {state}", ""))
        lines.append(f"         {e.detail}")
    if cr.fastest is not None:
        lines.append(_row("c: fastest, searched over", f"[{cr.fastest.lo:.4g}, {cr.fastest.hi:.4g}]"))
    lines.append(_row("c", f"{d.c:.6g}"))
    decay = d.decay
    lines.append(_row("certified decay rate: error dynamics", f"{decay['error_rate']:.6g} ({decay['error_route']})"))
    lines.append(_row("certified decay rate: A - BK", f"{decay['feedback_rate']:.6g}"))
    req = "" if decay["required"] is None else f" (design.decay_rate {decay['required']:g})"
    lines.append(_row("certified decay rate of every disagreement", f"{decay['rate']:.6g}{req}"))
    if d.spec.design.gain_bound is not None:
        lines.append(_row("||G||_2 (design.gain_bound)", f"{d.observer.norm_G:.6g} (<= {d.spec.design.gain_bound:g})"))
    if d.conservatism is not None:
        lines += ["", "Conservatism: every bound on c for this G (decay rates are numeric, 1/s)",
                  f"  {'bound':<58} {'c_min':>10} {'c / c_min':>10} {'rate at 1.1 c_min':>18}"]
        for r in d.conservatism.rows:
            label = r.label + (" [grid]" if r.kind == "grid" else "")
            note = f"  ({r.note})" if r.note else ""
            ratio = _g(d.c / r.c_min, 4) if r.c_min else "-"
            lines.append(f"  {label:<58} {_g(r.c_min):>10} {ratio:>10} {_g(r.rate_at_default):>18}{note}")
        cons = d.conservatism
        lines.append("  [grid]: the least c of a log grid above which every grid point has Hurwitz error "
                     "dynamics; a grid result, not a certificate")
        ratio = _g(d.c / cons.c_min) if cons.c_min else "-"
        lines.append(f"  chosen: c = {d.c:.6g}, certified by the {cr.route.value} route (c / its c_min = {ratio}); "
                     f"rate at c {_g(cons.rate_at_c)} numeric, {cons.certified_rate:.6g} certified")
    return lines


def format_proofs(report) -> str:
    """The exact proofs, one row each: ``proven``, ``refuted`` or ``not proven``, and why."""
    lines = ["Exact proofs (rational arithmetic, python-flint: the gains as written, the system as written)"]
    for p in report.proofs:
        lines.append(f"  {p.outcome.value:<11} {p.name}")
        lines.append(f"              {p.detail}")
    lines.append(f"  {report.summary()}")
    return "\n".join(lines)


def format_report(d: Design) -> str:
    """A plain-text margin report for a certified design."""
    m = d.margins
    spec = d.spec
    lines = [
        f"cdr-design: {spec.name} ({d.mode.value}, N = {spec.graph.N}, n = {spec.system.n}, "
        f"m = {spec.system.m}, s = {spec.system.s})",
        "",
        "Assumptions",
    ]
    for a in d.assumptions:
        lines.append(_row(f"{'holds' if a.holds else 'FAILS'}  {a.key}: {a.title}", ""))
        lines.append(f"         {a.detail}")
    ob = d.observer
    lines += [
        "",
        f"Observer LMI (4), {ob.method} via {ob.solver} (status '{ob.status}', re-checked in numpy)",
        _row("lambda_min(Q)", f"{m['Q_min_eig']:.6g}"),
        _row("lambda_max(Q A_H + A_H' Q - 2 H'H)", f"{m['lmi_max_eig']:.6g}"),
        _row("cond(Q)", f"{m['Q_cond']:.6g}"),
        _row("certified decay rate -lmax(M) / lmax(Q)", f"{m['decay_rate']:.6g}"),
        _row("spectral abscissa of A_H - G H", f"{m['unit_observer_abscissa']:.6g}"),
    ]
    if d.riccati is not None:
        lines.append(_row("Riccati cross-check (M3): lambda_max(M)", f"{m['riccati_lmi_max_eig']:.6g}"))
    elif ob.method == "riccati":
        lines.append(_row("LMI cross-check", "not run (the Riccati route's Q is certified on its own)"))
    if d.observer_route is not None:
        choice = d.observer_route
        lines.append(_row(f"route (design.observer {choice.requested.value})",
                          f"{ob.method}: {choice.reason}" + ("; fell back to the LMI" if d.observer_fallback else "")))
    lines += [
        "",
        f"Feedback K ({d.feedback.source})",
        _row("spectral abscissa of A - BK", f"{m['A_minus_BK_abscissa']:.6g}"),
        _row("||K||, ||F||", f"{m['norm_K']:.6g}, {m['norm_F']:.6g}"),
        _row("||G_x||, ||G_w||", f"{m['norm_G_x']:.6g}, {m['norm_G_w']:.6g}"),
        "",
    ]
    if d.coupling is not None:
        lines += _coupling_lines(d, m)
    else:
        lines.append("Coupling")
    if d.c0 is not None:
        lines.append(_row("c0 (initial c_ij; fully distributed)", f"{d.c0:.6g}"))
        if "ideal_gain_1_over_alpha" in m:
            lines.append(_row("1 / alpha (what the c_ij need not know)", f"{m['ideal_gain_1_over_alpha']:.6g}"))
    if d.notes:
        lines += ["", "Notes"] + [f"  - {note}" for note in d.notes]
    if d.certificate is not None:
        lines += ["", f"Certificate re-check: {summary(d.certificate.checks)}"]
    return "\n".join(lines)

