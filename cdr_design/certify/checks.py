"""Re-check every claim of a gains document, without cvxpy.

Everything is rebuilt from the spec embedded in the document (A_H, H, L, Lbar and
their spectra), never from derived numbers stored beside it; the stored numbers
are only what is being judged.  Each ``Check`` carries the number it rests on,
the bound it is compared with and the margin left; a margin that is zero within
rounding fails.  ``cdr-design`` runs the same checks on its own output before it
writes it, so the design and the verifier share one judge.

A document is first validated against the schema of :mod:`cdr_design.gains.format`
(a malformed one raises SpecError, exit 2).  On a well-formed document
``check_document`` never raises: a numerical failure inside a check is a FAIL check
naming it, and the graph certificates are skipped (with the reason) when a graph
assumption they rest on fails.  Sections that the format declares informational
are listed as ``info:<path>`` entries.
"""

from __future__ import annotations


import numpy as np

from cdr_design.certify.evidence import CheckReport, Check, Status
from cdr_design.synthesis.assumptions import AssumptionCheck, assumption1, assumption_list
from cdr_design.synthesis.feedback import choose_feedback
from cdr_design.synthesis.graph import Spectrum, follower_block, laplacian, nonzero_spectrum
from cdr_design.synthesis.observer import augmented, lmi_matrix
from cdr_design.errors import DesignError
from cdr_design.certify.coupling_checks import coupling_checks, gain_checks, observer_rate_checks
from cdr_design.gains.format import INFORMATIONAL, LEGACY_FORMAT, json_safe
from cdr_design.gains.reader import validate_document
from cdr_design.certify.basics import (Rebuilt, above, coupling_checks_lemma3, error_dynamics_checks, gain_matrix,
                                       graph_c_min_check, guarded, same_number)
from cdr_design.certify.lemma3_checks import leader_follower_checks, lemma3_graph_checks
from cdr_design.certify.transient_checks import transient_checks
from cdr_design.rules import (LQR_RTOL, MATCHED_RTOL, digits, eig_rounding, eigenvalue_rtol, hurwitz,
                              negative_definite, observer_gain_residual, positive_definite, q_symmetry,
                              reproduced, stored_eigenvalue, symmetrise)
from cdr_design.spec import Mode


__all__ = ["Check", "CheckReport", "Status", "check_document", "info_sections"]

# ------------------------------------------------------------------ assumptions


def _assumption_scale(spec, key: str, number: str) -> float:
    """The magnitude a stored assumption number lives on (for :func:`rules.reproduced`)."""
    if number in ("max_abs_real_part", "min_eigenvalue_separation", "eigenvalues"):
        return max(1.0, float(np.linalg.norm(spec.system.S, 2)))
    return 1.0  # the margins are scale-free (relative residuals, PBH margins) or alpha (max(1, |alpha|))


def _same_eigenvalues(stored: list, expected: list, scale: float) -> tuple[bool, str]:
    a = sorted((complex(*p) for p in stored), key=lambda z: (z.imag, z.real))
    b = sorted((complex(*p) for p in expected), key=lambda z: (z.imag, z.real))
    if len(a) != len(b):
        return False, f"stored {len(a)} eigenvalues, recomputed {len(b)}"
    for x, y in zip(a, b):
        if not (reproduced(x.real, y.real, scale).holds and reproduced(x.imag, y.imag, scale).holds):
            return False, f"stored eigenvalue {x:.9g}, recomputed {y:.9g}"
    return True, "eigenvalues of S reproduced"


