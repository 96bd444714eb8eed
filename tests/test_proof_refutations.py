"""Exact proofs of false or hostile documents: what each must say (found in an adversarial review).

Every test builds a document whose claim is false (judged independently here, in
floats with a margin far above any rounding, or combinatorially) or a hostile but
schema-valid document, and asserts what the exact proof must say.  When a defect is
fixed, its test starts passing and the strict xfail turns the run red: remove the mark.
"""

from __future__ import annotations

import copy
import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.csgraph as csg

from cdr_design.proof.document import prove_document, prove_text
from cdr_design.proof.outcome import ProofOutcome


def _error_abscissa(doc: dict) -> float:
    """The float max real part of the eigenvalues of A_H - c lambda G H over the eigenvalues
    lambda of Lbar (leader-follower): the truth the exact proof must not contradict.  Only
    used where it is far from 0 (margins of order 1, rounding is ~1e-13)."""
    system, graph = doc["spec"]["system"], doc["spec"]["graph"]
    A, B, S = (np.array(system[k], float) for k in ("A", "B", "S"))
    D = B @ np.array(system["F"], float)
    n, s = A.shape[0], S.shape[0]
    A_H = np.block([[A, D], [np.zeros((s, n)), S]])
    G = np.vstack([np.array(doc["gains"]["G_x"]), np.array(doc["gains"]["G_w"])])
    H = np.hstack([np.eye(n), np.zeros((n, s))])
    names = graph["agents"]
    N = len(names)
    L = np.zeros((N, N))
    for a, b, w in graph["edges"]:
        i, j = names.index(b), names.index(a)  # b receives from a
        L[i, j] -= w
        L[i, i] += w
    keep = [k for k, a in enumerate(names) if a != doc["spec"]["design"]["leader"]]
    Lbar = L[np.ix_(keep, keep)]
    c = doc["gains"]["c"]
    return max(np.linalg.eigvals(A_H - c * lam * G @ H).real.max() for lam in np.linalg.eigvals(Lbar))


def _negative_c(doc: dict) -> dict:
    doc = copy.deepcopy(doc)
    doc["gains"]["c"] = -1.0
    return doc


# --------------------------------------------------------------- priority 1-2: false claims proven


def test_negative_c_with_a_negative_spectral_lower_bound_is_not_proven(yf22):
    doc = _negative_c(yf22)
    claims = doc["certificates"]["coupling"]["claims"]
    claims.pop("exact")
    claims.pop("lemma3")
    claims["spectral"]["lower"] = -1.0
    assert _error_abscissa(doc) > 1.0  # the error dynamics diverge: the network does not reach consensus
    report = prove_text(json.dumps(doc))
    assert not report.proven
    assert any(p.key.startswith("exact.coupling") and p.outcome is ProofOutcome.REFUTED for p in report.proofs)


def test_a_document_without_any_coupling_claim_is_not_proven(yf22):
    doc = _negative_c(yf22)
    doc["certificates"]["coupling"]["claims"] = {}
    assert _error_abscissa(doc) > 1.0
    report = prove_text(json.dumps(doc))
    assert not report.proven


def test_a_negative_exact_route_rate_does_not_prove_the_coupling(yf22):
    doc = _negative_c(yf22)
    claims = doc["certificates"]["coupling"]["claims"]
    claims.pop("spectral")
    claims.pop("lemma3")
    claims["exact"]["rate"] = -100.0
    assert _error_abscissa(doc) > 1.0
    report = prove_text(json.dumps(doc))
    assert not report.proven


def test_a_false_decay_error_rate_is_not_proven(yf22):
    doc = copy.deepcopy(yf22)
    doc["certificates"]["decay"]["error_rate"] = 10.0
    doc["certificates"]["decay"]["rate"] = 10.0
    assert _error_abscissa(doc) > -1.0  # the true error rate is about 0.476, far below 10
    report = prove_text(json.dumps(doc))
    assert not report.proven


