"""The whole design: assumptions -> observer LMI -> K -> coupling gain -> certified document.

``design(spec)`` returns the one frozen :class:`Design`, which carries its evidence, its
document (built once, :mod:`cdr_design.gains.document`; re-checked by the verifier's own
judge, :func:`cdr_design.certify.checks.check_document`, before ``design`` returns) and
what a notebook or a command wants from it: ``gains``, ``report()``, ``save()``,
``prove()``, ``simulate()``, ``to_statespace()``.
"""

from __future__ import annotations

import functools
import math
import os
from dataclasses import dataclass, replace
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING

import numpy as np

from cdr_design.certify.checks import check_document
from cdr_design.certify.evidence import CheckReport
from cdr_design.errors import DesignError, OutputError
from cdr_design.gains.document import design_document
from cdr_design.rules import digits
from cdr_design.spec import Coupling, Mode, Recipe, Spec
from cdr_design.synthesis.assumptions import AssumptionCheck, assumption_list, require
from cdr_design.synthesis.conservatism import Conservatism, conservatism_report
from cdr_design.synthesis.coupling import DEFAULT_C_FACTOR, default_c
from cdr_design.synthesis.feedback import Feedback, choose_feedback
from cdr_design.synthesis.graph import Spectrum, follower_block, laplacian, nonsingular_spectrum, nonzero_spectrum
from cdr_design.synthesis.lemma3 import Lemma3Result, Lemma3Work, lemma3
from cdr_design.synthesis.observer import ObserverDesign, augmented, riccati_observer
from cdr_design.synthesis.observer_route import RouteChoice, design_observer
from cdr_design.synthesis.performance import (Performance, amplification_warning, performance, settle_floor,
                                              string_gain_floor)
from cdr_design.synthesis.routes import CouplingResult, certify_coupling
from cdr_design.synthesis.spectrum import SpectralBound
from cdr_design.threads import one_blas_thread

if TYPE_CHECKING:
    from cdr_design.simulation.result import SimulationResult

__all__ = ["Design", "design", "DEFAULT_C_FACTOR"]


def _read_only(a: np.ndarray) -> np.ndarray:
    """A read-only view of ``a`` (no copy)."""
    out = np.asarray(a, dtype=float).view()
    out.flags.writeable = False
    return out


