"""Tests for cdr_design.spec: validation, normalised round trip, hashing, speed."""

from __future__ import annotations

import hashlib
import json

import numpy as np
import pytest
import yaml

from cdr_design.errors import SpecError
from cdr_design.spec import (
    DesignSpec,
    Graph,
    Mode,
    Recipe,
    SimulationSpec,
    Spec,
    System,
    load_spec,
    parse_spec,
    spec_sha256,
)
from cdr_design.spec.yamlio import load_yaml

YF22 = """\
name: yf22-formation
system:
  A: [[-0.284, -23.096, 2.420, 9.913], [0, -4.117, 0.843, 0.272], [0, -33.884, -8.263, -19.543], [0, 0, 1, 0]]
  B: [[20.168], [0.544], [-39.085], [0]]
  S: [[0, 2.0], [-2.0, 0]]      # exosystem, s x s
  F: [[1, 0]]
  states: [V, alpha, q, theta]
graph:
  agents: 5
  edges: [[1, 2], [3, 2], [5, 3], [2, 4], [4, 5]]
design:
  mode: leader-follower
  leader: 1
  K: auto
  c: 10
  recipe: auto
simulation:
  horizon: 40
  seed: 0
  x0: null
  tolerance: 1e-3
  samples: 401
"""

A_YF22 = [
    [-0.284, -23.096, 2.420, 9.913],
    [0, -4.117, 0.843, 0.272],
    [0, -33.884, -8.263, -19.543],
    [0, 0, 1, 0],
]
B_YF22 = [[20.168], [0.544], [-39.085], [0]]


def doc() -> dict:
    """A fresh YF-22 document (a plain dict) to mutate."""
    return load_yaml(YF22, "yf22.yaml")


def spec_error(d: object) -> SpecError:
    with pytest.raises(SpecError) as info:
        parse_spec(d)
    return info.value


def round_trip(spec: Spec) -> Spec:
    again = parse_spec(spec.normalised())
    assert again == spec
    assert again.normalised() == spec.normalised()
    assert spec_sha256(again) == spec_sha256(spec)
    return again


# ----------------------------------------------------------------- valid spec


def test_yf22_parses_to_the_right_shapes(tmp_path):
    p = tmp_path / "yf22.yaml"
    p.write_text(YF22, encoding="utf-8")
    spec = load_spec(p)
    sy = spec.system
    assert spec.name == "yf22-formation" and spec.description is None
    assert spec.source == str(p)
    assert (sy.n, sy.m, sy.s) == (4, 1, 2)
    assert sy.A.shape == (4, 4) and sy.B.shape == (4, 1) and sy.S.shape == (2, 2)
    assert sy.F.shape == (1, 2) and sy.D.shape == (4, 2)
    for arr in (sy.A, sy.B, sy.S, sy.F, sy.D):
        assert arr.dtype == np.float64
        assert not arr.flags.writeable
    np.testing.assert_array_equal(sy.A, np.array(A_YF22))
    np.testing.assert_array_equal(sy.D, np.array(B_YF22) @ np.array([[1.0, 0.0]]))
    assert sy.f_given and not sy.d_given
    assert sy.states == ("V", "alpha", "q", "theta") and sy.inputs is None


def test_yf22_graph_design_simulation():
    spec = parse_spec(doc())
    g = spec.graph
    assert g.agents == ("1", "2", "3", "4", "5")
    assert (g.N, g.E) == (5, 5)
    # sorted by (receiver, sender); "to" receives "from"
    np.testing.assert_array_equal(g.receivers, [1, 1, 2, 3, 4])
    np.testing.assert_array_equal(g.senders, [0, 2, 4, 1, 3])
    np.testing.assert_array_equal(g.weights, np.ones(5))
    assert g.senders.dtype == np.int64 and g.receivers.dtype == np.int64
    adj = g.adjacency()
    assert adj.shape == (5, 5) and adj.format == "csr"
    expected = np.zeros((5, 5))
    for frm, to in [(1, 2), (3, 2), (5, 3), (2, 4), (4, 5)]:
        expected[to - 1, frm - 1] = 1.0
    np.testing.assert_array_equal(adj.toarray(), expected)
    assert g.index_of("3") == 2 and g.index_of(3) == 2
    with pytest.raises(KeyError):
        g.index_of("9")

    d = spec.design
    assert d.mode is Mode.LEADER_FOLLOWER and d.leader == 0
    assert d.K == "auto" and d.c == 10.0 and d.c0 is None and d.recipe is Recipe.AUTO

    sim = spec.simulation
    assert sim.horizon == 40.0 and sim.seed == 0 and sim.samples == 401
    assert sim.tolerance == 0.001 and type(sim.tolerance) is float
    assert sim.x0 is None and sim.w0 is None


def test_defaults():
    d = doc()
    del d["simulation"]
    del d["design"]["leader"], d["design"]["c"], d["design"]["K"], d["design"]["recipe"]
    spec = parse_spec(d)
    assert spec.simulation == SimulationSpec()
    assert spec.design == DesignSpec(mode=Mode.LEADER_FOLLOWER, leader=0)
    assert spec.simulation.tolerance == 1e-3 and spec.simulation.horizon == 40.0


def test_c0_accepted_but_unused_outside_adaptive_mode():
    # the spec contract's example has c0: 1.0 in a leader-follower spec
    d = doc()
    d["design"]["c0"] = 1.0
    spec = parse_spec(d)
    assert spec.design.c0 == 1.0
    assert parse_spec(spec.normalised()) == spec


def test_adaptive_mode_defaults_c0():
    d = doc()
    d["design"] = {"mode": "adaptive"}
    spec = parse_spec(d)
    assert spec.design.c0 == 1.0 and spec.design.leader is None and spec.design.c is None
    d["design"]["c0"] = 2.5
    assert parse_spec(d).design.c0 == 2.5


