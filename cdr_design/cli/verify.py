"""``cdr-verify GAINS``: re-check every certificate without the solver, simulate, judge."""

from __future__ import annotations

from enum import Enum
from pathlib import Path
from typing import Annotated

import typer

from cdr_design.errors import CdrError, SpecError
from ._common import fail, run_app

__all__ = ["app", "main", "format_checks"]

app = typer.Typer(add_completion=False, pretty_exceptions_enable=False, rich_markup_mode=None,
                  help=__doc__)


class Method(str, Enum):
    auto = "auto"
    expm = "expm"
    sparse = "sparse"
    bdf = "bdf"


def _num(x) -> str:
    return "" if x is None else f"{x:.4g}"


def format_checks(title: str, checks) -> str:
    """A table: verdict, check, the number it rests on, the margin left, and why."""
    lines = [title, f"  {'':4}  {'check':<46} {'value':>11} {'margin':>11}"]
    for c in checks:
        lines.append(f"  {'ok' if c.holds else 'FAIL':4}  {c.name:<46} {_num(c.value):>11} {_num(c.margin):>11}")
        lines.append(f"        {c.detail}")
    return "\n".join(lines)


@app.command()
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
    method: Annotated[Method, typer.Option(help="Integrator of the fixed-gain designs.")] = Method.auto,
) -> None:
    """Re-check every certificate in GAINS from its embedded spec (no solver), then
    simulate the closed-loop network and say whether consensus was reached.

    Exit codes: 0 every certificate and verdict holds, 1 any fails, 2 bad input."""
    from cdr_design.certify.verify import check_gains

    try:
        ver = check_gains(gains, spec)
    except CdrError as exc:
        raise fail("cdr-verify", exc) from None
    typer.echo(f"cdr-verify: {gains} ({ver.spec.name}, {ver.spec.design.mode.value}, N = {ver.spec.graph.N})")
    typer.echo(format_checks("Certificates (rebuilt from the embedded spec, no solver)", ver.checks))
    failed = [c.name for c in ver.checks if not c.holds]
    if failed:
        typer.echo(f"FAILED: {len(failed)} certificate check(s) failed: {'; '.join(failed)}"
                   + ("" if certificates_only else ". Simulation skipped."))
        raise typer.Exit(1)
    if certificates_only:
        typer.echo(f"VERIFIED: all {len(ver.checks)} certificate checks hold.")
        return
    try:
        _prepare_outputs(plots, save)  # fail before a long simulation, not after it
        failed = _simulate(ver, plots, save, method.value)
    except CdrError as exc:
        raise fail("cdr-verify", exc) from None
    except OSError as exc:
        where = exc.filename or (plots if plots is not None else save)
        raise fail("cdr-verify", SpecError(str(where), f"cannot write output ({exc.strerror or exc})")) from None
    if failed:
        typer.echo(f"FAILED: {'; '.join(failed)}")
        raise typer.Exit(1)
    typer.echo("VERIFIED: every certificate holds and the network reached consensus.")


def _prepare_outputs(plots, save) -> None:
    from cdr_design.gains.writer import require_folder

    if save is not None:
        require_folder(save, "--save")
    if plots is not None:
        plots.mkdir(parents=True, exist_ok=True)


def _simulate(ver, plots, save, method) -> list[str]:
    import numpy as np

    from cdr_design.simulate.verdicts import run_simulation, verdicts

    sim = run_simulation(ver, method)
    judged = verdicts(ver.spec, sim)
    typer.echo("")
    typer.echo(format_checks(f"Simulation ({sim.method}; {sim.t.size} samples over {sim.t[-1]:g} s)", judged))
    if sim.gains is not None:
        typer.echo(f"  final adaptive gains c_ij: {', '.join(f'{g:.4g}' for g in sim.gains[-1][:12])}"
                   + (" ..." if sim.gains.shape[1] > 12 else ""))
    if plots is not None:
        from cdr_design.simulate.plots import write_figures

        for path in write_figures(ver.spec, sim, plots):
            typer.echo(f"wrote {path}")
    if save is not None:
        arrays = {k: getattr(sim, k) for k in ("t", "x", "w", "chi", "z", "u")}
        if sim.gains is not None:
            arrays.update(gains=sim.gains, edges=sim.edges)
        from cdr_design.gains.writer import write_bytes_atomic

        # a file object keeps the exact path (np.savez appends .npz to a bare name)
        write_bytes_atomic(save, lambda fh: np.savez(fh, **arrays))
        typer.echo(f"wrote {save}")
    return [c.name for c in judged if not c.holds]


def main() -> None:
    run_app("cdr-verify", app)
