"""The figures and the printed summary of a finished study (cdr_design.sweep.plots, .summary).

Synthetic rows built here, typed as points.csv is read.  The medians are computed here
independently (statistics.median) and compared with what the figures hold; every value
passes from the rows to the artists as a Python float, with no arithmetic in between,
so the comparisons allow only a relative 1e-12 (nothing that a BLAS kernel touches).
"""

from __future__ import annotations

import re
import statistics
from collections import Counter

import pytest

from cdr_design.errors import OutputError
from cdr_design.sweep.columns import MEASURED, PointOutcome
from cdr_design.sweep.plots import (
    CONTINGENCY_LABELS, LEGEND_LINES, c_min_figure, contingency_figure, decay_figure,
    write_plots,
)
from cdr_design.sweep.summary import GROUP_LINES, summary_table

PNG = b"\x89PNG\r\n\x1a\n"
REL = 1e-12  # values reach the artists unchanged (see the module docstring)


def row(**values) -> dict:
    """A full row: every measured column empty unless given (dots as double underscores)."""
    out = {"key": f"k{len(values)}-{id(values)}"}
    out.update({name: None for name, _ in MEASURED})
    out["outcome"] = PointOutcome.OK.value
    out.update({k.replace("__", "."): v for k, v in values.items()})
    return out


def failed_row(assumption: str | None = None, outcome: PointOutcome = PointOutcome.ASSUMPTION, **values) -> dict:
    return row(outcome=outcome.value, assumption=assumption, message="fails", **values)


def lines(ax) -> dict:
    return {line.get_gid(): line for line in ax.get_lines()}


def band(ax, label: str):
    (found,) = [c for c in ax.collections if c.get_gid() == "band: " + label]
    return found


def band_extent(collection, x: float) -> tuple[float, float]:
    """The band's lowest and highest y at ``x`` (fill_between's polygon vertices there)."""
    ys = [y for path in collection.get_paths() for vx, y in path.vertices if vx == pytest.approx(x, rel=REL)]
    return min(ys), max(ys)


# --- c_min versus N ---------------------------------------------------------------------

def _lemma3(n: int, seed: int) -> float:
    return n * (1.0 + 0.37 * seed) + seed ** 2


def _spectral(n: int, seed: int) -> float:
    return 0.5 * n ** 0.5 * (1.0 + 0.11 * seed)


def c_min_rows():
    rows = []
    for n in (10, 30, 100):
        for seed in range(4):
            rows.append(row(graph__agents=n, graph__seed=seed, c_min_lemma3=_lemma3(n, seed),
                            c_min_spectral=_spectral(n, seed), c_min=_spectral(n, seed)))
        # a failed point at every N: its empty cells must not move the medians
        rows.append(failed_row("6", graph__agents=n, graph__seed=9))
    return rows


def test_c_min_lines_are_the_medians_over_seeds_with_a_min_max_band_on_log_axes():
    fig = c_min_figure(c_min_rows(), ("graph.agents", "graph.seed"))
    ax = fig.axes[0]
    found = lines(ax)
    assert set(found) == {"lemma3", "spectral"}  # grid_threshold_exact is empty everywhere: no line
    assert ax.get_xscale() == "log" and ax.get_yscale() == "log"
    for label, route in (("lemma3", _lemma3), ("spectral", _spectral)):
        line = found[label]
        assert list(line.get_xdata()) == [10.0, 30.0, 100.0]
        for n, y in zip((10, 30, 100), line.get_ydata()):
            values = [route(n, s) for s in range(4)]
            assert y == pytest.approx(statistics.median(values), rel=REL)
            lo, hi = band_extent(band(ax, label), n)
            assert lo == pytest.approx(min(values), rel=REL)
            assert hi == pytest.approx(max(values), rel=REL)
    assert ax.get_xlabel() == "N (agents)"
    assert ax.get_legend().get_title().get_text() == "median; band: min..max over seeds"
    assert "exact (grid)" not in [t.get_text() for t in ax.get_legend().get_texts()]


