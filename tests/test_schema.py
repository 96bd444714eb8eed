"""The spec's JSON Schema (cdr_design.spec.schema) and the field table that drives it and
the parser (cdr_design.spec.table): the committed copy is current, the schema is valid
draft 2020-12, it accepts every spec the parser accepts that we can find, and it refuses
every structural error the parser refuses (the corpus below)."""

from __future__ import annotations

import copy
import math
import dataclasses

import jsonschema
import pytest

from conftest import CONFIGS, ROOT
from test_spec import BAD, BAD_COMPACT, _adjacency_doc, _with_compact, doc

from cdr_design.errors import SpecError
from cdr_design.spec import Mode, SimulationSpec, parse_spec
from cdr_design.spec.parser import SECTION_KEYS, TOP_KEYS
from cdr_design.spec.schema import schema_text, spec_schema
from cdr_design.spec.table import (FIELDS, GIVEN, SECTIONS, Choice, Field, Integer, ListOf, Number, Row, Section,
                                   Text, Union, default, field, keys, required)
from cdr_design.spec.yamlio import load_yaml_file

VALIDATOR = jsonschema.Draft202012Validator(spec_schema())
CONFIG_PATHS = sorted(CONFIGS.glob("*.yaml"))
CONFIG_IDS = [p.stem for p in CONFIG_PATHS]


def _configs() -> dict[str, object]:
    return {p.stem: load_yaml_file(p) for p in CONFIG_PATHS}


CONFIG_DOCS = _configs()


def parser_refuses(d: object) -> SpecError | None:
    try:
        parse_spec(d, simulation_memory=False)
    except SpecError as err:
        return err
    return None


def schema_errors(d: object) -> list[str]:
    return [e.message for e in VALIDATOR.iter_errors(d)]


# -------------------------------------------------------------- the committed copy


def test_committed_schema_is_the_generated_one():
    """Regenerate with: python -m cdr_design.spec.schema > docs/spec.schema.json"""
    committed = (ROOT / "docs" / "spec.schema.json").read_text(encoding="utf-8")
    assert committed == schema_text(), "docs/spec.schema.json is stale: python -m cdr_design.spec.schema > docs/spec.schema.json"


def test_schema_is_valid_draft_2020_12():
    schema = spec_schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    assert schema["additionalProperties"] is False and schema["required"] == list(required(""))


def _objects(schema: object, path: str = "#"):
    """Every object schema (one with ``properties``) inside ``schema``, with where it is."""
    if isinstance(schema, dict):
        if "properties" in schema and schema.get("type") in ("object", ["object", "null"]):
            yield path, schema
        for key, value in schema.items():
            yield from _objects(value, f"{path}/{key}")
    elif isinstance(schema, list):
        for k, value in enumerate(schema):
            yield from _objects(value, f"{path}/{k}")


def test_every_section_is_closed_and_every_key_described():
    found = list(_objects(spec_schema()))
    assert len(found) == len(SECTIONS)  # the top level, system, graph, design, simulation, compact edges
    for where, obj in found:
        assert obj["additionalProperties"] is False, where
        for key, prop in obj["properties"].items():
            assert prop["description"].strip(), f"{where}/{key}"


# ------------------------------------------------------------- accepted documents


@pytest.mark.parametrize("name", CONFIG_IDS)
def test_every_shipped_config_and_its_normalised_form_validate(name):
    d = CONFIG_DOCS[name]
    assert schema_errors(d) == []
    assert schema_errors(parse_spec(copy.deepcopy(d), simulation_memory=False).normalised()) == []


