"""design.observer: the auto rule, the Riccati design route certified and re-checked like
the LMI's, auto's fallback, and the spec field (docs/maths.md, M2-M3)."""

from __future__ import annotations

import copy
import json
import sys
import types
from pathlib import Path

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

import cdr_design.synthesis.observer as observer_module
from cdr_design.certify.checks import check_document
from cdr_design.certify.verify import check_gains
from cdr_design.synthesis.observer import augmented, lmi_matrix
from cdr_design.synthesis.observer_route import AUTO_LMI_MAX_ORDER, choose_observer_route, design_observer
from cdr_design.errors import DesignError, SpecError
from cdr_design.pipeline import design
from cdr_design.report import format_report
from cdr_design.rules import negative_definite, positive_definite
from cdr_design.spec import ObserverRoute, parse_spec, spec_sha256
from conftest import load_config

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
from workloads import order_system  # noqa: E402  (the bench's plant generator: one home)

AUTO, LMI, RICCATI = ObserverRoute.AUTO, ObserverRoute.LMI, ObserverRoute.RICCATI


def order_doc(k: int, N: int = 4, **design_keys) -> dict:
    """bench/workloads.py's k = n + s plant (n = k - 4 stable-ish states, two oscillator
    modes) on a leader-follower chain of N agents."""
    return {"name": f"order{k}", "system": order_system(k),
            "graph": {"agents": N, "edges": [[i, i + 1] for i in range(1, N)]},
            "design": {"mode": "leader-follower", "leader": 1, **design_keys}}


@pytest.fixture(scope="module")
def riccati_design_k28():
    """auto at k = 28 > AUTO_LMI_MAX_ORDER, no gain bound: the Riccati route."""
    return design(parse_spec(order_doc(28)))


# ------------------------------------------------------------------ the auto rule


@pytest.mark.parametrize("requested, order, gain_bound, route", [
    (AUTO, 6, None, LMI),                       # the paper's example
    (AUTO, AUTO_LMI_MAX_ORDER, None, LMI),      # the last order auto solves the SDP at
    (AUTO, AUTO_LMI_MAX_ORDER + 1, None, RICCATI),
    (AUTO, 48, None, RICCATI),
    (AUTO, 96, None, RICCATI),
    (AUTO, 96, 20.0, LMI),                      # only the SDP's Q >= I / g certifies a gain bound
    (AUTO, 6, 20.0, LMI),
    (LMI, 96, None, LMI),                       # an explicit choice is taken as asked
    (RICCATI, 6, None, RICCATI),
])
def test_auto_rule(requested, order, gain_bound, route):
    choice = choose_observer_route(requested, order, gain_bound)
    assert choice.route is route and choice.requested is requested
    assert choice.reason


def test_riccati_with_a_gain_bound_is_refused_by_the_rule_too():
    with pytest.raises(SpecError) as info:
        choose_observer_route(RICCATI, 48, 20.0)
    assert info.value.field == "design.observer"


@pytest.mark.numerics
def test_paper_example_keeps_the_lmi_route(yf22_design):
    ob = yf22_design.observer
    assert ob.method == "lmi" and ob.solver == "CLARABEL"
    assert yf22_design.riccati is not None  # the W = I cross-check still runs beside the LMI
    m = yf22_design.margins
    assert m["observer_route"] == {"requested": "auto", "route": "lmi", "reason": "k = n + s = 6 <= 24",
                                   "solver": "CLARABEL"}
    assert "lmi_cross_check" not in m
    doc = yf22_design.document()
    assert doc["certificates"]["observer"]["method"] == "lmi"
    assert doc["provenance"]["sdp_margin_mu"] == pytest.approx(ob.target_margin)


# ------------------------------------------------------- the Riccati route's certificate


@pytest.mark.numerics
def test_riccati_design_is_certified_and_says_so(riccati_design_k28):
    d = riccati_design_k28
    ob = d.observer
    assert ob.method == "riccati" and ob.status == "none"
    assert d.riccati is None  # no cross-check: the route is the design
    A_H, H = augmented(d.spec.system.A, d.spec.system.D, d.spec.system.S)
    assert positive_definite(ob.Q).holds and negative_definite(lmi_matrix(ob.Q, A_H, H)).holds
    assert np.allclose(ob.Q @ ob.G, H.T, rtol=0, atol=1e-9 * np.abs(ob.Q).max() * np.abs(ob.G).max())
    # rate and conditioning of the chosen weight (bench/observer.py measures the same):
    # not the last bits, just that the weight did its job (cond well below GAIN_ROOM = 1000)
    assert 0 < ob.rate and ob.cond < 100
    m = d.margins
    assert m["observer_route"]["route"] == "riccati" and "> 24" in m["observer_route"]["reason"]
    assert m["lmi_cross_check"].startswith("not run")
    text = format_report(d)
    assert "riccati via scipy.solve_continuous_are" in text and "LMI cross-check" in text
    doc = d.document()
    assert doc["certificates"]["observer"]["method"] == "riccati"
    assert doc["provenance"]["sdp_margin_mu"] is None
    assert d.certificate.ok


