"""What both console scripts share: turning errors into one paragraph and an exit code."""

from __future__ import annotations

import sys
from collections.abc import Callable

import typer

from cdr_design.errors import CdrError

__all__ = ["run_app", "fail"]


def fail(prog: str, exc: CdrError) -> typer.Exit:
    """Print the error as one paragraph on stderr; return the Exit to raise."""
    message = " ".join(str(exc).split())
    typer.echo(f"{prog}: error: {message}", err=True)
    return typer.Exit(exc.exit_code)


def run_app(prog: str, app: Callable[..., object]) -> None:
    """Run a Typer app; an unexpected exception is reported without a traceback (exit 3)."""
    try:
        app(prog_name=prog)
    except SystemExit:
        raise
    except CdrError as exc:  # raised outside a command body
        typer.echo(f"{prog}: error: {' '.join(str(exc).split())}", err=True)
        sys.exit(exc.exit_code)
    except Exception as exc:  # noqa: BLE001 - the last line of defence: no traceback
        typer.echo(f"{prog}: internal error ({type(exc).__name__}: {exc}); please report it "
                   "with the spec that caused it.", err=True)
        sys.exit(3)
