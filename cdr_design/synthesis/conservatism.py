"""The conservatism report: every route's c_min side by side, and what it costs in decay rate.

For the design's G (docs/maths.md, M12): lemma3's c_min for each recipe that applies
(or Theorem 4's 1 / alpha, leaderless), the spectral c_min, and the exact threshold,
the least c on a log grid above which every grid point has Hurwitz error dynamics
(a grid result, not a certificate).  Beside each, the decay rate of the error
dynamics at 1.1 x that c_min, and at the chosen c; and c / c_min for the chosen
route.  The rates here are numeric (``exact.rate_estimate`` over the centres of the
certified eigenvalue enclosure): a report, stored under ``margins``.  The certified
rates are in ``certificates.coupling`` and ``certificates.decay``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cdr_design.synthesis.coupling import DEFAULT_C_FACTOR
from cdr_design.synthesis.exact import rate_estimate
from cdr_design.synthesis.lemma3 import RECIPES, Lemma3Result, lemma3
from cdr_design.errors import DesignError
from cdr_design.rules import DENSE_LIMIT
from cdr_design.spec import Coupling, Mode, Recipe

__all__ = ["Row", "Conservatism", "conservatism_report"]


@dataclass(frozen=True)
class Row:
    """One bound on c: its route, what it is, c_min, and the decay rate at 1.1 c_min.

    ``kind`` is ``"certificate"`` (a proven sufficient bound) or ``"grid"`` (the exact
    threshold found on a grid, not a certificate).
    """

    route: Coupling
    label: str
    c_min: float | None
    kind: str
    rate_at_default: float | None
    note: str = ""


@dataclass(frozen=True)
class Conservatism:
    """The report: the rows, the chosen c and route, and the rates at c."""

    rows: tuple[Row, ...]
    c: float
    route: Coupling
    c_min: float | None
    certified_rate: float
    rate_at_c: float | None
    grid: dict | None

    def to_json(self) -> dict:
        return {
            "bounds": [{"route": r.route.value, "label": r.label,
                        ("grid_threshold" if r.kind == "grid" else "c_min"): r.c_min, "kind": r.kind,
                        "rate_at_1.1_c_min": r.rate_at_default, "note": r.note} for r in self.rows],
            "c": self.c,
            "route": self.route.value,
            "c_over_c_min": self.c / self.c_min if self.c_min else None,
            "certified_rate_at_c": self.certified_rate,
            "rate_at_c": self.rate_at_c,
            "grid": self.grid,
        }


def _recipes(lbar, chosen: Lemma3Result, tried) -> list[Lemma3Result]:
    """Each Lemma 3 recipe that applies: the tried ones, and (up to the dense limit) every
    other closed form that is valid on this graph (``optimal`` only when it was asked for)."""
    out = {t.recipe: t for t in tried}
    if lbar.shape[0] <= DENSE_LIMIT:  # lbar: the matrix, or its Lemma3Work
        for recipe in RECIPES:
            if recipe in out or recipe is Recipe.OPTIMAL:
                continue
            try:
                out[recipe] = lemma3(lbar, recipe)[0]
            except DesignError:
                out[recipe] = None  # not valid on this graph
    return [out[r] if out[r] is not None else r for r in RECIPES if r in out]


def conservatism_report(spec, A_H, H, observer, cr, l3, tried, matrix, work=None) -> Conservatism:
    """Build the report for a fixed-gain design (module docstring); ``work``: the design's
    :class:`~cdr_design.synthesis.lemma3.Lemma3Work` of Lbar (its LU and bounds are reused)."""
    G = observer.G
    centers = cr.enclosure.centers if cr.enclosure is not None else None

    def rate_at(c):
        if centers is None or c is None or not np.isfinite(c):
            return None
        return float(rate_estimate(A_H, G, H, c, centers))

    rows: list[Row] = []
    if spec.design.mode is Mode.LEADER_FOLLOWER:
        for item in _recipes(work if work is not None else matrix, l3, tried):
            if isinstance(item, Recipe):
                rows.append(Row(Coupling.LEMMA3, f"Lemma 3, {item.value} recipe: 2 p_max / r0", None,
                                "certificate", None, "not valid on this graph (r0 <= 0)"))
                continue
            if not item.valid:
                rows.append(Row(Coupling.LEMMA3, f"Lemma 3, {item.recipe.value} recipe: 2 p_max / r0", None,
                                "certificate", None, f"not valid on this graph (r0 = {item.r0:.3g})"))
                continue
            note = "chosen recipe" if item.recipe is l3.recipe else ""
            rows.append(Row(Coupling.LEMMA3, f"Lemma 3, {item.recipe.value} recipe: 2 p_max / r0", item.c_min,
                            "certificate", rate_at(DEFAULT_C_FACTOR * item.c_min), note))
    else:
        e = cr.of(Coupling.LEMMA3)
        rows.append(Row(Coupling.LEMMA3, "Theorem 4: 1 / alpha", e.c_min, "certificate",
                        rate_at(DEFAULT_C_FACTOR * e.c_min) if e.c_min else None))
    sp = cr.of(Coupling.SPECTRAL)
    which = "Lbar" if spec.design.mode is Mode.LEADER_FOLLOWER else "L (nonzero)"
    rows.append(Row(Coupling.SPECTRAL, f"spectral: 1 / min Re eig({which})", sp.c_min, "certificate",
                    rate_at(DEFAULT_C_FACTOR * sp.c_min) if sp.c_min else None,
                    "" if sp.available else sp.detail))
    grid = None
    if cr.grid is not None:
        g = cr.grid
        grid = {"threshold": g.threshold, "lo": g.lo, "hi": g.hi, "points": g.points, "label": g.label}
        rows.append(Row(Coupling.EXACT, "exact: least c on the grid with Hurwitz error dynamics", g.threshold,
                        "grid", rate_at(DEFAULT_C_FACTOR * g.threshold), g.label))
    else:
        rows.append(Row(Coupling.EXACT, "exact: least c on the grid with Hurwitz error dynamics", None, "grid",
                        None, cr.of(Coupling.EXACT).detail))
    return Conservatism(rows=tuple(rows), c=cr.c, route=cr.route, c_min=cr.c_min,
                        certified_rate=cr.error_rate, rate_at_c=rate_at(cr.c), grid=grid)
