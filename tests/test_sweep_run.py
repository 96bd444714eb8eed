"""cdr-sweep end to end on Dask: a LocalCluster, a real scheduler with two ``dask worker``
processes, a worker killed mid-study, a sweep killed mid-study, and reruns.

Each run is the real console command in its own process (the cluster's processes are
its children), so exit codes and output are what a user sees.
"""

from __future__ import annotations

import csv
import json
import math
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from cdr_design.pipeline import design
from cdr_design.spec import load_spec
from cdr_design.sweep.columns import MEASURED, PointOutcome
from conftest import CONFIGS, SWEEP

BIN = Path(sys.executable).parent

GROWTH = """\
base: yf22.yaml
vary:
  graph:
    family: formation
    agents: [5, 8, 12]
    seeds: {from: 0, to: 4}
  design.coupling: [lemma3, spectral]
measure: [design, certificates]
"""

#: 200 points of a few hundredths of a second each: long enough to kill a worker in the middle.
LONG = """\
base: yf22.yaml
vary:
  graph:
    family: formation
    agents: [5, 8]
    seeds: {from: 0, to: 49}
  design.coupling: [lemma3, spectral]
measure: [design, certificates]
"""


def sweep(*args, check_exit: int | None = 0, timeout: float = 300) -> subprocess.CompletedProcess:
    proc = subprocess.run(SWEEP + [str(a) for a in args], capture_output=True, text=True, timeout=timeout)
    if check_exit is not None:
        assert proc.returncode == check_exit, proc.stdout + proc.stderr
    return proc


