"""make bench, graphs (issue 19): rings, meshes and strongly connected digraphs at their default c.

Every workload is the paper's leaderless system (configs/yf22_leaderless.yaml) at its
default coupling gain, ``c = 1.1 / alpha``, designed and then simulated end to end
(``Design.simulate``: the route choice, its time estimate and the verdicts included; 401
samples over 40 s), each in a fresh process whose peak RSS is read by GNU time.

The baselines are measured in the same run, by the same script, on the toolkit as it was
before issue 19 (:data:`BEFORE`, extracted by ``git archive`` into a temporary folder):

* the directed ring of 200 agents: today's auto (the spectral route, FFT) against auto
  before (the stiff propagator, Pade throughout);
* the directed ring of 1,600 agents (c about 142,660): before, the run was killed at 12.8
  GB; the stiff route is now refused by its estimate (printed), so the baseline is the
  200-agent run before, x 8 (linear in N, which flatters it: it grew like N^4.5);
* an undirected random geometric graph of 10,000 agents (mean degree about 8, seeded):
  against auto before on the same family at 500 agents, x 20 (linear, flattering again);
* a strongly connected digraph of 2,000 agents with random weights (a ring with random
  weights and 3 N random links: not normal, so the Schur route): against auto before at
  100 agents, x 20;
* the 100,000-follower formation of bench/simulate.py, 20 s, 101 samples: today against
  before (the series route both times; the time estimate is new);
* a 1,000-agent sweep point (design + certificates, the formation of bench/sweep.py,
  Lemma 3 and spectral): the sweep worker's measure today against before.

Run alone: ``python bench/bench.py graphs`` (the baselines take about 10 minutes).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import yaml

from common import Row
from workloads import ROOT, spec_doc

SAMPLES = 401

#: The commit the baselines run on: main before issue 19.
BEFORE = "f40befc"

_RUN = """
import json, sys, time
import cdr_design as cdr
doc = json.load(open(sys.argv[1]))
method, limit = sys.argv[2], sys.argv[3]
d = cdr.design(doc)
options = {} if limit == "none" else {"max_seconds": float(limit)}
t0 = time.perf_counter()
try:
    run = d.simulate(method=method, **options)
    out = {"seconds": time.perf_counter() - t0, "method": run.method, "ok": run.ok, "rtol": run.rtol}
except cdr.InputError as exc:
    out = {"seconds": float("nan"), "refused": exc.message}
out["c"] = d.gains["c"]
print(json.dumps(out))
"""

#: The simulator alone, on a network the design cannot take yet (a leaderless digraph above
#: 1,500 agents: its alpha is not certified), with the paper's gains (they do not depend on
#: the graph) and the c given: ``{"spec", "network", "c"}``.
_RAW = """
import json, sys, time
import cdr_design as cdr
from cdr_design.simulation.initial import initial_states
from cdr_design.simulation.simulator import simulate
from cdr_design.spec import parse_spec
doc = json.load(open(sys.argv[1]))
method, limit = sys.argv[2], sys.argv[3]
g = cdr.design(doc["spec"]).gains
big = parse_spec(doc["network"])
sy = big.system
x0, w0 = initial_states(big)
kw = dict(mode="leaderless", A=sy.A, B=sy.B, S=sy.S, F=g["F"], adjacency=big.graph.adjacency(), K=g["K"],
          G_x=g["G_x"], G_w=g["G_w"], c=doc["c"], c0=None, leader=None, x0=x0, w0=w0, D=sy.D,
          horizon=big.simulation.horizon, samples=big.simulation.samples)
if limit != "none":
    kw["max_seconds"] = float(limit)
t0 = time.perf_counter()
try:
    run = simulate(**kw, method=method)
    out = {"seconds": time.perf_counter() - t0, "method": run.method, "rtol": run.rtol}
except cdr.InputError as exc:
    out = {"seconds": float("nan"), "refused": exc.message}
out["c"] = doc["c"]
print(json.dumps(out))
"""

_POINT = """
import json, sys, time
from cdr_design.sweep import worker
payload = json.load(open(sys.argv[1]))
worker._measure(payload, {})  # warm: imports, the first call's caches
times = []
for _ in range(3):
    t0 = time.perf_counter()
    worker._measure(payload, {})
    times.append(time.perf_counter() - t0)
