"""One run of a study, from the study file to the results folder: :func:`run_study`.

Everything that can be refused is refused before anything is written or started: the
study (:mod:`~cdr_design.sweep.study`), its expansion (:mod:`~cdr_design.sweep.points`),
the results folder (:class:`~cdr_design.sweep.store.Store`), ``--emit-specs``, Dask's
presence and the scheduler.  A rerun whose points are all in the folder starts no
cluster.  An interrupt (Ctrl-C) keeps every point already recorded.
"""

from __future__ import annotations

import datetime as _dt
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import yaml

from cdr_design.errors import OutputError
from cdr_design.files import write_bytes_atomic

from cdr_design.sweep import engine
from cdr_design.sweep.columns import KEY, MEASURED, PointOutcome
from cdr_design.sweep.points import Point, expand, resolve, varied_columns
from cdr_design.sweep.store import Store, columns_of, study_id
from cdr_design.sweep.study import Study, load_study
from cdr_design.versions import versions

__all__ = ["SweepResult", "run_study", "emit_specs", "VERSIONS"]

#: The packages study.json records.
VERSIONS = ("cdr_design", "numpy", "scipy", "cvxpy", "clarabel", "dask", "distributed", "python-flint")


@dataclass(frozen=True)
class SweepResult:
    """A finished run: the study, its table (one row per point, in order) and its record."""

    study: Study
    varied: tuple[str, ...]
    rows: tuple[dict, ...]
    reused: int
    ran: int
    cluster: dict | None
    workers_lost: int
    written: tuple[Path, ...]
    seconds: float

    def count(self, outcome: PointOutcome) -> int:
        return sum(r["outcome"] == outcome.value for r in self.rows)

    @property
    def counts(self) -> dict[str, int]:
        return dict(Counter(r["outcome"] for r in self.rows))


