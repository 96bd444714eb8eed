"""The study file and its expansion into keyed points (no Dask here)."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from cdr_design.cli.sweep import app
from cdr_design.errors import SpecError
from cdr_design.spec import parse_spec
from cdr_design.sweep.points import expand, point_key, resolve, varied_columns
from cdr_design.sweep.study import load_study
from conftest import CONFIGS

runner = CliRunner()


def write_study(folder: Path, text: str, name: str = "study.yaml") -> Path:
    (folder / "yf22.yaml").write_text((CONFIGS / "yf22.yaml").read_text())
    path = folder / name
    path.write_text("base: yf22.yaml\n" + text)
    return path


def refused(tmp_path: Path, text: str) -> SpecError:
    with pytest.raises(SpecError) as info:
        load = load_study(write_study(tmp_path, text))
        expand(load)
    return info.value


@pytest.mark.parametrize("text, field, words", [
    ("vary:\n  graph: {family: lattice, agents: 5}\n", "vary.graph.family", "ring, path, star"),
    ("vary:\n  design.x: [1, 2]\n", "vary.design.x", "design has the keys"),
    ("vary:\n  desing.c: [1, 2]\n", "vary.desing.c", "not a path of the spec format"),
    ("vary:\n  design.c: []\n", "vary.design.c", "non-empty list"),
    ("vary:\n  design.c: 10\n", "vary.design.c", "a list of values"),
    ("vary:\n  design.c: [10, 10.0]\n", "vary.design.c[1]", "the same point twice"),
    ("vary:\n  graph: {family: formation, agents: 5, seeds: {from: 3, to: 1}}\n", "vary.graph.seeds",
     "from <= to"),
    ("vary:\n  graph: {family: formation, agents: [5, true]}\n", "vary.graph.agents[1]", "integer"),
    ("vary:\n  graph: {family: ring, agents: 5, seeds: [0, 1]}\n", "vary.graph.seeds", "does not depend"),
    ("vary:\n  graph: {family: erdos_renyi, agents: 5}\n", "vary.graph.p", ""),
    ("vary:\n  graph: {family: small_world, agents: 4, k: 4}\n", "vary.graph.k", ""),
    ("vary:\n  graph: {family: base, agents: 4}\n", "vary.graph.agents", "unknown key"),
    ("vary:\n  graph.agents: [4, 5]\n", "vary.graph.agents", "vary.graph"),
    ("vary:\n  failures: every_edge\n", "vary.failures", "each_edge"),
    ("vary:\n  failures: {random: 9}\n", "vary.failures.random", ""),
    ("vary:\n  failures: {random: 0}\n", "vary.failures.random", "integer"),
    ("measure: [design, plots]\n", "measure[1]", "simulate"),
    ("measure: [design, design]\n", "measure[1]", "twice"),
    ("vary:\n  design.c: [1]\n  design.c: [2]\n", "design.c", "duplicate"),
    ("extra: 1\n", "extra", "unknown key"),
    ("vary:\n  graph: {family: erdos_renyi, agents: [100000000], p: 0.5}\n", "vary.graph.agents",
     "need an estimated"),
    ("vary:\n  graph: {family: formation, agents: [10, 20], seeds: {from: 0, to: 999999}}\n", "vary:",
     "up to 2,000,000 points; at most 1,000,000"),
])
def test_bad_studies_name_the_field(tmp_path, text, field, words):
    err = refused(tmp_path, text)
    assert field in str(err), str(err)
    assert words in str(err), str(err)


def test_a_bad_base_spec_is_named_under_base(tmp_path):
    (tmp_path / "bad.yaml").write_text((CONFIGS / "yf22.yaml").read_text().replace("c: 10", "c: -1"))
    path = tmp_path / "s.yaml"
    path.write_text("base: bad.yaml\n")
    with pytest.raises(SpecError) as info:
        load_study(path)
    assert info.value.field == "base" and "design.c" in info.value.message


def test_bad_study_exits_2_with_one_line_and_no_results_folder(tmp_path):
    path = write_study(tmp_path, "vary:\n  graph: {family: formation, agents: 5, seeds: {from: 4, to: 0}}\n")
    out = tmp_path / "results"
    result = runner.invoke(app, [str(path), "-o", str(out)])
    assert result.exit_code == 2
    lines = [ln for ln in result.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("cdr-sweep: error: vary.graph.seeds:"), result.output
    assert not out.exists()


def test_product_order_sizes_and_columns(tmp_path):
    study = load_study(write_study(tmp_path, (
        "vary:\n  graph: {family: formation, agents: [5, 8, 12], seeds: {from: 0, to: 4}}\n"
        "  design.coupling: [lemma3, spectral]\n")))
    points = expand(study)
    assert len(points) == 3 * 5 * 2
    assert varied_columns(study) == ("graph.family", "graph.agents", "graph.seed", "design.coupling")
    first = [dict(p.values) for p in points[:4]]
    assert [(v["graph.agents"], v["graph.seed"], v["design.coupling"]) for v in first] == [
        (5, 0, "lemma3"), (5, 0, "spectral"), (5, 1, "lemma3"), (5, 1, "spectral")]
    assert len({p.key for p in points}) == 30
    # the resolved spec is a valid spec with the point's values in it
    doc = resolve(study, points[-1])
    spec = parse_spec(doc)
    assert spec.graph.N == 12 and spec.design.coupling.value == "spectral"
    assert spec.graph.agents[spec.design.leader] == "1"


def test_keys_are_the_hash_of_the_resolved_spec_and_measures(tmp_path):
    study = load_study(write_study(tmp_path, "vary:\n  design.c: [5, 10]\n"))
    points = expand(study)
    assert [point_key(resolve(study, p), study.measures) for p in points] == [p.key for p in points]
    again = load_study(write_study(tmp_path, "vary:\n  design.c: [5, 10]\nmeasure: [design, simulate]\n",
                                   "other.yaml"))
    assert {p.key for p in expand(again)}.isdisjoint(p.key for p in points)


def test_each_edge_on_the_papers_graph_names_every_edge(tmp_path):
    study = load_study(write_study(tmp_path, "vary:\n  failures: each_edge\n"))
    points = expand(study)
    labels = [dict(p.values)["failures.removed"] for p in points]
    assert sorted(labels) == sorted(["1->2", "3->2", "5->3", "2->4", "4->5"])
    for p in points:
        spec = parse_spec(resolve(study, p))
        assert spec.graph.E == 4
        a, b = dict(p.values)["failures.removed"].split("->")
        kept = {(spec.graph.agents[s], spec.graph.agents[r]) for s, r in zip(spec.graph.senders, spec.graph.receivers)}
        assert (a, b) not in kept and len(kept) == 4


def test_generated_graphs_drop_the_bases_initial_states(tmp_path):
    base = yaml.safe_load((CONFIGS / "yf22.yaml").read_text())
    base["simulation"]["x0"] = [[0.1, 0.2, 0.3, 0.4]] * 5
    (tmp_path / "b.yaml").write_text(yaml.safe_dump(base))
    (tmp_path / "s.yaml").write_text("base: b.yaml\nvary:\n  graph: {family: ring, agents: [7]}\n")
    study = load_study(tmp_path / "s.yaml")
    doc = resolve(study, expand(study)[0])
    assert "x0" not in doc["simulation"] and parse_spec(doc).graph.N == 7


@pytest.mark.parametrize("path", sorted((CONFIGS.parent / "studies").glob("*.yaml")), ids=lambda p: p.stem)
def test_every_shipped_study_expands_into_valid_specs(path):
    study = load_study(path)
    points = expand(study)
    assert len(points) >= 5 and len({p.key for p in points}) == len(points)
    for p in (points[0], points[-1]):
        parse_spec(resolve(study, p))
