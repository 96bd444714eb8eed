"""cdr-gains/1 keeps its own meaning: the release-1 files in tests/data are still verified,
and the /1-only claims (``certificates.error_dynamics``; c held to the Lemma 3 / Theorem 4
c_min, ``certificates.graph.c_min`` reproduced) are still re-checked on them.

These tests were written against /1 documents made by the design; the design now writes
cdr-gains/2, so they tamper the real release-1 files instead (same edits, same strength).
"""

import copy
import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from cdr_design.certify.checks import check_document
from cdr_design.certify.evidence import Status
from cdr_design.certify.verify import check_gains
from cdr_design.cli.verify import app
from cdr_design.synthesis.observer import augmented
from cdr_design.errors import SpecError
from cdr_design.gains.format import LEGACY_FORMAT
from cdr_design.files import write_json_atomic
from cdr_design.spec import parse_spec

DATA = Path(__file__).parent / "data"
NAMES = ("yf22", "yf22_leaderless", "lemma3_counterexample")
runner = CliRunner()


@pytest.fixture(scope="module")
def release1_docs():
    return {name: json.loads((DATA / f"release1_{name}.json").read_text()) for name in NAMES}


@pytest.fixture
def r1(release1_docs):
    """The release-1 file of the paper's example, a fresh copy to tamper with."""
    return copy.deepcopy(release1_docs["yf22"])


def failed_keys(doc):
    return {c.key for c in check_document(doc, parse_spec(doc["spec"])).failed}


def refusal(doc):
    with pytest.raises(SpecError) as err:
        check_document(doc, parse_spec(doc["spec"]))
    return err.value


def set_c(doc, c):
    """Change c in the gains and in the embedded spec alike (a consistent edit)."""
    doc["gains"]["c"] = c
    doc["spec"]["design"]["c"] = c


def recompute_abscissa(doc):
    """Store the error-dynamics abscissa for the document's (edited) c: a consistent edit."""
    spec = parse_spec(doc["spec"])
    A_H, H = augmented(spec.system.A, spec.system.D, spec.system.S)
    G = np.vstack([doc["gains"]["G_x"], doc["gains"]["G_w"]])
    adj = spec.graph.adjacency().toarray()
    lap = np.diag(adj.sum(1)) - adj
    if spec.design.mode.value == "leader-follower":
        lam = np.linalg.eigvals(np.delete(np.delete(lap, spec.design.leader, 0), spec.design.leader, 1))
    else:
        lam = np.linalg.eigvals(lap)
        lam = np.delete(lam, np.argmin(np.abs(lam)))
    c = doc["gains"]["c"]
    doc["certificates"]["error_dynamics"]["spectral_abscissa"] = max(
        np.linalg.eigvals(A_H - c * l * G @ H).real.max() for l in lam)


# ------------------------------------------------------------- honest /1 files


def test_release1_files_are_legacy_and_pass_every_check(release1_docs, tmp_path):
    """The /1 path runs (error dynamics and Theorem 4/6 checks present), nothing is skipped."""
    for name, doc in release1_docs.items():
        assert doc["format"] == LEGACY_FORMAT
        ver = check_gains(write_json_atomic(tmp_path / f"{name}.json", doc))
        statuses = {c.key: c.status for c in ver.checks}
        assert ver.ok, (name, [c.key for c in ver.checks if c.failed])
        assert statuses["coupling"] is Status.PASS and statuses["graph.c_min"] is Status.PASS, name
        assert statuses["error_dynamics"] is Status.PASS, name
        assert statuses["error_dynamics.spectral_abscissa"] is Status.PASS, name
        assert not any(k.startswith("coupling.") or k.startswith("decay.") for k in statuses), name


# ------------------------------------------------------------- /1 coupling semantics


def test_c_below_c_min_fails(r1):
    set_c(r1, 9.0)  # below 2 p_max / r0 = 9.31; the stored abscissa made consistent
    recompute_abscissa(r1)
    assert failed_keys(r1) == {"coupling"}


def test_gains_c_must_be_the_specs_c(r1):
    r1["gains"]["c"] = 20.0  # certified, but not the problem's c = 10
    recompute_abscissa(r1)
    assert failed_keys(r1) == {"gains.c"}


def test_default_c_must_be_1_1_c_min(release1_docs):
    doc = copy.deepcopy(release1_docs["lemma3_counterexample"])  # design.c omitted
    doc["gains"]["c"] *= 1.01
    recompute_abscissa(doc)
    assert failed_keys(doc) == {"gains.c"}


def test_stored_graph_c_min_is_reproduced(r1):
    r1["certificates"]["graph"]["c_min"] = 1.0
    assert failed_keys(r1) == {"graph.c_min"}


def test_tightness_r0(r1):
    graph = r1["certificates"]["graph"]
    lbar_sym_min = min(t["lambda_min"] for t in graph["tried"] if t["recipe"] == graph["recipe"])

    def set_r0(r0):  # a consistent edit: c_min and the tried entry follow r0
        graph["r0"] = graph["tried"][0]["r0"] = r0
        graph["c_min"] = graph["tried"][0]["c_min"] = 2 * max(graph["P"]) / r0

    set_r0(lbar_sym_min * (1 - 1e-9))
    assert failed_keys(r1) == set()
    set_r0(lbar_sym_min * (1 + 1e-9))
    assert failed_keys(r1) == {"lemma3.inequality"}


def test_tightness_c_leader_follower(r1):
    graph = r1["certificates"]["graph"]
    c_min = 2 * max(graph["P"]) / graph["r0"]
    for factor, failed in ((1 + 1e-12, set()), (1, {"coupling"}), (1 - 1e-12, {"coupling"})):
        set_c(r1, c_min * factor)  # a zero margin (factor 1) is a failure
        recompute_abscissa(r1)
        assert failed_keys(r1) == failed, factor


