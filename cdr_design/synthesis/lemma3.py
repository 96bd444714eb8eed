"""Lemma 3: a positive diagonal P with P Lbar + Lbar' P >= r0 I, and c_min = 2 p_max / r0.

Recipes (``docs/maths.md``, M5):

``paper``
    P = diag(x)^-1 with x = Lbar^-1 1 (the paper's).  Not valid for every digraph
    with a spanning tree: the 6-agent counterexample gives r0 = -0.0813.
``transpose``
    P = diag(Lbar^-T 1).  Always valid: P Lbar + Lbar' P is a Z-matrix whose row
    sums are P Lbar 1 + Lbar' p >= 1, so r0 >= 1 by Gershgorin.
``qu``
    p = Lbar^-1 1, q = Lbar^-T 1, P = diag(q_i / p_i) (Qu 2009).  Always valid.
``optimal``
    The least conservative: minimise t over diagonal P with 0 < P <= t I and
    P Lbar + Lbar' P >= I; then c_min = 2 t.  An SDP: small networks only.
``auto``
    ``paper`` when it is certified valid, ``transpose`` otherwise; both reported.

r0 is certified, not estimated: below ``graph.DENSE_LIMIT`` followers it is the
computed lambda_min less its rounding bound; above, the Gershgorin bound (the
least row sum of the Z-matrix), which is exact arithmetic up to rounding and
always >= 1 - residual for ``transpose``.

No repeated work: every function takes Lbar or a :class:`Lemma3Work` of it, which
factorises Lbar once (dense LU, solved with and without transposition: the paper's,
the transpose and Qu's recipes need both) and evaluates each P once.  A design makes
one, and its re-check another: the re-check shares nothing with what it re-derives.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.csgraph as csg
import scipy.sparse.linalg as spla

from cdr_design.errors import DesignError
from cdr_design.spec import Recipe
from cdr_design.synthesis.graph import DENSE_LIMIT
from cdr_design.rules import eig_rounding, gershgorin_slack

__all__ = ["Lemma3Result", "Lemma3Work", "lemma3", "certified_r0", "recipe_p", "RECIPES", "sparse_solve", "triangular_order"]

#: The recipes that name one P (``auto`` chooses among them).
RECIPES = (Recipe.PAPER, Recipe.TRANSPOSE, Recipe.QU, Recipe.OPTIMAL)

#: Relative residual at which BiCGSTAB stops when solving for Lbar^-1 1, Lbar^-T 1
#: (private to this module: not an acceptance rule).  P need not be accurate to be
#: certified — r0 is computed from the P actually returned, whatever it is — so this
#: only decides how close P is to its recipe.  A residual above ``1e3 x SOLVE_RTOL``
#: (= 1e-9, rules.RECIPE_RTOL, what the verifier allows between two derivations of P)
#: falls back to a sparse direct solve.
SOLVE_RTOL = 1e-12


@dataclass(frozen=True)
class Lemma3Result:
    """One recipe's P, its certified r0 and the coupling bound it gives.

    Attributes
    ----------
    recipe : str
    p : ndarray, shape (N-1,)
        The diagonal of P, in follower order.
    r0 : float
        Certified lower bound on lambda_min(P Lbar + Lbar' P), less one more
        rounding bound as slack for re-checks; valid when > 0.
    r0_method : str
        ``"eigvalsh"`` (dense, lambda_min less its rounding bound) or ``"gershgorin"``.
    lambda_min : float or None
        The computed lambda_min itself (dense path only).
    c_min : float
        ``2 p_max / r0`` (inf when the recipe is not valid).
    valid : bool
        P > 0 and r0 > 0.
    """

    recipe: Recipe
    p: np.ndarray
    r0: float
    r0_method: str
    lambda_min: float | None
    c_min: float
    valid: bool


def triangular_order(mat: sp.csr_array) -> tuple[np.ndarray, bool] | None:
    """A permutation that makes ``mat`` triangular, and whether lower; None if there is none.

    A digraph whose strongly connected components are all single agents (every
    formation and platoon) has a triangular Lbar in a topological order of its
    agents.  The natural order is tried first; then the order of scipy's strong
    components (Pearce's algorithm numbers them in a topological order of the
    condensation).  Either is accepted only after checking that every off-diagonal
    entry lies on one side, so nothing rests on how csgraph numbers components.
    """
    n = mat.shape[0]
    coo = mat.tocoo()
    off = coo.row != coo.col
    rows, cols = coo.row[off], coo.col[off]
    for order in (None, "components"):
        if order is None:
            perm, r, c = np.arange(n), rows, cols
        else:
            pattern = sp.csr_array((np.ones(rows.size), (rows, cols)), shape=(n, n))
            ncomp, labels = csg.connected_components(pattern, directed=True, connection="strong")
            if ncomp != n:
                return None
            perm = np.argsort(labels, kind="stable")
            rank = np.empty(n, dtype=np.int64)
            rank[perm] = np.arange(n)
            r, c = rank[rows], rank[cols]
        if np.all(r > c):
            return perm, True
        if np.all(r < c):
            return perm, False
    return None


class Lemma3Work:
    """One Lbar and the work its recipes share: its dense LU (factorised once, when first
    needed) and the certified bound of each P already evaluated (keyed by P's bytes: the
    same P is never bounded twice).  Holds caches, so it is not frozen; one per design, one
    per re-check, never shared between them."""

    def __init__(self, lbar: sp.sparray):
        self.lbar = sp.csr_array(lbar, dtype=float)
        self._lu = None
        self._bounds: dict[bytes, tuple[float, float, str, float | None]] = {}

    @property
    def shape(self) -> tuple[int, int]:
        return self.lbar.shape

    def solve(self, rhs: np.ndarray, transpose: bool) -> np.ndarray:
        if self.lbar.shape[0] <= DENSE_LIMIT:
            import scipy.linalg

            if self._lu is None:
                self._lu = scipy.linalg.lu_factor(self.lbar.toarray())
            return scipy.linalg.lu_solve(self._lu, rhs, trans=1 if transpose else 0)
        return sparse_solve(self.lbar, rhs, transpose)

    def bound(self, p: np.ndarray) -> tuple[float, float, str, float | None]:
        p = np.asarray(p, dtype=float)
        key = p.tobytes()
        if key not in self._bounds:
            self._bounds[key] = _bound_and_rounding(self.lbar, p)
        return self._bounds[key]


def _work(lbar) -> Lemma3Work:
    return lbar if isinstance(lbar, Lemma3Work) else Lemma3Work(lbar)


def sparse_solve(lbar: sp.csr_array, rhs: np.ndarray, transpose: bool) -> np.ndarray:
    """Solve Lbar y = rhs (or Lbar' y = rhs) beyond the dense limit (below it,
    :meth:`Lemma3Work.solve` uses one dense LU): a triangular solve when a permutation makes
    Lbar triangular (O(E), :func:`triangular_order`), BiCGSTAB otherwise."""
    mat = lbar.T.tocsr() if transpose else lbar
    n = mat.shape[0]
    tri = triangular_order(mat)
    if tri is not None:
        perm, lower = tri
        permuted = sp.csr_array(mat[perm][:, perm])
        y = np.empty(n)
        y[perm] = spla.spsolve_triangular(permuted, rhs[perm], lower=lower)
        return y
    inv_diag = 1.0 / mat.diagonal()
    precond = spla.LinearOperator((n, n), matvec=lambda v: inv_diag * v)
    y, info = spla.bicgstab(mat, rhs, rtol=SOLVE_RTOL, atol=0.0, M=precond, maxiter=20 * n)
    resid = np.linalg.norm(mat @ y - rhs) / np.linalg.norm(rhs)
    if info != 0 or not np.isfinite(resid) or resid > 1e3 * SOLVE_RTOL:
        y = spla.spsolve(mat.tocsc(), rhs)  # robust fallback; may fill in
    return y


def _sym_part(lbar: sp.csr_array, p: np.ndarray) -> sp.csr_array:
    dp = sp.diags_array(p)
    return sp.csr_array(dp @ lbar + lbar.T @ dp)


def certified_r0(lbar, p: np.ndarray) -> tuple[float, str, float | None]:
    """A certified lower bound on lambda_min(P Lbar + Lbar' P).

    Dense (up to ``DENSE_LIMIT`` followers): the computed lambda_min less its
    rounding bound (:func:`cdr_design.rules.eig_rounding`).  Sparse: Gershgorin's
    bound, min_i (m_ii - sum_j |m_ij|), less the rounding of the row sums
    (:func:`cdr_design.rules.gershgorin_slack`).

    Returns
    -------
    bound : float
    method : str
        ``"eigvalsh"`` or ``"gershgorin"``.
    lambda_min : float or None
        The computed smallest eigenvalue (dense path), else None.
    """
    bound, _, method, lam = _work(lbar).bound(p)
    return bound, method, lam


def _bound_and_rounding(lbar: sp.sparray, p: np.ndarray) -> tuple[float, float, str, float | None]:
    lbar = sp.csr_array(lbar, dtype=float)
    sym = _sym_part(lbar, np.asarray(p, dtype=float))
    n = sym.shape[0]
    if n <= DENSE_LIMIT:
        dense = sym.toarray()
        lam = float(np.linalg.eigvalsh(dense)[0])
        rounding = eig_rounding(dense)
        return lam - rounding, rounding, "eigvalsh", lam
    absmat = abs(sym)
    diag = sym.diagonal()
    abs_rows = np.asarray(absmat.sum(axis=1)).ravel()
    row_bound = 2.0 * diag - abs_rows  # diag - sum of |off-diagonal|
    slack = gershgorin_slack(abs_rows, np.diff(sym.indptr))
    k = int(np.argmin(row_bound - slack))
    return float(row_bound[k] - slack[k]), float(slack.max()), "gershgorin", None


def _result(recipe: Recipe, work: Lemma3Work, p: np.ndarray) -> Lemma3Result:
    p = np.asarray(p, dtype=float)
    positive = bool(np.all(np.isfinite(p)) and np.all(p > 0))
    if not positive:
        return Lemma3Result(recipe, p, -np.inf, "none", None, np.inf, False)
    bound, rounding, method, lam = work.bound(p)
    # Store one more rounding of slack, so that a re-check elsewhere (another
    # LAPACK, another summation order) still finds bound >= r0.
    r0 = bound - rounding
    valid = r0 > 0
    c_min = 2.0 * float(p.max()) / r0 if valid else np.inf
    return Lemma3Result(recipe, p, r0, method, lam, c_min, valid)


def _optimal_p(lbar: sp.csr_array) -> np.ndarray:
    import cvxpy as cp  # lazy: only this recipe needs a solver

    n = lbar.shape[0]
    if n > 200:
        raise DesignError(
            "design.recipe",
            f"'optimal' is an SDP whose cost grows like N^4; "
            f"{n} followers is more than the 200 it is offered for. Use 'transpose' or 'auto'."
        )
    dense = lbar.toarray()
    p = cp.Variable(n)
    t = cp.Variable()
    sym = cp.diag(p) @ dense + dense.T @ cp.diag(p)
    sym = (sym + sym.T) / 2
    # p >= 1e-9 only keeps the SDP away from the boundary of P > 0; the result is
    # certified like any P (r0 from the returned p), so it is not an acceptance rule.
    prob = cp.Problem(cp.Minimize(t), [sym >> np.eye(n), p <= t, p >= 1e-9])
    prob.solve(solver=cp.CLARABEL)
    if p.value is None:
        raise DesignError("design.recipe", f"the 'optimal' Lemma 3 SDP returned status {prob.status}")
    return np.asarray(p.value, dtype=float)


def recipe_p(recipe: Recipe, lbar) -> np.ndarray:
    """The diagonal of P by a named recipe (``optimal`` solves an SDP); ``lbar`` a matrix or
    its :class:`Lemma3Work`."""
    recipe = Recipe(recipe)
    work = _work(lbar)
    ones = np.ones(work.shape[0])
    if recipe is Recipe.PAPER:
        return 1.0 / work.solve(ones, transpose=False)
    if recipe is Recipe.TRANSPOSE:
        return work.solve(ones, transpose=True)
    if recipe is Recipe.QU:
        return work.solve(ones, transpose=True) / work.solve(ones, transpose=False)
    if recipe is Recipe.OPTIMAL:
        return _optimal_p(work.lbar)
    raise ValueError(f"unknown Lemma 3 recipe {recipe!r}; expected one of {RECIPES} or 'auto'")


def lemma3(lbar, recipe: Recipe = Recipe.AUTO) -> tuple[Lemma3Result, tuple[Lemma3Result, ...]]:
    """Choose P for Lemma 3.

    Parameters
    ----------
    lbar : sparse (N-1, N-1), or its Lemma3Work
        The followers' block of L, a nonsingular M-matrix under Assumption 6.
    recipe : {"auto", "paper", "transpose", "qu", "optimal"}

    Returns
    -------
    chosen : Lemma3Result
    tried : tuple of Lemma3Result
        Every recipe evaluated, the chosen one included (``auto`` evaluates
        ``paper`` and ``transpose``), so the report can show both.

    Raises
    ------
    DesignError
        When the requested recipe is not valid on this graph.
    """
    work = _work(lbar)
    recipe = Recipe(recipe)
    if recipe is Recipe.AUTO:
        paper = _result(Recipe.PAPER, work, recipe_p(Recipe.PAPER, work))
        if paper.valid:
            return paper, (paper,)
        fallback = _result(Recipe.TRANSPOSE, work, recipe_p(Recipe.TRANSPOSE, work))
        return fallback, (paper, fallback)
    chosen = _result(recipe, work, recipe_p(recipe, work))
    if not chosen.valid:
        raise DesignError(
            "design.recipe",
            f"Lemma 3's '{recipe.value}' recipe is not valid on this graph: "
            f"certified r0 = {chosen.r0:.6g} ({chosen.r0_method}) is not positive. "
            "Use 'transpose' or 'auto' (docs/maths.md, M5)."
        )
    return chosen, (chosen,)
