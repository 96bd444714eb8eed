"""Verdicts that explain themselves: the exact decay rate (docs/maths.md, M9), its predicted
time, the explanation of a certified-but-slow design, and the library's option checks."""

import math

import numpy as np
import pytest

from cdr_design.certify.evidence import Check, Status
from cdr_design.errors import InputError, OutputError
from cdr_design.simulation.decay import decay_rate
from cdr_design.api import simulate
from cdr_design.simulation.outputs import prepare_outputs
from cdr_design.simulation.run import simulate_gains, simulation_spec
from cdr_design.simulation.verdicts import explain, verdicts
from cdr_design.spec.fields import horizon as horizon_rule
from cdr_design.spec import parse_spec
from conftest import load_config


def chain_doc(agents: int = 8, horizon: float = 10.0) -> dict:
    """Predecessor following: agent k+1 receives agent k only, leader 1, the YF-22 plant, c = 10.

    Lbar = I - (subdiagonal of ones): one 7 x 7 Jordan block at eigenvalue 1.  Lemma 3's
    'paper' recipe needs c >= 25.3 on it, the 'optimal' one (an SDP) c >= 8.57, so
    c = 10 is certified only with recipe: optimal.
    """
    doc = load_config("yf22")
    doc["name"] = f"chain{agents}"
    doc["graph"] = {"agents": agents, "edges": [[k, k + 1] for k in range(1, agents)]}
    doc["design"].update(c=10, recipe="optimal")
    doc["simulation"] = {"horizon": horizon, "seed": 0, "tolerance": 1e-3}
    return doc


@pytest.fixture(scope="module")
def chain():
    from cdr_design.pipeline import design

    spec = parse_spec(chain_doc())
    return spec, design(spec).document()


def _error_matrix(spec, gains):
    """The observer-error closed loop I (x) A_H - c Lbar (x) G H, built densely from scratch."""
    A, D, S = spec.system.A, spec.system.D, spec.system.S
    n, s = A.shape[0], S.shape[0]
    A_H = np.block([[A, D], [np.zeros((s, n)), S]])
    H = np.hstack([np.eye(n), np.zeros((n, s))])
    G = np.vstack([np.array(gains["G_x"]), np.array(gains["G_w"])])
    adj = spec.graph.adjacency().toarray()
    lap = np.diag(adj.sum(axis=1)) - adj
    keep = [i for i in range(adj.shape[0]) if i != spec.design.leader]
    lbar = lap[np.ix_(keep, keep)]
    return np.kron(np.eye(len(keep)), A_H) - gains["c"] * np.kron(lbar, G @ H)


def test_decay_rate_of_the_paper_example_against_the_full_error_matrix(yf22_design):
    doc = yf22_design.document()
    spec, gains = yf22_design.spec, doc["gains"]
    got = decay_rate(spec, gains)
    # Independent: eigenvalues of the whole 24 x 24 error matrix, not per eigenvalue of Lbar.
    # The paper's Lbar has distinct eigenvalues, so both are well conditioned; 1e-8 is
    # far above the rounding of either eigensolver on matrices of norm ~ 100.
    want_error = -np.linalg.eigvals(_error_matrix(spec, gains)).real.max()
    assert got.error_rate == pytest.approx(want_error, rel=1e-8)
    # K = 0 and A's first column is -0.284 e1: -0.284 is an eigenvalue of A, and the largest real one
    assert got.plant_rate == pytest.approx(0.284, rel=1e-9)
    assert got.rate == pytest.approx(min(0.284, want_error), rel=1e-8)
    assert got.time_to(1e-3) == pytest.approx(math.log(1e3) / got.rate, rel=1e-12)


def test_decay_rate_of_the_chain_is_limited_by_the_plant(chain):
    spec, doc = chain
    got = decay_rate(spec, doc["gains"])
    assert got.known and "A - B K" in got.reason
    assert got.plant_rate == pytest.approx(0.284, rel=1e-9)
    # the error dynamics are faster here: 0.547 against the plant's 0.284.  The dense
    # eigenvalues of the whole error matrix of a 7 x 7 Jordan block are perturbed by
    # about eps^(1/7) ~ 6e-3 (relative), hence the loose comparison.
    full = -np.linalg.eigvals(_error_matrix(spec, doc["gains"])).real.max()
    assert got.error_rate == pytest.approx(full, rel=5e-2)
    assert got.error_rate > 1.5 * got.plant_rate
    assert got.time_to(1e-3) == pytest.approx(math.log(1e3) / 0.284, rel=1e-6)  # 24.3 s


