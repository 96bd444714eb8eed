"""Ctrl-C (a KeyboardInterrupt raised from inside the run) stops both console scripts
cleanly: one line on stderr, exit 130, no traceback, no output file, no temporary."""

from __future__ import annotations

import sys

import pytest

from cdr_design.gains.writer import write_json_atomic
from conftest import CONFIGS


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
    from cdr_design.gains.writer import write_bytes_atomic

    def first_figure_then_interrupt(spec, sim, folder, written):
        written.append(write_bytes_atomic(folder / "fig1_first_state.png", lambda fh: fh.write(b"png"), "--plots"))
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
    import cdr_design.gains.writer as writer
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
