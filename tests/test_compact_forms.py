"""Large specs' forms against hostile input: the YAML fast path, the compact edges form,
compact graphs inside gains.json, and the exact reader of the graph.

The review found three defects, since fixed (a null weight read as 1, which also made
``--exact`` exit 3; integers beyond the float range that cancel in a row's sum passing
the reader's range check); their tests stay here beside the behaviours that were
attacked and held.
"""

from __future__ import annotations

import copy
import json

import pytest
import yaml
from typer.testing import CliRunner

from cdr_design.cli.verify import app as verify_app
from cdr_design.errors import SpecError
from cdr_design.gains.format import FORMAT
from cdr_design.gains.reader import parse_gains_text
from cdr_design.pipeline import design
from cdr_design.spec import parse_spec, spec_sha256
from cdr_design.spec.yaml_regions import fast_regions
from cdr_design.spec.yamlio import FAST_PATH_MIN_CHARS, MAX_DEPTH, load_yaml

from conftest import CONFIGS

runner = CliRunner()

# ------------------------------------------------------------------ YAML fast path

# Long enough (about 5,000 characters) that the fast path is tried at its default threshold.
_PAIRS = [(i, i + 1) for i in range(1, 400)]
_LINE = "[" + ", ".join(f"[{a}, {b}]" for a, b in _PAIRS) + "]"
_BLOCK = "".join(f"  - [{a}, {b}]\n" for a, b in _PAIRS)
_BLOCK0 = "".join(f"- [{a}, {b}]\n" for a, b in _PAIRS)

_HOSTILE = {
    # JSON-only tokens and number forms inside a long list: YAML reads them its own way
    "nan": "a: " + _LINE[:-1] + ", NaN]\n",
    "infinity": "a: " + _LINE[:-1] + ", Infinity, -Infinity]\n",
    "json booleans": "a: " + _LINE[:-1] + ", true, false, null]\n",
    "beyond float, signed zero, exponent": "a: " + _LINE[:-1] + ", 1e400, -0, -0.0, 1E5, 2e-3]\n",
    "yaml-only numbers": "a: " + _LINE[:-1] + ", 0x1F, 0o17, 1_000, .5, +1, 1., 01]\n",
    "quoted number": "a: " + _LINE[:-1] + ', "1"]\n',
    "31-digit integer": "a: " + _LINE[:-1] + ", " + "9" * 31 + "]\n",
    "trailing comma": "a: " + _LINE[:-1] + ",]\n",
    # layout around a long list
    "comment after": "a: " + _LINE + " # edges\nb: 1\n",
    "comment glued": "a: " + _LINE + "# not a comment\n",
    "tab after colon": "a:\t" + _LINE + "\n",
    "crlf line": "a: " + _LINE + "\r\nb: 1\r\n",
    "crlf block": "a:\r\n" + _BLOCK.replace("\n", "\r\n"),
    "multi-line flow": "a: [\n" + ",\n".join(f"  [{a}, {b}]" for a, b in _PAIRS) + "]\n",
    "very long line": "a: [" + ", ".join(["1"] * 40000) + "]\n",
    # the list is not a value where it stands
    "in block scalar": "s: |\n  a: " + _LINE + "\nt: 1\n",
    "block in block scalar": "s: |\n  a:\n" + _BLOCK.replace("  -", "    -") + "t: 1\n",
    "in double quotes": 's: "x\n  a: ' + _LINE + '\n  y"\n',
    "as complex key": "? a: " + _LINE + "\n: 1\n",
    "in multi-line flow mapping": "x: {\n  a: " + _LINE + "\n  }\n",
    "block inside flow mapping": "x: {\n  a:\n" + _BLOCK + "}\n",
    "block inside flow sequence": "x: [\n  a:\n" + _BLOCK + "]\n",
    # tags, anchors, aliases, merges near a long list
    "tag": "a: !!str " + _LINE + "\n",
    "anchor and alias": "m: &x\n  k: " + _LINE + "\nn: *x\n",
    "alias of a block": "m: &x\n  k:\n" + _BLOCK.replace("  -", "    -") + "n: *x\n",
    "merge": "b: &m\n  k: " + _LINE + "\nc:\n  <<: *m\n  k: 2\n",
    # keys repeated after a fast region
    "duplicate after line": "a: " + _LINE + "\nb: 1\na: 2\n",
    "duplicate after block": "a:\n" + _BLOCK + "a: 1\n",
    "duplicate nested after block": "g:\n  e:\n" + _BLOCK0.replace("- ", "  - ") + "  e: 1\n",
    # block sequences of lists
    "block at key indentation": "a:\n" + _BLOCK0 + "b: 1\n",
    "block then a scalar item": "a:\n" + _BLOCK + "  - 5\n",
    "block then deeper key": "a:\n" + _BLOCK + "    b: 1\n",
    "block items left of key": "x:\n  a:\n" + _BLOCK0,
    "block without final newline": "a:\n" + _BLOCK.rstrip("\n"),
    "block with a commented item": "a:\n" + _BLOCK + "  - [1, 2] # c\n",
    "nested lists": "a: " + "[" * 5 + _LINE + "]" * 5 + "\n",
    # documents
    "second document": "a: " + _LINE + "\n---\nb: 1\n",
    "document end": "a: " + _LINE + "\n...\n",
    "document start": "---\na: " + _LINE + "\n",
}


