"""make bench, observer area: the observer design as the order k = n + s grows (issue 9, part 2).

Problems: ``order_doc(k)``, n = k - 4 stable-ish states (a seeded Gaussian A / sqrt(n) - 1.5 I,
as bench/workloads.py's ``order_doc``) and two oscillator modes (omega = 1, 2.5), leader-follower on
a seeded 10-agent formation.  Each row's baseline is measured in the same run: the
previous method on the same problem (the LMI with Clarabel, or the SDP the Riccati route
replaces).  ``python bench/observer.py`` prints the rows; ``--sdp`` also prints the SDP
formulation table (k, formulation, solver, seconds, lambda_max(M), rate) of the README.
"""

from __future__ import annotations

import contextlib
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))  # run as a script or imported by bench/bench.py: ``common`` either way

from common import Row, best_of  # noqa: E402
from workloads import formation_edges, order_system  # noqa: E402

import cdr_design.synthesis.observer_sdp as observer_module  # noqa: E402
from cdr_design.synthesis.observer import augmented  # noqa: E402
from cdr_design.synthesis.observer_sdp import lmi_observer  # noqa: E402
from cdr_design.synthesis.riccati import riccati_design  # noqa: E402
from cdr_design.pipeline import design  # noqa: E402
from cdr_design.spec import parse_spec  # noqa: E402

__all__ = ["order_doc", "rows", "observer_table", "sdp_table"]


def order_doc(k: int, N: int = 10, seed: int = 1, **design_keys) -> dict:
    """:func:`workloads.order_system` on a seeded N-agent formation (follower i receives
    from 1-3 agents of smaller index), leader 1."""
    edges = formation_edges(N, undirected=False, seed=0)
    return {"name": f"order{k}", "system": order_system(k, seed),
            "graph": {"agents": N, "edges": [list(e) for e in edges]},
            "design": {"mode": "leader-follower", "leader": 1, **design_keys}}


@contextlib.contextmanager
def clarabel_only():
    """The previous SDP solver at every order (the baseline of the SCS rows)."""
    saved = observer_module.CLARABEL_MAX_ORDER
    observer_module.CLARABEL_MAX_ORDER = 10 ** 9
    try:
        yield
    finally:
        observer_module.CLARABEL_MAX_ORDER = saved


def _cli_seconds(doc: dict) -> float:
    """``cdr-design spec.yaml -o gains.json --quiet`` in a fresh process (imports included)."""
    exe = Path(sys.executable).with_name("cdr-design")
    with tempfile.TemporaryDirectory() as folder:
        spec, out = Path(folder) / "spec.yaml", Path(folder) / "gains.json"
        spec.write_text(yaml.safe_dump(doc, default_flow_style=None))
        t0 = time.perf_counter()
        subprocess.run([str(exe), str(spec), "-o", str(out), "--quiet"], check=True, capture_output=True)
        return time.perf_counter() - t0


def rows() -> list[Row]:
    """The observer rows of ``make bench`` (about a minute on this 2-core machine)."""
    out: list[Row] = []
    design(parse_spec(order_doc(8)))  # warm up: imports, first solver calls
    s96 = parse_spec(order_doc(96))
    d96 = design(s96)
    t = best_of(lambda: design(s96), 3)
    s96_lmi = parse_spec(order_doc(96, observer="lmi"))
    base = best_of(lambda: design(s96_lmi), 1)
    ob = d96.observer
    out.append(Row("observer", "design(), k = 96, 10 agents, auto (Riccati route)", t,
                   "design.observer lmi (SCS)", base, "< 2 s", t < 2.0,
                   f"best of 3 (baseline 1); rate {ob.rate:.3g}, cond(Q) {ob.cond:.3g}, "
                   f"lambda_max(M) {ob.lmi_max_eig:.3g}; Clarabel's LMI at k = 96: minutes (not run)"))
    t = _cli_seconds(order_doc(96))
    base = _cli_seconds(yaml.safe_load((ROOT / "configs" / "yf22.yaml").read_text()))
    out.append(Row("observer", "cdr-design YAML -> gains.json, k = 96", t, "the same on configs/yf22.yaml (k = 6)",
                   base, "< 2 s", t < 2.0, "one fresh process each (imports included); the exact self-proof "
                   "is skipped above order 24"))
    s48g = parse_spec(order_doc(48, gain_bound=20))
    t = best_of(lambda: design(s48g), 1)
    with clarabel_only():
        base = best_of(lambda: design(s48g), 1)
    out.append(Row("observer", "design(), k = 48, gain_bound 20 (LMI, SCS)", t, "the same with Clarabel", base,
                   "< 30 s", t < 30.0, "one run each"))
    yf = parse_spec(yaml.safe_load((ROOT / "configs" / "yf22.yaml").read_text()))
    t = best_of(lambda: design(yf), 3)
    out.append(Row("observer", "design(), the paper's example (LMI, Clarabel)", t, "itself", t, "route lmi",
                   design(yf).observer.method == "lmi", "best of 3"))
    return out


