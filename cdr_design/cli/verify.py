"""``cdr-verify GAINS``: re-check every certificate without the solver, simulate, judge."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Annotated

import typer

from cdr_design.certify.evidence import Status, tally as _tally
from cdr_design.errors import CdrError, InputError
from cdr_design.simulation.methods import METHODS, check_method  # not the simulator: --certificates-only
from ._common import fail, interruptible, number, run_app, version_option

__all__ = ["app", "main", "format_checks", "tally"]

app = typer.Typer(add_completion=False, pretty_exceptions_enable=False, rich_markup_mode=None,
                  help=__doc__)


#: The library's argument names as this command's options (in error messages).
OPTIONS = {"horizon": "--horizon", "method": "--method", "path": "--save", "max_seconds": "--max-seconds"}


def _num(x) -> str:
    return "" if x is None else f"{x:.4g}"


def format_checks(title: str, checks) -> str:
    """A table: status word (ok, FAIL, skipped, info), check, its number, the margin left, and why."""
    lines = [title, f"  {'':7}  {'check':<46} {'value':>11} {'margin':>11}"]
    for c in checks:
        lines.append(f"  {c.status.value:7}  {c.name:<46} {_num(c.value):>11} {_num(c.margin):>11}")
        lines.append(f"           {c.detail}")
    return "\n".join(lines)


def _one_line(checks) -> str:
    """One line per check: status, name and number (the concise form)."""
    return "\n".join(f"    {c.status.value:<8} {c.name}" + (f": {c.value:.4g}" if c.value is not None else "")
                     for c in checks)


def _notable(out, checks) -> None:
    """The concise report's detail: every check that failed or was skipped, in full."""
    shown = [c for c in checks if c.status in (Status.FAIL, Status.SKIP)]
    if shown:
        out.echo(format_checks("  failed or skipped", shown))


def tally(checks, what: str) -> str:
    """The summary counts, with skipped checks pointed at (see :func:`evidence.tally`)."""
    return _tally(checks, what, " (see above)")


def _failed(checks) -> str:
    return "; ".join(c.name for c in checks if c.failed)


def _written(paths) -> list[str]:
    """``wrote ...`` lines: the figures of one folder on one line, then each other file."""
    figures: dict[Path, list[str]] = {}
    others: list[Path] = []
    for p in map(Path, paths):
        if p.suffix == ".png":
            figures.setdefault(p.parent, []).append(p.name)
        else:
            others.append(p)
    return ([f"wrote {len(names)} figures in {folder}/: {', '.join(names)}" for folder, names in figures.items()]
            + [f"wrote {p}" for p in others])


class _Out:
    """Where the human report goes: the terminal, or nowhere when ``--json`` prints the document."""

    def __init__(self, as_json: bool):
        self.as_json, self.doc = as_json, {}

    def echo(self, text: str = "") -> None:
        if not self.as_json:
            typer.echo(text)

    def finish(self, verdict: str, code: int = 0) -> None:
        if self.as_json:
            from cdr_design.gains.format import json_safe

            typer.echo(json.dumps(json_safe({**self.doc, "verdict": verdict}), indent=1, allow_nan=False))
        if code:
            raise typer.Exit(code)


