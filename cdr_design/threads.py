"""BLAS on one thread for the small dense work (:class:`one_blas_thread`), on every core
for the large (:class:`all_blas_threads`).

The design and the certificate re-check do thousands of small dense operations (6 x 6
Riccati and Lyapunov solves, eigenvalues of n + s blocks, Cholesky of Q).  On such
sizes a multi-threaded BLAS spends more time waking and synchronising its threads than
computing, and on a busy machine a thread that is not scheduled stalls the others: a
6 x 6 Riccati solve measured 16 ms with two OpenBLAS threads on a loaded 2-core
machine against 1 ms on one (issue 9; ``bench/large.py`` measures it again, with and
without, in the same run).  The large work here is sparse (scipy.sparse, SuperLU,
ARPACK), which the BLAS thread count does not speed up; the exception is the spectral
route's dense basis and back transform (``N x N`` products and decompositions, N in the
thousands), which run under :class:`all_blas_threads`.

``threadpoolctl`` finds every BLAS loaded in the process (numpy's and scipy's are two
different OpenBLAS builds in the wheels) and sets their thread count; on exit the
previous counts are restored.  Finding the libraries walks the process's shared
objects (about 2 ms), so it is done once and again only after a module import (the
only way a new BLAS enters the process); entering and leaving then costs about ten
microseconds.  Where threadpoolctl finds no BLAS, the context is a no-op.
"""

from __future__ import annotations

import sys
from contextlib import ContextDecorator
from typing import Any

__all__ = ["one_blas_thread", "all_blas_threads", "blas_threads", "cores"]

_controller: Any = None
_modules_seen = -1


def _blas() -> Any:
    """threadpoolctl's controller restricted to the BLAS libraries (found again when a
    module was imported since the last look), or None when there is none."""
    global _controller, _modules_seen
    if _controller is None or len(sys.modules) != _modules_seen:
        from threadpoolctl import ThreadpoolController

        _modules_seen = len(sys.modules)
        found = ThreadpoolController().select(user_api="blas")
        _modules_seen = len(sys.modules)  # the import of threadpoolctl itself counts
        _controller = found
    return _controller if _controller.lib_controllers else None


def blas_threads() -> dict[str, int]:
    """The thread count of each BLAS loaded in the process, by file path (for tests and
    the bench)."""
    blas = _blas()
    if blas is None:
        return {}
    return {lib.filepath: lib.num_threads for lib in blas.lib_controllers}


def cores() -> int:
    """The cores this process may run on."""
    import os

    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


class one_blas_thread(ContextDecorator):
    """Run the block (or the decorated function) with every BLAS on one thread.

    Re-entrant and nestable: each entry pushes its own limit and each exit restores
    the thread counts found at that entry.
    """

    threads: int | None = 1

    def __init__(self) -> None:
        self._limits: list[Any] = []

    def __enter__(self) -> one_blas_thread:
        blas = _blas()
        limit = blas.limit(limits=self.threads or cores()) if blas is not None else None
        if limit is not None:
            limit.__enter__()
        self._limits.append(limit)
        return self

    def __exit__(self, *exc: object) -> None:
        limit = self._limits.pop()
        if limit is not None:
            limit.__exit__(*exc)


class all_blas_threads(one_blas_thread):
    """Run the block with every BLAS on every core this process may use (large dense
    work inside a caller's :class:`one_blas_thread`)."""

    threads = None
