"""Shared fixtures: the paper's YF-22 problem as a spec document, and helpers."""

from __future__ import annotations

import copy
import sys
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"
#: ``cdr-sweep`` as a subprocess of this interpreter (its cluster's processes are its children).
SWEEP = [sys.executable, "-c", "import sys; from cdr_design.cli.sweep import main; sys.argv[0] = 'cdr-sweep'; main()"]


def load_config(name: str) -> dict:
    """A shipped config as a plain dict (to modify in a test)."""
    return yaml.safe_load((CONFIGS / f"{name}.yaml").read_text())


@pytest.fixture
def yf22_doc() -> dict:
    return copy.deepcopy(load_config("yf22"))


@pytest.fixture(scope="session")
def yf22_design():
    from cdr_design.pipeline import design
    from cdr_design.spec import load_spec

    return design(load_spec(CONFIGS / "yf22.yaml"))


@pytest.fixture(scope="session")
def config_designs():
    """Every shipped config designed once per session: {name: Design}."""
    from cdr_design.pipeline import design
    from cdr_design.spec import load_spec

    return {p.stem: design(load_spec(p)) for p in sorted(CONFIGS.glob("*.yaml"))}


@pytest.fixture(scope="module")
def docs(config_designs):
    """Every shipped config's gains document: {name: dict} (deep-copy before editing)."""
    return {name: d.document() for name, d in config_designs.items()}


@pytest.fixture
def yf22(docs):
    """The paper's example's gains document, a fresh copy to tamper with."""
    return copy.deepcopy(docs["yf22"])



@pytest.fixture(scope="session", autouse=True)
def every_document_follows_the_gains_schema():
    """Every gains document a design builds in this test session (``gains.document.design_document``,
    the one builder, which ``Design.save`` and cdr-design write) is validated against the
    published ``docs/gains.schema.json``, as JSON text read back: a document the schema
    refuses fails the test that built it.  Documents a test tampers with are copies, and are
    not built by the design."""
    import json

    import jsonschema

    import cdr_design.pipeline as pipeline
    from cdr_design.files import json_text

    validator = jsonschema.Draft202012Validator(json.loads((ROOT / "docs" / "gains.schema.json").read_text()))
    build = pipeline.design_document

    def checked(design):
        document = build(design)
        error = jsonschema.exceptions.best_match(validator.iter_errors(json.loads(json_text(document))))
        assert error is None, (f"the gains document of {design.spec.name!r} breaks docs/gains.schema.json: "
                               f"{'.'.join(map(str, error.absolute_path))}: {error.message[:300]}")
        return document

    pipeline.design_document = checked
    yield validator
    pipeline.design_document = build
