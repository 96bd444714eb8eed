"""The margin report printed by ``cdr-design`` (the same numbers go to ``margins``).

:func:`format_summary` is the default: one line per part of the design (assumptions,
observer, feedback, coupling, decay, conservatism, warnings, re-check).
:func:`format_report` is every table (``cdr-design --verbose``); :func:`format_html` the
summary as an HTML table (``Design._repr_html_``); :func:`headline` one line
(``repr(design)``).  A design is a :class:`cdr_design.pipeline.Design`; this module reads
its attributes and does not import it (the Design imports this module).
"""

from __future__ import annotations

import html

import numpy as np

from cdr_design.certify.evidence import tally
from cdr_design.spec import Coupling, Mode

__all__ = ["format_report", "format_summary", "format_html", "headline", "summary_rows", "report_json", "format_proofs",
           "short_list", "summary", "transient_rows"]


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


def _coupling_lines(d, m: dict) -> list[str]:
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
            label = r.label + (" [grid]" if r.kind == "grid" else "")  # a grid threshold, labelled as one
            note = f"  ({r.note})" if r.note else ""
            ratio = _g(d.c / r.c_min, 4) if r.c_min and r.kind != "grid" else "-"  # a grid threshold is no c_min
            lines.append(f"  {label:<58} {_g(r.c_min):>10} {ratio:>10} {_g(r.rate_at_default):>18}{note}")
        cons = d.conservatism
        lines.append("  [grid]: the least c of a log grid above which every grid point has Hurwitz error "
                     "dynamics; a grid result, not a certificate")
        ratio = (f"c / its c_min = {_g(d.c / cons.c_min)}" if cons.c_min else
                 "a rate at c, no certified minimum")
        lines.append(f"  chosen: c = {d.c:.6g}, certified by the {cr.route.value} route ({ratio}); "
                     f"rate at c {_g(cons.rate_at_c)} numeric, {cons.certified_rate:.6g} certified")
    return lines


def _big(x) -> str:
    from cdr_design.rules.transient import ASTRONOMICAL

    return "-" if x is None else f"{x:.3g}" + (" (astronomically large)" if x > ASTRONOMICAL else "")


def transient_rows(d) -> list[tuple[str, str]]:
    """The transient and string lines (leader-follower, docs/maths.md M21)."""
    p = d.performance
    if p is None:
        return []
    depth = f"depth {p.depth}" if p.depth is not None else "the followers have a cycle (no depth)"
    num = (f"numeric peak {p.numeric_peak:.3g} at t = {p.numeric_peak_time:.3g} s" if p.numeric_peak is not None
           else "numeric peak not computed (network too large)")
    if p.peak is None:
        trans = f"not certified: {p.why}; {num}; {depth}"
    else:
        trans = (f"||e(t)|| <= {_big(p.peak.rho)} exp(-{p.peak.rate:.3g} t) ||e(0)|| certified; tolerance "
                 f"{p.settle.tolerance:g} certified by t = {p.settle.time:.3g} s (rho {_big(p.settle.rho)} at "
                 f"{p.settle.rate:.3g} 1/s); {num}; {depth}")
    s = p.string
    missing = ~np.isfinite(s.gammas)
    if s.gammas.size and missing.all():
        string = "no per-link gain certified"
    elif s.gammas.size:
        j = int(np.argmax(np.where(missing, -np.inf, s.gammas)))
        numeric = "" if not np.isfinite(s.numeric[j]) else f", numeric {s.numeric[j]:.4g}"
        floor = "; every gain >= 1 (S has imaginary-axis eigenvalues)" if s.floor else ""
        amp = (f"; along the network <= {_big(s.amplification)}" if s.amplification is not None
               else f"; along the network not certified ({s.why})")
        unproven = (f"; {int(missing.sum())} of {s.ks.size} classes not certified (from k = "
                    f"{s.ks[missing][0]:.4g})" if missing.any() else "")
        string = (f"worst certified per-link gain {s.gammas[j]:.4g} (k = {s.ks[j]:.4g}{numeric}; "
                  f"{s.ks.size} class{'es' if s.ks.size != 1 else ''}){unproven}{floor}{amp}")
    else:
        string = "no followers"
    return [("transient", trans), ("string", string)]


