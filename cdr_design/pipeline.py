"""The whole design: assumptions -> observer LMI -> K -> coupling gain -> certified document.

``design(spec)`` returns a frozen ``Design`` carrying its evidence; ``Design.document()``
is the ``gains.json`` content, which is re-checked by ``certify.checks.check_document``
(the verifier's own judge) before ``design`` returns it.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, replace

import numpy as np

from cdr_design.synthesis.assumptions import AssumptionCheck, assumption3, require
from cdr_design.certify.checks import CertificateReport, assumption_list, check_document
from cdr_design.synthesis.conservatism import Conservatism, conservatism_report
from cdr_design.synthesis.coupling import DEFAULT_C_FACTOR
from cdr_design.synthesis.routes import CouplingResult, certify_coupling
from cdr_design.errors import DesignError
from cdr_design.gains.format import FORMAT, json_safe
from cdr_design.synthesis.feedback import Feedback, choose_feedback
from cdr_design.synthesis.graph import Spectrum, follower_block, laplacian, nonsingular_spectrum, nonzero_spectrum
from cdr_design.synthesis.spectrum import SpectralBound
from cdr_design.synthesis.lemma3 import Lemma3Result, lemma3
from cdr_design.synthesis.observer import ObserverDesign, augmented, riccati_observer
from cdr_design.synthesis.observer_route import RouteChoice, design_observer
from cdr_design.rules import digits
from cdr_design.spec import Coupling, Mode, Recipe, Spec, spec_sha256
from cdr_design.threads import one_blas_thread
from cdr_design.versions import versions

__all__ = ["Design", "design", "DEFAULT_C_FACTOR"]


@dataclass(frozen=True)
class Design:
    """A certified design and its evidence.

    Attributes
    ----------
    spec : Spec
    assumptions : tuple of AssumptionCheck
    observer : ObserverDesign
        The design's Q and G (on ``A_H + beta I`` when a decay rate is set), from the route
        ``observer_route`` says (``observer.method``).
    riccati : ObserverDesign or None
        The solver-free Riccati cross-check (W = I) of an LMI design (docs/maths.md, M3);
        None when the Riccati route is the design (the LMI cross-check is then not run:
        it would cost what the route avoids).
    feedback : Feedback
    spectrum : Spectrum or None
        Nonzero eigenvalues of L (leaderless, adaptive) or of Lbar (leader-follower, dense only).
    lemma3 : Lemma3Result or None
        The chosen recipe (leader-follower).
    lemma3_tried : tuple of Lemma3Result
    coupling : CouplingResult or None
        The chosen c, the route that certifies it and every route's evidence (fixed-gain modes).
    c0 : float or None
    conservatism : Conservatism or None
        Every route's c_min side by side, with decay rates (docs/maths.md, M12).
    certificate : CertificateReport
        The verifier's checks, run on ``document()``.
    observer_route : RouteChoice or None
        ``design.observer`` as asked, the route chosen first and why.
    observer_fallback : str or None
        Why auto's Riccati Q was not used and the LMI solved instead (None: no fallback).
    """

    spec: Spec
    assumptions: tuple[AssumptionCheck, ...]
    observer: ObserverDesign
    riccati: ObserverDesign | None
    feedback: Feedback
    spectrum: Spectrum | None
    lemma3: Lemma3Result | None
    lemma3_tried: tuple[Lemma3Result, ...]
    coupling: CouplingResult | None
    c0: float | None
    notes: tuple[str, ...]
    conservatism: Conservatism | None = None
    certificate: CertificateReport | None = None
    observer_route: RouteChoice | None = None
    observer_fallback: str | None = None

    @property
    def mode(self) -> Mode:
        return self.spec.design.mode

    @property
    def c(self) -> float | None:
        return self.coupling.c if self.coupling is not None else None

    @property
    def c_min(self) -> float | None:
        """The chosen route's c_min (exact: the grid threshold, a grid result)."""
        return self.coupling.c_min if self.coupling is not None else None

    @property
    def route(self) -> Coupling | None:
        return self.coupling.route if self.coupling is not None else None

    @property
    def spectral_bound(self) -> SpectralBound | None:
        return self.coupling.spectral if self.coupling is not None else None

    @property
    def error_abscissa(self) -> float | None:
        """The numeric error-dynamics abscissa over the certified enclosure's centres (exact route)."""
        ex = self.coupling.exact if self.coupling is not None else None
        return ex.abscissa if ex is not None else None

    @property
    def decay(self) -> dict | None:
        """The certified decay rates (fixed-gain modes): the error dynamics' (best claim), A - BK's,
        and the slower of the two, which bounds every disagreement (docs/maths.md, M9)."""
        if self.coupling is None:
            return None
        error = self.coupling.error_rate
        best = max(self.coupling.claims, key=lambda r: self.coupling.of(r).rate)
        feedback = self.feedback.rate  # proven by a Lyapunov matrix (docs/maths.md, M14)
        return {"required": self.spec.design.decay_rate, "error_rate": error, "error_route": best.value,
                "feedback_rate": feedback, "rate": min(error, feedback)}

    @functools.cached_property
    def margins(self) -> dict:
        """The margin report's numbers (also stored under ``margins``; computed once)."""
        ob = self.observer
        out = {
            "Q_min_eig": ob.Q_min_eig,
            "Q_max_eig": ob.Q_max_eig,
            "Q_cond": ob.cond,
            "lmi_max_eig": ob.lmi_max_eig,
            "decay_rate": ob.decay_rate,
            "observer_rate": ob.rate,
            "unit_observer_abscissa": ob.unit_abscissa,
            "A_minus_BK_abscissa": self.feedback.abscissa,
            "norm_K": float(np.linalg.norm(self.feedback.K, 2)),
            "norm_F": float(np.linalg.norm(self.spec.system.F, 2)),
            "norm_G": ob.norm_G,
            "norm_G_x": float(np.linalg.norm(ob.G_x, 2)),
            "norm_G_w": float(np.linalg.norm(ob.G_w, 2)),
        }
        if self.observer_route is not None:
            out["observer_route"] = {"requested": self.observer_route.requested.value, "route": ob.method,
                                     "reason": self.observer_route.reason, "solver": ob.solver}
            if self.observer_fallback is not None:
                out["observer_route"]["fallback"] = self.observer_fallback
        if self.riccati is not None:
            out["riccati_lmi_max_eig"] = self.riccati.lmi_max_eig
            out["riccati_decay_rate"] = self.riccati.decay_rate
        elif ob.method == "riccati":
            out["lmi_cross_check"] = ("not run: Q is the Riccati route's (docs/maths.md, M3), certified on its "
                                      "own; the LMI SDP would cost what this route avoids")
        if self.spectrum is not None:
            out["alpha"] = self.spectrum.least_real_part
            out["spectrum_complete"] = self.spectrum.complete
        bound = self.spectral_bound
        if bound is not None:
            if bound.c_bound is not None:
                out["spectral_c_bound"] = bound.c_bound
            out["spectral_bound_method"] = bound.method if bound.certified else f"not certified: {bound.why}"
        if self.lemma3 is not None:
            p = self.lemma3.p
            out.update({"recipe": self.lemma3.recipe.value, "P": p.tolist(), "p_max": float(p.max()),
                        "r0": self.lemma3.r0, "r0_method": self.lemma3.r0_method})
        if self.coupling is not None:
            out.update({"c": self.c, "route": self.route.value, "c_min": self.c_min,
                        "c_over_c_min": self.c / self.c_min if self.c_min else None})
            out["decay"] = self.decay
        if self.c0 is not None:
            out["c0"] = self.c0
            if self.spectrum is not None:
                out["ideal_gain_1_over_alpha"] = 1.0 / self.spectrum.least_real_part
        if self.error_abscissa is not None:
            out["error_abscissa"] = self.error_abscissa
        if self.conservatism is not None:
            out["conservatism"] = self.conservatism.to_json()
        return json_safe(out)

    def document(self) -> dict:
        """The ``gains.json`` content (JSON-able, format cdr-gains/2)."""
        ob, sysm = self.observer, self.spec.system
        gains = {"K": self.feedback.K.tolist(), "F": sysm.F.tolist(),
                 "G_x": ob.G_x.tolist(), "G_w": ob.G_w.tolist()}
        if self.c is not None:
            gains["c"] = self.c
        if self.c0 is not None:
            gains["c0"] = self.c0
        graph: dict = {}
        if self.mode is Mode.LEADERLESS:
            graph = {"kind": "connectivity", "alpha": self.spectrum.least_real_part,
                     "c_min": 1.0 / self.spectrum.least_real_part, "method": self.spectrum.method}
        elif self.mode is Mode.LEADER_FOLLOWER:
            l3 = self.lemma3
            graph = {"kind": "lemma3", "P": l3.p.tolist(), "r0": l3.r0, "r0_method": l3.r0_method,
                     "c_min": l3.c_min, "recipe": l3.recipe.value,
                     "followers": [self.spec.graph.agents[i] for i in self._followers()],
                     "tried": [{"recipe": t.recipe.value, "r0": _finite(t.r0), "c_min": _finite(t.c_min),
                                "valid": t.valid, "lambda_min": t.lambda_min} for t in self.lemma3_tried]}
        else:
            graph = {"kind": "adaptive", "c0": self.c0,
                     "alpha": self.spectrum.least_real_part if self.spectrum is not None else None}
        certificates = {
            "observer": {"Q": ob.Q.tolist(), "lmi_max_eig": ob.lmi_rate_max_eig, "Q_min_eig": ob.Q_min_eig,
                         "method": ob.method, "decay_target": ob.decay_target, "rate": ob.rate},
            "graph": graph,
        }
        if self.coupling is not None:
            certificates["coupling"] = coupling_section(self.coupling)
            certificates["decay"] = self.decay
        if self.spec.design.gain_bound is not None:
            certificates["gain"] = {"bound": self.spec.design.gain_bound, "norm_G": ob.norm_G}
        return {
            "format": FORMAT,
            "mode": self.mode.value,
            "spec": self.spec.normalised(),
            "gains": gains,
            "certificates": certificates,
            "assumptions": [json_safe(a.to_json()) for a in self.assumptions],
            "margins": self.margins,
            "notes": list(self.notes),
            "provenance": _provenance(self),
        }

    def _followers(self) -> list[int]:
        leader = self.spec.design.leader
        return [i for i in range(self.spec.graph.N) if i != leader]


