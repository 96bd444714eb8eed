"""Evidence: one ``Check`` per claim judged, and the report that collects them.

A check has a stable ``key`` (what tests and tools match on) apart from its display
``name``, and a ``status``: it passed, failed, was skipped (it did not run, which is
not the same as holding), or only reports a number (info).
"""

from __future__ import annotations

from dataclasses import dataclass

from cdr_design.spec.model import Word

__all__ = ["Status", "Check", "CheckReport", "tally"]


class Status(Word):
    """The outcome of one check."""

    PASS = "ok"
    FAIL = "FAIL"
    SKIP = "skipped"
    INFO = "info"


@dataclass(frozen=True)
class Check:
    """One claim judged: the number it rests on, the bound, the margin left, and why.

    ``margin`` is in the units of ``value`` and positive when there is room to spare;
    ``holds`` is True only for a check that ran and passed (or reports information).
    """

    key: str
    name: str
    status: Status
    value: float | None = None
    bound: float | None = None
    margin: float | None = None
    detail: str = ""

    @classmethod
    def of(cls, key: str, name: str, holds: bool, value=None, bound=None, margin=None,
           detail: str = "") -> "Check":
        """A check that ran: PASS when ``holds``, else FAIL."""
        return cls(key, name, Status.PASS if holds else Status.FAIL,
                   _num(value), _num(bound), _num(margin), detail)

    @classmethod
    def skipped(cls, key: str, name: str, detail: str) -> "Check":
        """A check that did not run, and why."""
        return cls(key, name, Status.SKIP, None, None, None, detail)

    @classmethod
    def info(cls, key: str, name: str, value=None, detail: str = "") -> "Check":
        """A reported number that is not a claim."""
        return cls(key, name, Status.INFO, _num(value), None, None, detail)

    @property
    def holds(self) -> bool:
        return self.status in (Status.PASS, Status.INFO)

    @property
    def failed(self) -> bool:
        return self.status is Status.FAIL

    def to_json(self) -> dict:
        return {"key": self.key, "check": self.name, "status": self.status.value,
                "value": self.value, "bound": self.bound, "margin": self.margin,
                "detail": self.detail}


def _num(x):
    return None if x is None else float(x)


@dataclass(frozen=True)
class CheckReport:
    """All checks of one document; ``ok`` iff none failed (skipped ones are counted apart)."""

    checks: tuple[Check, ...]

    @property
    def ok(self) -> bool:
        return not any(c.failed for c in self.checks)

    @property
    def failed(self) -> tuple[Check, ...]:
        return tuple(c for c in self.checks if c.failed)

    @property
    def skipped(self) -> tuple[Check, ...]:
        return tuple(c for c in self.checks if c.status is Status.SKIP)

    def get(self, key: str) -> Check:
        """The check with this key (KeyError if none)."""
        for c in self.checks:
            if c.key == key:
                return c
        raise KeyError(key)


def tally(checks, what: str = "", skipped_note: str = "") -> str:
    """``"38 certificate checks hold, 1 failed, 1 skipped, 2 informational"``: statuses apart.

    A skipped check did not run and an informational entry is not a claim: neither is
    counted as holding.  ``what`` names the kind of check; ``skipped_note`` follows the
    skipped count (e.g. ``" (see above)"``).
    """
    count = {s: sum(c.status is s for c in checks) for s in Status}
    n = count[Status.PASS]
    kind = f"{what} check" if what else "check"
    parts = [f"{n} {kind}{' holds' if n == 1 else 's hold'}"]
    if count[Status.FAIL]:
        parts.append(f"{count[Status.FAIL]} failed")
    if count[Status.SKIP]:
        parts.append(f"{count[Status.SKIP]} skipped{skipped_note}")
    if count[Status.INFO]:
        parts.append(f"{count[Status.INFO]} informational")
    return ", ".join(parts)