print(json.dumps({"seconds": min(times)}))
"""


def _leaderless(N: int, edges: list) -> dict:
    doc = yaml.safe_load((ROOT / "configs" / "yf22_leaderless.yaml").read_text())
    doc["graph"] = {"agents": N, "edges": edges}
    doc["name"] = f"bench-{N}"
    doc["simulation"]["samples"] = SAMPLES
    return doc


def ring(N: int) -> dict:
    return _leaderless(N, [[i + 1, (i + 1) % N + 1] for i in range(N)])


def geometric(N: int, seed: int = 0) -> dict:
    """N points in the unit square, linked within the radius of mean degree 8 (grown by 10 %
    until the graph is connected)."""
    import scipy.sparse as sp
    import scipy.sparse.csgraph as csg
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(seed)
    points = rng.random((N, 2))
    radius = np.sqrt(8.0 / (np.pi * N))
    while True:
        pairs = cKDTree(points).query_pairs(radius, output_type="ndarray")
        adj = sp.coo_array((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(N, N))
        if csg.connected_components(adj, directed=False)[0] == 1:
            break
        radius *= 1.1
    edges = [[int(a) + 1, int(b) + 1] for a, b in pairs] + [[int(b) + 1, int(a) + 1] for a, b in pairs]
    return _leaderless(N, edges)


def digraph(N: int, seed: int = 0) -> dict:
    """A directed ring with weights in [0.2, 1.2] and 3 N random links with weights in [0.1, 1]."""
    rng = np.random.default_rng(seed)
    links = {(i, (i + 1) % N): float(rng.uniform(0.2, 1.2)) for i in range(N)}
    while len(links) < 4 * N:
        a, b = (int(v) for v in rng.choice(N, size=2, replace=False))
        links.setdefault((a, b), float(rng.uniform(0.1, 1.0)))
    return _leaderless(N, [[a + 1, b + 1, w] for (a, b), w in links.items()])


def _before(tmp: Path, commit: str | None = None) -> Path | None:
    """The toolkit at ``commit`` (default :data:`BEFORE`), extracted into ``tmp`` (None outside
    a git clone)."""
    out = tmp / "before"
    out.mkdir()
    try:
        archive = subprocess.run(["git", "-C", str(ROOT), "archive", commit or BEFORE], check=True,
                                 capture_output=True)
    except (OSError, subprocess.CalledProcessError):
        return None
    subprocess.run(["tar", "-x", "-C", str(out)], input=archive.stdout, check=True)
    return out


def _python(code: str, root: Path, document: dict, *args: str) -> dict:
    """Run ``code`` on ``document`` with the toolkit at ``root``, in a fresh process; its
    last line of JSON, and the peak RSS in GB."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "input.json"
        path.write_text(json.dumps(document))
        env = dict(os.environ, PYTHONPATH=str(root))
        timer = ["/usr/bin/time", "-f", "%M"] if Path("/usr/bin/time").exists() else []
        done = subprocess.run([*timer, sys.executable, "-c", code, str(path), *args],
                              check=True, capture_output=True, text=True, env=env, cwd=tmp)
    out = json.loads(done.stdout.strip().splitlines()[-1])
    out["gb"] = int(done.stderr.strip().splitlines()[-1]) / 1e6 if timer else float("nan")
    return out


def _process(doc: dict, method: str = "auto", limit: float | None = float("inf"), root: Path = ROOT) -> dict:
    """Design and simulate ``doc`` in a fresh process (``limit`` None: no max_seconds, the
    toolkit before issue 19 has none)."""
    return _python(_RUN, root, doc, method, "none" if limit is None else repr(limit))


def _raw(doc: dict, method: str = "auto", limit: float | None = float("inf"), root: Path = ROOT) -> dict:
    """Simulate the leaderless network ``doc`` with the paper's gains (designed on a ring of
    8) at ``c = 1.1 / alpha``, alpha from the dense eigenvalues of its Laplacian: the
    design itself certifies alpha by dense means only up to 1,500 agents (issue 22)."""
    import scipy.sparse as sp
    from cdr_design.spec import parse_spec

    adj = parse_spec(doc).graph.adjacency()
    L = np.diag(np.asarray(sp.csr_array(adj).sum(axis=1)).ravel()) - sp.csr_array(adj).toarray()
    eig = np.linalg.eigvals(L)
    alpha = float(np.sort(eig.real)[1])  # strongly connected: one zero eigenvalue
    payload = {"spec": ring(8), "network": doc, "c": 1.1 / alpha}
    return _python(_RAW, root, payload, method, "none" if limit is None else repr(limit))


def _estimate(doc: dict, method: str, raw: bool = False) -> str:
    """The time estimate of ``method`` on ``doc``'s default design, as the refusal states it."""
    got = (_raw if raw else _process)(doc, method, 1e-9)
    return got.get("refused", "").split(", more than")[0]


