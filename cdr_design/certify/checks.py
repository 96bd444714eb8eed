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

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from cdr_design.certify.evidence import CertificateReport, Check, Status
from cdr_design.synthesis.assumptions import (AssumptionCheck, assumption1, assumption2, assumption3,
                                           graph_assumptions, lemma1)
from cdr_design.synthesis.coupling import DEFAULT_C_FACTOR, c_rtol, default_c, error_abscissa
from cdr_design.synthesis.feedback import choose_feedback
from cdr_design.synthesis.graph import (DENSE_LIMIT, Spectrum, follower_block, laplacian, nonsingular_spectrum,
                                     nonzero_spectrum)
from cdr_design.synthesis.lemma3 import Lemma3Result, certified_r0, lemma3, recipe_p
from cdr_design.synthesis.observer import augmented, lmi_matrix
from cdr_design.errors import DesignError, InputError
from cdr_design.certify.coupling_checks import coupling_checks, gain_checks, observer_rate_checks
from cdr_design.gains.format import INFORMATIONAL, LEGACY_FORMAT, json_safe
from cdr_design.gains.reader import validate_document
from cdr_design.rules import (LQR_RTOL, MATCHED_RTOL, RECIPE_RTOL, abscissa_rounding, coupling, digits,
                              eig_rounding, eigenvalue_rtol, hurwitz, negative_definite, no_worse_than,
                              observer_gain_residual, positive_definite, q_symmetry, reproduced,
                              stored_abscissa, stored_eigenvalue, symmetrise)
from cdr_design.spec import Mode, Recipe

__all__ = ["Check", "CertificateReport", "Status", "check_document", "assumption_list", "info_sections"]

#: Exceptions a numerical step may raise on a well-typed but hostile document.
_NUMERICAL = (np.linalg.LinAlgError, ValueError, ArithmeticError, RuntimeError, DesignError)


def _below(key: str, name: str, value: float, bound: float, detail: str) -> Check:
    """Holds iff value < bound strictly."""
    return Check.of(key, name, bool(value < bound), value, bound, bound - value, detail)


def _above(key: str, name: str, value: float, bound: float, detail: str) -> Check:
    """Holds iff value > bound strictly."""
    return Check.of(key, name, bool(value > bound), value, bound, value - bound, detail)


def _guarded(key: str, name: str, step) -> list[Check]:
    """Run a step; a numerical failure becomes one FAIL check ``<key>.numerical``."""
    try:
        return list(step())
    except InputError:
        raise  # bad input stays exit 2; it is not a failed claim
    except _NUMERICAL as exc:
        reason = getattr(exc, "message", None) or f"{type(exc).__name__}: {exc}"
        return [Check.of(f"{key}.numerical", f"{name}: numerical failure", False, None, None, None,
                         f"the check could not be carried out on the stored numbers: {reason}")]


def assumption_list(spec, A_H: np.ndarray, H: np.ndarray, adjacency, alpha: float | None = None
                    ) -> list[AssumptionCheck]:
    """The assumptions a document of ``spec`` lists, in order: 1, 2, Lemma 1, then the graph's
    (6; or 3 with the connectivity ``alpha``, and 5 for adaptive)."""
    sysm = spec.system
    return [assumption1(sysm.B, sysm.F, sysm.D), assumption2(sysm.S, sysm.D), lemma1(A_H, H)] + \
        graph_assumptions(spec.design.mode, adjacency, spec.graph.agents, spec.design.leader, alpha)


@dataclass(frozen=True)
class _Problem:
    """What the checks rebuild from the embedded spec."""

    spec: object
    A_H: np.ndarray
    H: np.ndarray
    adjacency: object
    lap: object


# ------------------------------------------------------------------ assumptions


def _assumption_scale(spec, key: str, number: str) -> float:
    """The magnitude a stored assumption number lives on (for :func:`rules.reproduced`)."""
    if number in ("max_abs_real_part", "min_eigenvalue_separation", "eigenvalues"):
        return max(1.0, float(np.linalg.norm(spec.system.S, 2)))
    return 1.0  # the margins are scale-free (relative residuals, PBH margins) or alpha (max(1, |alpha|))


