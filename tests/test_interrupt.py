"""Ctrl-C (a KeyboardInterrupt raised from inside the run) stops both console scripts
cleanly: one line on stderr, exit 130, no traceback, no output file, no temporary."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from cdr_design.files import write_json_atomic
from conftest import CONFIGS

BIN = Path(sys.executable).parent


def _interrupt(*_args, **_kwargs):
    raise KeyboardInterrupt


def _run_main(main, argv, monkeypatch, capsys):
    monkeypatch.setattr(sys, "argv", argv)
    with pytest.raises(SystemExit) as exc:
        main()
    return exc.value.code, capsys.readouterr()


@pytest.fixture(scope="module")
def gains(config_designs, tmp_path_factory):
    return write_json_atomic(tmp_path_factory.mktemp("gains") / "yf22.json", config_designs["yf22"].document())


def _leftovers(folder):
    return sorted(p.name for p in folder.iterdir())


def test_ctrl_c_inside_the_simulation(gains, tmp_path, monkeypatch, capsys):
    """Interrupted in the integrator: no --save file, the --plots folder it created removed."""
    import cdr_design.simulation.simulator as simulator
    from cdr_design.cli.verify import main

    monkeypatch.setattr(simulator, "integrate", _interrupt)
    code, out = _run_main(main, ["cdr-verify", str(gains), "--plots", str(tmp_path / "figs"),
                                 "--save", str(tmp_path / "run.npz")], monkeypatch, capsys)
    assert code == 130
    assert out.err == "cdr-verify: interrupted; no output was written\n"
    assert "Traceback" not in out.out + out.err
    assert _leftovers(tmp_path) == []


def test_ctrl_c_while_writing_the_outputs_takes_back_the_figures(gains, tmp_path, monkeypatch, capsys):
    """Interrupted after the first figure was in place (write_figures replaced by one that
    writes a real file through the atomic writer, then is interrupted): none is left."""
    import cdr_design.simulation.plots as plots
    from cdr_design.cli.verify import main
    from cdr_design.files import write_bytes_atomic

    def first_figure_then_interrupt(spec, sim, folder, out):
        out.add(write_bytes_atomic(folder / "fig1_first_state.png", lambda fh: fh.write(b"png"), "--plots"))
        raise KeyboardInterrupt

    figs = tmp_path / "figs"
    figs.mkdir()
    (figs / "mine.txt").write_text("kept")  # the user's own file in the folder stays
    monkeypatch.setattr(plots, "write_figures", first_figure_then_interrupt)
    code, out = _run_main(main, ["cdr-verify", str(gains), "--plots", str(figs), "--save",
                                 str(tmp_path / "run.npz")], monkeypatch, capsys)
    assert code == 130 and out.err.endswith("interrupted; no output was written\n")
    assert _leftovers(figs) == ["mine.txt"] and _leftovers(tmp_path) == ["figs"]


@pytest.mark.parametrize("where", ["design", "rename"])
def test_ctrl_c_in_cdr_design_leaves_no_gains_file(tmp_path, monkeypatch, capsys, where):
    import cdr_design.files as writer
    import cdr_design.pipeline as pipeline
    from cdr_design.cli.design import main

    if where == "design":
        monkeypatch.setattr(pipeline, "design", _interrupt)
    else:  # the temporary is complete, the rename into place is interrupted
        monkeypatch.setattr(writer.os, "replace", _interrupt)
    out_path = tmp_path / "gains.json"
    code, out = _run_main(main, ["cdr-design", str(CONFIGS / "yf22.yaml"), "-o", str(out_path), "--no-exact"],
                          monkeypatch, capsys)
    assert code == 130
    assert out.err == "cdr-design: interrupted; no output was written\n"
    assert _leftovers(tmp_path) == []


def test_ctrl_c_after_the_gains_file_is_written_says_it_is_kept(tmp_path, monkeypatch, capsys):
    """Interrupted while the report prints, after the rename: the file is complete and stays,
    and the one line says so (nothing written in an interrupted run is left unsaid)."""
    import cdr_design.report as report
    from cdr_design.cli.design import main

    monkeypatch.setattr(report, "format_summary", _interrupt)
    out_path = tmp_path / "gains.json"
    code, out = _run_main(main, ["cdr-design", str(CONFIGS / "yf22.yaml"), "-o", str(out_path), "--no-exact"],
                          monkeypatch, capsys)
    assert code == 130
    assert out.err == f"cdr-design: interrupted; written complete before the interrupt, and kept: {out_path}\n"
    assert _leftovers(tmp_path) == ["gains.json"] and out_path.read_text().startswith('{\n "format": "cdr-gains/2"')


def test_ctrl_c_while_the_command_starts_is_one_line_and_exit_130(monkeypatch, capsys):
    """An interrupt while the command's modules import (typer, numpy...) is caught by the entry
    point, which imports nothing but the standard library first."""
    import importlib

    from cdr_design.cli import entry

    monkeypatch.setattr(importlib, "import_module", _interrupt)
    with pytest.raises(SystemExit) as exc:
        entry.verify()
    assert exc.value.code == 130
    assert capsys.readouterr().err == "cdr-verify: interrupted; no output was written\n"


@pytest.mark.parametrize("delay", [0.15, 0.4, 0.8])
def test_sigint_at_any_moment_of_a_real_run_is_one_line_or_the_signal(tmp_path, delay):
    """A real SIGINT to a real ``cdr-design`` at several moments of its start (the imports of
    typer, numpy, scipy and cvxpy take most of a second) and of its design: one line and exit
    130, never a traceback.  (The first ~30 ms, while Python itself imports its ``site``
    module, are CPython's: an interrupt there is its own fatal error, before any code of
    ours runs.)"""
    import signal
    import subprocess
    import time

    out_path = tmp_path / "g.json"
    proc = subprocess.Popen([str(BIN / "cdr-design"), str(CONFIGS / "yf22.yaml"), "-o", str(out_path)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(delay)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    assert "Traceback" not in stdout + stderr
    if proc.returncode == -signal.SIGINT:
        assert stderr == "" and not out_path.exists()
    elif proc.returncode == 0:  # finished before the signal landed
        assert delay >= 0.8 and out_path.exists()
    else:
        assert proc.returncode == 130, (proc.returncode, stderr)
        assert len(stderr.splitlines()) == 1 and stderr.startswith("cdr-design: interrupted; ")
        assert out_path.exists() == ("kept:" in stderr)
