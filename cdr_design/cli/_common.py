"""What the three console scripts share: errors as one paragraph and an exit code, Ctrl-C as
one line and exit 130, ``--version``, and the names of options in messages."""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable, Mapping

import typer

from cdr_design.errors import CdrError

__all__ = ["run_app", "fail", "number", "error_line", "interruptible", "interrupted", "interrupted_line", "say_on_stderr", "version_option", "renamed",
           "INTERRUPTED_EXIT", "INTERNAL_EXIT"]

#: Exit code of a run stopped by Ctrl-C (128 + SIGINT, as shells report it).
INTERRUPTED_EXIT = 130
#: Exit code of an internal error: always a bug.
INTERNAL_EXIT = 3

#: Set when a command body has said that it was interrupted (so that it is said once).
_SAID: list[bool] = []


def error_line(prog: str, exc: CdrError) -> str:
    """``"<prog>: error: <field>: <message>"`` (no field part when ``field`` is empty), one
    paragraph: built from the error's ``field`` and ``message``, whitespace collapsed."""
    message = " ".join(str(exc.message).split())
    field = " ".join(str(exc.field).split())
    return f"{prog}: error: {field}: {message}" if field else f"{prog}: error: {message}"


def number(text: str | None, option: str) -> float | None:
    """An option's text as a number (``1e-3``, ``inf``), None passing: judged here rather
    than by Click, so that a refusal reads like every other (one paragraph, exit 2)."""
    from cdr_design.errors import InputError

    if text is None:
        return None
    try:
        value = float(text)
    except ValueError:
        raise InputError(option, f"expected a number, found {text!r}") from None
    import math

    from cdr_design.spec.fields import underflow_error, underflows

    if math.isinf(value) and "inf" not in text.lower():  # 1e400: beyond the float range, not inf
        raise InputError(option, f"expected a number a float can hold (or inf), found {text}, which is too "
                                 "large for a float: it would read as inf (it overflows)")
    if underflows(text, value):
        raise underflow_error(text, option)
    return value


def renamed(exc: CdrError, names: Mapping[str, str]) -> CdrError:
    """The error with its field named as the command line names it (``horizon`` ->
    ``--horizon``): the library names its arguments, a command its options."""
    return exc.at(names[exc.field]) if exc.field in names else exc


def fail(prog: str, exc: CdrError, names: Mapping[str, str] | None = None) -> typer.Exit:
    """Print the error as one paragraph on stderr; return the Exit to raise."""
    typer.echo(error_line(prog, renamed(exc, names or {})), err=True)
    return typer.Exit(exc.exit_code)


def interrupted_line(prog: str, written) -> str:
    """What an interrupted run says: that nothing was written, or which complete files it leaves."""
    from pathlib import Path

    left = [str(p) for p in dict.fromkeys(written) if Path(p).exists()]
    if not left:
        return f"{prog}: interrupted; no output was written"
    return (f"{prog}: interrupted; written complete before the interrupt, and kept: {', '.join(left)}")


def say_on_stderr(text: str) -> None:
    """A note for the user of a command (the files' notes on temporaries): one line on stderr."""
    typer.echo(text, err=True)


def interrupted(line: str) -> typer.Exit:
    """Say ``line`` on stderr (once per run: :func:`run_app` says nothing more) and return the
    Exit (130) to raise."""
    typer.echo(line, err=True)
    _SAID.append(True)
    return typer.Exit(INTERRUPTED_EXIT)


def interruptible(prog: str):
    """Decorate a command body: Ctrl-C prints one line on stderr and exits 130.

    Nothing half-written is left: every output is written to a temporary file and
    renamed into place (:func:`cdr_design.files.write_bytes_atomic`), which is removed
    when interrupted; a set of outputs is taken back as a whole
    (:class:`cdr_design.files.OutputSet`).  A file completed before the interrupt is named
    in the line (:func:`cdr_design.files.recording`), and the files' notes go to stderr
    (:func:`cdr_design.files.notes_to`).  Inside the command body, so that
    Click does not turn the interrupt into its own "Aborted!" and exit 1.
    """
    def decorate(command: Callable[..., object]) -> Callable[..., object]:
        @functools.wraps(command)
        def wrapper(*args, **kwargs):
            from cdr_design.files import notes_to, recording

            with recording() as written, notes_to(say_on_stderr):
                try:
                    return command(*args, **kwargs)
                except KeyboardInterrupt:
                    raise interrupted(interrupted_line(prog, written)) from None

        return wrapper

    return decorate


def version_option(prog: str):
    """A ``--version`` option: prints ``<prog> <version>`` and exits 0 before anything else."""
    def show(value: bool) -> None:
        if value:
            from cdr_design.versions import package_version

            typer.echo(f"{prog} {package_version()}")
            raise typer.Exit(0)

    return typer.Option("--version", is_eager=True, callback=show, help="Print the version and exit.")


def run_app(prog: str, app: Callable[..., object]) -> None:
    """Run a Typer app; Ctrl-C at any moment is one line and exit 130, and an unexpected
    exception is reported without a traceback (exit 3).

    An interrupt outside the command body (while Typer converts the parameters, which
    imports pydantic) is turned by Typer into a silent exit 130; the line is said here."""
    try:
        import numpy as np

        # overflow in a hostile document's numbers is judged by the checks (a FAIL or a
        # refusal naming the field), not announced as a RuntimeWarning on stderr
        with np.errstate(all="ignore"):
            app(prog_name=prog)
    except SystemExit as exc:
        if exc.code == INTERRUPTED_EXIT and not _SAID:
            typer.echo(f"{prog}: interrupted; no output was written", err=True)
        raise
    except KeyboardInterrupt:
        typer.echo(f"{prog}: interrupted; no output was written", err=True)
        sys.exit(INTERRUPTED_EXIT)
    except CdrError as exc:  # raised outside a command body
        typer.echo(error_line(prog, exc), err=True)
        sys.exit(exc.exit_code)
    except Exception as exc:  # noqa: BLE001 - the last line of defence: no traceback
        detail = " ".join(f"{type(exc).__name__}: {exc}".split())
        typer.echo(f"{prog}: internal error ({detail}); this is a bug: please report it with the "
                   "input that caused it.", err=True)
        sys.exit(INTERNAL_EXIT)
