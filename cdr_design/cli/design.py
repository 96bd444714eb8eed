"""``cdr-design SPEC``: certified observer gains from a YAML problem spec."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from cdr_design.errors import CdrError, OutputError
from ._common import fail, interruptible, run_app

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
    # No Click checks on the paths: cdr_design.files and cdr_design.gains.writer judge
    # them (a FIFO, device, directory or symlink), so every refusal reads the same.
    spec: Annotated[Path, typer.Argument(help="YAML problem spec (see the README).")],
    output: Annotated[Path, typer.Option("-o", "--output",
                                         help="Where to write the gains file (a new path or "
                                              "a regular file).")] = Path("gains.json"),
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="Do not print the margin report.")] = False,
    no_exact: Annotated[bool, typer.Option("--no-exact", help="Do not prove the output in exact arithmetic "
                                                              "(done by default on small networks).")] = False,
    schema: Annotated[bool, typer.Option("--schema", is_eager=True, callback=_print_schema,
                                         help="Print the JSON Schema (draft 2020-12) of the spec format and "
                                              "exit; docs/spec.schema.json is the same text.")] = False,
) -> None:
    """Check the assumptions, solve the observer LMI (4), pick the coupling gain,
    print the margin report and write the gains file with its certificates.

    Exit codes: 0 designed, 1 an assumption or the design fails, 2 bad input,
    130 interrupted (Ctrl-C; no gains file written)."""
    import cdr_design.api as api
    from cdr_design.gains.writer import check_output_path

    try:
        check_output_path(output, "-o")  # before the design, not after it
        result = api.design(api.load_spec(spec))
        proof_note = result.self_proof(output, enabled=not no_exact)  # refuted: DesignError
        result.save(output)
    except OutputError as exc:  # the path is -o's here
        raise fail("cdr-design", OutputError("-o", exc.message) if exc.field == "path" else exc) from None
    except CdrError as exc:
        raise fail("cdr-design", exc) from None
    except OSError as exc:
        raise fail("cdr-design", OutputError("-o", f"cannot write the gains file {str(output)!r}: "
                                                   f"{exc.strerror or exc}")) from None
    if not quiet:
        typer.echo(result.report())
        typer.echo(f"\nExact proof: {proof_note}")
    typer.echo(f"wrote {output}")


def main() -> None:
    run_app("cdr-design", app)
