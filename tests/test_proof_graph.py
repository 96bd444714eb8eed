"""Exact proofs of the graph and coupling claims (cdr_design/proof/graph.py; issue 8, sections 3-4).

Every verdict here is exact: a tamper is refuted by an exact sign, a boundary case
(a claim that holds with equality, or misses by 1e-30) is decided the right way,
where no floating-point comparison could tell the two apart.
"""

from __future__ import annotations

import copy
import json
import sys
from pathlib import Path

import numpy as np
import pytest
from flint import fmpq, fmpq_mat

from cdr_design.files import json_text
from cdr_design.pipeline import design
from cdr_design.proof.graph import diagonally_dominant, lemma3_matrix, prove_graph
from cdr_design.proof.linalg import q
from cdr_design.proof.outcome import ProofOutcome
from cdr_design.proof.document import prove_text
from cdr_design.proof.rational import exact_json, exact_problem
from cdr_design.spec import load_spec, parse_spec

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = sorted((ROOT / "configs").glob("*.yaml"))
RELEASE1 = sorted((ROOT / "tests" / "data").glob("release1_*.json"))

#: The keys each kind of document must produce (a proof that silently skipped a claim fails).
EXPECTED = {
    "yf22": {"exact.graph.P", "exact.graph.r0", "exact.graph.lemma3", "exact.coupling.lemma3",
             "exact.coupling.spectral", "exact.coupling.spectral_c", "exact.coupling.exact"},
    # Lemma 3's P and r0 are proven only where the lemma3 route is claimed (issue 8, section 3)
    "yf22_fastest": {"exact.coupling.c", "exact.coupling.exact"},
    "yf22_adaptive": {"exact.graph.symmetric", "exact.graph.connected", "exact.coupling.c0"},
    "yf22_leaderless": {"exact.coupling.lemma3", "exact.coupling.spectral", "exact.coupling.spectral_c",
                        "exact.coupling.exact"},
    "platoon40": {"exact.coupling.c", "exact.coupling.spectral", "exact.coupling.spectral_c",
                  "exact.coupling.exact"},
}


def _claim_lemma3(doc) -> dict:
    """The document with a lemma3 claim added, so that the exact proof judges Lemma 3's P and r0."""
    doc["certificates"]["coupling"]["claims"]["lemma3"] = {"c_min": doc["certificates"]["graph"]["c_min"]}
    return doc


def _doc(source) -> dict:
    """The exact document of a designed spec (a path or a parsed spec)."""
    spec = load_spec(source) if isinstance(source, (str, Path)) else source
    return exact_json(json_text(design(spec).document()))


#: The witnesses (w, X) come from float solves, so a verdict could in principle depend on the
#: BLAS kernel; the decisions are exact.  CI runs these again under a second kernel.
pytestmark = pytest.mark.numerics


@pytest.fixture(scope="module")
def docs(config_designs) -> dict:
    """Every shipped config's document, exact (the designs are shared with the other tests)."""
    return {name: exact_json(json_text(d.document())) for name, d in config_designs.items()}


def _by_key(doc: dict) -> dict:
    return {r.key: r for r in prove_graph(exact_problem(doc))}


def _outcome(doc: dict, key: str) -> ProofOutcome:
    return _by_key(doc)[key].outcome


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.stem)
def test_every_shipped_config_is_proven(path, docs):
    proofs = _by_key(docs[path.stem])
    assert proofs, "no claim judged"
    bad = {k: (r.outcome.value, r.detail) for k, r in proofs.items() if r.outcome is not ProofOutcome.PROVEN}
    assert not bad
    assert EXPECTED.get(path.stem, set()) <= set(proofs)


@pytest.mark.parametrize("path", RELEASE1, ids=lambda p: p.stem)
def test_release1_documents_are_proven(path):
    proofs = _by_key(exact_json(path.read_text()))
    assert {"exact.coupling.lemma3", "exact.coupling.error_dynamics"} <= set(proofs)
    assert all(r.outcome is ProofOutcome.PROVEN for r in proofs.values()), {k: r.detail for k, r in proofs.items()}