def test_decay_rate_unknown_for_adaptive_and_above_the_dense_limit(config_designs, yf22_design, monkeypatch):
    adaptive = config_designs["yf22_adaptive"]
    got = decay_rate(adaptive.spec, adaptive.document()["gains"])
    assert not got.known and got.time_to(1e-3) is None and "adaptive" in got.reason
    import cdr_design.synthesis.graph as graph

    monkeypatch.setattr(graph, "DENSE_LIMIT", 3)  # the paper's example has 4 followers
    got = decay_rate(yf22_design.spec, yf22_design.document()["gains"])
    assert got.rate is None and got.time_to(1e-3) is None
    assert "Lbar is not computed above 3 agents" in got.reason
    assert got.plant_rate == pytest.approx(0.284, rel=1e-9)


def _ver(spec, doc):
    from cdr_design.certify.checks import check_document
    from cdr_design.certify.verify import CertificateReport

    return CertificateReport(doc, spec, (), check_document(doc, spec))


def test_explain_a_certified_but_slow_chain(chain):
    spec, doc = chain
    ver = _ver(spec, doc)
    assert ver.certificate.ok
    run = simulate(ver)
    by_key = {c.key: c for c in run.checks}
    assert by_key["sim.consensus"].status is Status.FAIL
    assert by_key["sim.consensus"].value > 0.1  # far from the tolerance 1e-3 at 10 s
    text = run.explanation
    assert "every certificate check holds" in text and "certified, and slow" in text
    assert "within the horizon of 10 s" in text
    assert "asymptotic" in text and "Jordan" in text and "true time is longer" in text
    assert run.decay.rate == pytest.approx(0.284, rel=1e-9)
    rerun = math.ceil(3 * math.log(1e3) / 0.284)  # 73
    assert f"horizon={rerun}" in text  # a Python caller's option (cdr-verify says --horizon)
    # the explanation is not given when a certificate failed, nor when the verdict holds
    bad = (Check.of("x", "x", False),)
    assert explain(spec, bad, run.checks, run.decay) is None
    long = simulation_spec(spec, horizon=rerun)
    judged = verdicts(long, simulate_gains(long, ver.document["gains"]))
    assert not any(c.failed for c in judged)
    assert explain(long, ver.checks, judged, run.decay) is None


def test_explain_when_the_horizon_already_exceeds_the_prediction(chain):
    # 26 s is past the asymptotic prediction (24.3 s) but before the chain's disagreement
    # first drops below the tolerance (30.1 s, measured): the transient dominates
    spec, doc = chain
    run = simulate(_ver(spec, doc), horizon=26.0)
    assert {c.key for c in run.failed} == {"sim.consensus"}
    assert "already exceeds the prediction" in run.explanation
    assert "Rerun with horizon=78 (3 x this horizon)" in run.explanation


def test_explain_says_the_rate_is_unknown_and_counts_skipped_checks(monkeypatch):
    """A cdr-gains/1 document above the (patched) dense limit: its exact error check is skipped."""
    import json
    from pathlib import Path

    import cdr_design.synthesis.graph as graph
    from cdr_design.spec import parse_spec

    monkeypatch.setattr(graph, "DENSE_LIMIT", 3)
    doc = json.loads((Path(__file__).parent / "data" / "release1_yf22.json").read_text())
    spec = parse_spec(doc["spec"])
    ver = _ver(spec, doc)
    assert [c.key for c in ver.certificate.skipped] == ["error_dynamics"]
    run = simulate(ver, horizon=2.0)
    assert run.explanation is not None
    assert "every certificate check that ran holds (1 skipped, see above)" in run.explanation
    assert "exact decay rate is unknown" in run.explanation and "longer horizon" in run.explanation


@pytest.mark.parametrize("value", [0.0, -1.0, float("nan"), float("inf"), 2e6])
def test_the_horizon_rule_refuses(value):
    with pytest.raises(InputError) as err:
        horizon_rule(value, "--horizon")
    assert err.value.field == "--horizon" and err.value.exit_code == 2
    assert ("at most 1e+06" in err.value.message) == (value == 2e6)


def test_the_horizon_rule_accepts_and_simulation_spec_changes_only_the_horizon(yf22_design):
    assert horizon_rule(1e6, "--horizon") == 1e6
    spec = simulation_spec(yf22_design.spec, horizon=7.5)
    assert spec.simulation.horizon == 7.5
    assert spec.simulation.tolerance == yf22_design.spec.simulation.tolerance
    assert spec.system == yf22_design.spec.system and spec.graph == yf22_design.spec.graph


def test_outputs_refused_as_output_errors(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    with pytest.raises(OutputError) as err:
        prepare_outputs(None, tmp_path / "nope" / "t.npz")
    assert err.value.field == "--save" and "does not exist" in err.value.message
    with pytest.raises(OutputError) as err:
        prepare_outputs(blocker / "figs", None)
    assert err.value.field == "--plots" and "cannot create the folder" in err.value.message


def test_adaptive_refuses_a_fixed_integrator(config_designs):
    adaptive = config_designs["yf22_adaptive"]
    ver = _ver(adaptive.spec, adaptive.document())
    with pytest.raises(InputError) as err:
        simulate(ver, method="expm")
    assert err.value.field == "method" and "expected auto, found expm" in err.value.message
