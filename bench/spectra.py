"""make bench, spectra (issue 22): designing strongly connected networks of thousands of agents.

Every workload is the paper's leaderless system (configs/yf22_leaderless.yaml), c omitted
(so c = 1.1 x the least certified c_min), designed by ``cdr.design`` (the design and its
own certificate re-check), each in a fresh process whose peak RSS GNU time reads.  The
baselines run the same script, in the same run, on the toolkit before issue 22
(:data:`BEFORE`, extracted by ``git archive``):

* a weighted directed ring of 1,400 agents (weights 0.5-2, seeded);
* that ring at 2,000 agents with 20 random chords (refused before: ARPACK could not certify);
* a strongly connected digraph of 5,000 agents with random weights (bench/graphs.py's
  family: a weighted ring and 3 N random links; refused before);
* the undirected geometric graph of 5,000 agents (mean degree 8, bench/graphs.py): before,
  only the lemma3 route (an ARPACK alpha) was available;
* the 100,000-follower formation (leader-follower) and the paper's example: no slower.

Run alone: ``python bench/bench.py spectra`` (the 1,400-ring's baseline takes about two minutes).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import yaml

from common import Row
from graphs import _before, _leaderless, _python, digraph, geometric
from workloads import ROOT, spec_doc

#: The commit the baselines run on: main before issue 22.
BEFORE = "b5f0134"

_DESIGN = """
import json, sys, time
import cdr_design as cdr
doc = json.load(open(sys.argv[1]))
t0 = time.perf_counter()
try:
    d = cdr.design(doc)
    out = {"seconds": time.perf_counter() - t0, "c": d.gains["c"], "route": d.coupling.route.value if d.coupling else "",
           "claims": [e.route.value for e in d.coupling.evidence if e.holds] if d.coupling else [],
           "ok": d.certificate.ok}
except cdr.CdrError as exc:
    out = {"seconds": time.perf_counter() - t0, "refused": str(exc)[:160]}
print(json.dumps(out))
"""


def weighted_ring(N: int, chords: int = 0, seed: int = 0) -> dict:
    """A directed ring with weights in [0.5, 2] and ``chords`` random links of the same range."""
    rng = np.random.default_rng(seed)
    links = {(i, (i + 1) % N): float(rng.uniform(0.5, 2.0)) for i in range(N)}
    while len(links) < N + chords:
        a, b = (int(v) for v in rng.choice(N, size=2, replace=False))
        links.setdefault((a, b), float(rng.uniform(0.5, 2.0)))
    return _leaderless(N, [[a + 1, b + 1, w] for (a, b), w in links.items()])


def _run(doc: dict, root: Path) -> dict:
    return _python(_DESIGN, root, doc)


def _what(got: dict) -> str:
    if "refused" in got:
        return f"refused ({got['refused'][:90]}...)"
    return f"c = {got['c']:.6g}, claims {'+'.join(got['claims'])}, re-check {'ok' if got['ok'] else 'FAILED'}"


def rows() -> list[Row]:
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        before = _before(Path(tmp))
        if before is None:
            return [Row("spectra", "issue 22 workloads", float("nan"), "no git clone: no baseline", float("nan"),
                        "-", False, "run from a git clone")]
        cases = [
            ("weighted directed ring, 1,400 agents", weighted_ring(1400), "< 5 s, >= 15x",
             lambda s, b: s < 5 and b / s >= 15),
            ("weighted directed ring, 2,000 agents, 20 chords", weighted_ring(2000, 20), "designed, < 15 s",
             lambda s, b: s < 15),
            ("strongly connected digraph, random weights, 5,000 agents", digraph(5000), "designed, < 60 s",
             lambda s, b: s < 60),
            ("undirected geometric graph, 5,000 agents", geometric(5000), "< 5 s", lambda s, b: s < 5),
        ]
        formation = spec_doc(100_000, "leader-follower")
        paper = yaml.safe_load((ROOT / "configs" / "yf22.yaml").read_text())
        cases += [("100,000 followers (formation)", formation, "no slower", lambda s, b: s <= 1.1 * b),
                  ("the paper's example (configs/yf22.yaml)", paper, "no slower", lambda s, b: s <= 1.1 * b)]
        for name, doc, target, met in cases:
            ours, old = _run(doc, ROOT), _run(doc, before)
            ok = "refused" not in ours and ours.get("ok", False)
            out.append(Row("spectra", name, ours["seconds"], f"cdr.design before issue 22 ({_what(old)})",
                           old["seconds"], target, bool(ok and met(ours["seconds"], old["seconds"])),
                           f"{_what(ours)}; peak {ours['gb']:.2f} GB (before {old['gb']:.2f}); one run each"))
    return out