def test_named_agents_and_weights():
    d = doc()
    d["graph"] = {"agents": ["lead", "w1", 7], "edges": [["lead", "w1", 2.5], [7, "w1"], ["w1", "7", 0.5]]}
    d["design"]["leader"] = "lead"
    spec = parse_spec(d)
    g = spec.graph
    assert g.agents == ("lead", "w1", "7")
    np.testing.assert_array_equal(g.receivers, [1, 1, 2])
    np.testing.assert_array_equal(g.senders, [0, 2, 1])
    np.testing.assert_array_equal(g.weights, [2.5, 1.0, 0.5])
    assert spec.design.leader == 0


def test_matrix_K_and_initial_states():
    d = doc()
    d["design"]["K"] = [[0.1, 0.2, 0.3, 0.4]]
    d["simulation"]["x0"] = [[1, 2, 3, 4]] * 5
    d["simulation"]["w0"] = [[1, 0]] * 5
    spec = parse_spec(d)
    assert spec.design.K.shape == (1, 4) and not spec.design.K.flags.writeable
    assert spec.simulation.x0.shape == (5, 4) and spec.simulation.w0.shape == (5, 2)


def test_d_only_gives_least_squares_f():
    d = doc()
    del d["system"]["F"]
    d["system"]["D"] = [[20.168, 0], [0.544, 0], [-39.085, 0], [0, 0]]
    sy = parse_spec(d).system
    assert sy.d_given and not sy.f_given
    np.testing.assert_allclose(sy.F, [[1.0, 0.0]], atol=1e-12)
    np.testing.assert_array_equal(sy.D, np.array(d["system"]["D"], dtype=float))


def test_d_not_in_range_of_b_is_kept_for_the_assumptions_module():
    d = doc()
    del d["system"]["F"]
    d["system"]["D"] = [[1, 0], [0, 1], [0, 0], [0, 0]]
    sy = parse_spec(d).system
    assert sy.F.shape == (1, 2)
    assert np.linalg.norm(sy.D - sy.B @ sy.F) > 0.1  # not judged here


def test_f_and_d_consistent_accepted_inconsistent_refused():
    d = doc()
    d["system"]["D"] = (np.array(B_YF22) @ np.array([[1.0, 0.0]])).tolist()
    sy = parse_spec(d).system
    assert sy.f_given and sy.d_given
    d["system"]["D"][0][0] += 1e-3
    err = spec_error(d)
    assert err.field == "system.D" and "does not equal B F" in str(err)


# ------------------------------------------------------------ bad input: types


def test_bool_where_number_expected_in_design_c():
    text = YF22.replace("  c: 10\n", "  c: yes\n")
    err = spec_error(load_yaml(text, "x"))
    assert err.field == "design.c"
    assert "boolean" in str(err)


def test_bool_entry_in_matrix():
    text = YF22.replace("A: [[-0.284,", "A: [[true,")
    err = spec_error(load_yaml(text, "x"))
    assert err.field == "system.A[0][0]"
    assert "expected a number" in str(err) and "boolean" in str(err)


def test_duplicate_key_through_load_spec(tmp_path):
    p = tmp_path / "dup.yaml"
    p.write_text(YF22.replace("  c: 10\n", "  c: 10\n  c: 11\n"), encoding="utf-8")
    with pytest.raises(SpecError) as info:
        load_spec(p)
    assert info.value.field == "design.c"
    assert "duplicate key 'c'" in str(info.value)


def test_wrong_shape_message_is_exact():
    d = doc()
    d["system"]["B"] = [[20.168], [0.544], [-39.085]]
    err = spec_error(d)
    assert err.field == "system.B"
    assert str(err) == "system.B: expected 4 rows to match A (4 x 4), found 3"


def test_one_d_B_is_refused_not_transposed():
    d = doc()
    d["system"]["B"] = [20.168, 0.544, -39.085, 0]
    err = spec_error(d)
    assert err.field == "system.B"
    assert "list of rows" in str(err)
    assert "[[20.168], [0.544], ...]" in str(err)


def test_one_d_F_is_refused():
    d = doc()
    d["system"]["F"] = [1, 0]
    err = spec_error(d)
    assert err.field == "system.F" and "[[1, 0]]" in str(err)


def _set(path, value):
    """Mutator that sets doc[path...] = value."""

    def mutate(d):
        node = d
        for key in path[:-1]:
            node = node[key]
        node[path[-1]] = value

    return mutate


def _delete(path):
    def mutate(d):
        node = d
        for key in path[:-1]:
            node = node[key]
        del node[path[-1]]

    return mutate


def _append_edge(edge):
    return lambda d: d["graph"]["edges"].append(edge)


def _adjacency(matrix):
    def mutate(d):
        del d["graph"]["edges"]
        d["graph"]["adjacency"] = matrix

    return mutate


def _entry(i, j, value):
    """Mutator that sets one entry of system.A."""
    return lambda d: d["system"]["A"][i].__setitem__(j, value)


def _adjacency_with(i, j, value):
    """Mutator that replaces the edges by a 5 x 5 adjacency, zero but for [i][j]."""
    matrix = [[0] * 5 for _ in range(5)]
    matrix[i][j] = value
    return _adjacency(matrix)