def _route(got: dict) -> str:
    return got.get("method", got.get("refused", "?")).split(":")[0]


def _sim_rows(before: Path) -> list[Row]:
    rows = []
    r200 = _process(ring(200))
    old200 = _process(ring(200), limit=None, root=before)
    rows.append(Row("graphs", "directed ring, 200 agents, c = 1.1 / alpha (2,229), 40 s", r200["seconds"],
                    f"auto before issue 19 ({_route(old200)})", old200["seconds"], "< 3 s, >= 50x",
                    r200["seconds"] < 3 and old200["seconds"] / r200["seconds"] >= 50,
                    f"{_route(r200)}; peak {r200['gb']:.2f} GB; estimate {_estimate(ring(200), 'auto')}"))
    r1600 = _process(ring(1600))
    rows.append(Row("graphs", f"directed ring, 1,600 agents, c = {r1600['c']:.6g}, 40 s", r1600["seconds"],
                    "the 200-agent run before x 8 (linear in N)", 8 * old200["seconds"], "< 30 s, < 2 GB",
                    r1600["seconds"] < 30 and r1600["gb"] < 2,
                    f"{_route(r1600)}; peak {r1600['gb']:.2f} GB; the stiff route is refused: "
                    f"{_estimate(ring(1600), 'stiff')}"))
    g10k = _process(geometric(10_000))
    g500 = _process(geometric(500), limit=None, root=before)
    rows.append(Row("graphs", f"undirected geometric graph, 10,000 agents, c = {g10k['c']:.4g}, 40 s",
                    g10k["seconds"], f"auto before at 500 agents x 20 ({_route(g500)})", 20 * g500["seconds"],
                    "< 15 s", g10k["seconds"] < 15,
                    f"{_route(g10k)}; peak {g10k['gb']:.2f} GB; stiff at 10,000: "
                    f"{_estimate(geometric(10_000), 'stiff')}"))
    d2k, d100 = _raw(digraph(2000)), _raw(digraph(100), limit=None, root=before)
    rows.append(Row("graphs", f"strongly connected digraph, random weights, 2,000 agents, c = {d2k['c']:.4g}, "
                    "40 s", d2k["seconds"], f"auto before at 100 agents x 20 ({_route(d100)})", 20 * d100["seconds"],
                    "< 60 s", d2k["seconds"] < 60, f"{_route(d2k)}; peak {d2k['gb']:.2f} GB; the paper's gains "
                    "with c = 1.1 / alpha given (a 2,000-agent digraph's alpha is not certified by the design "
                    f"yet: issue 22); stiff at 2,000: {_estimate(digraph(2000), 'stiff', raw=True)}"))
    doc = spec_doc(100_000, "leader-follower")
    doc["simulation"] = {"horizon": 20.0, "samples": 101}
    big, old_big = _process(doc), _process(doc, limit=None, root=before)
    rows.append(Row("graphs", "100,000 followers, 20 s, 101 samples, c = 1.1", big["seconds"],
                    "the same before issue 19", old_big["seconds"], "no slower",
                    big["seconds"] <= 1.1 * old_big["seconds"],
                    f"{_route(big)}; peak {big['gb']:.2f} GB (before {old_big['gb']:.2f}); 1 run each, so "
                    "within 10 % counts as no slower on this noisy machine"))
    return rows


def _sweep_point_rows(before: Path) -> list[Row]:
    from cdr_design.sweep.graphs import generate

    doc = yaml.safe_load((ROOT / "configs" / "yf22.yaml").read_text())
    doc["graph"] = {"agents": 1000, "edges": [list(e) for e in generate("formation", 1000, 3, undirected=False,
                                                                           in_degree=3)]}
    doc["design"]["c"] = "auto"
    rows = []
    for coupling in ("lemma3", "spectral"):
        doc["design"]["coupling"] = coupling
        payload = {"document": doc, "source": "<bench>", "measures": ["design", "certificates"]}
        ours, old = _python(_POINT, ROOT, payload), _python(_POINT, before, payload)
        rows.append(Row("graphs", f"sweep point, 1,000-agent formation, {coupling}: design + certificates",
                        ours["seconds"], "the same point before issue 19", old["seconds"], ">= 2x",
                        old["seconds"] / ours["seconds"] >= 2.0, "best of 3 each, in fresh processes"))
    return rows


def rows() -> list[Row]:
    with tempfile.TemporaryDirectory() as tmp:
        before = _before(Path(tmp))
        if before is None:
            print("graphs: not a git clone, so no baseline tree; the area is skipped", file=sys.stderr)
            return []
        return _sweep_point_rows(before) + _sim_rows(before)