def test_c_min_has_one_line_per_route_and_combination_pooling_removals_and_naming_the_family():
    rows = []
    for c, scale in (("0.1", 1.0), ("0.5", 3.0)):
        for n in (20, 200):
            for seed in range(2):
                for removed in ("1->2", "2->3"):
                    value = scale * n + seed + (0.5 if removed == "2->3" else 0.0)
                    rows.append(row(graph__family="ring", graph__agents=n, graph__seed=seed,
                                    failures__removed=removed, design__decay_rate=c,
                                    c_min_lemma3=value, grid_threshold_exact=value / 7))
    varied = ("graph.family", "graph.agents", "graph.seed", "failures.removed", "design.decay_rate")
    ax = c_min_figure(rows, varied).axes[0]
    found = lines(ax)
    # graph.family takes one value: not a combination column; failures.removed is pooled
    assert set(found) == {"lemma3, design.decay_rate=0.1", "lemma3, design.decay_rate=0.5",
                          "exact (grid threshold), design.decay_rate=0.1", "exact (grid threshold), design.decay_rate=0.5"}
    at = [r["c_min_lemma3"] for r in rows if r["design.decay_rate"] == "0.5" and r["graph.agents"] == 200]
    assert len(at) == 4
    assert found["lemma3, design.decay_rate=0.5"].get_ydata()[1] == pytest.approx(statistics.median(at), rel=REL)
    assert band_extent(band(ax, "lemma3, design.decay_rate=0.5"), 200) == pytest.approx((min(at), max(at)), rel=REL)
    assert "ring" in ax.get_title()
    assert ax.get_legend().get_title().get_text().endswith("over seeds and removed links")


def test_c_min_legend_is_capped_but_every_line_is_drawn():
    combos = LEGEND_LINES  # x 3 routes: more lines than the legend names
    rows = [row(graph__agents=n, graph__seed=0, design__decay_rate=str(k),
                c_min_lemma3=1.0 + k + n, c_min_spectral=2.0 + k + n, grid_threshold_exact=0.5 + k + n)
            for k in range(combos) for n in (5, 50)]
    ax = c_min_figure(rows, ("graph.agents", "graph.seed", "design.decay_rate")).axes[0]
    assert len(lines(ax)) == 3 * combos
    legend = ax.get_legend()
    assert len(legend.get_texts()) == LEGEND_LINES
    assert f"first {LEGEND_LINES} of {3 * combos} lines" in legend.get_title().get_text()


def test_c_min_pools_the_deployed_c_and_route_which_the_bounds_do_not_depend_on():
    rows = [row(graph__agents=n, graph__seed=0, design__coupling=route, design__c=c,
                c_min_lemma3=float(n) + (0.5 if route == "spectral" else 0.0))
            for route in ("lemma3", "spectral") for c in ("auto", "10") for n in (5, 50)]
    ax = c_min_figure(rows, ("graph.agents", "graph.seed", "design.coupling", "design.c")).axes[0]
    found = lines(ax)
    assert set(found) == {"lemma3"}
    assert list(found["lemma3"].get_ydata()) == pytest.approx([5.25, 50.25], rel=REL)


def test_c_min_figure_is_none_unless_n_takes_two_values():
    rows = c_min_rows()
    assert c_min_figure(rows, ("graph.seed",)) is None
    one_n = [r for r in rows if r["graph.agents"] == 30]
    assert c_min_figure(one_n, ("graph.agents", "graph.seed")) is None


# --- decay rate -------------------------------------------------------------------------

def _rate(k: int, seed: int) -> float:
    return 0.1 * (k + 1) + 0.03 * seed ** 2