BAD = [
    # unknown and missing keys
    ("unknown top key", _set(("nmae",), "x"), "nmae", "allowed keys are name"),
    ("unknown system key", _set(("system", "E"), [[1]]), "system.E", "allowed keys are A, B, S"),
    ("unknown graph key", _set(("graph", "nodes"), 5), "graph.nodes", "unknown key 'nodes'"),
    ("unknown design key", _set(("design", "gain"), 1), "design.gain", "unknown key 'gain'"),
    ("unknown simulation key", _set(("simulation", "T"), 1), "simulation.T", "unknown key 'T'"),
    ("missing name", _delete(("name",)), "name", "missing"),
    ("missing system", _delete(("system",)), "system", "missing"),
    ("missing graph", _delete(("graph",)), "graph", "missing"),
    ("missing design", _delete(("design",)), "design", "missing"),
    ("missing A", _delete(("system", "A")), "system.A", "missing"),
    ("missing S", _delete(("system", "S")), "system.S", "missing"),
    ("missing F and D", _delete(("system", "F")), "system.F", "give F"),
    ("missing agents", _delete(("graph", "agents")), "graph.agents", "missing"),
    ("missing edges", _delete(("graph", "edges")), "graph.edges", "adjacency"),
    ("missing mode", _delete(("design", "mode")), "design.mode", "missing"),
    ("edges and adjacency", _set(("graph", "adjacency"), [[0] * 5] * 5), "graph", "not both"),
    ("section not a mapping", _set(("system",), [1, 2]), "system", "expected a mapping"),
    # name
    ("empty name", _set(("name",), ""), "name", "non-empty string"),
    ("numeric name", _set(("name",), 5), "name", "expected a string"),
    ("description not str", _set(("description",), 3), "description", "expected a string"),
    # matrices
    ("A not square", _set(("system", "A"), [[1, 2, 3], [4, 5, 6]]), "system.A", "square"),
    ("A ragged", _set(("system", "A"), [[1, 2], [3]]), "system.A[1]", "same length"),
    ("A empty", _set(("system", "A"), []), "system.A", "non-empty"),
    ("A scalar", _set(("system", "A"), 3), "system.A", "list of rows"),
    ("A string entry", _entry(1, 2, "abc"), "system.A[1][2]", "found 'abc'"),
    ("A quoted number", _entry(0, 1, "1e-3"), "system.A[0][1]", "expected a number"),
    ("A nan", _entry(2, 0, float("nan")), "system.A[2][0]", "finite"),
    ("A inf", _entry(0, 3, float("inf")), "system.A[0][3]", "finite"),
    ("A minus inf", _entry(0, 3, float("-inf")), "system.A[0][3]", "finite"),
    ("A null entry", _entry(0, 0, None), "system.A[0][0]", "found null"),
    ("A list entry", _entry(0, 0, [1]), "system.A[0][0]", "expected a number"),
    ("B no columns", _set(("system", "B"), [[], [], [], []]), "system.B[0]", "non-empty row"),
    ("S not square", _set(("system", "S"), [[0, 1]]), "system.S", "square"),
    ("F wrong rows", _set(("system", "F"), [[1, 0], [0, 1]]), "system.F", "expected 1 row to match"),
    ("F wrong cols", _set(("system", "F"), [[1, 0, 0]]), "system.F", "expected 2 columns to match S"),
    ("D wrong rows", _set(("system", "D"), [[1, 0]] * 3), "system.D", "expected 4 rows"),
    ("states wrong count", _set(("system", "states"), ["a", "b"]), "system.states", "expected 4 names"),
    ("states repeated", _set(("system", "states"), ["a", "b", "a", "c"]), "system.states[2]", "duplicate"),
    ("states not str", _set(("system", "states"), ["a", "b", 3, "c"]), "system.states[2]", "string"),
    ("inputs wrong count", _set(("system", "inputs"), ["u", "v"]), "system.inputs", "expected 1 name"),
    # graph
    ("one agent", _set(("graph", "agents"), 1), "graph.agents", "at least 2"),
    ("bool agents", _set(("graph", "agents"), True), "graph.agents", "boolean"),
    ("float agents", _set(("graph", "agents"), 5.0), "graph.agents", "expected a number of agents"),
    ("duplicate agent names", _set(("graph", "agents"), [1, 2, "2"]), "graph.agents[2]", "duplicate"),
    ("bool agent name", _set(("graph", "agents"), ["a", True]), "graph.agents[1]", "agent name"),
    ("unknown agent", _append_edge([6, 1]), "graph.edges[5]", "unknown agent '6'"),
    ("unknown agent range", _append_edge([1, 0]), "graph.edges[5]", "agents are 1..5"),
    ("negative weight", _append_edge([1, 3, -1.0]), "graph.edges[5]", "weight > 0"),
    ("zero weight", _append_edge([1, 3, 0]), "graph.edges[5]", "weight > 0"),
    ("bool weight", _append_edge([1, 3, True]), "graph.edges[5]", "boolean"),
    ("self-loop", _append_edge([3, 3]), "graph.edges[5]", "self-loop"),
    ("duplicate edge", _append_edge([3, 2]), "graph.edges[5]", "graph.edges[1]"),
    ("edge too long", _append_edge([1, 3, 1, 1]), "graph.edges[5]", "[from, to, weight]"),
    ("edge not a list", _append_edge("1-3"), "graph.edges[5]", "[from, to]"),
    ("edges not a list", _set(("graph", "edges"), 5), "graph.edges", "expected a list"),
    ("adjacency wrong size", _adjacency([[0, 1], [1, 0]]), "graph.adjacency", "5 x 5"),
    ("adjacency negative", _adjacency_with(1, 0, -1), "graph.adjacency[1][0]", ">= 0"),
    ("adjacency diagonal", _adjacency_with(2, 2, 2), "graph.adjacency[2]", "self-loop"),
    ("adjacency nan", _adjacency_with(2, 1, float("nan")), "graph.adjacency[2][1]", "finite"),
    # design
    ("bad mode", _set(("design", "mode"), "lf"), "design.mode", "leaderless, adaptive, leader-follower"),
    ("leader unknown", _set(("design", "leader"), 9), "design.leader", "unknown agent '9'"),
    ("leader in leaderless", _set(("design", "mode"), "leaderless"), "design.leader", "only allowed in"),
    ("K unknown word", _set(("design", "K"), "place"), "design.K", "auto, zero, lqr"),
    ("K wrong shape", _set(("design", "K"), [[1, 2, 3]]), "design.K", "expected 4 columns"),
    ("K bool", _set(("design", "K"), False), "design.K", "boolean"),
    ("c negative", _set(("design", "c"), -1), "design.c", "> 0"),
    ("c zero", _set(("design", "c"), 0), "design.c", "> 0"),
    ("c string", _set(("design", "c"), "ten"), "design.c", "found 'ten'"),
    ("c inf", _set(("design", "c"), float("inf")), "design.c", "finite"),
    ("c0 negative outside adaptive", _set(("design", "c0"), -1.0), "design.c0", "> 0"),
    ("recipe unknown", _set(("design", "recipe"), "best"), "design.recipe", "paper"),
    # simulation
    ("horizon zero", _set(("simulation", "horizon"), 0), "simulation.horizon", "> 0"),
    ("horizon string", _set(("simulation", "horizon"), "abc"), "simulation.horizon", "found 'abc'"),
    ("seed negative", _set(("simulation", "seed"), -1), "simulation.seed", ">= 0"),
    ("seed bool", _set(("simulation", "seed"), True), "simulation.seed", "boolean"),
    ("seed float", _set(("simulation", "seed"), 1.5), "simulation.seed", "integer"),
    ("tolerance one", _set(("simulation", "tolerance"), 1.0), "simulation.tolerance", "(0, 1)"),
    ("tolerance zero", _set(("simulation", "tolerance"), 0), "simulation.tolerance", "(0, 1)"),
    ("samples one", _set(("simulation", "samples"), 1), "simulation.samples", ">= 2"),
    ("x0 wrong rows", _set(("simulation", "x0"), [[0] * 4] * 3), "simulation.x0", "expected 5 rows"),
    ("x0 wrong cols", _set(("simulation", "x0"), [[0] * 3] * 5), "simulation.x0", "expected 4 columns"),
    ("w0 wrong cols", _set(("simulation", "w0"), [[0] * 4] * 5), "simulation.w0", "expected 2 columns"),
    ("simulation not a mapping", _set(("simulation",), 5), "simulation", "expected a mapping"),
]


