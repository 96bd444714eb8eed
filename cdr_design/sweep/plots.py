"""PNG figures of a finished study (matplotlib's object API on the Agg canvas; no pyplot).

``c_min_vs_N.png``    the least certified coupling gain of each route versus N (log-log)
``decay_rate.png``    the certified decay rate versus each varied spec path (or N)
``contingency.png``   the points' results per removed-link set (stacked bars)

``rows`` and ``varied`` are as in :mod:`cdr_design.sweep.summary`: the points of
``points.csv`` in study order and the varied columns in study order.  Seeds are
replicates: every line is the median over them with their spread (min..max) around it.
"""

from __future__ import annotations

import math
import statistics
from collections import Counter
from collections.abc import Sequence
from pathlib import Path

from cdr_design.errors import OutputError
from cdr_design.sweep.summary import (
    Row, distinct, finite, group_columns, groups, natural_key, result, result_order, short,
    varying,
)

__all__ = [
    "ROUTES", "LEGEND_LINES", "CONTINGENCY_LABELS", "TICK_WIDTH", "FILES",
    "c_min_figure", "decay_figure", "contingency_figure", "transient_figure", "write_plots",
]

#: The c_min columns drawn, with their legend names.
ROUTES = (("c_min_lemma3", "lemma3"), ("c_min_spectral", "spectral"), ("grid_threshold_exact", "exact (grid threshold)"))

#: A legend names at most this many lines; the rest are drawn, unnamed, and the legend's
#: title says how many it leaves out (a legend of hundreds of entries hides the plot).
LEGEND_LINES = 12

#: The contingency chart shows at most this many removed-link sets: those with most
#: failed points (a bar per set stops being readable beyond this at a page's width).
CONTINGENCY_LABELS = 60

#: A category's tick label has at most this many characters (summary.short).
TICK_WIDTH = 28

_AGENTS = "graph.agents"
_FAMILY = "graph.family"
_REMOVED = "failures.removed"
_NO_REMOVAL = "(none)"
_ROUTE_STYLE = (("-", "o"), ("--", "s"), (":", "^"))
_PALETTE = ("tab:blue", "tab:orange", "tab:red", "tab:purple", "tab:brown", "tab:pink",
            "tab:gray", "tab:olive", "tab:cyan", "gold", "navy", "maroon")
_OK_COLOUR = "tab:green"


def _figure(width: float, height: float):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _number(value) -> float | None:
    """``value`` as a finite float, or None when it is not one (``"auto"``, a matrix)."""
    if isinstance(value, bool):
        return None
    try:
        x = float(value)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def _combo_label(columns: Sequence[str], key: tuple) -> str:
    return ", ".join(f"{c}={v}" for c, v in zip(columns, key))


def _spread(values: list[float]) -> tuple[float, float, float]:
    return statistics.median(values), min(values), max(values)


def _legend(ax, drawn: int, title: str | None = None) -> None:
    """A legend of the first :data:`LEGEND_LINES` lines; its title counts the others."""
    if not drawn:
        return
    if drawn > LEGEND_LINES:
        more = f"first {LEGEND_LINES} of {drawn} lines named"
        title = f"{title}; {more}" if title else more
    _outside_legend(ax, title)


def _outside_legend(ax, title: str | None) -> None:
    """The legend to the right of the axes, where it hides no data."""
    ax.legend(fontsize=7, title=title, title_fontsize=7, loc="upper left",
              bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)


def _name(line, label: str, index: int) -> None:
    """Every line carries its full label as its gid; only the first few name themselves
    in the legend (:data:`LEGEND_LINES`)."""
    line.set_gid(label)
    line.set_label(label if index < LEGEND_LINES else "_" + label)


def _style(route_index: int, combo_index: int, combos: int):
    """Colour by route when there is one combination, else colour by combination and
    line style and marker by route."""
    ls, marker = _ROUTE_STYLE[route_index % len(_ROUTE_STYLE)]
    colour = _PALETTE[(route_index if combos <= 1 else combo_index) % len(_PALETTE)]
    return colour, ls, marker


def _width(combo_columns) -> float:
    """Room on the right for the legend: more when it names combinations."""
    return 9.5 if combo_columns else 8.0


def _pooled(rows: Sequence[Row], varied: Sequence[str]) -> str:
    """What a line's spread is over: the seeds, and the removed links when they vary."""
    return "over seeds and removed links" if varying(rows, (_REMOVED,)) and _REMOVED in varied else "over seeds"


