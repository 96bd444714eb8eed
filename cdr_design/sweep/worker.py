"""One point of a study, run in-process on a Dask worker (or anywhere): :func:`run_point`.

The point's resolved spec is parsed and designed through the public API (``cdr.design``,
which re-checks its own document), and then, as the study asks: its gains document is
re-checked from its JSON text by the verifier (``cdr.verify``, no cvxpy on that path),
simulated and judged (``cdr.simulate``), and proven in exact arithmetic (``Design.prove``).  The heavy modules
(cvxpy with them) are imported on the first point a worker runs and stay imported: a
worker is a long-lived process, so the import is paid once per worker, not per point.

A point that fails is a result, not an error: :func:`run_point` returns its outcome
(:class:`~cdr_design.sweep.columns.PointOutcome`) and one-line message, and the sweep goes
on.  Only an unexpected exception is ``error`` (a bug, not reused by a rerun).
"""

from __future__ import annotations

import os
import time
from typing import Any

import numpy as np

from cdr_design.errors import (AssumptionError, CertificateError, DesignError, InputError,
                               SimulationError)
from cdr_design.sweep.columns import MEASURED, PointOutcome

__all__ = ["run_point", "worker_name"]


def worker_name() -> str:
    """The Dask worker's name (or ``local``) and this process's id."""
    try:
        from distributed import get_worker

        name = str(get_worker().name)
    except (ImportError, ValueError):
        name = "local"
    return f"{name} (pid {os.getpid()})"


def _line(text: str) -> str:
    return " ".join(str(text).split())


def _measure(payload: dict, row: dict) -> None:
    """The point through the public API (``cdr_design.api``): what a notebook would run."""
    import cdr_design.api as api
    from cdr_design.spec import Mode, parse_spec

    measures = payload["measures"]
    spec = parse_spec(payload["document"], source=payload["source"])
    row.update(mode=spec.design.mode.value, N=spec.graph.N, edges=spec.graph.E)
    try:
        result = api.design(spec)
    except DesignError as exc:
        if exc.field == "design.c" and isinstance(spec.design.c, float):
            _bounds_without_c(spec, row)
        raise
    if result.coupling is not None:
        row.update(route=result.route.value, c_min=result.c_min, c=result.c)
        decay = result.decay
        row.update(decay_rate=decay["rate"], error_rate=decay["error_rate"],
                   error_abscissa=result.error_abscissa)
        _bounds(result, row)
        _transient(result, row)
    elif spec.design.mode is Mode.ADAPTIVE:
        row["decay_rate"] = result.feedback.rate
    if "certificates" in measures:
        # The design re-checked its own document with the verifier's judge (no cvxpy, none of
        # the design's numbers reused) before returning it: that is this measure.  Running
        # it again would only repeat the same computation on the same document (issue 19).
        ver = result.certificate
        if ver is None or not ver.ok:
            failed = "; ".join(f"{c.key}: {c.detail}" for c in ver.failed) if ver is not None else "no re-check"
            raise CertificateError("", f"the re-check failed: {failed}")
    if "simulate" in measures:
        run = api.simulate(result)
        consensus = next((c for c in run.checks if c.key == "sim.consensus"), None)
        row["consensus_ratio"] = consensus.value if consensus is not None else None
        failed = [c for c in run.checks if c.failed]
        if failed:
            raise SimulationError("", "the simulation's verdicts failed: "
                                  + "; ".join(f"{c.key}: {c.detail}" for c in failed))
    if "exact" in measures:
        report = result.prove()
        row["proof"] = "refuted" if report.refuted else ("not proven" if report.unproven else "proven")
        if not report.proven:
            row["outcome"] = PointOutcome.NOT_PROVEN.value
            row["message"] = _line(report.summary() + ": " + "; ".join(
                f"{p.name}: {p.detail}" for p in report.refuted + report.unproven))


def _transient(result, row: dict) -> None:
    """Leader-follower: the depth, the numeric and certified peaks, the worst per-link gain and
    the amplification bound (docs/maths.md M21)."""
    p = result.performance
    if p is None:
        return
    worst = float(np.max(p.string.gammas)) if p.string.gammas.size else None
    row.update(depth=p.depth, peak_numeric=p.numeric_peak, peak_certified=p.peak.rho if p.peak else None,
               string_gain=worst if worst is not None and np.isfinite(worst) else None,
               amplification=p.string.amplification)


def _bounds(result, row: dict) -> None:
    """Every route's c_min (the conservatism report; lemma3: the chosen recipe's), and the
    exact route's grid threshold in its own column (a grid result, never a c_min)."""
    for bound in result.conservatism.rows:
        column = "grid_threshold_exact" if bound.kind == "grid" else f"c_min_{bound.route.value}"
        chosen = bound.note == "chosen recipe" or row.get(column) is None
        if column in row and chosen:
            row[column] = bound.c_min


def _bounds_without_c(spec, row: dict) -> None:
    """A c below what its route certifies is infeasible, but every route's c_min is still
    a result (it depends on the graph and the observer's G, not on c): designed again
    with the default c, and recorded beside the infeasible outcome.  ``c`` stays the one
    asked for; ``route`` and ``c_min`` are the requested route's (empty for auto); the rates
    stay empty (they would be of a design that was refused)."""
    import dataclasses

    import cdr_design.api as api

    try:
        result = api.design(dataclasses.replace(spec, design=dataclasses.replace(spec.design, c=None)))
    except Exception:  # noqa: BLE001 - the bounds are extra; the point's outcome stands
        return
    _bounds(result, row)
    row["c"] = spec.design.c
    asked = spec.design.coupling
    if asked.value != "auto":  # the route asked for, whose c_min c is below
        row["route"] = asked.value
        row["c_min"] = row.get(f"c_min_{asked.value}")


def run_point(payload: dict) -> dict[str, Any]:
    """Run one point; return its measured columns (:data:`columns.MEASURED`).

    ``payload``: ``document`` (the resolved spec), ``measures`` (names of
    :class:`~cdr_design.sweep.study.Measure`) and ``source`` (what errors call it).
    Never raises for a point's own failure (see the module docstring).
    """
    start = time.perf_counter()
    row: dict[str, Any] = {name: None for name, _ in MEASURED}
    outcome, message, assumption = PointOutcome.OK, None, None
    try:
        with np.errstate(all="ignore"):
            _measure(payload, row)
    except AssumptionError as exc:
        outcome, message, assumption = PointOutcome.ASSUMPTION, str(exc), exc.assumption or None
    except DesignError as exc:
        outcome, message = PointOutcome.INFEASIBLE, str(exc)
    except InputError as exc:
        outcome, message = PointOutcome.BAD_INPUT, str(exc)
    except CertificateError as exc:
        outcome, message = PointOutcome.NOT_VERIFIED, str(exc)
    except SimulationError as exc:
        outcome, message = PointOutcome.NO_CONSENSUS, str(exc)
    except Exception as exc:  # noqa: BLE001 - a bug: recorded, and the sweep goes on
        outcome, message = PointOutcome.ERROR, f"internal error ({type(exc).__name__}: {exc})"
    if row["outcome"] is None:
        row["outcome"] = outcome.value
        row["message"] = _line(message) if message else None
    row["assumption"] = assumption
    row["seconds"] = time.perf_counter() - start
    row["worker"] = worker_name()
    return row
