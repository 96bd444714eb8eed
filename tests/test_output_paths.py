"""Output paths: only a new path or a regular file is written (never a symlink, FIFO,
device or directory, which the rename would replace); write failures are OutputError
(exit 2); temporaries left by a killed write are cleaned up, and said so."""

from __future__ import annotations

import errno
import json
import os
import time

import pytest
from typer.testing import CliRunner

from cdr_design.cli.design import app
from cdr_design.errors import OutputError
from cdr_design import files as writer
from cdr_design.files import (STALE_TEMP_SECONDS, check_output_path,
                                     stale_temporaries, write_bytes_atomic, write_json_atomic)
from conftest import CONFIGS

runner = CliRunner()


def _design(out, *extra):
    return runner.invoke(app, [str(CONFIGS / "yf22.yaml"), "-o", str(out), "-q", *extra])


def _refused_by_cli(out, fragment):
    result = _design(out)
    assert result.exit_code == 2, result.output
    assert f"cdr-design: error: -o: {str(out)!r} {fragment}" in result.output, result.output
    return result


def test_a_symlink_is_refused_and_left_alone(tmp_path):
    target = tmp_path / "real.json"
    target.write_text("old")
    link = tmp_path / "gains.json"
    link.symlink_to(target)
    _refused_by_cli(link, f"is a symbolic link (to {str(target)!r})")
    assert link.is_symlink() and target.read_text() == "old"
    assert not list(tmp_path.glob(".gains.json.*"))
    # naming the target itself is the way to write there
    result = _design(target)
    assert result.exit_code == 0, result.output
    assert json.loads(target.read_text())["format"] == "cdr-gains/2"


def test_a_fifo_is_refused_and_left_alone(tmp_path):
    fifo = tmp_path / "gains.json"
    os.mkfifo(fifo)
    _refused_by_cli(fifo, "is a FIFO; expected a regular file or a new path")
    assert fifo.is_fifo()


def test_a_directory_is_refused(tmp_path):
    folder = tmp_path / "gains.json"
    folder.mkdir()
    _refused_by_cli(folder, "is a directory; expected a regular file or a new path")
    assert folder.is_dir()


@pytest.mark.skipif(not os.path.exists("/dev/full") or os.geteuid() != 0,
                    reason="the device case matters as root, who may rename over /dev/full")
def test_dev_full_is_refused_as_root():
    _refused_by_cli("/dev/full", "is a character device; expected a regular file or a new path")
    assert not os.path.isfile("/dev/full")


def test_the_output_is_checked_before_the_design(tmp_path, monkeypatch):
    import cdr_design.pipeline

    def must_not_run(spec):
        raise AssertionError("the design ran before the output path was checked")

    monkeypatch.setattr(cdr_design.pipeline, "design", must_not_run)
    os.mkfifo(tmp_path / "gains.json")
    _refused_by_cli(tmp_path / "gains.json", "is a FIFO")


def test_a_regular_file_is_replaced(tmp_path):
    out = tmp_path / "gains.json"
    out.write_text("old")
    assert _design(out).exit_code == 0
    assert json.loads(out.read_text())["format"] == "cdr-gains/2"


def test_the_output_path_rule_applies_to_other_options(tmp_path):
    link = tmp_path / "run.npz"
    link.symlink_to(tmp_path / "elsewhere.npz")
    with pytest.raises(OutputError) as info:
        check_output_path(link, "--save")
    assert info.value.field == "--save" and "symbolic link" in info.value.message
    with pytest.raises(OutputError) as info:
        check_output_path(tmp_path / "no" / "run.npz", "--save")
    assert info.value.field == "--save" and "does not exist" in info.value.message
    check_output_path(tmp_path / "run2.npz", "--save")  # a new path is fine


# ------------------------------------------------------------------- write failures


def test_a_failed_write_is_output_error_and_leaves_nothing(tmp_path):
    out = tmp_path / "run.npz"

    def full_disk(fh):
        fh.write(b"partial")
        raise OSError(errno.ENOSPC, "No space left on device")

    with pytest.raises(OutputError) as info:
        write_bytes_atomic(out, full_disk, "--save")
    assert info.value.field == "--save"
    assert info.value.message == f"cannot write {str(out)!r}: No space left on device"
    assert info.value.exit_code == 2
    assert not out.exists() and os.listdir(tmp_path) == []


