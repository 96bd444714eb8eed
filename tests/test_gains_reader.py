"""The strict gains.json reader: malformed is exit 2 naming the JSON path, never VERIFIED."""

import copy
import json

import pytest
from typer.testing import CliRunner

from cdr_design.certify.verify import check_gains
from cdr_design.cli.verify import app
from cdr_design.errors import SpecError
from cdr_design.gains.format import KNOWN_FORMATS, MAX_DEPTH
from cdr_design.gains.reader import parse_gains_text

runner = CliRunner()
BIG = int("9" * 400)  # far beyond the float range


@pytest.fixture(scope="module")
def honest(yf22_design):
    return yf22_design.document()


@pytest.fixture
def doc(honest):
    return copy.deepcopy(honest)


def refused(doc_or_text, tmp_path):
    """Write the document, run the reader and the CLI; return the SpecError."""
    text = doc_or_text if isinstance(doc_or_text, str) else json.dumps(doc_or_text)
    path = tmp_path / "gains.json"
    path.write_text(text)
    result = runner.invoke(app, [str(path), "--certificates-only"])
    assert result.exit_code == 2, result.output
    assert "VERIFIED" not in result.output and "Traceback" not in result.output
    with pytest.raises(SpecError) as err:
        check_gains(path)
    assert err.value.exit_code == 2
    return err.value


def _set(path):
    def edit(doc, value):
        node = doc
        for part in path[:-1]:
            node = node[part]
        node[path[-1]] = value
    return edit


@pytest.mark.parametrize("path, value, field", [
    (("gains", "F"), [["1", "0"]], "gains.F[0][0]"),
    (("gains", "K"), [[False, False, False, False]], "gains.K[0][0]"),
    (("certificates", "observer", "Q", 2, 3), "0.1", "certificates.observer.Q[2][3]"),
    (("gains", "G_x", 1, 0), "8.4", "gains.G_x[1][0]"),
    (("gains", "c"), True, "gains.c"),
    (("notes",), None, "notes"),
    (("assumptions",), None, "assumptions"),
    (("margins",), None, "margins"),
    (("assumptions", 0, "holds"), "true", "assumptions[0].holds"),
    (("certificates", "graph", "tried", 0, "valid"), 1, "certificates.graph.tried[0].valid"),
    (("certificates", "coupling", "claims", "exact", "abscissa"), None, "certificates.coupling.claims.exact.abscissa"),
    (("certificates", "coupling", "claims", "exact", "discs"), 2.5, "certificates.coupling.claims.exact.discs"),
    (("certificates", "coupling", "route"), "fastest", "certificates.coupling.route"),
    (("certificates", "coupling", "requested"), None, "certificates.coupling.requested"),
    (("certificates", "coupling", "claims", "bogus"), {"c_min": 1.0}, "certificates.coupling.claims.bogus"),
    (("certificates", "decay", "error_route"), "auto", "certificates.decay.error_route"),
    (("certificates", "decay", "rate"), "0.28", "certificates.decay.rate"),
    (("certificates", "observer", "rate"), None, "certificates.observer.rate"),
    (("certificates", "observer", "decay_target"), BIG, "certificates.observer.decay_target"),
    (("gains", "K"), [[0.0, 0.0, 0.0]], "gains.K[0]"),           # m x n = 1 x 4
    (("gains", "F"), [[1.0, 0.0], [0.0, 1.0]], "gains.F"),      # m x s = 1 x 2
    (("gains", "G_x"), [[1.0] * 4] * 3, "gains.G_x"),           # n x n
    (("gains", "G_w"), [[1.0] * 3] * 2, "gains.G_w[0]"),        # s x n
    (("certificates", "observer", "Q"), [[1.0] * 5] * 5, "certificates.observer.Q"),  # n + s = 6
    (("certificates", "graph", "P"), [0.25, 0.2, 0.1], "certificates.graph.P"),       # N - 1 = 4
    (("certificates", "graph", "kind"), "connectivity", "certificates.graph.kind"),
    (("gains", "c0"), 1.0, "gains.c0"),                          # not a key of leader-follower gains
    (("certificates", "observer", "Q", 0, 0), BIG, "certificates.observer.Q[0][0]"),
    (("certificates", "observer", "Q_min_eig"), BIG, "certificates.observer.Q_min_eig"),
    (("certificates", "graph", "P", 1), BIG, "certificates.graph.P[1]"),
    (("certificates", "graph", "r0"), -BIG, "certificates.graph.r0"),
    (("gains", "K", 0, 2), BIG, "gains.K[0][2]"),
])
def test_wrong_type_or_shape_is_exit_2_naming_the_field(doc, tmp_path, path, value, field):
    _set(path)(doc, value)
    err = refused(doc, tmp_path)
    assert err.field == field, str(err)