def format_proofs(report) -> str:
    """The exact proofs, one row each: ``proven``, ``refuted`` or ``not proven``, and why."""
    lines = ["Exact proofs (rational arithmetic, python-flint: the gains as written, the system as written)"]
    for p in report.proofs:
        lines.append(f"  {p.outcome.value:<11} {p.name}")
        lines.append(f"              {p.detail}")
    lines.append(f"  {report.summary()}")
    return "\n".join(lines)


def format_report(d) -> str:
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
        _row("V = e'Qe decays at -lmax(M) / lmax(Q)", f"{m['lyapunov_rate']:.6g} (Lyapunov rate)"),
        _row("certified observer-error decay rate", f"{m['observer_rate']:.6g} (of ||e||: half of it, "
                                                    "less rounding)"),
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
    if d.performance is not None:
        lines += ["", "Transient and string gains (docs/maths.md, M21; numeric values labelled)"]
        lines += [f"  {part}: {text}" for part, text in transient_rows(d)]
        s = d.performance.string
        for j in range(min(s.ks.size, 8)):
            num = "-" if not np.isfinite(s.numeric[j]) else f"{s.numeric[j]:.5g}"
            lines.append(_row(f"  in-degree {s.ks[j] / d.c:.4g} ({int(s.counts[j])} followers), k = {s.ks[j]:.4g}",
                              f"gamma <= {s.gammas[j]:.5g} certified, {num} numeric"))
    if d.c0 is not None:
        lines.append(_row("c0 (initial c_ij; fully distributed)", f"{d.c0:.6g}"))
        if "ideal_gain_1_over_alpha" in m:
            lines.append(_row("1 / alpha (what the c_ij need not know)", f"{m['ideal_gain_1_over_alpha']:.6g}"))
    if d.notes:  # the warnings are among them
        lines += ["", "Notes"] + [f"  - {note}" for note in d.notes]
    if d.certificate is not None:
        lines += ["", f"Certificate re-check: {summary(d.certificate.checks)}"]
    return "\n".join(lines)



# ------------------------------------------------------------------ the summary


def _routes(d) -> str:
    cr = d.coupling
    others = [r.value for r in cr.claims if r is not cr.route]
    return f"certified by the {cr.route.value} route" + (f" (also {', '.join(others)})" if others else "")


def _bounds(d) -> str:
    """The conservatism table in one line: each certified c_min, and the grid threshold labelled."""
    parts = []
    for r in d.conservatism.rows:
        if r.c_min is None:
            continue
        if r.kind == "grid":
            parts.append(f"exact: no certified minimum (grid threshold {r.c_min:.3g}, not a certificate)")
        elif r.route is Coupling.LEMMA3 and d.mode is Mode.LEADER_FOLLOWER:
            if r.note == "chosen recipe":
                parts.insert(0, f"lemma3 {r.c_min:.3g} ({r.label.split(',')[1].split(':')[0].strip()})")
        else:
            parts.append(f"{r.route.value} {r.c_min:.3g}")
    return "c_min " + "; ".join(parts) if parts else "no bound on c available"


