"""The whole design: paper numbers, certificates, and every refusal with its message."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from cdr_design.pipeline import design
from cdr_design.errors import AssumptionError, DesignError
from cdr_design.spec import parse_spec


def test_yf22_reproduces_the_paper(yf22_design):
    d = yf22_design
    assert d.mode == "leader-follower"
    assert_allclose(d.lemma3.p, [0.25, 1 / 7, 0.2, 1 / 6], rtol=1e-12)
    assert round(d.lemma3.r0, 4) == 0.0537
    assert round(d.c_min, 2) == 9.31
    assert d.c == 10.0
    assert d.feedback.K.shape == (1, 4) and not d.feedback.K.any()  # A Hurwitz: K = 0
    assert_allclose(d.spectrum.least_real_part, 0.18083, atol=1e-5)  # eig(Lbar) min real part
    assert d.certificate.ok


def test_yf22_numbers_are_reproduced_in_numpy(yf22_design):
    d = yf22_design
    sysm = d.spec.system
    n, s = sysm.n, sysm.s
    A_H = np.block([[sysm.A, sysm.D], [np.zeros((s, n)), sysm.S]])
    H = np.hstack([np.eye(n), np.zeros((n, s))])
    Q = d.observer.Q
    M = Q @ A_H + A_H.T @ Q - 2 * H.T @ H
    assert np.linalg.eigvalsh(Q).min() > 0.1
    assert_allclose(np.linalg.eigvalsh(M).max(), d.observer.lmi_max_eig, rtol=1e-10)
    assert d.observer.lmi_max_eig < -0.1
    assert_allclose(np.vstack([d.observer.G_x, d.observer.G_w]), np.linalg.solve(Q, H.T), rtol=1e-10)
    # exact error-dynamics abscissa: the whole 20 x 20 matrix I (x) A_H - c Lbar (x) G H
    lap = np.diag(d.spec.graph.adjacency().toarray().sum(1)) - d.spec.graph.adjacency().toarray()
    lbar = lap[1:, 1:]
    big = np.kron(np.eye(4), A_H) - d.c * np.kron(lbar, d.observer.G @ H)
    assert_allclose(np.linalg.eigvals(big).real.max(), d.error_abscissa, atol=1e-9)
    assert d.error_abscissa < 0


def test_every_config_certifies(config_designs):
    assert set(config_designs) >= {"yf22", "yf22_leaderless", "yf22_adaptive",
                                   "lemma3_counterexample", "oscillators"}
    for name, d in config_designs.items():
        assert d.certificate.ok, name
        if d.c is not None:
            assert d.c >= d.c_min, name
            assert d.error_abscissa < 0, name


def test_counterexample_reports_both_recipes(config_designs):
    d = config_designs["lemma3_counterexample"]
    assert [t.recipe for t in d.lemma3_tried] == ["paper", "transpose"]
    assert d.lemma3_tried[0].r0 < 0 and d.lemma3.recipe == "transpose"
    assert_allclose(d.lemma3.c_min, 17.35, atol=5e-3)
    assert_allclose(d.c, 1.1 * d.c_min)
    doc = d.document()
    assert [t["recipe"] for t in doc["certificates"]["graph"]["tried"]] == ["paper", "transpose"]
    assert any("not valid on this graph" in note for note in doc["notes"])


def test_leaderless_config_has_complex_laplacian_eigenvalues(config_designs):
    d = config_designs["yf22_leaderless"]
    assert np.abs(d.spectrum.eigenvalues.imag).max() > 0.5
    assert_allclose(d.c_min, 1 / d.spectrum.least_real_part)


def test_adaptive_design_has_c0_not_c(config_designs):
    d = config_designs["yf22_adaptive"]
    doc = d.document()
    assert "c" not in doc["gains"] and doc["gains"]["c0"] == 1.0
    assert doc["certificates"]["graph"]["kind"] == "adaptive"


def test_c_below_c_min_is_refused_with_both_numbers(yf22_doc):
    yf22_doc["design"]["c"] = 9.0
    with pytest.raises(DesignError, match=r"c = 9 is below the certified minimum c_min = 2 p_max / r0 = 9\.3129") as err:
        design(parse_spec(yf22_doc))
    assert err.value.field == "design.c"


def test_given_k_that_is_not_stabilising_is_refused(yf22_doc):
    yf22_doc["design"]["K"] = [[-1.0, 0.0, 0.0, 0.0]]  # positive speed feedback: abscissa 16.2
    with pytest.raises(DesignError, match="design.K: A - BK is not Hurwitz"):
        design(parse_spec(yf22_doc))


def test_assumption6_leader_receiving(yf22_doc):
    yf22_doc["graph"]["edges"].append([2, 1])
    with pytest.raises(AssumptionError, match="Assumption 6 fails: agent 1 is the leader but receives from agent 2"):
        design(parse_spec(yf22_doc))


def test_assumption6_unreached_followers(yf22_doc):
    yf22_doc["graph"]["edges"] = [[1, 2], [3, 2], [2, 4], [4, 5]]  # agent 3 hears no one
    with pytest.raises(AssumptionError, match="never reaches agents 3"):
        design(parse_spec(yf22_doc))


def test_assumption3_two_roots(yf22_doc):
    yf22_doc["design"] = {"mode": "leaderless"}
    yf22_doc["graph"]["edges"] = [[1, 2], [3, 4], [4, 5]]
    with pytest.raises(AssumptionError, match="Assumption 3 fails: L has 2 zero eigenvalues"):
        design(parse_spec(yf22_doc))


def test_assumption5_directed_graph_in_adaptive_mode(yf22_doc):
    yf22_doc["design"] = {"mode": "adaptive"}
    with pytest.raises(AssumptionError, match="Assumption 5 fails: the graph is directed"):
        design(parse_spec(yf22_doc))


def test_assumption1_unmatched_disturbance(yf22_doc):
    del yf22_doc["system"]["F"]
    yf22_doc["system"]["D"] = [[1, 0], [0, 0], [0, 0], [0, 1]]
    with pytest.raises(AssumptionError, match="Assumption 1 fails"):
        design(parse_spec(yf22_doc))


def test_assumption2_eigenvalue_off_axis(yf22_doc):
    yf22_doc["system"]["S"] = [[-0.1, 2.0], [-2.0, -0.1]]
    with pytest.raises(AssumptionError, match="Assumption 2 fails: an eigenvalue of S has real part"):
        design(parse_spec(yf22_doc))


def test_assumption2_repeated_eigenvalue(yf22_doc):
    yf22_doc["system"]["S"] = [[0, 0], [0, 0]]
    with pytest.raises(AssumptionError, match="Assumption 2 fails: two eigenvalues of S"):
        design(parse_spec(yf22_doc))


def test_assumption2_unobservable(yf22_doc):
    yf22_doc["system"]["S"] = [[0, 0, 0], [0, 0, 2.0], [0, -2.0, 0]]
    yf22_doc["system"]["F"] = [[0, 1, 0]]  # the constant never reaches the plant
    with pytest.raises(AssumptionError, match=r"\(S, D\) is unobservable or numerically ill-conditioned"):
        design(parse_spec(yf22_doc))


def test_unstable_plant_gets_lqr(config_designs):
    d = config_designs["oscillators"]
    assert d.feedback.source.startswith("auto: lqr")
    assert d.feedback.abscissa < 0
    assert np.linalg.eigvals(d.spec.system.A).real.max() >= 0