def test_a_failed_rename_through_the_cli_is_exit_2(tmp_path, monkeypatch):
    out = tmp_path / "gains.json"

    def refuse(src, dst):
        raise OSError(errno.EROFS, "Read-only file system")

    monkeypatch.setattr(writer.os, "replace", refuse)
    result = _design(out)
    assert result.exit_code == 2, result.output
    assert f"cdr-design: error: -o: cannot write {str(out)!r}: Read-only file system" in result.output
    assert os.listdir(tmp_path) == []


def test_without_an_option_the_field_is_the_path(tmp_path):
    os.mkfifo(tmp_path / "x.npz")
    with pytest.raises(OutputError) as info:
        write_bytes_atomic(tmp_path / "x.npz", lambda fh: fh.write(b""))
    assert info.value.field == str(tmp_path / "x.npz")


# ------------------------------------------------------------- stale temporaries


def _temp(tmp_path, name, age):
    p = tmp_path / name
    p.write_bytes(b"half a gains file")
    then = time.time() - age
    os.utime(p, (then, then))
    return p


def test_stale_temporaries_are_removed_and_reported(tmp_path):
    out = tmp_path / "gains.json"
    stale = _temp(tmp_path, ".gains.json.k3x_9aq2.tmp", STALE_TEMP_SECONDS + 30)
    young = _temp(tmp_path, ".gains.json.zz81abcd.tmp", 1)
    others = [_temp(tmp_path, name, 3600) for name in (
        ".gains.json.short.tmp",          # not 8 characters: not ours
        ".gains.json.k3x_9aq2.tmp.keep",  # another suffix
        ".other.json.k3x_9aq2.tmp",       # another target
        "gains.json.k3x_9aq2.tmp",        # not hidden
    )]
    link = tmp_path / ".gains.json.linklink.tmp"
    link.symlink_to(others[0])
    notes = []
    check_output_path(out, "-o", say=notes.append)
    assert not stale.exists()
    assert young.exists() and all(p.exists() for p in others) and link.is_symlink()
    assert len(notes) == 2
    assert notes[0].startswith(f"note: removed {stale}, a temporary file left by an interrupted write")
    assert notes[1].startswith(f"note: {young} exists") and "left alone" in notes[1]
    assert stale_temporaries(out) == [young]


def test_the_cli_cleans_up_and_says_so_on_stderr(tmp_path):
    out = tmp_path / "gains.json"
    stale = _temp(tmp_path, ".gains.json.abcdefgh.tmp", 3600)
    result = _design(out)
    assert result.exit_code == 0, result.output
    assert f"note: removed {stale}" in result.output
    assert not stale.exists() and out.is_file()
    assert sorted(os.listdir(tmp_path)) == ["gains.json"]


def test_write_json_atomic_keeps_the_old_file_on_failure(tmp_path):
    out = tmp_path / "gains.json"
    out.write_text("old")
    with pytest.raises(ValueError):
        write_json_atomic(out, {"x": float("nan")})  # allow_nan=False: refused before writing
    assert out.read_text() == "old" and sorted(os.listdir(tmp_path)) == ["gains.json"]


def test_cdr_verify_save_gets_the_same_rule_before_simulating(tmp_path):
    from cdr_design.cli.verify import app as verify_app

    gains = tmp_path / "gains.json"
    assert _design(gains).exit_code == 0
    target = tmp_path / "real.npz"
    link = tmp_path / "run.npz"
    link.symlink_to(target)
    result = runner.invoke(verify_app, [str(gains), "--save", str(link)])
    assert result.exit_code == 2, result.output
    assert f"cdr-verify: error: --save: {str(link)!r} is a symbolic link" in result.output
    assert "Simulation" not in result.output  # refused before simulating
    assert link.is_symlink() and not target.exists()


def test_a_young_temporary_is_reported_once_and_kept(tmp_path):
    out = tmp_path / "gains.json"
    young = _temp(tmp_path, ".gains.json.young123.tmp", 1)
    result = _design(out)
    assert result.exit_code == 0, result.output
    assert result.output.count(f"note: {young} exists") == 1
    assert young.exists() and out.is_file()


