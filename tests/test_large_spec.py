"""Large specs end to end: YAML (flow-style edges, the fast path) -> cdr-design -> a compact
gains.json -> cdr-verify, and the encodings of the graph that a cdr-gains/2 file may hold."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from cdr_design.cli.design import app as design_app
from cdr_design.cli.verify import app as verify_app
from cdr_design.spec import load_spec, spec_sha256
from cdr_design.spec.model import COMPACT_EDGES
from cdr_design.spec.yamlio import load_yaml

from conftest import CONFIGS

runner = CliRunner()
N = 600  # about 1,200 edges: above COMPACT_EDGES, and small enough to design and verify quickly


def _formation_yaml(n: int) -> str:
    """The paper's plant on a seeded formation (each agent hears 1-3 of smaller index),
    written as people write large specs: the edges as one flow list."""
    rng = np.random.default_rng(0)
    edges = sorted({(int(j), i) for i in range(2, n + 1) for j in rng.integers(1, i, size=rng.integers(1, 4))})
    head = yaml.safe_load((CONFIGS / "yf22.yaml").read_text())
    head.pop("graph")
    head["design"] = {"mode": "leader-follower", "leader": 1}
    text = ", ".join(f"[{a}, {b}]" for a, b in edges)
    return (yaml.safe_dump(head, default_flow_style=None, sort_keys=False)
            + f"graph:\n  agents: {n}\n  edges: [{text}]\n")


@pytest.fixture(scope="module")
def designed(tmp_path_factory):
    folder = tmp_path_factory.mktemp("large")
    spec_path, out = folder / "spec.yaml", folder / "gains.json"
    spec_path.write_text(_formation_yaml(N))
    result = runner.invoke(design_app, [str(spec_path), "-o", str(out), "--quiet", "--no-exact"])
    assert result.exit_code == 0, result.output
    return spec_path, json.loads(out.read_text())


def _verify(doc: dict, tmp_path, *extra: str):
    path = tmp_path / "gains.json"
    path.write_text(json.dumps(doc))
    return runner.invoke(verify_app, [str(path), "--certificates-only", *extra])


def test_the_yaml_fast_path_reads_the_large_spec_as_pyyaml_does(designed):
    spec_path, _ = designed
    text = spec_path.read_text()
    assert load_yaml(text, "s") == load_yaml(text, "s", fast_min=None)


def test_a_large_design_stores_a_compact_graph_that_verifies(designed, tmp_path):
    spec_path, doc = designed
    spec = load_spec(spec_path)
    edges = doc["spec"]["graph"]["edges"]
    assert spec.graph.E > COMPACT_EDGES and set(edges) == {"from", "to", "weight"}
    assert len(edges["from"]) == len(edges["to"]) == len(edges["weight"]) == spec.graph.E
    assert doc["provenance"]["spec_sha256"] == spec_sha256(spec)
    result = _verify(doc, tmp_path, "--spec", str(spec_path))
    assert result.exit_code == 0, result.output
    assert "VERIFIED" in result.output


def test_the_same_document_with_row_edges_verifies_with_the_same_hash(designed, tmp_path):
    # what the release before wrote for this spec: the edges as [from, to, weight] rows
    _, doc = designed
    rows = copy.deepcopy(doc)
    e = rows["spec"]["graph"]["edges"]
    rows["spec"]["graph"]["edges"] = [[str(a), str(b), w] for a, b, w in zip(e["from"], e["to"], e["weight"])]
    result = _verify(rows, tmp_path)
    assert result.exit_code == 0, result.output
    tampered = copy.deepcopy(rows)
    tampered["spec"]["graph"]["edges"][7][2] = 2.0  # another problem: the hash must say so
    result = _verify(tampered, tmp_path)
    assert result.exit_code == 1 and "provenance.spec_sha256" in result.output


@pytest.mark.parametrize("edit, field", [
    (lambda e: e.update(to=e["to"][:-1]), "spec.graph.edges.to"),
    (lambda e: e.update(weight="1.0"), "spec.graph.edges.weight"),
    (lambda e: e["from"].__setitem__(40, "no-such-agent"), "spec.graph.edges.from[40]"),
    (lambda e: e["to"].__setitem__(41, None), "spec.graph.edges.to[41]"),
    (lambda e: e["weight"].__setitem__(42, -1.0), "spec.graph.edges.weight[42]"),
    (lambda e: e.update(extra=[]), "spec.graph.edges.extra"),
    (lambda e: e.pop("from"), "spec.graph.edges.from"),
    (lambda e: e.update({"from": {"a": 1}}), "spec.graph.edges.from"),
])
def test_a_malformed_compact_graph_is_exit_2_naming_the_field(designed, tmp_path, edit, field):
    _, doc = designed
    bad = copy.deepcopy(doc)
    edit(bad["spec"]["graph"]["edges"])
    result = _verify(bad, tmp_path)
    assert result.exit_code == 2, result.output
    assert f"error: {field}:" in result.output and "Traceback" not in result.output


# ------------------------------------------------------------- BLAS threads


def test_one_blas_thread_limits_and_restores_the_thread_count(monkeypatch):
    threadpoolctl = pytest.importorskip("threadpoolctl")
    import scipy.linalg  # noqa: F401  - scipy's own BLAS is loaded too

    from cdr_design import pipeline
    from cdr_design.threads import blas_threads, one_blas_thread

    if not blas_threads():
        pytest.skip("threadpoolctl finds no BLAS in this process")
    with threadpoolctl.threadpool_limits(limits=2, user_api="blas"):
        before = blas_threads()  # a single-threaded build (a solver's own BLAS) stays at 1
        if 2 not in before.values():
            pytest.skip("no BLAS here takes two threads")
        limiter = one_blas_thread()
        with limiter:
            assert set(blas_threads().values()) == {1}
            with limiter:  # nested, the same instance
                assert set(blas_threads().values()) == {1}
            assert set(blas_threads().values()) == {1}
        assert blas_threads() == before
        seen = []

        def inner(spec, cross_check):
            seen.append(set(blas_threads().values()))
            raise ValueError("restored even when the work fails")

        monkeypatch.setattr(pipeline, "_design", inner)
        with pytest.raises(ValueError):
            pipeline.design(None)  # pipeline.design runs under one_blas_thread
        assert seen == [{1}] and blas_threads() == before
