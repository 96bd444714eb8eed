"""``cdr-sweep`` against hostile but realistic studies, result folders and options (found in an
adversarial review).

Each ``xfail(strict=True)`` test asserts the behaviour the issue and the README's study
contract ask for, and fails today because of a real defect (its reason says which); it
will pass, and then must lose its marker, once the defect is fixed.  The plain tests pin
behaviour that is already right and easy to break.

Refusals go through typer's CliRunner on ``cdr_design.cli.sweep.app`` (they happen before
Dask starts); runs are the real console command in a subprocess with ``--workers 1``
(three runs in all: they cost a few seconds each).
"""

from __future__ import annotations

import csv
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from cdr_design.cli.sweep import app
from cdr_design.errors import SpecError
from cdr_design.spec import parse_spec
from cdr_design.sweep import engine
from cdr_design.sweep.points import expand, resolve
from cdr_design.sweep.study import load_study
from conftest import CONFIGS, SWEEP

RUNNER = CliRunner()


def folder_with(tmp_path: Path, study: str, name: str = "study.yaml") -> Path:
    """A folder holding the shipped configs and ``study`` (base paths are relative to it)."""
    for config in Path(CONFIGS).glob("*.yaml"):
        shutil.copy(config, tmp_path / config.name)
    path = tmp_path / name
    path.write_text(study, encoding="utf-8")
    return path


def invoke(*args):
    result = RUNNER.invoke(app, [str(a) for a in args])
    return result, (result.stdout or "") + (result.stderr or "")