@pytest.mark.parametrize("path", [("certificates", "observer", "Q"), ("provenance", "spec_sha256"),
                                  ("certificates", "coupling"), ("certificates", "decay"),
                                  ("certificates", "coupling", "claims"),
                                  ("certificates", "coupling", "claims", "spectral", "lower"),
                                  ("certificates", "decay", "feedback_rate"),
                                  ("certificates", "observer", "rate"), ("gains", "c")])
def test_missing_required_key_is_exit_2(doc, tmp_path, path):
    node = doc
    for part in path[:-1]:
        node = node[part]
    del node[path[-1]]
    err = refused(doc, tmp_path)
    assert err.field == ".".join(path) and "required key missing" in err.message


def test_nan_and_infinity_are_refused_with_their_path(doc, tmp_path):
    doc["gains"]["c"] = float("nan")
    assert refused(json.dumps(doc), tmp_path).field == "gains.c"  # json.dumps writes NaN
    doc["gains"]["c"] = 10.0
    text = json.dumps(doc).replace('"r0": ', '"r0": -Infinity, "x": ', 1)
    err = refused(text, tmp_path)
    assert err.field == "certificates.graph.r0" and "Infinity" in err.message


def gains_c_text(doc, replacement):
    """The document's text with gains.c (only) written as ``replacement``."""
    doc["gains"]["c"] = 10.000123
    return json.dumps(doc).replace('"c": 10.000123', replacement)


def test_float_beyond_range_is_refused(doc, tmp_path):
    text = gains_c_text(doc, '"c": 1e400')
    assert refused(text, tmp_path).field == "gains.c"


@pytest.mark.parametrize("number", ["1e400", "-2.5e999"])
def test_float_beyond_range_in_a_list_is_refused_with_its_index(doc, tmp_path, number):
    doc["certificates"]["graph"]["P"][2] = 12345.678125
    err = refused(json.dumps(doc).replace("12345.678125", number), tmp_path)
    assert err.field == "certificates.graph.P[2]" and "beyond the float range" in err.message


@pytest.mark.parametrize("digits", [400, 5000])
def test_integer_beyond_range_in_a_list_is_refused_with_its_index(doc, tmp_path, digits):
    doc["certificates"]["graph"]["P"][1] = 12345.678125
    err = refused(json.dumps(doc).replace("12345.678125", "-" + "8" * digits), tmp_path)
    assert err.field == "certificates.graph.P[1]" and f"{digits} digits" in err.message


def test_integer_of_5000_digits_is_refused_not_an_int_limit_crash(doc, tmp_path):
    text = gains_c_text(doc, '"c": ' + "7" * 5000)
    err = refused(text, tmp_path)
    assert err.field == "gains.c" and "5000 digits" in err.message


def test_duplicate_key_is_refused_with_its_path(doc, tmp_path):
    text = gains_c_text(doc, '"c": 10.0, "c": 20.0')
    err = refused(text, tmp_path)
    assert err.field == "gains.c" and "duplicate key" in err.message


def test_deep_nesting_is_refused_before_the_parser_recurses(doc, tmp_path):
    for depth in (MAX_DEPTH + 1, 200_000):  # the second would be a RecursionError in json
        doc["notes"] = "@"
        text = json.dumps(doc).replace('"@"', "[" * depth + "]" * depth)
        err = refused(text, tmp_path)
        assert str(MAX_DEPTH) in err.message