@app.command()
@interruptible("cdr-verify")
def verify_command(
    # No Click checks on the paths: cdr_design.files judges them, so every refusal reads the same.
    gains: Annotated[Path, typer.Argument(help="A gains file written by cdr-design.")],
    spec: Annotated[Path | None, typer.Option("--spec", help="Also check the gains are for this YAML spec.")] = None,
    certificates_only: Annotated[bool, typer.Option("--certificates-only",
                                                    help="Re-check the certificates; do not simulate.")] = False,
    plots: Annotated[Path | None, typer.Option("--plots",
                                               help="Write PNG figures (the paper's Figs. 1-3 and more) here; "
                                                    "a failed run's carry a FAILED title line.")] = None,
    save: Annotated[Path | None, typer.Option("--save",
                                              help="Save the trajectories as .npz (with the verdict).")] = None,
    # a plain word, judged by the simulator's own check (check_method): one door, one message
    method: Annotated[str, typer.Option(metavar="[" + "|".join(METHODS) + "]",
                                        help="Integrator of the fixed-gain designs: auto (chosen from the "
                                             "closed loop's size and coupling strength), expm (dense, "
                                             "exact), series (Laplacian series on the structured "
                                             "operator), sparse (expm_multiply), stiff (rational steps "
                                             "with sparse LU, for a large coupling gain), bdf (solve_ivp "
                                             "BDF), spectral (the Laplacian's modes, exact at any coupling "
                                             "gain: circulant and undirected graphs, strongly connected "
                                             "digraphs up to 2,000 agents).")
                      ] = "auto",
    horizon: Annotated[str | None, typer.Option("--horizon", metavar="T",
                                                help="Simulate T seconds (overrides simulation.horizon).")] = None,
    max_seconds: Annotated[str | None, typer.Option("--max-seconds", metavar="S",
                                                    help="Refuse, before it starts, a fixed-gain simulation "
                                                         "expected to take longer than S seconds (default 3600; "
                                                         "inf: no limit); the refusal says what would fit. The "
                                                         "adaptive design's run (solve_ivp) has no estimate and "
                                                         "no limit.")] = None,
    exact: Annotated[bool, typer.Option("--exact",
                                        help="Also prove every claim in exact rational arithmetic, for the "
                                             "gains as written (exit 1 unless all are proven).")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q",
                                        help="No progress line on stderr (shown only on a terminal, "
                                             "for simulations longer than a second).")] = False,
    verbose: Annotated[bool, typer.Option("--verbose", "-v", help="Print every check with its number, margin "
                                                                  "and reason.")] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print the report as JSON on stdout (and nothing "
                                                         "else there).")] = False,
    version: Annotated[bool, version_option("cdr-verify")] = False,
) -> None:
    """Re-check every certificate in GAINS from its embedded spec (no solver), then
    simulate the closed-loop network and say whether consensus was reached.

    Exit codes: 0 no check fails, 1 a certificate or verdict fails, 2 bad input,
    130 interrupted (Ctrl-C). A check that was skipped or only informs does not fail,
    and is counted apart."""
    import cdr_design.api as api

    out = _Out(as_json)
    inputs = [("gains", gains)] + ([("--spec", spec)] if spec is not None else [])
    try:
        check_method(None, method, "--method")  # the word itself; the design's mode is judged later
        horizon = number(horizon, "--horizon")
        limit = number(max_seconds, "--max-seconds")
        if certificates_only:  # bad input first, before any work
            given = [name for name, v in (("--save", save), ("--plots", plots), ("--horizon", horizon),
                                          ("--max-seconds", limit),
                                          ("--method", None if method == "auto" else method)) if v is not None]
            if given:
                raise InputError(given[0], "needs the simulation, which --certificates-only skips: "
                                           f"drop {' and '.join(given)} or --certificates-only")
        else:
            from cdr_design.simulation.choice import check_max_seconds
            from cdr_design.simulation.outputs import check_outputs
            from cdr_design.spec.fields import horizon as horizon_rule

            if horizon is not None:  # the simulator's own rule, before the (possibly long) re-check
                horizon_rule(horizon, "--horizon")
            if limit is not None:
                check_max_seconds(limit, "--max-seconds")
            check_outputs(plots, save, inputs)
        ver = api.verify(gains, spec=spec, exact=exact)
    except CdrError as exc:
        raise fail("cdr-verify", exc, OPTIONS) from None
    out.echo(f"cdr-verify: {gains} ({ver.spec.name}, {ver.spec.design.mode.value}, N = {ver.spec.graph.N})")
    out.doc.update(gains=str(gains), name=ver.spec.name, mode=ver.spec.design.mode.value, N=ver.spec.graph.N,
                   certificates={"ok": not ver.failed, "tally": tally(ver.checks, "certificate"),
                                 "checks": [c.to_json() for c in ver.checks]})
    if verbose:
        out.echo(format_checks("Certificates (rebuilt from the embedded spec, no solver)", ver.checks))
    else:
        out.echo(f"  {'certificates':<13} {tally(ver.checks, 'certificate')} (rebuilt from the embedded spec, "
                 "no solver)")
        _notable(out, ver.checks)
    if ver.failed:
        out.echo(f"FAILED: {tally(ver.checks, 'certificate')}: {_failed(ver.checks)}"
                 + ("." if certificates_only else ". Simulation skipped."))
        out.finish("FAILED", 1)
        return
    proved = ""
    if exact:
        from cdr_design.report import format_proofs

        report = ver.exact
        out.doc["exact"] = {"proven": report.proven, "summary": report.summary(),
                            "proofs": [{"key": p.key, "name": p.name, "outcome": p.outcome.value, "detail": p.detail}
                                       for p in report.proofs]}
        if verbose:
            out.echo("")
            out.echo(format_proofs(report))
        else:
            out.echo(f"  {'exact':<13} {report.summary()}")
        if not report.proven:
            out.echo(f"NOT PROVEN: {report.summary()}: "
                     f"{'; '.join(f'{p.name}: {p.detail}' for p in report.refuted + report.unproven)}.")
            out.finish("NOT PROVEN", 1)
            return
        proved = f"; {report.summary()}"
    if certificates_only:
        out.echo(f"VERIFIED: {tally(ver.checks, 'certificate')}{proved}.")
        out.finish("VERIFIED")
        return
    run, written = _simulate(api, ver, method, horizon, limit, plots, save, quiet)
    out.doc["simulation"] = {"method": run.method, "samples": int(run.t.size), "horizon": float(run.t[-1]),
                             "checks": [c.to_json() for c in run.checks], "explanation": run.explanation,
                             "written": [str(p) for p in written]}
    title = f"Simulation ({run.method}; {run.t.size} samples over {run.t[-1]:g} s)"
    if verbose:
        out.echo("")
        out.echo(format_checks(title, run.checks))
    else:
        out.echo(f"  {'simulation':<13} {run.method.split(':')[0]}; {run.t.size} samples over {run.t[-1]:g} s")
        out.echo(_one_line(run.checks))
        _notable(out, run.checks)
    if run.gains is not None:
        out.echo(f"  final adaptive gains c_ij: {', '.join(f'{g:.4g}' for g in run.gains[-1][:12])}"
                 + (" ..." if run.gains.shape[1] > 12 else ""))
    for line in _written(written):
        out.echo(line + (" (marked FAILED)" if run.failed else ""))
    if run.explanation:
        out.echo(run.explanation)
    summary = f"{tally(ver.checks, 'certificate')}{proved}; {tally(run.checks, 'simulation')}"
    if run.failed:
        out.echo(f"FAILED: {summary}: {_failed(run.checks)}.")
        out.finish("FAILED", 1)
        return
    out.echo(f"VERIFIED: {summary}; the network reached consensus.")
    out.finish("VERIFIED")


