"""The printed summary of a finished study, and the grouping that the plots share.

``rows`` are the points of ``points.csv`` as dicts (column -> value typed by
:func:`cdr_design.sweep.columns.column_type`, or None for an empty cell) and ``varied``
the study's varied columns in study order.  The seeds (:data:`SEEDS`) are replicates,
never an axis: points that differ only in their seeds form one group, whose numbers
are medians over them.

Order: rows are taken in study order (the order the study expands its points), so
groups and the values of a column are listed in the order in which they first appear.
"""

from __future__ import annotations

import math
import re
import statistics
from collections import Counter
from collections.abc import Iterable, Mapping, Sequence

from cdr_design.sweep.columns import PointOutcome

__all__ = [
    "SEEDS", "Row", "group_columns", "distinct", "varying", "group_key", "groups",
    "finite", "result", "result_order", "failed", "natural_key", "short", "VALUE_WIDTH", "summary_table", "GROUP_LINES",
]

Row = Mapping[str, object]

#: The replicate columns: a group's numbers are medians over these, never an axis.
SEEDS = ("graph.seed", "failures.seed")

#: At most this many group lines in the summary; the rest are counted on one line.
GROUP_LINES = 40

#: A varied value is shown with at most this many characters (:func:`short`).
VALUE_WIDTH = 40

_NONE = "-"


def group_columns(varied: Sequence[str], leave_out: Iterable[str] = ()) -> tuple[str, ...]:
    """The varied columns that name a group: every one but the seeds and ``leave_out``."""
    out = set(SEEDS) | set(leave_out)
    return tuple(v for v in varied if v not in out)


def distinct(rows: Sequence[Row], column: str) -> list:
    """The values ``column`` takes in ``rows``, in order of first appearance (None left out)."""
    seen: dict = {}
    for row in rows:
        value = row.get(column)
        if value is not None:
            seen.setdefault(value, None)
    return list(seen)


def varying(rows: Sequence[Row], columns: Iterable[str]) -> tuple[str, ...]:
    """Those of ``columns`` that take at least two values in ``rows``."""
    return tuple(c for c in columns if len(distinct(rows, c)) >= 2)


def group_key(row: Row, columns: Sequence[str]) -> tuple:
    return tuple(row.get(c) for c in columns)


def groups(rows: Sequence[Row], columns: Sequence[str]) -> dict[tuple, list[Row]]:
    """``rows`` grouped by their values of ``columns``; groups in order of first appearance."""
    out: dict[tuple, list[Row]] = {}
    for row in rows:
        out.setdefault(group_key(row, columns), []).append(row)
    return out


def finite(rows: Iterable[Row], column: str, positive: bool = False) -> list[float]:
    """The finite values of ``column`` in ``rows`` (only those > 0 when ``positive``, for a
    log axis); empty cells, NaN and infinities are left out, as a median of them means
    nothing."""
    values = []
    for row in rows:
        value = row.get(column)
        if value is None:
            continue
        value = float(value)
        if math.isfinite(value) and (value > 0 or not positive):
            values.append(value)
    return values


def _outcome(row: Row) -> PointOutcome | str:
    value = row.get("outcome")
    try:
        return PointOutcome(value)
    except ValueError:
        return str(value)  # not an PointOutcome: shown by its text rather than hidden


def result(row: Row) -> str:
    """What became of a point, as the plots and the summary name it: ``"ok"``,
    ``"assumption 6"`` (the failed assumption's number), or the outcome's value."""
    outcome = _outcome(row)
    if outcome is PointOutcome.ASSUMPTION:
        return f"assumption {row.get('assumption') or '?'}"
    return outcome.value if isinstance(outcome, PointOutcome) else outcome


def failed(row: Row) -> bool:
    return _outcome(row) is not PointOutcome.OK


def natural_key(text: str) -> tuple:
    """Sort key that orders the numbers in ``text`` by value: ``"2->3"`` before ``"2->10"``."""
    pieces = re.split(r"(\d+)", text)
    return tuple((0, int(p), "") if p.isdigit() else (1, 0, p) for p in pieces if p)