@pytest.mark.parametrize("label, mutate, field, fragment", BAD, ids=[b[0] for b in BAD])
def test_bad_input(label, mutate, field, fragment):
    d = doc()
    mutate(d)
    err = spec_error(d)
    assert err.field == field, str(err)
    assert fragment in str(err), str(err)
    assert str(err).startswith(f"{field}: ")
    assert "\n" not in str(err)


def test_c_refused_in_adaptive_mode_mentions_c0():
    d = doc()
    d["design"] = {"mode": "adaptive", "c": 5}
    err = spec_error(d)
    assert err.field == "design.c" and "c0" in str(err)


def test_recipe_refused_outside_leader_follower():
    d = doc()
    d["design"] = {"mode": "leaderless", "recipe": "paper"}
    assert spec_error(d).field == "design.recipe"


def test_top_level_not_a_mapping():
    err = spec_error([1, 2])
    assert "expected a mapping" in str(err)


def test_empty_file_and_non_yaml_through_load_spec(tmp_path):
    empty = tmp_path / "empty.yaml"
    empty.write_text("", encoding="utf-8")
    with pytest.raises(SpecError) as info:
        load_spec(empty)
    assert info.value.field == str(empty) and "the document is empty" in info.value.message

    garbage = tmp_path / "garbage.yaml"
    garbage.write_text("name: [unclosed\n  {: : :\n", encoding="utf-8")
    with pytest.raises(SpecError) as info:
        load_spec(garbage)
    assert info.value.field == str(garbage) and info.value.message.startswith("not valid YAML")

    prose = tmp_path / "prose.yaml"
    prose.write_text("This is not a spec, just a sentence.\n", encoding="utf-8")
    with pytest.raises(SpecError) as info:
        load_spec(prose)
    assert "mapping" in str(info.value)


# ------------------------------------------------------ normalised round trip


def test_round_trip_yf22_is_exact():
    spec = parse_spec(doc(), "yf22.yaml")
    norm = spec.normalised()
    json.dumps(norm, allow_nan=False)  # JSON-able
    again = round_trip(spec)
    assert again.source == "<spec>"  # source is not compared


def test_round_trip_through_json_text():
    spec = parse_spec(doc())
    text = json.dumps(spec.normalised(), sort_keys=True, allow_nan=False)
    assert parse_spec(json.loads(text)) == spec


def test_round_trip_through_yaml_text():
    spec = parse_spec(doc())
    text = yaml.safe_dump(spec.normalised(), default_flow_style=None, sort_keys=False)
    assert parse_spec(load_yaml(text, "n.yaml")) == spec


def test_round_trip_variants():
    variants = []
    d = doc()
    del d["system"]["F"]
    d["system"]["D"] = [[1, 0.3], [0.2, 1], [0, 0.7], [0.1, 0]]  # not in range(B)
    variants.append(d)
    d = doc()
    d["system"]["D"] = (np.array(B_YF22) @ np.array([[1.0, 0.0]])).tolist()
    d["system"]["inputs"] = ["elevator"]
    d["description"] = "both F and D"
    variants.append(d)
    d = doc()
    d["graph"] = {"agents": ["a", "b", "c"], "adjacency": [[0, 0.5, 0], [1, 0, 2], [0, 3, 0]]}
    d["design"] = {"mode": "adaptive", "c0": 0.3, "K": [[1e-3, 2, 3, 4]]}
    d["simulation"] = {"x0": [[1, 2, 3, 4]] * 3, "w0": [[0.5, -0.5]] * 3, "seed": 7, "samples": 11}
    variants.append(d)
    d = doc()
    d["design"] = {"mode": "leaderless", "K": "lqr", "c": 2.5}
    del d["simulation"]
    variants.append(d)
    d = doc()
    d["design"].update(leader=4, recipe="optimal")
    d["graph"]["edges"] = [[1, 2, 0.1], [3, 2, 1e-3], [5, 3, 7], [2, 4], [4, 5, 2.2]]
    variants.append(d)
    for d in variants:
        spec = parse_spec(d)
        again = round_trip(spec)
        assert again.system.f_given == spec.system.f_given
        assert again.system.d_given == spec.system.d_given
        np.testing.assert_array_equal(again.system.F, spec.system.F)


def test_normalised_keeps_only_the_given_F_or_D():
    d = doc()
    del d["system"]["F"]
    d["system"]["D"] = [[1, 0], [0, 1], [0, 0], [0, 0]]
    norm = parse_spec(d).normalised()
    assert norm["system"]["F"] is None
    assert norm["system"]["D"] == [[1.0, 0.0], [0.0, 1.0], [0.0, 0.0], [0.0, 0.0]]
    norm = parse_spec(doc()).normalised()
    assert norm["system"]["F"] == [[1.0, 0.0]] and norm["system"]["D"] is None


