"""Tests for cdr_design.yamlio: safe loading, floats, duplicate keys, errors."""

from __future__ import annotations

import yaml
import pytest

from cdr_design.errors import SpecError
from cdr_design.spec.yamlio import SpecLoader, load_yaml, load_yaml_file


def _error(text: str) -> SpecError:
    with pytest.raises(SpecError) as info:
        load_yaml(text, "spec.yaml")
    return info.value


def test_loader_is_a_safe_loader():
    assert issubclass(SpecLoader, yaml.SafeLoader)


@pytest.mark.parametrize("use_spec_loader", [True, False])
def test_exponent_floats_without_a_dot(use_spec_loader):
    text = "a: 1e-3\nb: 1E5\nc: -2e+3\nd: 5e-1\ne: 1.0e-3\nf: 3\ng: -7\nh: '1e-3'\ni: 2.5\n"
    data = yaml.load(text, Loader=SpecLoader) if use_spec_loader else load_yaml(text, "x")
    assert data["a"] == 0.001 and type(data["a"]) is float
    assert data["b"] == 1e5 and type(data["b"]) is float
    assert data["c"] == -2000.0 and type(data["c"]) is float
    assert data["d"] == 0.5 and type(data["d"]) is float
    assert data["e"] == 0.001 and type(data["e"]) is float
    assert data["f"] == 3 and type(data["f"]) is int
    assert data["g"] == -7 and type(data["g"]) is int
    assert data["h"] == "1e-3"  # quoted: still a string
    assert data["i"] == 2.5


def test_plain_safe_loader_is_not_modified():
    assert yaml.safe_load("a: 1e-3") == {"a": "1e-3"}


def test_booleans_stay_booleans():
    data = load_yaml("a: yes\nb: true\nc: false\nd: [1, true]\n", "x")
    assert data["a"] is True and data["b"] is True and data["c"] is False
    assert data["d"][1] is True


def test_duplicate_top_level_key():
    err = _error("name: a\nsystem: {}\nname: b\n")
    assert err.field == "name"
    assert "duplicate key 'name' (line 3)" in str(err)


def test_duplicate_nested_key_gives_dotted_path_and_line():
    err = _error("name: a\ndesign:\n  mode: adaptive\n  c: 1\n  c: 2\n")
    assert err.field == "design.c"
    assert "duplicate key 'c' (line 5)" in str(err)
    assert "line 4" in str(err)  # where it was first given


def test_duplicate_key_inside_a_list():
    err = _error("graph:\n  edges:\n    - {from: 1, from: 2}\n")
    assert err.field == "graph.edges[0].from"
    assert "duplicate key 'from'" in str(err)


def test_merge_keys_are_not_duplicates():
    data = load_yaml("base: &b {x: 1, y: 2}\nd:\n  <<: *b\n  x: 3\n", "x")
    assert data["d"] == {"x": 3, "y": 2}


@pytest.mark.parametrize("text", ["", "   \n", "# only a comment\n# another\n"])
def test_empty_document(text):
    err = _error(text)
    assert err.field == "spec.yaml"
    assert err.message.startswith("the document is empty")
    assert "name, system, graph, design" in str(err)


@pytest.mark.parametrize("text", ["- 1\n- 2\n", "just a string\n", "42\n"])
def test_top_level_must_be_a_mapping(text):
    err = _error(text)
    assert "expected a YAML mapping at the top level" in str(err)


@pytest.mark.parametrize(
    "text, line",
    [
        ("name: a\nsystem: [1, 2\ngraph: 3\n", 3),
        ("name: a\n  bad: indent: here\n", 2),
        ("a: {b: 1\n", 2),
    ],
)
def test_syntax_error_is_one_paragraph_with_line(text, line):
    err = _error(text)
    message = str(err)
    assert err.field == "spec.yaml"
    assert err.message.startswith("not valid YAML")
    assert f"line {line}" in message and "column" in message
    assert "\n" not in message and "Traceback" not in message


def test_several_documents_refused():
    err = _error("a: 1\n---\nb: 2\n")
    assert "single document" in str(err)


def test_unsafe_tags_are_refused():
    err = _error("a: !!python/object/apply:os.system ['echo hacked']\n")
    assert "not valid YAML" in str(err)
    assert "python/object/apply" in str(err)


def test_unhashable_key_refused():
    err = _error("? [1, 2]\n: x\n")
    assert "unhashable" in str(err)


