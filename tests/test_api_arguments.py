"""The Python API against a notebook user's wrong arguments (found in an adversarial review).

Every failure of a library call must be a ``cdr.CdrError`` with a ``.field`` naming the
argument or spec field and ``.exit_code`` 2 for bad input; never a raw TypeError /
ValueError, never SystemExit, nothing printed.  Each real defect found is one test marked
``xfail(strict=True)`` that asserts the right behaviour: it fails today and passes (and
must then be unmarked) once the defect is fixed.  The plain tests pin right behaviour
found while attacking.
"""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest
import scipy.sparse as sp

import cdr_design as cdr
from conftest import load_config

YF22 = load_config("yf22")
EDGES = [(1, 2), (3, 2), (5, 3), (2, 4), (4, 5)]


def arrays():
    s = YF22["system"]
    return tuple(np.array(s[k], float) for k in ("A", "B", "S", "F"))


def adjacency() -> np.ndarray:
    adj = np.zeros((5, 5))
    for a, b in EDGES:
        adj[b - 1, a - 1] = 1.0  # a_ij > 0: agent i receives agent j
    return adj


def spec(**changes):
    A, B, S, F = arrays()
    kw = dict(A=A, B=B, S=S, F=F, graph=EDGES, mode="leader-follower", leader=1, c=10)
    kw.update(changes)
    return cdr.Spec.from_matrices(kw.pop("A"), kw.pop("B"), kw.pop("S"), **kw)


@pytest.fixture(scope="module")
def paper():
    return cdr.design(spec())


def refused(call, exc=cdr.CdrError):
    """The toolkit's error that ``call`` raises (a raw Python error fails the test)."""
    with pytest.raises(exc) as info:
        call()
    return info.value


# ----------------------------------------------------------------------------- right behaviour


@pytest.mark.parametrize("changes, field", [
    (dict(A=np.zeros((3, 4))), "system.A"),
    (dict(A=np.array(3.0)), "system.A"),
    (dict(A=np.zeros((0, 0))), "system.A"),
    (dict(A=arrays()[0] + 1j), "system.A[0][0]"),
    (dict(A=np.ma.masked_array(arrays()[0], mask=np.eye(4, dtype=bool))), "system.A[0][0]"),
    (dict(B=arrays()[1].ravel()), "system.B"),
    (dict(mode="leader"), "design.mode"),
    (dict(c=True), "design.c"),
    (dict(c=np.array([10.0])), "design.c"),
    (dict(graph=adjacency() + np.eye(5)), "graph.adjacency[0]"),
    (dict(graph=sp.csr_array(adjacency()[:4])), "graph.adjacency"),
    (dict(graph=[(1.0, 2)] + EDGES[1:]), "graph.edges[0]"),
    (dict(graph=EDGES + [(2, 2)]), "graph.edges[5]"),
])
def test_bad_arrays_and_graphs_are_field_named_and_silent(changes, field, capfd):
    err = refused(lambda: spec(**changes), cdr.SpecError)
    assert (err.field, err.exit_code) == (field, 2)
    assert capfd.readouterr() == ("", "")


def test_networkx_nodes_that_are_not_names_and_weights_that_are_not_positive():
    import networkx as nx

    G = nx.DiGraph()
    G.add_edges_from([((i, 0), (j, 0)) for i, j in EDGES])
    assert refused(lambda: spec(graph=G, leader=(1, 0)), cdr.SpecError).field.startswith("graph.agents[")
    for w in (float("nan"), float("inf"), 0.0, -1.0, "2", True, None):
        G = nx.DiGraph()
        G.add_nodes_from(range(1, 6))
        G.add_edges_from(EDGES, weight=w)
        err = refused(lambda: spec(graph=G), cdr.SpecError)
        assert err.field == "graph.edges[0]" and err.exit_code == 2, w
    G = nx.DiGraph(EDGES)
    G.add_node("1")  # 1 and "1" would both be agent '1'
    assert "duplicate agent" in refused(lambda: spec(graph=G), cdr.SpecError).message