def _entry_check(spec, stored: dict, expected: AssumptionCheck) -> Check:
    """One stored ``assumptions[k]`` entry against the recomputed assumption."""
    want = json_safe(expected.to_json())
    key = f"assumptions.{expected.key}"
    name = f"assumptions entry {expected.key} reproduced"
    problems = []
    if set(stored) != set(want):
        problems.append(f"keys {sorted(stored)} differ from {sorted(want)}")
    for field in ("title", "holds"):
        if stored.get(field) != want[field] or type(stored.get(field)) is not type(want[field]):
            problems.append(f"{field}: stored {stored.get(field)!r}, recomputed {want[field]!r}")
    for field, value in want.items():
        if field in ("assumption", "title", "holds", "detail") or field not in stored:
            continue
        scale = _assumption_scale(spec, expected.key, field)
        if field == "eigenvalues":
            same, why = _same_eigenvalues(stored[field], value, scale)
        else:
            same, why = same_number(stored[field], value, scale)
        if not same:
            problems.append(f"{field}: {why}")
    return Check.of(key, name, not problems, None, None, None,
                    "; ".join(problems) if problems else
                    "assumption, title, holds, margin and numbers as recomputed (detail is prose: informational)")


def _assumption_checks(doc: dict, problem: Rebuilt, expected: list[AssumptionCheck]) -> list[Check]:
    checks = [Check.of(f"assumption:{a.key}", f"Assumption {a.key}", a.holds, a.margin, None, None, a.detail)
              for a in expected]
    stored = doc["assumptions"]
    stored_keys = [e["assumption"] for e in stored]
    want_keys = [a.key for a in expected]
    checks.append(Check.of("assumptions", "assumptions listed are the mode's", stored_keys == want_keys,
                           None, None, None, f"stored {stored_keys}, the mode lists {want_keys}"))
    by_key = {e["assumption"]: e for e in reversed(stored)}  # the first entry of a key
    for a in expected:
        if a.key in by_key:
            checks.append(_entry_check(problem.spec, by_key[a.key], a))
    return checks



def _observer_checks(doc: dict, A_H: np.ndarray, H: np.ndarray, beta: float, legacy: bool) -> list[Check]:
    Q = np.array(doc["certificates"]["observer"]["Q"], dtype=float)
    G = np.vstack([np.array(doc["gains"]["G_x"], dtype=float), np.array(doc["gains"]["G_w"], dtype=float)])
    checks = []
    v = q_symmetry(Q)
    checks.append(Check.of("observer.Q_symmetric", "Q symmetric", v.holds, v.value, v.bound, v.margin,
                           f"||Q - Q'||_1 = {v.value:.3e} (rounding allows {v.bound:.1e})"))
    Qs = symmetrise(Q)
    pd = positive_definite(Qs)
    checks.append(Check.of("observer.Q_positive", "Q > 0", pd.holds, pd.value, pd.bound, pd.margin,
                           f"lambda_min(Q) = {pd.value:.6g} (must exceed the rounding bound {pd.bound:.2g})"))
    M = lmi_matrix(Qs, A_H, H, beta)
    nd = negative_definite(M)
    lmi = "LMI (4): Q A_H + A_H' Q - 2 H'H < 0" if beta == 0 else \
        f"LMI (4) at beta = {beta:g}: Q (A_H + beta I) + (A_H + beta I)' Q - 2 H'H < 0"
    checks.append(Check.of("observer.lmi", lmi, nd.holds, nd.value, nd.bound,
                           nd.margin, f"lambda_max = {nd.value:.6g} (must be below {nd.bound:.2g})"))
    if not legacy:
        checks.extend(observer_rate_checks(doc, Qs, A_H, H, beta))
    v = observer_gain_residual(Q, G, H)
    checks.append(Check.of("observer.G", "G = Q^-1 H' (G_x, G_w)", v.holds, v.value, v.bound, v.margin,
                           f"||Q G - H'|| / (||Q|| ||G||) = {v.value:.3e} (rounding allows {v.bound:.1e})"))
    stored = {"lmi_max_eig": (nd.value, eig_rounding(M)), "Q_min_eig": (pd.value, eig_rounding(Qs))}
    for key, (recomputed, rounding) in stored.items():
        value = float(doc["certificates"]["observer"][key])
        v = stored_eigenvalue(value, recomputed, rounding)
        checks.append(Check.of(f"observer.{key}", f"certificates.observer.{key} reproduced", v.holds, value,
                               recomputed, v.margin, f"stored {digits(value)}, recomputed {digits(recomputed)}"))
    return checks