def _same_number(stored, expected, scale: float) -> tuple[bool, str]:
    if stored is None or expected is None:
        return stored is expected, f"stored {stored!r}, recomputed {expected!r}"
    if isinstance(expected, bool) or isinstance(stored, bool):
        return stored is expected, f"stored {stored!r}, recomputed {expected!r}"
    if isinstance(expected, int) and isinstance(stored, int):
        return stored == expected, f"stored {stored}, recomputed {expected}"
    v = reproduced(stored, expected, scale)
    return v.holds, f"stored {digits(stored)}, recomputed {digits(expected)} (tolerance {v.bound:.2g})"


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
            same, why = _same_number(stored[field], value, scale)
        if not same:
            problems.append(f"{field}: {why}")
    return Check.of(key, name, not problems, None, None, None,
                    "; ".join(problems) if problems else
                    "assumption, title, holds, margin and numbers as recomputed (detail is prose: informational)")


def _assumption_checks(doc: dict, problem: _Problem, expected: list[AssumptionCheck]) -> list[Check]:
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


# ------------------------------------------------------------------ gains and observer


def _coupling_checks(doc, spec, mode: Mode, c: float, c_min: float, theorem: str) -> list[Check]:
    required = c_rtol(mode)
    v = coupling(c, c_min, required)
    checks = [Check.of("coupling", theorem, v.holds, v.value, required, v.margin,
                       f"c = {digits(c)}, c_min = {digits(c_min)}, c / c_min - 1 = {v.value:.3e} "
                       f"(must exceed {required:.2g})")]
    want = spec.design.c if spec.design.c is not None else default_c(c_min)
    source = "design.c" if spec.design.c is not None else f"{DEFAULT_C_FACTOR} x c_min (design.c omitted)"
    gap = abs(c - want) / want
    tol = 0.0 if spec.design.c is not None else required
    checks.append(Check.of("gains.c", "gains.c is what the spec gives", gap <= tol, gap, tol, tol - gap,
                           f"gains.c = {c:.9g}, {source} = {want:.9g}"))
    checks.append(_graph_c_min_check(doc, mode, c_min, "recomputed"))
    return checks


def _graph_c_min_check(doc, mode: Mode, c_min: float, what: str) -> Check:
    """``certificates.graph.c_min`` against lemma3's c_min re-derived, to the coupling rule's tolerance."""
    stored = float(doc["certificates"]["graph"]["c_min"])
    gap = abs(stored - c_min) / c_min
    tol = c_rtol(mode)
    return Check.of("graph.c_min", "certificates.graph.c_min reproduced", gap <= tol, stored, c_min, tol - gap,
                    f"stored {stored:.9g}, {what} {c_min:.9g}")


def _observer_checks(doc: dict, A_H: np.ndarray, H: np.ndarray, beta: float, release2: bool) -> list[Check]:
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
    if release2:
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


# ------------------------------------------------------------------ error dynamics


def _error_dynamics_checks(doc, A_H, G, H, c, spectrum: Spectrum, name: str, scope: str) -> list[Check]:
    ea = error_abscissa(A_H, G, H, c, spectrum.eigenvalues)
    rounding = abscissa_rounding(A_H, G, H, c, spectrum.eigenvalues)
    detail = f"max spectral abscissa of A_H - c lambda G H over {scope} = {ea:.6g}"
    if abs(ea) <= rounding:
        # not resolvable at this scale: this exact check is a cross-check of the Lyapunov
        # certificate above (Theorem 4 or 6 with LMI (4)), which it must never veto
        checks = [Check.skipped("error_dynamics", name,
                                f"{detail}, within its rounding bound {rounding:.2g} (the scale of "
                                "c |lambda| ||G H||): not resolvable in floating point at this scale; "
                                "the Lyapunov certificate above stands on its own")]
    else:
        checks = [_below("error_dynamics", name, ea, -rounding, detail)]
    stored = doc["certificates"]["error_dynamics"]
    value = float(stored["spectral_abscissa"])
    v = stored_abscissa(value, ea, A_H, G, H, c, spectrum.eigenvalues)
    checks.append(Check.of("error_dynamics.spectral_abscissa",
                           "certificates.error_dynamics.spectral_abscissa reproduced", v.holds, value, ea,
                           v.margin, f"stored {digits(value)}, recomputed {digits(ea)} (tolerance {v.bound:.2g}: "
                                     "sqrt(eps) of the scale of A_H - c lambda G H)"))
    used, exact = stored["eigenvalues_used"], stored["exact"]
    same = used == spectrum.eigenvalues.size and exact is bool(spectrum.complete)
    checks.append(Check.of("error_dynamics.scope", "certificates.error_dynamics scope reproduced", same, None, None,
                           None, f"stored exact = {exact}, eigenvalues_used = {used}; recomputed exact = "
                                 f"{bool(spectrum.complete)}, {spectrum.eigenvalues.size} eigenvalues"))
    return checks


