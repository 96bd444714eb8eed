"""``cdr-sweep STUDY``: design studies over many networks, parameters and link failures, on Dask."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from cdr_design.errors import CdrError
from ._common import INTERNAL_EXIT, fail, interrupted, run_app, say_on_stderr, version_option

__all__ = ["app", "main"]

app = typer.Typer(add_completion=False, pretty_exceptions_enable=False, rich_markup_mode=None,
                  help=__doc__)


@app.command()
def sweep_command(
    study: Annotated[Path, typer.Argument(help="A study file (see the README's study contract).")],
    output: Annotated[Path, typer.Option("-o", "--output", help="The results folder (created; a rerun "
                                                                "reuses the points already in it).")
                      ] = Path("results"),
    scheduler: Annotated[str | None, typer.Option("--scheduler", metavar="ADDRESS",
                                                  help="A running Dask scheduler (tcp://host:8786); "
                                                       "default: a local cluster.")] = None,
    workers: Annotated[int | None, typer.Option("--workers", metavar="N",
                                                help="Worker processes of the local cluster "
                                                     "(default: the machine's cores).")] = None,
    emit_specs: Annotated[Path | None, typer.Option("--emit-specs", metavar="DIR",
                                                    help="Also write each point's resolved spec as "
                                                         "DIR/<key>.yaml (key: the row's key column).")
                          ] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress line and no summary table.")
                     ] = False,
    version: Annotated[bool, version_option("cdr-sweep")] = False,
) -> None:
    """Expand the study into points, run each (design, certificate re-check and, when
    asked, simulation and exact proof) on Dask workers, and write points.csv,
    study.json and plots to the results folder.

    Exit codes: 0 every point has a result (a point's own failure is a result), 1 some
    points were lost with their workers (a rerun runs them), 2 bad input, 3 a point hit
    an internal error (a bug), 130 interrupted (the points recorded so far are kept)."""
    from cdr_design.cli.progress import terminal_progress
    from cdr_design.sweep.columns import PointOutcome
    from cdr_design.sweep.session import run_study
    from cdr_design.sweep.summary import summary_table

    from cdr_design.files import notes_to

    try:
        with terminal_progress("cdr-sweep", quiet=quiet) as bar, notes_to(say_on_stderr):
            result = run_study(study, output, scheduler=scheduler, workers=workers, emit=emit_specs, bar=bar,
                               say=lambda text: typer.echo(text, err=True))
    except CdrError as exc:
        raise fail("cdr-sweep", exc) from None
    except KeyboardInterrupt:
        table = output / "points.csv"
        if not table.exists():
            raise interrupted("cdr-sweep: interrupted before any point was recorded; no output was written") from None
        raise interrupted(f"cdr-sweep: interrupted; the points finished so far are kept in {table}, "
                          "and a rerun goes on from them") from None
    if not quiet:
        typer.echo(summary_table(list(result.rows), result.varied))
    if result.workers_lost:
        typer.echo(f"workers lost during the run: {result.workers_lost} (the scheduler ran their points "
                   "again)")
    for path in result.written:
        typer.echo(f"wrote {path}")
    typer.echo(f"cdr-sweep: {len(result.rows)} points, {result.reused} reused, {result.ran} run, "
               f"in {result.seconds:.3g} s")
    errors, lost = result.count(PointOutcome.ERROR), result.count(PointOutcome.LOST)
    if errors:
        typer.echo(f"cdr-sweep: internal error at {errors} points (a bug: see their message column); "
                   "please report it with the study", err=True)
        raise typer.Exit(INTERNAL_EXIT)
    if lost:
        typer.echo(f"cdr-sweep: {lost} points were lost with their workers; rerun to run them", err=True)
        raise typer.Exit(1)


def main() -> None:
    run_app("cdr-sweep", app)


if __name__ == "__main__":  # python -m cdr_design.cli.sweep
    main()