def test_tightness_c_leaderless(release1_docs):
    doc = copy.deepcopy(release1_docs["yf22_leaderless"])
    alpha = doc["certificates"]["graph"]["alpha"]
    for factor, failed in ((1 + 1e-6, set()), (1, {"coupling"}), (1 - 1e-6, {"coupling"})):
        set_c(doc, factor / alpha)  # a zero margin (factor 1) is a failure
        recompute_abscissa(doc)
        assert failed_keys(doc) == failed, factor


def test_cli_names_theorem_6_when_c_is_below_c_min(r1, tmp_path):
    r1["gains"]["c"] = 9.0
    path = tmp_path / "tampered.json"
    path.write_text(json.dumps(r1))
    result = runner.invoke(app, [str(path), "--certificates-only"])
    assert result.exit_code == 1, result.output
    assert "Theorem 6: c >= 2 p_max / r0" in result.output.split("FAILED", 1)[1]


# ------------------------------------------------------------- certificates.error_dynamics


def test_error_dynamics_abscissa_is_rechecked(r1, tmp_path):
    r1["certificates"]["error_dynamics"]["spectral_abscissa"] = 5.0
    ver = check_gains(write_json_atomic(tmp_path / "g.json", r1))
    assert {c.key for c in ver.checks if c.failed} == {"error_dynamics.spectral_abscissa"}


def test_error_dynamics_scope_is_rechecked(r1, tmp_path):
    r1["certificates"]["error_dynamics"]["eigenvalues_used"] = 3
    ver = check_gains(write_json_atomic(tmp_path / "g.json", r1))
    assert {c.key for c in ver.checks if c.failed} == {"error_dynamics.scope"}


def test_deleted_error_dynamics_abscissa_is_malformed(r1):
    del r1["certificates"]["error_dynamics"]["spectral_abscissa"]
    assert refusal(r1).field == "certificates.error_dynamics.spectral_abscissa"


def test_missing_error_dynamics_is_malformed_naming_it(r1):
    del r1["certificates"]["error_dynamics"]
    err = refusal(r1)
    assert err.field == "certificates.error_dynamics" and err.exit_code == 2
    assert "required key missing" in err.message


def test_a_wrong_typed_error_dynamics_abscissa_is_exit_2_naming_it(r1, tmp_path):
    r1["certificates"]["error_dynamics"]["spectral_abscissa"] = None
    path = tmp_path / "g.json"
    path.write_text(json.dumps(r1))
    result = runner.invoke(app, [str(path), "--certificates-only"])
    assert result.exit_code == 2 and "Traceback" not in result.output, result.output
    with pytest.raises(SpecError) as err:
        check_gains(path)
    assert err.value.field == "certificates.error_dynamics.spectral_abscissa"


@pytest.mark.parametrize("section", ["coupling", "decay"])
def test_a_release2_section_in_a_release1_file_is_refused(r1, docs, section):
    """A /1 file with a /2 section is neither format: refused (exit 2), the key named."""
    r1["certificates"][section] = copy.deepcopy(docs["yf22"]["certificates"][section])
    assert refusal(r1).field == f"certificates.{section}"


def test_a_release2_document_relabelled_release1_is_refused(docs):
    doc = copy.deepcopy(docs["yf22"])
    doc["format"] = LEGACY_FORMAT
    err = refusal(doc)
    assert err.exit_code == 2 and err.field.startswith("certificates.")


def test_skipped_exact_check_above_the_dense_limit(r1, tmp_path, monkeypatch):
    """Above DENSE_LIMIT followers the /1 exact error-dynamics check is not run: skipped, and
    the document still verifies (printed as skipped)."""
    import cdr_design.synthesis.graph as graph

    monkeypatch.setattr(graph, "DENSE_LIMIT", 3)  # 4 followers
    path = write_json_atomic(tmp_path / "g.json", r1)
    result = runner.invoke(app, [str(path), "--certificates-only"])
    assert result.exit_code == 0, result.output
    row = next(line.strip() for line in result.output.splitlines() if "  error dynamics: exact check  " in line)
    assert row.startswith("skipped ")


@pytest.mark.parametrize("key, value", [("observer", "riccati"), ("coupling", "spectral")])
def test_a_release2_design_key_in_a_release1_spec_is_named(r1, key, value):
    """The refusal lists the release-2 design keys from their one home (design.observer was
    missing from a hand-kept list)."""
    r1["spec"]["design"][key] = value
    err = refusal(r1)
    assert err.field == "spec.design" and f"design.{key}" in str(err)


@pytest.mark.parametrize("name", ["release2_yf22", "release2_yf22_fastest"])
def test_a_gains_file_written_before_the_one_door_refactor_still_verifies_and_proves(name):
    """Files cdr-design wrote before issue 17 (their margins call the Lyapunov rate decay_rate
    and the exact route's grid threshold c_min): every claim still verifies and is proven,
    and they follow the published schema."""
    import jsonschema

    import cdr_design as cdr
    from conftest import ROOT

    path = DATA / f"{name}.json"
    doc = json.loads(path.read_text())
    assert "decay_rate" in doc["margins"] and "lyapunov_rate" not in doc["margins"]  # the old names
    report = cdr.verify(path, exact=True)
    assert report.ok and report.exact.proven, report.summary()
    schema = json.loads((ROOT / "docs" / "gains.schema.json").read_text())
    assert jsonschema.Draft202012Validator(schema).is_valid(doc)
