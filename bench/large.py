"""Large specs end to end (issue 9, part 3), and BLAS on one thread for the small dense work.

Every row's baseline is measured in this run on the same input:

* YAML: the fast path (long numeric flow lists, and block sequences of them, read by
  json.loads) against PyYAML alone (``fast_min=None``, the reader before it), for the
  edges on one line and as ``yaml.safe_dump`` writes them;
* edges: the column-wise reading against the per-edge one (the same edges with numpy
  integers as names, which the column-wise path leaves to the per-edge loop);
* cdr-design and cdr-verify as processes on the 100,000-agent formation: the targets are
  absolute (8 s and 1 GB; 2 s); cdr-verify's baseline is the same document with its
  edges as ``[from, to, weight]`` rows, the encoding written before;
* BLAS threads: the same work under :class:`cdr_design.threads.one_blas_thread` and
  with the thread count the process started with.
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from common import Row, best_of
from workloads import spec_doc, yaml_text

ROOT = Path(__file__).resolve().parents[1]
N = 100_000


def _cli(module: str, *args: str) -> tuple[float, float, float]:
    """Seconds, peak RSS (MB) and CPU seconds (user + system) of ``python -c
    'cdr_design.cli.<module>.main()' args``, a fresh process.  Peak and CPU are GNU time's
    (%M, %U, %S) when /usr/bin/time exists: a child started from this (large) process
    would inherit its high-water mark across exec.  CPU seconds are what a quiet machine
    would take for this single-threaded work; on a loaded one the wall clock is longer."""
    code = f"import sys; from cdr_design.cli.{module} import main; sys.argv = ['cdr-{module}'] + sys.argv[1:]; main()"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    timer = ["/usr/bin/time", "-f", "%M %U %S"] if Path("/usr/bin/time").exists() else []
    t0 = time.perf_counter()
    done = subprocess.run([*timer, sys.executable, "-c", code, *args], check=True, capture_output=True,
                          env=env, text=True)
    seconds = time.perf_counter() - t0
    if timer:
        kb, user, system = done.stderr.strip().splitlines()[-1].split()
        return seconds, int(kb) / 1024, float(user) + float(system)
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return seconds, usage.ru_maxrss / 1024, float("nan")


def _yaml_rows(doc: dict, text: str) -> list[Row]:
    import yaml

    from cdr_design.spec.yamlio import load_yaml

    out = []
    block = yaml.safe_dump(doc, default_flow_style=None, sort_keys=False)  # "- [1, 2]" lines
    for style, body in (("flow edges, one line", text), ("block edges, yaml.safe_dump", block)):
        fast = best_of(lambda: load_yaml(body, "spec.yaml"), 3)
        generic = best_of(lambda: load_yaml(body, "spec.yaml", fast_min=None), 1)
        same = load_yaml(body, "spec.yaml") == load_yaml(body, "spec.yaml", fast_min=None)
        out.append(Row("large spec", f"load YAML, {N:,}-agent formation ({len(body) / 1e6:.1f} MB, {style})",
                       fast, "PyYAML alone (C parser, the reader before)", generic,
                       note=f"best of 3 (baseline 1); the same document both ways: {same}"))
    return out


def _edge_rows(doc: dict) -> list[Row]:
    import numpy as np

    from cdr_design.spec import parse_spec

    slow = dict(doc, graph={"agents": doc["graph"]["agents"],
                            "edges": [[np.int64(a), np.int64(b)] for a, b in doc["graph"]["edges"]]})
    ours = best_of(lambda: parse_spec(doc), 3)
    base = best_of(lambda: parse_spec(slow), 1)
    return [Row("large spec", f"parse spec, {len(doc['graph']['edges']):,} edges", ours,
                "per-edge checks (the reader before)", base, note="best of 3 (baseline 1); whole parse_spec")]


def _cli_rows(text: str, folder: Path) -> list[Row]:
    spec, out, rows_file = folder / "spec.yaml", folder / "gains.json", folder / "rows.json"
    spec.write_text(text)
    runs = [_cli("design", str(spec), "-o", str(out), "--quiet") for _ in range(2)]
    seconds, peak, cpu = min(runs)
    peak = max(r[1] for r in runs)
    doc = json.loads(out.read_text())
    e = doc["spec"]["graph"]["edges"]
    doc["spec"]["graph"]["edges"] = [[str(a), str(b), w] for a, b, w in zip(e["from"], e["to"], e["weight"])]
    rows_file.write_text(json.dumps(doc))
    mb = out.stat().st_size / 1e6
    design = Row("large spec", f"cdr-design YAML -> gains.json, {N:,} agents (process, --quiet)", seconds,
                 "target 8 s", 8.0, target="< 8 s and < 1 GB", met=seconds < 8 and peak < 1024,
                 note=f"best of 2; CPU {cpu:.2f} s; peak RSS {peak:.0f} MB; gains.json {mb:.1f} MB (compact graph)")
    ours, _, ours_cpu = min(_cli("verify", str(out), "--certificates-only") for _ in range(3))
    base, _, base_cpu = min(_cli("verify", str(rows_file), "--certificates-only") for _ in range(2))
    verify = Row("large spec", f"cdr-verify --certificates-only, {N:,} agents (process)", ours,
                 f"the same document with row edges ({rows_file.stat().st_size / 1e6:.1f} MB)", base,
                 target="< 2 s", met=ours < 2,
                 note=f"best of 3 (baseline best of 2); CPU {ours_cpu:.2f} s (baseline {base_cpu:.2f} s)")
    return [design, verify]


def _thread_rows() -> list[Row]:
    import numpy as np
    import scipy.linalg as sla

    from cdr_design.pipeline import design
    from cdr_design.spec import load_spec
    from cdr_design.threads import blas_threads, one_blas_thread

    threads = sorted(set(blas_threads().values())) or ["none found"]
    rng = np.random.default_rng(0)
    A = rng.standard_normal((6, 6))
    B = rng.standard_normal((6, 2))

    def riccati_loop():
        for _ in range(200):
            sla.solve_continuous_are(A, B, np.eye(6), np.eye(2))

    def one(fn):
        def run():
            with one_blas_thread():
                fn()
        return run

    out = []
    raw = design.__wrapped__  # pipeline.design without its one_blas_thread decorator
    paper = load_spec(ROOT / "configs" / "yf22.yaml")
    big = __import__("workloads").spec_for(N, "leader-follower")
    raw(paper)  # warm up: cvxpy, the first Clarabel call
    for label, fn, repeats in (("200 Riccati solves, 6 x 6", riccati_loop, 5),
                               ("design(), the paper's example", lambda: raw(paper), 5),
                               (f"design(), {N:,}-agent formation", lambda: raw(big), 2)):
        base = best_of(fn, repeats)
        ours = best_of(one(fn), repeats)
        out.append(Row("large spec", f"{label}: BLAS on one thread", ours,
                       f"BLAS threads as started ({', '.join(map(str, threads))})", base,
                       note=f"best of {repeats} each, back to back in this run (machine load moves both)"))
    return out


def rows() -> list[Row]:
    doc = spec_doc(N, "leader-follower")
    text = yaml_text(doc)
    out = _yaml_rows(doc, text) + _edge_rows(doc)
    with tempfile.TemporaryDirectory() as folder:
        out += _cli_rows(text, Path(folder))
    return out + _thread_rows()


if __name__ == "__main__":
    for row in rows():
        print(f"{row.workload:<70} {row.seconds:8.3f} s  baseline {row.baseline_seconds:8.3f} s "
              f"({row.baseline})  x{row.speedup:.2f}  {row.target} {'' if row.met is None else row.met}  {row.note}")