def test_release1_c_below_lemma3_minimum_is_refuted():
    doc = exact_json((ROOT / "tests" / "data" / "release1_yf22.json").read_text())
    g = doc["certificates"]["graph"]
    doc["gains"]["c"] = 2 * max(q(x) for x in g["P"]) / q(g["r0"]) * (1 - fmpq(1, 10 ** 12))
    assert _outcome(doc, "exact.coupling.lemma3") is ProofOutcome.REFUTED


# ------------------------------------------------------------------ Lemma 3


def _paper_P(doc: dict) -> list[fmpq]:
    """The paper's recipe, exactly: P = diag(Lbar^-1 1)^-1."""
    rows, _ = exact_problem(doc).follower_rows()
    m = len(rows)
    L = fmpq_mat(m, m)
    for i, row in enumerate(rows):
        for j, v in row.items():
            L[i, j] = v
    x = L.solve(fmpq_mat(m, 1, [1] * m))
    return [1 / x[i, 0] for i in range(m)]


def test_paper_recipe_on_the_lemma3_counterexample_is_refuted(docs):
    doc = _claim_lemma3(copy.deepcopy(docs["lemma3_counterexample"]))
    assert doc["certificates"]["graph"]["recipe"] == "transpose"
    assert _outcome(doc, "exact.graph.lemma3") is ProofOutcome.PROVEN  # the stored (transpose) witness
    P = _paper_P(doc)
    # docs/maths.md, M5: x = Lbar^-1 1 = (4, 5, 6, 16/3, 6) exactly
    assert [1 / p for p in P] == [4, 5, 6, fmpq(16, 3), 6]
    doc["certificates"]["graph"]["P"] = P
    doc["certificates"]["graph"]["r0"] = fmpq(1, 10 ** 12)  # any r0 > 0: lambda_min(Z) = -0.0813 < 0
    proof = _by_key(doc)["exact.graph.lemma3"]
    assert proof.outcome is ProofOutcome.REFUTED
    assert "not positive semidefinite" in proof.detail
    # the construction is the counterexample (float check of the matrix the proof refuted; its
    # lambda_min is -0.0813, far from 0 at any rounding)
    Z = lemma3_matrix(exact_problem(doc).follower_rows()[0], P, fmpq(0))
    dense = np.array([[float(row.get(j, 0)) for j in range(len(Z))] for row in Z])
    assert np.linalg.eigvalsh(dense)[0] == pytest.approx(-0.0813, abs=1e-3)


def test_diagonal_dominance_decides_at_the_boundary():
    # Z = [[1, -1], [-1, 1]] is dominant with zero slack (and singular): >= 0 holds exactly
    rows = [{0: fmpq(1), 1: fmpq(-1)}, {0: fmpq(-1), 1: fmpq(1)}]
    half = [fmpq(1, 2), fmpq(1, 2)]
    assert diagonally_dominant(lemma3_matrix(rows, half, fmpq(0))) is None
    assert diagonally_dominant(lemma3_matrix(rows, half, fmpq(1, 10 ** 30))) == 0


def test_c_below_lemma3_minimum_is_refuted_and_equality_proven(docs):
    doc = copy.deepcopy(docs["yf22"])
    g = doc["certificates"]["graph"]
    c_min = 2 * max(q(x) for x in g["P"]) / q(g["r0"])
    doc["gains"]["c"] = c_min
    assert _outcome(doc, "exact.coupling.lemma3") is ProofOutcome.PROVEN
    doc["gains"]["c"] = c_min * (1 - fmpq(1, 10 ** 30))
    assert _outcome(doc, "exact.coupling.lemma3") is ProofOutcome.REFUTED


def test_nonpositive_P_or_r0_is_refuted(docs):
    doc = copy.deepcopy(docs["yf22"])
    doc["certificates"]["graph"]["P"][2] = fmpq(0)
    assert _outcome(doc, "exact.graph.P") is ProofOutcome.REFUTED
    doc = copy.deepcopy(docs["yf22"])
    doc["certificates"]["graph"]["r0"] = fmpq(-1, 10 ** 30)
    assert _outcome(doc, "exact.graph.r0") is ProofOutcome.REFUTED