@pytest.mark.numerics
def test_riccati_gains_file_verifies_and_a_tampered_q_fails(riccati_design_k28, tmp_path):
    doc = riccati_design_k28.document()
    path = tmp_path / "gains.json"
    path.write_text(json.dumps(doc))
    ver = check_gains(path)
    assert ver.ok, [c.key for c in ver.checks if c.failed]
    keys = {c.key for c in ver.checks}
    assert {"observer.Q_positive", "observer.lmi", "observer.G"} <= keys

    bad = copy.deepcopy(doc)
    Q = np.array(bad["certificates"]["observer"]["Q"])
    bad["certificates"]["observer"]["Q"] = (Q * 1.01).tolist()  # still > 0 and symmetric, no longer Q G = H'
    failed = {c.key for c in check_document(bad, riccati_design_k28.spec).failed}
    assert "observer.G" in failed

    worse = copy.deepcopy(doc)
    worse["certificates"]["observer"]["Q"] = (-Q).tolist()
    failed = {c.key for c in check_document(worse, riccati_design_k28.spec).failed}
    assert "observer.Q_positive" in failed


@pytest.mark.numerics
def test_riccati_route_meets_a_decay_rate_by_construction():
    spec = parse_spec(order_doc(28, decay_rate=0.3))
    d = design(spec)
    assert d.observer.method == "riccati" and d.observer.decay_target == 0.3
    assert d.observer.rate > 0.3 and d.decay["error_rate"] > 0.3
    assert d.certificate.ok


# ------------------------------------------------------------------- auto's fallback


def _broken_riccati(monkeypatch):
    """The Riccati solve returns -Y: a real Q that fails its re-check (Q < 0)."""
    real = observer_module.sla.solve_continuous_are
    fake = types.SimpleNamespace(solve_continuous_are=lambda *a, **kw: -real(*a, **kw))
    monkeypatch.setattr(observer_module, "sla", fake)


@pytest.mark.numerics
def test_auto_falls_back_to_the_lmi_when_the_riccati_q_fails(monkeypatch):
    _broken_riccati(monkeypatch)
    d = design(parse_spec(order_doc(28)))
    assert d.observer.method == "lmi"
    assert d.observer_fallback is not None and "did not certify" in d.observer_fallback
    assert any("auto solved the LMI instead" in note for note in d.notes)
    assert d.margins["observer_route"]["fallback"] == d.observer_fallback
    assert "fell back to the LMI" in format_report(d)
    assert d.certificate.ok


def test_explicit_riccati_that_fails_is_a_design_error(monkeypatch):
    _broken_riccati(monkeypatch)
    with pytest.raises(DesignError) as info:
        design(parse_spec(order_doc(28, observer="riccati")))
    assert info.value.field == "design.observer"
    assert "Riccati route's Q did not certify" in info.value.message and "lambda_min(Q)" in info.value.message


@pytest.mark.numerics
def test_explicit_lmi_at_a_large_order_uses_scs_and_certifies():
    spec = parse_spec(order_doc(28))
    A_H, H = augmented(spec.system.A, spec.system.D, spec.system.S)
    result = design_observer(A_H, H, LMI)
    assert result.route is LMI and result.observer.solver == "SCS" and result.fallback is None
    assert result.observer.rate > 0


# ------------------------------------------------------------------------ the spec field


@pytest.mark.parametrize("value, words", [
    ("sdp", "expected one of auto, lmi, riccati"),
    (3, "found 3"),
    (True, "boolean"),
])
def test_bad_observer_values_name_the_field(yf22_doc, value, words):
    yf22_doc["design"]["observer"] = value
    with pytest.raises(SpecError) as info:
        parse_spec(yf22_doc)
    assert info.value.field == "design.observer" and words in info.value.message, info.value.message


def test_riccati_with_a_gain_bound_exits_2_naming_the_field(tmp_path):
    from cdr_design.cli.design import app

    doc = load_config("yf22")
    doc["design"].update(observer="riccati", gain_bound=20)
    spec = tmp_path / "spec.yaml"
    spec.write_text(yaml.safe_dump(doc))
    out = tmp_path / "gains.json"
    result = CliRunner().invoke(app, [str(spec), "-o", str(out)])
    assert result.exit_code == 2
    text = " ".join(result.output.split())
    assert "design.observer" in text and "gain_bound" in text and "Q >= I / g" in text
    assert "Traceback" not in result.output and not out.exists()


def test_observer_key_enters_the_normalised_spec_only_when_set(yf22_doc):
    plain = parse_spec(yf22_doc)
    assert "observer" not in plain.normalised()["design"] and not plain.design.uses_release2
    auto = parse_spec({**yf22_doc, "design": {**yf22_doc["design"], "observer": "auto"}})
    assert spec_sha256(auto) == spec_sha256(plain)
    lmi = parse_spec({**yf22_doc, "design": {**yf22_doc["design"], "observer": "lmi"}})
    assert lmi.normalised()["design"]["observer"] == "lmi" and lmi.design.uses_release2
    assert spec_sha256(lmi) != spec_sha256(plain)
    again = parse_spec(lmi.normalised())
    assert again == lmi and again.design.observer is LMI


@pytest.mark.numerics
def test_a_riccati_q_is_proven_exactly_like_an_lmi_one(yf22_doc):
    """design.observer riccati on the paper's example: the numpy re-check holds and the exact
    proof (docs/maths.md, M16) proves every claim, the observer's included (the same proof
    runs at k = 48 and 96: bench/observer.py's problems, 15 s and 11 min)."""
    from cdr_design.proof.document import prove_document

    yf22_doc["design"]["observer"] = "riccati"
    d = design(parse_spec(yf22_doc))
    assert d.observer.method == "riccati" and d.certificate.ok
    report = prove_document(d.document())
    assert report.proven, report.summary()
    assert any(p.key.startswith("exact.observer.") for p in report.proofs)
