"""The public Python API (``import cdr_design as cdr``): the same results as the CLIs,
field-named errors, and nothing printed or exited."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest
import scipy.sparse as sp
from typer.testing import CliRunner

import cdr_design as cdr
from cdr_design.cli.design import app as design_app
from cdr_design.cli.verify import app as verify_app
from cdr_design.spec import spec_sha256
from conftest import CONFIGS, load_config

YF22 = load_config("yf22")
EDGES = [(1, 2), (3, 2), (5, 3), (2, 4), (4, 5)]


def arrays(doc=YF22):
    s = doc["system"]
    return np.array(s["A"], float), np.array(s["B"], float), np.array(s["S"], float), np.array(s["F"], float)


def paper_from_arrays(graph=EDGES, **extra):
    A, B, S, F = arrays()
    keys = dict(mode="leader-follower", leader=1, K="auto", c=10, name=YF22["name"], description=YF22["description"],
                states=YF22["system"]["states"], inputs=YF22["system"]["inputs"], simulation=YF22["simulation"])
    keys.update(extra)
    return cdr.Spec.from_matrices(A, B, S, F=F, graph=graph, **keys)


def test_the_public_names_are_there():
    for name in cdr.__all__:
        assert getattr(cdr, name) is not None
    assert callable(cdr.simulate) and callable(cdr.design) and isinstance(cdr.Spec, type)
    assert issubclass(cdr.SpecError, cdr.CdrError) and cdr.SpecError("f", "m").exit_code == 2


def test_from_matrices_is_the_yaml_spec():
    assert spec_sha256(paper_from_arrays()) == spec_sha256(cdr.load_spec(CONFIGS / "yf22.yaml"))


def test_every_graph_form_gives_the_same_spec():
    import networkx as nx

    ref = spec_sha256(paper_from_arrays())
    G = nx.DiGraph()
    G.add_nodes_from(range(1, 6))
    G.add_edges_from(EDGES)
    assert spec_sha256(paper_from_arrays(G)) == ref
    adj = np.zeros((5, 5))
    for a, b in EDGES:
        adj[b - 1, a - 1] = 1.0  # a_ij > 0: agent i receives agent j
    assert spec_sha256(paper_from_arrays(adj)) == ref
    assert spec_sha256(paper_from_arrays(sp.csr_array(adj))) == ref
    weighted = nx.DiGraph()
    weighted.add_nodes_from(range(1, 6))
    weighted.add_weighted_edges_from([(a, b, 2.5) for a, b in EDGES], weight="gain")
    spec = paper_from_arrays(weighted, weight="gain")
    assert np.all(spec.graph.weights == 2.5)


def test_an_undirected_networkx_graph_is_both_directions():
    import networkx as nx

    A, B, S, F = arrays()
    spec = cdr.Spec.from_matrices(A, B, S, F=F, graph=nx.path_graph(["a", "b", "c"]), mode="adaptive")
    assert spec.graph.agents == ("a", "b", "c") and spec.graph.E == 4


def test_a_statespace_in_place_of_a_and_b():
    import control

    A, B, S, F = arrays()
    sys = control.ss(A, B, np.eye(4), np.zeros((4, 1)))
    spec = cdr.Spec.from_matrices(sys, None, S, F=F, graph=EDGES, mode="leader-follower", leader=1)
    assert np.array_equal(spec.system.A, A) and np.array_equal(spec.system.B, B)


@pytest.mark.parametrize("make, field", [
    (lambda A, B, S, F: dict(A=A[:, :3], B=B, S=S, F=F), "system.A"),
    (lambda A, B, S, F: dict(A=np.where(np.eye(4) > 0, np.nan, A), B=B, S=S, F=F), "system.A[0][0]"),
    (lambda A, B, S, F: dict(A=A, B=B, S=S, F=np.ones((2, 2))), "system.F"),
    (lambda A, B, S, F: dict(A=A, B=B, S=S, F=F, bogus=1), "design.bogus"),
])
def test_bad_arrays_raise_field_named_spec_errors(make, field):
    kw = make(*arrays())
    kw.setdefault("graph", EDGES)
    kw.setdefault("mode", "leader-follower")
    kw.setdefault("leader", 1)
    A, B, S = kw.pop("A"), kw.pop("B"), kw.pop("S")
    with pytest.raises(cdr.SpecError) as info:
        cdr.Spec.from_matrices(A, B, S, **kw)
    assert info.value.field == field and info.value.exit_code == 2


def test_bad_graphs_and_models_raise_field_named_spec_errors():
    import control
    import networkx as nx

    A, B, S, F = arrays()
    loop = nx.DiGraph([(1, 2), (2, 2)])
    with pytest.raises(cdr.SpecError) as info:
        cdr.Spec.from_matrices(A, B, S, F=F, graph=loop, mode="leader-follower", leader=1)
    assert info.value.field.startswith("graph.edges[") and "self-loop" in info.value.message
    negative = nx.DiGraph()
    negative.add_weighted_edges_from([(1, 2, 1.0), (2, 3, -1.0)])
    with pytest.raises(cdr.SpecError) as info:
        cdr.Spec.from_matrices(A, B, S, F=F, graph=negative, mode="leader-follower", leader=1)
    assert info.value.field.startswith("graph.edges[") and "-1" in info.value.message
    sys2 = control.ss(np.eye(2), np.ones((2, 2)), np.eye(2), np.zeros((2, 2)))
    with pytest.raises(cdr.SpecError) as info:
        cdr.Spec.from_matrices(sys2, None, S, F=F, graph=EDGES, mode="leader-follower", leader=1)
    assert info.value.field == "system.F"  # F has 1 row; the model has 2 inputs
    with pytest.raises(cdr.SpecError) as info:
        cdr.Spec.from_matrices(control.ss(A, B, np.eye(4), 0), B, S, F=F, graph=EDGES, mode="leaderless")
    assert info.value.field == "system.B"
    with pytest.raises(cdr.SpecError) as info:
        cdr.Spec.from_matrices(control.ss(A, B, np.eye(4), 0, dt=0.1), None, S, F=F, graph=EDGES, mode="leaderless")
    assert info.value.field == "system.A" and "continuous-time" in info.value.message
    with pytest.raises(cdr.SpecError) as info:
        cdr.Spec.from_matrices(A, B, S, F=F, graph="ring", mode="leaderless")
    assert info.value.field == "graph"


@pytest.fixture(scope="module")
def paper():
    return cdr.design(paper_from_arrays())

@pytest.mark.parametrize("agents", [("a", "b"), ["a", "b"], np.array(["a", "b"])])
def test_a_sparse_adjacency_takes_as_many_names_as_it_has_rows(agents):
    """Names in a tuple, a list or an array name the rows, as for the dense form (a tuple
    was read as no names, and the edges 1 -> 2 then named unknown agents)."""
    A, B, S, F = arrays()
    adj = np.array([[0.0, 0.0], [0.5, 0.0]])  # agent b receives agent a, weight 0.5
    for graph in (adj, sp.csr_array(adj), sp.coo_matrix(adj)):
        spec = cdr.Spec.from_matrices(A, B, S, F=F, graph=graph, agents=agents, mode="leader-follower")
        assert spec.graph.agents == ("a", "b")
        assert (spec.graph.senders.tolist(), spec.graph.receivers.tolist(), spec.graph.weights.tolist()) == \
            ([0], [1], [0.5])


@pytest.mark.parametrize("agents, how", [(5, "a count"), (3, "a count"), (["a", "b", "c"], "a list of names"),
                                         (("a", "b", "c"), "a list of names")])
def test_a_sparse_adjacency_refuses_an_agent_count_that_is_not_its_size(agents, how):
    """agents=5 with a 2 x 2 sparse adjacency made 3 agents without a row; now the dense
    form's refusal, naming graph.agents and the size the matrix has."""
    A, B, S, F = arrays()
    adj = np.array([[0.0, 0.0], [1.0, 0.0]])
    errors = []
    for graph in (adj, sp.csr_array(adj)):
        with pytest.raises(cdr.SpecError) as info:
            cdr.Spec.from_matrices(A, B, S, F=F, graph=graph, agents=agents, mode="leader-follower")
        errors.append((info.value.field, info.value.message))
    dense, sparse = errors
    assert sparse == dense
    count = agents if isinstance(agents, int) else len(agents)
    assert sparse[0] == "graph.adjacency" and sparse[1].startswith(
        f"graph.agents gives {count} agents ({how}), so expected a {count} x {count} matrix")
    assert "found 2 x 2; give 2 agents" in sparse[1]



