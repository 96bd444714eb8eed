"""A design's ``gains.json`` content (format cdr-gains/2), built from the design's evidence.

:func:`design_document` is the one place a document is built; :class:`cdr_design.pipeline.Design`
builds it once (``Design.document()``), the judge (:mod:`cdr_design.certify.checks`)
re-checks it before the design is returned, and ``Design.save`` writes it.
:func:`design_margins` is the margin report's numbers (``margins``, informational).

A design here is anything with the attributes of :class:`cdr_design.pipeline.Design`
(``spec``, ``observer``, ``feedback``, ``coupling``, ...): this module sits below the
pipeline and does not import it.
"""

from __future__ import annotations

import numpy as np

from cdr_design.gains.format import FORMAT, json_safe
from cdr_design.spec import Coupling, Mode, spec_sha256
from cdr_design.versions import versions

__all__ = ["design_document", "design_margins", "coupling_section"]


def design_margins(d) -> dict:
    """The margin report's numbers (also stored under ``margins``)."""
    ob = d.observer
    out = {
        "Q_min_eig": ob.Q_min_eig,
        "Q_max_eig": ob.Q_max_eig,
        "Q_cond": ob.cond,
        "lmi_max_eig": ob.lmi_max_eig,
        "lyapunov_rate": ob.lyapunov_rate,
        "observer_rate": ob.rate,
        "unit_observer_abscissa": ob.unit_abscissa,
        "A_minus_BK_abscissa": d.feedback.abscissa,
        "norm_K": float(np.linalg.norm(d.feedback.K, 2)),
        "norm_F": float(np.linalg.norm(d.spec.system.F, 2)),
        "norm_G": ob.norm_G,
        "norm_G_x": float(np.linalg.norm(ob.G_x, 2)),
        "norm_G_w": float(np.linalg.norm(ob.G_w, 2)),
    }
    if d.observer_route is not None:
        out["observer_route"] = {"requested": d.observer_route.requested.value, "route": ob.method,
                                 "reason": d.observer_route.reason, "solver": ob.solver}
        if d.observer_fallback is not None:
            out["observer_route"]["fallback"] = d.observer_fallback
    if d.riccati is not None:
        out["riccati_lmi_max_eig"] = d.riccati.lmi_max_eig
        out["riccati_lyapunov_rate"] = d.riccati.lyapunov_rate
    elif ob.method == "riccati":
        out["lmi_cross_check"] = ("not run: Q is the Riccati route's (docs/maths.md, M3), certified on its "
                                  "own; the LMI SDP would cost what this route avoids")
    if d.spectrum is not None:
        out["alpha"] = d.spectrum.least_real_part
        out["spectrum_complete"] = d.spectrum.complete
    bound = d.spectral_bound
    if bound is not None:
        if bound.c_bound is not None:
            out["spectral_c_bound"] = bound.c_bound
        out["spectral_bound_method"] = bound.method if bound.certified else f"not certified: {bound.why}"
    if d.lemma3 is not None:
        p = d.lemma3.p
        out.update({"recipe": d.lemma3.recipe.value, "P": p.tolist(), "p_max": float(p.max()),
                    "r0": d.lemma3.r0, "r0_method": d.lemma3.r0_method})
    if d.coupling is not None:
        out.update({"c": d.c, "route": d.route.value, "c_min": d.c_min,
                    "c_over_c_min": d.c / d.c_min if d.c_min else None})
        if d.grid_threshold is not None:
            out["grid_threshold"] = d.grid_threshold
        out["decay"] = d.decay
    if d.warnings:
        out["warnings"] = list(d.warnings)
    if d.c0 is not None:
        out["c0"] = d.c0
        if d.spectrum is not None:
            out["ideal_gain_1_over_alpha"] = 1.0 / d.spectrum.least_real_part
    if d.error_abscissa is not None:
        out["error_abscissa"] = d.error_abscissa
    if d.conservatism is not None:
        out["conservatism"] = d.conservatism.to_json()
    return json_safe(out)


def coupling_section(cr) -> dict:
    """``certificates.coupling``: the route, what was requested, and each claimed certificate."""
    claims: dict = {}
    for route in cr.claims:
        e = cr.of(route)
        if route is Coupling.LEMMA3:
            claims["lemma3"] = {"c_min": e.c_min}
        elif route is Coupling.SPECTRAL:
            b = cr.spectral
            claims["spectral"] = {"lower": cr.spectral_lower, "c_min": e.c_min, "method": b.method,
                                  "components": b.components, "largest": b.largest}
        else:
            ex, enc = cr.exact, cr.enclosure
            claims["exact"] = {"rate": ex.rate, "abscissa": ex.abscissa, "discs": ex.discs,
                               "method": enc.method, "components": enc.components, "largest": enc.largest}
    out = {"route": cr.route.value, "requested": cr.requested.value, "claims": claims}
    if cr.fastest is not None:
        out["fastest"] = {"lo": cr.fastest.lo, "hi": cr.fastest.hi, "rate": cr.exact.rate}
    return out


