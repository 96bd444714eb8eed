"""make bench: design and simulation time on large networks, as ratios to a baseline.

Every number is a ratio against a baseline measured in the same run (the same
pipeline on a 100-agent network), so a noisy or slower machine moves both.
Graphs: each follower receives from 1-3 agents of smaller index (a spanning tree
from agent 1, as in a formation), seeded.  Prints a table; asserts nothing.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from cdr_design.pipeline import design  # noqa: E402
from cdr_design.spec import parse_spec  # noqa: E402
from cdr_design.simulate.initial import initial_states  # noqa: E402
from cdr_design.simulate.simulator import simulate  # noqa: E402


def formation_edges(N: int, undirected: bool, seed: int = 0) -> list:
    rng = np.random.default_rng(seed)
    edges = set()
    for i in range(2, N + 1):
        for j in rng.integers(1, i, size=1 if undirected else rng.integers(1, 4)):
            edges.add((int(j), i))
            if undirected:
                edges.add((i, int(j)))
    return sorted(edges)


def spec_doc(N: int, mode: str, **design_keys) -> dict:
    doc = yaml.safe_load((ROOT / "configs" / "yf22.yaml").read_text())
    doc["graph"] = {"agents": N, "edges": [list(e) for e in formation_edges(N, mode == "adaptive")]}
    doc["design"] = {"mode": mode, "leader": 1} if mode == "leader-follower" else {"mode": mode}
    doc["design"].update(design_keys)
    return doc


def spec_for(N: int, mode: str, **design_keys):
    return parse_spec(spec_doc(N, mode, **design_keys))


def yaml_text(doc: dict) -> str:
    """A spec as people write it: flow-style edges, one line."""
    edges = ", ".join(f"[{a}, {b}]" for a, b in doc["graph"]["edges"])
    head = {k: v for k, v in doc.items() if k != "graph"}
    return (yaml.safe_dump(head, default_flow_style=None, sort_keys=False)
            + f"graph:\n  agents: {doc['graph']['agents']}\n  edges: [{edges}]\n")


def cli_run(doc: dict, folder: Path) -> float:
    """Seconds for ``cdr-design spec.yaml -o gains.json`` in a fresh process (YAML to file)."""
    import subprocess

    spec, out = folder / "spec.yaml", folder / "gains.json"
    spec.write_text(yaml_text(doc))
    exe = Path(sys.executable).with_name("cdr-design")
    t0 = time.perf_counter()
    subprocess.run([str(exe), str(spec), "-o", str(out), "--quiet"], check=True, capture_output=True)
    return time.perf_counter() - t0


def best_of(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def sim_run(d):
    x0, w0 = initial_states(d.spec)
    doc = d.document()
    g = doc["gains"]
    return simulate(mode="leader-follower", A=d.spec.system.A, B=d.spec.system.B, S=d.spec.system.S,
                    F=np.array(g["F"]), adjacency=d.spec.graph.adjacency(), K=np.array(g["K"]),
                    G_x=np.array(g["G_x"]), G_w=np.array(g["G_w"]), c=g["c"], c0=None, leader=0,
                    x0=x0, w0=w0, horizon=40.0, samples=401)


def ring_doc(N: int) -> dict:
    """The YF-22 spec on a ring with chords 1, 2, 5 (3N edges) and given x0 (N x 4)."""
    doc = yaml.safe_load((ROOT / "configs" / "yf22.yaml").read_text())
    doc["graph"] = {"agents": N, "edges": [[i + 1, (i + k) % N + 1] for k in (1, 2, 5) for i in range(N)]}
    doc["simulation"]["x0"] = [[0.1, 0.2, 0.3, 0.4]] * N
    return doc


def parse_rows() -> list:
    """Spec parsing and the normalised round trip (moved here from tests/test_spec.py,
    which used to assert wall-clock limits): 10,000 agents against 1,000."""
    rows = []
    small, large = ring_doc(1000), ring_doc(10_000)
    base = best_of(lambda: parse_spec(small), 3)
    rows.append(("parse spec (ring, 3N edges)", 10_000, best_of(lambda: parse_spec(large), 3), base))
    s_small, s_large = parse_spec(small), parse_spec(large)
    base = best_of(lambda: parse_spec(s_small.normalised()), 3)
    rows.append(("normalised round trip", 10_000, best_of(lambda: parse_spec(s_large.normalised()), 3), base))
    return rows


def order24_doc(N: int) -> dict:
    """A k = n + s = 24 problem (20 stable states, four oscillator modes) on a seeded formation."""
    rng = np.random.default_rng(1)
    n = 20
    A = rng.standard_normal((n, n)) / np.sqrt(n) - 1.5 * np.eye(n)
    B = rng.standard_normal((n, 2))
    blocks = [np.array([[0.0, w], [-w, 0.0]]) for w in (1.0, 2.5)]
    S = np.zeros((4, 4))
    S[:2, :2], S[2:, 2:] = blocks
    F = rng.standard_normal((2, 4))
    doc = spec_doc(N, "leader-follower")
    doc["system"] = {"A": A.round(6).tolist(), "B": B.round(6).tolist(), "S": S.tolist(), "F": F.round(6).tolist()}
    return doc


def exact_rows() -> list:
    """cdr-verify --exact's work (the proof only, the float checks apart), against the
    paper's example in the same run."""
    from cdr_design.proof.document import prove_document

    base_doc = design(parse_spec(yaml.safe_load((ROOT / "configs" / "yf22.yaml").read_text()))).document()
    base = best_of(lambda: prove_document(base_doc), 3)
    rows = [("exact proof, paper's example (k = 6)", 5, base, base)]
    doc24 = design(parse_spec(order24_doc(100))).document()
    rows.append(("exact proof, k = 24", 100, best_of(lambda: prove_document(doc24), 1), base))
    big = design(spec_for(20_000, "leader-follower")).document()
    report = prove_document(big)
    rows.append(("exact proof, formation", 20_000, report.seconds, base))
    return rows