def coupling_section(cr: CouplingResult) -> dict:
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


def _provenance(d: Design) -> dict:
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


def _with_alpha(checks, adjacency, names, alpha) -> list[AssumptionCheck]:
    """Assumption 3 again, now with the connectivity alpha as its margin."""
    return [assumption3(adjacency, names, alpha) if a.key == "3" else a for a in checks]


@one_blas_thread()
def design(spec: Spec, *, cross_check: bool = True) -> Design:
    """Design and certify the observers for ``spec`` (see ``_design``).

    Raises
    ------
    AssumptionError
        A violated assumption (exit 1).
    DesignError
        No certified design, including a numerical failure (exit 1).
    """
    try:
        return _design(spec, cross_check)
    except np.linalg.LinAlgError as exc:
        raise DesignError("", f"numerical failure while designing {spec.name!r}: {exc}; "
                          "check the scaling of system matrices and edge weights.") from None


def _design(spec: Spec, cross_check: bool) -> Design:
    sysm, graph, mode = spec.system, spec.graph, spec.design.mode
    names = graph.agents
    adjacency = graph.adjacency()
    A_H, H = augmented(sysm.A, sysm.D, sysm.S)
    beta = spec.design.decay_rate if spec.design.decay_rate is not None else 0.0

    checks = assumption_list(spec, A_H, H, adjacency)
    require(checks)

    lap = laplacian(adjacency)
    notes: list[str] = []
    spectrum, l3, tried, c0 = None, None, (), None
    matrix, lemma3_c_min, lemma3_what = None, None, ""
    if mode is Mode.LEADER_FOLLOWER:
        lbar, _ = follower_block(lap, spec.design.leader)
        l3, tried = lemma3(lbar, spec.design.recipe)
        if len(tried) > 1:
            paper = tried[0]
            notes.append(
                f"Lemma 3: the paper's recipe P = diag(Lbar^-1 1)^-1 is not valid on this graph "
                f"(r0 = {paper.r0:.6g} <= 0, docs/maths.md, M5); used P = diag(Lbar^-T 1) instead, "
                f"r0 = {l3.r0:.6g}, c_min = {l3.c_min:.6g}.")
        elif l3.recipe is Recipe.PAPER:
            notes.append("Lemma 3: the paper's recipe P = diag(Lbar^-1 1)^-1 is valid on this graph.")
        matrix, lemma3_c_min, lemma3_what = lbar, l3.c_min, "2 p_max / r0"
        spectrum = nonsingular_spectrum(lbar)
        notes.append(
            f"Leader-follower: the leader (agent {names[spec.design.leader]}) takes no control "
            "(u = 0), so its own disturbance is not rejected; the followers track the disturbed "
            "leader (docs/maths.md, M7).")
    elif mode is Mode.LEADERLESS:
        spectrum = nonzero_spectrum(lap)
        if not spectrum.covered:
            raise DesignError(
                "graph",
                f"the connectivity alpha of this {graph.N}-agent digraph could not be "
                f"certified: ARPACK did not show that the least real part of eig(L) is among the "
                f"{spectrum.eigenvalues.size} eigenvalues nearest 0 that it found. Use mode "
                "leader-follower (Lemma 3 needs no spectrum) or a smaller network.")
        matrix, lemma3_c_min, lemma3_what = lap, 1.0 / spectrum.least_real_part, "1 / alpha"
        checks = _with_alpha(checks, adjacency, names, spectrum.least_real_part)
    else:
        c0 = float(spec.design.c0)
        spectrum = nonzero_spectrum(lap, symmetric=True)  # informational: 1/alpha
        checks = _with_alpha(checks, adjacency, names, spectrum.least_real_part)

    if mode is not Mode.ADAPTIVE and spec.design.c0 is not None:
        notes.append(f"design.c0 = {spec.design.c0:g} is read in adaptive mode only; ignored here.")
    feedback = choose_feedback(sysm.A, sysm.B, spec.design.K, decay_rate=beta)
    chosen = design_observer(A_H, H, spec.design.observer, decay_rate=beta, gain_bound=spec.design.gain_bound)
    observer = chosen.observer
    if chosen.fallback is not None:
        notes.append(f"design.observer auto: {chosen.fallback}.")
    riccati = None
    if cross_check and observer.method == "lmi":  # a cross-check may warn; it never vetoes a certified design
        try:
            riccati = riccati_observer(A_H, H, decay_rate=beta)
        except DesignError as exc:
            notes.append(f"warning: the Riccati cross-check of (4) (docs/maths.md, M3) did not "
                         f"certify: {exc.message} The LMI's Q above is certified on its own.")

    coupling, conservatism = None, None
    if mode is not Mode.ADAPTIVE:
        coupling = certify_coupling(spec, A_H, H, observer.G, observer.rate, matrix, lemma3_c_min,
                                    lemma3_what)
        _require_rate(spec, coupling, feedback)
        conservatism = conservatism_report(spec, A_H, H, observer, coupling, l3, tried, matrix)
    result = Design(spec=spec, assumptions=tuple(checks), observer=observer, riccati=riccati,
                    feedback=feedback, spectrum=spectrum, lemma3=l3, lemma3_tried=tuple(tried),
                    coupling=coupling, c0=c0, notes=tuple(notes), conservatism=conservatism,
                    observer_route=chosen.choice, observer_fallback=chosen.fallback)
    report = check_document(result.document(), spec)
    if not report.ok:
        failed = "; ".join(f"{ch.name}: {ch.detail}" for ch in report.failed)
        raise DesignError("", f"the design did not pass its own certificate re-check: {failed}")
    return replace(result, certificate=report)


def _require_rate(spec: Spec, cr: CouplingResult, feedback: Feedback) -> None:
    """``design.decay_rate``: the certified error rate of some claim must exceed beta (the
    feedback's rate is enforced by :func:`choose_feedback`)."""
    beta = spec.design.decay_rate
    if beta is None:
        return
    if cr.error_rate > beta:
        return
    sp = cr.of(Coupling.SPECTRAL)
    l3 = cr.of(Coupling.LEMMA3)
    bounds = [e for e in (sp, l3) if e.c_min is not None]
    advice = (f"; c >= {min(e.c_min for e in bounds) * 1.1:.6g} ({DEFAULT_C_FACTOR} x the least certified "
              "c_min, where the LMI on A_H + beta I guarantees the rate) meets it" if bounds else "")
    raise DesignError("design.decay_rate",
                      f"decay rate {beta:g} is not met at c = {digits(cr.c)}: the error dynamics' certified "
                      f"rate there is {cr.error_rate:.6g} (route {cr.route.value}){advice}.")
