"""The installed versions of the packages a result depends on (read from the package
metadata, so that asking does not import them: a sweep's client never loads cvxpy)."""

from __future__ import annotations

import importlib.metadata
import platform

__all__ = ["versions"]


def versions(names: tuple[str, ...]) -> dict[str, str | None]:
    """``{name: version or None}`` for each distribution, plus ``python``."""
    out: dict[str, str | None] = {}
    for name in names:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = None
    out["python"] = platform.python_version()
    return out
