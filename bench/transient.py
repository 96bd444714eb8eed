"""make bench, transient (issue 18): what the certified transient and string gains cost.

Every leader-follower design now also certifies its transient bound and string gains
(docs/maths.md, M21).  The baselines run the same ``cdr.design`` script, in the same run,
on the toolkit before issue 18 (:data:`BEFORE`, extracted by ``git archive``), each in a
fresh process:

* the paper's example and configs/platoon40.yaml;
* formations of 10,000 and 100,000 followers (the bench's formation family): the depth,
  the weights and the path gains are sparse solves, O(edges), and the per-link gains are
  per class;

and one in-process row: the transient step alone on a 100,000-follower formation against
the same step at 10,000 scaled linearly (O(edges): about 1x).

Run alone: ``python bench/bench.py transient``.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import yaml

from common import Row
from graphs import _before, _python
from workloads import ROOT, spec_doc, spec_for

#: The commit the baselines run on: main before issue 18.
BEFORE = "6181422"

_DESIGN = """
import json, sys, time
import cdr_design as cdr
doc = json.load(open(sys.argv[1]))
t0 = time.perf_counter()
d = cdr.design(doc)
p = getattr(d, "performance", None)
out = {"seconds": time.perf_counter() - t0, "ok": d.certificate.ok,
       "peak": None if p is None or p.peak is None else p.peak.rho,
       "numeric": None if p is None else p.numeric_peak,
       "amp": None if p is None else p.string.amplification, "depth": None if p is None else p.depth}
print(json.dumps(out))
"""


def _what(got: dict) -> str:
    if got.get("depth") is None and got.get("peak") is None and got.get("amp") is None:
        return "no transient claims"
    words = [f"depth {got['depth']}" if got.get("depth") is not None else "followers with a cycle"]
    words.append(f"certified peak {got['peak']:.3g}" if got.get("peak") else "no certified peak (overflow)")
    if got.get("numeric") is not None:
        words.append(f"numeric peak {got['numeric']:.3g}")
    return ", ".join(words)


def _step_seconds(N: int) -> float:
    from cdr_design.pipeline import design
    from cdr_design.synthesis.graph import follower_block, laplacian
    from cdr_design.synthesis.observer import augmented
    from cdr_design.synthesis.performance import performance

    d = design(spec_for(N, "leader-follower"))
    sysm = d.spec.system
    A_H, H = augmented(sysm.A, sysm.D, sysm.S)
    lbar, _ = follower_block(laplacian(d.spec.graph.adjacency()), 0)
    best = float("inf")
    for _ in range(2):
        t0 = time.perf_counter()
        performance(d.observer.Q, A_H, H, d.observer.G, sysm.S, lbar, d.c, d.coupling.error_rate,
                    d.spec.simulation.tolerance, d.spec.simulation.horizon)
        best = min(best, time.perf_counter() - t0)
    return best


def rows() -> list[Row]:
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        before = _before(Path(tmp), BEFORE)
        if before is None:
            return [Row("transient", "issue 18 workloads", float("nan"), "no git clone: no baseline", float("nan"),
                        "-", False, "run from a git clone")]
        cases = [("the paper's example (configs/yf22.yaml)", yaml.safe_load((ROOT / "configs" / "yf22.yaml").read_text())),
                 ("configs/platoon40.yaml", yaml.safe_load((ROOT / "configs" / "platoon40.yaml").read_text())),
                 ("10,000 followers (formation)", spec_doc(10_000, "leader-follower")),
                 ("100,000 followers (formation)", spec_doc(100_000, "leader-follower"))]
        for name, doc in cases:
            ours, old = _python(_DESIGN, ROOT, doc), _python(_DESIGN, before, doc)
            out.append(Row("transient", f"cdr.design, {name}", ours["seconds"], "cdr.design before issue 18",
                           old["seconds"], "at most 2x the design before it",
                           bool(ours["ok"] and ours["seconds"] <= 2.0 * old["seconds"]),
                           f"{_what(ours)}; peak memory {ours['gb']:.2f} GB (before {old['gb']:.2f}); one run each"))
    small, large = _step_seconds(10_000), _step_seconds(100_000)
    out.append(Row("transient", "transient and string step alone, 100,000-follower formation", large,
                   "the same step at 10,000 followers x 10", 10.0 * small, "O(edges): about 1x or better",
                   bool(large <= 2.0 * 10.0 * small), "best of 2 each, in-process"))
    return out
