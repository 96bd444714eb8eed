"""Defects found while reviewing issue 9's work, each with the input that showed it."""

from __future__ import annotations

import json

import yaml

from cdr_design.pipeline import design
from cdr_design.proof.document import prove_text
from cdr_design.proof.outcome import Outcome
from cdr_design.spec import parse_spec

from conftest import CONFIGS


def test_exact_proof_of_an_adaptive_document_whose_agents_are_a_count():
    """The spec format allows ``agents: 6``; the adaptive proof read the names from the
    list form only and raised TypeError (cdr-verify --exact exit 3)."""
    doc = design(parse_spec(yaml.safe_load((CONFIGS / "yf22_adaptive.yaml").read_text()))).document()
    doc["spec"]["graph"]["agents"] = len(doc["spec"]["graph"]["agents"])
    report = prove_text(json.dumps(doc))
    by_key = {p.key: p for p in report.proofs}
    assert by_key["exact.graph.symmetric"].outcome is Outcome.PROVEN
    assert by_key["exact.graph.connected"].outcome is Outcome.PROVEN
    assert report.proven


def test_cli_methods_are_the_simulators():
    """--method's choices and the simulator's METHODS are one list."""
    from cdr_design.cli.verify import Method
    from cdr_design.simulation.simulator import METHODS

    assert tuple(m.value for m in Method) == METHODS