def test_normalised_form():
    norm = parse_spec(doc()).normalised()
    assert set(norm) == {"name", "description", "system", "graph", "design", "simulation"}
    assert norm["graph"] == {
        "agents": ["1", "2", "3", "4", "5"],
        "edges": [["1", "2", 1.0], ["3", "2", 1.0], ["5", "3", 1.0], ["2", "4", 1.0], ["4", "5", 1.0]],
    }
    assert norm["design"] == {
        "mode": "leader-follower",
        "leader": "1",
        "K": "auto",
        "c": 10.0,
        "c0": None,
        "recipe": "auto",
    }
    assert norm["simulation"] == {
        "horizon": 40.0,
        "seed": 0,
        "x0": None,
        "w0": None,
        "tolerance": 0.001,
        "samples": 401,
    }
    assert all(type(x) is float for row in norm["system"]["A"] for x in row)


def test_sha256_is_the_hash_of_the_canonical_json():
    spec = parse_spec(doc())
    # independently: the canonical JSON of the normalised document, written out here
    norm = spec.normalised()
    canonical = json.dumps(norm, sort_keys=True, separators=(",", ":"), allow_nan=False,
                           ensure_ascii=True)
    assert canonical.startswith('{"description":null,"design":{"K":"auto","c":10.0,"c0":null,')
    assert spec_sha256(spec) == hashlib.sha256(canonical.encode("ascii")).hexdigest()


def test_sha256_stable_and_sensitive():
    spec = parse_spec(doc())
    h = spec_sha256(spec)
    assert spec_sha256(parse_spec(doc())) == h
    assert spec_sha256(parse_spec(spec.normalised())) == h
    d = doc()
    d["system"]["A"][1][1] = -4.118
    assert spec_sha256(parse_spec(d)) != h
    d = doc()
    d["system"]["A"][3][2] = 1.0000000000000002  # one ulp
    assert spec_sha256(parse_spec(d)) != h
    for key, value in (("seed", 1), ("samples", 402), ("horizon", 40.5)):
        d = doc()
        d["simulation"][key] = value
        assert spec_sha256(parse_spec(d)) != h, key


def test_sha256_ignores_how_the_yaml_is_written():
    h = spec_sha256(parse_spec(doc()))
    reformatted = """\
# the same problem, written differently: block style, other key order, comments,
# exponents, integers for floats, a quoted name
simulation: {samples: 401, tolerance: 0.001, seed: 0, horizon: 4.0e+1}
design:
  recipe: auto
  c: 1e1
  K: auto
  leader: 1
  mode: leader-follower
graph:
  edges:
    - [4, 5]
    - [1, 2]
    - [2, 4]
    - [5, 3]
    - [3, 2]
  agents: 5
system:
  states: [V, alpha, q, theta]
  F: [[1.0, 0.0]]
  S:
    - [0, 2]
    - [-2, 0]
  B: [[20.168], [0.544], [-39.085], [0]]
  A:
    - [-0.284, -23.096, 2.42, 9.913]
    - [0, -4.117, 0.843, 0.272]
    - [0, -33.884, -8.263, -19.543]
    - [0, 0, 1, 0]
name: "yf22-formation"
"""
    assert spec_sha256(parse_spec(load_yaml(reformatted, "r.yaml"))) == h


def test_sha256_ignores_cosmetics_of_the_input():
    d1 = doc()
    d2 = doc()
    d2["graph"]["edges"] = list(reversed(d2["graph"]["edges"]))  # order does not matter
    d2["system"]["A"] = [[float(x) for x in row] for row in d2["system"]["A"]]  # 0 vs 0.0
    assert spec_sha256(parse_spec(d1)) == spec_sha256(parse_spec(d2))


# ---------------------------------------------------------- adjacency vs edges


def test_adjacency_and_edges_give_equal_graphs():
    edges_doc = doc()
    edges_doc["graph"]["edges"] = [[1, 2], [3, 2, 0.5], [5, 3], [2, 4, 2], [4, 5]]
    adjacency = np.zeros((5, 5))
    for frm, to, *w in edges_doc["graph"]["edges"]:
        adjacency[to - 1, frm - 1] = w[0] if w else 1.0
    adj_doc = doc()
    del adj_doc["graph"]["edges"]
    adj_doc["graph"]["adjacency"] = adjacency.tolist()
    g1 = parse_spec(edges_doc).graph
    g2 = parse_spec(adj_doc).graph
    assert g1 == g2
    for name in ("senders", "receivers", "weights"):
        a, b = getattr(g1, name), getattr(g2, name)
        assert a.dtype == b.dtype
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(g2.adjacency().toarray(), adjacency)


def test_dataclasses_are_frozen():
    spec = parse_spec(doc())
    with pytest.raises(AttributeError):
        spec.name = "other"  # type: ignore[misc]
    with pytest.raises(ValueError):
        spec.system.A[0, 0] = 1.0
    with pytest.raises(ValueError):
        spec.graph.weights[0] = 2.0


def test_direct_construction_freezes_arrays():
    sy = System(A=[[0.0]], B=[[1.0]], S=[[0.0]], F=[[1.0]], D=[[1.0]])
    assert isinstance(sy.A, np.ndarray) and not sy.A.flags.writeable
    g = Graph(agents=("a", "b"), senders=[0], receivers=[1], weights=[1.0])
    assert g.senders.dtype == np.int64 and g.E == 1


# ------------------------------------------------------------------- big graph


def _ring(N: int, chords: tuple[int, ...] = (1, 2, 5)) -> list:
    return [[i + 1, (i + k) % N + 1] for k in chords for i in range(N)]


def test_ten_thousand_agent_ring_parses_and_round_trips():
    # how long this takes is measured by bench/bench.py, not asserted here
    N = 10_000
    d = doc()
    d["graph"] = {"agents": N, "edges": _ring(N)}
    d["simulation"]["x0"] = [[0.1, 0.2, 0.3, 0.4]] * N
    spec = parse_spec(d)
    assert spec.graph.N == N and spec.graph.E == 30_000
    adj = spec.graph.adjacency()
    assert adj.nnz == 30_000
    np.testing.assert_array_equal(np.asarray(adj.sum(axis=1)).ravel(), np.full(N, 3.0))
    again = round_trip(spec)
    assert again.graph.E == 30_000


