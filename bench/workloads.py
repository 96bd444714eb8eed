"""The bench's problems, built once here so that every area measures the same ones.

Graphs: each follower receives from 1-3 agents of smaller index (a spanning tree from
agent 1, as in a formation), seeded; adaptive graphs are undirected trees.  The plant
is the paper's YF-22 model (configs/yf22.yaml) unless a workload says otherwise.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


def formation_edges(N: int, undirected: bool, seed: int = 0) -> list:
    """The seeded formation of N agents (cdr_design.sweep.graphs, family ``formation``):
    in-degree 1..3 directed, a random spanning tree in both directions when undirected."""
    from cdr_design.sweep.graphs import generate

    return list(generate("formation", N, seed, undirected=undirected, in_degree=1 if undirected else 3))


def paper_doc() -> dict:
    return yaml.safe_load((ROOT / "configs" / "yf22.yaml").read_text())


def spec_doc(N: int, mode: str, **design_keys) -> dict:
    doc = paper_doc()
    doc["graph"] = {"agents": N, "edges": [list(e) for e in formation_edges(N, mode == "adaptive")]}
    doc["design"] = {"mode": mode, "leader": 1} if mode == "leader-follower" else {"mode": mode}
    doc["design"].update(design_keys)
    return doc


def spec_for(N: int, mode: str, **design_keys):
    from cdr_design.spec import parse_spec

    return parse_spec(spec_doc(N, mode, **design_keys))


def yaml_text(doc: dict) -> str:
    """A spec as people write it: flow-style edges, one line."""
    edges = ", ".join(f"[{a}, {b}]" for a, b in doc["graph"]["edges"])
    head = {k: v for k, v in doc.items() if k != "graph"}
    return (yaml.safe_dump(head, default_flow_style=None, sort_keys=False)
            + f"graph:\n  agents: {doc['graph']['agents']}\n  edges: [{edges}]\n")


def ring_doc(N: int) -> dict:
    """The YF-22 spec on a ring with chords 1, 2, 5 (3N edges) and given x0 (N x 4)."""
    doc = paper_doc()
    doc["graph"] = {"agents": N, "edges": [[i + 1, (i + k) % N + 1] for k in (1, 2, 5) for i in range(N)]}
    doc["simulation"]["x0"] = [[0.1, 0.2, 0.3, 0.4]] * N
    return doc


def order_system(k: int, seed: int = 1) -> dict:
    """The ``system`` section of a k = n + s problem: n = k - 4 stable-ish random states,
    two oscillator modes (omega = 1, 2.5), m = 2, seeded; entries rounded to 6 digits."""
    rng = np.random.default_rng(seed)
    n = k - 4
    A = rng.standard_normal((n, n)) / np.sqrt(n) - 1.5 * np.eye(n)
    B = rng.standard_normal((n, 2))
    S = np.zeros((4, 4))
    S[:2, :2] = [[0.0, 1.0], [-1.0, 0.0]]
    S[2:, 2:] = [[0.0, 2.5], [-2.5, 0.0]]
    F = rng.standard_normal((2, 4))
    return {"A": A.round(6).tolist(), "B": B.round(6).tolist(), "S": S.tolist(), "F": F.round(6).tolist()}


def order_doc(N: int, k: int, seed: int = 1) -> dict:
    """:func:`order_system` on the seeded formation of N agents (leader-follower)."""
    doc = spec_doc(N, "leader-follower")
    doc["system"] = order_system(k, seed)
    return doc
