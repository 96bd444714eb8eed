"""Re-check every certificate of a gains document, without cvxpy.

Everything is rebuilt from the spec embedded in the document (A_H, H, L, Lbar and
their spectra), never from derived numbers stored beside it; the stored numbers
are only what is being judged.  Each ``Check`` carries the number it rests on,
the bound it is compared with and the margin left; a margin that is zero within
rounding fails.  ``cdr-design`` runs the same checks on its own output before it
writes it, so the design and the verifier share one judge.
"""

from __future__ import annotations

import numpy as np

from cdr_design.certify.evidence import CertificateReport, Check, Status
from cdr_design.design.assumptions import assumption1, assumption2, graph_assumptions
from cdr_design.design.coupling import DEFAULT_C_FACTOR, c_rtol, default_c, error_abscissa
from cdr_design.design.feedback import choose_feedback
from cdr_design.design.graph import DENSE_LIMIT, follower_block, laplacian, nonsingular_spectrum, nonzero_spectrum
from cdr_design.design.lemma3 import RECIPES, certified_r0, recipe_p
from cdr_design.design.observer import augmented, lmi_matrix
from cdr_design.errors import DesignError
from cdr_design.gains.format import MODE_KEYS, REQUIRED_KEYS
from cdr_design.rules import (LQR_RTOL, MATCHED_RTOL, RECIPE_RTOL, abscissa_rounding, coupling, digits,
                              eig_rounding, eigenvalue_rtol, hurwitz, negative_definite,
                              observer_gain_residual, positive_definite, q_symmetry, stored_eigenvalue,
                              symmetrise)
from cdr_design.spec import Mode, Recipe

__all__ = ["Check", "CertificateReport", "Status", "check_document"]


def _below(key: str, name: str, value: float, bound: float, detail: str) -> Check:
    """Holds iff value < bound strictly."""
    return Check.of(key, name, bool(value < bound), value, bound, bound - value, detail)


def _above(key: str, name: str, value: float, bound: float, detail: str) -> Check:
    """Holds iff value > bound strictly."""
    return Check.of(key, name, bool(value > bound), value, bound, value - bound, detail)


class _Missing(Exception):
    def __init__(self, check: Check):
        self.check = check


def _get(doc: dict, path: str):
    node = doc
    for part in path.split("."):
        if not isinstance(node, dict) or part not in node:
            raise _Missing(Check.of(f"present:{path}", f"{path} present", False, None, None, None,
                                 f"the gains file has no '{path}'"))
        node = node[part]
    return node


def _array(doc: dict, path: str, shape: tuple[int, ...]) -> np.ndarray:
    raw = _get(doc, path)
    try:
        arr = np.array(raw, dtype=float)
    except (TypeError, ValueError):
        arr = None
    if arr is None or arr.shape != shape or not np.all(np.isfinite(arr)):
        found = "non-numeric" if arr is None else ("x".join(map(str, arr.shape)) or "scalar")
        raise _Missing(Check.of(f"well-formed:{path}", f"{path} well-formed", False, None, None, None,
                             f"'{path}' must be a finite {' x '.join(map(str, shape))} array, found {found}"))
    return arr


def _scalar(doc: dict, path: str) -> float:
    raw = _get(doc, path)
    if isinstance(raw, bool) or not isinstance(raw, (int, float)) or not np.isfinite(raw):
        raise _Missing(Check.of(f"well-formed:{path}", f"{path} well-formed", False, None, None, None,
                             f"'{path}' must be a finite number, found {raw!r}"))
    return float(raw)


def _coupling_checks(doc, spec, mode: str, c: float, c_min: float, theorem: str) -> list[Check]:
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
    stored = _scalar(doc, "certificates.graph.c_min")
    gap = abs(stored - c_min) / c_min
    tol = required
    checks.append(Check.of("graph.c_min", "certificates.graph.c_min reproduced", gap <= tol, stored, c_min, tol - gap,
                        f"stored {stored:.9g}, recomputed {c_min:.9g}"))
    return checks