def test_ten_thousand_agent_ring_from_yaml_file(tmp_path):
    N = 10_000
    lines = YF22.split("graph:")[0]
    edges = ", ".join(f"[{a}, {b}]" for a, b in _ring(N, (1,)))
    text = (
        lines
        + f"graph:\n  agents: {N}\n  edges: [{edges}]\n"
        + "design:\n  mode: leaderless\n"
    )
    p = tmp_path / "ring.yaml"
    p.write_text(text, encoding="utf-8")
    spec = load_spec(p)
    assert spec.graph.N == N and spec.graph.E == N
    assert spec.design.mode is Mode.LEADERLESS


# ------------------------------------------------------ YAML 1.1 booleans as numbers


@pytest.mark.parametrize("word", ["yes", "no", "on", "off", "Yes", "ON", "true", "False"])
@pytest.mark.parametrize("line, replacement, field", [
    ("  c: 10\n", "  c: {w}\n", "design.c"),
    ("  horizon: 40\n", "  horizon: {w}\n", "simulation.horizon"),
    ("  samples: 401\n", "  samples: {w}\n", "simulation.samples"),
    ("  seed: 0\n", "  seed: {w}\n", "simulation.seed"),
    ("  tolerance: 1e-3\n", "  tolerance: {w}\n", "simulation.tolerance"),
    ("  agents: 5\n", "  agents: {w}\n", "graph.agents"),
    ("[[1, 2], [3, 2],", "[[1, 2, {w}], [3, 2],", "graph.edges[0]"),
    ("S: [[0, 2.0],", "S: [[0, {w}],", "system.S[0][1]"),
])
def test_yaml_booleans_are_refused_where_numbers_belong(word, line, replacement, field):
    assert line in YF22
    err = spec_error(load_yaml(YF22.replace(line, replacement.format(w=word)), "x"))
    assert err.field == field, str(err)
    value = "true" if word.lower() in ("yes", "on", "true") else "false"
    assert f"the boolean {value}" in err.message, err.message


# --------------------------------------------------------- adjacency without a count


def _adjacency_doc(matrix, agents=None):
    d = doc()
    d["graph"] = {"adjacency": matrix} if agents is None else {"agents": agents, "adjacency": matrix}
    return d


ADJ4 = [[0, 0, 0, 0], [1, 0, 0, 0], [0, 2.5, 0, 0], [1, 0, 1, 0]]


def test_adjacency_without_agents_infers_them():
    spec = parse_spec(_adjacency_doc(ADJ4))
    g = spec.graph
    assert g.agents == ("1", "2", "3", "4")
    np.testing.assert_array_equal(g.receivers, [1, 2, 3, 3])
    np.testing.assert_array_equal(g.senders, [0, 1, 0, 2])
    np.testing.assert_array_equal(g.weights, [1.0, 2.5, 1.0, 1.0])
    np.testing.assert_array_equal(g.adjacency().toarray(), np.array(ADJ4, dtype=float))
    assert spec.design.leader == 0
    again = round_trip(spec)
    assert again.normalised()["graph"]["agents"] == ["1", "2", "3", "4"]
    assert parse_spec(_adjacency_doc(ADJ4, agents=4)) == spec  # the same as with the count


def test_adjacency_with_a_wrong_count_names_both_sizes():
    err = spec_error(_adjacency_doc(ADJ4, agents=5))
    assert err.field == "graph.adjacency"
    assert err.message.startswith("graph.agents gives 5 agents (a count), so expected a 5 x 5 matrix")
    assert "found 4 x 4" in err.message and "leave graph.agents out" in err.message


def test_adjacency_with_a_wrong_name_list_names_both_sizes():
    err = spec_error(_adjacency_doc(ADJ4, agents=["a", "b", "c"]))
    assert err.field == "graph.adjacency"
    assert err.message.startswith("graph.agents gives 3 agents (a list of names), so expected a 3 x 3")
    assert "found 4 x 4" in err.message


def test_adjacency_with_names_uses_them():
    d = _adjacency_doc(ADJ4, agents=["a", "b", "c", "d"])
    d["design"]["leader"] = "a"
    spec = parse_spec(d)
    assert spec.graph.agents == ("a", "b", "c", "d")
    round_trip(spec)


@pytest.mark.parametrize("matrix, fragment", [
    ([[0, 1, 0], [1, 0, 0]], "expected a square N x N matrix"),
    ([[0]], "expected at least 2 agents"),
])
def test_adjacency_without_agents_must_be_square_and_of_two_agents(matrix, fragment):
    err = spec_error(_adjacency_doc(matrix))
    assert err.field == "graph.adjacency" and fragment in err.message


def test_neither_agents_nor_adjacency():
    d = doc()
    del d["graph"]["agents"]
    err = spec_error(d)
    assert err.field == "graph.agents"
    assert err.message.startswith("required key missing")
    assert "only when graph.adjacency is given" in err.message


def _adjacency_yaml(entry: str, block: bool) -> str:
    """YF22 with ADJ4 as its graph, written as YAML text, ``entry`` in row 1, column 2."""
    rows = [[str(x) for x in row] for row in ADJ4]
    rows[1][2] = entry
    body = "".join(f"    - [{', '.join(r)}]\n" for r in rows) if block else \
        "    [" + ", ".join(f"[{', '.join(r)}]" for r in rows) + "]\n"
    graph = YF22[YF22.index("graph:"):YF22.index("design:")]
    return YF22.replace(graph, "graph:\n  adjacency:\n" + body).replace("  leader: 1\n", "")