def test_design_save_is_the_file_cdr_design_writes(tmp_path):
    path = CONFIGS / "yf22.yaml"
    d = cdr.design(cdr.load_spec(path))
    ours = d.save(tmp_path / "api.json")
    result = CliRunner().invoke(design_app, [str(path), "-o", str(tmp_path / "cli.json")])
    assert result.exit_code == 0, result.output
    assert ours.read_bytes() == (tmp_path / "cli.json").read_bytes()
    assert d.report() in result.output
    as_lists = {k: v.tolist() if isinstance(v, np.ndarray) else v for k, v in d.gains.items()}
    assert as_lists == json.loads(ours.read_text())["gains"] and d.margins["c"] == 10


def test_verify_reports_without_raising_and_proves_when_asked(paper, tmp_path):
    report = cdr.verify(paper.save(tmp_path / "g.json"), exact=True)
    assert isinstance(report, cdr.CertificateReport) and report.ok and report.exact.proven
    same = cdr.verify(paper.document())
    assert [c.key for c in same.checks] == [c.key for c in report.checks] and same.exact is None
    bad = copy.deepcopy(paper.document())
    bad["gains"]["c"] = 0.5
    tampered = cdr.verify(bad, exact=True)
    assert not tampered.ok and tampered.failed and tampered.exact is None
    cli = CliRunner().invoke(verify_app, [str(tmp_path / "g.json"), "--certificates-only"])
    assert cli.exit_code == 0 and f"{sum(c.status.value == 'ok' for c in report.checks)} certificate checks hold" in cli.output


