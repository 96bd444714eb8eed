"""``cdr-design SPEC``: certified observer gains from a YAML problem spec."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from cdr_design.errors import CdrError, OutputError
from ._common import fail, interruptible, run_app, version_option

__all__ = ["app", "main"]

app = typer.Typer(add_completion=False, pretty_exceptions_enable=False, rich_markup_mode=None,
                  help=__doc__)


def _print_schema(value: bool) -> None:
    """``--schema``: the spec format's JSON Schema (docs/spec.schema.json), then exit 0."""
    if value:
        from cdr_design.spec.schema import schema_text

        typer.echo(schema_text(), nl=False)
        raise typer.Exit(0)


@app.command()
@interruptible("cdr-design")
def design_command(
    # No Click checks on the paths: cdr_design.files judges them (a FIFO, device,
    # directory, symlink, or the spec itself as output), so every refusal reads the same.
    spec: Annotated[Path, typer.Argument(help="YAML problem spec (see the README).")],
    output: Annotated[Path, typer.Option("-o", "--output",
                                         help="Where to write the gains file (a new path or "
                                              "a regular file, not the spec).")] = Path("gains.json"),
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="Do not print the margin report.")] = False,
    verbose: Annotated[bool, typer.Option("--verbose", "-v", help="Print every table of the margin report "
                                                                  "(assumptions, observer, routes, conservatism, "
                                                                  "notes).")] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print the report as JSON on stdout (and nothing "
                                                         "else there).")] = False,
    no_exact: Annotated[bool, typer.Option("--no-exact", help="Do not prove the output in exact arithmetic "
                                                              "(done by default on small networks).")] = False,
    schema: Annotated[bool, typer.Option("--schema", is_eager=True, callback=_print_schema,
                                         help="Print the JSON Schema (draft 2020-12) of the spec format and "
                                              "exit; docs/spec.schema.json is the same text.")] = False,
    version: Annotated[bool, version_option("cdr-design")] = False,
) -> None:
    """Check the assumptions, solve the observer LMI (4), pick the coupling gain,
    print the margin report and write the gains file with its certificates.

    Exit codes: 0 designed, 1 an assumption or the design fails, 2 bad input,
    130 interrupted (Ctrl-C; no gains file written)."""
    import cdr_design.api as api
    from cdr_design.files import check_output_path

    try:
        check_output_path(output, "-o", inputs=[("spec", spec)])  # before the design, not after it
        result = api.design(api.load_spec(spec))
        proof_note = result.self_proof(output, enabled=not no_exact)  # refuted: DesignError
        result.save(output)
    except OutputError as exc:  # the path is -o's here
        raise fail("cdr-design", exc, {"path": "-o"}) from None
    except CdrError as exc:
        raise fail("cdr-design", exc) from None
    except OSError as exc:
        raise fail("cdr-design", OutputError("-o", f"cannot write the gains file {str(output)!r}: "
                                                   f"{exc.strerror or exc}")) from None
    if as_json:
        from cdr_design.report import report_json

        typer.echo(json.dumps(report_json(result, proof_note, output), indent=1, allow_nan=False))
        return
    if not quiet:
        typer.echo(result.report(verbose=verbose))
        typer.echo(f"  {'exact proof':<13} {proof_note}" if not verbose else f"\nExact proof: {proof_note}")
    typer.echo(f"wrote {output}")


def main() -> None:
    run_app("cdr-design", app)


if __name__ == "__main__":  # python -m cdr_design.cli.design
    main()