@pytest.mark.parametrize("block", [False, True])
@pytest.mark.parametrize("entry", ["-1e-400", "1e-400", "1.0E-401", "-0." + "0" * 330 + "5"])
def test_an_adjacency_entry_that_underflows_is_refused_as_written(tmp_path, entry, block):
    """The float of -1e-400 is -0.0 (>= 0, so no edge) and of 1e-400 0.0 (no edge), where the
    number written is a weight outside WEIGHT_RANGE (the exact reader saw a negative weight,
    or an edge): refused by cdr-design as the edge-list form refuses it, nothing written."""
    from typer.testing import CliRunner

    from cdr_design.cli.design import app

    path = tmp_path / "spec.yaml"
    path.write_text(_adjacency_yaml(entry, block))
    with pytest.raises(SpecError) as info:
        load_spec(path)
    err = info.value
    assert err.field == "graph.adjacency[1][2]" and err.exit_code == 2
    assert err.message.startswith("expected 0 (no edge) or a weight between 1e-09 and 1e+09, found " + entry[:37])
    assert "it would read as " + ("-0.0" if entry.startswith("-") else "0.0") in err.message
    out = tmp_path / "gains.json"
    result = CliRunner().invoke(app, [str(path), "-o", str(out)])
    assert result.exit_code == 2 and "graph.adjacency[1][2]" in result.output, result.output
    assert "Traceback" not in result.output and not out.exists()


@pytest.mark.parametrize("entry", ["0", "-0.0", "0e-400", "-0.0e-999", "1e-9"])
def test_an_adjacency_entry_written_as_zero_is_no_edge_and_a_small_weight_is_one(tmp_path, entry):
    path = tmp_path / "spec.yaml"
    path.write_text(_adjacency_yaml(entry, block=True))
    g = load_spec(path).graph
    edges = dict(zip(zip(g.receivers.tolist(), g.senders.tolist()), g.weights.tolist()))
    assert edges.get((1, 2)) == (1e-9 if entry == "1e-9" else None) and len(edges) == 4 + (entry == "1e-9")


@pytest.mark.parametrize("depth", [100, 1100])
def test_a_matrix_nested_past_the_limit_is_bad_input_not_an_internal_error(tmp_path, depth):
    """A: [[[[...1...]]]] 1100 deep ended in exit 3 (json.loads, on the YAML fast path, raised
    RecursionError); now exit 2, one paragraph naming the file and the nesting limit."""
    from typer.testing import CliRunner

    from cdr_design.cli.design import app
    from cdr_design.spec.yamlio import MAX_DEPTH

    path = tmp_path / "spec.yaml"
    path.write_text(YF22.replace(YF22.split("\n")[2], "  A: " + "[" * depth + "1" + "]" * depth))
    with pytest.raises(SpecError) as info:
        load_spec(path)
    assert info.value.field == str(path) and f"more than the limit of {MAX_DEPTH}" in info.value.message
    out = tmp_path / "gains.json"
    result = CliRunner().invoke(app, [str(path), "-o", str(out)])
    assert result.exit_code == 2, result.output
    assert str(path) in result.output and f"limit of {MAX_DEPTH}" in result.output
    assert "Traceback" not in result.output and "internal error" not in result.output and not out.exists()


# ------------------------------------------------------------- the error family


def test_errors_keep_field_and_message_apart():
    err = spec_error(_adjacency_doc(ADJ4, agents=5))
    assert str(err) == f"{err.field}: {err.message}"
    assert not err.message.startswith(err.field)
    moved = err.under("spec")
    assert type(moved) is SpecError
    assert moved.field == "spec.graph.adjacency" and moved.message == err.message


@pytest.mark.parametrize("where, value", [("agents", 10**308), ("samples", 10**400), ("seed", 2**64)])
def test_integers_beyond_int64_are_refused_naming_the_field(yf22_doc, where, value):
    """Found by an adversarial test: 10^308 agents overflowed the memory estimate (exit 3),
    and a seed of 10^400 was accepted by cdr-design but refused by cdr-verify."""
    if where == "agents":
        yf22_doc["graph"]["agents"] = value
        field = "graph.agents"
    else:
        yf22_doc.setdefault("simulation", {})[where] = value
        field = f"simulation.{where}"
    with pytest.raises(SpecError) as err:
        parse_spec(yf22_doc)
    assert err.value.field == field
    assert "expected an integer of at most 9,223,372,036,854,775,807" in err.value.message


# ------------------------------------------------------ edges: column-wise and compact


def _formation(N: int, seed: int = 0) -> list[list[int]]:
    """Each agent 2..N hears 1-3 agents of smaller index (a spanning tree from agent 1),
    seeded: the graph of the bench's formation workload."""
    rng = np.random.default_rng(seed)
    edges = set()
    for i in range(2, N + 1):
        for j in rng.integers(1, i, size=rng.integers(1, 4)):
            edges.add((int(j), i))
    return [list(e) for e in sorted(edges)]


def _formation_doc(N: int) -> dict:
    d = doc()
    d["graph"] = {"agents": N, "edges": _formation(N)}
    return d


def _compact(normalised: dict) -> dict:
    """``normalised`` with its graph's edges as the parallel lists from, to, weight."""
    out = json.loads(json.dumps(normalised))
    edges = out["graph"]["edges"]
    if isinstance(edges, list):
        out["graph"]["edges"] = {"from": [e[0] for e in edges], "to": [e[1] for e in edges],
                                 "weight": [e[2] for e in edges]}
    return out


def _rows(normalised: dict) -> dict:
    """``normalised`` with its graph's edges as [from, to, weight] rows."""
    out = json.loads(json.dumps(normalised))
    edges = out["graph"]["edges"]
    if isinstance(edges, dict):
        out["graph"]["edges"] = [[str(a), str(b), w] for a, b, w in zip(edges["from"], edges["to"], edges["weight"])]
    return out


#: spec_sha256 as the release before the compact encoding computed it (same specs):
#: the hash must not move, or every existing gains file would fail its provenance check.
HASH_BEFORE = {5: "7f361536d9179dac86c2016e77f92cb654010b7c06d6e298466a05e6cef352c5",
               10_000: "35142b1ad01885407f10bd9308352fce3b7aae36dd6908023fe3728ebb963330"}


