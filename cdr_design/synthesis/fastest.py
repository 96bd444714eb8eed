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
from dataclasses import dataclass

import numpy as np

from cdr_design.synthesis.exact import _abscissae, _problem, _reflected
from cdr_design.rules import abscissa_rounding

__all__ = ["GridThreshold", "grid_threshold", "fastest_c", "GRID_BELOW", "GRID_ABOVE", "GRID_PER_DECADE",
           "SEARCH_PER_DECADE", "GOLDEN_STEPS"]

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


@dataclass(frozen=True)
class GridThreshold:
    """Where the error dynamics start to be Hurwitz on a log grid of c: a GRID RESULT, not a certificate.

    Attributes
    ----------
    threshold : float
        The least grid c from which on every grid point is Hurwitz (``lo`` when all
        are; ``inf`` when the top of the grid is not).
    lo, hi : float
        The grid's ends.
    points : int
    label : str
        E.g. ``"<= 0.001 (...)"``, ``"in (0.56, 1] (...)"``, ``"> 1000 (...)"``.
    c_values, abscissae : tuple of float
        The grid and the numeric max abscissa at each point (the evidence).
    hurwitz : tuple of bool
        Each point's verdict: abscissa below ``-rules.abscissa_rounding``.
    """

    threshold: float
    lo: float
    hi: float
    points: int
    label: str
    c_values: tuple
    abscissae: tuple
    hurwitz: tuple



def _log_grid(lo: float, hi: float, per_decade: int) -> np.ndarray:
    decades = math.log10(hi / lo)
    points = max(2, int(round(per_decade * decades)) + 1)
    grid = np.logspace(math.log10(lo), math.log10(hi), points)
    grid[0], grid[-1] = lo, hi  # exact ends
    return grid


def grid_threshold(A_H, G, H, centers, c_ref: float, *, below: float = GRID_BELOW,
                   above: float = GRID_ABOVE, per_decade: int = GRID_PER_DECADE) -> GridThreshold:
    """The least c on a log grid ``c_ref x below .. c_ref x above`` from which on every grid point is Hurwitz.

    A point is Hurwitz when the numeric max over the centres of ``abscissa(A_H - c z
    G H)`` is below ``-rules.abscissa_rounding`` (the rounding margin of the report's
    error-dynamics check).  A GRID RESULT: nothing is claimed between grid points or
    off the centres.  If every point is Hurwitz the threshold is ``lo`` and the
    label says ``"<= lo"``; if the top point is not, it is ``inf``.
    """
    lo, hi = float(c_ref) * below, float(c_ref) * above
    if not (0 < lo < hi < np.inf):
        raise ValueError(f"grid_threshold: need 0 < c_ref x below < c_ref x above, got {lo!r}, {hi!r}")
    p = _problem(A_H, G, H)
    z = _reflected(centers)[0] if p.real else np.asarray(centers, dtype=complex)
    grid = _log_grid(lo, hi, per_decade)
    absc = np.array([float(_abscissae(p, float(c), z).max()) if z.size else -np.inf for c in grid])
    ok = np.array([absc[i] < -abscissa_rounding(p.A_H, np.asarray(G), np.asarray(H), float(c), z)
                   for i, c in enumerate(grid)])
    n = grid.size
    where = f"on a {n}-point log grid from {lo:.3g} to {hi:.3g}"
    if ok.all():
        threshold, label = lo, f"<= {lo:.3g} (every point Hurwitz {where})"
    elif not ok[-1]:
        threshold, label = np.inf, f"> {hi:.3g} (not Hurwitz at the top {where})"
    else:
        j = int(np.flatnonzero(~ok)[-1]) + 1
        threshold, label = float(grid[j]), f"in ({grid[j - 1]:.3g}, {grid[j]:.3g}] ({where})"
    return GridThreshold(float(threshold), lo, hi, n, label, tuple(float(c) for c in grid),
                         tuple(float(a) for a in absc), tuple(bool(v) for v in ok))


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