def rows(folder: Path) -> list[dict]:
    with open(folder / "points.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def study_file(folder: Path, text: str, name: str) -> Path:
    (folder / "yf22.yaml").write_text((CONFIGS / "yf22.yaml").read_text())
    path = folder / name
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def growth(tmp_path_factory):
    """The 3 sizes x 5 seeds x 2 routes study on a 2-worker LocalCluster, with --emit-specs."""
    folder = tmp_path_factory.mktemp("growth")
    path = study_file(folder, GROWTH, "growth.yaml")
    proc = sweep(path, "-o", folder / "results", "--workers", 2, "--emit-specs", folder / "specs")
    return folder, path, proc


def test_thirty_rows_whose_c_min_is_what_cdr_design_gives(growth):
    folder, _, proc = growth
    table = rows(folder / "results")
    assert len(table) == 30 and len({r["key"] for r in table}) == 30
    assert {r["outcome"] for r in table} <= {PointOutcome.OK.value, PointOutcome.INFEASIBLE.value}
    checked = 0
    for r in table:
        spec = load_spec(folder / "specs" / f"{r['key']}.yaml")
        assert spec.graph.N == int(r["graph.agents"]) == int(r["N"])
        if r["outcome"] != "ok":
            continue
        d = design(spec)
        # the same code on the same inputs: equal but for BLAS scheduling, far below 1e-9
        assert float(r["c_min"]) == pytest.approx(d.c_min, rel=1e-9), r
        assert r["route"] == d.route.value == r["design.coupling"]
        checked += 1
    assert checked >= 20


def test_the_cdr_design_command_agrees_on_emitted_specs(growth, tmp_path):
    folder, _, _ = growth
    table = [r for r in rows(folder / "results") if r["outcome"] == "ok"]
    for r in (table[0], table[-1]):
        out = tmp_path / f"{r['key']}.json"
        proc = subprocess.run([str(BIN / "cdr-design"), str(folder / "specs" / f"{r['key']}.yaml"), "-o", str(out),
                               "-q", "--no-exact"], capture_output=True, text=True, timeout=120)
        assert proc.returncode == 0, proc.stderr
        assert json.loads(out.read_text())["margins"]["c_min"] == pytest.approx(float(r["c_min"]), rel=1e-9)


def test_points_run_in_long_lived_worker_processes(growth):
    folder, _, _ = growth
    pids = {r["worker"].split("pid ")[1].rstrip(")") for r in rows(folder / "results")}
    assert 1 <= len(pids) <= 2  # two workers, each importing cvxpy once for its 15 points


def test_results_folder_has_the_record_and_plots(growth):
    folder, path, proc = growth
    res = folder / "results"
    info = json.loads((res / "study.json").read_text())
    assert info["points"] == 30 and info["counts"] == {k: v for k, v in info["counts"].items() if v}
    assert info["cluster"]["kind"] == "local" and info["cluster"]["workers"] == 2
    assert info["versions"]["cvxpy"] and info["study"]["vary"]["design.coupling"] == ["lemma3", "spectral"]
    assert sum(info["counts"].values()) == 30
    for name in ("c_min_vs_N.png", "decay_rate.png"):
        assert (res / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not (res / "contingency.png").exists()
    import pyarrow.parquet as pq

    table = pq.read_table(res / "points.parquet")
    assert table.num_rows == 30
    csv_c_min = [float(r["c_min"]) if r["c_min"] else None for r in rows(res)]
    assert table.column("c_min").to_pylist() == csv_c_min
    assert "median c_min" in proc.stdout and "ok" in proc.stdout


def test_a_rerun_reuses_every_point(growth):
    folder, path, _ = growth
    before = (folder / "results" / "points.csv").read_text()
    proc = sweep(path, "-o", folder / "results")
    assert "30 reused, 0 run" in proc.stdout, proc.stdout + proc.stderr
    assert (folder / "results" / "points.csv").read_text() == before


def test_another_study_is_not_mixed_into_a_results_folder(growth, tmp_path):
    folder, _, _ = growth
    other = study_file(tmp_path, GROWTH.replace("[5, 8, 12]", "[5, 8]"), "other.yaml")
    proc = sweep(other, "-o", folder / "results", check_exit=2)
    assert proc.stderr.startswith("cdr-sweep: error: -o:") and "another study" in proc.stderr


def test_each_edge_on_the_papers_graph_fails_assumption_6_exactly_on_the_bridges(tmp_path):
    path = study_file(tmp_path, "base: yf22.yaml\nvary:\n  failures: each_edge\n", "edges.yaml")
    sweep(path, "-o", tmp_path / "r", "--workers", 1)
    table = rows(tmp_path / "r")
    edges = [(1, 2), (3, 2), (5, 3), (2, 4), (4, 5)]
    assert sorted(r["failures.removed"] for r in table) == sorted(f"{a}->{b}" for a, b in edges)

    def unreachable_without(cut):  # BFS from the leader, agent 1
        seen, todo = {1}, [1]
        while todo:
            a = todo.pop()
            for s, r in edges:
                if s == a and (s, r) != cut and r not in seen:
                    seen.add(r)
                    todo.append(r)
        return len(seen) < 5

    for r in table:
        a, b = map(int, r["failures.removed"].split("->"))
        breaks = unreachable_without((a, b))
        assert (r["outcome"] == "assumption" and r["assumption"] == "6") == breaks, r
        assert breaks or r["outcome"] == "ok"
    assert (tmp_path / "r" / "contingency.png").exists()


def test_without_dask_cdr_sweep_exits_2_with_the_install_command(tmp_path):
    path = study_file(tmp_path, "base: yf22.yaml\nvary:\n  design.c: [10, 20]\n", "s.yaml")
    code = ("import sys; sys.modules['distributed'] = None; from cdr_design.cli.sweep import main; "
            "sys.argv[0] = 'cdr-sweep'; main()")
    proc = subprocess.run([sys.executable, "-c", code, str(path), "-o", str(tmp_path / "r")], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert "pip install -e '.[sweep]'" in proc.stderr and not (tmp_path / "r").exists()


# ------------------------------------------------------------------ a real scheduler


def _start(args, log: Path) -> subprocess.Popen:
    return subprocess.Popen(args, stdout=open(log, "w"), stderr=subprocess.STDOUT, start_new_session=True)


def _kill(proc: subprocess.Popen) -> None:
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait(timeout=30)


@pytest.fixture(scope="module")
def scheduler(tmp_path_factory):
    """``dask scheduler`` and two ``dask worker`` processes: yields (address, workers)."""
    from distributed import Client

    folder = tmp_path_factory.mktemp("cluster")
    file = folder / "scheduler.json"
    dask = str(BIN / "dask")
    sched = _start([dask, "scheduler", "--scheduler-file", str(file), "--port", "0", "--dashboard-address",
                    "127.0.0.1:0", "--host", "127.0.0.1"], folder / "scheduler.log")
    workers = []
    try:
        deadline = time.monotonic() + 60
        while not file.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        for k in range(2):
            workers.append(_start([dask, "worker", "--scheduler-file", str(file), "--nthreads", "1",
                                   "--nworkers", "1", "--no-dashboard", "--name", f"w{k}"], folder / f"w{k}.log"))
        with Client(scheduler_file=str(file), timeout=60) as client:
            client.wait_for_workers(2, timeout=120)
            address = client.scheduler.address
        yield address, workers
    finally:
        for proc in workers + [sched]:
            _kill(proc)


def _comparable(row: dict) -> dict:
    return {k: v for k, v in row.items() if k not in ("seconds", "worker")}


def test_a_real_scheduler_gives_the_same_table_as_the_local_cluster(growth, scheduler, tmp_path):
    folder, path, _ = growth
    address, _ = scheduler
    proc = sweep(path, "-o", tmp_path / "remote", "--scheduler", address)
    assert "running on the scheduler at" in proc.stderr
    assert re.search(r"dashboard: http://127\.0\.0\.1:\d+/status", proc.stderr), proc.stderr
    local = {r["key"]: _comparable(r) for r in rows(folder / "results")}
    remote = {r["key"]: _comparable(r) for r in rows(tmp_path / "remote")}
    assert local.keys() == remote.keys() and len(local) == 30
    for key, a in local.items():
        b = remote[key]
        assert a.keys() == b.keys()
        for col in a:
            try:
                x, y = float(a[col]), float(b[col])
            except ValueError:
                assert a[col] == b[col], (key, col)
                continue
            assert math.isclose(x, y, rel_tol=1e-9, abs_tol=1e-300), (key, col, x, y)
    assert {r["worker"].split(" ")[0] for r in rows(tmp_path / "remote")} <= {"w0", "w1"}


def test_killing_a_worker_mid_study_loses_no_point(scheduler, tmp_path):
    address, workers = scheduler
    path = study_file(tmp_path, LONG, "long.yaml")
    out = tmp_path / "r"
    run = subprocess.Popen(SWEEP + [str(path), "-o", str(out), "--scheduler", address], stdout=subprocess.PIPE,
                           stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline:
        if (out / "points.csv").exists() and len(rows(out)) >= 20:
            break
        time.sleep(0.05)
    assert run.poll() is None, "the study finished before a worker could be killed"
    _kill(workers[1])  # the nanny and its worker, with SIGKILL: the worker is gone for good
    stdout, stderr = run.communicate(timeout=300)
    lost = [r["message"] for r in rows(out) if r["outcome"] == "lost"]
    assert run.returncode == 0 and not lost, f"{lost}\n{stdout}{stderr}"
    table = rows(out)
    assert len(table) == 200 and {r["outcome"] for r in table} <= {"ok", "infeasible"}
    assert "workers lost during the run: 1" in stdout
    distinct = len({r["key"] for r in table})  # two seeds can draw the same 5-agent formation
    assert f"200 points, 0 reused, {distinct} run" in stdout


def test_a_killed_sweep_keeps_its_finished_points_and_a_rerun_goes_on(tmp_path):
    path = study_file(tmp_path, LONG, "long.yaml")
    out = tmp_path / "r"
    run = subprocess.Popen(SWEEP + [str(path), "-o", str(out), "--workers", "2"], stdout=subprocess.DEVNULL,
                           stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and not ((out / "points.csv").exists() and len(rows(out)) >= 30):
        time.sleep(0.05)
    assert run.poll() is None, "the study finished before it could be killed"
    _kill(run)  # the sweep and its local cluster, with SIGKILL
    kept = rows(out)
    assert 30 <= len(kept) < 200 and all(r["outcome"] in ("ok", "infeasible") for r in kept)
    proc = sweep(path, "-o", out, "--workers", 2)
    table = rows(out)
    distinct, every = len({r["key"] for r in kept}), len({r["key"] for r in table})
    assert f"{distinct} reused, {every - distinct} run" in proc.stdout, proc.stdout
    assert len(table) == 200 and {r["key"] for r in kept} <= {r["key"] for r in table}
    old = {r["key"]: r for r in kept}
    measured = [name for name, _ in MEASURED]
    for r in table:  # reused as recorded (a key's rows differ only in seeds that drew the same graph)
        if r["key"] in old:
            assert [r[c] for c in measured] == [old[r["key"]][c] for c in measured]


def test_ctrl_c_at_a_terminal_interrupts_the_sweep_without_worker_tracebacks(tmp_path):
    """A terminal's Ctrl-C reaches the whole process group, the cluster's workers too."""
    path = study_file(tmp_path, LONG, "long.yaml")
    out = tmp_path / "r"
    run = subprocess.Popen(SWEEP + [str(path), "-o", str(out), "--workers", "2", "-q"], stdout=subprocess.PIPE,
                           stderr=subprocess.PIPE, text=True, start_new_session=True)
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and not ((out / "points.csv").exists() and len(rows(out)) >= 10):
        time.sleep(0.05)
    assert run.poll() is None, "the study finished before it could be interrupted"
    os.killpg(run.pid, signal.SIGINT)
    _, stderr = run.communicate(timeout=120)
    assert run.returncode == 130, stderr
    assert "Traceback" not in stderr and "KeyboardInterrupt" not in stderr, stderr
    assert stderr.strip().endswith("a rerun goes on from them") and len(rows(out)) >= 10