def test_decay_figure_numeric_x_is_a_line_sorted_by_value_and_log_scaled_over_decades():
    values = ("1", "0.01", "0.1")  # study order is not numeric order
    rows = [row(design__decay_rate=v, graph__seed=s, decay_rate=_rate(k, s))
            for k, v in enumerate(values) for s in range(3)]
    rows.append(failed_row(outcome=PointOutcome.INFEASIBLE, design__decay_rate="1", graph__seed=7))
    ax = decay_figure(rows, ("design.decay_rate", "graph.seed")).axes[0]
    (line,) = ax.get_lines()
    assert list(line.get_xdata()) == [0.01, 0.1, 1.0]
    expected = [statistics.median(_rate(values.index(v), s) for s in range(3)) for v in ("0.01", "0.1", "1")]
    assert list(line.get_ydata()) == pytest.approx(expected, rel=REL)
    assert ax.get_xscale() == "log"
    assert ax.get_xlabel() == "design.decay_rate"

    linear = [r | {"design.decay_rate": str(2 + values.index(r["design.decay_rate"]))} for r in rows]
    ax = decay_figure(linear, ("design.decay_rate", "graph.seed")).axes[0]
    assert ax.get_xscale() == "linear"  # 2..4 spans less than a decade


def test_decay_figure_categorical_x_is_points_per_category_in_study_order():
    values = ("auto", "10", "[[0, 2.0], [-2.0, 0]]")
    rows = [row(design__c=v, graph__seed=s, decay_rate=_rate(k, s))
            for k, v in enumerate(values) for s in range(4)]
    ax = decay_figure(rows, ("graph.seed", "design.c")).axes[0]
    assert [t.get_text() for t in ax.get_xticklabels()] == list(values)
    (line,) = ax.get_lines()
    assert line.get_linestyle() == "None"  # points, not a line through categories
    assert list(line.get_xdata()) == [0.0, 1.0, 2.0]
    expected = [statistics.median(_rate(k, s) for s in range(4)) for k in range(3)]
    assert list(line.get_ydata()) == pytest.approx(expected, rel=REL)
    spread = band(ax, "median").get_segments()
    for k, seg in enumerate(spread):
        rates = [_rate(k, s) for s in range(4)]
        assert (seg[0][0], seg[0][1], seg[1][1]) == pytest.approx((k, min(rates), max(rates)), rel=REL)


def test_decay_figure_has_a_panel_per_spec_path_else_n_else_none():
    rows = [row(graph__agents=n, graph__seed=s, design__c=c, system__S=S, decay_rate=0.1 * n + s)
            for n in (4, 8) for s in range(2) for c in ("5", "50") for S in ("[[0]]", "[[0, 1], [-1, 0]]")]
    two = decay_figure(rows, ("graph.agents", "graph.seed", "design.c", "system.S"))
    assert [ax.get_xlabel() for ax in two.axes] == ["design.c", "system.S"]
    # with two combinations of the others (graph.agents x system.S) in the design.c panel
    assert set(lines(two.axes[0])) == {"graph.agents=4, system.S=[[0]]", "graph.agents=4, system.S=[[0, 1], [-1, 0]]",
                                       "graph.agents=8, system.S=[[0]]", "graph.agents=8, system.S=[[0, 1], [-1, 0]]"}
    fallback = decay_figure(rows, ("graph.agents", "graph.seed"))
    assert [ax.get_xlabel() for ax in fallback.axes] == ["graph.agents (agents)"]
    assert decay_figure(rows, ("graph.seed",)) is None
    one = [r for r in rows if r["graph.agents"] == 4 and r["design.c"] == "5"]
    assert decay_figure(one, ("graph.agents", "graph.seed", "design.c")) is None  # nothing varies


# --- contingency ------------------------------------------------------------------------

def contingency_rows():
    plan = {  # label: results (ok, or the failed assumption, or another outcome)
        "2->10": ["ok", "6", "6", "3"],
        "2->3": ["ok", "ok", "ok", "6"],
        "1-4": ["3", PointOutcome.INFEASIBLE, "ok"],
        "3->5, 2-4": ["6", "6", PointOutcome.LOST],
    }
    rows = []
    for label, results in plan.items():
        for seed, what in enumerate(results):
            if what == "ok":
                rows.append(row(failures__removed=label, failures__seed=seed))
            elif isinstance(what, PointOutcome):
                rows.append(failed_row(outcome=what, failures__removed=label, failures__seed=seed))
            else:
                rows.append(failed_row(what, failures__removed=label, failures__seed=seed))
    return rows