def test_a_temporary_dated_in_the_future_is_left_alone_and_said_so(tmp_path):
    import os
    import time

    from cdr_design.files import check_output_path

    target = tmp_path / "gains.json"
    tmp = tmp_path / ".gains.json.abcd1234.tmp"
    tmp.write_text("partial")
    future = time.time() + 3600
    os.utime(tmp, (future, future))
    said = []
    check_output_path(target, "-o", say=said.append)
    assert tmp.exists()
    assert len(said) == 1 and "dated in the future" in said[0] and "-" not in said[0].split("(")[-1]


# ------------------------------------------------------------ an output that is an input


def _spellings(tmp_path, path):
    """The same file named otherwise: ./x, a path through .., a hard link, a symlinked folder."""
    os.link(path, tmp_path / "hard.link")
    (tmp_path / "via").symlink_to(tmp_path)
    return [path, tmp_path / "." / path.name, tmp_path / "sub" / ".." / path.name, tmp_path / "hard.link",
            tmp_path / "via" / path.name]


def test_cdr_design_refuses_to_write_over_its_spec_however_it_is_spelled(tmp_path):
    spec = tmp_path / "s.yaml"
    original = (CONFIGS / "yf22.yaml").read_text()
    spec.write_text(original)
    (tmp_path / "sub").mkdir()
    for out in _spellings(tmp_path, spec):
        result = runner.invoke(app, [str(spec), "-o", str(out), "-q"])
        assert result.exit_code == 2, (out, result.output)
        assert f"cdr-design: error: -o: {str(out)!r} is the input spec ({str(spec)!r}); writing would replace it" \
            in result.output
        assert spec.read_text() == original  # untouched, not overwritten with JSON
    assert sorted(p.name for p in tmp_path.iterdir()) == ["hard.link", "s.yaml", "sub", "via"]


def test_cdr_verify_refuses_to_save_over_its_gains_or_its_spec(tmp_path, config_designs):
    from cdr_design.cli.verify import app as verify_app

    gains = write_json_atomic(tmp_path / "g.json", config_designs["yf22"].document())
    before = gains.read_bytes()
    (tmp_path / "sub").mkdir()
    for out in _spellings(tmp_path, gains):
        result = runner.invoke(verify_app, [str(gains), "--save", str(out)])
        assert result.exit_code == 2, (out, result.output)
        assert f"--save: {str(out)!r} is the input gains ({str(gains)!r})" in result.output
        assert gains.read_bytes() == before  # the certified gains are not replaced by an .npz
    spec = tmp_path / "yf22.yaml"
    spec.write_text((CONFIGS / "yf22.yaml").read_text())
    result = runner.invoke(verify_app, [str(gains), "--spec", str(spec), "--save", str(spec)])
    assert result.exit_code == 2 and "is the input --spec" in result.output


def test_design_save_refuses_the_spec_it_was_read_from(tmp_path):
    import cdr_design as cdr

    spec = tmp_path / "s.yaml"
    spec.write_text((CONFIGS / "yf22.yaml").read_text())
    d = cdr.design(spec, K="zero")
    with pytest.raises(cdr.OutputError) as err:
        d.save(tmp_path / "." / "s.yaml")
    assert err.value.field == "path" and "is the input spec" in err.value.message
    assert spec.read_text() == (CONFIGS / "yf22.yaml").read_text()


def test_cdr_verify_refuses_its_outputs_in_its_own_words(tmp_path, config_designs):
    """--plots at a file and --save at a folder are refused by the toolkit's output rule, in one
    paragraph like every refusal, not by Click's "Usage: ... Invalid value"."""
    from cdr_design.cli.verify import app as verify_app

    gains = write_json_atomic(tmp_path / "g.json", config_designs["yf22"].document())
    (tmp_path / "folder").mkdir()
    result = runner.invoke(verify_app, [str(gains), "--plots", str(gains)])
    assert result.exit_code == 2 and result.output == f"cdr-verify: error: --plots: {str(gains)!r} exists and is not a folder\n"
    result = runner.invoke(verify_app, [str(gains), "--save", str(tmp_path / "folder")])
    assert result.exit_code == 2 and result.output == (
        f"cdr-verify: error: --save: {str(tmp_path / 'folder')!r} is a directory; expected a regular file or a new path\n")
