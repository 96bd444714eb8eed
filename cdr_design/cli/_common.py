"""What both console scripts share: turning errors into one paragraph and an exit code."""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable

import typer

from cdr_design.errors import CdrError

__all__ = ["run_app", "fail", "error_line", "interruptible", "INTERRUPTED_EXIT"]

#: Exit code of a run stopped by Ctrl-C (128 + SIGINT, as shells report it).
INTERRUPTED_EXIT = 130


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


def interruptible(prog: str):
    """Decorate a command body: Ctrl-C prints one line on stderr and exits 130.

    Nothing half-written is left: every output is written to a temporary file and
    renamed into place (:func:`cdr_design.gains.writer.write_bytes_atomic`), which is
    removed when interrupted; cdr-verify's outputs are taken back as a set
    (:func:`cdr_design.simulation.outputs.write_outputs`).  Inside the command body, so
    that Click does not turn the interrupt into its own "Aborted!" and exit 1.
    """
    def decorate(command: Callable[..., object]) -> Callable[..., object]:
        @functools.wraps(command)
        def wrapper(*args, **kwargs):
            try:
                return command(*args, **kwargs)
            except KeyboardInterrupt:
                typer.echo(f"{prog}: interrupted; no output was written", err=True)
                raise typer.Exit(INTERRUPTED_EXIT) from None

        return wrapper

    return decorate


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