def _bars(ax) -> dict[str, list[float]]:
    return {c.get_label(): [p.get_height() for p in c.patches] for c in ax.containers}


def test_contingency_bars_count_the_results_per_label_in_numeric_order():
    rows = contingency_rows()
    ax = contingency_figure(rows, ("failures.removed", "failures.seed")).axes[0]
    labels = [t.get_text() for t in ax.get_xticklabels()]
    assert labels == ["1-4", "2->3", "2->10", "3->5, 2-4"]
    counts = Counter()
    for r in rows:
        what = r["outcome"] if r["outcome"] != "assumption" else f"assumption {r['assumption']}"
        counts[(r["failures.removed"], what)] += 1
    bars = _bars(ax)
    assert list(bars) == ["ok", "assumption 6", "assumption 3", "infeasible", "lost"]
    for name, heights in bars.items():
        assert heights == [counts[(label, name)] for label in labels], name
    # stacked: each bar starts where the one below it ends, and the stack is the label's total
    tops = [sum(bars[name][k] for name in bars) for k in range(len(labels))]
    assert tops == [sum(1 for r in rows if r["failures.removed"] == label) for label in labels]
    last = ax.containers[-1].patches
    assert [p.get_y() + p.get_height() for p in last] == tops
    # one colour per result, the same on every bar
    colours = [{p.get_facecolor() for p in c.patches} for c in ax.containers]
    assert all(len(c) == 1 for c in colours) and len({next(iter(c)) for c in colours}) == len(colours)


def test_contingency_with_many_labels_shows_those_with_most_failures():
    total = CONTINGENCY_LABELS + 15
    rows = []
    for k in range(1, total + 1):
        fails = k % 7  # 0..6 failed points out of 6 + 1
        rows += [failed_row("6", failures__removed=f"1->{k}", failures__seed=s) for s in range(fails)]
        rows += [row(failures__removed=f"1->{k}", failures__seed=s) for s in range(fails, 7)]
    ax = contingency_figure(rows, ("failures.removed", "failures.seed")).axes[0]
    labels = [t.get_text() for t in ax.get_xticklabels()]
    assert len(labels) == CONTINGENCY_LABELS
    shown = {int(s.split("->")[1]) for s in labels}
    left_out = set(range(1, total + 1)) - shown
    assert max(k % 7 for k in left_out) <= min(k % 7 for k in shown)
    assert [int(s.split("->")[1]) for s in labels] == sorted(shown)  # still in numeric order
    assert f"{CONTINGENCY_LABELS} of {total}" in ax.get_title()


def test_contingency_figure_is_none_unless_removals_vary():
    rows = contingency_rows()
    assert contingency_figure(rows, ("failures.seed",)) is None


# --- write_plots ------------------------------------------------------------------------

def test_write_plots_writes_the_figures_that_apply_as_png(tmp_path):
    folder = tmp_path / "results"
    written = write_plots(c_min_rows(), ("graph.agents", "graph.seed"), folder)
    assert [p.name for p in written] == ["c_min_vs_N.png", "decay_rate.png"]
    assert sorted(p.name for p in folder.iterdir()) == ["c_min_vs_N.png", "decay_rate.png"]  # no temporaries
    for path in written:
        assert path.read_bytes()[:8] == PNG
    only = write_plots(contingency_rows(), ("failures.removed", "failures.seed"), tmp_path / "other")
    assert [p.name for p in only] == ["contingency.png"]
    assert write_plots(c_min_rows(), ("graph.seed",), tmp_path / "none") == ()


def test_write_plots_into_a_file_is_an_output_error_naming_it(tmp_path):
    blocker = tmp_path / "results"
    blocker.write_text("not a folder")
    with pytest.raises(OutputError) as info:
        write_plots(c_min_rows(), ("graph.agents", "graph.seed"), blocker)
    assert info.value.field == str(blocker)


# --- summary_table ----------------------------------------------------------------------

def _cells(line: str) -> list[str]:
    return re.split(r"\s{2,}", line.strip())


