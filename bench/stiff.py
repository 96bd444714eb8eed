"""The stiff LTI propagator (cdr_design.simulation.stiff) on the issue's workload.

The 1,000-agent YF-22 formation (each follower receives from 1-3 agents of smaller
index, seeded), leader-follower, at the Lemma 3 coupling gain (c = 745), 40 s, 401
samples: the closed-loop matrix assembled by the simulator, integrated by
``propagate`` and by today's stiff route, ``solve_ivp(BDF)`` with the sparse
Jacobian at rtol 1e-8, on the same matrix in the same run.  A second row compares the
first second (11 samples, the whole stiff transient) with ``expm_multiply``, exact to
double precision, which is too slow for the whole horizon (its cost grows with
``||A||_1 t``).  Accuracy is stated in the notes, relative to max |y| over the run.

``python bench/stiff.py`` prints the rows; ``rows()`` returns them.
"""

from __future__ import annotations

import resource
import sys
import time
from pathlib import Path

import numpy as np
import scipy.integrate
import scipy.sparse.linalg

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
for folder in (str(ROOT), str(HERE)):  # bench/ first: common.py, bench.py as modules
    if folder not in sys.path:
        sys.path.insert(0, folder)

from common import Row, best_of  # noqa: E402

N_AGENTS = 1000
HORIZON, SAMPLES = 40.0, 401


def problem(N: int = N_AGENTS):
    """(A_cl, y0, t, c) of the formation, as the simulator assembles it."""
    from workloads import spec_for
    from cdr_design.pipeline import design
    from cdr_design.simulation import problem
    from cdr_design.simulation import simulator as sim
    from cdr_design.simulation.initial import initial_states

    d = design(spec_for(N, "leader-follower", coupling="lemma3"))
    x0, w0 = initial_states(d.spec)
    g = d.document()["gains"]
    p = problem.validate("leader-follower", d.spec.system.A, d.spec.system.B, d.spec.system.S, np.array(g["F"]),
                      d.spec.graph.adjacency(), np.array(g["K"]), np.array(g["G_x"]), np.array(g["G_w"]),
                      g["c"], None, 0, x0, w0, HORIZON, SAMPLES)
    op = sim._operator(p, p.c)
    return op.assembled(), problem.trajectory_array(p)[0].ravel(), p.t, float(g["c"])


def bdf(A, y0, t, rtol: float = 1e-8) -> np.ndarray:
    """The previous stiff route's settings (solve_ivp BDF, rtol 1e-8, atol 1e-12 max|y0|)."""
    A_csc = A.tocsc()
    atol = 1e-12 * max(float(np.abs(y0).max()), 1.0) * rtol / 1e-8
    sol = scipy.integrate.solve_ivp(lambda _t, y: A_csc @ y, (t[0], t[-1]), y0, method="BDF", t_eval=t,
                                    jac=A_csc, rtol=rtol, atol=atol)
    return sol.y.T


def expm_multiply(A, y0, t) -> np.ndarray:
    A = A.tocsr()
    return scipy.sparse.linalg.expm_multiply(A, y0, start=t[0], stop=t[-1], num=t.size, endpoint=True,
                                             traceA=float(A.diagonal().sum()))


def rows(repeats: int = 3) -> list[Row]:
    from cdr_design.simulation.stiff import propagate

    A, y0, t, c = problem()
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    runs, cpu = [], []

    def timed():
        c0 = time.process_time()
        runs.append(propagate(A, y0, t))
        cpu.append(time.process_time() - c0)

    seconds = best_of(timed, repeats)
    out = runs[-1]
    rss = (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - rss0) / 1024.0
    t0 = time.perf_counter()
    ref = bdf(A, y0, t)
    bdf_seconds = time.perf_counter() - t0
    scale = float(np.abs(out.y).max())
    vs_bdf = float(np.abs(out.y - ref).max()) / scale
    workload = (f"{N_AGENTS:,} YF-22 agents, leader-follower, c = {c:.4g} (M = {y0.size:,}), "
                f"{HORIZON:g} s, {SAMPLES} samples")
    note = (f"best of {repeats} ({min(cpu):.2f} CPU s: SuperLU is single-threaded, so on a shared machine the "
            f"wall time is the CPU time over the core share); {out.substeps} substep(s) per output step, {out.uniform_steps} uniform "
            f"(CF) steps then Pade; a-posteriori error {out.error_estimate:.1e}, claims rtol {out.rtol:.0e}; "
            f"|stiff - BDF| = {vs_bdf:.1e} of max|y| (BDF's own error at rtol 1e-8); LU factors "
            f"{out.lu_nonzeros:,} nonzeros (~{out.lu_nonzeros * 20 / 2**20:.0f} MiB), peak RSS +{rss:.0f} MiB")
    result = [Row("simulate", workload, seconds, "solve_ivp BDF, sparse Jacobian, rtol 1e-8 (today)",
                  bdf_seconds, "< 10 s", seconds < 10.0, note)]
    head = t[:11]
    short = best_of(lambda: runs.append(propagate(A, y0, head)), repeats)
    t0 = time.perf_counter()
    exact = expm_multiply(A, y0, head)
    exact_seconds = time.perf_counter() - t0
    err = float(np.abs(runs[-1].y - exact).max()) / float(np.abs(exact).max())
    result.append(Row("simulate", f"the same, first {head[-1]:g} s (11 samples: the stiff transient)", short,
                      "expm_multiply (exact to double precision)", exact_seconds, "", None,
                      f"best of {repeats}; |stiff - expm_multiply| = {err:.1e} of max|y|"))
    return result


if __name__ == "__main__":
    for row in rows():
        print(f"{row.workload}\n  ours {row.seconds:.2f} s, {row.baseline} {row.baseline_seconds:.2f} s, "
              f"speedup {row.speedup:.1f}, target {row.target or '-'} met {row.met}\n  {row.note}")
