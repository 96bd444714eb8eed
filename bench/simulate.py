"""make bench, simulation: the structured closed-loop simulator against scipy on the same problem.

Rows (issue 9, section 1), each against a baseline measured in the same run:

* 10,000 YF-22 followers (leader-follower, bench.py's formation graph, configs/yf22.yaml,
  the default design's c = 1.1), 20 s, 201 samples (0.1 s apart, the spacing of the
  spec's default 401 samples over 40 s): ``simulate`` (auto: the Laplacian series)
  against ``scipy.sparse.linalg.expm_multiply`` and ``scipy.integrate.solve_ivp(RK45)``
  on the assembled sparse closed loop.  RK45 runs at rtol 1e-7, atol 1e-9 x max|y0|,
  which makes it accurate to about the simulator's 1e-6 contract (its measured error is
  printed); expm_multiply is accurate to double precision, as the series (about 1e-12).
* 1,000 followers, 40 s, 401 samples at Lemma 3's c (about 745, stiff): the stiff route
  (the rational propagator of simulate/stiff.py) against the previous default, solve_ivp
  BDF at rtol 1e-8 (now only the fallback, at 1e-11).
* 100,000 followers, 20 s, 101 samples (0.2 s apart: one copy of the trajectories is
  0.97 GB), in a fresh process: seconds of ``simulate`` and the verdicts' disagreement
  and observer-error series, and the process's peak RSS (design included); the
  baseline is ten times the 10,000-agent run (a ratio of 1: linear in N).

Run alone: ``python bench/simulate.py``.  Nothing here asserts.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from common import Row, best_of  # noqa: E402

#: RK45's tolerances: the loosest that meets the accuracy contract (1e-6 of the largest
#: state: it reaches about 4e-8), and a tight pair nearer the series route's own 1e-12.
RK45_RTOL, RK45_ATOL_SCALE = 1e-7, 1e-9
RK45_TIGHT = 1e-10, 1e-12


def _problem(N: int, horizon: float, samples: int, **design_keys) -> dict:
    from workloads import spec_for  # the formation graph and YF-22 spec
    from cdr_design.pipeline import design
    from cdr_design.simulation.initial import initial_states

    d = design(spec_for(N, "leader-follower", **design_keys))
    g = d.document()["gains"]
    x0, w0 = initial_states(d.spec)
    sy = d.spec.system
    return dict(mode="leader-follower", A=sy.A, B=sy.B, S=sy.S, F=np.array(g["F"]),
                adjacency=d.spec.graph.adjacency(), K=np.array(g["K"]), G_x=np.array(g["G_x"]),
                G_w=np.array(g["G_w"]), c=g["c"], c0=None, leader=0, x0=x0, w0=w0, D=sy.D,
                horizon=horizon, samples=samples)


def _assembled(kw: dict):
    """The assembled sparse closed loop and initial state, as the baselines see them."""
    from cdr_design.synthesis.graph import laplacian
    from cdr_design.simulation.operator import closed_loop

    op = closed_loop(kw["A"], kw["B"], kw["D"], kw["S"], kw["K"], kw["F"], kw["G_x"], kw["G_w"],
                     laplacian(kw["adjacency"]), kw["c"], kw["leader"])
    n, s = kw["A"].shape[0], kw["S"].shape[0]
    y0 = np.concatenate([kw["x0"], kw["w0"], np.zeros((op.N, n + s))], axis=1).ravel()
    return op.assembled(), y0


def _states(res) -> np.ndarray:
    return np.concatenate([res.x, res.w, res.chi, res.z], axis=2).reshape(res.t.size, -1)


def _rk45(kw: dict, rtol: float = RK45_RTOL, atol_scale: float = RK45_ATOL_SCALE) -> np.ndarray:
    import scipy.integrate

    A, y0 = _assembled(kw)
    t = np.linspace(0.0, kw["horizon"], kw["samples"])
    sol = scipy.integrate.solve_ivp(lambda _t, y: A @ y, (0.0, t[-1]), y0, method="RK45", t_eval=t,
                                    rtol=rtol, atol=atol_scale * np.abs(y0).max())
    return sol.y.T


def _expm_multiply(kw: dict) -> np.ndarray:
    import scipy.sparse.linalg

    A, y0 = _assembled(kw)
    return scipy.sparse.linalg.expm_multiply(A, y0, start=0.0, stop=kw["horizon"], num=kw["samples"],
                                             endpoint=True, traceA=float(A.diagonal().sum()))


def _relative(a: np.ndarray, ref: np.ndarray) -> float:
    return float(np.abs(a - ref).max() / np.abs(ref).max())


def ten_thousand() -> tuple[list[Row], float]:
    from cdr_design.simulation.simulator import simulate

    kw = _problem(10_000, 20.0, 201)
    res = simulate(**kw)
    ours = best_of(lambda: simulate(**kw), 3)
    t0 = time.perf_counter()
    exact = _expm_multiply(kw)
    t_em = time.perf_counter() - t0
    t0 = time.perf_counter()
    rk = _rk45(kw)
    t_rk = time.perf_counter() - t0
    t0 = time.perf_counter()
    rk_tight = _rk45(kw, *RK45_TIGHT)
    t_tight = time.perf_counter() - t0
    err_ours, err_rk = _relative(_states(res), exact), _relative(rk, exact)
    err_tight = _relative(rk_tight, exact)
    work = f"10,000 YF-22 followers, 20 s, 201 samples, c = {kw['c']:.3g}"
    note = f"ours best of 3 ({res.method.split(',')[0]}); max error vs expm_multiply {err_ours:.1e} relative"
    rows = [Row("simulate", work, ours, "expm_multiply, assembled sparse (1 run)", t_em,
                "< 3 s and >= 4x", ours < 3.0 and t_em / ours >= 4.0, note),
            Row("simulate", work, ours, f"solve_ivp RK45 rtol {RK45_RTOL:g}, assembled sparse (1 run)", t_rk,
                ">= 10x", t_rk / ours >= 10.0, f"RK45's error vs expm_multiply {err_rk:.1e} relative"),
            Row("simulate", work, ours, f"solve_ivp RK45 rtol {RK45_TIGHT[0]:g}, assembled sparse (1 run)", t_tight,
                ">= 10x", t_tight / ours >= 10.0, f"RK45's error vs expm_multiply {err_tight:.1e} relative")]
    return rows, ours


def stiff() -> list[Row]:
    from cdr_design.simulation.simulator import simulate

    kw = _problem(1000, 40.0, 401, coupling="lemma3")
    t0 = time.perf_counter()
    res = simulate(**kw)
    ours = time.perf_counter() - t0
    import cdr_design.simulation.integrators as ig

    # the previous default's settings (BDF is now a fallback, at rtol 1e-11)
    saved = ig.BDF_RTOL, ig.BDF_ATOL_SCALE
    ig.BDF_RTOL, ig.BDF_ATOL_SCALE = 1e-8, 1e-12
    try:
        t0 = time.perf_counter()
        simulate(**kw, method="bdf")
        previous = time.perf_counter() - t0
    finally:
        ig.BDF_RTOL, ig.BDF_ATOL_SCALE = saved
    return [Row("simulate", f"1,000 followers, 40 s, 401 samples, c = {kw['c']:.4g} (Lemma 3, stiff)", ours,
                "previous default: solve_ivp BDF rtol 1e-8, sparse Jacobian (1 run)", previous, "< 10 s", ours < 10.0,
                f"route {res.method.split(',')[0]} (1 run)")]


_BIG = """
import json, resource, sys, time
sys.path.insert(0, {root!r}); sys.path.insert(0, {bench!r})
from simulate import _problem
from cdr_design.simulation.simulator import simulate
kw = _problem(100_000, 20.0, 101)
t0 = time.perf_counter()
res = simulate(**kw)
res.disagreement; res.observer_error
seconds = time.perf_counter() - t0
print(json.dumps({{"seconds": seconds, "rss": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024,
                  "method": res.method}}))
