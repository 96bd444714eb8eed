"""cdr-verify through CliRunner: verdicts, tampering, bad input, plots, saved trajectories."""

import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from cdr_design.certify.evidence import Status
from cdr_design.cli.verify import app, main
from cdr_design.files import write_json_atomic
from cdr_design.certify.verify import check_gains
from cdr_design.simulation.run import simulate_gains
from cdr_design.simulation.verdicts import verdicts
from conftest import CONFIGS

DATA = __import__("pathlib").Path(__file__).parent / "data"

runner = CliRunner()


@pytest.fixture(scope="module")
def gains_files(config_designs, tmp_path_factory):
    folder = tmp_path_factory.mktemp("gains")
    return {name: write_json_atomic(folder / f"{name}.json", d.document())
            for name, d in config_designs.items()}


def run(args):
    return runner.invoke(app, [str(a) for a in args])


def run_simulation(ver):
    """The verified document simulated, not judged."""
    return simulate_gains(ver.spec, ver.document["gains"])


@pytest.mark.parametrize("name", ["yf22", "yf22_leaderless", "yf22_adaptive",
                                  "lemma3_counterexample", "oscillators"])
def test_each_design_reaches_consensus_on_its_config(gains_files, name):
    ver = check_gains(gains_files[name], CONFIGS / f"{name}.yaml")
    assert ver.ok
    sim = run_simulation(ver)
    judged = {c.key: c for c in verdicts(ver.spec, sim)}
    assert not any(c.failed for c in judged.values()), [c.detail for c in judged.values() if c.failed]
    assert judged["sim.consensus"].status is Status.PASS
    assert 0 <= judged["sim.consensus"].value <= ver.spec.simulation.tolerance


def _error_coordinates_ratio(spec, gains, T):
    """Leader-follower disagreement ratio at T from the error coordinates, not the simulator.

    With dx_i = x_i - x_leader and e_i = [dx_i - chi_i; dw_i - z_i] (observers start at 0):
    dx' = (I (x) (A - B K)) dx + (I (x) [B K, B F]) e and e' = (I (x) A_H - c Lbar (x) G H) e
    (docs/maths.md, M1, M9), one dense expm of that block-triangular matrix.
    """
    import scipy.linalg as sla

    from cdr_design.simulation.initial import initial_states

    A, B, S = spec.system.A, spec.system.B, spec.system.S
    K, F = np.array(gains["K"]), np.array(gains["F"])
    D = B @ F
    n, s = A.shape[0], S.shape[0]
    A_H = np.block([[A, D], [np.zeros((s, n)), S]])
    GH = np.vstack([np.array(gains["G_x"]), np.array(gains["G_w"])]) @ np.hstack([np.eye(n), np.zeros((n, s))])
    adj = spec.graph.adjacency().toarray()
    lead = spec.design.leader
    keep = [i for i in range(adj.shape[0]) if i != lead]
    lbar = (np.diag(adj.sum(axis=1)) - adj)[np.ix_(keep, keep)]
    f = len(keep)
    M = np.block([[np.kron(np.eye(f), A - B @ K), np.kron(np.eye(f), np.hstack([B @ K, D]))],
                  [np.zeros((f * (n + s), f * n)), np.kron(np.eye(f), A_H) - gains["c"] * np.kron(lbar, GH)]])
    x0, w0 = initial_states(spec)
    dx0, dw0 = x0[keep] - x0[lead], w0[keep] - w0[lead]
    y0 = np.concatenate([dx0.ravel(), np.hstack([dx0, dw0]).ravel()])
    dxT = (sla.expm(M * T) @ y0)[: f * n].reshape(f, n)
    return np.linalg.norm(dxT, axis=1).max() / np.linalg.norm(dx0, axis=1).max()