def _accepted_variants() -> list[tuple[str, dict]]:
    """Specs the parser accepts, from the spec tests' fixtures and a few forms the configs do not use."""
    out = []
    d = doc()
    _with_compact()(d)
    out.append(("compact edges", d))
    d = doc()
    _with_compact(weight=None)(d)
    out.append(("compact edges, weight null", d))
    out.append(("adjacency without agents", _adjacency_doc([[0, 1, 0], [0, 0, 2.5], [1e-9, 0, 0]])))
    d = _adjacency_doc([[0, 1], [1, 0]], agents=["a", 7])
    d["design"]["leader"] = 7
    out.append(("adjacency with names", d))
    d = doc()
    d["graph"] = {"agents": ["a", "b", 3], "edges": [["a", "b", 0.5], [3, "a"], ["b", 3, 1e9]], "adjacency": None}
    d["design"] = {"mode": "adaptive", "c0": 0.3, "K": [[1e-3, 2, 3, 4]], "leader": None, "c": None}
    d["simulation"] = {"x0": [[1, 2, 3, 4]] * 3, "w0": [[0.5, -0.5]] * 3, "seed": 7, "samples": 2}
    out.append(("named agents, adaptive", d))
    d = doc()
    del d["system"]["F"]
    d["system"].update(D=[[1, 0.3], [0.2, 1], [0, 0.7], [0.1, 0]], F=None, inputs=["u"], states=None)
    d["design"] = {"mode": "leaderless", "K": "lqr", "c": "fastest", "coupling": "exact", "decay_rate": 0,
                   "gain_bound": 1e12, "observer": "lmi", "c0": 2}
    d["simulation"] = None
    d["description"] = None
    out.append(("D only, leaderless, every design knob", d))
    d = doc()
    d["design"].update(leader=4, recipe="optimal", c="auto", coupling="lemma3", observer="riccati")
    d["simulation"].update(horizon=1e6, tolerance=0.999, samples=None)
    out.append(("leader-follower knobs", d))
    for path in sorted((ROOT / "tests" / "data").glob("*.yaml")):  # the spec fixtures other tests design
        out.append((f"tests/data/{path.name}", load_yaml_file(path)))
    return out


@pytest.mark.parametrize("label, d", _accepted_variants(), ids=[v[0] for v in _accepted_variants()])
def test_the_schema_accepts_what_the_parser_accepts(label, d):
    assert parser_refuses(copy.deepcopy(d)) is None
    assert schema_errors(d) == []


# ------------------------------------------------------------------------ corpus

#: A value of each JSON type, for "a wrong type": a numeric-looking string (the classic
#: mistake), a boolean (YAML 1.1's yes/no), a non-integer number, a list, a mapping.
_WRONG = {"string": "1", "boolean": True, "number": 1.5, "array": [1], "object": {"zzz": 1}}


def _json_types(t) -> set[str]:
    """The JSON types a value of ``t`` may have (integer counted as number only if t admits 1.5)."""
    if isinstance(t, Number):
        return {"number"}
    if isinstance(t, Integer):
        return {"integer"}
    if isinstance(t, (Text, Choice)):
        return {"string"}
    if isinstance(t, (ListOf, Row)):
        return {"array"}
    if isinstance(t, Section):
        return {"object"}
    assert isinstance(t, Union)
    return set().union(*map(_json_types, t.alternatives))


def _wrong_values(f: Field) -> list[tuple[str, object]]:
    """Values ``f`` refuses for their type alone (whatever the rest of the spec)."""
    admitted = _json_types(f.type)
    out = [(kind, value) for kind, value in _WRONG.items() if kind not in admitted]  # 1.5 is no integer
    if isinstance(f.type, Choice) or (isinstance(f.type, Union) and any(isinstance(a, Choice) for a in f.type.alternatives)):
        out.append(("bad word", "zzz-not-a-choice"))
    if f.type == _matrix_like(f):
        out += [("1-D list", [1.0, 2.0]), ("string entry", [["1"]]), ("boolean entry", [[True]]),
                ("row not a list", [1.0, [2.0]]), ("empty", []), ("empty row", [[]])]
    return out