@dataclass(frozen=True, repr=False)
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
        None when the Riccati route is the design.
    feedback : Feedback
    spectrum : Spectrum or None
        Nonzero eigenvalues of L (leaderless, adaptive) or of Lbar (leader-follower, dense only).
    lemma3 : Lemma3Result or None
        The chosen recipe (leader-follower).
    lemma3_tried : tuple of Lemma3Result
    coupling : CouplingResult or None
        The chosen c, the route that certifies it and every route's evidence (fixed-gain modes).
    c0 : float or None
    notes : tuple of str
    conservatism : Conservatism or None
        Every route's c_min side by side, with decay rates (docs/maths.md, M12).
    certificate : CheckReport
        The verifier's checks, run on ``document()``.
    observer_route : RouteChoice or None
        ``design.observer`` as asked, the route chosen first and why.
    observer_fallback : str or None
        Why auto's Riccati Q was not used and the LMI solved instead (None: no fallback).
    warnings : tuple of str
        What a user should know before deploying (a decay too slow for the simulation's
        horizon, an amplifying transient); also in the report and among the document's notes.
    performance : Performance or None
        Leader-follower: the certified transient bounds, the string gains and the numeric
        peak of the error dynamics (docs/maths.md, M21).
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
    certificate: CheckReport | None = None
    observer_route: RouteChoice | None = None
    observer_fallback: str | None = None
    warnings: tuple[str, ...] = ()
    performance: Performance | None = None

    # ------------------------------------------------------------------ numbers

    @property
    def mode(self) -> Mode:
        return self.spec.design.mode

    @property
    def c(self) -> float | None:
        return self.coupling.c if self.coupling is not None else None

    @property
    def c_min(self) -> float | None:
        """The chosen route's certified minimum coupling gain; None for the exact route,
        which certifies c by a decay rate at c and has no certified minimum (its grid
        threshold is :attr:`grid_threshold`)."""
        return self.coupling.c_min if self.coupling is not None else None

    @property
    def grid_threshold(self) -> float | None:
        """The least c of the exact route's log grid above which every grid point has
        Hurwitz error dynamics: a grid result, not a certificate (None when not computed)."""
        return self.coupling.grid_threshold if self.coupling is not None else None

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

    @property
    def margins(self) -> dict:
        """The margin report's numbers (a copy of the document's ``margins``, built once with it:
        editing it changes nothing that is saved)."""
        import copy

        return copy.deepcopy(self._document["margins"])

    @functools.cached_property
    def _document(self) -> dict:
        return design_document(self)

    def document(self) -> dict:
        """The ``gains.json`` content, format cdr-gains/2 (a copy of the one built once,
        which :meth:`save` writes)."""
        import copy

        return copy.deepcopy(self._document)

    @property
    def gains(self) -> MappingProxyType:
        """The deployed gains, read-only: ``K`` (m, n), ``F`` (m, s), ``G_x`` (n, n),
        ``G_w`` (s, n) as numpy arrays (read-only views: no copy, and none survives a
        pickle as a writable array), and ``c`` (fixed-gain modes) or ``c0`` (adaptive)."""
        out: dict = {"K": _read_only(self.feedback.K), "F": _read_only(self.spec.system.F),
                     "G_x": _read_only(self.observer.G_x), "G_w": _read_only(self.observer.G_w)}
        if self.c is not None:
            out["c"] = self.c
        if self.c0 is not None:
            out["c0"] = self.c0
        return MappingProxyType(out)

    # ---------------------------------------------------------------- doors

    def report(self, verbose: bool = False) -> str:
        """The margin report ``cdr-design`` prints: a summary of a few lines, or with
        ``verbose`` every table (``cdr-design --verbose``)."""
        from cdr_design.report import format_report, format_summary

        return format_report(self) if verbose else format_summary(self)

    def save(self, path: str | os.PathLike) -> Path:
        """Write the gains file atomically: the same bytes ``cdr-design -o path`` writes.

        Raises
        ------
        OutputError
            Field ``path``: a folder that does not exist, a symbolic link, a directory,
            the spec file the design was read from...
        """
        from cdr_design.files import check_output_path, write_json_atomic

        if not isinstance(path, (str, os.PathLike)) or isinstance(path, bytes) or str(path) == "":
            raise OutputError("path", f"expected a file path (a str or os.PathLike), found {path!r:.60}")
        source = self.spec.source
        inputs = [("spec", source)] if source and os.path.exists(source) else []
        check_output_path(path, "path", inputs=inputs)
        return write_json_atomic(path, self._document, "path")

    def prove(self):
        """Prove every claim of the document in exact rational arithmetic, for the numbers
        as written (``cdr-verify --exact``): an ``ExactReport`` (``.proven``, ``.proofs``)."""
        from cdr_design.proof.document import prove_document

        return prove_document(self._document, self.spec)

    def self_proof(self, output: str | os.PathLike, enabled: bool = True) -> str:
        """cdr-design's proof of its own output, as the sentence its report prints.

        Raises
        ------
        DesignError
            A claim is refuted in exact arithmetic (nothing should be written).
        """
        from cdr_design.proof.document import self_proof

        return self_proof(self._document, self.spec, output, enabled=enabled)

    def to_statespace(self, kind: str = "network"):
        """The closed loop as python-control systems (``pip install -e '.[control]'``).

        Parameters
        ----------
        kind : {"network", "observer_error"}
            ``"network"``: one ``control.StateSpace`` from the stacked disturbance states
            to the disagreement; ``"observer_error"``: a tuple, one system
            ``A_H - c lambda G H`` per eigenvalue lambda of the coupling matrix.

        Raises
        ------
        InputError
            ``kind``: unknown, the adaptive design (nonlinear), or too large; ``control``:
            python-control is not installed.
        """
        from cdr_design.interop.control import to_statespace

        return to_statespace(self, kind)

    def simulate(self, **options) -> SimulationResult:
        """Simulate this design's network and judge it: :func:`cdr_design.simulation.run.simulate`
        (``cdr.simulate``) with this design's spec and gains; the same options
        (``horizon``, ``x0``, ``w0``, ``samples``, ``method``, ``progress``, ``max_seconds``)."""
        from cdr_design.simulation.run import simulate

        checks = self.certificate.checks if self.certificate is not None else ()
        return simulate(self.spec, self._document["gains"], certificates=checks, **options)

    # ------------------------------------------------------------ notebooks

    def __repr__(self) -> str:
        from cdr_design.report import headline

        return f"<Design {headline(self)}>"

    def _repr_html_(self) -> str:
        from cdr_design.report import format_html

        return format_html(self)


def _carry_caches(old: Design, new: Design) -> Design:
    """``new`` (a :func:`dataclasses.replace` of ``old`` that changes no number of the
    document) keeps ``old``'s built document and margins: built once, not twice."""
    for name in ("_document",):
        if name in old.__dict__:
            new.__dict__[name] = old.__dict__[name]
    return new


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


