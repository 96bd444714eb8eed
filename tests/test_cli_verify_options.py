"""cdr-verify's and cdr-design's options and outputs against their contract (an adversarial
review found the defects these tests now pin as fixed).

Bad input is one paragraph on stderr naming the option, exit 2, refused before any work
and with nothing written; ``--json`` puts only JSON on stdout; a failed run's outputs
are written and marked; Ctrl-C is one line naming what it keeps.  The commands run
in-process through their ``main`` (so that the last line of defence, exit 3, is part of
what is tested).
"""

from __future__ import annotations

import json
import os
import signal
import sys
import time

import numpy as np
import pytest

from conftest import CONFIGS, ROOT


@pytest.fixture(scope="module")
def gains(config_designs, tmp_path_factory):
    return config_designs["yf22"].save(tmp_path_factory.mktemp("gains") / "yf22.json")


def run(main, argv, monkeypatch, capsys):
    """``main()`` with ``argv``: (exit code, stdout, stderr)."""
    monkeypatch.setattr(sys, "argv", [str(a) for a in argv])
    with pytest.raises(SystemExit) as exc:
        main()
    out = capsys.readouterr()
    return exc.value.code, out.out, out.err


def verify(argv, monkeypatch, capsys):
    from cdr_design.cli.verify import main

    return run(main, ["cdr-verify", *argv], monkeypatch, capsys)


def one_error_line(err: str, option: str) -> bool:
    return len(err.splitlines()) == 1 and err.startswith(f"cdr-verify: error: {option}: ")


def sigint(*_args, **_kwargs):
    """A real SIGINT to this process, as Ctrl-C sends it (raised at the next bytecode)."""
    os.kill(os.getpid(), signal.SIGINT)
    time.sleep(5)  # not reached: the handler raises KeyboardInterrupt first


# ----------------------------------------------------------------------------- defects


def test_a_method_in_capitals_is_one_line_with_did_you_mean(gains, monkeypatch, capsys):
    code, out, err = verify([gains, "--method", "BDF"], monkeypatch, capsys)
    assert code == 2 and out == ""
    assert one_error_line(err, "--method") and "did you mean 'bdf'" in err


@pytest.mark.parametrize("option", ["--plots", "--save"])
def test_a_plots_file_or_a_save_folder_is_refused_as_one_paragraph(gains, tmp_path, monkeypatch, capsys, option):
    target = tmp_path / "a file" if option == "--plots" else tmp_path
    if option == "--plots":
        target.write_text("not a folder")
    code, out, err = verify([gains, option, target], monkeypatch, capsys)
    assert code == 2 and out == ""
    assert one_error_line(err, option), err


@pytest.mark.parametrize("case", ["same path for both", "a figure's name is a folder", "plots under a file"])
def test_unusable_outputs_are_refused_before_any_work(gains, tmp_path, monkeypatch, capsys, case):
    if case == "same path for both":
        args = ["--plots", tmp_path / "out", "--save", tmp_path / "out"]
    elif case == "a figure's name is a folder":
        (tmp_path / "figs" / "fig2_states.png").mkdir(parents=True)
        args = ["--plots", tmp_path / "figs"]
    else:
        (tmp_path / "file").write_text("x")
        args = ["--plots", tmp_path / "file" / "figs"]
    before = sorted(p.name for p in tmp_path.rglob("*"))
    code, out, err = verify([gains, *args], monkeypatch, capsys)
    assert code == 2 and sorted(p.name for p in tmp_path.rglob("*")) == before
    assert out == "", "refused only after the work: " + out.splitlines()[-1]
    assert err.startswith("cdr-verify: error: --")


def test_save_over_one_of_the_figures_is_refused(gains, tmp_path, monkeypatch, capsys):
    figs = tmp_path / "figs"
    figs.mkdir()  # the folder of a previous run (a new folder is refused: --save's folder does not exist)
    code, out, err = verify([gains, "--plots", figs, "--save", figs / "fig1_first_state.png"], monkeypatch, capsys)
    assert code == 2 and "--save" in err and out == ""
    assert not any(figs.iterdir())


def test_certificates_only_refuses_a_method_as_it_refuses_a_horizon(gains, monkeypatch, capsys):
    code, out, err = verify([gains, "--certificates-only", "--method", "bdf"], monkeypatch, capsys)
    assert code == 2 and out == "" and one_error_line(err, "--method") and "--certificates-only" in err


def test_a_subnormal_horizon_is_never_an_internal_error(gains, monkeypatch, capsys):
    code, out, err = verify([gains, "--horizon", "1e-310", "--method", "stiff", "--json"], monkeypatch, capsys)
    assert code in (1, 2), err
    assert "internal error" not in err


def test_cdr_sweep_interrupted_before_any_point_names_no_file_it_has_not_written(tmp_path, monkeypatch, capsys):
    import cdr_design.sweep.session as session
    from cdr_design.cli.sweep import main

    monkeypatch.setattr(session, "load_study", sigint)
    out_dir = tmp_path / "results"
    code, out, err = run(main, ["cdr-sweep", ROOT / "studies" / "yf22_contingency.yaml", "-o", out_dir],
                         monkeypatch, capsys)
    assert code == 130 and len(err.splitlines()) == 1 and err.startswith("cdr-sweep: interrupted")
    assert not out_dir.exists()
    assert "points.csv" not in err