def _matrix_like(f: Field):
    """``f.type`` if it is a matrix (a list of lists of numbers) or a union holding one, else None."""
    ts = f.type.alternatives if isinstance(f.type, Union) else (f.type,)
    for t in ts:
        if isinstance(t, ListOf) and isinstance(t.item, ListOf):
            return f.type
    return None


def _node(d: dict, section: str) -> dict | None:
    """The mapping of ``section`` in ``d`` (None if absent or not a mapping)."""
    node = d
    for part in filter(None, section.split(".")):
        node = node.get(part) if isinstance(node, dict) else None
    return node if isinstance(node, dict) else None


def _mutations(name: str, d: dict) -> list[tuple[str, dict]]:
    out = []

    def mutated(label: str, section: str, change) -> None:
        new = copy.deepcopy(d)
        change(_node(new, section))
        out.append((f"{name}: {label}", new))

    for section in SECTIONS:
        if _node(d, section) is None:
            continue
        mutated(f"unknown key in '{section}'", section, lambda n: n.__setitem__("zzz_unknown", 1))
        for key in required(section):
            mutated(f"{section}.{key} removed", section, lambda n, k=key: n.pop(k))
            mutated(f"{section}.{key} null", section, lambda n, k=key: n.__setitem__(k, None))
        for g in (g for g in GIVEN if g.section == section):
            mutated(f"none of {', '.join(g.keys)} in '{section}'", section,
                    lambda n, ks=g.keys: [n.pop(k, None) for k in ks])
        for f in FIELDS:
            if f.section != section or (f.key not in _node(d, section) and f.key in ("agents", "edges", "adjacency")):
                continue  # graph's keys exclude one another: only the given ones are retyped
            for kind, value in _wrong_values(f):
                mutated(f"{f.path} {kind}", section, lambda n, k=f.key, v=value: n.__setitem__(k, v))
    return out


def _mode_mutations() -> list[tuple[str, dict, str]]:
    """Each mode-bound design key given (with a value valid in its own mode) in each other mode."""
    samples = {"leader": 1, "recipe": "paper", "c": 10, "coupling": "exact", "decay_rate": 0.5, "string_gain": 1.2, "settle": 30}
    out = []
    for f in FIELDS:
        if f.modes is None:
            continue
        for mode in Mode:
            if mode not in f.modes:
                d = doc()
                d["design"] = {"mode": mode.value, f.key: samples[f.key]}
                out.append((f"{f.path} in {mode.value} mode", d, f.path))
    return out


def _corpus() -> list[tuple[str, dict]]:
    out = [item for name, d in CONFIG_DOCS.items() for item in _mutations(name, d)]
    compact = doc()
    _with_compact()(compact)
    out += _mutations("yf22 compact", compact)
    out += _mutations("yf22 adjacency", _adjacency_doc([[0, 1, 0, 0, 0], [0, 0, 1, 0, 0], [0, 0, 0, 1, 0],
                                                        [0, 0, 0, 0, 1], [1, 0, 0, 0, 0]]))
    out += [(label, d) for label, d, _ in _mode_mutations()]
    return out


#: The spec tests' bad specs the schema cannot refuse: not structural, so left out of the
#: corpus.  Shapes against other matrices or within one (square, ragged rows, n, m, s, N),
#: label counts, names against the agents (unknown, duplicate once written as strings, a
#: self-loop, a repeated edge, a diagonal entry), a NaN (JSON has none; YAML's .nan passes
#: JSON Schema's bounds, every comparison with NaN being false), and 5.0 agents (JSON Schema's
#: "integer" is any number with a zero fraction; the parser wants a YAML integer).
NOT_STRUCTURAL = {
    "A not square", "A ragged", "A nan", "S not square", "F wrong rows", "F wrong cols", "D wrong rows",
    "states wrong count", "inputs wrong count", "float agents", "duplicate agent names", "unknown agent",
    "unknown agent range", "self-loop", "duplicate edge", "adjacency wrong size", "adjacency diagonal",
    "adjacency nan", "leader unknown", "K wrong shape", "x0 wrong rows", "x0 wrong cols", "w0 wrong cols",
    # compact edges: the columns' lengths against one another, and the agents they name
    "to too short", "weight too long", "unknown sender", "duplicate",
}


