"""The judge's leader-follower section: Lemma 3's P and r0 re-derived from the embedded spec,
each recipe tried and rejected, and c against its c_min (Theorem 6)."""

from __future__ import annotations


import numpy as np
import scipy.sparse as sp

from cdr_design.certify.evidence import Check
from cdr_design.synthesis.graph import DENSE_LIMIT, follower_block, nonsingular_spectrum
from cdr_design.synthesis.lemma3 import Lemma3Result, Lemma3Work, certified_r0, lemma3, recipe_p
from cdr_design.errors import DesignError
from cdr_design.gains.format import json_safe
from cdr_design.rules import RECIPE_RTOL, no_worse_than
from cdr_design.spec import Mode, Recipe


from cdr_design.certify.basics import (Rebuilt, above, coupling_checks_lemma3, error_dynamics_checks, gain_matrix,
                                      guarded, same_number)

__all__ = ["leader_follower_checks", "lemma3_graph_checks"]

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
            same, why = same_number(entry[field], json_safe(value), sc)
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
    checks.extend(_tried_checks(graph, rows, _sym_scale(lbar.lbar, p)))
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
    checks = [above("lemma3.P_positive", "P diagonal positive", float(p.min()), 0.0, f"min p_i = {p.min():.6g}"),
              above("lemma3.r0_positive", "r0 > 0", r0, 0.0, f"r0 = {r0:.6g}")]
    if p.min() > 0:
        bound, method, lam = certified_r0(lbar, p)
        shown = f"lambda_min = {lam:.9g}, " if lam is not None else ""
        checks.append(Check.of("lemma3.inequality", "Lemma 3: P Lbar + Lbar' P >= r0 I", bool(bound >= r0), bound,
                               r0, bound - r0,
                               f"{shown}certified lower bound {bound:.9g} ({method}) >= stored r0 = {r0:.9g}"))
        checks.append(Check.of("lemma3.r0_method", "certificates.graph.r0_method reproduced",
                               graph["r0_method"] == method, None, None, None,
                               f"stored {graph['r0_method']!r}, certified by {method!r}"))
        checks.extend(guarded("lemma3.recipe", "Lemma 3 recipe", lambda: _recipe_checks(doc, spec, lbar, p, r0)))
    return checks


def lemma3_graph_checks(doc, problem: Rebuilt, lbar, followers) -> list[Check]:
    """certificates.graph (leader-follower): the followers and Lemma 3's P, r0 and recipe."""
    spec = problem.spec
    graph = doc["certificates"]["graph"]
    names = [spec.graph.agents[i] for i in followers]
    checks = [Check.of("graph.followers", "certificates.graph.followers are the spec's", graph["followers"] == names,
                       None, None, None, f"stored {graph['followers'][:8]}, the spec's followers {names[:8]}")]
    # one Lemma3Work for this re-check: Lbar factorised once, each P bounded once; nothing
    # is shared with the design whose numbers are being re-derived
    checks.extend(guarded("lemma3", "Lemma 3", lambda: _lemma3_checks(doc, spec, Lemma3Work(lbar))))
    return checks


def leader_follower_checks(doc, problem: Rebuilt) -> list[Check]:
    """cdr-gains/1: Theorem 6 with Lemma 3 certifies c, and the exact error abscissa is a claim."""
    spec, A_H, H = problem.spec, problem.A_H, problem.H
    lbar, followers = follower_block(problem.lap, spec.design.leader)
    graph = doc["certificates"]["graph"]
    checks = lemma3_graph_checks(doc, problem, lbar, followers)
    c, r0 = float(doc["gains"]["c"]), float(graph["r0"])
    if r0 > 0:
        c_min = 2.0 * float(max(graph["P"])) / r0
        checks.extend(coupling_checks_lemma3(doc, spec, Mode.LEADER_FOLLOWER, c, c_min, "Theorem 6: c >= 2 p_max / r0"))
    nf = lbar.shape[0]
    spectrum = nonsingular_spectrum(lbar)
    if spectrum is None:
        checks.append(Check.skipped("error_dynamics", "error dynamics: exact check",
                                    f"not run above {DENSE_LIMIT} followers: {nf} followers: only Theorem 6's "
                                    "Lyapunov certificate (the checks above) stands for the error dynamics"))
        return checks
    checks.extend(guarded("error_dynamics", "error dynamics", lambda: error_dynamics_checks(
        doc, A_H, gain_matrix(doc), H, c, spectrum, "error dynamics Hurwitz (exact)", "all eigenvalues of Lbar")))
    return checks