def test_brackets_inside_strings_do_not_count_as_depth(doc):
    doc["notes"] = ["[" * 500 + "{" * 500]
    assert parse_gains_text(json.dumps(doc), "x")["notes"] == doc["notes"]


def test_unknown_format_lists_the_known_ones(doc, tmp_path):
    doc["format"] = "cdr-gains/9"
    err = refused(doc, tmp_path)
    assert err.field == "format" and all(f in err.message for f in KNOWN_FORMATS)


def test_unknown_key_is_refused(doc, tmp_path):
    doc["certificates"]["graph"]["bonus"] = 1
    err = refused(doc, tmp_path)
    assert err.field == "certificates.graph.bonus" and "allowed keys" in err.message


def test_error_dynamics_refused_in_adaptive_mode(config_designs, tmp_path):
    doc = config_designs["yf22_adaptive"].document()
    doc["certificates"]["error_dynamics"] = {"spectral_abscissa": -1.0, "exact": True, "eigenvalues_used": 5}
    assert refused(doc, tmp_path).field == "certificates.error_dynamics"


def test_error_dynamics_refused_in_release2(doc, tmp_path):
    """certificates.error_dynamics is gone in cdr-gains/2 (the exact claim holds the abscissa)."""
    doc["certificates"]["error_dynamics"] = {"spectral_abscissa": -1.0, "exact": True, "eigenvalues_used": 4}
    err = refused(doc, tmp_path)
    assert err.field == "certificates.error_dynamics" and "allowed keys" in err.message


@pytest.mark.parametrize("section", ["coupling", "decay"])
def test_coupling_sections_refused_in_adaptive_mode(config_designs, tmp_path, section):
    """No fixed c, no coupling claim: an adaptive /2 document has neither section."""
    doc = config_designs["yf22_adaptive"].document()
    doc["certificates"][section] = copy.deepcopy(config_designs["yf22"].document()["certificates"][section])
    assert refused(doc, tmp_path).field == f"certificates.{section}"


def test_gain_section_only_with_a_gain_bound(doc, tmp_path):
    """certificates.gain belongs to a spec that sets design.gain_bound; yf22's does not."""
    doc["certificates"]["gain"] = {"bound": 100.0, "norm_G": 1.0}
    assert refused(doc, tmp_path).field == "certificates.gain"


def test_not_a_regular_file_is_exit_2(tmp_path):
    with pytest.raises(SpecError, match="directory"):
        check_gains(tmp_path)
    with pytest.raises(SpecError, match="not UTF-8"):
        path = tmp_path / "g.json"
        path.write_bytes(b'{"format": "\xff"}')
        check_gains(path)


# --------------------------------------------------------------- compatibility and fuzzing

DATA = __import__("pathlib").Path(__file__).parent / "data"


@pytest.mark.parametrize("name", ["yf22", "lemma3_counterexample", "yf22_leaderless"])
def test_files_written_by_the_released_cdr_gains_1_writer_still_verify(name):
    """Written by the previous release (commit 1614541 of main) before this reader existed."""
    ver = check_gains(DATA / f"release1_{name}.json")
    assert ver.ok, [c.key for c in ver.checks if c.failed]


from hypothesis import HealthCheck, given, settings, strategies as st  # noqa: E402

_json = st.recursive(st.none() | st.booleans() | st.integers(-10**400, 10**400)
                     | st.floats(allow_nan=False, allow_infinity=False) | st.text(max_size=5),
                     lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=4), inner, max_size=3),
                     max_leaves=8)


