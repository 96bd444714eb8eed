"""A 30-agent formation from networkx, designed with the spectral route, simulated,
plotted to PNG and exported to python-control.

    python examples/networkx_formation.py [OUTPUT_FOLDER]

The graph is a random directed tree grown from agent 0 (networkx's ``gn_graph``, edges
reversed so that information flows away from the leader), plus a few extra links from
older to newer agents; the plant is the paper's YF-22 model.
"""

import sys
from pathlib import Path

import control
import networkx as nx
import numpy as np

import cdr_design as cdr

out = Path(sys.argv[1] if len(sys.argv) > 1 else "examples/out")
out.mkdir(parents=True, exist_ok=True)

graph = nx.gn_graph(30, seed=7).reverse()     # node 0 is the root; an edge u -> v: v receives from u
rng = np.random.default_rng(7)
for v in range(5, 30, 5):                     # a second sender for every fifth agent
    graph.add_edge(int(rng.integers(0, v)), v)

A = np.array([[-0.284, -23.096, 2.420, 9.913],
              [0, -4.117, 0.843, 0.272],
              [0, -33.884, -8.263, -19.543],
              [0, 0, 1, 0]])
B = np.array([[20.168], [0.544], [-39.085], [0]])
S = np.array([[0, 2.0], [-2.0, 0]])
plant = control.ss(A, B, np.eye(4), np.zeros((4, 1)))   # the agent model as python-control has it

spec = cdr.Spec.from_matrices(plant, None, S, F=[[1.0, 0.0]], graph=graph, mode="leader-follower",
                              leader=0, coupling="spectral", name="nx-formation",
                              simulation={"horizon": 45, "seed": 1})
design = cdr.design(spec)
print(f"{spec.graph.N} agents, {spec.graph.E} links: c = {design.c:.4g} "
      f"(spectral c_min {design.c_min:.4g}; Lemma 3 would need {design.lemma3.c_min:.4g})")

run = cdr.simulate(design)
consensus = run.checks[0]
print(f"simulated {run.t[-1]:g} s: disagreement {run.disagreement[0]:.3g} -> {run.disagreement[-1]:.3g} "
      f"({consensus.name}: {consensus.status.value})")
for k, fig in enumerate(run.plot()):
    fig.savefig(out / f"formation_{k + 1}.png", dpi=90)

errors = design.to_statespace("observer_error")
slowest = max(float(np.max(control.poles(sys).real)) for sys in errors)
print(f"python-control: {len(errors)} observer-error systems, slowest pole at {slowest:.4g}")
network = design.to_statespace("network")
print(f"python-control: the network from disturbances to disagreement has {network.nstates} states, "
      f"{network.ninputs} inputs, {network.noutputs} outputs")
if consensus.status.value != "ok":
    sys.exit(1)