def test_load_file(tmp_path):
    p = tmp_path / "s.yaml"
    p.write_text("name: x\ntol: 1e-3\n", encoding="utf-8")
    assert load_yaml_file(p) == {"name": "x", "tol": 0.001}
    assert load_yaml_file(str(p)) == {"name": "x", "tol": 0.001}


def test_load_file_with_bom(tmp_path):
    p = tmp_path / "s.yaml"
    p.write_bytes("\ufeffname: x\n".encode("utf-8"))
    assert load_yaml_file(p) == {"name": "x"}


def test_missing_file_names_the_path(tmp_path):
    p = tmp_path / "nope.yaml"
    with pytest.raises(SpecError) as info:
        load_yaml_file(p)
    assert str(p) in str(info.value)
    assert "not found" in str(info.value)


def test_directory_refused(tmp_path):
    with pytest.raises(SpecError) as info:
        load_yaml_file(tmp_path)
    assert str(tmp_path) in str(info.value)


def test_not_utf8_names_the_path(tmp_path):
    p = tmp_path / "latin1.yaml"
    p.write_bytes("name: caf\xe9\n".encode("latin-1"))
    with pytest.raises(SpecError) as info:
        load_yaml_file(p)
    assert str(p) in str(info.value)
    assert "UTF-8" in str(info.value)


def test_empty_file_names_the_path(tmp_path):
    p = tmp_path / "empty.yaml"
    p.write_text("# nothing here\n", encoding="utf-8")
    with pytest.raises(SpecError) as info:
        load_yaml_file(p)
    assert str(info.value).startswith(f"{p}: the document is empty")