def _counts(lines: list[str]) -> dict[str, str]:
    """The result table: its two-cell lines, the header included, the rule left out."""
    return {c[0]: c[1] for c in map(_cells, lines) if len(c) == 2 and not c[0].startswith("-")}


def test_summary_counts_results_and_gives_group_medians():
    rows = [
        row(graph__agents=5, graph__seed=0, design__c="auto", c_min=2.0, decay_rate=0.5),
        row(graph__agents=5, graph__seed=1, design__c="auto", c_min=4.0, decay_rate=0.25),
        failed_row("6", graph__agents=5, graph__seed=2, design__c="auto"),
        row(graph__agents=5, graph__seed=0, design__c="10", c_min=1.234567, decay_rate=0.1),
        failed_row("3", graph__agents=9, graph__seed=0, design__c="auto"),
        failed_row("6", graph__agents=9, graph__seed=1, design__c="auto"),
        failed_row(outcome=PointOutcome.INFEASIBLE, graph__agents=9, graph__seed=0, design__c="10"),
    ]
    text = summary_table(rows, ("graph.agents", "graph.seed", "design.c"))
    lines = text.splitlines()
    counts = _counts(lines)
    assert counts == {"result": "points", "ok": "3", "assumption": "3", "assumption 6": "2",
                      "assumption 3": "1", "infeasible": "1", "total": "7"}
    names = [_cells(line)[0] for line in lines[4:10]]
    assert names == ["ok", "assumption", "assumption 6", "assumption 3", "infeasible", "total"]
    assert lines[6].startswith("  assumption 6")  # under its outcome
    header = next(line for line in lines if line.startswith("graph.agents"))
    assert _cells(header) == ["graph.agents", "design.c", "points", "ok", "failed",
                              "median c_min", "median decay rate"]
    body = [_cells(line) for line in lines[lines.index(header) + 2:]]
    assert body == [
        ["5", "auto", "3", "2", "1", "3.000", "0.3750"],  # medians over the two that have them
        ["5", "10", "1", "1", "0", "1.235", "0.1000"],
        ["9", "auto", "2", "0", "2", "-", "-"],
        ["9", "10", "1", "0", "1", "-", "-"],
    ]
    # width-aligned: text columns start, number columns end, at the header's offsets
    spans = [_spans(line) for line in [header] + lines[lines.index(header) + 2:]]
    assert len({tuple(s[0] for s in line[1:2]) + tuple(s[1] for s in line[2:]) for line in spans}) == 1
    assert len({line[1][0] for line in spans}) == 1  # design.c, left-aligned text
    assert len({line[0][1] for line in spans}) == 1  # graph.agents, numbers: right-aligned


def _spans(line: str) -> list[tuple[int, int]]:
    """Where each cell (words joined by single spaces) starts and ends."""
    return [m.span() for m in re.finditer(r"\S+(?: \S+)*", line)]


def test_summary_truncates_after_the_group_limit():
    extra = 7
    rows = [row(design__c=str(k), graph__seed=0, c_min=float(k), decay_rate=1.0)
            for k in range(GROUP_LINES + extra)]
    lines = summary_table(rows, ("design.c", "graph.seed")).splitlines()
    assert lines[-1] == f"... and {extra} more groups"
    header = next(i for i, line in enumerate(lines) if line.startswith("design.c"))
    assert len(lines) - header - 3 == GROUP_LINES  # header, rule, groups, truncation line


def test_summary_of_a_seeds_only_study_where_every_point_failed():
    rows = [failed_row("lemma1", graph__seed=s) for s in range(3)]
    rows.append(failed_row(outcome=PointOutcome.ERROR, graph__seed=3))
    lines = summary_table(rows, ("graph.seed",)).splitlines()
    assert lines[0] == "4 points"
    counts = _counts(lines)
    assert counts["assumption lemma1"] == "3" and counts["error"] == "1" and "ok" not in counts
    (group,) = [_cells(line) for line in lines if line.startswith("all points")]
    assert group == ["all points", "4", "0", "4", "-", "-"]
