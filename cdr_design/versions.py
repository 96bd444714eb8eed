"""The installed versions of the packages a result depends on (read from the package
metadata, so that asking does not import them: a sweep's client never loads cvxpy)."""

from __future__ import annotations

import functools
import importlib.metadata
import platform

__all__ = ["versions", "package_version"]


def versions(names: tuple[str, ...]) -> dict[str, str | None]:
    """``{name: version or None}`` for each distribution, plus ``python`` (a new dict)."""
    return dict(_versions(tuple(names)))


@functools.lru_cache(maxsize=None)
def _versions(names: tuple[str, ...]) -> tuple[tuple[str, str | None], ...]:
    # read once per process: the metadata lookup costs ~10 ms (a sweep designs thousands of points)
    out: dict[str, str | None] = {}
    for name in names:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = None
    out["python"] = platform.python_version()
    return tuple(out.items())


def package_version() -> str:
    """This toolkit's version, as installed (pyproject.toml is its one home): ``--version`` and
    ``cdr_design.__version__``."""
    return versions(("cdr_design",))["cdr_design"] or "unknown (not installed)"