def _paths(node, path=()):
    yield path
    if isinstance(node, dict):
        for key, value in node.items():
            yield from _paths(value, path + (key,))
    elif isinstance(node, list):
        for i, value in enumerate(node):
            yield from _paths(value, path + (i,))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_any_replaced_value_is_exit_2_or_a_verdict_never_a_crash(honest, tmp_path, data):
    """Replace any one value of a real document (outside the embedded spec, whose reader is
    tested on its own) by any JSON value: the verifier refuses it (SpecError, exit 2) or
    judges it; it never raises anything else."""
    doc = copy.deepcopy(honest)
    paths = [p for p in _paths({k: v for k, v in doc.items() if k != "spec"}) if p]
    path = data.draw(st.sampled_from(paths))
    node = doc
    for part in path[:-1]:
        node = node[part]
    node[path[-1]] = data.draw(_json)
    file = tmp_path / "fuzz.json"
    file.write_text(json.dumps(doc))
    try:
        ver = check_gains(file)
    except SpecError:
        return
    assert isinstance(ver.ok, bool)


def _adjacency_text(doc, entry: str) -> str:
    """The document with its embedded graph as the paper's adjacency rows, ``entry`` written
    (as text) where agent 3 would receive agent 2 (no edge in the paper's graph)."""
    graph = doc["spec"]["graph"]
    names = graph["agents"]
    rows = [[0.0] * len(names) for _ in names]
    for a, b, w in graph.pop("edges"):
        rows[names.index(b)][names.index(a)] = w
    assert rows[2][1] == 0.0
    rows[2][1] = "@"
    graph["adjacency"] = rows
    return json.dumps(doc).replace('"@"', entry)


@pytest.mark.parametrize("entry", ["-1e-400", "1e-400", "1E-999", "0." + "0" * 400 + "1", "-2.5e-330"])
def test_an_adjacency_entry_that_underflows_is_refused_as_written(doc, tmp_path, entry):
    """Not 0, but 0.0 (or -0.0) as a float: the float reader took it for no edge, the exact
    reader for an edge (or a negative weight). Refused as the weight it is not, with its path."""
    err = refused(_adjacency_text(doc, entry), tmp_path)
    assert err.field == "spec.graph.adjacency[2][1]"
    assert err.message.startswith(f"expected 0 (no edge) or a weight between 1e-09 and 1e+09, found {entry[:37]}")
    assert f"it would read as {'-' if entry.startswith('-') else ''}0.0 (it underflows)" in err.message


@pytest.mark.parametrize("entry", ["0", "0.0", "-0.0", "0e-400", "-0.000e-999", "2.5e-9"])
def test_a_zero_written_any_way_and_a_small_weight_are_read_alike_by_both_readers(doc, entry):
    """0 however written is no edge to both readers; 2.5e-9 is a weight (nonzero to both)."""
    from cdr_design.certify.verify import check_gains_text
    from cdr_design.proof.rational import exact_json, exact_problem

    text = _adjacency_text(doc, entry)
    ver = check_gains_text(text, "gains.json")  # read (the certificates no longer match: no matter)
    float_edges = set(zip(ver.spec.graph.receivers.tolist(), ver.spec.graph.senders.tolist()))
    exact = exact_problem(exact_json(text))
    assert set(exact.weights) == float_edges and ((2, 1) in float_edges) is (entry == "2.5e-9")


@pytest.mark.parametrize("where, field", [
    (("spec", "graph", "edges", 0, 2), "spec.graph.edges[0][2]"),
    (("spec", "system", "A", 0, 0), "spec.system.A[0][0]"),
    (("gains", "K", 0, 1), "gains.K[0][1]"),
    (("certificates", "observer", "Q", 2, 3), "certificates.observer.Q[2][3]"),
])
def test_a_number_that_underflows_is_refused_wherever_it_is(doc, tmp_path, where, field):
    """One rule for every number: the float reader's 0.0 would be the exact reader's 1e-400
    (an A entry, a deployed gain, a witness), two documents; an edge weight was refused as
    0.0, now as written."""
    _set(where)(doc, "@")
    err = refused(json.dumps(doc).replace('"@"', "1e-400"), tmp_path)
    assert err.field == field and "found 1e-400, which is not 0" in err.message
    assert err.message.startswith("expected a weight between 1e-09 and 1e+09" if "edges" in field else
                                  "expected 0 or a number no smaller in magnitude than the smallest float")