# ------------------------------------------------------------------ spectral


def test_spectral_lower_above_the_true_minimum_is_refuted(docs):
    # the paper's graph: min Re eig(Lbar) = 0.180827 (docs/maths.md, table)
    doc = copy.deepcopy(docs["yf22"])
    doc["certificates"]["coupling"]["claims"]["spectral"]["lower"] = fmpq(2, 10)
    proof = _by_key(doc)["exact.coupling.spectral"]
    assert proof.outcome is ProofOutcome.REFUTED and "Collatz-Wielandt" in proof.detail
    doc["certificates"]["coupling"]["claims"]["spectral"]["lower"] = fmpq(1808, 10000)
    assert _outcome(doc, "exact.coupling.spectral") is ProofOutcome.PROVEN


def test_singleton_bound_is_exact_at_the_boundary(docs):
    # platoon40: every follower a singleton with the exact diagonal 1
    doc = copy.deepcopy(docs["platoon40"])
    claim = doc["certificates"]["coupling"]["claims"]["spectral"]
    claim["lower"] = fmpq(1)
    assert _outcome(doc, "exact.coupling.spectral") is ProofOutcome.PROVEN
    claim["lower"] = 1 + fmpq(1, 10 ** 30)
    proof = _by_key(doc)["exact.coupling.spectral"]
    assert proof.outcome is ProofOutcome.REFUTED and "exact diagonal" in proof.detail


def test_c_times_lower_below_one_is_refuted(docs):
    doc = copy.deepcopy(docs["platoon40"])
    doc["certificates"]["coupling"]["claims"]["spectral"]["lower"] = fmpq(1)
    doc["gains"]["c"] = 1 - fmpq(1, 10 ** 30)
    assert _outcome(doc, "exact.coupling.spectral_c") is ProofOutcome.REFUTED


def test_leaderless_bounds_above_alpha_are_refuted(docs):
    # ring 1->2->3->4->5->1 with chord 1->3: eig(L) = 0, 1 +- j, 2, 2 (alpha = 1 exactly)
    doc = copy.deepcopy(docs["yf22_leaderless"])
    doc["certificates"]["coupling"]["claims"]["spectral"]["lower"] = fmpq(101, 100)
    proof = _by_key(doc)["exact.coupling.spectral"]
    assert proof.outcome is ProofOutcome.REFUTED and "source component" in proof.detail
    doc = copy.deepcopy(docs["yf22_leaderless"])
    doc["gains"]["c"] = fmpq(99, 100)  # Theorem 4 needs c alpha >= 1
    assert _outcome(doc, "exact.coupling.lemma3") is ProofOutcome.REFUTED


# ------------------------------------------------------------------ exact route


def test_exact_rate_above_the_true_one_is_refuted(docs):
    # yf22 at c = 10: the true rate is 0.4758 (stored 0.47577)
    doc = copy.deepcopy(docs["yf22"])
    claim = doc["certificates"]["coupling"]["claims"]["exact"]
    claim["rate"] = fmpq(1, 2)
    proof = _by_key(doc)["exact.coupling.exact"]
    assert proof.outcome is ProofOutcome.REFUTED and "not Hurwitz" in proof.detail
    claim["rate"] = fmpq(475, 1000)
    assert _outcome(doc, "exact.coupling.exact") is ProofOutcome.PROVEN


def test_exact_rate_refuted_at_a_singleton(docs):
    doc = copy.deepcopy(docs["platoon40"])
    doc["certificates"]["coupling"]["claims"]["exact"]["rate"] = fmpq(1)  # true rate 0.411
    proof = _by_key(doc)["exact.coupling.exact"]
    assert proof.outcome is ProofOutcome.REFUTED and "lambda = 1" in proof.detail


