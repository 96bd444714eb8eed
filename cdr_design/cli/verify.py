"""``cdr-verify GAINS``: re-check every certificate without the solver, simulate, judge."""

from __future__ import annotations

from enum import Enum
from pathlib import Path
from typing import Annotated

import typer

from cdr_design.certify.evidence import tally as _tally
from cdr_design.errors import CdrError, InputError
from ._common import fail, interruptible, run_app

__all__ = ["app", "main", "format_checks", "tally"]

app = typer.Typer(add_completion=False, pretty_exceptions_enable=False, rich_markup_mode=None,
                  help=__doc__)


class Method(str, Enum):
    """``--method``: the integrator of the fixed-gain designs (cdr_design.simulation.integrators)."""

    auto = "auto"
    expm = "expm"
    series = "series"
    sparse = "sparse"
    stiff = "stiff"
    bdf = "bdf"


def _num(x) -> str:
    return "" if x is None else f"{x:.4g}"


def format_checks(title: str, checks) -> str:
    """A table: status word (ok, FAIL, skipped, info), check, its number, the margin left, and why."""
    lines = [title, f"  {'':7}  {'check':<46} {'value':>11} {'margin':>11}"]
    for c in checks:
        lines.append(f"  {c.status.value:7}  {c.name:<46} {_num(c.value):>11} {_num(c.margin):>11}")
        lines.append(f"           {c.detail}")
    return "\n".join(lines)


def tally(checks, what: str) -> str:
    """The summary counts, with skipped checks pointed at (see :func:`evidence.tally`)."""
    return _tally(checks, what, " (see above)")


def _failed(checks) -> str:
    return "; ".join(c.name for c in checks if c.failed)


@app.command()
@interruptible("cdr-verify")
def verify_command(
    gains: Annotated[Path, typer.Argument(exists=True, dir_okay=False, readable=True,
                                          help="A gains file written by cdr-design.")],
    spec: Annotated[Path | None, typer.Option("--spec", exists=True, dir_okay=False,
                                              help="Also check the gains are for this YAML spec.")] = None,
    certificates_only: Annotated[bool, typer.Option("--certificates-only",
                                                    help="Re-check the certificates; do not simulate.")] = False,
    plots: Annotated[Path | None, typer.Option("--plots", file_okay=False,
                                               help="Write PNG figures (the paper's Figs. 1-3 and more) here.")] = None,
    save: Annotated[Path | None, typer.Option("--save", dir_okay=False,
                                              help="Save the trajectories as .npz.")] = None,
    method: Annotated[Method, typer.Option(help="Integrator of the fixed-gain designs: auto (chosen from the "
                                                "closed loop's size and coupling strength), expm (dense, "
                                                "exact), series (Laplacian series on the structured "
                                                "operator), sparse (expm_multiply), stiff (rational steps "
                                                "with sparse LU, for a large coupling gain), bdf (solve_ivp "
                                                "BDF).")
                      ] = Method.auto,
    horizon: Annotated[float | None, typer.Option("--horizon", metavar="T",
                                                  help="Simulate T seconds (overrides simulation.horizon).")] = None,
    exact: Annotated[bool, typer.Option("--exact",
                                        help="Also prove every claim in exact rational arithmetic, for the "
                                             "gains as written (exit 1 unless all are proven).")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q",
                                        help="No progress line on stderr (shown only on a terminal, "
                                             "for simulations longer than a second).")] = False,
) -> None:
    """Re-check every certificate in GAINS from its embedded spec (no solver), then
    simulate the closed-loop network and say whether consensus was reached.

    Exit codes: 0 no check fails, 1 a certificate or verdict fails, 2 bad input,
    130 interrupted (Ctrl-C; no output written).
    A check that was skipped or only informs does not fail, and is counted apart."""
    import cdr_design.api as api

    try:
        if certificates_only:  # bad input first, before any work
            given = [name for name, v in (("--save", save), ("--plots", plots), ("--horizon", horizon))
                     if v is not None]
            if given:
                raise InputError(given[0], "needs the simulation, which --certificates-only skips: "
                                           f"drop {' and '.join(given)} or --certificates-only")
        else:
            from cdr_design.simulation.outputs import check_horizon, check_outputs

            horizon = None if horizon is None else check_horizon(horizon)
            check_outputs(plots, save)
        ver = api.verify(gains, spec=spec, exact=exact)
    except CdrError as exc:
        raise fail("cdr-verify", exc) from None
    typer.echo(f"cdr-verify: {gains} ({ver.spec.name}, {ver.spec.design.mode.value}, N = {ver.spec.graph.N})")
    typer.echo(format_checks("Certificates (rebuilt from the embedded spec, no solver)", ver.checks))
    if any(c.failed for c in ver.checks):
        typer.echo(f"FAILED: {tally(ver.checks, 'certificate')}: {_failed(ver.checks)}"
                   + ("." if certificates_only else ". Simulation skipped."))
        raise typer.Exit(1)
    proved = ""
    if exact:
        from cdr_design.report import format_proofs

        report = ver.exact
        typer.echo("")
        typer.echo(format_proofs(report))
        if not report.proven:
            typer.echo(f"NOT PROVEN: {report.summary()}: "
                       f"{'; '.join(p.name for p in report.refuted + report.unproven)}.")
            raise typer.Exit(1)
        proved = f"; {report.summary()}"
    if certificates_only:
        typer.echo(f"VERIFIED: {tally(ver.checks, 'certificate')}{proved}.")
        return
    from cdr_design.simulation.outputs import simulate_verified
    from cdr_design.simulation.progress import terminal_progress

    try:
        with terminal_progress("cdr-verify: simulating", quiet=quiet) as progress:
            run = simulate_verified(ver, method.value, horizon, plots, save, progress)
    except CdrError as exc:
        raise fail("cdr-verify", exc) from None
    sim = run.sim
    typer.echo("")
    typer.echo(format_checks(f"Simulation ({sim.method}; {sim.t.size} samples over {sim.t[-1]:g} s)", run.checks))
    if sim.gains is not None:
        typer.echo(f"  final adaptive gains c_ij: {', '.join(f'{g:.4g}' for g in sim.gains[-1][:12])}"
                   + (" ..." if sim.gains.shape[1] > 12 else ""))
    for path in run.written:
        typer.echo(f"wrote {path}")
    if run.withheld:
        typer.echo(f"not written: {', '.join(map(str, run.withheld))} (outputs are written only when "
                   "every verdict holds; rerun with --horizon, or without the outputs to see the numbers)")
    if run.explanation:
        typer.echo(run.explanation)
    summary = f"{tally(ver.checks, 'certificate')}{proved}; {tally(run.checks, 'simulation')}"
    if run.failed:
        typer.echo(f"FAILED: {summary}: {_failed(run.checks)}.")
        raise typer.Exit(1)
    typer.echo(f"VERIFIED: {summary}; the network reached consensus.")


def main() -> None:
    run_app("cdr-verify", app)
