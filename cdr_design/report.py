"""The margin report printed by ``cdr-design`` (the same numbers go to ``margins``)."""

from __future__ import annotations

from cdr_design.certify.evidence import tally
from cdr_design.pipeline import Design
from cdr_design.spec import Mode

__all__ = ["format_report", "short_list", "summary"]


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


def format_report(d: Design) -> str:
    """A plain-text margin report for a certified design."""
    m = d.margins()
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
    lines += [
        "",
        f"Feedback K ({d.feedback.source})",
        _row("spectral abscissa of A - BK", f"{m['A_minus_BK_abscissa']:.6g}"),
        _row("||K||, ||F||", f"{m['norm_K']:.6g}, {m['norm_F']:.6g}"),
        _row("||G_x||, ||G_w||", f"{m['norm_G_x']:.6g}, {m['norm_G_w']:.6g}"),
        "",
        "Coupling",
    ]
    if d.mode is Mode.LEADER_FOLLOWER:
        l3 = d.lemma3
        lines += [
            _row("Lemma 3 recipe", l3.recipe.value),
            _row("P = diag(...)", f"diag({short_list(l3.p)})"),
            _row(f"r0 = lambda_min(P Lbar + Lbar' P) ({l3.r0_method})", f"{l3.r0:.3g} (= {l3.r0:.6g})"),
            _row("c_min = 2 p_max / r0", f"{l3.c_min:.3g} (= {l3.c_min:.6g})"),
        ]
        if "spectral_c_bound" in m:
            lines.append(_row(f"1 / min Re eig(Lbar) (spectral bound, certified by {m['spectral_bound_method']}; info)", f"{m['spectral_c_bound']:.6g}"))
        for t in d.lemma3_tried:
            if t is not l3:
                lines.append(_row(f"  rejected: {t.recipe.value} recipe", f"r0 = {t.r0:.6g} (not > 0)"))
    if d.spectrum is not None:
        which = "Lbar" if d.mode is Mode.LEADER_FOLLOWER else "L"
        lines.append(_row(f"least real part of eig({which}) ({d.spectrum.method})",
                          f"{d.spectrum.least_real_part:.6g}"))
    if d.mode is Mode.LEADERLESS:
        lines.append(_row("c_min = 1 / alpha", f"{d.c_min:.6g}"))
    if d.c is not None:
        lines.append(_row("c, c / c_min", f"{d.c:.6g}, {d.c / d.c_min:.6g}"))
    if d.c0 is not None:
        lines.append(_row("c0 (initial c_ij; fully distributed)", f"{d.c0:.6g}"))
        if "ideal_gain_1_over_alpha" in m:
            lines.append(_row("1 / alpha (what the c_ij need not know)", f"{m['ideal_gain_1_over_alpha']:.6g}"))
    if d.error_abscissa is not None:
        exact = "exact" if m["error_abscissa_exact"] else "over the eigenvalues nearest 0"
        lines.append(_row(f"error-dynamics spectral abscissa ({exact})", f"{d.error_abscissa:.6g}"))
    if d.notes:
        lines += ["", "Notes"] + [f"  - {note}" for note in d.notes]
    if d.certificate is not None:
        lines += ["", f"Certificate re-check: {summary(d.certificate.checks)}"]
    return "\n".join(lines)