def test_syntax_error_in_file_names_the_path(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text("a: [1, 2\n", encoding="utf-8")
    with pytest.raises(SpecError) as info:
        load_yaml_file(p)
    assert str(p) in str(info.value) and "line" in str(info.value)


# ---------------------------------------------------------------- the fast path
# load_yaml reads long numeric flow sequences with json.loads (yamlio's docstring says
# why the two agree); these compare it with PyYAML on everything else at fast_min=1,
# so that every flow list in the corpus is a candidate.

import math  # noqa: E402

from hypothesis import given, settings, strategies as st  # noqa: E402

from cdr_design.spec import yamlio  # noqa: E402
from cdr_design.spec.yaml_regions import fast_regions  # noqa: E402


def _typed(value):
    """``value`` with every scalar's type made visible (1 and 1.0 and True differ)."""
    if isinstance(value, dict):
        return {k: _typed(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_typed(v) for v in value]
    if isinstance(value, float) and math.isnan(value):
        return ("nan",)
    return (type(value).__name__, value)


def _both(text: str):
    """(fast, generic): each the document or the SpecError's (field, message)."""
    out = []
    for fast_min in (1, None):
        try:
            out.append(_typed(load_yaml(text, "spec.yaml", fast_min=fast_min)))
        except SpecError as exc:
            out.append((exc.field, exc.message))
    return out


def _takes_fast_path(text: str) -> bool:
    fast = fast_regions(text, 1, yamlio.MAX_DEPTH)
    if fast is None:
        return False
    try:
        yamlio._compose_once(fast[0], "spec.yaml", fast[1])
    except (yamlio._FastMiss, SpecError):
        return False
    return True


#: Documents whose flow lists the fast path reads (and must read as PyYAML does).
FAST = [
    "edges: [[1, 2], [3, 2], [5, 3]]\n",
    "a: [1, -2, 0, -0, 3.5, -0.25, 1e-3, 1E5, -2e+3, 5e-1, 1.0e-3, 2.5E+10, 0e5, 1e400]\n",
    "a: [-0.0, 0.0, 123456789012345678901234567890]\n",
    "a: [[1, [2, [3, []]]], [], [ ]]\n",
    "A:\n  - [-0.284, -23.096, 2.42, 9.913]\n  - [0, -4.117, 0.843, 0.272]\n",
    "g:\n  agents: 3\n  edges: [[1, 2, 0.5], [2, 3]]   # a comment\nh: 1\n",
    "a: [1, 2]\r\nb: [3, 4]\r\n",
    "x: {a: 1}\ny:\n  - [1, 2]\n  - [3, 4]\nz: [5]",
    "m: {\n  b: [1, 2]\n}\n",
    "edges:\n  - [1, 2]\n  - [3, 2, 0.5]\n  - [5, 3]\nnext: 1\n",
    "edges:\n- [1, 2]\n- [3, 2]\n",  # an indentless sequence
    "g:\n  edges:\n    - [1, 2]\n    - [[3], []]\n  agents: 3\nh:\n  - [1e-3, -0]\n",
    "a:   \n  - [1, 2]   \n  - [3, 4]\nb: [5, 6]\n",
    "a: # c\n  - [1, 2]\n",  # not a block region (the comment); its item is a flow region
    "- a:\n  - [1, 2]\n",
]

#: Documents the fast path must leave to PyYAML (or that PyYAML reads differently).
GENERIC = [
    "a: [0x1f, 017, 1_000, +1, .5, 1., 0b101]\n",  # YAML 1.1 forms JSON does not have
    "a: [1, 2,]\n",  # trailing comma
    "a: ['1', \"2\", 1e-3]\n",  # quoted numbers stay strings
    "a: [true, no, on, null, ~, 1]\n",
    "a: [1,\t2]\n",
    "a: [1, 2]]\n",
    "a: &x [1, 2]\nb: *x\n",
    "a: !!str [1, 2]\n",
    "a: [1, 2]: 3\n",
    "- [1, 2]: x\n",
    "a: |\n  b: [1, 2]\n  c: 3\n",
    "a: \"text\n  - [1, 2]\n  more\"\n",
    "a: 1\n# b: [1, 2]\n",
    "a: [1, 2]\n  more\n",
    "a: [1234567890123456789012345678901234567890]\n",
    "a: [1 2]\n",
    "a:\n  - [1], [2]\n  - [3]\n",  # not one value per line
    "a:\n  - [1, [2]\n  - [3]]\n",  # one value over two lines
    "a:\n  - [1, 2]\n  - [3, true]\n",
    "a:\n  - [1, 2]\n  # c\n  - [3, 4]\n",
    "a:\n  - [1, 2]\n    - [3, 4]\n",
    "a:\n  - [1, 2]\n    more\n",
    "x:\n  a:\n- [1, 2]\n",  # the items left of their key
    "m: {a: 1,\nb:\n- [1, 2]\n}\n",  # inside a flow mapping
    "a:\n  - [1, 2]\n  - [3, 4]",  # no newline at the end
]

#: Errors: the same field and message either way.
ERRORS = [
    "a: [1, 2]\na: [3]\n",
    "a:\n  b: [1, 2]\n  c: {d: [1], d: [2]}\n",
    "a:\n  - [1, 2]\n  - {x: [1, 2], x: 3}\n",
    "a: [1, 2]\nb: [\n",
    "a: [1, 2]\n b: 3\n",
    "[[1, 2], [3, 4]]\n",
    "a: [1, 2]\n---\nb: 1\n",
    "a:\n  - [1, 2]\n  - [3, 4]\nb:\n  c: 1\n  c: 2\n",
    "a:\n  - [1, 2]\n  - [3, 4]\n b: 1\n",
    "",
]


@pytest.mark.parametrize("text", FAST)
def test_fast_path_reads_what_pyyaml_reads(text):
    assert _takes_fast_path(text), text
    fast, generic = _both(text)
    assert fast == generic


@pytest.mark.parametrize("text", GENERIC)
def test_fast_path_leaves_yaml_only_forms_to_pyyaml(text):
    assert not _takes_fast_path(text), text
    fast, generic = _both(text)
    assert fast == generic


@pytest.mark.parametrize("text", ERRORS)
def test_fast_path_errors_are_pyyamls(text):
    fast, generic = _both(text)
    assert fast == generic
    assert isinstance(fast[0], str)  # (field, message): refused both ways


def test_fast_path_values_and_types():
    data = load_yaml("a: [1, -0, 1e-3, -2e+3, 2.5, 1e400]\nb: [[1, 2], [3, 2, 0.5]]\n", "x", fast_min=1)
    assert [type(v) for v in data["a"]] == [int, int, float, float, float, float]
    assert data["a"][:5] == [1, 0, 0.001, -2000.0, 2.5] and data["a"][5] == math.inf
    assert data["b"] == [[1, 2], [3, 2, 0.5]]


@pytest.mark.parametrize("block", [False, True])
def test_duplicate_key_after_a_fast_region_names_its_line(block):
    lines = "a:\n" + "".join(["  - [1, 2]\n"] * 2000) if block else "a: [" + ", ".join(["[1, 2]"] * 2000) + "]\n"
    text = lines + "b:\n  c: 1\n  c: 2\n"
    assert _takes_fast_path(lines)
    first = lines.count("\n") + 2
    err = _error(text)
    assert err.field == "b.c" and f"duplicate key 'c' (line {first + 1})" in str(err) and f"line {first}" in str(err)


_SPELLINGS = st.sampled_from(["0", "-0", "1", "-7", "12", "1.5", "-0.25", "1e-3", "1E5", "2e+3", "5.0e-1",
                              "0x1f", "017", "1_0", "+1", ".5", "1.", "true", "null", "'3'", "1e400", "a"])


def _flow(draw_value) -> str:
    if isinstance(draw_value, list):
        return "[" + ", ".join(_flow(v) for v in draw_value) + "]"
    return draw_value


_NESTED = st.recursive(_SPELLINGS, lambda inner: st.lists(inner, max_size=4), max_leaves=12)


@settings(max_examples=150, deadline=None)
@given(st.lists(_NESTED.filter(lambda v: isinstance(v, list)), min_size=1, max_size=3),
       st.booleans())
def test_fast_path_matches_pyyaml_on_random_flow_lists(values, block):
    lines = [f"  - {_flow(v)}" for v in values] if block else [f"k{i}: {_flow(v)}" for i, v in enumerate(values)]
    text = ("seq:\n" if block else "") + "\n".join(lines) + "\n"
    fast, generic = _both(text)
    assert fast == generic


def test_a_block_sequence_of_flow_lists_is_one_region():
    text = "name: x\nedges:\n" + "".join(f"  - [{k}, {k + 1}]\n" for k in range(1, 3000)) + "agents: 3000\n"
    marked, found = fast_regions(text, yamlio.FAST_PATH_MIN_CHARS, yamlio.MAX_DEPTH)
    assert [m[-1] for m in found] == ["b"] and marked.count("\n") == text.count("\n")
    assert _takes_fast_path(text)
    data = load_yaml(text, "x")
    assert data == load_yaml(text, "x", fast_min=None)
    assert data["edges"][:2] == [[1, 2], [2, 3]] and len(data["edges"]) == 2999 and data["agents"] == 3000


@pytest.mark.parametrize("text, field", [
    ("graph:\n  adjacency: [[0, 0], [-1e-400, 0]]\n", "graph.adjacency[1][0]"),  # a fast-path region
    ("graph:\n  adjacency:\n    - [0, 1e-400]\n    - [1, 0]\n", "graph.adjacency[0][1]"),  # a block region
    ("system:\n  A: [[1, 2.5E-999]]\n", "system.A[0][1]"),
    ("graph:\n  edges: [[1, 2, 1.0e-400]]\n", "graph.edges[0][2]"),
    ("design:\n  decay_rate: -1e-400\n", "design.decay_rate"),
    ("a: !!float 1e-400\n", "a"),
    ("a: [1_0e-400]\n", "a[0]"),  # YAML 1.1 digits with underscores (PyYAML's only)
    ("a: 0." + "0" * 400 + "1\n", "a"),
])
def test_a_float_that_underflows_is_refused_naming_its_path(text, field):
    """Not 0 as written, 0.0 or -0.0 as a float: the loader is the last to see its text.
    The same refusal through the fast path (json.loads) and through PyYAML."""
    fast, generic = _both(text)
    assert fast == generic
    assert fast[0] == field and "which is not 0 but too small for a float" in fast[1], fast
    assert "it would read as " + ("-0.0" if "-1e-400" in text else "0.0") in fast[1]


@pytest.mark.parametrize("text", ["a: [0e-400, -0.0e-999, 0.0, -0]\n", "a: [1e-150, 4.9e-324, 2.5E-300]\n",
                                  "a: '1e-400'\n"])
def test_zeros_small_floats_and_strings_are_not_underflows(text):
    """A zero however written, a float that is small but not 0 (a region the fast path
    still reads), a quoted string: read as before."""
    fast, generic = _both(text)
    assert fast == generic and isinstance(fast, dict), fast
    if text.startswith("a: [1e"):
        assert _takes_fast_path(text) and fast["a"][1][0] == "float" and fast["a"][1][1] > 0


def _nested(form: str, depth: int) -> str:
    """``a:`` holding ``depth`` collections inside one another (the top mapping is one more)."""
    if form == "flow":
        return "a: " + "[" * depth + "1" + "]" * depth + "\n"
    if form == "flow map":
        return "a: " + "{b: " * depth + "1" + "}" * depth + "\n"
    if form == "block":
        return "a:\n" + "".join("  " * k + "-\n" for k in range(1, depth)) + "  " * depth + "- 1\n"
    if form == "block map":
        return "a:\n" + "".join("  " * k + f"k{k}:\n" for k in range(1, depth)) + "  " * depth + "k: 1\n"
    return "a:\n  " + "- " * depth + "1\n"  # compact block sequences on one line


@pytest.mark.parametrize("loader", ["libyaml", "pure Python"])
@pytest.mark.parametrize("depth", [yamlio.MAX_DEPTH, 1100])
@pytest.mark.parametrize("form", ["flow", "flow map", "block", "block map", "compact"])
def test_nesting_past_the_limit_is_refused_naming_the_file_and_the_limit(monkeypatch, loader, depth, form):
    """1100 deep in a flow list took the fast path, where json.loads raised RecursionError
    (exit 3); libyaml stopped at 1000 without naming a limit, and the pure-Python composer
    recursed. One refusal now, naming the file and MAX_DEPTH, whichever path reads it."""
    if loader == "pure Python":
        monkeypatch.setattr(yamlio, "_LOADER", SpecLoader)
    text = _nested(form, depth)  # the top mapping and ``depth`` more: one past the limit at least
    fast, generic = _both(text)
    assert fast == generic
    field, message = fast
    assert field == "spec.yaml" and message.startswith(f"YAML nested more than {yamlio.MAX_DEPTH} deep")
    assert f"more than the limit of {yamlio.MAX_DEPTH}" in message and "\n" not in message


@pytest.mark.parametrize("form", ["flow", "flow map", "block", "block map", "compact"])
def test_nesting_at_the_limit_is_read(form):
    text = _nested(form, yamlio.MAX_DEPTH - 1)
    fast, generic = _both(text)
    assert fast == generic and isinstance(fast, dict)
    node, depth = fast["a"], 1
    while not isinstance(node, tuple):  # down to the scalar, typed by _typed
        node = node[0] if isinstance(node, list) else next(iter(node.values()))
        depth += 1
    assert depth == yamlio.MAX_DEPTH and node == ("int", 1)


def test_a_fast_path_region_counts_its_own_nesting():
    """A long flow list 3 deep under 62 block mappings: 65 deep in all, the region's brackets
    included (the fast path reads the region as one scalar node)."""
    keys = "".join("  " * k + f"k{k}:\n" for k in range(61))
    row = "[" + ", ".join(["[1, 2]"] * 600) + "]"
    text = keys + "  " * 61 + f"x: [{row}]\n"
    assert fast_regions(text, yamlio.FAST_PATH_MIN_CHARS, yamlio.MAX_DEPTH) is not None
    err = _error(text)
    assert err.field == "spec.yaml" and f"more than the limit of {yamlio.MAX_DEPTH}" in err.message
    shallower = "".join("  " * k + f"k{k}:\n" for k in range(58)) + "  " * 58 + f"x: [{row}]\n"
    assert _takes_fast_path(shallower) and load_yaml(shallower, "spec.yaml") == load_yaml(shallower, "x", fast_min=None)


@pytest.mark.parametrize("text, field", [
    ("simulation:\n  seed: 1" + "0" * 5000 + "\n", "simulation.seed"),
    ("system:\n  A: [[1, -" + "9" * 4400 + "]]\n", "system.A[0][1]"),
])
def test_an_integer_longer_than_python_reads_is_refused_naming_its_field(tmp_path, text, field):
    """Past Python's int-digit limit the reader's message was Python's ("use
    sys.set_int_max_str_digits()"), naming the file: now the field, in the format's words."""
    from cdr_design.errors import SpecError
    from cdr_design.spec.yamlio import load_yaml_file

    path = tmp_path / "long.yaml"
    path.write_text(text)
    with pytest.raises(SpecError) as err:
        load_yaml_file(path)
    assert err.value.field == field and "digits" in err.value.message
    assert "set_int_max_str_digits" not in err.value.message