def test_every_scipy_sparse_format_is_the_same_spec():
    from cdr_design.spec import spec_sha256

    ref = spec_sha256(spec())
    for fmt in ("coo", "csc", "csr", "lil", "dok", "bsr", "dia"):
        for kind in ("matrix", "array"):
            assert spec_sha256(spec(graph=getattr(sp, f"{fmt}_{kind}")(adjacency()))) == ref, (fmt, kind)


def test_models_that_are_not_continuous_statespaces_name_system_a():
    import control

    A, B, S, F = arrays()
    for model in (control.tf([1], [1, 2, 3]), control.ss(A, B, np.eye(4), 0, True), control.frd([1, 2], [1, 2])):
        err = refused(lambda: cdr.Spec.from_matrices(model, None, S, F=F, graph=EDGES, mode="leaderless"),
                      cdr.SpecError)
        assert (err.field, err.exit_code) == ("system.A", 2)
    two_inputs = control.ss(A, np.hstack([B, B]), np.eye(4), 0)
    err = refused(lambda: cdr.Spec.from_matrices(two_inputs, None, S, F=F, graph=EDGES, mode="leaderless"))
    assert err.field == "system.F" and "m = 2" in err.message


def test_simulation_options_refused_by_name(paper):
    for kw, field in ((dict(horizon=0), "horizon"), (dict(horizon=1e300), "horizon"), (dict(method=None), "method"),
                      (dict(x0=np.zeros(20)), "x0"), (dict(w0=np.full((5, 2), np.nan)), "w0[0][0]")):
        err = refused(lambda: cdr.simulate(paper, **kw))
        assert (err.field, err.exit_code) == (field, 2), kw


def test_a_tampered_document_is_not_simulated_and_verify_reports_it(paper):
    doc = copy.deepcopy(paper.document())
    doc["gains"]["G_x"][0][0] *= 1.5
    report = cdr.verify(doc)
    assert not report.ok and "observer.G" in [c.key for c in report.failed]
    assert refused(lambda: cdr.simulate(doc), cdr.CertificateError).exit_code == 1


def test_plot_never_shows_and_leaves_no_pyplot_figure_open(paper, monkeypatch):
    import matplotlib.pyplot as plt

    def show(*args, **kwargs):
        raise AssertionError("plot() called show()")

    monkeypatch.setattr(plt, "show", show)
    before = set(plt.get_fignums())
    figures = cdr.simulate(paper, horizon=2).plot()
    assert len(figures) >= 1 and set(plt.get_fignums()) == before


def test_library_calls_print_nothing(paper, tmp_path, capfd):
    d = cdr.design(spec())
    report = cdr.verify(d.save(tmp_path / "g.json"), exact=True)
    run = cdr.simulate(report, horizon=2)
    d.report(), run.plot(), d.to_statespace("observer_error")
    assert report.ok and capfd.readouterr() == ("", "")


def test_cdr_verify_and_cdr_verify_fail_the_same_checks(paper, tmp_path):
    from typer.testing import CliRunner

    from cdr_design.cli.verify import app

    bad = copy.deepcopy(paper.document())
    bad["gains"]["c"] = 0.5  # below every route's c_min (Lemma 3's is 9.31)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(bad))
    ours = cdr.verify(path)
    cli = CliRunner().invoke(app, [str(path), "--certificates-only"])
    assert not ours.ok and cli.exit_code == 1
    assert f"{len(ours.failed)} failed" in cli.output and "gains.c" in [c.key for c in ours.failed]


# ----------------------------------------------------------------------------- defects


@pytest.mark.parametrize("value", [5, [1]])
def test_simulation_keyword_that_is_not_a_mapping_is_a_spec_error(value):
    err = refused(lambda: spec(simulation=value))
    assert (err.field, err.exit_code) == ("simulation", 2)


def test_an_array_like_object_is_read_as_its_array():
    class Frame:  # what pandas.DataFrame offers numpy
        def __init__(self, a):
            self._a = a

        def __array__(self, dtype=None, copy=None):
            return self._a if dtype is None else self._a.astype(dtype)

    assert np.array_equal(spec(A=Frame(arrays()[0])).system.A, arrays()[0])


def test_an_edge_that_is_not_a_pair_is_named_by_its_index():
    assert refused(lambda: spec(graph=[1, 2, 3]), cdr.SpecError).field == "graph.edges[0]"