def _gain_matrix(doc) -> np.ndarray:
    return np.vstack([np.array(doc["gains"]["G_x"], dtype=float), np.array(doc["gains"]["G_w"], dtype=float)])


# ------------------------------------------------------------------ leaderless


def _alpha_checks(doc, spectrum: Spectrum) -> list[Check]:
    """certificates.graph (leaderless): the connectivity alpha and how it was found."""
    graph = doc["certificates"]["graph"]
    alpha = spectrum.least_real_part
    if not spectrum.covered:
        return [Check.of("graph.alpha_certified", "connectivity alpha certified", False, alpha, None, None,
                         f"ARPACK could not show that the least real part of eig(L) is among the "
                         f"{spectrum.eigenvalues.size} eigenvalues it found")]
    stored_alpha = float(graph["alpha"])
    gap = abs(stored_alpha - alpha)
    tol = eigenvalue_rtol(alpha)
    return [Check.of("graph.alpha", "certificates.graph.alpha reproduced", gap <= tol, stored_alpha, alpha,
                     tol - gap, f"stored {stored_alpha:.9g}, recomputed {alpha:.9g} ({spectrum.method})"),
            Check.of("graph.method", "certificates.graph.method reproduced", graph["method"] == spectrum.method,
                     None, None, None, f"stored {graph['method']!r}, recomputed {spectrum.method!r}")]


def _leaderless_checks(doc, problem: _Problem, spectrum: Spectrum) -> list[Check]:
    """cdr-gains/1: Theorem 4 certifies c, and the exact error abscissa is a claim."""
    spec, A_H, H = problem.spec, problem.A_H, problem.H
    checks = _alpha_checks(doc, spectrum)
    if not spectrum.covered:
        return checks
    alpha = spectrum.least_real_part
    c = float(doc["gains"]["c"])
    checks.extend(_coupling_checks(doc, spec, Mode.LEADERLESS, c, 1.0 / alpha, "Theorem 4: c alpha >= 1"))
    if spectrum.complete:
        name, scope = "error dynamics Hurwitz (exact)", "all nonzero eigenvalues of L"
    else:
        name = "error dynamics Hurwitz (partial)"
        scope = f"the {spectrum.eigenvalues.size} eigenvalues of L nearest 0 only (Theorem 4 covers the rest)"
    checks.extend(_guarded("error_dynamics", "error dynamics",
                           lambda: _error_dynamics_checks(doc, A_H, _gain_matrix(doc), H, c, spectrum, name, scope)))
    return checks


# ------------------------------------------------------------------ leader-follower


def _sym_scale(lbar: sp.csr_array, p: np.ndarray) -> float:
    """An upper bound on ||P Lbar + Lbar' P||_2: 2 p_max ||Lbar||_1 ... (for reproduced r0)."""
    col_sums = np.asarray(abs(lbar).sum(axis=0)).ravel()
    row_sums = np.asarray(abs(lbar).sum(axis=1)).ravel()
    return 2.0 * float(np.abs(p).max()) * float(max(col_sums.max(), row_sums.max()))