def _feedback_checks(doc: dict, spec, beta: float) -> list[Check]:
    sysm = spec.system
    K = np.array(doc["gains"]["K"], dtype=float)
    F = np.array(doc["gains"]["F"], dtype=float)
    checks = []
    gap_f = float(np.abs(F - sysm.F).max())
    checks.append(Check.of("gains.F", "gains.F is the spec's F", gap_f == 0.0, gap_f, 0.0, -gap_f,
                           f"max |gains.F - system.F| = {gap_f:.3e} (F is copied, so exactly 0)"))
    a1 = assumption1(sysm.B, F, sysm.D)
    checks.append(Check.of("gains.F.matched", "D = B F (gains.F)", a1.holds, a1.margin, MATCHED_RTOL,
                           MATCHED_RTOL - a1.margin, f"relative residual ||D - B F|| = {a1.margin:.3e}"))
    v = hurwitz(sysm.A - sysm.B @ K)
    checks.append(Check.of("feedback.hurwitz", "A - BK Hurwitz", v.holds, v.value, v.bound, v.margin,
                           f"spectral abscissa of A - BK = {v.value:.6g} (must be below {v.bound:.2g})"))
    try:
        want = choose_feedback(sysm.A, sysm.B, spec.design.K, decay_rate=beta).K
    except DesignError as exc:
        checks.append(Check.of("gains.K", "gains.K is what design.K gives", False, None, None, None, str(exc)))
        return checks
    gap = float(np.abs(K - want).max() / max(1.0, float(np.abs(want).max())))
    # zero and given K are copied (exactly 0); LQR is recomputed: a few hundred ulps
    tol = 0.0 if isinstance(spec.design.K, np.ndarray) or np.all(want == 0) else LQR_RTOL
    label = "matrix" if isinstance(spec.design.K, np.ndarray) else spec.design.K.value
    checks.append(Check.of("gains.K", "gains.K is what design.K gives", gap <= tol, gap, tol, tol - gap,
                           f"max |K - K(design.K = {label})| / max(1, |K|) = {gap:.3e}"))
    return checks


# ------------------------------------------------------------------ leaderless


def _alpha_checks(doc, spectrum: Spectrum) -> list[Check]:
    """certificates.graph (leaderless): the connectivity alpha and how it was found."""
    graph = doc["certificates"]["graph"]
    alpha = spectrum.least_real_part
    if not spectrum.covered:
        return [Check.of("graph.alpha_certified", "connectivity alpha certified", False, alpha, None, None,
                         spectrum.why or f"ARPACK could not show that the least real part of eig(L) is among the "
                         f"{spectrum.eigenvalues.size} eigenvalues it found")]
    stored_alpha = float(graph["alpha"])
    gap = abs(stored_alpha - alpha)
    tol = eigenvalue_rtol(alpha)
    return [Check.of("graph.alpha", "certificates.graph.alpha reproduced", gap <= tol, stored_alpha, alpha,
                     tol - gap, f"stored {stored_alpha:.9g}, recomputed {alpha:.9g} ({spectrum.method})"),
            Check.of("graph.method", "certificates.graph.method reproduced", graph["method"] == spectrum.method,
                     None, None, None, f"stored {graph['method']!r}, recomputed {spectrum.method!r}")]