def _outcome(text: str, fast_min: int | None) -> tuple[str, object]:
    try:
        return "value", load_yaml(text, "s.yaml", fast_min=fast_min)
    except SpecError as exc:
        return "error", (exc.field, exc.message)


@pytest.mark.parametrize("name", sorted(_HOSTILE))
def test_fast_and_generic_yaml_paths_agree_on_hostile_input(name):
    """Either the same value or the same error, field and message, at the default threshold."""
    text = _HOSTILE[name]
    fast, generic = _outcome(text, FAST_PATH_MIN_CHARS), _outcome(text, None)
    assert fast == generic
    if fast[0] == "value":  # equal floats, and equal types (1 vs 1.0 vs True)
        assert repr(fast[1]) == repr(generic[1])


def test_the_hostile_inputs_really_reach_the_fast_path():
    # without this the comparison above could be vacuous: at least these are marked
    for name in ("comment after", "crlf line", "in block scalar", "anchor and alias", "duplicate after line",
                 "duplicate after block", "block inside flow mapping", "block inside flow sequence",
                 "block then a scalar item", "block without final newline", "second document",
                 "beyond float, signed zero, exponent", "very long line"):
        assert fast_regions(_HOSTILE[name], FAST_PATH_MIN_CHARS, MAX_DEPTH) is not None, name


def test_generic_yaml_reading_of_json_tokens_is_kept():
    # what the comparison above protects: YAML's reading, not JSON's
    a = load_yaml(_HOSTILE["nan"], "s")["a"]
    assert a[-1] == "NaN" and a[0] == [1, 2]
    a = load_yaml(_HOSTILE["yaml-only numbers"], "s")["a"][-7:]
    assert a == [31, "0o17", 1000, 0.5, 1, 1.0, 1] and type(a[3]) is float
    assert load_yaml(_HOSTILE["json booleans"], "s")["a"][-3:] == [True, False, None]
    err = _outcome(_HOSTILE["duplicate after block"], FAST_PATH_MIN_CHARS)[1]
    assert err[0] == "a" and "duplicate key 'a' (line 401)" in err[1] and "line 1" in err[1]


# ------------------------------------------------------------------ compact edges in a spec


def _yf22() -> dict:
    return yaml.safe_load((CONFIGS / "yf22.yaml").read_text())


_COMPACT = {"from": [1, 3, 5, 2, 4], "to": [2, 2, 3, 4, 5]}


def _with_edges(edges, agents=None) -> dict:
    doc = _yf22()
    doc["graph"]["edges"] = edges
    if agents is not None:
        doc["graph"]["agents"] = agents
    return doc