def _graph_step(spec: Spec, lap, notes: list[str]):
    """The graph's part of the design: ``(spectrum, lemma3, tried, matrix, lemma3 c_min, its words,
    the Lemma3Work of Lbar or None)``."""
    graph, mode = spec.graph, spec.design.mode
    if mode is Mode.LEADER_FOLLOWER:
        lbar, _ = follower_block(lap, spec.design.leader)
        work = Lemma3Work(lbar)  # one LU of Lbar, each P bounded once, for the whole design
        l3, tried = lemma3(work, spec.design.recipe)
        if len(tried) > 1:
            paper = tried[0]
            notes.append(
                f"Lemma 3: the paper's recipe P = diag(Lbar^-1 1)^-1 is not valid on this graph "
                f"(r0 = {paper.r0:.6g} <= 0, docs/maths.md, M5); used P = diag(Lbar^-T 1) instead, "
                f"r0 = {l3.r0:.6g}, c_min = {l3.c_min:.6g}.")
        elif l3.recipe is Recipe.PAPER:
            notes.append("Lemma 3: the paper's recipe P = diag(Lbar^-1 1)^-1 is valid on this graph.")
        notes.append(
            f"Leader-follower: the leader (agent {graph.agents[spec.design.leader]}) takes no control "
            "(u = 0), so its own disturbance is not rejected; the followers track the disturbed "
            "leader (docs/maths.md, M7).")
        return nonsingular_spectrum(lbar), l3, tried, lbar, l3.c_min, "2 p_max / r0", work
    if mode is Mode.LEADERLESS:
        spectrum = nonzero_spectrum(lap)
        if not spectrum.covered:
            raise DesignError(
                "graph",
                f"the connectivity alpha of this {graph.N}-agent digraph is not computed: {spectrum.why}. "
                "Use mode leader-follower (Lemma 3 needs no spectrum), decompose the network into "
                "strongly connected parts of at most that size, or a smaller network.")
        return spectrum, None, (), lap, 1.0 / spectrum.least_real_part, "1 / alpha", None
    return nonzero_spectrum(lap, symmetric=True), None, (), None, None, "", None  # adaptive: 1/alpha informs


def _design(spec: Spec, cross_check: bool) -> Design:
    sysm, mode = spec.system, spec.design.mode
    adjacency = spec.graph.adjacency()
    A_H, H = augmented(sysm.A, sysm.D, sysm.S)
    beta = spec.design.decay_rate if spec.design.decay_rate is not None else 0.0

    require(assumption_list(spec, A_H, H, adjacency))
    notes: list[str] = []
    spectrum, l3, tried, matrix, lemma3_c_min, lemma3_what, work = _graph_step(spec, laplacian(adjacency), notes)
    alpha = spectrum.least_real_part if mode is not Mode.LEADER_FOLLOWER else None
    checks = assumption_list(spec, A_H, H, adjacency, alpha)  # Assumption 3 with its margin, alpha
    c0 = float(spec.design.c0) if mode is Mode.ADAPTIVE else None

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
        if spec.design.string_gain is not None:  # raise an omitted c until every per-link gain meets it
            floor = string_gain_floor(spec, observer.Q, A_H, H, observer.G, matrix, coupling.c)
            if floor is not None:
                coupling = certify_coupling(spec, A_H, H, observer.G, observer.rate, matrix, lemma3_c_min,
                                            lemma3_what, c_floor=floor)
        if spec.design.settle is not None:  # and until the certified time to the tolerance meets it
            floor = settle_floor(spec, observer.Q, A_H, H, observer.G, matrix, coupling.c, lambda x: certify_coupling(
                spec, A_H, H, observer.G, observer.rate, matrix, lemma3_c_min, lemma3_what, c_floor=x))
            if floor is not None:
                coupling = certify_coupling(spec, A_H, H, observer.G, observer.rate, matrix, lemma3_c_min,
                                            lemma3_what, c_floor=floor)
        _require_rate(spec, coupling)
        conservatism = conservatism_report(spec, A_H, H, observer, coupling, l3, tried, matrix, work)
    warnings = _slow_decay(spec, coupling, feedback, observer.rate)
    perf = None
    if mode is Mode.LEADER_FOLLOWER and coupling is not None:
        sim = spec.simulation
        perf = performance(observer.Q, A_H, H, observer.G, sysm.S, matrix, coupling.c, coupling.error_rate,
                           sim.tolerance, sim.horizon)
        warned = amplification_warning(perf, coupling.c, spec.design.string_gain)
        warnings = warnings + ((warned,) if warned else ())
    result = Design(spec=spec, assumptions=tuple(checks), observer=observer, riccati=riccati,
                    feedback=feedback, spectrum=spectrum, lemma3=l3, lemma3_tried=tuple(tried),
                    coupling=coupling, c0=c0, notes=tuple(notes) + warnings, conservatism=conservatism,
                    observer_route=chosen.choice, observer_fallback=chosen.fallback, warnings=warnings,
                    performance=perf)
    report = check_document(result._document, spec)
    if not report.ok:
        failed = "; ".join(f"{ch.name}: {ch.detail}" for ch in report.failed)
        raise DesignError("", f"the design did not pass its own certificate re-check: {failed}")
    return _carry_caches(result, replace(result, certificate=report))