def _leaderless_checks(doc, problem: Rebuilt, spectrum: Spectrum) -> list[Check]:
    """cdr-gains/1: Theorem 4 certifies c, and the exact error abscissa is a claim."""
    spec, A_H, H = problem.spec, problem.A_H, problem.H
    checks = _alpha_checks(doc, spectrum)
    if not spectrum.covered:
        return checks
    alpha = spectrum.least_real_part
    c = float(doc["gains"]["c"])
    checks.extend(coupling_checks_lemma3(doc, spec, Mode.LEADERLESS, c, 1.0 / alpha, "Theorem 4: c alpha >= 1"))
    if spectrum.complete:
        name, scope = "error dynamics Hurwitz (exact)", "all nonzero eigenvalues of L"
    else:
        name = "error dynamics Hurwitz (partial)"
        scope = f"the {spectrum.eigenvalues.size} eigenvalues of L nearest 0 only (Theorem 4 covers the rest)"
    checks.extend(guarded("error_dynamics", "error dynamics",
                           lambda: error_dynamics_checks(doc, A_H, gain_matrix(doc), H, c, spectrum, name, scope)))
    return checks


def _fixed_gain_checks(doc, problem: Rebuilt, spectrum: Spectrum | None) -> list[Check]:
    """cdr-gains/2: the lemma3 evidence in certificates.graph, then every coupling claim."""
    spec = problem.spec
    if spec.design.mode is Mode.LEADER_FOLLOWER:
        lbar, followers = follower_block(problem.lap, spec.design.leader)
        checks = lemma3_graph_checks(doc, problem, lbar, followers)
        graph = doc["certificates"]["graph"]
        r0 = float(graph["r0"])
        lemma3_c_min = 2.0 * float(max(graph["P"])) / r0 if r0 > 0 else None
        what = "2 p_max / r0 of the stored P and r0"
        matrix = lbar
    else:
        checks = _alpha_checks(doc, spectrum)
        lemma3_c_min = 1.0 / spectrum.least_real_part if spectrum.covered else None
        what = "1 / alpha"
        matrix = problem.lap
    if lemma3_c_min is not None:
        checks.append(graph_c_min_check(doc, spec.design.mode, lemma3_c_min, f"{what} ="))
    checks.extend(guarded("coupling", "coupling", lambda: coupling_checks(
        doc, spec, problem.A_H, problem.H, gain_matrix(doc), matrix, lemma3_c_min)))
    if spec.design.mode is Mode.LEADER_FOLLOWER:
        checks.extend(guarded("transient", "transient and string claims", lambda: transient_checks(
            doc, spec, problem.A_H, problem.H, gain_matrix(doc), matrix)))
    return checks


# ------------------------------------------------------------------ adaptive


def _adaptive_checks(doc, spec, spectrum: Spectrum | None) -> list[Check]:
    c0 = float(doc["gains"]["c0"])
    want = spec.design.c0
    graph = doc["certificates"]["graph"]
    checks = [above("adaptive.c0_positive", "Theorem 5: c0 > 0", c0, 0.0, f"c0 = {c0:.6g}"),
              Check.of("gains.c0", "gains.c0 is design.c0", c0 == want, c0, want, None,
                       f"gains.c0 = {c0:.9g}, design.c0 = {want:.9g}"),
              Check.of("graph.c0", "certificates.graph.c0 is gains.c0", graph["c0"] == c0, graph["c0"], c0, None,
                       f"certificates.graph.c0 = {graph['c0']!r}, gains.c0 = {c0!r}")]
    alpha = None if spectrum is None else spectrum.least_real_part
    stored = graph["alpha"]
    if stored is None or alpha is None:
        same = stored is None and alpha is None
    else:
        same = abs(stored - alpha) <= eigenvalue_rtol(alpha)
    checks.append(Check.of("graph.alpha", "certificates.graph.alpha reproduced (informs 1 / alpha)", same,
                           stored, alpha, None, f"stored {stored!r}, recomputed {alpha!r}"))
    return checks


# ------------------------------------------------------------------ the judge


def info_sections() -> dict[str, list[str]]:
    """The informational fields of :data:`INFORMATIONAL`, grouped by top-level section."""
    groups: dict[str, list[str]] = {}
    for path in INFORMATIONAL:
        groups.setdefault(path.split(".")[0].split("[")[0], []).append(path)
    return groups