@pytest.mark.parametrize("edit, field, words", [
    (lambda e: e.update(to=e["to"][:4]), "graph.edges.to", "expected 5 entries"),
    (lambda e: e.update(to=None), "graph.edges.to", "required"),
    (lambda e: e.update(weight=[1, 2, 3, True, 1]), "graph.edges.weight[3]", "boolean"),
    (lambda e: e.update(weight=[1, 2, 3, -1, 1]), "graph.edges.weight[3]", "weight > 0"),
    (lambda e: e.update(weight=[1, 2, 3, "2", 1]), "graph.edges.weight[3]", "string"),
    (lambda e: e.update(weight=[1, 2, 3, float("nan"), 1]), "graph.edges.weight[3]", "finite"),
    (lambda e: e.update(weight=[1, 2, 3, 10 ** 400, 1]), "graph.edges.weight[3]", "too large"),
    (lambda e: e["from"].append(1) or e["to"].append(2), "graph.edges.to[5]", "duplicate edge [1, 2]"),
    (lambda e: e["to"].__setitem__(4, 4), "graph.edges.to[4]", "self-loop"),
    (lambda e: e["from"].__setitem__(4, 9), "graph.edges.from[4]", "unknown agent '9'"),
    (lambda e: e["from"].__setitem__(4, 0), "graph.edges.from[4]", "unknown agent '0'"),
    (lambda e: e["from"].__setitem__(4, 10 ** 30), "graph.edges.from[4]", "unknown agent"),
    (lambda e: e["from"].__setitem__(4, 4.0), "graph.edges.from[4]", "expected an agent name"),
    (lambda e: e["from"].__setitem__(4, True), "graph.edges.from[4]", "boolean"),
    (lambda e: e["from"].__setitem__(0, None), "graph.edges.from[0]", "null"),
    (lambda e: e.update(extra=1), "graph.edges.extra", "unknown key"),
    (lambda e: e.update({"from": "12345"}), "graph.edges.from", "expected a list"),
])
def test_a_malformed_compact_edges_form_names_the_part(edit, field, words):
    edges = copy.deepcopy(_COMPACT)
    edit(edges)
    with pytest.raises(SpecError) as info:
        parse_spec(_with_edges(edges))
    assert info.value.field == field and words in info.value.message


@pytest.mark.parametrize("agents, edges", [
    (None, {"from": ["1", 3, "5", 2, 4], "to": [2, "2", 3, 4, "5"]}),  # a mix of str and int names
    (["a", "b", "c", "d", "e"], {"from": list("acebd"), "to": list("bbcde")}),  # named agents
    (["e", "d", "c", "b", "a"], {"from": list("acebd"), "to": list("bbcde")}),  # names out of order
])
def test_the_compact_form_gives_the_graph_and_hash_of_the_row_form(agents, edges):
    doc = _with_edges(edges, agents)
    if agents is not None:
        doc["design"]["leader"] = agents[0]
    rows = _with_edges([[a, b] for a, b in zip(edges["from"], edges["to"])], agents)
    rows["design"] = doc["design"]
    compact, listed = parse_spec(doc), parse_spec(rows)
    assert (compact.graph.adjacency() != listed.graph.adjacency()).nnz == 0
    assert compact.graph.E == 5 and spec_sha256(compact) == spec_sha256(listed)


# ------------------------------------------------------------------ compact graphs in gains.json


@pytest.fixture(scope="module")
def yf22_doc() -> dict:
    return design(parse_spec(_yf22())).document()


def _compact_doc(doc: dict, ints: bool = True) -> dict:
    out = copy.deepcopy(doc)
    rows = out["spec"]["graph"]["edges"]
    name = int if ints else str
    out["spec"]["graph"]["edges"] = {"from": [name(a) for a, _, _ in rows], "to": [name(b) for _, b, _ in rows],
                                     "weight": [w for _, _, w in rows]}
    return out


def _verify(doc: dict, tmp_path, *extra: str):
    path = tmp_path / "gains.json"
    path.write_text(json.dumps(doc))
    result = runner.invoke(verify_app, [str(path), "--certificates-only", *extra])
    # an exception that escaped the command is what run_app turns into exit 3
    assert result.exception is None or isinstance(result.exception, SystemExit), repr(result.exception)
    return result


def _edit(doc: dict, change) -> dict:
    out = copy.deepcopy(doc)
    change(out["spec"]["graph"]["edges"])
    return out


def _swap_first(e):
    e["from"][0], e["to"][0] = e["to"][0], e["from"][0]


def _reverse(e):
    for key in e:
        e[key].reverse()


@pytest.mark.parametrize("ints", [True, False])
def test_a_compact_graph_in_gains_json_verifies_and_proves(yf22_doc, tmp_path, ints):
    result = _verify(_compact_doc(yf22_doc, ints), tmp_path, "--exact")
    assert result.exit_code == 0, result.output
    assert "28 proven" in result.output  # with the transient claims (docs/maths.md M21)


