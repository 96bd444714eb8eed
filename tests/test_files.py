"""Input files: only regular files are read, never a FIFO (which would block) or a
device (which never ends), and only up to the size limit; through the CLI, exit 2."""

from __future__ import annotations

import os
import signal
from pathlib import Path

import pytest
from typer.testing import CliRunner

from cdr_design.cli.design import app
from cdr_design.errors import SpecError
from cdr_design.files import MAX_INPUT_BYTES, read_input_file
from cdr_design.spec.yamlio import load_yaml_file
from conftest import CONFIGS

runner = CliRunner()


@pytest.fixture
def alarm():
    """Fail (instead of hanging the suite) if a test blocks for 10 s."""
    def on_alarm(signum, frame):
        raise TimeoutError("blocked: the file was waited on")

    previous = signal.signal(signal.SIGALRM, on_alarm)
    signal.alarm(10)
    yield
    signal.alarm(0)
    signal.signal(signal.SIGALRM, previous)


@pytest.fixture
def fifo(tmp_path) -> Path:
    path = tmp_path / "spec.yaml"
    os.mkfifo(path)
    return path


def _refused(path, fragment: str, **kw) -> SpecError:
    with pytest.raises(SpecError) as info:
        read_input_file(path, "spec file", **kw)
    assert info.value.field == str(path)
    assert fragment in info.value.message, info.value.message
    return info.value


def test_fifo_is_refused_without_blocking(fifo, alarm):
    _refused(fifo, "the spec file is a FIFO; expected a regular file")


@pytest.mark.skipif(not os.path.exists("/dev/zero"), reason="needs /dev/zero")
def test_dev_zero_is_refused_without_reading(alarm):
    _refused("/dev/zero", "the spec file is a character device; expected a regular file")


def test_directory_is_refused(tmp_path):
    _refused(tmp_path, "the spec file is a directory; expected a regular file")


def test_missing_file(tmp_path):
    _refused(tmp_path / "nope.yaml", "spec file not found")


def test_a_file_over_the_limit_is_refused_naming_the_limit(tmp_path):
    p = tmp_path / "big.yaml"
    p.write_bytes(b"a: 1\n" * 10)  # 50 bytes
    assert read_input_file(p, "spec file", limit=50) == b"a: 1\n" * 10
    _refused(p, "the spec file has 50 bytes, more than the limit of 49 bytes", limit=49)


def test_the_default_limit_applies_to_spec_files(tmp_path):
    p = tmp_path / "huge.yaml"
    with open(p, "wb") as fh:  # a sparse file: no disk space used, nothing read
        fh.truncate(MAX_INPUT_BYTES + 1)
    with pytest.raises(SpecError) as info:
        load_yaml_file(p)
    assert info.value.field == str(p)
    assert f"has {MAX_INPUT_BYTES + 1:,} bytes, more than the limit of {MAX_INPUT_BYTES:,} bytes" \
        in info.value.message


def test_a_symlink_to_a_regular_file_is_read(tmp_path):
    target = tmp_path / "real.yaml"
    target.write_text("name: x\n")
    link = tmp_path / "link.yaml"
    link.symlink_to(target)
    assert load_yaml_file(link) == {"name": "x"}


def test_not_utf8_is_refused_naming_the_file(tmp_path):
    p = tmp_path / "latin1.yaml"
    p.write_bytes("name: caf\xe9\n".encode("latin-1"))
    with pytest.raises(SpecError) as info:
        load_yaml_file(p)
    assert info.value.field == str(p)
    assert info.value.message == "the spec file is not UTF-8 text (invalid byte at offset 9)"


# ------------------------------------------------------------------- through the CLI


def _cli(spec, tmp_path):
    out = tmp_path / "gains.json"
    result = runner.invoke(app, [str(spec), "-o", str(out)])
    assert not out.exists()
    return result


def test_cli_refuses_a_fifo(fifo, tmp_path, alarm):
    result = _cli(fifo, tmp_path)
    assert result.exit_code == 2
    assert f"cdr-design: error: {fifo}: the spec file is a FIFO; expected a regular file" in result.output


@pytest.mark.skipif(not os.path.exists("/dev/zero"), reason="needs /dev/zero")
def test_cli_refuses_dev_zero(tmp_path, alarm):
    result = _cli("/dev/zero", tmp_path)
    assert result.exit_code == 2
    assert "cdr-design: error: /dev/zero: the spec file is a character device" in result.output


def test_cli_refuses_a_directory(tmp_path):
    folder = tmp_path / "configs"
    folder.mkdir()
    result = _cli(folder, tmp_path)
    assert result.exit_code == 2
    assert f"cdr-design: error: {folder}: the spec file is a directory" in result.output


def test_cli_reads_a_spec_through_a_symlink(tmp_path):
    link = tmp_path / "spec.yaml"
    link.symlink_to(CONFIGS / "yf22.yaml")
    result = runner.invoke(app, [str(link), "-o", str(tmp_path / "gains.json"), "-q"])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "gains.json").is_file()
