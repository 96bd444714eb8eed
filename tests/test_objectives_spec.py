"""design.coupling, design.c: fastest, design.decay_rate, design.gain_bound: parsing and bad input."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import pytest
import yaml

from cdr_design.errors import SpecError
from cdr_design.spec import CChoice, Coupling, ObserverRoute, parse_spec, spec_sha256
from cdr_design.spec.yamlio import load_yaml
from conftest import CONFIGS, load_config

DATA = Path(__file__).parent / "data"


def _with(doc, **design):
    doc = copy.deepcopy(doc)
    doc["design"].update(design)
    return doc


def _error(doc) -> SpecError:
    with pytest.raises(SpecError) as info:
        parse_spec(doc)
    return info.value


def test_new_keys_parse_and_round_trip(yf22_doc):
    spec = parse_spec(_with(yf22_doc, coupling="exact", c="fastest", decay_rate=0.5, gain_bound=40))
    d = spec.design
    assert d.coupling is Coupling.EXACT and d.c is CChoice.FASTEST and d.fastest and d.c_value is None
    assert d.decay_rate == 0.5 and d.gain_bound == 40.0
    again = parse_spec(spec.normalised())
    assert again == spec and spec_sha256(again) == spec_sha256(spec)


def test_yaml_scientific_notation_is_a_number(yf22_doc):
    text = yaml.safe_dump(yf22_doc).replace("mode: leader-follower", "mode: leader-follower\n  decay_rate: 1e-3\n  gain_bound: 2.5e+1")
    spec = parse_spec(load_yaml(text, "<test>"))
    assert spec.design.decay_rate == 1e-3 and spec.design.gain_bound == 25.0


def test_specs_without_the_new_keys_hash_as_in_release_one():
    """A spec that does not use the new keys normalises as cdr-gains/1 did: the release-1
    documents' stored hashes still match (else cdr-verify would fail them)."""
    for name in ("yf22", "yf22_leaderless", "lemma3_counterexample"):
        doc = json.loads((DATA / f"release1_{name}.json").read_text())
        spec = parse_spec(doc["spec"])
        assert not {"coupling", "observer"} & set(spec.normalised()["design"])
        assert spec.design.observer is ObserverRoute.AUTO and not spec.design.uses_release2
        assert spec_sha256(spec) == doc["provenance"]["spec_sha256"]


@pytest.mark.parametrize("design, field, words", [
    ({"coupling": "fast"}, "design.coupling", "expected one of auto, lemma3, spectral, exact"),
    ({"coupling": 3}, "design.coupling", "found 3"),
    ({"decay_rate": -0.1}, "design.decay_rate", "beta >= 0"),
    ({"decay_rate": "0.5"}, "design.decay_rate", "without quotes"),
    ({"decay_rate": True}, "design.decay_rate", "boolean"),
    ({"decay_rate": 1e7}, "design.decay_rate", "at most"),
    ({"gain_bound": 0}, "design.gain_bound", "g > 0"),
    ({"gain_bound": -2}, "design.gain_bound", "g > 0"),
    ({"gain_bound": False}, "design.gain_bound", "boolean"),
    ({"gain_bound": 1e-20}, "design.gain_bound", "between"),
    ({"c": "slowest"}, "design.c", "fastest"),
    ({"c": "fastest", "coupling": "lemma3"}, "design.c", "design.coupling lemma3 certifies a lower bound"),
    ({"c": "fastest", "coupling": "spectral"}, "design.c", "auto or exact"),
])
def test_bad_objectives_name_the_field(yf22_doc, design, field, words):
    err = _error(_with(yf22_doc, **design))
    assert err.field == field and words in err.message, err.message


@pytest.mark.parametrize("key, value", [("coupling", "exact"), ("decay_rate", 0.5), ("c", "fastest")])
def test_adaptive_mode_refuses_fixed_gain_objectives(key, value):
    doc = load_config("yf22_adaptive")
    doc["design"][key] = value
    err = _error(doc)
    assert err.field == f"design.{key}" and "adaptive mode" in err.message


def test_adaptive_mode_accepts_a_gain_bound():
    doc = load_config("yf22_adaptive")
    doc["design"]["gain_bound"] = 50
    assert parse_spec(doc).design.gain_bound == 50.0


def test_duplicate_new_key_is_refused(tmp_path):
    text = (CONFIGS / "yf22.yaml").read_text().replace("  c: 10", "  c: 10\n  decay_rate: 0.1\n  decay_rate: 0.2")
    with pytest.raises(SpecError) as info:
        load_yaml(text, "<test>")
    assert "decay_rate" in str(info.value.field) + info.value.message
