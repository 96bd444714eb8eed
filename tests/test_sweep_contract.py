"""``cdr-sweep`` against its contract (the README's study contract) and the project's
standards.  A test marked ``xfail(strict=True)`` pins a defect found in review: it asserts
the right behaviour, fails today, and turns into an error (XPASS) once fixed, so that
its mark is removed with the fix.  The unmarked tests pin right behaviour that the
sweep's own tests do not reach (the terminal's progress line, the parquet types, the
route columns, the order of ``vary``).

Two real ``cdr-sweep`` runs in all (one on a pseudo-terminal, one rerun that starts no
cluster); the rest is in-process, without Dask.
"""

from __future__ import annotations

import csv
import json
import os
import pty
import re
import socket
import subprocess
import sys
import threading
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from cdr_design.errors import SpecError
from cdr_design.pipeline import design
from cdr_design.spec import load_spec, parse_spec
from cdr_design.sweep.columns import MEASURED
from cdr_design.sweep.points import expand, resolve
from cdr_design.sweep.store import columns_of, read_rows
from cdr_design.sweep.study import load_study
from cdr_design.sweep.worker import run_point
from conftest import CONFIGS, SWEEP


#: 12 points: two sizes x three seeds x two routes, leader-follower (the paper's YF-22).
SMALL = """\
base: yf22.yaml
vary:
  graph:
    family: formation
    agents: [5, 8]
    seeds: [0, 1, 2]
  design.coupling: [lemma3, spectral]
measure: [design, certificates]
"""


def write(folder: Path, text: str, name: str = "study.yaml", base: str = "yf22.yaml") -> Path:
    (folder / base).write_text((CONFIGS / base).read_text())
    path = folder / name
    path.write_text(text)
    return path


def run(study, point) -> dict:
    return run_point({"document": resolve(study, point), "measures": [m.value for m in study.measures],
                      "source": "review"})


# ------------------------------------------------------------------ the study's points (no Dask)


def test_vary_is_nested_in_file_order_when_a_path_comes_before_the_graph(tmp_path):
    """"the cartesian product of these, in order": the first entry varies slowest,
    whether or not it is the graph."""
    path = write(tmp_path, "base: yf22.yaml\nvary:\n  design.coupling: [lemma3, spectral]\n"
                           "  graph: {family: path, agents: [3, 4, 6]}\n")
    points = expand(load_study(path))
    got = [(dict(p.values)["design.coupling"], dict(p.values)["graph.agents"]) for p in points]
    assert got == [("lemma3", 3), ("lemma3", 4), ("lemma3", 6), ("spectral", 3), ("spectral", 4),
                   ("spectral", 6)]


@pytest.mark.parametrize("graph", [
    "{family: ring, agents: [5]}",
    "{family: small_world, agents: [6], k: 2, beta: 0.2, seeds: [0]}",
    "{family: erdos_renyi, agents: [5], p: 1.0, seeds: [0], undirected: true}",
])
def test_a_generated_leader_follower_graph_has_the_leader_as_a_root(tmp_path, graph):
    """Either the study is refused naming vary.graph (exit 2, before anything runs), or
    the resolved spec makes agent 1 a root (no edge into it) and the point is designed."""
    path = write(tmp_path, f"base: yf22.yaml\nvary:\n  graph: {graph}\n")
    try:
        study = load_study(path)
        points = expand(study)
    except SpecError as exc:
        assert exc.field.startswith("vary.graph"), str(exc)
        return
    for p in points:
        doc = resolve(study, p)
        assert doc["design"]["leader"] == 1
        into_leader = [e for e in doc["graph"]["edges"] if e[1] == 1]
        assert into_leader == [], into_leader
        row = run(study, p)
        assert row["outcome"] == "ok", row["message"]


def test_a_points_key_does_not_depend_on_how_a_number_is_written(tmp_path):
    a = expand(load_study(write(tmp_path, "base: yf22.yaml\nvary:\n  design.c: [10, 20]\n", "a.yaml")))
    b = expand(load_study(write(tmp_path, "base: yf22.yaml\nvary:\n  design.c: [10.0, 20.0]\n", "b.yaml")))
    sa = [parse_spec(resolve(load_study(tmp_path / "a.yaml"), p)).design for p in a]
    sb = [parse_spec(resolve(load_study(tmp_path / "b.yaml"), p)).design for p in b]
    assert sa == sb  # the same specs to the parser...
    assert [p.key for p in a] == [p.key for p in b]  # ...so the same points