def sweep(*args, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run(SWEEP + [str(a) for a in args], capture_output=True, text=True, timeout=timeout)


def data_rows(path: Path) -> list[dict]:
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


# --- refusals that already work (pinned) ------------------------------------------------

@pytest.mark.parametrize("vary, field", [
    ("  graph: {family: cube, agents: 5}\n", "vary.graph.family"),
    ("  graph: {family: formation, agents: 5, seeds: {from: 3, to: 1}}\n", "vary.graph.seeds"),
    ("  graph: {family: formation, agents: 5, seeds: {from: 0, to: 1e9}}\n", "vary.graph.seeds.to"),
    ("  graph: {family: ring, agents: true}\n", "vary.graph.agents"),
    ("  graph: {family: small_world, agents: 4, k: 4}\n", "vary.graph.k"),
    ("  graph: {family: ring, agents: 5, undirected: 'yes'}\n", "vary.graph.undirected"),
    ("  failures: {random: 100}\n", "vary.failures.random"),
    ("  design.nope: [1]\n", "vary.design.nope"),
    ("  design.c: []\n", "vary.design.c"),
    ("  design.c: [10, 10.0]\n", "vary.design.c[1]"),
    ("  design.c: [10]\n  design.c: [20]\n", "vary.design.c"),
])
def test_a_bad_study_exits_2_naming_the_field_and_writes_nothing(tmp_path, vary, field):
    study = folder_with(tmp_path, "base: yf22.yaml\nvary:\n" + vary)
    result, out = invoke(study, "-o", tmp_path / "out", "--emit-specs", tmp_path / "specs")
    assert result.exit_code == 2, out
    assert f"error: {field}:" in out
    assert "Traceback" not in out
    assert not (tmp_path / "out").exists() and not (tmp_path / "specs").exists()


# --- defects ---------------------------------------------------------------------------

def test_a_number_of_agents_that_cannot_be_generated_is_refused_naming_the_field(tmp_path):
    study = folder_with(tmp_path, "base: yf22.yaml\nvary:\n  graph: {family: ring, agents: 1000000000000}\n")
    result, out = invoke(study, "-o", tmp_path / "out")
    assert result.exit_code == 2, (out, result.exception)
    assert "error: vary.graph.agents:" in out


def test_a_refused_workers_option_writes_no_emitted_specs(tmp_path):
    study = folder_with(tmp_path, "base: yf22.yaml\nvary:\n  design.c: [10, 20]\n")
    result, out = invoke(study, "-o", tmp_path / "out", "--workers", 0, "--emit-specs", tmp_path / "specs")
    assert result.exit_code == 2, out
    assert "error: --workers:" in out
    assert not (tmp_path / "specs").exists(), sorted(p.name for p in (tmp_path / "specs").iterdir())


def test_a_study_of_a_trillion_points_is_refused_before_it_is_expanded(tmp_path):
    study = folder_with(tmp_path, "base: yf22.yaml\nvary:\n"
                        "  graph: {family: formation, agents: 5, seeds: {from: 0, to: 999999}}\n"
                        "  failures: {random: 1, seeds: 1000000}\nmeasure: [design]\n")
    try:
        # a hang guard, not a timing: the refusal is a count, and today nothing is said at all
        proc = sweep(study, "-o", tmp_path / "out", "--workers", 1, timeout=10)
    except subprocess.TimeoutExpired:
        pytest.fail("cdr-sweep was still expanding the study after 10 s, without a word")
    assert proc.returncode == 2, proc.stderr
    assert "error: vary" in proc.stderr
    assert not (tmp_path / "out").exists()


def test_varying_the_mode_with_a_generated_graph_is_refused_naming_the_field(tmp_path):
    """The review found every point of such a study 'bad input' (the base's leader kept in
    leaderless points); a generated graph depends on the mode (the leader's incoming links
    are dropped, adaptive graphs are undirected), so the lead's decision: refuse it."""
    path = folder_with(tmp_path, "base: yf22.yaml\nvary:\n"
                                 "  graph: {family: star, agents: 4}\n"
                                 "  design.mode: [leaderless, leader-follower]\n")
    with pytest.raises(SpecError) as info:
        load_study(path)
    assert info.value.field == "vary.design.mode" and "one study per mode" in info.value.message


@pytest.mark.parametrize("text", ["", "- base: yf22.yaml\n"])
def test_a_study_that_is_not_a_mapping_is_described_as_a_study(tmp_path, text):
    study = folder_with(tmp_path, text)
    result, out = invoke(study, "-o", tmp_path / "out")
    assert result.exit_code == 2, out
    assert "base" in out and "vary" in out, out
    assert "system, graph, design" not in out, out


def test_a_symlinked_results_folder_is_refused_as_a_symbolic_link(tmp_path):
    study = folder_with(tmp_path, "base: yf22.yaml\nvary:\n  design.c: [10, 20]\n")
    (tmp_path / "real").mkdir()
    os.symlink(tmp_path / "real", tmp_path / "link")
    result, out = invoke(study, "-o", tmp_path / "link", "--workers", 0)
    assert result.exit_code == 2, out
    assert "error: -o:" in out
    assert "symbolic link" in out or "symlink" in out, out
    assert "is not a folder" not in out, out


def test_a_scheduler_address_with_an_impossible_port_is_refused_as_malformed(tmp_path, monkeypatch):
    monkeypatch.setattr(engine, "CONNECT_TIMEOUT", 1)  # keeps today's failure to a second
    study = folder_with(tmp_path, "base: yf22.yaml\nvary:\n  design.c: [10, 20]\n")
    result, out = invoke(study, "-o", tmp_path / "out", "--scheduler", "tcp://127.0.0.1:99999")
    assert result.exit_code == 2, out
    assert "error: --scheduler:" in out
    assert "port" in out.lower(), out  # what is wrong with the address: its port (0 .. 65535)
    assert "answered" not in out, out
    assert not (tmp_path / "out").exists()


# --- runs that already behave (pinned) ----------------------------------------------------

@pytest.mark.numerics
def test_bad_values_are_bad_input_rows_the_sweep_goes_on_and_a_changed_base_is_not_reused(tmp_path):
    """Dotted values the spec refuses are results (bad input, naming design.c), the good
    point is designed, the exit is 0; after the base changes, the folder is refused rather
    than its rows reused for points that now mean something else."""
    study = folder_with(tmp_path, 'name: "ünï-cödé ✈"\nbase: yf22.yaml\nvary:\n'
                                  '  design.c: [10, -5, true, "abc"]\nmeasure: [design]\n')
    out = tmp_path / "out"
    proc = sweep(study, "-o", out, "--workers", 1, "-q")
    assert proc.returncode == 0, proc.stderr
    rows = {r["design.c"]: r for r in data_rows(out / "points.csv")}
    assert set(rows) == {"10", "-5", "true", "abc"}
    assert rows["10"]["outcome"] == "ok"
    # c_min of the paper's example is about 5.53 (spectral) .. 9.31 (lemma3): c = 10 is above both
    assert 1.0 < float(rows["10"]["c_min_spectral"]) < 10.0 and float(rows["10"]["c"]) == 10.0
    for value in ("-5", "true", "abc"):
        assert rows[value]["outcome"] == "bad input" and rows[value]["message"].startswith("design.c:")
    before = (out / "points.csv").read_bytes()

    base = tmp_path / "yf22.yaml"
    text = base.read_text()
    assert "S: [[0, 2.0], [-2.0, 0]]" in text
    base.write_text(text.replace("S: [[0, 2.0], [-2.0, 0]]", "S: [[0, 4.0], [-4.0, 0]]"), encoding="utf-8")
    result, said = invoke(study, "-o", out, "--workers", 1)
    assert result.exit_code == 2, said
    assert "error: -o:" in said and "another study" in said
    assert (out / "points.csv").read_bytes() == before


def test_ctrl_c_mid_run_exits_130_keeps_the_points_and_a_rerun_reuses_them(tmp_path):
    study = folder_with(tmp_path, "base: yf22.yaml\nvary:\n"
                                  "  graph: {family: formation, agents: [5, 8], seeds: {from: 0, to: 29}}\n"
                                  "measure: [design]\n")
    out = tmp_path / "out"
    proc = subprocess.Popen(SWEEP + [str(study), "-o", str(out), "--workers", "1", "-q"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120  # a hang guard: the first rows come within seconds
        while time.monotonic() < deadline:
            if (out / "points.csv").exists() and len(data_rows(out / "points.csv")) >= 2:
                break
            time.sleep(0.05)
        else:
            pytest.fail("no point was recorded")
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr and "interrupted" in stderr
    kept = {r["key"] for r in data_rows(out / "points.csv")}
    assert len(kept) >= 2

    again = sweep(study, "-o", out, "--workers", 1, "-q")
    assert again.returncode == 0, again.stderr
    line = [ln for ln in again.stderr.splitlines() if "reused from" in ln][0]
    reused = int(line.split(" reused from")[0].rsplit(", ", 1)[1])
    assert reused >= len(kept), line
    rows = data_rows(out / "points.csv")
    assert len(rows) == 60 and all(r["outcome"] in {"ok", "assumption"} for r in rows)