# ----------------------------------------------------------------------------- right behaviour


def test_a_failed_run_with_json_writes_marked_outputs_and_prints_only_json(gains, tmp_path, monkeypatch, capsys):
    figs, npz = tmp_path / "figs", tmp_path / "run.npz"
    code, out, err = verify([gains, "--horizon", "3", "--plots", figs, "--save", npz, "--json"], monkeypatch, capsys)
    assert code == 1 and err == ""
    doc = json.loads(out)  # stdout is one JSON document and nothing else
    assert doc["verdict"] == "FAILED" and doc["certificates"]["ok"] is True
    assert set(doc["simulation"]["written"]) == {str(npz)} | {str(figs / f"fig{k}") for k in
                                                              ("1_first_state.png", "2_states.png", "3_inputs.png",
                                                               "4_disagreement.png", "6_string.png")}
    with np.load(npz) as saved:
        assert str(saved["verdict"]).startswith("FAILED: ") and "sim.consensus" in str(saved["verdict"])
    assert all((figs / name).stat().st_size > 1000 for name in os.listdir(figs))


@pytest.mark.parametrize("argv, option", [
    (["--horizon", "inf"], "--horizon"), (["--horizon", "nan"], "--horizon"), (["--horizon", "1e400"], "--horizon"),
    (["--horizon", "-3"], "--horizon"), (["--save", "/dev/null"], "--save"), (["--plots", "/dev/null"], "--plots"),
])
def test_bad_options_with_json_leave_stdout_empty_and_say_one_line(gains, monkeypatch, capsys, argv, option):
    code, out, err = verify([gains, *argv, "--json"], monkeypatch, capsys)
    assert (code, out) == (2, "") and one_error_line(err, option), err


@pytest.mark.parametrize("value, says", [
    ("0", "positive number"), ("-1", "positive number"), ("nan", "positive number"), ("abc", "expected a number"),
    ("true", "expected a number"), ("", "expected a number"), ("1e400", "it overflows"),
    ("1e-400", "it underflows"),
])
def test_max_seconds_that_is_not_a_positive_number_exits_2_naming_it(gains, monkeypatch, capsys, value, says):
    code, out, err = verify([gains, "--max-seconds", value, "--json"], monkeypatch, capsys)
    assert (code, out) == (2, "") and one_error_line(err, "--max-seconds") and says in err, err


def test_a_run_over_max_seconds_exits_2_with_its_estimate_before_any_simulation(gains, tmp_path, monkeypatch, capsys):
    npz = tmp_path / "run.npz"
    code, out, err = verify([gains, "--max-seconds", "1e-12", "--save", npz], monkeypatch, capsys)
    assert code == 2 and one_error_line(err, "--max-seconds"), err
    assert "this simulation would take about" in err and "an estimate), more than the limit of 1e-12 s" in err
    assert not npz.exists()
    code, out, err = verify([gains, "--max-seconds", "inf", "--quiet"], monkeypatch, capsys)
    assert code == 0 and "VERIFIED" in out


def test_the_commands_run_as_python_modules():
    import subprocess

    for module, prog in (("verify", "cdr-verify"), ("design", "cdr-design"), ("sweep", "cdr-sweep")):
        done = subprocess.run([sys.executable, "-m", f"cdr_design.cli.{module}", "--version"], capture_output=True,
                              text=True, cwd=ROOT, timeout=120)
        assert done.returncode == 0 and done.stdout.startswith(f"{prog} "), done


def test_a_missing_gains_file_with_json_is_one_line_on_stderr(tmp_path, monkeypatch, capsys):
    code, out, err = verify([tmp_path / "missing.json", "--json"], monkeypatch, capsys)
    assert (code, out) == (2, "") and len(err.splitlines()) == 1 and "gains file not found" in err


@pytest.mark.parametrize("extra", [["--verbose"], ["--quiet"], ["--verbose", "--quiet"]])
def test_json_with_verbose_or_quiet_is_still_only_json(gains, monkeypatch, capsys, extra):
    code, out, err = verify([gains, "--certificates-only", "--json", *extra], monkeypatch, capsys)
    assert code == 0 and err == "" and json.loads(out)["verdict"] == "VERIFIED"


def test_the_same_file_for_save_under_another_spelling_as_the_spec_is_refused(gains, tmp_path, monkeypatch, capsys):
    spec = tmp_path / "spec.yaml"
    spec.write_bytes((CONFIGS / "yf22.yaml").read_bytes())
    os.link(spec, tmp_path / "hard.yaml")
    for target in (tmp_path / "." / "spec.yaml", tmp_path / "hard.yaml"):
        code, out, err = verify([gains, "--spec", spec, "--save", target], monkeypatch, capsys)
        assert (code, out) == (2, "") and one_error_line(err, "--save") and "is the input --spec" in err
    assert spec.read_bytes() == (CONFIGS / "yf22.yaml").read_bytes()


