"""The one row format of ``make bench``: a workload, its seconds, and its baseline's.

Each area of the bench (simulation, observer design, large specs, exact proofs) is a
module here with a ``rows() -> list[Row]`` function; ``bench/bench.py`` prints them all
as one table.  A baseline is measured in the same run, on the same problem, so a noisy
or slower machine moves both numbers.  ``speedup = baseline_seconds / seconds``
(above 1: ours is faster).  Nothing here asserts: a target is printed beside the
number it is about, and whether it was met.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable


@dataclass(frozen=True)
class Row:
    """One measurement and its baseline.

    Attributes
    ----------
    area : str
        ``"simulate"``, ``"observer"``, ``"large spec"``, ``"exact"``, ...
    workload : str
        What ran, with its size (``"10,000 YF-22 followers, 20 s, c = 1.1"``).
    seconds : float
        Ours, best of the repeats stated in ``note``.
    baseline : str
        What the baseline is (``"expm_multiply, assembled sparse"``).
    baseline_seconds : float
        The baseline's seconds, measured in the same run.
    target : str
        The issue's target for this row, or ``""``.
    met : bool or None
        Whether the target was met (None: no target).
    note : str
        Repeats, memory, accuracy against the baseline, anything the reader needs.
    """

    area: str
    workload: str
    seconds: float
    baseline: str
    baseline_seconds: float
    target: str = ""
    met: bool | None = None
    note: str = ""

    @property
    def speedup(self) -> float:
        return self.baseline_seconds / self.seconds if self.seconds > 0 else float("inf")


def best_of(fn: Callable[[], object], repeats: int) -> float:
    """Least wall-clock seconds of ``repeats`` calls (the least is the least noisy)."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)
