"""cdr-sweep: a 500-point study (formation graphs, N 10..1000) on 1 and on 2 workers.

Both runs are the console command end to end (the LocalCluster's start and each
worker's first cvxpy import included) into a fresh results folder.  The baseline of the
1-worker run is what the study replaces: a shell loop of ``cdr-design`` (one process,
one cvxpy import per point), timed on a sample of the same points and scaled to 500.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

from common import Row
from workloads import ROOT

SIZES = (10, 17, 28, 46, 77, 129, 215, 359, 599, 1000)
SEEDS = 25  # x 10 sizes x 2 routes = 500 points
STUDY = f"""\
base: {ROOT / 'configs' / 'yf22.yaml'}
vary:
  graph:
    family: formation
    agents: [{', '.join(map(str, SIZES))}]
    seeds: {{from: 0, to: {SEEDS - 1}}}
  design.coupling: [lemma3, spectral]
  design.c: [auto]                 # the base's c = 10 is below Lemma 3's c_min beyond a few agents
measure: [design, certificates]
"""
#: Points of the study timed through the cdr-design loop (every 50th: all sizes).
SAMPLE = 10
BIN = Path(sys.executable).parent


def _sweep(study: Path, out: Path, workers: int, emit: Path | None = None) -> float:
    args = [str(BIN / "cdr-sweep"), str(study), "-o", str(out), "--workers", str(workers), "-q"]
    args += ["--emit-specs", str(emit)] if emit is not None else []
    start = time.perf_counter()
    subprocess.run(args, check=True, capture_output=True)
    return time.perf_counter() - start


def rows() -> list[Row]:
    import csv

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        study = folder / "study.yaml"
        study.write_text(STUDY)
        one = _sweep(study, folder / "one", 1, emit=folder / "specs")
        two = _sweep(study, folder / "two", 2)
        with open(folder / "two" / "points.csv", newline="") as fh:
            table = list(csv.DictReader(fh))
        points = len(table)
        ok = sum(r["outcome"] == "ok" for r in table)
        sample = table[:: max(1, points // SAMPLE)][:SAMPLE]
        start = time.perf_counter()
        for r in sample:
            subprocess.run([str(BIN / "cdr-design"), str(folder / "specs" / f"{r['key']}.yaml"), "-o",
                            str(folder / "g.json"), "-q", "--no-exact"], check=False, capture_output=True)
        loop = (time.perf_counter() - start) / len(sample) * points
    return [
        Row("sweep", f"cdr-sweep {points} points, 1 worker ({points / one:.3g} points/s)", one,
            f"cdr-design shell loop ({len(sample)} of the points, x{points / len(sample):.0f})", loop,
            note=f"formation N {SIZES[0]}..{SIZES[-1]} x {SEEDS} seeds x 2 routes, measure design + "
                 f"certificates; {ok} ok; end to end (cluster start and first import included)"),
        Row("sweep", f"cdr-sweep {points} points, 2 workers ({points / two:.3g} points/s)", two,
            "the same on 1 worker", one, target="speed-up on 2 cores",
            note=f"speed-up {one / two:.2f} on {2} cores; the client shares them"),
    ]
