"""cdr-verify through CliRunner: verdicts, tampering, bad input, plots, saved trajectories."""

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest
from typer.testing import CliRunner

from cdr_design.cli.verify import app
from cdr_design.gains.writer import write_json_atomic
from cdr_design.certify.verify import check_gains
from cdr_design.simulate.verdicts import run_simulation, verdicts
from conftest import CONFIGS

runner = CliRunner()


@pytest.fixture(scope="module")
def gains_files(config_designs, tmp_path_factory):
    folder = tmp_path_factory.mktemp("gains")
    return {name: write_json_atomic(folder / f"{name}.json", d.document())
            for name, d in config_designs.items()}


def run(args):
    return runner.invoke(app, [str(a) for a in args])


@pytest.mark.parametrize("name", ["yf22", "yf22_leaderless", "yf22_adaptive",
                                  "lemma3_counterexample", "oscillators"])
def test_each_design_reaches_consensus_on_its_config(gains_files, name):
    ver = check_gains(gains_files[name], CONFIGS / f"{name}.yaml")
    assert ver.ok
    sim = run_simulation(ver)
    judged = {c.name: c for c in verdicts(ver.spec, sim)}
    assert all(c.holds for c in judged.values()), [c.detail for c in judged.values() if not c.holds]
    ratio = sim.disagreement()[-1] / sim.disagreement()[0]
    assert ratio <= ver.spec.simulation.tolerance
    assert judged["consensus reached"].value == pytest.approx(ratio)


def test_leader_follower_verdicts(gains_files):
    ver = check_gains(gains_files["yf22"])
    sim = run_simulation(ver)
    judged = {c.name: c for c in verdicts(ver.spec, sim)}
    assert judged["leader takes no control (open-loop trajectory)"].value < 1e-10
    assert np.all(sim.u[:, 0] == 0.0)
    # the verdict rests on the trajectory: a leader nudged off its open-loop path fails it
    x = np.array(sim.x)
    x[200:, 0, 0] += 1e-3 * np.abs(x[:, 0]).max()
    nudged = dataclasses.replace(sim, x=x)
    judged = {c.name: c for c in verdicts(ver.spec, nudged)}
    assert not judged["leader takes no control (open-loop trajectory)"].holds
    # the leader's disturbance stays: its input-channel disturbance D w is far from zero
    assert judged["leader's disturbance not rejected (reported)"].value > 1.0
    assert np.abs(sim.u[:, 1:]).max() > 1.0  # followers do act


def test_adaptive_gains_converge(gains_files):
    ver = check_gains(gains_files["yf22_adaptive"])
    sim = run_simulation(ver)
    g = sim.gains
    assert g.shape[1] == 7  # one per undirected edge of the ring with a chord
    assert np.all(g[0] == 1.0) and np.all(np.diff(g, axis=0) >= -1e-12)
    tail = np.abs(g[-1] - g[int(0.9 * (len(g) - 1))]).max()
    assert tail < 1e-6 and g[-1].max() < 10


def test_cli_honest_file_verifies_with_plots_and_save(gains_files, tmp_path):
    figs = tmp_path / "figs"
    save = tmp_path / "traj.npz"
    result = run([gains_files["yf22"], "--spec", CONFIGS / "yf22.yaml", "--plots", figs, "--save", save])
    assert result.exit_code == 0, result.output
    assert "VERIFIED" in result.output and "consensus reached" in result.output
    pngs = sorted(p.name for p in figs.glob("*.png"))
    assert pngs == ["fig1_first_state.png", "fig2_states.png", "fig3_inputs.png", "fig4_disagreement.png"]
    assert all((figs / p).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in pngs)
    data = np.load(save)
    assert data["x"].shape == (401, 5, 4) and data["u"].shape == (401, 5, 1)
    assert data["t"][-1] == 40.0


def test_cli_adaptive_plots_gains(gains_files, tmp_path):
    result = run([gains_files["yf22_adaptive"], "--plots", tmp_path])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "fig5_gains.png").exists()
    assert "final adaptive gains" in result.output


def _tampered(gains_files, tmp_path, edit):
    doc = json.loads(gains_files["yf22"].read_text())
    edit(doc)
    path = tmp_path / "tampered.json"
    path.write_text(json.dumps(doc))
    return path


@pytest.mark.parametrize("edit, name", [
    (lambda d: d["certificates"]["observer"]["Q"][0].__setitem__(0, d["certificates"]["observer"]["Q"][0][0] * 1.0001),
     "G = Q^-1 H'"),
    (lambda d: d["gains"].__setitem__("c", 9.0), "Theorem 6: c >= 2 p_max / r0"),
    (lambda d: d["gains"]["G_x"][0].__setitem__(0, 1.5), "G = Q^-1 H'"),
    (lambda d: d["spec"]["system"]["A"][0].__setitem__(0, -0.3), "provenance.spec_sha256"),
])
def test_cli_tampered_file_exits_1_naming_the_check(gains_files, tmp_path, edit, name):
    result = run([_tampered(gains_files, tmp_path, edit), "--certificates-only"])
    assert result.exit_code == 1, result.output
    assert "FAILED" in result.output and name in result.output.split("FAILED", 1)[1]


def test_cli_wrong_spec_exits_1(gains_files):
    result = run([gains_files["yf22"], "--spec", CONFIGS / "lemma3_counterexample.yaml", "--certificates-only"])
    assert result.exit_code == 1
    assert "is a different problem" in result.output and "graph" in result.output


@pytest.mark.parametrize("text, needle", [
    ("{not json", "not valid JSON"),
    ("[1, 2]", "expected a JSON object"),
    ('{"format": "other/9"}', "format"),
    ('{"format": "cdr-gains/1", "spec": {"name": "x"}}', "spec."),
])
def test_cli_malformed_file_exits_2(tmp_path, text, needle):
    path = tmp_path / "bad.json"
    path.write_text(text)
    result = run([path])
    assert result.exit_code == 2, result.output
    assert needle in result.output and "Traceback" not in result.output


def test_cli_missing_file_exits_2(tmp_path):
    assert run([tmp_path / "none.json"]).exit_code == 2


def test_certificates_only_does_not_import_cvxpy(gains_files):
    code = ("import sys\nfrom typer.testing import CliRunner\nfrom cdr_design.cli.verify import app\n"
            f"r = CliRunner().invoke(app, [{str(gains_files['yf22'])!r}, '--certificates-only'])\n"
            "assert r.exit_code == 0, r.output\n"
            "print(sorted(m for m in ('cvxpy', 'matplotlib', 'cdr_design.simulate') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_save_into_missing_folder_fails_before_simulating(gains_files, tmp_path):
    figs = tmp_path / "figs"
    result = run([gains_files["yf22"], "--plots", figs, "--save", tmp_path / "nope" / "t.npz"])
    assert result.exit_code == 2
    assert "--save" in result.output and "does not exist" in result.output
    assert not list(figs.glob("*.png"))  # nothing half-done