def observer_table(orders=(24, 48, 96)) -> list[dict]:
    """The observer alone at each order: the Riccati route against the LMI (SCS above k = 24)."""
    table = []
    for k in orders:
        spec = parse_spec(order_doc(k))
        A_H, H = augmented(spec.system.A, spec.system.D, spec.system.S)
        for route, fn in (("riccati", lambda: riccati_design(A_H, H)), ("lmi", lambda: lmi_observer(A_H, H))):
            ob = fn()
            sec = best_of(fn, 3 if route == "riccati" else 1)
            table.append({"k": k, "route": route, "solver": ob.solver, "seconds": sec, "lambda_max_M": ob.lmi_max_eig,
                          "rate": ob.rate, "cond_Q": ob.cond, "norm_G": ob.norm_G})
    return table


def sdp_table(orders=(24, 48)) -> list[dict]:
    """The margin SDP's formulations and solvers (one run each; Clarabel at k = 96 takes minutes)."""
    import cvxpy as cp

    from cdr_design.synthesis.observer import certify as _certify

    table = []
    for k in orders:
        spec = parse_spec(order_doc(k))
        A_H, H = augmented(spec.system.A, spec.system.D, spec.system.S)
        eye = np.eye(k)
        for form in ("3 blocks (mu I <= Q <= I)", "2 blocks (Q bounds merged)", "2 blocks (trace Q = k)"):
            for solver, opts in (("CLARABEL", {}), ("SCS", {"eps_abs": 1e-6, "eps_rel": 1e-6})):
                Q = cp.Variable((k, k), symmetric=True)
                mu = cp.Variable()
                M = Q @ A_H + A_H.T @ Q - 2.0 * H.T @ H
                lmi = (M + M.T) / 2 << -mu * eye
                if form.startswith("3"):
                    cons = [Q >> mu * eye, Q << eye, lmi]
                elif "merged" in form:
                    Z = np.zeros((k, k))
                    cons = [cp.bmat([[Q - mu * eye, Z], [Z, eye - Q]]) >> 0, lmi]
                else:
                    cons = [Q >> mu * eye, cp.trace(Q) == k, lmi]
                prob = cp.Problem(cp.Maximize(mu), cons)
                t0 = time.perf_counter()
                prob.solve(solver=solver, **opts)
                sec = time.perf_counter() - t0
                ob = _certify(np.asarray(Q.value), A_H, H, "lmi", solver, str(prob.status), float(mu.value))
                table.append({"k": k, "formulation": form, "solver": solver, "seconds": sec,
                              "lambda_max_M": ob.lmi_max_eig, "rate": ob.rate})
    return table


def main() -> None:
    print(f"{'workload':<52} {'seconds':>8} {'baseline':<36} {'seconds':>8} {'speedup':>8}  target")
    for r in rows():
        met = "" if r.met is None else (" met" if r.met else " MISSED")
        print(f"{r.workload:<52} {r.seconds:>8.2f} {r.baseline:<36} {r.baseline_seconds:>8.2f} {r.speedup:>8.1f}  "
              f"{r.target}{met}  ({r.note})")
    print()
    print(f"{'k':>3} {'route':<8} {'solver':<26} {'seconds':>8} {'lmax(M)':>10} {'rate':>8} {'cond(Q)':>8} {'||G||':>7}")
    for r in observer_table():
        print(f"{r['k']:>3} {r['route']:<8} {r['solver']:<26} {r['seconds']:>8.3f} {r['lambda_max_M']:>10.4g} "
              f"{r['rate']:>8.4g} {r['cond_Q']:>8.3g} {r['norm_G']:>7.3g}")
    if "--sdp" in sys.argv:
        print()
        print(f"{'k':>3} {'formulation':<28} {'solver':<9} {'seconds':>8} {'lmax(M)':>12} {'rate':>10}")
        for r in sdp_table():
            print(f"{r['k']:>3} {r['formulation']:<28} {r['solver']:<9} {r['seconds']:>8.2f} "
                  f"{r['lambda_max_M']:>12.8g} {r['rate']:>10.6g}")


if __name__ == "__main__":
    main()