def _simulate(api, ver, method: str, horizon, limit, plots, save, quiet: bool):
    """``cdr.simulate`` of the verified document, then its outputs (whatever the verdict:
    a failed run's are marked so); the ``--plots`` folder this call created is removed
    again when it fails or is interrupted before anything is in it."""
    from cdr_design.cli.progress import terminal_progress
    from cdr_design.simulation.outputs import prepare_outputs, remove_created, write_outputs
    from cdr_design.simulation.verdicts import explain

    try:
        created = prepare_outputs(plots, save)
    except CdrError as exc:
        raise fail("cdr-verify", exc, OPTIONS) from None
    try:
        with terminal_progress("cdr-verify: simulating", quiet=quiet) as progress:
            run = api.simulate(ver, horizon=horizon, method=method, progress=progress, max_seconds=limit)
        if run.explanation is not None:  # said with this command's option, --horizon
            run = dataclasses.replace(run, explanation=explain(run.spec, ver.checks, run.checks, run.decay,
                                                               "--horizon {}"))
        written = write_outputs(run, plots, save)
    except CdrError as exc:
        remove_created(created)
        raise fail("cdr-verify", exc, OPTIONS) from None
    except BaseException:
        remove_created(created)
        raise
    return run, written


def main() -> None:
    run_app("cdr-verify", app)


if __name__ == "__main__":  # python -m cdr_design.cli.verify
    main()