def _tried_expected(spec, lbar, p_stored) -> tuple[Recipe, list[tuple], dict]:
    """The recipe the spec's design.recipe chooses, the entries ``tried`` must hold, as
    (recipe, r0, c_min, valid, lambda_min), and the P each closed-form recipe tried gives
    (recipe -> P, so that P is not derived twice).  DesignError when the requested
    closed-form recipe is not valid on this graph."""
    wanted = spec.design.recipe
    if wanted is Recipe.OPTIMAL:  # an SDP: the stored P is evaluated, not re-derived
        bound, _, lam = certified_r0(lbar, p_stored)
        c_min = 2.0 * float(p_stored.max()) / bound if bound > 0 else None
        return Recipe.OPTIMAL, [(Recipe.OPTIMAL, bound, c_min, bool(bound > 0), lam)], {}
    chosen, tried = lemma3(lbar, wanted)
    rows = [(t.recipe, t.r0, t.c_min if np.isfinite(t.c_min) else None, t.valid, t.lambda_min) for t in tried]
    return chosen.recipe, rows, {t.recipe: t.p for t in tried}


def _tried_checks(graph: dict, rows: list[tuple], scale: float) -> list[Check]:
    stored = graph["tried"]
    names = [e["recipe"] for e in stored]
    want = [r[0].value for r in rows]
    checks = [Check.of("lemma3.tried", "certificates.graph.tried lists the recipes evaluated", names == want,
                       None, None, None, f"stored {names}, design.recipe evaluates {want}")]
    if names != want:
        return checks
    for entry, (recipe, r0, c_min, valid, lam) in zip(stored, rows):
        problems = []
        for field, value, sc in (("r0", r0, scale), ("lambda_min", lam, scale),
                                 ("c_min", c_min, abs(c_min) if c_min else 1.0)):
            same, why = _same_number(entry[field], json_safe(value), sc)
            if not same:
                problems.append(f"{field}: {why}")
        if entry["valid"] is not bool(valid):
            problems.append(f"valid: stored {entry['valid']}, recomputed {bool(valid)}")
        checks.append(Check.of(f"lemma3.tried.{recipe.value}", f"tried recipe {recipe.value} re-derived",
                               not problems, None, None, None, "; ".join(problems) or
                               "r0, c_min, valid and lambda_min re-derived from the recipe"))
    return checks


def _closed_forms(lbar) -> list[Lemma3Result]:
    """Every closed-form recipe that is valid on this graph, re-derived in numpy."""
    out = []
    for recipe in (Recipe.PAPER, Recipe.TRANSPOSE, Recipe.QU):
        try:
            out.append(lemma3(lbar, recipe)[0])
        except DesignError:
            continue  # not valid here (paper, on some digraphs)
    return out


def _recipe_checks(doc, spec, lbar, p, r0) -> list[Check]:
    """The stored recipe is the one design.recipe chooses, and it reproduces P (closed forms)
    or beats every valid closed form (``optimal``, an SDP: no solver here)."""
    graph = doc["certificates"]["graph"]
    recipe = Recipe(graph["recipe"])
    checks = []
    try:
        expected, rows, derived = _tried_expected(spec, lbar, p)
    except DesignError as exc:
        return [Check.of("lemma3.recipe", "certificates.graph.recipe is what design.recipe chooses", False,
                         None, None, None, exc.message)]
    checks.append(Check.of("lemma3.recipe", "certificates.graph.recipe is what design.recipe chooses",
                           recipe is expected, None, None, None,
                           f"stored {recipe.value!r}; design.recipe {spec.design.recipe.value!r} "
                           f"chooses {expected.value!r}"))
    checks.extend(_tried_checks(graph, rows, _sym_scale(lbar, p)))
    if recipe is Recipe.OPTIMAL:
        if not r0 > 0:
            return checks
        c_min = 2.0 * float(p.max()) / r0
        worse = []
        shown = []
        for t in _closed_forms(lbar):
            v = no_worse_than(c_min, t.c_min)
            shown.append(f"{t.recipe.value} {t.c_min:.6g}")
            if not v.holds:
                worse.append(t.recipe.value)
        detail = (f"'optimal' is an SDP, not re-derived here; its c_min = 2 p_max / r0 = {c_min:.6g} must not "
                  f"exceed any valid closed-form recipe's (re-derived: {', '.join(shown)})"
                  + (f"; it exceeds {', '.join(worse)}'s" if worse else ""))
        checks.append(Check.of("lemma3.P_recipe", "P is as good as its recipe ('optimal') claims", not worse,
                               c_min, None, None, detail))
        return checks
    want = derived[recipe] if recipe in derived else recipe_p(recipe, lbar)
    gap = float(np.abs(p - want).max() / np.abs(want).max())
    tol = RECIPE_RTOL
    checks.append(Check.of("lemma3.P_recipe", "P reproduced from its recipe", gap <= tol, gap, tol, tol - gap,
                           f"max |P - P({recipe.value})| / max P = {gap:.3e}"))
    return checks


