"""The paper's example (Ding 2015, Section VII: five YF-22 UAVs, leader-follower) from arrays.

    python examples/paper_from_arrays.py [OUTPUT_FOLDER]

Builds the spec from numpy arrays and an edge list (no YAML), designs it, prints the
certified numbers, writes gains.json, and re-checks it without the solver, with exact
proofs.  The same spec as configs/yf22.yaml: the script checks that too.
"""

import sys
from pathlib import Path

import numpy as np

import cdr_design as cdr

out = Path(sys.argv[1] if len(sys.argv) > 1 else "examples/out")
out.mkdir(parents=True, exist_ok=True)

A = np.array([[-0.284, -23.096, 2.420, 9.913],
              [0, -4.117, 0.843, 0.272],
              [0, -33.884, -8.263, -19.543],
              [0, 0, 1, 0]])
B = np.array([[20.168], [0.544], [-39.085], [0]])
omega = 2.0                                   # the vibration frequency (rad/s)
S = np.array([[0, omega], [-omega, 0]])
F = np.array([[1.0, 0.0]])                    # the disturbance enters the input: D = B F
edges = [(1, 2), (3, 2), (5, 3), (2, 4), (4, 5)]  # (from, to): agent `to` receives from `from`

spec = cdr.Spec.from_matrices(A, B, S, F=F, graph=edges, mode="leader-follower", leader=1, c=10,
                              name="yf22-from-arrays", states=["V", "alpha", "q", "theta"], inputs=["i_H"])
design = cdr.design(spec)
lemma3 = design.lemma3
print(f"Lemma 3: P = diag({', '.join(f'{p:.6g}' for p in lemma3.p)}), r0 = {lemma3.r0:.4g}, "
      f"c_min = {lemma3.c_min:.4g}")
print(f"c = {design.c:g} certified by the {design.route.value} route; "
      f"certified decay rate {design.decay['rate']:.4g} 1/s")
print(f"observer gain ||G|| = {design.margins['norm_G']:.4g}")

path = design.save(out / "gains.json")
report = cdr.verify(path, exact=True)
print(f"{path}: {sum(c.status.value == 'ok' for c in report.checks)} checks hold without the solver; "
      f"{report.exact.summary()}")
same = cdr.load_spec(Path(__file__).resolve().parents[1] / "configs" / "yf22.yaml")
assert np.array_equal(same.system.A, spec.system.A) and same.graph.E == spec.graph.E
if not report.ok:
    sys.exit(1)