def _jordan_chain_spec(k: int = 5):
    """leader -> a1; a_i <-> b_i; b_i -> a_(i+1) (tests/test_enclosure.py): every block [[2, -1], [-1, 1]],
    each eigenvalue (3 +- sqrt 5) / 2 of Lbar in a Jordan block of size k."""
    import yaml
    doc = yaml.safe_load((ROOT / "configs" / "yf22.yaml").read_text())
    edges = [[1, 2]]
    for i in range(k):
        a, b = 2 + 2 * i, 3 + 2 * i
        edges += [[a, b], [b, a]] + ([[b, a + 2]] if i < k - 1 else [])
    doc["graph"] = {"agents": 2 * k + 1, "edges": edges}
    doc["design"] = {"mode": "leader-follower", "leader": 1, "K": "auto", "c": 10}
    return parse_spec(doc)


def test_jordan_chain_is_proven_through_its_pair_components():
    doc = _doc(_jordan_chain_spec())
    claims = doc["certificates"]["coupling"]["claims"]
    assert "exact" in claims and "spectral" in claims
    proofs = _by_key(doc)
    assert all(r.outcome is ProofOutcome.PROVEN for r in proofs.values()), {k: r.detail for k, r in proofs.items()}
    detail = proofs["exact.coupling.exact"].detail
    assert "component of 2 agents" in detail and "exact Lyapunov certificate" in detail  # not the Kronecker test
    assert "5 Collatz-Wielandt" in proofs["exact.coupling.spectral"].detail
    # tau of each pair is (3 - sqrt 5) / 2 = 0.381966...: a bound just above it is refuted
    claims["spectral"]["lower"] = fmpq(382, 1000)
    assert _outcome(doc, "exact.coupling.spectral") is ProofOutcome.REFUTED
    claims["spectral"]["lower"] = fmpq(381, 1000)
    assert _outcome(doc, "exact.coupling.spectral") is ProofOutcome.PROVEN


# ------------------------------------------------------------------ adaptive


def test_adaptive_asymmetry_and_c0_are_refuted(docs):
    doc = copy.deepcopy(docs["yf22_adaptive"])
    edges = doc["spec"]["graph"]["edges"]
    edges[0] = list(edges[0][:2]) + [1 + fmpq(1, 10 ** 30)]  # one direction heavier by 1e-30
    proof = _by_key(doc)["exact.graph.symmetric"]
    assert proof.outcome is ProofOutcome.REFUTED and "Theorem 5" in proof.detail
    doc = copy.deepcopy(docs["yf22_adaptive"])
    doc["gains"]["c0"] = fmpq(0)
    assert _outcome(doc, "exact.coupling.c0") is ProofOutcome.REFUTED


# ------------------------------------------------------------------ scale


def test_formation_of_20000_followers_is_proven():
    doc = _doc(parse_spec(_bench_spec_doc(20001)))
    proofs = _by_key(doc)
    assert all(r.outcome is ProofOutcome.PROVEN for r in proofs.values()), {k: r.detail for k, r in proofs.items()}
    assert "exact.graph.lemma3" not in proofs  # not claimed: c = 1.1 is far below Lemma 3's c_min
    proofs = _by_key(_claim_lemma3(doc))
    assert "diagonally dominant" in proofs["exact.graph.lemma3"].detail  # above the charpoly cap
    assert "20,000 singletons" in proofs["exact.coupling.spectral"].detail


def test_leaderless_graph_with_two_sources_is_refuted(docs):
    # drop 5 -> 1 and 1 -> 2 from the ring: agents 1 and 2 receive from no one (two sources),
    # so 0 is a double eigenvalue of L and the disagreement does not decay
    doc = copy.deepcopy(docs["yf22_leaderless"])
    graph = doc["spec"]["graph"]
    graph["edges"] = [e for e in graph["edges"] if [str(x) for x in e[:2]] not in (["5", "1"], ["1", "2"])]
    assert len(graph["edges"]) == len(docs["yf22_leaderless"]["spec"]["graph"]["edges"]) - 2
    proofs = _by_key(doc)
    assert proofs["exact.coupling.spectral"].outcome is ProofOutcome.REFUTED
    assert "2 source components" in proofs["exact.coupling.spectral"].detail
    assert proofs["exact.coupling.exact"].outcome is ProofOutcome.REFUTED
    assert "lambda = 0" in proofs["exact.coupling.exact"].detail