def _lemma3_checks(doc, spec, lbar) -> list[Check]:
    graph = doc["certificates"]["graph"]
    p = np.array(graph["P"], dtype=float)
    r0 = float(graph["r0"])
    checks = [_above("lemma3.P_positive", "P diagonal positive", float(p.min()), 0.0, f"min p_i = {p.min():.6g}"),
              _above("lemma3.r0_positive", "r0 > 0", r0, 0.0, f"r0 = {r0:.6g}")]
    if p.min() > 0:
        bound, method, lam = certified_r0(lbar, p)
        shown = f"lambda_min = {lam:.9g}, " if lam is not None else ""
        checks.append(Check.of("lemma3.inequality", "Lemma 3: P Lbar + Lbar' P >= r0 I", bool(bound >= r0), bound,
                               r0, bound - r0,
                               f"{shown}certified lower bound {bound:.9g} ({method}) >= stored r0 = {r0:.9g}"))
        checks.append(Check.of("lemma3.r0_method", "certificates.graph.r0_method reproduced",
                               graph["r0_method"] == method, None, None, None,
                               f"stored {graph['r0_method']!r}, certified by {method!r}"))
        checks.extend(_guarded("lemma3.recipe", "Lemma 3 recipe", lambda: _recipe_checks(doc, spec, lbar, p, r0)))
    return checks


def _lemma3_graph_checks(doc, problem: _Problem, lbar, followers) -> list[Check]:
    """certificates.graph (leader-follower): the followers and Lemma 3's P, r0 and recipe."""
    spec = problem.spec
    graph = doc["certificates"]["graph"]
    names = [spec.graph.agents[i] for i in followers]
    checks = [Check.of("graph.followers", "certificates.graph.followers are the spec's", graph["followers"] == names,
                       None, None, None, f"stored {graph['followers'][:8]}, the spec's followers {names[:8]}")]
    checks.extend(_guarded("lemma3", "Lemma 3", lambda: _lemma3_checks(doc, spec, lbar)))
    return checks


def _leader_follower_checks(doc, problem: _Problem) -> list[Check]:
    """cdr-gains/1: Theorem 6 with Lemma 3 certifies c, and the exact error abscissa is a claim."""
    spec, A_H, H = problem.spec, problem.A_H, problem.H
    lbar, followers = follower_block(problem.lap, spec.design.leader)
    graph = doc["certificates"]["graph"]
    checks = _lemma3_graph_checks(doc, problem, lbar, followers)
    c, r0 = float(doc["gains"]["c"]), float(graph["r0"])
    if r0 > 0:
        c_min = 2.0 * float(max(graph["P"])) / r0
        checks.extend(_coupling_checks(doc, spec, Mode.LEADER_FOLLOWER, c, c_min, "Theorem 6: c >= 2 p_max / r0"))
    nf = lbar.shape[0]
    spectrum = nonsingular_spectrum(lbar)
    if spectrum is None:
        checks.append(Check.skipped("error_dynamics", "error dynamics: exact check",
                                    f"not run above {DENSE_LIMIT} followers: {nf} followers: only Theorem 6's "
                                    "Lyapunov certificate (the checks above) stands for the error dynamics"))
        return checks
    checks.extend(_guarded("error_dynamics", "error dynamics", lambda: _error_dynamics_checks(
        doc, A_H, _gain_matrix(doc), H, c, spectrum, "error dynamics Hurwitz (exact)", "all eigenvalues of Lbar")))
    return checks