def main() -> None:
    print(f"{'workload':<32} {'N':>6} {'seconds':>9} {'baseline N=1000':>16} {'ratio':>8} {'ratio / (N/1000)':>17}")
    for name, N, t, b in parse_rows():
        print(f"{name:<32} {N:>6} {t:>9.3f} {b:>16.4f} {t / b:>8.1f} {t / b / (N / 1000):>17.2f}")
    print()
    design(spec_for(20, "leader-follower"))  # warm up: imports cvxpy, first Clarabel call
    rows = []
    for mode in ("leader-follower", "adaptive"):
        base = best_of(lambda: design(spec_for(100, mode)), 3)
        for N in (1000, 10000):
            t = best_of(lambda: design(spec_for(N, mode)), 1)
            rows.append((f"design {mode}", N, t, base, t / base))
    base = best_of(lambda: design(spec_for(100, "leader-follower")), 3)
    big = spec_for(100_000, "leader-follower")
    t = best_of(lambda: design(big), 2)
    rows.append(("design leader-follower", 100_000, t, base, t / base))
    d_big = design(big)
    import tempfile

    with tempfile.TemporaryDirectory() as folder:
        cli_base = cli_run(spec_doc(100, "leader-follower"), Path(folder))
        t = cli_run(spec_doc(100_000, "leader-follower"), Path(folder))
    rows.append(("cdr-design YAML -> gains.json", 100_000, t, cli_base, t / cli_base))
    d100 = design(spec_for(100, "leader-follower"))
    base = best_of(lambda: sim_run(d100), 2)
    d1000 = design(spec_for(1000, "leader-follower"))
    t = best_of(lambda: sim_run(d1000), 1)
    rows.append((f"simulate LF 40 s, c = {d1000.c:.3g} (new)", 1000, t, base, t / base))
    d_old = design(spec_for(1000, "leader-follower", coupling="lemma3"))
    t = best_of(lambda: sim_run(d_old), 1)
    rows.append((f"simulate LF 40 s, c = {d_old.c:.3g} (lemma3)", 1000, t, base, t / base))
    print(f"{'workload':<32} {'N':>6} {'seconds':>9} {'baseline N=100':>15} {'ratio':>8} {'ratio / (N/100)':>16}")
    for name, N, t, b, r in rows:
        print(f"{name:<32} {N:>6} {t:>9.2f} {b:>15.3f} {r:>8.1f} {r / (N / 100):>16.2f}")
    print("ratio / (N/100) near or below 1 means linear (or better) scaling in N.")
    print()
    print(f"{'workload':<40} {'N':>6} {'seconds':>9} {'baseline (paper)':>17} {'ratio':>8}")
    for name, N, t, b in exact_rows():
        print(f"{name:<40} {N:>6} {t:>9.3f} {b:>17.4f} {t / b:>8.1f}")
    from cdr_design.spec import Coupling

    cr = d_big.coupling
    print(f"100,000-follower formation: route {cr.route.value}, c = {d_big.c:.6g}; c_min: spectral "
          f"{cr.of(Coupling.SPECTRAL).c_min:.6g}, Lemma 3 {cr.of(Coupling.LEMMA3).c_min:.6g}; "
          f"certified error rate {cr.error_rate:.4g}")


if __name__ == "__main__":
    main()