def test_an_adaptive_document_on_a_disconnected_graph_is_not_proven(docs):
    doc = copy.deepcopy(docs["yf22_adaptive"])
    graph = doc["spec"]["graph"]
    first = set(graph["agents"][:2])
    graph["edges"] = [e for e in graph["edges"] if (e[0] in first) == (e[1] in first)]
    names = graph["agents"]
    rows = [names.index(e[1]) for e in graph["edges"]]
    cols = [names.index(e[0]) for e in graph["edges"]]
    pattern = sp.csr_array((np.ones(len(rows)), (rows, cols)), shape=(len(names), len(names)))
    assert csg.connected_components(pattern, directed=False)[0] == 2  # the truth: two components
    report = prove_text(json.dumps(doc))
    assert not report.proven


# ------------------------------------------------------------------- priority 3: hang


_TINY = textwrap.dedent("""
    import json, sys
    from cdr_design.errors import CdrError
    from cdr_design.proof.document import prove_text
    text = sys.stdin.read()
    try:
        prove_text(text)
    except CdrError:
        pass
    print("done")
""")


def test_a_tiny_exponent_is_refused_or_proven_without_hanging(yf22):
    text = json.dumps(yf22).replace('"K": [[0.0, 0.0, 0.0, 0.0]]', '"K": [[1e-100000000, 0.0, 0.0, 0.0]]', 1)
    assert "1e-100000000" in text
    try:
        ran = subprocess.run([sys.executable, "-c", _TINY], input=text, capture_output=True, text=True, timeout=6)
    except subprocess.TimeoutExpired:
        pytest.fail("the exact proof of a 14-character number did not finish (a guard against a hang, "
                    "not a timing assertion: a fixed reader answers in milliseconds)")
    assert ran.returncode == 0 and ran.stdout.strip() == "done", ran.stderr


# ------------------------------------------------------------------- priority 4: acceptance


def test_a_chain_above_the_psd_cap_is_proven_by_the_claims_it_makes(tmp_path, yf22_doc):
    import yaml

    from cdr_design.pipeline import design
    from cdr_design.spec import load_spec

    N = 160
    yf22_doc["graph"] = {"agents": N, "edges": [[i, i + 1] for i in range(1, N)]}
    yf22_doc["design"].pop("c", None)
    path = tmp_path / "chain.yaml"
    path.write_text(yaml.safe_dump(yf22_doc))
    doc = design(load_spec(path)).document()
    claims = doc["certificates"]["coupling"]["claims"]
    assert "lemma3" not in claims and claims  # the document relies on the other routes only
    report = prove_document(doc)
    assert [p.key for p in report.proofs if p.key.startswith("exact.coupling") and not p.proven] == []
    assert report.proven, [(p.key, p.detail) for p in report.proofs if not p.proven]


def test_a_coupling_gain_beyond_the_float_range_gets_a_verdict_not_an_overflow(docs):
    from cdr_design.errors import CdrError

    doc = copy.deepcopy(docs["yf22_leaderless"])
    doc["gains"]["c"] = 1e308  # a finite JSON number the reader accepts
    try:
        report = prove_text(json.dumps(doc))
    except CdrError:
        return  # a refusal naming the field is an acceptable answer
    assert report.proofs  # a verdict (refuted or not proven), whatever it is


def _verify_exact(tmp_path, doc: dict):
    from typer.testing import CliRunner

    from cdr_design.cli.verify import app

    path = tmp_path / "gains.json"
    path.write_text(json.dumps(doc))
    return CliRunner().invoke(app, [str(path), "--exact", "--certificates-only"])


@pytest.mark.parametrize("form", ["agent count", "adjacency"])
def test_an_embedded_spec_in_another_accepted_graph_form_is_proven(tmp_path, yf22, form):
    doc = copy.deepcopy(yf22)
    graph = doc["spec"]["graph"]
    if form == "agent count":  # the same 5 agents '1'..'5' and the same edges, written as the YAML was
        graph["agents"] = 5
        graph["edges"] = [[int(a), int(b)] for a, b, _ in graph["edges"]]
        doc["spec"]["design"]["leader"] = 1
    else:  # the paper's adjacency rows (receiver, sender), the same graph
        names = graph["agents"]
        adjacency = [[0.0] * len(names) for _ in names]
        for a, b, w in graph.pop("edges"):
            adjacency[names.index(b)][names.index(a)] = w
        graph["adjacency"] = adjacency
    result = _verify_exact(tmp_path, doc)
    assert result.exception is None or isinstance(result.exception, SystemExit), repr(result.exception)
    assert result.exit_code == 0, result.output[-2000:]