def _harvested() -> list[tuple[str, dict]]:
    out = []
    for label, mutate, _, _ in BAD:
        d = doc()
        mutate(d)
        out.append((label, d))
    for label, columns, _, _ in BAD_COMPACT:
        d = doc()
        _with_compact(**columns)(d)
        out.append((f"compact {label}", d))
    return out


CORPUS = _corpus() + [(label, d) for label, d in _harvested()
                      if label not in NOT_STRUCTURAL and label.removeprefix("compact ") not in NOT_STRUCTURAL]


def test_the_corpus_is_large_and_covers_every_field():
    labels = [label for label, _ in CORPUS]
    assert len(labels) == len(set(labels))
    assert len(CORPUS) > 500
    touched = {f.path for f in FIELDS if any(f" {f.path} " in f" {label} " for label in labels)}
    untouched = {f.path for f in FIELDS} - touched
    assert untouched == set()
    assert NOT_STRUCTURAL <= {label.removeprefix("compact ") for label, _ in _harvested()}


def _group(label: str) -> str:
    return label.split(":")[0] if ":" in label else "spec tests and modes"


GROUPS = sorted({_group(label) for label, _ in CORPUS})


@pytest.mark.parametrize("group", GROUPS)
def test_the_schema_refuses_what_the_parser_refuses(group):
    """One test per base document (a parametrised test per case costs pytest more than the case)."""
    cases = [(label, d) for label, d in CORPUS if _group(label) == group]
    accepted = [label for label, d in cases if parser_refuses(copy.deepcopy(d)) is None]
    assert accepted == [], "the parser accepts these"
    missed = [f"{label} ({parser_refuses(copy.deepcopy(d))})" for label, d in cases if VALIDATOR.is_valid(d)]
    assert missed == [], "the schema accepts what the parser refuses"
    assert len(cases) >= 7


@pytest.mark.parametrize("label, d, path", _mode_mutations(), ids=[m[0] for m in _mode_mutations()])
def test_a_key_outside_its_mode_is_refused_by_both_naming_the_key(label, d, path):
    assert parser_refuses(copy.deepcopy(d)).field == path
    assert schema_errors(d)


# ---------------------------------------------------- the table drives the parser


def _probe_allowed(section: str) -> tuple[str, ...]:
    """The keys the parser says it allows in ``section`` (its unknown-key message)."""
    d = doc()
    if section == "graph.edges":
        _with_compact()(d)
    _node(d, section)["zzz_unknown"] = 1
    err = parser_refuses(d)
    assert err.field == ".".join(filter(None, (section, "zzz_unknown")))
    return tuple(err.message.split("allowed keys are ")[1].split(", "))


@pytest.mark.parametrize("section", SECTIONS)
def test_the_parser_allows_exactly_the_table_keys(section):
    assert _probe_allowed(section) == keys(section)


@pytest.mark.parametrize("section", SECTIONS)
def test_the_parser_requires_exactly_the_table_required_keys(section):
    d = doc()
    if section == "graph.edges":
        _with_compact()(d)
    missing = set()
    for key in list(_node(d, section)):
        new = copy.deepcopy(d)
        del _node(new, section)[key]
        err = parser_refuses(new)
        if err is not None and err.field == ".".join(filter(None, (section, key))) and \
                err.message == "required key missing":
            missing.add(key)
    given = set(_node(d, section))
    assert missing == set(required(section)) & given
    assert set(required(section)) <= given  # the yf22 document gives every required key, so all were probed


def test_study_paths_are_the_table_sections():
    assert TOP_KEYS == keys("")
    assert set(SECTION_KEYS) == {f.key for f in FIELDS if f.section == "" and isinstance(f.type, Section)}
    for section, ks in SECTION_KEYS.items():
        assert ks == keys(section)