def _note(ax, text: str) -> None:
    ax.text(0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center", fontsize=9)


#: Spec paths that each route's c_min does not depend on (it depends on the graph and the
#: observer's G, not on the deployed c or on which route certifies it): pooled, not lines.
C_MIN_FREE = ("design.c", "design.coupling")


def c_min_figure(rows: Sequence[Row], varied: Sequence[str]):
    """c_min versus N, one line per route and combination of the other varied values.

    x: ``graph.agents``; y: each route's c_min (``c_min_lemma3``, ``c_min_spectral``,
    ``grid_threshold_exact``), the median over the points at that N (their seeds, and their
    removed links when ``failures.removed`` varies, which the contingency chart shows)
    with their min..max as a shaded band; log-log, so only points with a positive
    finite value count.  A route with no value anywhere has no line.  When other
    non-seed varied columns take several values, each combination has its own lines,
    labelled with it (except :data:`C_MIN_FREE`, which are pooled); the legend names at most :data:`LEGEND_LINES` of them.
    None unless ``graph.agents`` takes at least two values.
    """
    rows = list(rows)
    if _AGENTS not in varied or len(distinct(rows, _AGENTS)) < 2:
        return None
    combo_columns = varying(rows, group_columns(varied, (_AGENTS, _REMOVED) + C_MIN_FREE))
    by_combo = groups(rows, combo_columns)
    fig = _figure(_width(combo_columns), 4.8)
    ax = fig.add_subplot()
    drawn = 0
    for j, (combo, members) in enumerate(by_combo.items()):
        by_n = groups(members, (_AGENTS,))
        for r, (column, route) in enumerate(ROUTES):
            xs, meds, los, his = [], [], [], []
            for (n,), at_n in sorted((k, v) for k, v in by_n.items() if k[0] is not None):
                values = finite(at_n, column, positive=True)
                if not values:
                    continue
                med, lo, hi = _spread(values)
                xs.append(float(n)), meds.append(med), los.append(lo), his.append(hi)
            if not xs:
                continue
            label = route if not combo_columns else f"{route}, {_combo_label(combo_columns, combo)}"
            colour, ls, marker = _style(r, j, len(by_combo))
            (line,) = ax.plot(xs, meds, ls=ls, marker=marker, color=colour, lw=1.3, ms=4)
            _name(line, label, drawn)
            band = ax.fill_between(xs, los, his, color=colour, alpha=0.18, lw=0)
            band.set_gid("band: " + label)
            band.set_label("_band: " + label)
            drawn += 1
    ax.set_xscale("log")
    ax.set_yscale("log")
    ns = sorted(float(n) for n in distinct(rows, _AGENTS))
    if len(ns) <= 12:
        from matplotlib.ticker import NullLocator

        ax.set_xticks(ns, labels=[f"{n:g}" for n in ns])  # the study's N, not powers of ten
        ax.xaxis.set_minor_locator(NullLocator())
    ax.set_xlabel("N (agents)")
    ax.set_ylabel("c_min: least certified coupling gain")
    title = "c_min versus network size"
    if _FAMILY in varied:
        families = [str(f) for f in distinct(rows, _FAMILY)]
        title += ": " + ", ".join(families[:4]) + (f" and {len(families) - 4} more" if len(families) > 4 else "")
    ax.set_title(title, fontsize=10)
    if drawn:
        _legend(ax, drawn, "median; band: min..max " + _pooled(rows, varied))
    else:
        _note(ax, "no point has a c_min")
    return fig


def _x_columns(rows: Sequence[Row], varied: Sequence[str]) -> list[str]:
    """The decay figure's x columns: each varied dotted spec path that takes two values
    or more; without one, ``graph.agents`` when it varies."""
    paths = [v for v in group_columns(varied)
             if "." in v and not v.startswith(("graph.", "failures."))]
    paths = list(varying(rows, paths))
    if paths:
        return paths
    return list(varying(rows, (_AGENTS,))) if _AGENTS in varied else []


def _decay_panel(ax, rows: list[Row], varied: Sequence[str], x: str) -> None:
    values = distinct(rows, x)
    numbers = [_number(v) for v in values]
    numeric = all(n is not None for n in numbers)
    if numeric:
        order = sorted(values, key=_number)
        position = {v: _number(v) for v in values}
    else:
        order = values
        position = {v: float(k) for k, v in enumerate(values)}
    combo_columns = varying(rows, group_columns(varied, (x, _REMOVED)))
    by_combo = groups(rows, combo_columns)
    width = 0.6 / max(1, len(by_combo))
    drawn = 0
    for j, (combo, members) in enumerate(by_combo.items()):
        by_x = groups(members, (x,))
        xs, meds, los, his = [], [], [], []
        for v in order:
            rates = finite(by_x.get((v,), ()), "decay_rate")
            if rates:
                med, lo, hi = _spread(rates)
                xs.append(position[v]), meds.append(med), los.append(lo), his.append(hi)
        if not xs:
            continue
        label = _combo_label(combo_columns, combo) if combo_columns else "median"
        colour = _PALETTE[j % len(_PALETTE)]
        if numeric:
            (line,) = ax.plot(xs, meds, marker="o", ms=4, lw=1.3, color=colour)
            band = ax.fill_between(xs, los, his, color=colour, alpha=0.18, lw=0)
        else:
            shift = (j - (len(by_combo) - 1) / 2) * width  # side by side within a category
            xs = [p + shift for p in xs]
            (line,) = ax.plot(xs, meds, marker="o", ms=5, ls="none", color=colour)
            band = ax.vlines(xs, los, his, color=colour, lw=1.5)
        _name(line, label, drawn)
        band.set_gid("band: " + label)
        band.set_label("_band: " + label)
        drawn += 1
    if numeric:
        lo = min(position.values())
        if lo > 0 and max(position.values()) > 10 * lo:
            ax.set_xscale("log")
    else:
        ax.set_xticks(range(len(order)), labels=[short(str(v), TICK_WIDTH) for v in order],
                      rotation=30 if len(order) > 4 or max(len(str(v)) for v in order) > 8 else 0,
                      ha="right" if len(order) > 4 else "center", fontsize=8)
        ax.set_xlim(-0.5, len(order) - 0.5)
    ax.set_xlabel(x + (" (agents)" if x == _AGENTS else ""))
    ax.set_ylabel("certified decay rate (1/s)")
    ax.set_title(f"certified decay rate versus {x}", fontsize=10)
    if drawn:
        _legend(ax, drawn, "median; " + ("band" if numeric else "bar") + ": min..max " + _pooled(rows, varied))
    else:
        _note(ax, "no point has a certified decay rate")


def decay_figure(rows: Sequence[Row], varied: Sequence[str]):
    """The certified decay rate (``decay_rate``, docs/maths.md M9) versus the varied
    parameter: one panel per varied dotted spec path taking two values or more
    (``design.c``, ``system.S``, ...), or versus ``graph.agents`` when there is none;
    None when neither varies.

    Each panel's y is the median over the points that have a rate (their seeds, and
    their removed links when those vary) with the min..max spread; one line per
    combination of the other non-seed varied values (legend capped at
    :data:`LEGEND_LINES`).  A numeric x (every value parses as a finite float) is a line,
    on a log axis when positive and spanning more than a decade; otherwise x is
    categorical: points per category, in study order, with the spread as a bar.
    """
    rows = list(rows)
    xs = _x_columns(rows, varied)
    if not xs:
        return None
    others = varying(rows, group_columns(varied, (_REMOVED,)))
    fig = _figure(_width(others[1:]), 0.8 + 3.6 * len(xs))
    for k, x in enumerate(xs):
        _decay_panel(fig.add_subplot(len(xs), 1, k + 1), rows, varied, x)
    return fig


def _removed(row: Row) -> str:
    value = row.get(_REMOVED)
    return _NO_REMOVAL if value in (None, "") else str(value)


def _colours(results: Sequence[str]) -> dict[str, str]:
    """One colour per result: ``ok`` green, the others the palette in display order."""
    out, k = {}, 0
    for name in results:
        if name == "ok":
            out[name] = _OK_COLOUR
        else:
            out[name] = _PALETTE[k % len(_PALETTE)]
            k += 1
    return out


def contingency_figure(rows: Sequence[Row], varied: Sequence[str]):
    """The points' results per removed-link set: stacked bars of the number of points
    per result (``ok``, ``assumption 6``, ..., the other outcomes by name), one colour
    per result.  Sets are ordered by their links' numbers (``"2->3"`` before
    ``"2->10"``); beyond :data:`CONTINGENCY_LABELS` sets only those with most failed
    points are shown, and the title says so.  None unless ``failures.removed`` is varied.
    """
    rows = list(rows)
    if _REMOVED not in varied or not rows:
        return None
    per_label: dict[str, Counter] = {}
    for row in rows:
        per_label.setdefault(_removed(row), Counter())[result(row)] += 1
    labels = sorted(per_label, key=lambda s: (s != _NO_REMOVAL, natural_key(s)))
    title = "results per removed-link set"
    if len(labels) > CONTINGENCY_LABELS:
        fails = {s: sum(n for name, n in per_label[s].items() if name != "ok") for s in labels}
        worst = set(sorted(labels, key=lambda s: (-fails[s], labels.index(s)))[:CONTINGENCY_LABELS])
        title += f" (the {CONTINGENCY_LABELS} of {len(labels)} with most failed points)"
        labels = [s for s in labels if s in worst]
    shown = Counter()
    for s in labels:
        shown.update(per_label[s])
    results = result_order(shown.elements())
    colours = _colours(results)
    fig = _figure(min(20.0, max(7.0, 2.5 + 0.22 * len(labels))), 4.8)
    ax = fig.add_subplot()
    positions = list(range(len(labels)))
    bottom = [0] * len(labels)
    for name in results:
        heights = [per_label[s][name] for s in labels]
        ax.bar(positions, heights, bottom=bottom, width=0.8, color=colours[name], label=name)
        bottom = [b + h for b, h in zip(bottom, heights)]
    ax.set_xticks(positions, labels=labels, rotation=90 if len(labels) > 8 else 0,
                  fontsize=7 if len(labels) > 20 else 8)
    ax.set_xlim(-0.6, len(labels) - 0.4)
    ax.set_xlabel("removed links (i->j directed, i-j undirected)")
    ax.set_ylabel("points")
    ax.set_title(title, fontsize=10)
    _outside_legend(ax, "result")
    return fig


#: The figures, in the order written.
def transient_figure(rows: Sequence[Row], varied: Sequence[str]):
    """The observer error's peak amplification versus ``graph.agents`` (docs/maths.md M21):
    the numeric peak ``max_t ||exp(M t)||`` (solid, where computed) and the certified peak bound
    (dashed), the median over seeds, one colour per combination of the other varied values
    (``design.c``, ``design.string_gain``, ...); log-log.  None unless the agents vary and some
    point has a transient number."""
    rows = list(rows)
    if _AGENTS not in varied or not varying(rows, (_AGENTS,)):
        return None
    if not any(finite([r], "peak_numeric") or finite([r], "peak_certified") for r in rows):
        return None
    combo_columns = varying(rows, group_columns(varied, (_AGENTS, _REMOVED)))
    by_combo = groups(rows, combo_columns)
    fig = _figure(_width(combo_columns), 4.4)
    ax = fig.add_subplot()
    drawn = 0
    for j, (combo, members) in enumerate(by_combo.items()):
        label = _combo_label(combo_columns, combo) if combo_columns else "median"
        colour = _PALETTE[j % len(_PALETTE)]
        by_n = groups(members, (_AGENTS,))
        order = sorted(by_n, key=lambda k: _number(k[0]) or 0.0)
        for column, style, what in (("peak_numeric", "-", "numeric"), ("peak_certified", "--", "certified")):
            xs, ys = [], []
            for key in order:
                values = finite(by_n[key], column)
                if values:
                    xs.append(_number(key[0])), ys.append(statistics.median(values))
            if xs:
                (line,) = ax.plot(xs, ys, style, marker="o", ms=4, lw=1.3, color=colour)
                _name(line, f"{label}: {what}", drawn)
                drawn += 1
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(_AGENTS + " (agents)")
    ax.set_ylabel("peak of ||e(t)|| / ||e(0)||")
    ax.set_title("observer-error amplification versus network size", fontsize=10)
    _legend(ax, drawn, "solid: numeric peak; dashed: certified bound; median " + _pooled(rows, varied))
    return fig


FILES = (("c_min_vs_N.png", c_min_figure), ("decay_rate.png", decay_figure),
         ("contingency.png", contingency_figure), ("transient_peak.png", transient_figure))


def write_plots(rows: Sequence[Row], varied: Sequence[str], folder: str | Path) -> tuple[Path, ...]:
    """Write the figures that apply into ``folder`` (created if needed), each atomically
    (never a half-written PNG); returns the paths written.

    Raises
    ------
    OutputError
        The folder cannot be made, or a figure's path is refused or cannot be written.
    """
    from cdr_design.files import write_bytes_atomic

    rows = list(rows)
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(str(folder), f"cannot make the folder {str(folder)!r}: "
                          f"{exc.strerror or exc}") from None
    written = []
    for name, build in FILES:
        fig = build(rows, varied)
        if fig is None:
            continue
        path = folder / name
        write_bytes_atomic(path, lambda fh, fig=fig: fig.savefig(fh, dpi=110, format="png"))
        written.append(path)
    return tuple(written)
