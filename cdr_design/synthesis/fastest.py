"""Searching c with the exact route's tools: the grid threshold and the fastest c (docs/maths.md, M12).

Both are numeric searches over the centres of a certified eigenvalue enclosure, built on
the block abscissae of :mod:`cdr_design.synthesis.exact`:

* :func:`grid_threshold`: the least c on a log grid above which every grid point has
  Hurwitz blocks ``A_H - c z G H`` (a grid result, not a certificate);
* :func:`fastest_c`: the c that maximises the numeric rate ``min_z -abscissa(A_H - c z G H)``
  on a bounded interval (``design.c: fastest``); the caller certifies the c it chooses
  with :func:`cdr_design.synthesis.exact.certified_rate`.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from cdr_design.synthesis.exact import _abscissae, _Box, _certifies, _Problem, _problem, _reflected
from cdr_design.rules import block_abscissa_rounding

__all__ = ["GridThreshold", "grid_threshold", "fastest_c", "GRID_BELOW", "GRID_ABOVE", "GRID_PER_DECADE",
           "SEARCH_PER_DECADE", "GOLDEN_STEPS", "HURWITZ", "PROVEN", "UNDECIDED", "NOT_HURWITZ"]

#: :func:`grid_threshold`'s default grid: ``c_ref x 10^-4 .. c_ref x 10^2`` ...
GRID_BELOW = 1e-4
GRID_ABOVE = 1e2
#: ... with this many points per decade (25 points): the threshold is known to a
#: factor ``10^(1/4) = 1.78``, enough to say where c starts to work.
GRID_PER_DECADE = 4
#: :func:`fastest_c`: a log grid with this many points per decade, then ...
SEARCH_PER_DECADE = 8
#: ... golden-section steps in log c around the best grid point (the bracket of two grid
#: steps shrinks by 0.618^40 ~ 4e-9: c to about 1e-9 relative, far below any use).
GOLDEN_STEPS = 40


#: A grid point's verdict (:func:`grid_threshold`): every block's computed abscissa is below
#: minus its rounding bound ...
HURWITZ = "hurwitz"
#: ... or, where some block's is within its bound, a Lyapunov matrix proves each such block Hurwitz ...
PROVEN = "proven"
#: ... or rounding cannot decide: some block's abscissa is within its bound and no Lyapunov matrix proves it ...
UNDECIDED = "undecided"
#: ... or some block's abscissa is at least its rounding bound: not Hurwitz beyond rounding.
NOT_HURWITZ = "not Hurwitz"


@dataclass(frozen=True)
class GridThreshold:
    """Where the error dynamics start to be Hurwitz on a log grid of c: a GRID RESULT, not a certificate.

    Attributes
    ----------
    threshold : float
        The least grid c from which on every grid point up to ``top`` is Hurwitz
        (``lo`` when all are; ``inf`` when no such run reaches the top of the grid,
        or reaches it only through points that rounding cannot decide).
    lo, hi : float
        The grid's ends.
    top : float
        Where a search for the fastest c stops: the highest point of that run whose
        verdict the numeric abscissae give beyond rounding (``hi`` when the whole grid
        from the threshold on is so judged); above it the numeric rate is not decided
        by rounding.  ``inf`` with the threshold.
    points : int
    label : str
        E.g. ``"<= 0.001 (...)"``, ``"in (0.56, 1] (...)"``, ``"> 1000 (...)"``.
    c_values, abscissae : tuple of float
        The grid and the numeric max abscissa at each point (the evidence).
    hurwitz : tuple of bool
        Each point's verdict is :data:`HURWITZ` or :data:`PROVEN`.
    verdicts : tuple of str
        Each point's verdict (:data:`HURWITZ`, :data:`PROVEN`, :data:`UNDECIDED`, :data:`NOT_HURWITZ`).
    why : str
        Empty unless some point is undecided or the threshold is ``inf``: what rounding
        could not decide and where, or why the top of the grid is not Hurwitz.
    """

    threshold: float
    lo: float
    hi: float
    points: int
    label: str
    c_values: tuple
    abscissae: tuple
    hurwitz: tuple
    verdicts: tuple = ()
    top: float = np.inf
    why: str = ""


def _log_grid(lo: float, hi: float, per_decade: int) -> np.ndarray:
    decades = math.log10(hi / lo)
    points = max(2, int(round(per_decade * decades)) + 1)
    grid = np.logspace(math.log10(lo), math.log10(hi), points)
    grid[0], grid[-1] = lo, hi  # exact ends
    return grid


def _point(p: _Problem, G, H, c: float, z: np.ndarray) -> tuple[str, float, str]:
    """One grid point: (verdict, numeric max abscissa, what rounding could not decide or '')."""
    if not z.size:
        return HURWITZ, -np.inf, ""
    absc = _abscissae(p, c, z)
    bound = block_abscissa_rounding(p.A_H, G, H, c, z)
    worst = float(absc.max())
    if np.all(absc < -bound):
        return HURWITZ, worst, ""
    if np.any(absc >= bound):
        return NOT_HURWITZ, worst, ""
    within = np.flatnonzero(absc >= -bound)
    for i in within[np.argsort(-bound[within], kind="stable")]:  # the widest bound first: the likeliest to fail
        w = complex(z[i])
        with warnings.catch_warnings():  # a block on the imaginary axis: X overflows and the test fails
            warnings.simplefilter("ignore", RuntimeWarning)
            proven = _certifies(p, c, _Box(w.real, w.real, w.imag, w.imag), 0.0)
        if not proven:
            return UNDECIDED, worst, (f"at c = {c:.3g} the block of |lambda| = {abs(w):.3g} has computed abscissa "
                                      f"{absc[i]:.3g}, inside its rounding bound {bound[i]:.3g} "
                                      f"(rules.block_abscissa_rounding), and no Lyapunov matrix proves it Hurwitz")
    return PROVEN, worst, ""


def grid_threshold(A_H, G, H, centers, c_ref: float, *, below: float = GRID_BELOW,
                   above: float = GRID_ABOVE, per_decade: int = GRID_PER_DECADE) -> GridThreshold:
    """The least c on a log grid ``c_ref x below .. c_ref x above`` from which on every grid point is Hurwitz.

    Each block ``A_H - c z G H`` (z a centre) is judged on its own scale
    (:func:`rules.block_abscissa_rounding`): a point is Hurwitz when every block's
    computed abscissa is below minus its bound, or when each block whose abscissa is
    within its bound is proven Hurwitz by a Lyapunov matrix at that centre
    (:func:`exact._certifies` at rate 0: ``rules.robust_lyapunov``, which accounts for
    the rounding of forming the block); not Hurwitz when some block's abscissa is at
    least its bound; otherwise rounding cannot decide (weights spanning ten decades
    put ``c |lambda| ||G H||`` near 1e12, where the bound reaches the rate).  Points at
    the top of the grid that rounding cannot decide end the grid below them (``top``
    is then lower still: the highest point judged by the numeric abscissae alone).  A
    GRID RESULT: nothing is claimed between grid points or off the centres.  If every
    point is Hurwitz the threshold is ``lo`` and the label says ``"<= lo"``; if the top
    point is not, or rounding decides none at the top, it is ``inf`` and ``why`` says which.
    """
    lo, hi = float(c_ref) * below, float(c_ref) * above
    if not (0 < lo < hi < np.inf):
        raise ValueError(f"grid_threshold: need 0 < c_ref x below < c_ref x above, got {lo!r}, {hi!r}")
    p = _problem(A_H, G, H)
    G, H = np.asarray(G), np.asarray(H)
    z = _reflected(centers)[0] if p.real else np.asarray(centers, dtype=complex)
    grid = _log_grid(lo, hi, per_decade)
    judged = [_point(p, G, H, float(c), z) for c in grid]
    verdicts = [v for v, _, _ in judged]
    absc = [a for _, a, _ in judged]
    ok = np.array([v in (HURWITZ, PROVEN) for v in verdicts])
    n = grid.size
    where = f"on a {n}-point log grid from {lo:.3g} to {hi:.3g}"
    undecided = [i for i, v in enumerate(verdicts) if v == UNDECIDED]
    last = n - 1
    while last >= 0 and verdicts[last] == UNDECIDED:  # the top run that rounding cannot decide
        last -= 1
    span = ""
    if z.size:
        m = np.abs(z)
        span = f"; the enclosure's centres span |lambda| from {m.min():.3g} to {m.max():.3g}"
    why = ""
    if undecided:
        first = judged[undecided[0]][2]
        why = (f"floating-point rounding cannot decide whether the error dynamics are Hurwitz at "
               f"{len(undecided)} of the {n} grid points (c = {grid[undecided[0]]:.3g} to {grid[undecided[-1]]:.3g}): "
               f"{first}{span}")
    if last < 0 or not ok[last]:
        top = threshold = np.inf
        if last >= 0:  # a point above every undecided one is not Hurwitz beyond rounding
            label = f"> {grid[last]:.3g} (not Hurwitz at c = {grid[last]:.3g} {where})"
            why = f"the error dynamics are not Hurwitz at c = {grid[last]:.3g}, near the top of the grid ({label})" \
                + (f"; {why}" if why else "")
        else:
            label = f"undecided (rounding cannot decide any point at the top {where})"
    else:
        bad = np.flatnonzero(~ok[:last + 1])
        j = int(bad[-1]) + 1 if bad.size else 0
        decided = [i for i in range(j, last + 1) if verdicts[i] == HURWITZ]
        top = float(grid[decided[-1]] if decided else grid[last])
        threshold = float(grid[j])
        label = (f"<= {lo:.3g} (every point Hurwitz {where}" if j == 0 and last == n - 1 else
                 f"<= {lo:.3g} (every point up to {grid[last]:.3g} Hurwitz {where}" if j == 0 else
                 f"in ({grid[j - 1]:.3g}, {grid[j]:.3g}] ({where}")
        proven = sum(v == PROVEN for v in verdicts[j:last + 1])
        if proven:
            label += f"; {proven} of them proven by a Lyapunov matrix where rounding cannot decide"
        if last < n - 1:
            label += f"; rounding cannot decide above {grid[last]:.3g}"
        label += ")"
    return GridThreshold(float(threshold), lo, hi, n, label, tuple(float(c) for c in grid),
                         tuple(float(a) for a in absc), tuple(bool(v) for v in ok), tuple(verdicts),
                         float(top), why)


def fastest_c(A_H, G, H, centers, lo: float, hi: float) -> tuple[float, float]:
    """The c in ``[lo, hi]`` that maximises :func:`rate_estimate`: ``(c, estimated rate)``.

    A log grid of ``SEARCH_PER_DECADE`` points per decade, then ``GOLDEN_STEPS``
    golden-section steps in log c on the two grid intervals around the best point;
    the best c evaluated is returned.  Deterministic.  Numeric, not certified: the
    caller certifies the c it chooses with :func:`certified_rate`.  Finds the best
    local maximum near the best grid point (the rate is a max-min of eigenvalue
    branches, unimodal on the paper's example but not in general).  Cost: about
    ``SEARCH_PER_DECADE x decades + 2 GOLDEN_STEPS`` batched eigenvalue calls over all
    the centres (130 on 1e-4..100), so pass a few thousand centres at most (e.g. those
    of :func:`enclosure.coarsened`, whose cover centres are then estimates too).
    """
    lo, hi = float(lo), float(hi)
    if not (0 < lo <= hi < np.inf):
        raise ValueError(f"fastest_c: need 0 < lo <= hi, got {lo!r}, {hi!r}")
    p = _problem(A_H, G, H)
    z = _reflected(centers)[0] if p.real else np.asarray(centers, dtype=complex)
    if z.size == 0:
        return lo, np.inf

    def at(logc: float) -> float:
        return min(max(math.exp(logc), lo), hi)

    def rate(logc: float) -> float:
        return float(-_abscissae(p, at(logc), z).max())

    if lo == hi:
        return lo, rate(math.log(lo))
    grid = np.log(_log_grid(lo, hi, SEARCH_PER_DECADE))
    values = [rate(x) for x in grid]
    i = int(np.argmax(values))
    best_x, best = float(grid[i]), values[i]
    a, b = float(grid[max(i - 1, 0)]), float(grid[min(i + 1, grid.size - 1)])
    g = (math.sqrt(5.0) - 1.0) / 2.0
    x1, x2 = b - g * (b - a), a + g * (b - a)
    f1, f2 = rate(x1), rate(x2)
    for _ in range(GOLDEN_STEPS):
        for x, f in ((x1, f1), (x2, f2)):
            if f > best:
                best_x, best = x, f
        if f1 >= f2:
            b, x2, f2 = x2, x1, f1
            x1 = b - g * (b - a)
            f1 = rate(x1)
        else:
            a, x1, f1 = x1, x2, f2
            x2 = a + g * (b - a)
            f2 = rate(x2)
    for x, f in ((x1, f1), (x2, f2)):
        if f > best:
            best_x, best = x, f
    return at(best_x), best
