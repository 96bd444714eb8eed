"""The toolkit's error family; each class maps to one CLI exit code.

``InputError`` (exit 2) is bad input; its subclasses say which input:
``SpecError`` is a spec or gains document that cannot be read, or has a field of
the wrong type, shape or value; ``OutputError`` is an output path that cannot or
must not be written.  ``AssumptionError`` (exit 1) is a well-formed problem that
violates one of the paper's assumptions.  ``DesignError`` (exit 1) is a
well-formed problem for which no certified design could be produced.
``CertificateError`` (exit 1) is a gains file whose certificate does not hold.

Every error carries ``field`` (the dotted path of what it is about, or ``""``)
and ``message`` separately; ``str(err)`` joins them as ``"field: message"``.
Nothing should split that string to rebuild an error: use :meth:`CdrError.under`.
"""

from __future__ import annotations

import difflib

__all__ = ["CdrError", "InputError", "SpecError", "OutputError", "AssumptionError",
           "DesignError", "CertificateError", "SimulationError", "did_you_mean"]


def did_you_mean(value, words) -> str:
    """``" (did you mean 'leader-follower'?)"`` for a mistyped word (case aside, or close by
    difflib's ratio), else ``""``: the hint of every refused key and choice."""
    if not isinstance(value, str):
        return ""
    words = [str(w) for w in words]
    close = [w for w in words if w.lower() == value.lower()] or difflib.get_close_matches(value, words, n=1)
    return f" (did you mean '{close[0]}'?)" if close else ""


class CdrError(Exception):
    """Base of the toolkit's errors; ``exit_code`` is what the CLI returns.

    Parameters
    ----------
    field : str
        Dotted path of the field, option or file the error is about (may be ``""``).
    message : str
        What was expected and what was found, one paragraph.
    """

    exit_code = 1

    def __init__(self, field: str, message: str | None = None):
        if message is None:  # a bare message
            field, message = "", field
        self.field = field
        self.message = message
        super().__init__(f"{field}: {message}" if field else message)

    def at(self, field: str) -> "CdrError":
        """The same error (class, message and any other attribute) about ``field``: a
        library's argument named as a command's option (``horizon`` as ``--horizon``)."""
        moved = type(self)(field, self.message)
        moved.__dict__.update({k: v for k, v in self.__dict__.items() if k not in ("field", "message")})
        return moved

    def under(self, prefix: str) -> "CdrError":
        """The same error with ``field`` moved under ``prefix`` (e.g. ``spec.``)."""
        return self.at(f"{prefix}.{self.field}" if self.field else prefix)


class InputError(CdrError, ValueError):
    """Bad input (exit 2)."""

    exit_code = 2


class SpecError(InputError):
    """A spec or gains document that is unreadable or has an invalid field (exit 2)."""


class OutputError(InputError):
    """An output path that cannot or must not be written (exit 2)."""


class AssumptionError(CdrError):
    """A well-formed problem that violates one of the paper's assumptions.

    ``assumption`` names it as the assumption checks do (``"1"``, ``"2"``, ``"lemma1"``,
    ``"3"``, ``"5"``, ``"6"``), or is ``""`` when not known.
    """

    exit_code = 1

    def __init__(self, field: str, message: str | None = None, *, assumption: str = ""):
        super().__init__(field, message)
        self.assumption = assumption


class DesignError(CdrError):
    """No certified design exists for the problem as specified."""

    exit_code = 1


class CertificateError(CdrError):
    """A stored certificate does not hold when re-checked."""

    exit_code = 1


class SimulationError(CdrError):
    """The closed-loop simulation could not be carried out for a valid document (exit 1)."""

    exit_code = 1
