"""Re-check every certificate of a gains document, without cvxpy.

Everything is rebuilt from the spec embedded in the document (A_H, H, L, Lbar and
their spectra), never from derived numbers stored beside it; the stored numbers
are only what is being judged.  Each ``Check`` carries the number it rests on,
the bound it is compared with and the margin left; a margin that is zero within
rounding fails.  ``cdr-design`` runs the same checks on its own output before it
writes it, so the design and the verifier share one judge.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .assumptions import assumption1, assumption2, graph_assumptions
from .errors import DesignError
from .feedback import choose_feedback, hurwitz_margin
from .graph import DENSE_LIMIT, follower_block, laplacian, nonsingular_spectrum, nonzero_spectrum
from .lemma3 import RECIPES, certified_r0, recipe_p
from .numerics import EPS, eig_rounding, spectral_abscissa, sym_eig_extremes
from .observer import augmented, lmi_matrix

__all__ = ["Check", "CertificateReport", "check_document", "error_abscissa", "coupling_margin",
           "default_c", "DEFAULT_C_FACTOR", "SQRT_EPS", "C_RTOL", "REQUIRED_KEYS"]

#: Relative margin required of c alpha >= 1: eigenvalues of a defective L are only
#: accurate to about sqrt(eps), so a closer call is not trusted.
SQRT_EPS = float(np.sqrt(EPS))


@dataclass(frozen=True)
class Check:
    """One certificate check: ``holds`` iff ``margin > 0``, ``margin`` in units of ``value``."""

    name: str
    holds: bool
    value: float | None
    bound: float | None
    margin: float | None
    detail: str

    def to_json(self) -> dict:
        return {"check": self.name, "holds": self.holds, "value": self.value,
                "bound": self.bound, "margin": self.margin, "detail": self.detail}


@dataclass(frozen=True)
class CertificateReport:
    """All checks of one document; ``ok`` iff every check holds."""

    checks: tuple[Check, ...]

    @property
    def ok(self) -> bool:
        return all(c.holds for c in self.checks)

    @property
    def failed(self) -> tuple[Check, ...]:
        return tuple(c for c in self.checks if not c.holds)


def _below(name: str, value: float, bound: float, detail: str) -> Check:
    """Holds iff value < bound strictly."""
    return Check(name, bool(value < bound), value, bound, bound - value, detail)


def _above(name: str, value: float, bound: float, detail: str) -> Check:
    """Holds iff value > bound strictly."""
    return Check(name, bool(value > bound), value, bound, value - bound, detail)


class _Missing(Exception):
    def __init__(self, check: Check):
        self.check = check


def _get(doc: dict, path: str):
    node = doc
    for part in path.split("."):
        if not isinstance(node, dict) or part not in node:
            raise _Missing(Check(f"{path} present", False, None, None, None,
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
        raise _Missing(Check(f"{path} well-formed", False, None, None, None,
                             f"'{path}' must be a finite {' x '.join(map(str, shape))} array, found {found}"))
    return arr


def _scalar(doc: dict, path: str) -> float:
    raw = _get(doc, path)
    if isinstance(raw, bool) or not isinstance(raw, (int, float)) or not np.isfinite(raw):
        raise _Missing(Check(f"{path} well-formed", False, None, None, None,
                             f"'{path}' must be a finite number, found {raw!r}"))
    return float(raw)


#: Relative margin that c must keep above 2 p_max / r0 (a division and a max: a few ulps).
C_RTOL = 16.0 * EPS


def coupling_margin(mode: str, c: float, c_min: float) -> tuple[float, float]:
    """``(margin, required)``: the coupling holds iff ``margin > required``.

    Leaderless: ``c alpha - 1`` against sqrt(eps) (alpha is an eigenvalue, only that
    accurate when L is defective).  Leader-follower: ``c / c_min - 1`` against a few
    ulps (c_min is two flops from the stored P and r0).  A zero margin always fails.
    """
    return c / c_min - 1.0, (SQRT_EPS if mode == "leaderless" else C_RTOL)


#: Default coupling gain: this factor times the certified minimum.
DEFAULT_C_FACTOR = 1.1


def default_c(c_min: float) -> float:
    """The coupling gain when ``design.c`` is omitted: DEFAULT_C_FACTOR x c_min."""
    return DEFAULT_C_FACTOR * c_min


def _coupling_checks(doc, spec, mode: str, c: float, c_min: float, theorem: str) -> list[Check]:
    margin, required = coupling_margin(mode, c, c_min)
    checks = [Check(theorem, bool(margin > required), margin, required, margin - required,
                    f"c = {c:.9g}, c_min = {c_min:.9g}, c / c_min - 1 = {margin:.3e} "
                    f"(must exceed {required:.1e})")]
    want = spec.design.c if spec.design.c is not None else default_c(c_min)
    source = "design.c" if spec.design.c is not None else f"{DEFAULT_C_FACTOR} x c_min (design.c omitted)"
    gap = abs(c - want) / want
    tol = 0.0 if spec.design.c is not None else (SQRT_EPS if mode == "leaderless" else C_RTOL)
    checks.append(Check("gains.c is what the spec gives", gap <= tol, gap, tol, tol - gap,
                        f"gains.c = {c:.9g}, {source} = {want:.9g}"))
    stored = _scalar(doc, "certificates.graph.c_min")
    gap = abs(stored - c_min) / c_min
    tol = SQRT_EPS if mode == "leaderless" else C_RTOL
    checks.append(Check("certificates.graph.c_min reproduced", gap <= tol, stored, c_min, tol - gap,
                        f"stored {stored:.9g}, recomputed {c_min:.9g}"))
    return checks


def _abscissa_margin(A_H: np.ndarray, G: np.ndarray, H: np.ndarray, c: float, eigenvalues) -> float:
    """Rounding bound for eigenvalues of A_H - c lambda G H: scales with c |lambda| ||G H||."""
    lam_max = float(np.abs(np.asarray(eigenvalues)).max()) if np.size(eigenvalues) else 0.0
    scale = float(np.linalg.norm(A_H, 1)) + c * lam_max * float(np.linalg.norm(G @ H, 1))
    return 1e3 * EPS * max(1.0, scale)


def error_abscissa(A_H: np.ndarray, G: np.ndarray, H: np.ndarray, c: float,
                   eigenvalues: np.ndarray) -> float:
    """max over lambda of the spectral abscissa of ``A_H - c lambda G H`` (NOTES item 3).

    The error dynamics ``I (x) A_H - c L (x) G H`` are block-triangular in a Jordan
    (or Schur) basis of L, so their eigenvalues are exactly the union over the
    eigenvalues lambda of L of those of ``A_H - c lambda G H``.
    """
    lam = np.asarray(eigenvalues, dtype=complex)
    if lam.size == 0:
        return -np.inf
    gh = (G @ H).astype(complex)
    worst = -np.inf
    for start in range(0, lam.size, 512):  # batched: one LAPACK call per chunk
        chunk = lam[start:start + 512]
        stack = A_H[None, :, :] - c * chunk[:, None, None] * gh[None, :, :]
        worst = max(worst, float(np.linalg.eigvals(stack).real.max()))
    return worst


def _observer_checks(doc: dict, A_H: np.ndarray, H: np.ndarray, n: int, s: int) -> list[Check]:
    k = n + s
    Q = _array(doc, "certificates.observer.Q", (k, k))
    G_x = _array(doc, "gains.G_x", (n, n))
    G_w = _array(doc, "gains.G_w", (s, n))
    checks = []
    asym = float(np.linalg.norm(Q - Q.T, 1))
    tol = 100.0 * float(np.spacing(np.linalg.norm(Q, 1)))
    checks.append(Check("Q symmetric", asym <= tol, asym, tol, tol - asym,
                        f"||Q - Q'||_1 = {asym:.3e} (rounding allows {tol:.1e})"))
    q_min, _ = sym_eig_extremes((Q + Q.T) / 2)
    checks.append(_above("Q > 0", q_min, eig_rounding(Q),
                         f"lambda_min(Q) = {q_min:.6g}"))
    M = lmi_matrix((Q + Q.T) / 2, A_H, H)
    _, m_max = sym_eig_extremes(M)
    checks.append(_below("LMI (4): Q A_H + A_H' Q - 2 H'H < 0", m_max, -eig_rounding(M),
                         f"lambda_max = {m_max:.6g}"))
    G = np.vstack([G_x, G_w])
    resid = float(np.linalg.norm(Q @ G - H.T, "fro"))
    scale = float(np.linalg.norm(Q, "fro") * np.linalg.norm(G, "fro"))
    rel = resid / scale if scale > 0 else np.inf
    tol = 16.0 * k * EPS
    checks.append(Check("G = Q^-1 H' (G_x, G_w)", rel <= tol, rel, tol, tol - rel,
                        f"||Q G - H'|| / (||Q|| ||G||) = {rel:.3e} (rounding allows {tol:.1e})"))
    stored = {"lmi_max_eig": m_max, "Q_min_eig": q_min}
    for key, recomputed in stored.items():
        value = _scalar(doc, f"certificates.observer.{key}")
        gap = abs(value - recomputed)
        tol = 1e-9 * max(abs(recomputed), 1e-300) + eig_rounding(Q if key == "Q_min_eig" else M)
        checks.append(Check(f"certificates.observer.{key} reproduced", gap <= tol, value, recomputed,
                            tol - gap, f"stored {value:.9g}, recomputed {recomputed:.9g}"))
    return checks


def _feedback_checks(doc: dict, spec) -> tuple[list[Check], np.ndarray]:
    sysm = spec.system
    K = _array(doc, "gains.K", (sysm.m, sysm.n))
    F = _array(doc, "gains.F", (sysm.m, sysm.s))
    checks = []
    gap_f = float(np.abs(F - sysm.F).max())
    checks.append(Check("gains.F is the spec's F", gap_f == 0.0, gap_f, 0.0, -gap_f,
                        f"max |gains.F - system.F| = {gap_f:.3e} (F is copied, so exactly 0)"))
    a1 = assumption1(sysm.B, F, sysm.D)
    checks.append(Check("D = B F (gains.F)", a1.holds, a1.margin, 1e-9,
                        1e-9 - a1.margin, f"||D - B F|| / ||D|| = {a1.margin:.3e}"))
    closed = sysm.A - sysm.B @ K
    absc = spectral_abscissa(closed)
    checks.append(_below("A - BK Hurwitz", absc, -hurwitz_margin(closed),
                         f"spectral abscissa of A - BK = {absc:.6g}"))
    try:
        want = choose_feedback(sysm.A, sysm.B, spec.design.K).K
    except DesignError as exc:
        checks.append(Check("gains.K is what design.K gives", False, None, None, None, str(exc)))
        return checks, K
    gap = float(np.abs(K - want).max() / max(1.0, float(np.abs(want).max())))
    # zero and given K are copied (exactly 0); LQR is recomputed: a few hundred ulps
    tol = 0.0 if isinstance(spec.design.K, np.ndarray) or np.all(want == 0) else 1e3 * EPS
    checks.append(Check("gains.K is what design.K gives", gap <= tol, gap, tol, tol - gap,
                        f"max |K - K(design.K = {_k_label(spec.design.K)})| / max(1, |K|) = {gap:.3e}"))
    return checks, K


def _k_label(choice) -> str:
    return "matrix" if isinstance(choice, np.ndarray) else str(choice)


def _assumption_checks(spec, adjacency, names) -> list[Check]:
    listed = [assumption2(spec.system.S, spec.system.D)] + graph_assumptions(
        spec.design.mode.value, adjacency, names, spec.design.leader)
    return [Check(f"Assumption {a.key}", a.holds, a.margin, None, None, a.detail) for a in listed]


def _leaderless_checks(doc, spec, lap, A_H, G, H) -> list[Check]:
    spec_ = nonzero_spectrum(lap)
    alpha = spec_.least_real_part
    c = _scalar(doc, "gains.c")
    stored_alpha = _scalar(doc, "certificates.graph.alpha")
    checks = []
    if not spec_.covered:
        return [Check("connectivity alpha certified", False, alpha, None, None,
                      f"ARPACK could not show that the least real part of eig(L) is among the "
                      f"{spec_.eigenvalues.size} eigenvalues it found")]
    gap = abs(stored_alpha - alpha)
    tol = SQRT_EPS * max(1.0, abs(alpha))
    checks.append(Check("certificates.graph.alpha reproduced", gap <= tol, stored_alpha, alpha, tol - gap,
                        f"stored {stored_alpha:.9g}, recomputed {alpha:.9g} ({spec_.method})"))
    checks.extend(_coupling_checks(doc, spec, "leaderless", c, 1.0 / alpha, "Theorem 4: c alpha >= 1"))
    ea = error_abscissa(A_H, G, H, c, spec_.eigenvalues)
    if spec_.complete:
        name, scope = "error dynamics Hurwitz (exact)", "all nonzero eigenvalues of L"
    else:
        name = "error dynamics Hurwitz (partial)"
        scope = f"the {spec_.eigenvalues.size} eigenvalues of L nearest 0 only (Theorem 4 covers the rest)"
    checks.append(_below(name, ea, -_abscissa_margin(A_H, G, H, c, spec_.eigenvalues),
                         f"max spectral abscissa of A_H - c lambda G H over {scope} = {ea:.6g}"))
    return checks


def _leader_follower_checks(doc, spec, lap, A_H, G, H) -> list[Check]:
    lbar, _ = follower_block(lap, spec.design.leader)
    nf = lbar.shape[0]
    p = _array(doc, "certificates.graph.P", (nf,))
    r0 = _scalar(doc, "certificates.graph.r0")
    c = _scalar(doc, "gains.c")
    checks = [_above("P diagonal positive", float(p.min()), 0.0, f"min p_i = {p.min():.6g}")]
    checks.append(_above("r0 > 0", r0, 0.0, f"r0 = {r0:.6g}"))
    if p.min() > 0:
        bound, method, lam = certified_r0(lbar, p)
        shown = f"lambda_min = {lam:.9g}, " if lam is not None else ""
        checks.append(Check("Lemma 3: P Lbar + Lbar' P >= r0 I", bool(bound >= r0), bound, r0, bound - r0,
                            f"{shown}certified lower bound {bound:.9g} ({method}) >= stored r0 = {r0:.9g}"))
    checks.extend(_recipe_checks(doc, spec, lbar, p))
    if r0 > 0:
        c_min = 2.0 * float(p.max()) / r0
        checks.extend(_coupling_checks(doc, spec, "leader-follower", c, c_min, "Theorem 6: c >= 2 p_max / r0"))
    spec_ = nonsingular_spectrum(lbar)
    if spec_ is None:
        checks.append(Check(f"error dynamics: exact check not run above {DENSE_LIMIT} followers", True,
                            None, None, None,
                            f"{nf} followers: only Theorem 6's Lyapunov certificate (the checks above) "
                            "stands for the error dynamics"))
        return checks
    ea = error_abscissa(A_H, G, H, c, spec_.eigenvalues)
    checks.append(_below("error dynamics Hurwitz (exact)", ea, -_abscissa_margin(A_H, G, H, c, spec_.eigenvalues),
                         f"max spectral abscissa of A_H - c lambda G H over all eigenvalues of "
                         f"Lbar = {ea:.6g}"))
    return checks


def _recipe_checks(doc, spec, lbar, p) -> list[Check]:
    """The stored recipe is a known one, and (unless 'optimal', an SDP) reproduces P."""
    recipe = _get(doc, "certificates.graph.recipe")
    if recipe not in RECIPES:
        return [Check("certificates.graph.recipe known", False, None, None, None,
                      f"recipe {recipe!r} is not one of {', '.join(RECIPES)}")]
    wanted = spec.design.recipe.value
    checks = []
    if wanted != "auto" and recipe != wanted:
        checks.append(Check("certificates.graph.recipe is design.recipe", False, None, None, None,
                            f"stored {recipe!r}, design.recipe {wanted!r}"))
    if recipe == "optimal":
        checks.append(Check("P reproduced from its recipe", True, None, None, None,
                            "'optimal' is an SDP solution: not re-derived (no solver here); "
                            "the Lemma 3 inequality above is what certifies it"))
        return checks
    want = recipe_p(recipe, lbar)
    gap = float(np.abs(p - want).max() / np.abs(want).max())
    tol = 1e-9
    checks.append(Check("P reproduced from its recipe", gap <= tol, gap, tol, tol - gap,
                        f"max |P - P({recipe})| / max P = {gap:.3e}"))
    return checks


def _adaptive_checks(doc, spec) -> list[Check]:
    c0 = _scalar(doc, "gains.c0")
    want = spec.design.c0
    return [_above("Theorem 5: c0 > 0", c0, 0.0, f"c0 = {c0:.6g}"),
            Check("gains.c0 is design.c0", c0 == want, c0, want, None,
                  f"gains.c0 = {c0:.9g}, design.c0 = {want:.9g}")]


#: Keys of the cdr-gains/1 format that every document must carry.
REQUIRED_KEYS = ("format", "mode", "spec", "gains", "certificates.observer.Q",
                 "certificates.observer.lmi_max_eig", "certificates.observer.Q_min_eig",
                 "certificates.graph", "assumptions", "margins", "notes", "provenance.versions",
                 "provenance.solver", "provenance.solver_status", "provenance.spec_sha256")
MODE_KEYS = {
    "leaderless": ("gains.c", "certificates.graph.alpha", "certificates.graph.c_min"),
    "leader-follower": ("gains.c", "certificates.graph.P", "certificates.graph.r0",
                        "certificates.graph.c_min", "certificates.graph.recipe"),
    "adaptive": ("gains.c0",),
}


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
    mode = spec.design.mode.value
    checks: list[Check] = _presence_checks(doc, mode)
    checks.extend(_assumption_checks(spec, adjacency, names))
    steps = [
        lambda: _feedback_checks(doc, spec)[0],
        lambda: _observer_checks(doc, A_H, H, sysm.n, sysm.s),
    ]

    def graph_checks():
        G = np.vstack([_array(doc, "gains.G_x", (sysm.n, sysm.n)),
                       _array(doc, "gains.G_w", (sysm.s, sysm.n))])
        if mode == "leaderless":
            return _leaderless_checks(doc, spec, lap, A_H, G, H)
        if mode == "leader-follower":
            return _leader_follower_checks(doc, spec, lap, A_H, G, H)
        return _adaptive_checks(doc, spec)

    steps.append(graph_checks)
    for step in steps:
        try:
            checks.extend(step())
        except _Missing as missing:
            if missing.check.name not in {c.name for c in checks}:
                checks.append(missing.check)
    if doc.get("mode") != mode:
        checks.append(Check("mode matches the spec", False, None, None, None,
                            f"document mode {doc.get('mode')!r}, spec design.mode {mode!r}"))
    return CertificateReport(tuple(checks))