def _fixed_gain_checks(doc, problem: _Problem, spectrum: Spectrum | None) -> list[Check]:
    """cdr-gains/2: the lemma3 evidence in certificates.graph, then every coupling claim."""
    spec = problem.spec
    if spec.design.mode is Mode.LEADER_FOLLOWER:
        lbar, followers = follower_block(problem.lap, spec.design.leader)
        checks = _lemma3_graph_checks(doc, problem, lbar, followers)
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
        checks.append(_graph_c_min_check(doc, spec.design.mode, lemma3_c_min, f"{what} ="))
    checks.extend(_guarded("coupling", "coupling", lambda: coupling_checks(
        doc, spec, problem.A_H, problem.H, _gain_matrix(doc), matrix, lemma3_c_min)))
    return checks


# ------------------------------------------------------------------ adaptive


def _adaptive_checks(doc, spec, spectrum: Spectrum | None) -> list[Check]:
    c0 = float(doc["gains"]["c0"])
    want = spec.design.c0
    graph = doc["certificates"]["graph"]
    checks = [_above("adaptive.c0_positive", "Theorem 5: c0 > 0", c0, 0.0, f"c0 = {c0:.6g}"),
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


def check_document(doc: dict, spec) -> CertificateReport:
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
    release2 = doc["format"] != LEGACY_FORMAT
    beta = spec.design.decay_rate or 0.0
    sysm = spec.system
    A_H, H = augmented(sysm.A, sysm.D, sysm.S)
    adjacency = spec.graph.adjacency()
    problem = _Problem(spec, A_H, H, adjacency, laplacian(adjacency))
    mode = spec.design.mode
    checks: list[Check] = [Check.of("mode", "mode matches the spec", doc["mode"] == mode.value, None, None, None,
                                    f"document mode {doc['mode']!r}, spec design.mode {mode.value!r}")]

    state: dict = {}

    def assumptions():
        expected = assumption_list(spec, A_H, H, adjacency)
        graph_ok = all(a.holds for a in expected[3:])
        spectrum = None
        if graph_ok and mode is not Mode.LEADER_FOLLOWER:
            spectrum = nonzero_spectrum(problem.lap, symmetric=True if mode is Mode.ADAPTIVE else None)
            expected = [assumption3(adjacency, spec.graph.agents, spectrum.least_real_part) if a.key == "3" else a
                        for a in expected]
        state.update(graph_ok=graph_ok, spectrum=spectrum, failed=[a for a in expected[3:] if not a.holds])
        return _assumption_checks(doc, problem, expected)

    checks.extend(_guarded("assumptions", "assumptions", assumptions))
    checks.extend(_guarded("feedback", "feedback", lambda: _feedback_checks(doc, spec, beta)))
    checks.extend(_guarded("observer", "observer", lambda: _observer_checks(doc, A_H, H, beta, release2)))
    if release2 and spec.design.gain_bound is not None:
        checks.extend(_guarded("gain", "gain bound", lambda: gain_checks(doc, spec, _gain_matrix(doc))))

    if doc["mode"] != mode.value:
        checks.append(Check.skipped("graph", "graph certificates",
                                    f"not run: the document is for mode {doc['mode']!r}, its spec for {mode.value!r}"))
    elif not state.get("graph_ok", False):
        why = "; ".join(f"Assumption {a.key} fails" for a in state.get("failed", [])) or "the assumptions could not be checked"
        checks.append(Check.skipped("graph", "graph certificates",
                                    f"not run: {why}, and the graph certificates rest on it"))
    elif mode is not Mode.ADAPTIVE and release2:
        checks.extend(_guarded("graph", f"{mode.value} graph", lambda: _fixed_gain_checks(doc, problem, state["spectrum"])))
    elif mode is Mode.LEADERLESS:
        checks.extend(_guarded("graph", "leaderless graph", lambda: _leaderless_checks(doc, problem, state["spectrum"])))
    elif mode is Mode.LEADER_FOLLOWER:
        checks.extend(_guarded("graph", "leader-follower graph", lambda: _leader_follower_checks(doc, problem)))
    else:
        checks.extend(_guarded("graph", "adaptive graph", lambda: _adaptive_checks(doc, spec, state["spectrum"])))
    checks.extend(_info_checks())
    return CertificateReport(tuple(checks))