@pytest.mark.parametrize("N", [5, 10_000])
def test_compact_and_row_edges_round_trip_and_hash_alike(N):
    spec = parse_spec(doc() if N == 5 else _formation_doc(N))
    normalised = spec.normalised()
    assert isinstance(normalised["graph"]["edges"], dict) is (spec.graph.E > 1000)
    if N > 5:  # agents 1..N: the compact form names them by integers, as `agents: N` does
        assert set(map(type, normalised["graph"]["edges"]["from"])) == {int}
    compact, rows = _compact(normalised), _rows(normalised)
    for form in (normalised, compact, rows):
        again = parse_spec(form)
        assert again == spec
        assert again.normalised() == normalised
        assert spec_sha256(again) == spec_sha256(spec)
    canonical = json.dumps(rows, sort_keys=True, separators=(",", ":"), allow_nan=False)
    assert spec_sha256(spec) == hashlib.sha256(canonical.encode()).hexdigest() == HASH_BEFORE[N]


def test_compact_edges_may_leave_out_the_weights():
    d = doc()
    edges = d["graph"]["edges"]
    d["graph"]["edges"] = {"from": [e[0] for e in edges], "to": [e[1] for e in edges]}
    assert parse_spec(d) == parse_spec(doc())


def _with_compact(**columns):
    def mutate(d):
        edges = d["graph"]["edges"]
        d["graph"]["edges"] = {"from": [e[0] for e in edges], "to": [e[1] for e in edges],
                               "weight": [1.0] * len(edges)}
        d["graph"]["edges"].update(columns)
        for key, value in list(columns.items()):
            if value is _DROP:
                del d["graph"]["edges"][key]
    return mutate


_DROP = object()

BAD_COMPACT = [
    ("from not a list", dict(**{"from": 5}), "graph.edges.from", "expected a list of agent names"),
    ("to missing", dict(to=_DROP), "graph.edges.to", "required key missing"),
    ("to too short", dict(to=[2, 2, 3, 4]), "graph.edges.to", "expected 5 entries"),
    ("weight too long", dict(weight=[1.0] * 6), "graph.edges.weight", "expected 5 entries"),
    ("weight not a list", dict(weight=2.0), "graph.edges.weight", "expected a list"),
    ("unknown key", dict(weights=[1.0] * 5), "graph.edges.weights", "did you mean 'weight'"),
    ("unknown sender", dict(**{"from": [1, 3, 5, 2, 9]}), "graph.edges.from[4]", "unknown agent '9' (from)"),
    ("bool receiver", dict(to=[2, 2, 3, True, 5]), "graph.edges.to[3]", "expected an agent name (to)"),
    ("self-loop", dict(to=[2, 2, 5, 4, 5]), "graph.edges.to[2]", "self-loop: agent '5'"),
    ("zero weight", dict(weight=[1.0, 0, 1.0, 1.0, 1.0]), "graph.edges.weight[1]", "weight > 0"),
    ("string weight", dict(weight=[1.0, 1.0, "2", 1.0, 1.0]), "graph.edges.weight[2]", "without quotes"),
    ("huge weight", dict(weight=[1.0, 1.0, 1.0, 1e10, 1.0]), "graph.edges.weight[3]", "between 1e-09 and 1e+09"),
    ("duplicate", dict(**{"from": [1, 3, 5, 2, 1]}, to=[2, 2, 3, 4, 2]), "graph.edges.to[4]",
     "already given as edge 0 of graph.edges"),
]


@pytest.mark.parametrize("label, columns, field, text", BAD_COMPACT, ids=[b[0] for b in BAD_COMPACT])
def test_a_malformed_compact_graph_names_the_field(label, columns, field, text):
    d = doc()
    _with_compact(**columns)(d)
    with pytest.raises(SpecError) as err:
        parse_spec(d)
    assert err.value.field == field, err.value
    assert text in err.value.message


#: (position, the bad edge) put into a 1,500-edge ring; each must read the same by the
#: column-wise path (Python ints) and the per-edge one (numpy ints force it).
_RING_FAULTS = [
    (700, [1, 1500 + 7]), (700, [0, 5]), (900, [4, 4]), (1400, [3, 9, 0.0]), (10, [3, 9, float("nan")]),
    (10, [3, 9, float("inf")]), (1499, [3, 9, 2e9]), (600, [3, 9, True]), (20, [3, 9, "1"]), (1200, [2, 3]),
    (300, [2, 3, 1, 1]), (300, "2-3"), (5, [2.0, 3]),
]


@pytest.mark.parametrize("k, bad", _RING_FAULTS)
def test_column_wise_and_per_edge_edge_checks_say_the_same(k, bad):
    N = 1500
    ring = [[i, i % N + 1] for i in range(1, N + 1)]

    def refusal(edges):
        d = doc()
        d["graph"] = {"agents": N, "edges": edges}
        with pytest.raises(SpecError) as err:
            parse_spec(d)
        return err.value.field, err.value.message

    fast = [list(e) for e in ring]
    fast[k] = bad
    slow = [[np.int64(a), np.int64(b)] for a, b in ring]
    slow[k] = bad
    assert refusal(fast) == refusal(slow)
    assert refusal(fast)[0] == f"graph.edges[{k}]"


def test_column_wise_and_per_edge_edge_reading_agree_on_a_good_graph():
    N = 1500
    edges = [[i, i % N + 1, 0.5 + (i % 7)] for i in range(1, N + 1)] + [[1, 3]]
    d_fast, d_slow = doc(), doc()
    d_fast["graph"] = {"agents": N, "edges": edges}
    d_slow["graph"] = {"agents": [str(k) for k in range(1, N + 1)],
                       "edges": [[np.int64(e[0]), str(e[1])] + e[2:] for e in edges]}
    assert parse_spec(d_fast) == parse_spec(d_slow)


def test_c_auto_is_the_default_and_hashes_as_an_omitted_c(yf22_doc):
    from cdr_design.spec import spec_sha256

    del yf22_doc["design"]["c"]
    omitted = parse_spec(yf22_doc)
    yf22_doc["design"]["c"] = "auto"
    auto = parse_spec(yf22_doc)
    assert auto.design.c is None and spec_sha256(auto) == spec_sha256(omitted)
    yf22_doc["design"]["c"] = "automatic"
    with pytest.raises(SpecError, match=r"design.c: expected a coupling gain > 0 or auto, fastest"):
        parse_spec(yf22_doc)
