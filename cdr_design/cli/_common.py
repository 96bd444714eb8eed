"""What both console scripts share: turning errors into one paragraph and an exit code."""

from __future__ import annotations

import sys
from collections.abc import Callable

import typer

from cdr_design.errors import CdrError

__all__ = ["run_app", "fail", "error_line"]


def error_line(prog: str, exc: CdrError) -> str:
    """``"<prog>: error: <field>: <message>"`` (no field part when ``field`` is empty), one
    paragraph: built from the error's ``field`` and ``message``, whitespace collapsed."""
    message = " ".join(str(exc.message).split())
    field = " ".join(str(exc.field).split())
    return f"{prog}: error: {field}: {message}" if field else f"{prog}: error: {message}"


def fail(prog: str, exc: CdrError) -> typer.Exit:
    """Print the error as one paragraph on stderr; return the Exit to raise."""
    typer.echo(error_line(prog, exc), err=True)
    return typer.Exit(exc.exit_code)


def run_app(prog: str, app: Callable[..., object]) -> None:
    """Run a Typer app; an unexpected exception is reported without a traceback (exit 3)."""
    import numpy as np

    try:
        # overflow in a hostile document's numbers is judged by the checks (a FAIL or a
        # refusal naming the field), not announced as a RuntimeWarning on stderr
        with np.errstate(all="ignore"):
            app(prog_name=prog)
    except SystemExit:
        raise
    except CdrError as exc:  # raised outside a command body
        typer.echo(error_line(prog, exc), err=True)
        sys.exit(exc.exit_code)
    except Exception as exc:  # noqa: BLE001 - the last line of defence: no traceback
        detail = " ".join(f"{type(exc).__name__}: {exc}".split())
        typer.echo(f"{prog}: internal error ({detail}); this is a bug: please report it with the "
                   "input that caused it.", err=True)
        sys.exit(3)