def _observer_checks(doc: dict, A_H: np.ndarray, H: np.ndarray, n: int, s: int) -> list[Check]:
    k = n + s
    Q = _array(doc, "certificates.observer.Q", (k, k))
    G_x = _array(doc, "gains.G_x", (n, n))
    G_w = _array(doc, "gains.G_w", (s, n))
    checks = []
    v = q_symmetry(Q)
    checks.append(Check.of("observer.Q_symmetric", "Q symmetric", v.holds, v.value, v.bound, v.margin,
                           f"||Q - Q'||_1 = {v.value:.3e} (rounding allows {v.bound:.1e})"))
    Qs = symmetrise(Q)
    pd = positive_definite(Qs)
    checks.append(Check.of("observer.Q_positive", "Q > 0", pd.holds, pd.value, pd.bound, pd.margin,
                           f"lambda_min(Q) = {pd.value:.6g} (must exceed the rounding bound {pd.bound:.2g})"))
    M = lmi_matrix(Qs, A_H, H)
    nd = negative_definite(M)
    checks.append(Check.of("observer.lmi", "LMI (4): Q A_H + A_H' Q - 2 H'H < 0", nd.holds, nd.value, nd.bound,
                           nd.margin, f"lambda_max = {nd.value:.6g} (must be below {nd.bound:.2g})"))
    G = np.vstack([G_x, G_w])
    v = observer_gain_residual(Q, G, H)
    checks.append(Check.of("observer.G", "G = Q^-1 H' (G_x, G_w)", v.holds, v.value, v.bound, v.margin,
                           f"||Q G - H'|| / (||Q|| ||G||) = {v.value:.3e} (rounding allows {v.bound:.1e})"))
    stored = {"lmi_max_eig": (nd.value, eig_rounding(M)), "Q_min_eig": (pd.value, eig_rounding(Qs))}
    for key, (recomputed, rounding) in stored.items():
        value = _scalar(doc, f"certificates.observer.{key}")
        v = stored_eigenvalue(value, recomputed, rounding)
        checks.append(Check.of(f"observer.{key}", f"certificates.observer.{key} reproduced", v.holds, value,
                               recomputed, v.margin, f"stored {digits(value)}, recomputed {digits(recomputed)}"))
    return checks


def _feedback_checks(doc: dict, spec) -> tuple[list[Check], np.ndarray]:
    sysm = spec.system
    K = _array(doc, "gains.K", (sysm.m, sysm.n))
    F = _array(doc, "gains.F", (sysm.m, sysm.s))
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
        want = choose_feedback(sysm.A, sysm.B, spec.design.K).K
    except DesignError as exc:
        checks.append(Check.of("gains.K", "gains.K is what design.K gives", False, None, None, None, str(exc)))
        return checks, K
    gap = float(np.abs(K - want).max() / max(1.0, float(np.abs(want).max())))
    # zero and given K are copied (exactly 0); LQR is recomputed: a few hundred ulps
    tol = 0.0 if isinstance(spec.design.K, np.ndarray) or np.all(want == 0) else LQR_RTOL
    checks.append(Check.of("gains.K", "gains.K is what design.K gives", gap <= tol, gap, tol, tol - gap,
                        f"max |K - K(design.K = {_k_label(spec.design.K)})| / max(1, |K|) = {gap:.3e}"))
    return checks, K


def _k_label(choice) -> str:
    return "matrix" if isinstance(choice, np.ndarray) else str(choice)


def _assumption_checks(spec, adjacency, names) -> list[Check]:
    listed = [assumption2(spec.system.S, spec.system.D)] + graph_assumptions(
        spec.design.mode, adjacency, names, spec.design.leader)
    return [Check.of(f"assumption:{a.key}", f"Assumption {a.key}", a.holds, a.margin, None, None, a.detail) for a in listed]


