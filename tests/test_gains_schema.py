"""docs/gains.schema.json: generated from the gains format's nodes (the vocabulary the spec's
field table uses too), accepted by every document a design writes, and refusing what the
strict reader refuses."""

from __future__ import annotations

import copy
import json

import jsonschema
import pytest

from cdr_design.errors import SpecError
from cdr_design.files import json_text
from cdr_design.gains.reader import validate_document
from cdr_design.gains.schema import schema_text
from cdr_design.spec import parse_spec
from conftest import ROOT

SCHEMA = json.loads((ROOT / "docs" / "gains.schema.json").read_text())
VALIDATOR = jsonschema.Draft202012Validator(SCHEMA)


def test_the_committed_schema_is_the_generated_one():
    """Regenerate with: python -m cdr_design.gains.schema > docs/gains.schema.json"""
    assert (ROOT / "docs" / "gains.schema.json").read_text() == schema_text()
    jsonschema.Draft202012Validator.check_schema(SCHEMA)


def test_every_config_and_every_release_one_file_follows_it(docs):
    for name, doc in docs.items():
        assert not list(VALIDATOR.iter_errors(json.loads(json_text(doc)))), name
    for path in sorted((ROOT / "tests" / "data").glob("release1_*.json")):
        assert not list(VALIDATOR.iter_errors(json.loads(path.read_text()))), path.name


def _both_refuse(doc: dict) -> str:
    """The schema and the reader both refuse ``doc``; returns the reader's field."""
    assert list(VALIDATOR.iter_errors(doc)), "the schema accepted it"
    with pytest.raises(SpecError) as err:
        validate_document(doc, parse_spec(doc["spec"]))
    return err.value.field


@pytest.mark.parametrize("name", ["yf22", "yf22_leaderless", "yf22_adaptive"])
def test_what_the_reader_refuses_the_schema_refuses(docs, name):
    good = json.loads(json_text(docs[name]))
    cases = []
    bad = copy.deepcopy(good)
    bad["certificates"]["observer"]["surprise"] = 1
    cases.append((bad, "certificates.observer.surprise"))
    bad = copy.deepcopy(good)
    del bad["gains"]["K"]
    cases.append((bad, "gains.K"))
    bad = copy.deepcopy(good)
    bad["certificates"]["observer"]["rate"] = "fast"
    cases.append((bad, "certificates.observer.rate"))
    bad = copy.deepcopy(good)
    bad["assumptions"][0]["holds"] = 1
    cases.append((bad, "assumptions[0].holds"))
    bad = copy.deepcopy(good)
    bad["provenance"]["solver"] = None
    cases.append((bad, "provenance.solver"))
    for doc, field in cases:
        assert _both_refuse(doc) == field


def test_a_mode_that_is_not_the_documents_is_refused_by_the_schema(docs):
    """format and mode pin one variant: a leader-follower document relabelled leaderless
    fits no variant (its graph section is Lemma 3's)."""
    doc = json.loads(json_text(docs["yf22"]))
    doc["mode"] = "leaderless"
    assert list(VALIDATOR.iter_errors(doc))


def test_the_session_checks_every_document_a_design_builds(monkeypatch, every_document_follows_the_gains_schema):
    """The conftest hook is live: a design whose document grew an unknown key fails at once."""
    import cdr_design.gains.document as document
    import cdr_design.pipeline as pipeline

    real = document.coupling_section
    monkeypatch.setattr(document, "coupling_section", lambda cr: {**real(cr), "unexpected": True})
    with pytest.raises(AssertionError, match=r"breaks docs/gains.schema.json: certificates.coupling"):
        pipeline.design(parse_spec(json.loads((ROOT / "tests" / "data" / "release1_yf22.json").read_text())["spec"]))