def _info_checks() -> list[Check]:
    """One ``info:<section>`` entry per section holding informational fields."""
    out = []
    for section, paths in info_sections().items():
        what = "; ".join(f"{p}: {INFORMATIONAL[p]}" for p in paths)
        out.append(Check.info(f"info:{section}", f"{', '.join(paths)} (informational)", None,
                              f"not claims, not re-checked: {what}"))
    return out


def check_document(doc: dict, spec) -> CheckReport:
    """Every check of a gains document against the (already parsed) embedded spec.

    Parameters
    ----------
    doc : dict
        The parsed ``gains.json``.
    spec : cdr_design.spec.Spec
        Parsed from ``doc["spec"]``.

    Raises
    ------
    SpecError
        The document breaks the schema of :mod:`cdr_design.gains.format` (exit 2).
        A well-formed document never raises: every failure is a FAIL check.
    """
    validate_document(doc, spec)
    legacy = doc["format"] == LEGACY_FORMAT  # cdr-gains/1, read with its own meaning
    beta = spec.design.decay_rate or 0.0
    sysm = spec.system
    A_H, H = augmented(sysm.A, sysm.D, sysm.S)
    adjacency = spec.graph.adjacency()
    problem = Rebuilt(spec, A_H, H, adjacency, laplacian(adjacency))
    mode = spec.design.mode
    checks: list[Check] = [Check.of("mode", "mode matches the spec", doc["mode"] == mode.value, None, None, None,
                                    f"document mode {doc['mode']!r}, spec design.mode {mode.value!r}")]

    state: dict = {}

    def assumptions():
        expected = assumption_list(spec, A_H, H, adjacency)
        graph_ok = all(a.holds for a in expected[3:])
        spectrum = None
        if graph_ok and mode is not Mode.LEADER_FOLLOWER:  # Assumption 3 with its margin, alpha
            spectrum = nonzero_spectrum(problem.lap, symmetric=True if mode is Mode.ADAPTIVE else None)
            expected = assumption_list(spec, A_H, H, adjacency, spectrum.least_real_part)
        state.update(graph_ok=graph_ok, spectrum=spectrum, failed=[a for a in expected[3:] if not a.holds])
        return _assumption_checks(doc, problem, expected)

    checks.extend(guarded("assumptions", "assumptions", assumptions))
    checks.extend(guarded("feedback", "feedback", lambda: _feedback_checks(doc, spec, beta)))
    checks.extend(guarded("observer", "observer", lambda: _observer_checks(doc, A_H, H, beta, legacy)))
    if not legacy and spec.design.gain_bound is not None:
        checks.extend(guarded("gain", "gain bound", lambda: gain_checks(doc, spec, gain_matrix(doc))))

    if doc["mode"] != mode.value:
        checks.append(Check.skipped("graph", "graph certificates",
                                    f"not run: the document is for mode {doc['mode']!r}, its spec for {mode.value!r}"))
    elif not state.get("graph_ok", False):
        why = "; ".join(f"Assumption {a.key} fails" for a in state.get("failed", [])) or "the assumptions could not be checked"
        checks.append(Check.skipped("graph", "graph certificates",
                                    f"not run: {why}, and the graph certificates rest on it"))
    elif mode is not Mode.ADAPTIVE and not legacy:
        checks.extend(guarded("graph", f"{mode.value} graph", lambda: _fixed_gain_checks(doc, problem, state["spectrum"])))
    elif mode is Mode.LEADERLESS:
        checks.extend(guarded("graph", "leaderless graph", lambda: _leaderless_checks(doc, problem, state["spectrum"])))
    elif mode is Mode.LEADER_FOLLOWER:
        checks.extend(guarded("graph", "leader-follower graph", lambda: leader_follower_checks(doc, problem)))
    else:
        checks.extend(guarded("graph", "adaptive graph", lambda: _adaptive_checks(doc, spec, state["spectrum"])))
    checks.extend(_info_checks())
    return CheckReport(tuple(checks))
