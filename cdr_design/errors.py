"""The toolkit's error family; each maps to one CLI exit code.

``SpecError`` (exit 2) is bad input: the file cannot be read, or a field has the
wrong type, shape or value.  ``AssumptionError`` (exit 1) is a well-formed problem
that violates one of the paper's assumptions.  ``DesignError`` (exit 1) is a
well-formed problem for which no certified design could be produced (for example a
coupling gain below the certified minimum, or an A - BK that is not Hurwitz).
``CertificateError`` (exit 1) is a gains file whose certificate does not hold.
"""

from __future__ import annotations

__all__ = ["CdrError", "SpecError", "AssumptionError", "DesignError", "CertificateError"]


class CdrError(Exception):
    """Base of the toolkit's errors; ``exit_code`` is what the CLI returns."""

    exit_code = 1


class SpecError(CdrError, ValueError):
    """Bad input: names the field (``field``) and what was expected."""

    exit_code = 2

    def __init__(self, field: str, message: str):
        self.field = field
        super().__init__(f"{field}: {message}" if field else message)


class AssumptionError(CdrError):
    """A well-formed problem that violates one of the paper's assumptions."""

    exit_code = 1


class DesignError(CdrError):
    """No certified design exists for the problem as specified."""

    exit_code = 1


class CertificateError(CdrError):
    """A stored certificate does not hold when re-checked."""

    exit_code = 1