def test_a_refused_run_writes_no_emitted_specs(tmp_path):
    from cdr_design.cli.sweep import app

    path = write(tmp_path, "base: yf22.yaml\nvary:\n  design.c: [10, 20]\n")
    result = CliRunner().invoke(app, [str(path), "-o", str(tmp_path / "r"), "--workers", "0",
                                      "--emit-specs", str(tmp_path / "specs")])
    assert result.exit_code == 2, result.output
    assert "--workers" in result.output
    assert not (tmp_path / "r").exists()
    assert not (tmp_path / "specs").exists() or not any((tmp_path / "specs").iterdir())


def _rows_of(config: str, text: str, tmp_path: Path) -> list[tuple[dict, dict]]:
    study = load_study(write(tmp_path, text, base=config))
    out = []
    for p in expand(study):
        out.append((run(study, p), design(parse_spec(resolve(study, p)))))
    return out


@pytest.mark.numerics
def test_c_min_of_every_route_is_the_design_reports_row(tmp_path):
    """c_min_lemma3 is cdr-design's chosen Lemma 3 recipe (not the least of the
    recipes, and not the invalid paper recipe on the counterexample), Theorem 4's
    1/alpha in leaderless mode; c_min is the chosen route's column.  The sweep and
    design() run the same code on the same spec, so they agree far below rel 1e-9
    (only BLAS scheduling could differ)."""
    cases = [("lemma3_counterexample.yaml", "Lemma 3, transpose recipe"), ("yf22.yaml", "Lemma 3, paper recipe"),
             ("yf22_leaderless.yaml", "Theorem 4: 1 / alpha")]
    for config, label in cases:
        text = f"base: {config}\nvary:\n  design.coupling: [lemma3, spectral]\n"
        for row, d in _rows_of(config, text, tmp_path):
            assert row["outcome"] == "ok", (config, row["message"])
            want = {b.route.value: b for b in d.conservatism.rows if b.note == "chosen recipe"}
            lemma3 = want.get("lemma3") or next(b for b in d.conservatism.rows if b.route.value == "lemma3")
            assert lemma3.label.startswith(label), (config, lemma3.label)
            assert row["c_min_lemma3"] == pytest.approx(lemma3.c_min, rel=1e-9)
            assert row["c_min"] == pytest.approx(row[f"c_min_{row['route']}"], rel=0) and row["route"] == d.route.value
            assert row["c_min"] == pytest.approx(d.c_min, rel=1e-9)


@pytest.mark.numerics
def test_an_infeasible_point_still_records_the_c_min_of_every_route(tmp_path):
    text = ("base: yf22.yaml\nvary:\n  graph: {family: formation, agents: [8], seeds: [4]}\n"
            "  design.coupling: [lemma3]\n  design.c: [10, auto]\n")
    study = load_study(write(tmp_path, text))
    fixed, auto = (run(study, p) for p in expand(study))
    assert auto["outcome"] == "ok" and auto["c_min_lemma3"] > 10  # so c = 10 is below Lemma 3's c_min
    assert fixed["outcome"] == "infeasible" and "c_min" in fixed["message"]
    # the same graph and route: c_min does not depend on c (same code, same inputs: rel 1e-9)
    for column in ("c_min", "c_min_lemma3", "c_min_spectral"):
        assert fixed[column] == pytest.approx(auto[column], rel=1e-9), column


# ------------------------------------------------------------------ one real run on a terminal


def _hold_port(port: int):
    """Bind ``port`` (every interface) so that Dask's default HTTP port is taken, as it
    is whenever another cluster runs on the machine; None if someone already holds it."""
    s = socket.socket()
    try:
        s.bind(("", port))
        s.listen(1)
    except OSError:
        s.close()
        return None
    return s