def test_a_false_rate_on_a_large_block_is_never_proven():
    # leader -> a directed ring of 9 followers with one chord: one component of 9 agents, so
    # 9 (n + s) = 54 is above the Kronecker cap; the true rate is proven by enclosures, a
    # false one cannot be refuted there and must be "not proven"
    import yaml
    spec = yaml.safe_load((ROOT / "configs" / "yf22.yaml").read_text())
    ring = [[2 + i, 2 + (i + 1) % 9] for i in range(9)]
    spec["graph"] = {"agents": 10, "edges": [[1, 2], [4, 8]] + ring}
    spec["design"] = {"mode": "leader-follower", "leader": 1, "K": "auto", "c": 10}
    doc = _doc(parse_spec(spec))
    proofs = _by_key(doc)
    assert proofs["exact.coupling.exact"].outcome is ProofOutcome.PROVEN, proofs["exact.coupling.exact"].detail
    assert "component of 9 agents" in proofs["exact.coupling.exact"].detail
    claim = doc["certificates"]["coupling"]["claims"]["exact"]
    claim["rate"] = q(claim["rate"]) + fmpq(1, 100)
    proof = _by_key(doc)["exact.coupling.exact"]
    assert proof.outcome is ProofOutcome.NOT_PROVEN and "Kronecker" in proof.detail


def _bench_spec_doc(N: int) -> dict:
    sys.path.insert(0, str(ROOT / "bench"))
    try:
        from workloads import spec_doc
    finally:
        sys.path.remove(str(ROOT / "bench"))
    return spec_doc(N, "leader-follower")


def test_many_distinct_singletons_are_proven_by_segments_and_a_false_rate_refuted():
    # a 400-follower formation with random weights (3 decimals): hundreds of distinct
    # singleton eigenvalues, covered by segments with one Lyapunov certificate each
    spec = _bench_spec_doc(401)
    rng = np.random.default_rng(1)
    spec["graph"]["edges"] = [[a, b, round(float(rng.uniform(0.5, 2.0)), 3)] for a, b in spec["graph"]["edges"]]
    doc = _doc(parse_spec(spec))
    proof = _by_key(doc)["exact.coupling.exact"]
    assert proof.outcome is ProofOutcome.PROVEN, proof.detail
    assert "segments with a Lyapunov certificate" in proof.detail
    claim = doc["certificates"]["coupling"]["claims"]["exact"]
    claim["rate"] = q(claim["rate"]) + fmpq(1, 100)  # the stored rate is 1e-5 below the proven one
    proof = _by_key(doc)["exact.coupling.exact"]
    assert proof.outcome is ProofOutcome.REFUTED and "at the eigenvalue lambda" in proof.detail


def test_lemma3_above_the_charpoly_cap_without_dominance_is_not_proven(docs, monkeypatch):
    # yf22's paper recipe is not diagonally dominant (its proof is the exact charpoly test);
    # with the cap below its 4 followers nothing decides it: "not proven", never proven
    from cdr_design.proof import graph
    monkeypatch.setattr(graph, "PSD_CAP", 3)
    proof = _by_key(docs["yf22"])["exact.graph.lemma3"]
    assert proof.outcome is ProofOutcome.NOT_PROVEN and "not diagonally dominant" in proof.detail


def test_exact_proof_of_an_adaptive_document_whose_agents_are_a_count(config_designs):
    """The spec format allows ``agents: 6``; the adaptive proof read the names from the
    list form only and raised TypeError (cdr-verify --exact exit 3)."""
    doc = config_designs["yf22_adaptive"].document()
    doc["spec"]["graph"]["agents"] = len(doc["spec"]["graph"]["agents"])
    report = prove_text(json.dumps(doc))
    by_key = {p.key: p for p in report.proofs}
    assert by_key["exact.graph.symmetric"].outcome is ProofOutcome.PROVEN
    assert by_key["exact.graph.connected"].outcome is ProofOutcome.PROVEN
    assert report.proven