def test_simulate_returns_trajectories_verdicts_and_figures(paper, monkeypatch):
    import matplotlib.pyplot as plt

    monkeypatch.setattr(plt, "show", lambda *a, **k: pytest.fail("show() was called"))
    run = cdr.simulate(paper, horizon=8.0, x0=np.zeros((5, 4)), w0=np.ones((5, 2)))
    assert run.t.shape == (run.t.size,) and run.t[-1] == 8.0 and run.x.shape == (run.t.size, 5, 4)
    assert run.disagreement.shape == run.t.shape and np.all(run.x[0] == 0)
    assert run.checks and run.checks[0].key == "sim.consensus"
    figures = run.plot()
    from matplotlib.figure import Figure

    # the four of every run and the string figure of a leader-follower run (docs/maths.md M21)
    assert len(figures) == 5 and all(isinstance(f, Figure) for f in figures) and plt.get_fignums() == []


def test_simulate_a_document_agrees_with_cdr_verify(paper, tmp_path):
    """cdr-verify goes through cdr.simulate: the trajectories it saves are the API's, bit for bit."""
    path = paper.save(tmp_path / "g.json")
    ours = cdr.simulate(path)
    cli = CliRunner().invoke(verify_app, [str(path), "--save", str(tmp_path / "run.npz")])
    assert cli.exit_code == 0, cli.output
    saved = np.load(tmp_path / "run.npz")
    assert np.array_equal(saved["x"], ours.x) and np.array_equal(saved["u"], ours.u)
    assert str(saved["verdict"]) == "VERIFIED: consensus reached"
    assert json.loads(str(saved["checks"])) == [c.to_json() for c in ours.checks]


def test_bad_simulation_options_raise_not_exit(paper):
    for kwargs, field in [({"x0": np.zeros((4, 4))}, "x0"), ({"w0": np.zeros((5, 3))}, "w0"),
                          ({"horizon": -1.0}, "horizon"), ({"method": "euler"}, "method")]:
        with pytest.raises(cdr.InputError) as info:
            cdr.simulate(paper, **kwargs)
        assert info.value.field == field and info.value.exit_code == 2
    bad = copy.deepcopy(paper.document())
    bad["gains"]["c"] = 0.5
    with pytest.raises(cdr.CertificateError):
        cdr.simulate(bad)


def test_library_errors_are_the_toolkits_never_systemexit(tmp_path):
    with pytest.raises(cdr.SpecError) as info:
        cdr.load_spec(tmp_path / "missing.yaml")
    assert info.value.exit_code == 2
    cut = copy.deepcopy(YF22)
    cut["graph"]["edges"] = [[3, 2], [5, 3], [2, 4], [4, 5]]
    with pytest.raises(cdr.AssumptionError) as info:
        cdr.design(cut)
    assert info.value.assumption == "6" and info.value.exit_code == 1
    with pytest.raises(cdr.OutputError) as info:
        cdr.design(CONFIGS / "yf22.yaml").save(tmp_path / "no" / "such" / "g.json")
    assert info.value.field == "path"
    with pytest.raises(cdr.InputError):
        cdr.verify(42)