def emit_specs(study: Study, points: tuple[Point, ...], folder: Path) -> int:
    """Write each distinct point's resolved spec as ``folder/<key>.yaml``; return how many.

    Raises
    ------
    OutputError
        Field ``--emit-specs``: not a folder, or not writable.
    """
    if folder.exists() and not folder.is_dir():
        raise OutputError("--emit-specs", f"{str(folder)!r} exists and is not a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError("--emit-specs", f"cannot create {str(folder)!r}: {exc.strerror or exc}") from None
    seen = set()
    for p in points:
        if p.key in seen:
            continue
        seen.add(p.key)
        text = yaml.safe_dump(resolve(study, p), sort_keys=False, default_flow_style=None, width=120)
        write_bytes_atomic(folder / f"{p.key}.yaml", lambda fh, t=text: fh.write(t.encode()), "--emit-specs")
    return len(seen)


def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


def _status(stats: engine.RunStats) -> str:
    eta = stats.eta()
    parts = [f"{stats.done}/{stats.total} points", f"{stats.failed} failed", f"{stats.rate:.3g}/s",
             f"ETA {_duration(eta)}" if eta is not None else "ETA -", f"{len(stats.seen - stats.lost)} workers"]
    if stats.lost:
        parts.append(f"{len(stats.lost)} lost (their points run again)")
    return ", ".join(parts)


def _duration(seconds: float) -> str:
    s = int(round(seconds))
    return f"{s // 3600}h{s % 3600 // 60:02d}m" if s >= 3600 else (f"{s // 60}m{s % 60:02d}s" if s >= 60 else f"{s}s")


def run_study(path: Path, out: Path, *, scheduler: str | None = None, workers: int | None = None,
              emit: Path | None = None, bar: Any = None,
              say: Callable[[str], None] = lambda _t: None) -> SweepResult:
    """Run the study at ``path`` into the folder ``out`` (see the module docstring).

    ``bar`` shows the progress line (an object with ``show(text, force=False)``, ``shown`` and
    ``clear()``, such as :class:`cdr_design.cli.progress.TerminalProgress`, or None); its last
    line is the final count, shown past its throttle; ``say`` is told what happens.

    Raises
    ------
    SpecError, OutputError, InputError
        Bad study, results folder, ``--emit-specs``, ``--scheduler`` or ``--workers``,
        or Dask not installed (exit 2); nothing written.
    """
    start = time.monotonic()
    study = load_study(path)
    points = expand(study)
    varied = varied_columns(study)
    columns = columns_of(varied)
    store = Store(out, columns, study_id([p.key for p in points], columns))
    store.check()
    engine.check_options(scheduler, workers)
    if emit is not None and emit.exists() and not emit.is_dir():
        raise OutputError("--emit-specs", f"{str(emit)!r} exists and is not a folder")
    done = store.done()
    todo = list(dict.fromkeys(p.key for p in points if p.key not in done))
    distinct = len({p.key for p in points})
    say(f"cdr-sweep: {study.name}: {len(points)} points ({distinct} distinct), "
        f"{distinct - len(todo)} reused from {out}/, {len(todo)} to run")
    results = {k: {name: row.get(name) for name, _ in MEASURED} for k, row in done.items()}
    by_key: dict[str, list[Point]] = {}
    for p in points:
        by_key.setdefault(p.key, []).append(p)

    def row_of(p: Point) -> dict:
        return {KEY: p.key, **dict(p.values), **results[p.key]}

    cluster, described, lost = None, None, 0
    info = {"study_file": str(path), "study": study.document, "base": str(study.base_path),
            "measures": [m.value for m in study.measures], "points": len(points), "distinct": distinct,
            "columns": list(columns), "versions": versions(VERSIONS), "started": _now()}
    if todo:
        engine.require_dask()
        cluster = engine.connect(scheduler, workers)
    if emit is not None:  # once nothing else can be refused
        try:
            say(f"wrote {emit_specs(study, points, emit)} resolved specs to {emit}/")
        except BaseException:
            if cluster is not None:
                cluster.close()
            raise
    if todo:
        try:
            described = cluster.describe()
            where = (f"the scheduler at {cluster.address}" if cluster.kind == "scheduler"
                     else "a local cluster")
            say(f"running on {where} with {described['workers']} workers")
            if cluster.kind == "scheduler" or cluster.dashboard:
                say(f"dashboard: {cluster.dashboard or 'none (the scheduler serves no dashboard; install bokeh where it runs)'}")
            store.open()
            store.write_study(info | {"cluster": described, "finished": None})
            stats = engine.RunStats(total=len(todo))

            def record(key: str, measured: dict) -> None:
                results[key] = measured
                store.append([row_of(p) for p in by_key[key]])

            def show(s: engine.RunStats) -> None:
                if bar is not None:
                    bar.show(_status(s))

            engine.run(study, points, todo, cluster, record, stats, show)
            lost = len(stats.lost)
            if bar is not None and bar.shown:  # the final count, past the line's throttle
                bar.show(_status(stats), force=True)
        finally:
            if bar is not None:
                bar.clear()
            cluster.close()
    else:  # nothing ran: the record of the run that computed the points stands
        store.open()
        info = (store.previous_record() or info) | {"reused_by": _now()}
    rows = tuple(row_of(p) for p in points)
    written = [store.rewrite(list(rows))]
    parquet = store.write_parquet(list(rows))
    if parquet is not None:
        written.append(parquet)
    else:
        say("points.parquet not written: pyarrow is not installed (pip install -e '.[parquet]')")
    from cdr_design.sweep.plots import write_plots

    written += write_plots(list(rows), varied, out)
    counts = dict(Counter(r["outcome"] for r in rows))
    if todo:
        info = info | {"cluster": described, "finished": _now(), "ran": len(todo), "workers_lost": lost}
    written.append(store.write_study(info | {"counts": counts, "reused": distinct - len(todo)}))
    store.close()
    return SweepResult(study, varied, rows, distinct - len(todo), len(todo), described, lost, tuple(written),
                       time.monotonic() - start)