def _finite(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


def _graph_section(d) -> dict:
    if d.mode is Mode.LEADERLESS:
        return {"kind": "connectivity", "alpha": d.spectrum.least_real_part,
                "c_min": 1.0 / d.spectrum.least_real_part, "method": d.spectrum.method}
    if d.mode is Mode.LEADER_FOLLOWER:
        l3, leader = d.lemma3, d.spec.design.leader
        return {"kind": "lemma3", "P": l3.p.tolist(), "r0": l3.r0, "r0_method": l3.r0_method,
                "c_min": l3.c_min, "recipe": l3.recipe.value,
                "followers": [name for i, name in enumerate(d.spec.graph.agents) if i != leader],
                "tried": [{"recipe": t.recipe.value, "r0": _finite(t.r0), "c_min": _finite(t.c_min),
                           "valid": t.valid, "lambda_min": t.lambda_min} for t in d.lemma3_tried]}
    return {"kind": "adaptive", "c0": d.c0,
            "alpha": d.spectrum.least_real_part if d.spectrum is not None else None}


def _provenance(d) -> dict:
    return {
        "package": "cdr_design",
        "versions": versions(("cdr_design", "numpy", "scipy", "cvxpy", "clarabel", "pyyaml", "typer")),
        "solver": d.observer.solver,
        "solver_status": d.observer.status,
        "observer_method": d.observer.method,
        "sdp_margin_mu": d.observer.target_margin if d.observer.method == "lmi" else None,
        "spec_sha256": spec_sha256(d.spec),
        "source": d.spec.source,
    }


def transient_section(d) -> dict:
    """``certificates.transient``: the certified transient bounds and string gains (M21)."""
    from cdr_design.synthesis.performance import claim_json
    from cdr_design.synthesis.graph import follower_block, laplacian
    from cdr_design.synthesis.transient import follower_classes

    p = d.performance
    lbar, _ = follower_block(laplacian(d.spec.graph.adjacency()), d.spec.design.leader)
    s = p.string
    classes, _, counts = follower_classes(lbar)
    rows = [{"in_degree": float(classes[j]), "k": float(s.ks[j]), "agents": int(counts[j]),
             "gamma": _finite(s.gammas[j]), "numeric": _finite(s.numeric[j])} for j in range(classes.size)]
    out = {"tolerance": d.spec.simulation.tolerance,
           "string": {"classes": rows, "amplification": s.amplification, "floor": s.floor},
           "numeric_peak": p.numeric_peak, "numeric_peak_time": p.numeric_peak_time, "why": p.why or s.why}
    if p.depth is not None:
        out["depth"] = p.depth
    for name in ("peak", "settle"):
        claim = getattr(p, name)
        if claim is not None:
            out[name] = claim_json(claim)
    if p.settle is not None:
        out["time"] = p.settle.time
    return json_safe(out)


def design_document(d) -> dict:
    """The ``gains.json`` content of a design (JSON-able, format cdr-gains/2)."""
    ob, sysm = d.observer, d.spec.system
    gains = {"K": d.feedback.K.tolist(), "F": sysm.F.tolist(), "G_x": ob.G_x.tolist(), "G_w": ob.G_w.tolist()}
    if d.c is not None:
        gains["c"] = d.c
    if d.c0 is not None:
        gains["c0"] = d.c0
    certificates = {
        "observer": {"Q": ob.Q.tolist(), "lmi_max_eig": ob.lmi_rate_max_eig, "Q_min_eig": ob.Q_min_eig,
                     "method": ob.method, "decay_target": ob.decay_target, "rate": ob.rate},
        "graph": _graph_section(d),
    }
    if d.coupling is not None:
        certificates["coupling"] = coupling_section(d.coupling)
        certificates["decay"] = d.decay
    if getattr(d, "performance", None) is not None:
        certificates["transient"] = transient_section(d)
    if d.spec.design.gain_bound is not None:
        certificates["gain"] = {"bound": d.spec.design.gain_bound, "norm_G": ob.norm_G}
    return {
        "format": FORMAT,
        "mode": d.mode.value,
        "spec": d.spec.normalised(),
        "gains": gains,
        "certificates": certificates,
        "assumptions": [json_safe(a.to_json()) for a in d.assumptions],
        "margins": design_margins(d),
        "notes": list(d.notes),
        "provenance": _provenance(d),
    }