def _require_rate(spec: Spec, cr: CouplingResult) -> None:
    """``design.decay_rate``: the certified error rate of some claim must exceed beta (the
    feedback's rate is enforced by :func:`choose_feedback`)."""
    beta = spec.design.decay_rate
    if beta is None or cr.error_rate > beta:
        return
    bounds = [e for e in (cr.of(Coupling.SPECTRAL), cr.of(Coupling.LEMMA3)) if e.c_min is not None]
    advice = (f"; c >= {default_c(min(e.c_min for e in bounds)):.6g} ({DEFAULT_C_FACTOR} x the least certified "
              "c_min, where the LMI on A_H + beta I guarantees the rate) meets it" if bounds else "")
    raise DesignError("design.decay_rate",
                      f"decay rate {beta:g} is not met at c = {digits(cr.c)}: the error dynamics' certified "
                      f"rate there is {cr.error_rate:.6g} (route {cr.route.value}){advice}.")


def _too_slow_feedback(spec: Spec, feedback: Feedback, need: float) -> str:
    return (f"A - BK itself is too slow (rate {feedback.rate:.3g} 1/s: ln(1/{spec.simulation.tolerance:g}) / "
            f"{feedback.rate:.3g} = {need / feedback.rate:.3g} s): choose K (design.K lqr, or design.decay_rate) "
            "or a longer horizon" if feedback.rate > 0 else "A - BK has no certified decay: choose K")


def _slow_decay(spec: Spec, cr: CouplingResult | None, feedback: Feedback, lmi_rate: float) -> tuple[str, ...]:
    """A warning when the certified decay of every disagreement is too slow to reach the
    simulation's tolerance within its horizon (docs/maths.md, M9): ``ln(1 / tolerance) / rate``
    seconds, against ``simulation.horizon``.  The design is certified, and a slow c may be
    what the user means, so it is a warning, not a refusal; it names the c that would do.

    The adaptive design (``cr`` None) has no certified rate (Theorem 5 proves convergence),
    but its disagreement decays no faster than A - BK allows: the warning is that one."""
    sim = spec.simulation
    need = math.log(1.0 / sim.tolerance)
    if cr is None:
        if feedback.rate * sim.horizon >= need:
            return ()
        seconds = f"{need / feedback.rate:.3g} s" if feedback.rate > 0 else "forever"
        return (f"warning: the adaptive design's disagreement decays no faster than A - BK (certified rate "
                f"{feedback.rate:.3g} 1/s), which reaches the simulation's tolerance {sim.tolerance:g} only after "
                f"ln(1/{sim.tolerance:g}) / {feedback.rate:.3g} = {seconds}, longer than simulation.horizon = "
                f"{sim.horizon:g} s: cdr-verify's consensus verdict will fail at that horizon; choose K (design.K "
                "lqr, or design.decay_rate) or a longer horizon.",)
    rate = min(cr.error_rate, feedback.rate)
    if rate > 0 and need / rate <= sim.horizon:
        return ()
    seconds = f"{need / rate:.3g} s" if rate > 0 else "forever"
    text = (f"warning: the certified decay rate of every disagreement, {rate:.3g} 1/s (error dynamics "
            f"{cr.error_rate:.3g}, A - BK {feedback.rate:.3g}), reaches the simulation's tolerance "
            f"{sim.tolerance:g} only after ln(1/{sim.tolerance:g}) / {rate:.3g} = {seconds}, longer than "
            f"simulation.horizon = {sim.horizon:g} s: cdr-verify's consensus verdict will fail at that horizon")
    if feedback.rate * sim.horizon < need:
        text += "; " + _too_slow_feedback(spec, feedback, need)
    else:
        bounds = [e.c_min for e in (cr.of(Coupling.SPECTRAL), cr.of(Coupling.LEMMA3)) if e.c_min is not None]
        if bounds and min(lmi_rate, feedback.rate) * sim.horizon >= need:  # the LMI's rate holds there
            text += (f"; c = {default_c(min(bounds)):.6g} ({DEFAULT_C_FACTOR} x the least certified c_min, "
                     f"the default) certifies {min(lmi_rate, feedback.rate):.3g} 1/s, enough within the horizon")
        else:
            text += "; raise c, set design.decay_rate, or lengthen simulation.horizon"
    return (text + ".",)
