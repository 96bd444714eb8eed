"""make bench: one table of every workload against a baseline measured in the same run.

Each area is a module in this folder with ``rows() -> list[Row]`` (bench/common.py):
the baseline is another method on the same problem (scipy's routes, the LMI, the
previous code path) or the same work at a smaller size.  Absolute seconds are printed
beside the ratio, with the machine's core count and BLAS; nothing is asserted.
``python bench/bench.py simulate observer`` runs only those areas.
"""

from __future__ import annotations

import datetime
import importlib
import os
import platform
import sys
import traceback
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(1, str(HERE.parent))

from common import Row  # noqa: E402

#: ``stiff`` (the rational propagator alone, against BDF and expm_multiply on the same
#: matrix) is left out of the default run: ``simulate`` times the same 1,000-agent stiff
#: problem end to end against the same BDF baseline.  ``python bench/bench.py stiff``.
AREAS = ("simulate", "graphs", "spectra", "transient", "observer", "large", "design", "exact", "sweep", "stiff")
DEFAULT = AREAS[:-1]


def machine() -> str:
    import numpy  # loads the BLAS, so that threadpoolctl can see it

    try:
        from threadpoolctl import threadpool_info

        blas = ", ".join(f"{i['internal_api']} {i.get('version', '')} ({i.get('architecture', '?')}, "
                         f"{i['num_threads']} threads)" for i in threadpool_info())
    except ImportError:
        blas = "threadpoolctl not installed"

    return (f"{datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC; {os.cpu_count()} cores; "
            f"{platform.python_implementation()} {platform.python_version()}; numpy {numpy.__version__}; "
            f"BLAS: {blas or 'none found'}")


def table(rows: list[Row]) -> str:
    head = ("area", "workload", "seconds", "baseline", "baseline s", "baseline/ours", "target", "met")
    body = [(r.area, r.workload, f"{r.seconds:.3g}", r.baseline, f"{r.baseline_seconds:.3g}",
             f"{r.speedup:.3g}x", r.target, "" if r.met is None else ("yes" if r.met else "NO"))
            for r in rows]
    widths = [max(len(h), *(len(b[i]) for b in body)) if body else len(h) for i, h in enumerate(head)]
    line = lambda cells: "| " + " | ".join(c.ljust(w) for c, w in zip(cells, widths)) + " |"  # noqa: E731
    out = [line(head), "|" + "|".join("-" * (w + 2) for w in widths) + "|"]
    out += [line(b) for b in body]
    notes = [f"- {r.workload}: {r.note}" for r in rows if r.note]
    return "\n".join(out + ([""] + notes if notes else []))


def main(argv: list[str]) -> int:
    areas = argv or list(DEFAULT)
    unknown = [a for a in areas if a not in AREAS]
    if unknown:
        print(f"bench: unknown area {unknown[0]!r}; expected some of {', '.join(AREAS)}", file=sys.stderr)
        return 2
    print(machine())
    print("baseline/ours = baseline seconds / seconds: above 1, ours is faster (or, against a smaller size scaled linearly, better than linear).")
    rows: list[Row] = []
    failed = []
    for area in areas:
        try:
            got = importlib.import_module(area).rows()
        except Exception:  # a broken area must not hide the others' numbers
            failed.append(area)
            traceback.print_exc()
            continue
        rows.extend(got)
        print(f"... {area}: {len(got)} rows", file=sys.stderr, flush=True)
    print()
    print(table(rows))
    if failed:
        print(f"\nbench: these areas failed (traceback above): {', '.join(failed)}")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