def _leaderless_checks(doc, spec, lap, A_H, G, H) -> list[Check]:
    spec_ = nonzero_spectrum(lap)
    alpha = spec_.least_real_part
    c = _scalar(doc, "gains.c")
    stored_alpha = _scalar(doc, "certificates.graph.alpha")
    checks = []
    if not spec_.covered:
        return [Check.of("graph.alpha_certified", "connectivity alpha certified", False, alpha, None, None,
                      f"ARPACK could not show that the least real part of eig(L) is among the "
                      f"{spec_.eigenvalues.size} eigenvalues it found")]
    gap = abs(stored_alpha - alpha)
    tol = eigenvalue_rtol(alpha)
    checks.append(Check.of("graph.alpha", "certificates.graph.alpha reproduced", gap <= tol, stored_alpha, alpha, tol - gap,
                        f"stored {stored_alpha:.9g}, recomputed {alpha:.9g} ({spec_.method})"))
    checks.extend(_coupling_checks(doc, spec, Mode.LEADERLESS, c, 1.0 / alpha, "Theorem 4: c alpha >= 1"))
    ea = error_abscissa(A_H, G, H, c, spec_.eigenvalues)
    if spec_.complete:
        name, scope = "error dynamics Hurwitz (exact)", "all nonzero eigenvalues of L"
    else:
        name = "error dynamics Hurwitz (partial)"
        scope = f"the {spec_.eigenvalues.size} eigenvalues of L nearest 0 only (Theorem 4 covers the rest)"
    checks.append(_below("error_dynamics", name, ea, -abscissa_rounding(A_H, G, H, c, spec_.eigenvalues),
                         f"max spectral abscissa of A_H - c lambda G H over {scope} = {ea:.6g}"))
    return checks


def _leader_follower_checks(doc, spec, lap, A_H, G, H) -> list[Check]:
    lbar, _ = follower_block(lap, spec.design.leader)
    nf = lbar.shape[0]
    p = _array(doc, "certificates.graph.P", (nf,))
    r0 = _scalar(doc, "certificates.graph.r0")
    c = _scalar(doc, "gains.c")
    checks = [_above("lemma3.P_positive", "P diagonal positive", float(p.min()), 0.0, f"min p_i = {p.min():.6g}")]
    checks.append(_above("lemma3.r0_positive", "r0 > 0", r0, 0.0, f"r0 = {r0:.6g}"))
    if p.min() > 0:
        bound, method, lam = certified_r0(lbar, p)
        shown = f"lambda_min = {lam:.9g}, " if lam is not None else ""
        checks.append(Check.of("lemma3.inequality", "Lemma 3: P Lbar + Lbar' P >= r0 I", bool(bound >= r0), bound, r0, bound - r0,
                            f"{shown}certified lower bound {bound:.9g} ({method}) >= stored r0 = {r0:.9g}"))
    checks.extend(_recipe_checks(doc, spec, lbar, p))
    if r0 > 0:
        c_min = 2.0 * float(p.max()) / r0
        checks.extend(_coupling_checks(doc, spec, Mode.LEADER_FOLLOWER, c, c_min, "Theorem 6: c >= 2 p_max / r0"))
    spec_ = nonsingular_spectrum(lbar)
    if spec_ is None:
        checks.append(Check.skipped("error_dynamics", "error dynamics: exact check",
                            f"not run above {DENSE_LIMIT} followers: {nf} followers: only Theorem 6's Lyapunov certificate (the checks above) "
                            "stands for the error dynamics"))
        return checks
    ea = error_abscissa(A_H, G, H, c, spec_.eigenvalues)
    checks.append(_below("error_dynamics", "error dynamics Hurwitz (exact)", ea, -abscissa_rounding(A_H, G, H, c, spec_.eigenvalues),
                         f"max spectral abscissa of A_H - c lambda G H over all eigenvalues of "
                         f"Lbar = {ea:.6g}"))
    return checks


