"""Every example the README shows works as shown: the spec, the study contract (every one of
its points is a valid spec, none "bad input"), the editor settings, the Python snippet
(tests/test_examples.py runs it), and the commands it names exist."""

from __future__ import annotations

import json
import re

import pytest
import yaml

from conftest import ROOT

README = (ROOT / "README.md").read_text()


def _blocks(language: str) -> list[str]:
    return re.findall(rf"^```{language}\n(.*?)^```", README, flags=re.S | re.M)


def test_the_readme_has_the_blocks_this_test_reads():
    assert len(_blocks("yaml")) == 2 and len(_blocks("python")) == 1 and len(_blocks("json")) == 1


def test_the_spec_example_is_a_valid_spec():
    from cdr_design.spec import parse_spec

    spec = parse_spec(yaml.safe_load(_blocks("yaml")[0]), source="README.md")
    assert spec.name == "yf22-formation" and spec.graph.N == 5 and spec.design.c_value == 10.0
    assert spec.simulation.horizon == 40 and spec.simulation.samples == 401


def test_every_point_of_the_study_example_is_a_valid_spec(tmp_path):
    """The study contract, copied verbatim next to the configs it names: every point resolves
    to a spec the parser accepts (the example once gave 120 points of 'bad input')."""
    from cdr_design.spec import parse_spec
    from cdr_design.sweep.points import expand, resolve
    from cdr_design.sweep.study import load_study

    folder = tmp_path / "studies"
    folder.mkdir()
    (tmp_path / "configs").symlink_to(ROOT / "configs")
    path = folder / "readme.yaml"
    path.write_text(_blocks("yaml")[1])
    study = load_study(path)
    points = expand(study)
    assert len(points) == 3 * 20 * 2 * 2  # agents x seeds x c x coupling
    modes = set()
    for point in points:
        spec = parse_spec(resolve(study, point), source=point.key)
        modes.add((spec.design.coupling.value, spec.design.c_value is None))
    assert modes == {("lemma3", True), ("lemma3", False), ("spectral", True), ("spectral", False)}


def test_the_editor_settings_are_json_naming_the_schema():
    settings = json.loads("{" + _blocks("json")[0] + "}")
    assert list(settings["yaml.schemas"]) == ["./docs/spec.schema.json"]
    assert (ROOT / "docs" / "spec.schema.json").is_file()


def test_the_commands_the_readme_names_exist():
    makefile = (ROOT / "Makefile").read_text()
    for target in set(re.findall(r"`?make (\w+)`?", README)):
        assert re.search(rf"^{target}:", makefile, flags=re.M), f"make {target}"
    scripts = (ROOT / "pyproject.toml").read_text()
    commands = set(re.findall(r"`(cdr-[a-z]+)[ `]", README))  # `cdr-gains/2` is a format, not a command
    assert commands == {"cdr-design", "cdr-verify", "cdr-sweep"}
    for command in commands:
        assert f'{command} = "' in scripts, command


def test_gitignore_covers_every_folder_the_demo_examples_and_studies_write():
    """git check-ignore on what make demo, the examples (their default folder) and cdr-sweep
    (its default -o and the folder each shipped study's comment suggests) write."""
    import subprocess

    written = ["gains.json", "figures/fig1_first_state.png", "examples/out/gains.json", "results/points.csv"]
    for study in sorted((ROOT / "studies").glob("*.yaml")):
        suggested = re.search(r"-o (\S+)", study.read_text())
        assert suggested, study.name
        written.append(f"{suggested.group(1)}/points.csv")
    for example in sorted((ROOT / "examples").glob("*.py")):
        assert '"examples/out"' in example.read_text(), example.name
    if subprocess.run(["git", "rev-parse", "--git-dir"], cwd=ROOT, capture_output=True).returncode != 0:
        pytest.skip("not a git work tree: .gitignore cannot be asked")
    proc = subprocess.run(["git", "check-ignore", "--no-index", *written], cwd=ROOT, capture_output=True, text=True)
    assert sorted(proc.stdout.split()) == sorted(written), proc.stdout