def test_defaults_are_the_table_defaults():
    d = doc()
    d["design"] = {"mode": "leader-follower"}
    del d["simulation"]
    spec = parse_spec(d)
    for f in dataclasses.fields(SimulationSpec):
        assert getattr(spec.simulation, f.name) == default(f"simulation.{f.name}") == f.default, f.name
    for key in ("K", "recipe", "coupling", "observer"):
        assert getattr(spec.design, key) is default(f"design.{key}"), key
    d["design"] = {"mode": "adaptive"}
    assert parse_spec(d).design.c0 == default("design.c0")
    assert spec_schema()["properties"]["simulation"]["properties"]["samples"]["default"] == default("simulation.samples")


# ------------------------------------------------- bounds: the table's = the parser's


def _numeric(t):
    """The Number or Integer of a type (the numeric alternative of a union), or None."""
    if isinstance(t, (Number, Integer)):
        return t
    if isinstance(t, Union):
        found = [a for a in t.alternatives if isinstance(a, (Number, Integer))]
        return found[0] if found else None
    return None


def _edge_values(t) -> list[object]:
    """Values at and just beyond each bound of ``t`` (floats one ulp away: both sides compare
    exactly, so no tolerance is involved)."""
    out = []
    if isinstance(t, Integer):
        if t.minimum is not None:
            out += [t.minimum, t.minimum - 1]
        return out
    for bound, inward in ((t.minimum, math.inf), (t.exclusive_minimum, math.inf), (t.maximum, -math.inf),
                          (t.exclusive_maximum, -math.inf)):
        if bound is not None:
            out += [float(bound), math.nextafter(float(bound), -inward), math.nextafter(float(bound), inward)]
    return out


def _bound_cases() -> list[tuple[str, dict]]:
    cases = []
    for f in FIELDS:
        t = _numeric(f.type)
        if t is None or f.section not in ("design", "simulation"):
            continue  # graph.agents: a count against the edges' names is not a bound; matrices below
        for value in _edge_values(t):
            d = doc()
            d[f.section][f.key] = value
            cases.append((f"{f.path} = {value!r}", d))
    entry = field("system.A").type.item.item
    for value in _edge_values(entry):
        d = doc()
        d["system"]["A"][0][0] = value
        cases.append((f"system.A[0][0] = {value!r}", d))
    weight = field("graph.edges").type.alternatives[0].item.items[2]
    for value in _edge_values(weight):
        d = doc()
        d["graph"]["edges"][0].append(value)
        cases.append((f"graph.edges[0] weight {value!r}", d))
    for alternative in field("graph.adjacency").type.item.item.alternatives:
        for value in _edge_values(alternative):
            d = _adjacency_doc([[0, 1], [value, 0]])
            cases.append((f"graph.adjacency[1][0] = {value!r}", d))
    return cases


def test_the_table_bounds_are_the_parser_bounds():
    """At each bound of the table and one step either side, the parser and the schema agree."""
    cases = _bound_cases()
    disagree = []
    for label, d in cases:
        parser_ok = parser_refuses(copy.deepcopy(d)) is None
        if parser_ok != VALIDATOR.is_valid(d):
            disagree.append(f"{label}: parser {'accepts' if parser_ok else 'refuses'}")
    assert disagree == []
    refused = sum(parser_refuses(copy.deepcopy(d)) is not None for _, d in cases)
    assert len(cases) > 40 and 0 < refused < len(cases)


def test_cdr_design_schema_prints_the_committed_schema():
    from typer.testing import CliRunner

    from cdr_design.cli.design import app

    result = CliRunner().invoke(app, ["--schema"])
    assert result.exit_code == 0, result.output
    import json

    committed = (ROOT / "docs" / "spec.schema.json").read_text()
    assert result.output == committed and json.loads(result.output)["$schema"].endswith("2020-12/schema")
