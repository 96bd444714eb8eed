"""The console scripts' entry points.

Only the standard library is loaded before Ctrl-C is caught: a command's module (typer,
numpy, scipy, ...) is imported inside the guard, so an interrupt while the program starts
is one line and exit 130, like one at any later moment (:func:`cdr_design.cli._common.run_app`).
"""

from __future__ import annotations

import importlib
import sys

__all__ = ["design", "verify", "sweep"]


def _run(module: str, prog: str) -> None:
    try:
        main = importlib.import_module(module).main
    except KeyboardInterrupt:
        sys.stderr.write(f"{prog}: interrupted; no output was written\n")
        sys.exit(130)
    try:
        main()
    finally:
        # main() ends by raising SystemExit with its code: the run is over, its outputs are
        # complete or taken back, and its line said.  A Ctrl-C from here to the process's
        # exit (threads joined, modules torn down) would only kill it by the signal, with
        # the code lost and a file already complete, so it is ignored.
        import signal

        signal.signal(signal.SIGINT, signal.SIG_IGN)


def design() -> None:
    """``cdr-design``."""
    _run("cdr_design.cli.design", "cdr-design")


def verify() -> None:
    """``cdr-verify``."""
    _run("cdr_design.cli.verify", "cdr-verify")


def sweep() -> None:
    """``cdr-sweep``."""
    _run("cdr_design.cli.sweep", "cdr-sweep")