def test_consensus_verdict_against_an_independent_error_coordinate_expm(gains_files):
    ver = check_gains(gains_files["yf22"])
    sim = run_simulation(ver)
    judged = {c.key: c for c in verdicts(ver.spec, sim)}
    want = _error_coordinates_ratio(ver.spec, ver.document["gains"], ver.spec.simulation.horizon)
    # both routes are exact up to rounding of expm on states of size ~ 20 (the leader's
    # D w): an absolute 1e-9 on a ratio normalised by an initial disagreement ~ 3 is
    # orders above that rounding and orders below the ratio itself
    assert 1e-7 < want < ver.spec.simulation.tolerance
    assert abs(judged["sim.consensus"].value - want) <= 1e-9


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
    assert pngs == ["fig1_first_state.png", "fig2_states.png", "fig3_inputs.png", "fig4_disagreement.png",
                    "fig6_string.png"]
    assert all((figs / p).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in pngs)
    with np.load(save) as npz:
        data = dict(npz)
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
    (lambda d: d["gains"].__setitem__("c", 9.0), "lemma3 route: c > c_min = 2 p_max / r0"),
    (lambda d: d["gains"].__setitem__("c", 5.0), "spectral route: c > c_min = 1 / lower"),
    (lambda d: d["certificates"]["coupling"]["claims"]["exact"].__setitem__("rate", 0.48),
     "coupling claim exact: every block has abscissa <= -rate"),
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
    # the fields that differ, named (both configs share the plant and the mode)
    assert ("differing fields: description, design.c, graph.agents, graph.edges, name, "
            "simulation.seed") in result.output
    assert re.search(r"FAILED: \d+ certificate checks hold, 1 failed, 5 informational: the gains are for "
                     r"\S*lemma3_counterexample.yaml", result.output)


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


def design_app_for_refusals():
    from cdr_design.cli.design import app as design_app

    return design_app


def test_cli_missing_file_exits_2(tmp_path):
    """Refused as cdr-design refuses a missing spec: one paragraph naming the file, exit 2."""
    result = run([tmp_path / "none.json"])
    assert result.exit_code == 2
    assert result.output == f"cdr-verify: error: {tmp_path / 'none.json'}: gains file not found\n"
    spec = CliRunner().invoke(design_app_for_refusals(), [str(tmp_path / "none.yaml")])
    assert spec.exit_code == 2 and spec.output == f"cdr-design: error: {tmp_path / 'none.yaml'}: spec file not found\n"