@pytest.mark.parametrize("change, code, words", [
    (lambda e: e["weight"].__setitem__(0, 2.0), 1, "provenance.spec_sha256"),  # another problem
    (_swap_first, 1, "provenance.spec_sha256"),  # an edge reversed: another graph
    (_reverse, 0, "VERIFIED"),  # the same edges in another order: the same problem
    (lambda e: e.pop("weight"), 0, "VERIFIED"),  # weights left out are 1, as stored
    (lambda e: e["weight"].__setitem__(0, True), 2, "spec.graph.edges.weight[0]"),
    (lambda e: [e[k].append(e[k][0]) for k in e], 2, "spec.graph.edges.to[5]: duplicate edge"),
    (lambda e: e["from"].__setitem__(0, 1.0), 2, "spec.graph.edges.from[0]"),
    (lambda e: e["weight"].__setitem__(0, 1e-12), 2, "spec.graph.edges.weight[0]"),
])
def test_a_tampered_compact_graph_fails_or_is_refused_never_crashes(yf22_doc, tmp_path, change, code, words):
    result = _verify(_edit(_compact_doc(yf22_doc), change), tmp_path)
    assert result.exit_code == code, result.output
    assert words in result.output


def test_a_tampered_compact_graph_fails_the_exact_proof_too(yf22_doc, tmp_path):
    doc = _edit(_compact_doc(yf22_doc), lambda e: e["weight"].__setitem__(0, 2))
    result = _verify(doc, tmp_path, "--exact")
    assert result.exit_code == 1 and "provenance.spec_sha256" in result.output


# ------------------------------------------------------------------ defects


def test_a_null_row_weight_never_crashes_the_exact_proof(yf22_doc, tmp_path):
    doc = copy.deepcopy(yf22_doc)
    doc["spec"]["graph"]["edges"][1][2] = None
    floats = _verify(doc, tmp_path).exit_code
    exact = _verify(doc, tmp_path, "--exact")  # asserts that nothing escaped (no exit 3)
    assert exact.exit_code == floats and floats in (0, 2)


@pytest.mark.parametrize("edges, field", [
    ([[1, 2], [3, 2], [5, 3], [2, 4], [4, 5, None]], "graph.edges[4]"),
    (dict(_COMPACT, weight=[1, 1, 1, 1, None]), "graph.edges.weight[4]"),
])
def test_a_null_weight_is_refused_naming_the_edge(edges, field):
    with pytest.raises(SpecError) as info:
        parse_spec(_with_edges(edges))
    assert info.value.field == field and "found null" in info.value.message


def test_the_compact_form_with_a_null_weight_is_read_alike_by_both_readers(yf22_doc, tmp_path):
    doc = _edit(_compact_doc(yf22_doc), lambda e: e["weight"].__setitem__(1, None))
    floats = _verify(doc, tmp_path).exit_code
    assert floats in (0, 2) and _verify(doc, tmp_path, "--exact").exit_code == floats


_BIG = 10 ** 400  # 401 digits: beyond the float range


@pytest.mark.parametrize("row", [[_BIG, -_BIG], [_BIG, -_BIG, 1.0], [1, _BIG, -_BIG]])
def test_every_integer_beyond_the_float_range_is_refused_naming_its_path(row):
    text = json.dumps({"format": FORMAT, "spec": {}, "x": row})
    with pytest.raises(SpecError) as info:
        parse_gains_text(text, "gains.json")
    assert info.value.field == f"x[{row.index(_BIG)}]" and "beyond the float range" in info.value.message


def test_a_lone_integer_beyond_the_float_range_is_refused_naming_its_path():
    for row in ([_BIG], [1.0, _BIG], [_BIG, 1.0]):
        with pytest.raises(SpecError) as info:
            parse_gains_text(json.dumps({"format": FORMAT, "spec": {}, "x": row}), "gains.json")
        assert info.value.field == f"x[{row.index(_BIG)}]" and "beyond the float range" in info.value.message


def test_a_q_with_cancelling_huge_integers_is_bad_input_not_a_failed_certificate(yf22_doc, tmp_path):
    doc = copy.deepcopy(yf22_doc)
    q = doc["certificates"]["observer"]["Q"]
    q[0] = [_BIG, -_BIG] + q[0][2:]
    result = _verify(doc, tmp_path)
    assert result.exit_code == 2, result.output
    assert "certificates.observer.Q[0][0]" in result.output