@pytest.fixture(scope="module")
def terminal_run(tmp_path_factory):
    """``cdr-sweep`` of :data:`SMALL` with stderr on a pseudo-terminal, port 8787 taken;
    then a rerun (every point reused).  Yields (folder, terminal text, stdout, rerun, first study.json)."""
    folder = tmp_path_factory.mktemp("terminal")
    path = write(folder, SMALL)
    master, slave = pty.openpty()
    held = _hold_port(8787)
    chunks: list[bytes] = []

    def pump():
        while True:
            try:
                data = os.read(master, 4096)
            except OSError:  # EIO: the terminal's last writer is gone
                return
            if not data:
                return
            chunks.append(data)

    try:
        proc = subprocess.Popen(SWEEP + [str(path), "-o", str(folder / "r"), "--workers", "2"],
                                stdout=subprocess.PIPE, stderr=slave, stdin=subprocess.DEVNULL, text=True)
        os.close(slave)
        reader = threading.Thread(target=pump, daemon=True)
        reader.start()
        stdout, _ = proc.communicate(timeout=300)
        reader.join(timeout=30)
    finally:
        os.close(master)
        if held is not None:
            held.close()
    terminal = b"".join(chunks).decode("utf-8", errors="replace")
    assert proc.returncode == 0, stdout + terminal
    first = json.loads((folder / "r" / "study.json").read_text())
    rerun = subprocess.run(SWEEP + [str(path), "-o", str(folder / "r"), "-q"], capture_output=True, text=True,
                           timeout=300)
    assert rerun.returncode == 0, rerun.stdout + rerun.stderr
    return folder, terminal, stdout, rerun, first


def test_the_progress_line_on_a_terminal_shows_done_failed_rate_and_eta(terminal_run):
    _, terminal, stdout, _, _ = terminal_run
    lines = re.findall(r"cdr-sweep: (\d+)/12 points, (\d+) failed, ([0-9.e+-]+)/s, ETA (-|[0-9hms]+), "
                       r"(\d+) workers", terminal)
    assert lines, terminal
    done = [int(d) for d, *_ in lines]
    assert done == sorted(done) and done[-1] <= 12
    assert all(int(f) <= int(d) for d, f, *_ in lines)
    assert any(eta != "-" and float(rate) > 0 for _, _, rate, eta, _ in lines), lines
    assert "12 points, 0 reused, 12 run" in stdout


def test_the_local_cluster_prints_no_warning_when_port_8787_is_taken(terminal_run):
    _, terminal, _, _, _ = terminal_run
    assert "UserWarning" not in terminal and "8787" not in terminal, terminal


def test_parquet_columns_are_typed_and_equal_the_csv(terminal_run):
    import pyarrow as pa
    import pyarrow.parquet as pq

    folder, *_ = terminal_run
    table = pq.read_table(folder / "r" / "points.parquet")
    columns = columns_of(("graph.family", "graph.agents", "graph.seed", "design.coupling"))
    assert tuple(table.column_names) == columns
    kinds = {name: table.schema.field(name).type for name in columns}
    assert kinds["graph.agents"] == kinds["graph.seed"] == kinds["N"] == kinds["edges"] == pa.int64()
    for name, kind in MEASURED:
        assert kinds[name] == {float: pa.float64(), int: pa.int64(), str: pa.string()}[kind], name
    # the CSV holds each float as its shortest round-trip repr: the same doubles, bit for bit
    assert table.to_pylist() == read_rows(folder / "r" / "points.csv", columns)


def test_every_ok_row_has_its_routes_c_min_in_c_min(terminal_run):
    folder, *_ = terminal_run
    with open(folder / "r" / "points.csv", newline="") as fh:
        table = list(csv.DictReader(fh))
    assert len(table) == 12
    ok = [r for r in table if r["outcome"] == "ok"]
    assert len(ok) >= 8
    for r in ok:  # one value copied to two cells: the same text
        assert r["route"] == r["design.coupling"] and r["c_min"] == r[f"c_min_{r['route']}"], r


def test_a_full_reuse_rerun_keeps_the_record_of_the_run_that_computed_the_points(terminal_run):
    folder, _, _, rerun, first = terminal_run
    assert "12 reused, 0 run" in rerun.stdout
    after = json.loads((folder / "r" / "study.json").read_text())
    assert first["cluster"]["kind"] == "local" and first["cluster"]["workers"] == 2
    # kept as it was, or with the runs' history: either way still in the record
    assert json.dumps(first["cluster"], sort_keys=True) in json.dumps(after, sort_keys=True)