def test_certificates_only_does_not_import_cvxpy(gains_files):
    code = ("import sys\nfrom typer.testing import CliRunner\nfrom cdr_design.cli.verify import app\n"
            f"r = CliRunner().invoke(app, [{str(gains_files['yf22'])!r}, '--certificates-only'])\n"
            "assert r.exit_code == 0, r.output\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('cvxpy', 'matplotlib', 'scipy') "
            "and m.startswith(('cvxpy', 'matplotlib', 'scipy.integrate')) or m.startswith('cdr_design.simulation')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    # the --method choices come from the simulator's list (simulation/methods.py) without the simulator
    assert out.stdout.strip() == "['cdr_design.simulation', 'cdr_design.simulation.methods']"


def test_save_into_missing_folder_fails_before_simulating(gains_files, tmp_path):
    figs = tmp_path / "figs"
    result = run([gains_files["yf22"], "--plots", figs, "--save", tmp_path / "nope" / "t.npz"])
    assert result.exit_code == 2
    assert "--save" in result.output and "does not exist" in result.output
    assert not list(figs.glob("*.png"))  # nothing half-done


# ---------------------------------------------------------------- statuses and counts


def _row(output: str, name: str) -> str:
    """The table row of the check called ``name`` (status word first)."""
    return next(line.strip() for line in output.splitlines() if f"  {name}  " in line)


def test_status_words_and_counts_apart(gains_files):
    result = run([gains_files["yf22"], "--verbose"])
    assert result.exit_code == 0, result.output
    assert _row(result.output, "coupling claim exact: every block has abscissa <= -rate").startswith("ok ")
    assert _row(result.output, "leader's disturbance not rejected (reported)").startswith("info ")
    assert re.search(r"VERIFIED: \d+ certificate checks hold, 5 informational; 4 simulation checks hold, 1 informational; "
                     r"the network reached consensus\.", result.output)


def test_skipped_check_is_printed_as_skipped_and_does_not_fail(monkeypatch):
    """Only cdr-gains/1 skips a check on a well-formed, honest file (the exact error-dynamics
    check above the dense limit): the real release-1 yf22 file, 4 followers, limit 3."""
    import cdr_design.synthesis.graph as graph

    monkeypatch.setattr(graph, "DENSE_LIMIT", 3)  # 4 followers: the exact check is not run
    result = run([DATA / "release1_yf22.json", "--certificates-only", "--verbose"])
    assert result.exit_code == 0, result.output
    assert _row(result.output, "error dynamics: exact check").startswith("skipped ")
    assert re.search(r"VERIFIED: \d+ certificate checks hold, 1 skipped \(see above\), 5 informational\.", result.output)


# ------------------------------------------------------- a certified but slow design


@pytest.fixture(scope="module")
def chain_gains(tmp_path_factory):
    from cdr_design.pipeline import design
    from cdr_design.spec import parse_spec
    from test_verdicts import chain_doc

    path = tmp_path_factory.mktemp("chain") / "chain.json"
    return write_json_atomic(path, design(parse_spec(chain_doc(horizon=10.0))).document())


def test_slow_chain_fails_the_verdict_explains_it_and_a_longer_horizon_reaches_consensus(chain_gains, tmp_path):
    result = run([chain_gains])
    assert result.exit_code == 1, result.output
    out = " ".join(result.output.split())
    assert "every certificate check holds: the design is certified, and slow" in out
    assert re.search(r"FAILED: \d+ certificate checks hold, 5 informational; 2 simulation checks hold, 2 failed, "
                     r"1 informational: consensus reached; observer error decayed\.", out)
    rate = float(re.search(r"decays at the exact rate (\S+) 1/s", out).group(1))
    predicted = float(re.search(r"after about ln\(1/0\.001\) / \S+ = (\S+) s", out).group(1))
    assert rate == pytest.approx(0.284, rel=1e-2)  # printed to 3 digits
    assert predicted == pytest.approx(math.log(1e3) / 0.284, rel=1e-2)  # 24.3 s
    assert "asymptotic" in out and "true time is longer" in out
    # rerun over three times the prediction, as the message suggests: consensus
    horizon = math.ceil(3 * predicted)
    assert f"Rerun with --horizon {horizon}" in out
    save = tmp_path / "long.npz"
    result = run([chain_gains, "--horizon", horizon, "--save", save])
    assert result.exit_code == 0, result.output
    assert "the network reached consensus" in result.output
    with np.load(save) as npz:
        data = dict(npz)
    assert data["t"][-1] == pytest.approx(horizon)
    # The prediction is optimistic, as the message warns: the chain's Lbar is one 7 x 7
    # Jordan block, but its polynomial factor sits in the error dynamics (rate 0.547),
    # faster than the plant's 0.284 that limits the decay; what delays the crossing is
    # the transient constant (the chain's tail inherits every predecessor's error).
    # Measured: first below the tolerance at t = 30.1 s against the predicted 24.3 s.
    x = data["x"]
    dis = np.linalg.norm(x - x[:, :1], axis=2).max(axis=1)
    crossing = data["t"][np.argmax(dis / dis[0] <= 1e-3)]
    assert predicted < crossing < 2 * predicted


def test_horizon_is_validated_before_any_work(gains_files):
    for bad in ("0", "-3", "nan", "inf", "2e6"):
        result = run([gains_files["yf22"], "--horizon", bad])
        assert result.exit_code == 2, (bad, result.output)
        assert "cdr-verify: error: --horizon: expected a " in result.output
        assert ("expected a horizon in seconds" in result.output) == (bad in ("0", "-3", "2e6"))
        assert "certificates" not in result.output and "Traceback" not in result.output


# ------------------------------------------------------------------ --method, exit 3


def test_method_expm_series_and_sparse_agree(gains_files, tmp_path):
    data = {}
    for method in ("expm", "series", "sparse"):
        result = run([gains_files["yf22_leaderless"], "--method", method, "--save", tmp_path / f"{method}.npz"])
        assert result.exit_code == 0, result.output
        assert re.search(rf"simulation +{method}; 401 samples", result.output)  # the integrator asked for was used
        with np.load(tmp_path / f"{method}.npz") as npz:
            data[method] = dict(npz)
    # all are exact up to rounding (expm of the step, then 400 products; expm_multiply's
    # error control to double precision) or to the series' truncation budget SERIES_RTOL
    # (1e-9 over the run): 1e-8 relative to the largest state is generous
    scale = np.abs(data["expm"]["x"]).max()
    for other in ("series", "sparse"):
        for key in ("x", "w", "chi", "z", "u"):
            gap = np.abs(data["expm"][key] - data[other][key]).max()
            assert gap <= 1e-8 * scale, (other, key, gap)


def test_adaptive_with_a_fixed_method_exits_2(gains_files, tmp_path):
    result = run([gains_files["yf22_adaptive"], "--method", "expm", "--plots", tmp_path / "figs"])
    assert result.exit_code == 2, result.output
    assert "cdr-verify: error: --method: the adaptive design is nonlinear" in result.output
    assert not (tmp_path / "figs").exists()


def test_unexpected_exception_is_exit_3_without_traceback(gains_files, monkeypatch, capsys):
    import cdr_design.certify.verify as verify

    def boom(*_args, **_kwargs):
        raise ZeroDivisionError("simulated bug")

    monkeypatch.setattr(verify, "check_gains", boom)
    monkeypatch.setattr(sys, "argv", ["cdr-verify", str(gains_files["yf22"]), "--certificates-only"])
    with pytest.raises(SystemExit) as exc:
        main()
    assert exc.value.code == 3
    err = capsys.readouterr().err
    assert err.startswith("cdr-verify: internal error (ZeroDivisionError: simulated bug)")
    assert err.strip().count("\n") == 0 and "Traceback" not in err


def test_plots_under_a_file_exits_2_naming_the_option(gains_files, tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    result = run([gains_files["yf22"], "--plots", blocker / "figs"])
    assert result.exit_code == 2, result.output
    assert result.output == (f"cdr-verify: error: --plots: {str(blocker / 'figs')!r} would be made under "
                             f"{str(blocker)!r}, which is not a folder\n")  # refused before any work


def test_simulation_memory_is_judged_only_when_simulating(gains_files, monkeypatch):
    """A document made on a larger machine: its certificates can be re-checked on this
    one, but the simulation it asks for is refused up front (exit 2), not a MemoryError."""
    from cdr_design.spec import limits

    # the yf22 design needs well under 1 MB; its 401-sample simulation about 0.1 MB more
    est = limits.estimate_memory(5, 5, 4, 2, 401)
    monkeypatch.setattr(limits, "available_memory", lambda: est.design + est.simulation // 2)
    only = run([gains_files["yf22"], "--certificates-only"])
    assert only.exit_code == 0, only.output
    full = run([gains_files["yf22"]])
    assert full.exit_code == 2, full.output
    assert "cdr-verify: error: spec.graph.agents: 5 agents and 5 edges need an estimated" in full.output
    assert "for the simulation that cdr-verify runs" in full.output


def test_plots_go_through_the_output_path_rule(gains_files, tmp_path):
    figs = tmp_path / "figs"
    figs.mkdir()
    target = tmp_path / "elsewhere.png"
    target.write_bytes(b"keep")
    (figs / "fig1_first_state.png").symlink_to(target)
    result = run([gains_files["yf22"], "--plots", figs])
    assert result.exit_code == 2, result.output
    assert "--plots" in result.output and "symbolic link" in result.output
    assert target.read_bytes() == b"keep"


def test_a_diverging_common_mode_stops_the_adaptive_simulation_with_a_reason(tmp_path):
    """Found by the property tests: an unstable A under the adaptive protocol (relative
    feedback only) diverges together; RK45 then ground on for minutes.  Now it stops
    where the disagreement can no longer be resolved, and says why (exit 1)."""
    from cdr_design.cli.design import app as design_app

    spec = tmp_path / "unstable.yaml"
    spec.write_text("""name: unstable-adaptive
system: {A: [[1.147]], B: [[0.2, 0.319]], S: [[0, 1.882], [-1.882, 0]],
         D: [[0.292204, 0.745153]]}
graph: {agents: 4, edges: [[3, 1], [1, 3], [2, 4], [4, 1], [1, 4], [4, 2]]}
design: {mode: adaptive}
""")
    made = runner.invoke(design_app, [str(spec), "-o", str(tmp_path / "g.json"), "-q"])
    assert made.exit_code == 0, made.output
    result = run([tmp_path / "g.json"])
    assert result.exit_code == 1, result.output
    msg = " ".join(result.output.split())
    found = re.search(r"simulation: the states grew to 10000 times their initial size by t = ([0-9.]+) s", msg)
    assert found is not None, msg
    # the mean grows like exp(1.147 t) from a standard-normal start: 1e4 is reached near
    # t = ln(1e4) / 1.147 = 8.0 s, give or take the initial transient
    assert 5.0 < float(found.group(1)) < 12.0
    assert "spectral abscissa 1.15" in msg


def test_certificates_only_refuses_outputs_it_would_not_write(gains_files, tmp_path):
    result = run([gains_files["yf22"], "--certificates-only", "--save", tmp_path / "t.npz"])
    assert result.exit_code == 2, result.output
    assert "--save: needs the simulation, which --certificates-only skips" in " ".join(result.output.split())
    assert not (tmp_path / "t.npz").exists()


def _one_state(tmp_path, A, extra=None):
    from cdr_design.cli.design import app as design_app

    doc = {"name": "one-state", "system": {"A": [[A]], "B": [[1.0]], "S": [[0.0]], "F": [[1.0]]},
           "graph": {"agents": 2, "edges": [[1, 2]]}, "design": {"mode": "leader-follower"}}
    doc.update(extra or {})
    spec = tmp_path / "s.yaml"
    spec.write_text(json.dumps(doc))  # JSON is YAML
    made = runner.invoke(design_app, [str(spec), "-o", str(tmp_path / "g.json"), "-q"])
    assert made.exit_code == 0, made.output
    return run([tmp_path / "g.json"])


def test_a_network_that_starts_at_consensus_reaches_it(tmp_path):
    """Identical initial states: the disagreement is 0 throughout (up to rounding); a 0 / 0
    ratio must not fail the verdict (found by an adversarial test)."""
    result = _one_state(tmp_path, -1.0, {"simulation": {"x0": [[1.0], [1.0]], "w0": [[1.0], [1.0]]}})
    assert result.exit_code == 0, result.output


def test_an_unstable_common_trajectory_is_said_to_be_unresolvable(tmp_path):
    """An unstable A with a leader that takes no control: the states grow like e^t, and the
    disagreement at 40 s is below the simulation's noise.  The verdict fails (the network is
    not shown to reach consensus) and says why, instead of calling the design slow."""
    result = _one_state(tmp_path, 1.0)
    assert result.exit_code == 1, result.output
    out = " ".join(result.output.split())
    assert re.search(r"not resolvable: the states grew [0-9.e+]+ times over the run", out)
    assert "the simulation cannot show the disagreement decay" in out
    assert "certified, and slow" not in out


# ------------------------------------------------------------------------ progress


class _Clock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


class _Terminal(__import__("io").StringIO):
    def isatty(self):
        return True


def test_progress_line_waits_for_its_delay_throttles_and_is_erased():
    from cdr_design.cli.progress import TerminalProgress

    clock, stream = _Clock(), _Terminal()
    progress = TerminalProgress(stream, "sim", delay=1.0, interval=0.5, clock=clock)
    clock.now = 0.9
    progress(0.1)
    assert stream.getvalue() == ""  # a short run prints nothing
    clock.now = 1.0
    progress(0.25)
    clock.now = 1.2
    progress(0.3)  # within the interval: not shown
    clock.now = 1.6
    progress(1.0)
    assert stream.getvalue() == "\rsim:  25%\rsim: 100%"
    progress.clear()
    assert stream.getvalue().endswith("\r" + " " * 9 + "\r")


def test_progress_only_on_a_terminal_and_not_when_quiet():
    import io

    from cdr_design.cli.progress import terminal_progress

    for stream, quiet, shown in ((_Terminal(), False, True), (_Terminal(), True, False),
                                 (io.StringIO(), False, False)):
        with terminal_progress("x", quiet=quiet, stream=stream) as progress:
            assert (progress is not None) is shown


@pytest.mark.parametrize("quiet", [False, True])
def test_cli_progress_goes_to_a_terminal_stderr_unless_quiet(gains_files, monkeypatch, quiet):
    import types

    import cdr_design.cli.progress as progress

    terminal = _Terminal()
    monkeypatch.setattr(progress, "sys", types.SimpleNamespace(stderr=terminal))
    monkeypatch.setattr(progress, "DELAY", 0.0)
    monkeypatch.setattr(progress, "INTERVAL", 0.0)
    result = run([gains_files["yf22"]] + (["--quiet"] if quiet else []))
    assert result.exit_code == 0, result.output
    if quiet:
        assert terminal.getvalue() == ""
    else:
        text = terminal.getvalue()
        assert "\rcdr-verify: simulating: 100%" in text and text.endswith("\r")
    assert "simulating" not in result.output


def test_cli_no_progress_when_stderr_is_not_a_terminal(gains_files, monkeypatch):
    import cdr_design.cli.progress as progress

    monkeypatch.setattr(progress, "DELAY", 0.0)
    monkeypatch.setattr(progress, "INTERVAL", 0.0)
    result = run([gains_files["yf22"]])  # CliRunner's stderr is not a terminal
    assert result.exit_code == 0 and "simulating" not in result.stderr + result.output


def test_cli_methods_are_the_simulators():
    """--method is judged by the simulator's one check: its help lists METHODS, a wrong word is
    one paragraph with "did you mean", and the simulator uses the same list."""
    from cdr_design.simulation import simulator
    from cdr_design.simulation.methods import METHODS

    assert simulator.METHODS is METHODS
    assert "[" + "|".join(METHODS) + "]" in " ".join(run(["--help"]).output.split())
    result = run([DATA / "release1_yf22.json", "--method", "Series"])
    assert result.exit_code == 2 and result.output == ("cdr-verify: error: --method: expected one of "
                                                       f"{', '.join(METHODS)}, found 'Series' (did you mean 'series'?)\n")