def test_a_sparse_adjacency_takes_agent_names_like_a_dense_one():
    from cdr_design.spec import spec_sha256

    names = list("abcde")
    dense = spec(graph=adjacency(), agents=names, leader="a")
    assert spec_sha256(spec(graph=sp.csr_array(adjacency()), agents=names, leader="a")) == spec_sha256(dense)


def test_a_negative_sparse_adjacency_entry_is_named_as_the_dense_one():
    negative = adjacency()
    negative[1, 0] = -1.0
    dense = refused(lambda: spec(graph=negative), cdr.SpecError)
    sparse = refused(lambda: spec(graph=sp.csr_array(negative)), cdr.SpecError)
    assert sparse.field == dense.field == "graph.adjacency[1][0]"


def test_a_complex_sparse_adjacency_is_refused_silently(capfd):
    weights = adjacency().astype(complex)
    weights[1, 0] = 1 + 2j
    err = refused(lambda: spec(graph=sp.csr_array(weights)), cdr.SpecError)
    assert err.field.startswith("graph.adjacency") and err.exit_code == 2
    assert capfd.readouterr().err == ""


@pytest.mark.parametrize("path", [3, None, b"gains.json"])
def test_save_to_a_non_path_is_an_output_error(paper, path):
    err = refused(lambda: paper.save(path), cdr.OutputError)
    assert (err.field, err.exit_code) == ("path", 2)


@pytest.mark.parametrize("where, value", [("K", np.zeros((1, 4))), ("c", float("nan")), ("c", {10.0})])
def test_verify_of_a_dict_that_is_not_json_is_field_named(paper, where, value):
    doc = copy.deepcopy(paper.document())
    doc["gains"][where] = value
    err = refused(lambda: cdr.verify(doc))
    assert err.exit_code == 2 and err.field.startswith("gains")


def test_verify_of_json_text_verifies_it(paper):
    # the review found the text taken as a path (a 7 kB "file name too long" error); the
    # lead's decision: a str that is a JSON document is verified as one
    assert cdr.verify(json.dumps(paper.document())).ok
    err = refused(lambda: cdr.verify("{not json"))
    assert err.exit_code == 2 and len(str(err)) <= 1000


@pytest.mark.parametrize("given", ["Spec", "dict"])
def test_verify_spec_that_is_not_a_path_is_accepted_or_named(paper, given):
    other = paper.spec if given == "Spec" else YF22
    try:
        report = cdr.verify(paper, spec=other)
    except cdr.CdrError as err:
        assert (err.field, err.exit_code) == ("spec", 2)
    else:
        assert report.ok  # the paper's gains are for that spec


@pytest.mark.parametrize("horizon", ["5", [2.0], 2 + 0j])
def test_a_horizon_that_is_not_a_number_is_an_input_error(paper, horizon):
    err = refused(lambda: cdr.simulate(paper, horizon=horizon))
    assert (err.field, err.exit_code) == ("horizon", 2)


def test_a_boolean_horizon_is_refused(paper):
    err = refused(lambda: cdr.simulate(paper, horizon=True))
    assert (err.field, err.exit_code) == ("horizon", 2)


def test_a_progress_that_is_not_callable_is_an_input_error(paper):
    err = refused(lambda: cdr.simulate(paper, horizon=1, progress=3))
    assert (err.field, err.exit_code) == ("progress", 2)


def test_a_failing_document_names_its_source(paper):
    doc = copy.deepcopy(paper.document())
    doc["gains"]["c"] = 0.01
    err = refused(lambda: cdr.simulate(doc), cdr.CertificateError)
    assert err.field == "source" and err.exit_code == 1


def test_the_gains_handed_out_are_read_only_arrays():
    d = cdr.design(spec())
    gains = d.gains
    assert isinstance(gains["K"], np.ndarray) and gains["K"].shape == (1, 4) and gains["G_w"].shape == (2, 4)
    with pytest.raises(TypeError):
        gains["c"] = 99.0
    with pytest.raises(ValueError, match="read-only"):
        gains["K"][0, 0] = 1.0
    assert d.document()["gains"]["c"] == 10.0 and d.document()["gains"]["K"][0][0] == 0.0
    assert np.array_equal(gains["G_x"], np.array(d.document()["gains"]["G_x"]))