def result_order(results: Iterable[str]) -> list[str]:
    """The results' display order: ``ok``, then the failed assumptions (most frequent
    first, then by number), then the other outcomes in the order of :class:`PointOutcome`,
    then anything else by name."""
    counts = Counter(results)
    names = [o.value for o in PointOutcome]

    def key(name: str):
        if name == PointOutcome.OK.value:
            return (0, 0, ())
        if name.startswith(PointOutcome.ASSUMPTION.value + " "):
            return (1, -counts[name], natural_key(name))
        if name in names:
            return (2, names.index(name), ())
        return (3, 0, natural_key(name))

    return sorted(counts, key=key)


def _median(values: list[float]) -> str:
    return f"{statistics.median(values):#.4g}" if values else _NONE


def short(text: str, width: int) -> str:
    """``text`` cut to ``width`` characters, ending in ``...`` when cut (a matrix
    written out can be longer than a terminal line or a tick label)."""
    return text if len(text) <= width else text[: width - 3] + "..."


def _text(value) -> str:
    return _NONE if value is None else short(str(value), VALUE_WIDTH)


def _table(header: Sequence[str], lines: Sequence[Sequence[str]], right: Sequence[bool]) -> list[str]:
    """Width-aligned columns: text left, numbers right."""
    widths = [max(len(h), *(len(line[k]) for line in lines)) if lines else len(h)
              for k, h in enumerate(header)]

    def fmt(cells):
        return "  ".join(c.rjust(w) if r else c.ljust(w)
                         for c, w, r in zip(cells, widths, right)).rstrip()

    return [fmt(header), fmt(["-" * w for w in widths]), *(fmt(line) for line in lines)]


def summary_table(rows: Sequence[Row], varied: Sequence[str]) -> str:
    """The study's summary for the terminal.

    First the number of points per outcome, the failed assumptions each on its own
    line under ``assumption`` (``assumption 6``, ..., as :func:`result` names them), and
    the total; then one line per group of the non-seed varied values
    (study order): points, ok, failed, the median c_min and the median certified decay
    rate over the group's points that have one (4 significant digits, ``-`` when none).
    At most :data:`GROUP_LINES` group lines, then ``... and K more groups``.
    """
    rows = list(rows)
    counts = Counter(result(row) for row in rows)
    out = [f"{len(rows)} point{'s' if len(rows) != 1 else ''}", ""]
    lines = []
    prefix = PointOutcome.ASSUMPTION.value + " "
    assumptions = sum(n for name, n in counts.items() if name.startswith(prefix))
    for name in result_order(counts.elements()):
        if not name.startswith(prefix):
            lines.append([name, str(counts[name])])
            continue
        if assumptions:  # the outcome's total, then one line per failed assumption
            lines.append([PointOutcome.ASSUMPTION.value, str(assumptions)])
            assumptions = 0
        lines.append(["  " + name, str(counts[name])])
    lines.append(["total", str(len(rows))])
    out += _table(["result", "points"], lines, [False, True])

    columns = group_columns(varied)
    by_group = groups(rows, columns)
    header = [*columns] if columns else ["group"]
    header += ["points", "ok", "failed", "median c_min", "median decay rate"]
    right = [all(isinstance(v, (int, float)) for v in distinct(rows, c)) for c in columns]
    right = (right or [False]) + [True] * 5
    lines = []
    for key, members in list(by_group.items())[:GROUP_LINES]:
        bad = sum(failed(r) for r in members)
        lines.append([*(map(_text, key) if columns else ["all points"]),
                      str(len(members)), str(len(members) - bad), str(bad),
                      _median(finite(members, "c_min")), _median(finite(members, "decay_rate"))])
    out += [""] + _table(header, lines, right)
    more = len(by_group) - GROUP_LINES
    if more > 0:
        out.append(f"... and {more} more group{'s' if more != 1 else ''}")
    return "\n".join(out) + "\n"