def _recipe_checks(doc, spec, lbar, p) -> list[Check]:
    """The stored recipe is a known one, and (unless 'optimal', an SDP) reproduces P."""
    raw = _get(doc, "certificates.graph.recipe")
    names = [r.value for r in RECIPES]
    if raw not in names:
        return [Check.of("lemma3.recipe_known", "certificates.graph.recipe known", False, None, None, None,
                      f"recipe {raw!r} is not one of {', '.join(names)}")]
    recipe = Recipe(raw)
    wanted = spec.design.recipe
    checks = []
    if wanted is not Recipe.AUTO and recipe is not wanted:
        checks.append(Check.of("lemma3.recipe_is_design", "certificates.graph.recipe is design.recipe", False, None, None, None,
                            f"stored {recipe.value!r}, design.recipe {wanted.value!r}"))
    if recipe is Recipe.OPTIMAL:
        checks.append(Check.of("lemma3.P_recipe", "P reproduced from its recipe", True, None, None, None,
                            "'optimal' is an SDP solution: not re-derived (no solver here); "
                            "the Lemma 3 inequality above is what certifies it"))
        return checks
    want = recipe_p(recipe, lbar)
    gap = float(np.abs(p - want).max() / np.abs(want).max())
    tol = RECIPE_RTOL
    checks.append(Check.of("lemma3.P_recipe", "P reproduced from its recipe", gap <= tol, gap, tol, tol - gap,
                        f"max |P - P({recipe.value})| / max P = {gap:.3e}"))
    return checks


def _adaptive_checks(doc, spec) -> list[Check]:
    c0 = _scalar(doc, "gains.c0")
    want = spec.design.c0
    return [_above("adaptive.c0_positive", "Theorem 5: c0 > 0", c0, 0.0, f"c0 = {c0:.6g}"),
            Check.of("gains.c0", "gains.c0 is design.c0", c0 == want, c0, want, None,
                  f"gains.c0 = {c0:.9g}, design.c0 = {want:.9g}")]


def _presence_checks(doc: dict, mode: str) -> list[Check]:
    out = []
    for path in REQUIRED_KEYS + MODE_KEYS[mode]:
        try:
            _get(doc, path)
        except _Missing as missing:
            out.append(missing.check)
    return out


def check_document(doc: dict, spec) -> CertificateReport:
    """Every check of a gains document against the (already parsed) embedded spec.

    Parameters
    ----------
    doc : dict
        The parsed ``gains.json``.
    spec : cdr_design.spec.Spec
        Parsed from ``doc["spec"]``.
    """
    sysm = spec.system
    A_H, H = augmented(sysm.A, sysm.D, sysm.S)
    adjacency = spec.graph.adjacency()
    names = spec.graph.agents
    lap = laplacian(adjacency)
    mode = spec.design.mode
    checks: list[Check] = _presence_checks(doc, mode.value)
    checks.extend(_assumption_checks(spec, adjacency, names))
    steps = [
        lambda: _feedback_checks(doc, spec)[0],
        lambda: _observer_checks(doc, A_H, H, sysm.n, sysm.s),
    ]

    def graph_checks():
        G = np.vstack([_array(doc, "gains.G_x", (sysm.n, sysm.n)),
                       _array(doc, "gains.G_w", (sysm.s, sysm.n))])
        if mode is Mode.LEADERLESS:
            return _leaderless_checks(doc, spec, lap, A_H, G, H)
        if mode is Mode.LEADER_FOLLOWER:
            return _leader_follower_checks(doc, spec, lap, A_H, G, H)
        return _adaptive_checks(doc, spec)

    steps.append(graph_checks)
    for step in steps:
        try:
            checks.extend(step())
        except _Missing as missing:
            if missing.check.name not in {c.name for c in checks}:
                checks.append(missing.check)
    if doc.get("mode") != mode.value:
        checks.append(Check.of("mode", "mode matches the spec", False, None, None, None,
                            f"document mode {doc.get('mode')!r}, spec design.mode {mode.value!r}"))
    return CertificateReport(tuple(checks))