def summary_rows(d) -> list[tuple[str, str]]:
    """``(part, one line)`` for each part of the design: the summary's rows."""
    m, ob = d.margins, d.observer
    rows = [("assumptions", ", ".join(a.key for a in d.assumptions) + (" hold" if all(a.holds for a in d.assumptions)
                                                                       else " (not all hold)")),
            ("observer", f"{ob.method} via {ob.solver}, re-checked: cond(Q) {ob.cond:.3g}, ||G||_2 {ob.norm_G:.3g}; "
                         f"observer error decays at >= {ob.rate:.3g} 1/s (V = e'Qe at {ob.lyapunov_rate:.3g})"),
            ("feedback", f"K {d.feedback.source}; A - BK abscissa {m['A_minus_BK_abscissa']:.3g}")]
    if d.coupling is not None:
        decay = d.decay
        req = "" if decay["required"] is None else f" (design.decay_rate {decay['required']:g})"
        rows += [("coupling", f"c = {d.c:.6g}, {_routes(d)}"),
                 ("decay", f"error dynamics {decay['error_rate']:.3g} 1/s ({decay['error_route']}), A - BK "
                           f"{decay['feedback_rate']:.3g}; every disagreement >= {decay['rate']:.3g} 1/s{req}")]
        if d.conservatism is not None:
            rows.append(("conservatism", _bounds(d)))
        rows += transient_rows(d)
    if d.c0 is not None:
        rows.append(("coupling", f"adaptive, c_ij(0) = c0 = {d.c0:.6g} (fully distributed)"))
    rows += [("warning", w.removeprefix("warning: ")) for w in d.warnings]
    if d.certificate is not None:
        rows.append(("re-check", tally(d.certificate.checks) + " (the verifier's own judge, no solver)"))
    return rows


def headline(d) -> str:
    """One line: the problem, c and its route, the certified decay, the re-check."""
    spec = d.spec
    parts = [f"{spec.name}: {d.mode.value}, N = {spec.graph.N}"]
    if d.coupling is not None:
        parts.append(f"c = {d.c:.6g} ({d.route.value} route)")
        parts.append(f"every disagreement decays at >= {d.decay['rate']:.3g} 1/s")
    elif d.c0 is not None:
        parts.append(f"adaptive, c0 = {d.c0:.6g}")
    if d.certificate is not None:
        parts.append(tally(d.certificate.checks))
    return "; ".join(parts)


def format_summary(d) -> str:
    """The default report: a title line and one line per part (:func:`summary_rows`)."""
    spec = d.spec
    lines = [f"cdr-design: {spec.name} ({d.mode.value}, N = {spec.graph.N}, n = {spec.system.n}, "
             f"m = {spec.system.m}, s = {spec.system.s})"]
    lines += [f"  {part:<13} {text}" for part, text in summary_rows(d)]
    return "\n".join(lines)


def format_html(d) -> str:
    """The summary as an HTML table (a notebook's rich display of a Design)."""
    esc = html.escape
    body = "".join(f"<tr><th style='text-align:left'>{esc(part)}</th><td style='text-align:left'>{esc(text)}</td></tr>"
                   for part, text in summary_rows(d))
    spec = d.spec
    title = (f"{esc(spec.name)}: {esc(d.mode.value)}, N = {spec.graph.N}, n = {spec.system.n}, "
             f"m = {spec.system.m}, s = {spec.system.s}")
    return f"<table><caption style='text-align:left'><b>Design</b> {title}</caption>{body}</table>"


def report_json(d, proof_note: str | None = None, output=None) -> dict:
    """The report as JSON (``cdr-design --json``): the summary's parts, the margin report's
    numbers, the assumptions, the warnings and every check of the re-check."""
    from cdr_design.gains.format import json_safe

    spec = d.spec
    out = {
        "name": spec.name, "mode": d.mode.value, "N": spec.graph.N, "n": spec.system.n, "m": spec.system.m,
        "s": spec.system.s,
        "summary": dict((part, text) for part, text in summary_rows(d) if part != "warning"),
        "assumptions": [a.to_json() for a in d.assumptions],
        "margins": d.margins,
        "warnings": list(d.warnings),
        "notes": list(d.notes),
        "certificate": None if d.certificate is None else {
            "ok": d.certificate.ok, "tally": tally(d.certificate.checks),
            "checks": [c.to_json() for c in d.certificate.checks]},
    }
    if proof_note is not None:
        out["exact_proof"] = proof_note
    if output is not None:
        out["output"] = str(output)
    return json_safe(out)