def test_ctrl_c_while_the_json_prints_names_the_saved_file_as_kept(gains, tmp_path, monkeypatch, capsys):
    import cdr_design.cli.verify as cli

    real = cli.json.dumps

    def dumps(obj, *args, **kwargs):
        if isinstance(obj, dict) and "verdict" in obj:  # the final print, after the outputs
            sigint()
        return real(obj, *args, **kwargs)

    monkeypatch.setattr(cli.json, "dumps", dumps)
    npz = tmp_path / "run.npz"
    code, out, err = verify([gains, "--save", npz, "--json"], monkeypatch, capsys)
    assert (code, out) == (130, "")
    assert err == f"cdr-verify: interrupted; written complete before the interrupt, and kept: {npz}\n"
    with np.load(npz) as saved:
        assert str(saved["verdict"]).startswith("VERIFIED")


def test_ctrl_c_at_the_second_figure_restores_the_previous_run(gains, tmp_path, monkeypatch, capsys):
    import matplotlib.figure

    real, calls = matplotlib.figure.Figure.savefig, []

    def savefig(self, *args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            sigint()
        return real(self, *args, **kwargs)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", savefig)
    figs = tmp_path / "figs"
    figs.mkdir()
    (figs / "fig2_states.png").write_bytes(b"the previous run's")
    code, out, err = verify([gains, "--plots", figs, "--save", tmp_path / "run.npz"], monkeypatch, capsys)
    assert code == 130 and err == "cdr-verify: interrupted; no output was written\n"
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["fig2_states.png", "figs"]
    assert (figs / "fig2_states.png").read_bytes() == b"the previous run's"


def test_cdr_design_interrupted_in_its_json_report_names_the_gains_file(tmp_path, monkeypatch, capsys):
    import cdr_design.report as report
    from cdr_design.cli.design import main

    monkeypatch.setattr(report, "report_json", sigint)
    target = tmp_path / "g.json"
    code, out, err = run(main, ["cdr-design", CONFIGS / "yf22.yaml", "--json", "--no-exact", "-o", target],
                         monkeypatch, capsys)
    assert (code, out) == (130, "")
    assert err == f"cdr-design: interrupted; written complete before the interrupt, and kept: {target}\n"
    assert json.loads(target.read_text())["format"] == "cdr-gains/2"


@pytest.mark.parametrize("command", ["design", "verify", "sweep"])
def test_every_command_has_version(command, monkeypatch, capsys):
    import importlib

    from cdr_design.versions import package_version

    main = importlib.import_module(f"cdr_design.cli.{command}").main
    code, out, err = run(main, [f"cdr-{command}", "--version"], monkeypatch, capsys)
    assert (code, err) == (0, "") and out == f"cdr-{command} {package_version()}\n"


def test_a_failed_runs_figures_carry_the_red_failed_run_title(config_designs):
    import matplotlib.colors as colors

    import cdr_design as cdr
    from cdr_design.simulation.plots import iter_figures

    design = config_designs["yf22"]
    for horizon, failed in ((3.0, True), (40.0, False)):
        run = cdr.simulate(design, horizon=horizon, samples=41)
        assert bool(run.failed) == failed
        for name, fig in iter_figures(run.spec, run):
            title = fig._suptitle
            if failed:
                assert title is not None and title.get_text().startswith("FAILED RUN: sim.consensus"), name
                assert colors.to_hex(title.get_color()) == "#ff0000"
            else:
                assert title is None, name


def test_a_failed_design_writes_no_gains_file_and_json_prints_nothing(tmp_path, monkeypatch, capsys):
    import yaml

    from cdr_design.cli.design import main

    doc = yaml.safe_load((CONFIGS / "yf22.yaml").read_text())
    doc["design"].update(c=0.5, coupling="spectral")  # below the spectral c_min 5.53
    spec = tmp_path / "slow.yaml"
    spec.write_text(yaml.safe_dump(doc))
    target = tmp_path / "g.json"
    code, out, err = run(main, ["cdr-design", spec, "--json", "-o", target], monkeypatch, capsys)
    assert (code, out) == (1, "") and not target.exists()
    assert len(err.splitlines()) == 1 and err.startswith("cdr-design: error: design.c: ")


def test_the_reports_of_the_papers_example_are_concise_and_verbose_on_demand(gains, tmp_path, monkeypatch, capsys):
    from cdr_design.cli.design import main

    lines = {}
    for flag in ([], ["--verbose"]):
        code, out, _ = run(main, ["cdr-design", CONFIGS / "yf22.yaml", "-o", tmp_path / "g.json", *flag],
                           monkeypatch, capsys)
        assert code == 0
        lines[("design", bool(flag))] = len(out.splitlines())
        code, out, _ = verify([gains, *flag], monkeypatch, capsys)
        assert code == 0
        lines[("verify", bool(flag))] = len(out.splitlines())
    assert lines[("design", False)] <= 25 and lines[("verify", False)] <= 25
    assert lines[("design", True)] > 2 * lines[("design", False)] and lines[("verify", True)] > 2 * lines[("verify", False)]