"""


def hundred_thousand(ten_k_seconds: float) -> list[Row]:
    code = _BIG.format(root=str(ROOT), bench=str(ROOT / "bench"))
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True)
    got = json.loads(out.stdout.strip().splitlines()[-1])
    gb = got["rss"] / 1e9
    return [Row("simulate", "100,000 followers, 20 s, 101 samples, c = 1.1", got["seconds"],
                "10 x the 10,000-follower run, per sample (linear in N)", 10 * ten_k_seconds * 100 / 200,
                "< 60 s, < 2 GB", got["seconds"] < 60.0 and gb < 2.0,
                f"peak RSS {gb:.2f} GB (design included), 1 run; {got['method'].split(',')[0]}; "
                "seconds include the disagreement and observer-error series")]


def rows() -> list[Row]:
    first, ten_k = ten_thousand()
    return first + stiff() + hundred_thousand(ten_k)


def main() -> None:
    import os

    print(f"simulate bench on {os.cpu_count()} cores")
    for r in rows():
        met = "" if r.met is None else ("met" if r.met else "NOT met")
        print(f"{r.workload}: {r.seconds:.2f} s; baseline {r.baseline}: {r.baseline_seconds:.2f} s; "
              f"speedup {r.speedup:.1f}x; target {r.target} {met}; {r.note}")


if __name__ == "__main__":
    main()
