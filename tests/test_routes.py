"""Coupling routes, objectives and the conservatism report, end to end (docs/maths.md, M12-M15)."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from cdr_design.certify.checks import check_document
from cdr_design.synthesis.graph import follower_block, laplacian
from cdr_design.errors import DesignError
from cdr_design.pipeline import design
from cdr_design.spec import Coupling, parse_spec
from conftest import load_config


def _design(doc):
    return design(parse_spec(doc))


def _lf(edges, n, leader=1, **design_keys):
    doc = load_config("yf22")
    doc["graph"] = {"agents": n, "edges": edges}
    doc["design"] = {"mode": "leader-follower", "leader": leader, **design_keys}
    return doc


# ------------------------------------------------------------------ the paper's example


def test_paper_example_claims_every_route_and_keeps_the_papers_numbers(config_designs):
    d = config_designs["yf22"]
    cr = d.coupling
    assert d.c == 10.0 and set(cr.claims) == {Coupling.LEMMA3, Coupling.SPECTRAL, Coupling.EXACT}
    assert cr.route is Coupling.EXACT  # auto names the least conservative claim
    assert d.lemma3.c_min == pytest.approx(9.3130, abs=5e-4)
    assert np.allclose(d.lemma3.p, [0.25, 1 / 7, 0.2, 1 / 6], rtol=1e-9)
    # spectral: 1 / min Re eig(Lbar) = 5.53 (the least eigenvalue of Lbar, computed densely)
    lbar, _ = follower_block(laplacian(d.spec.graph.adjacency()), 0)
    dense = np.linalg.eigvals(lbar.toarray())
    assert cr.of(Coupling.SPECTRAL).c_min == pytest.approx(1 / dense.real.min(), rel=1e-5)
    assert cr.of(Coupling.SPECTRAL).c_min == pytest.approx(5.53, abs=5e-3)
    # the exact route's rate at c = 10 is the numeric -abscissa to within the Lyapunov back-off
    assert cr.exact.rate == pytest.approx(-cr.exact.abscissa, rel=1e-3)
    assert cr.exact.rate == pytest.approx(0.476, abs=2e-3)


def test_conservatism_report_puts_every_bound_side_by_side(config_designs):
    d = config_designs["yf22"]
    rows = {r.label: r for r in d.conservatism.rows}
    paper = next(r for r in d.conservatism.rows if "paper recipe" in r.label)
    transpose = next(r for r in d.conservatism.rows if "transpose recipe" in r.label)
    qu = next(r for r in d.conservatism.rows if "qu recipe" in r.label)
    assert paper.c_min == pytest.approx(9.313, abs=1e-3)
    assert transpose.c_min == pytest.approx(7.780, abs=1e-3) and qu.c_min == pytest.approx(8.148, abs=1e-3)
    grid = next(r for r in d.conservatism.rows if r.kind == "grid")
    spectral = next(r for r in d.conservatism.rows if r.route is Coupling.SPECTRAL)
    # the error dynamics are Hurwitz on the whole grid: the grid threshold is its lower end
    assert grid.c_min <= 1e-3 * spectral.c_min
    assert len(rows) == len(d.conservatism.rows)
    margins = d.document()["margins"]["conservatism"]
    assert [b["kind"] for b in margins["bounds"]].count("grid") == 1
    # the exact route certifies c = 10 by a rate at c: it has no certified minimum, and its grid
    # threshold is labelled as one wherever it appears, never called c_min
    assert d.route is Coupling.EXACT and d.c_min is None and margins["c_over_c_min"] is None
    assert d.grid_threshold == grid.c_min and d.margins["grid_threshold"] == grid.c_min
    grid_json = next(b for b in margins["bounds"] if b["kind"] == "grid")
    assert "c_min" not in grid_json and grid_json["grid_threshold"] == grid.c_min
    assert d.document()["margins"]["c_min"] is None
    spectral_design = _design({**load_config("yf22"), "design": {"mode": "leader-follower", "leader": 1,
                                                                  "coupling": "spectral"}})
    assert spectral_design.c_min == pytest.approx(spectral.c_min) and spectral_design.c == pytest.approx(
        1.1 * spectral.c_min)


def test_fastest_is_at_least_as_fast_as_the_default(config_designs):
    fast = config_designs["yf22_fastest"]
    default = _design({**load_config("yf22"), "design": {"mode": "leader-follower", "leader": 1}})
    assert fast.coupling.route is Coupling.EXACT
    assert fast.coupling.error_rate >= default.coupling.error_rate
    # the issue read the peak "near c = 5" (rate 0.526) off a coarse grid; the search finds a
    # kink at c = 2.75 where two eigenvalue branches cross, rate 0.623 (an independent scan agrees)
    assert fast.coupling.error_rate == pytest.approx(0.623, abs=2e-3)
    assert 2.5 < fast.c < 3.0


# ------------------------------------------------------------------ spectral c_min against dense eigenvalues


@pytest.mark.parametrize("edges, n, kind", [
    ([[1, 2], [2, 3], [1, 3], [3, 4], [2, 5], [4, 5, 2.5]], 5, "triangular"),
    ([[1, 2], [2, 3], [3, 2, 0.5], [3, 4], [4, 5], [5, 4, 3.0], [2, 5]], 5, "two strong components"),
    ([[1, 2], [2, 3], [3, 4], [4, 2, 0.7], [3, 2, 1.5]], 4, "strongly connected followers"),
])
def test_spectral_c_min_matches_dense_eigenvalues(edges, n, kind):
    d = _design(_lf(edges, n))
    lbar, _ = follower_block(laplacian(d.spec.graph.adjacency()), 0)
    least = np.linalg.eigvals(lbar.toarray()).real.min()
    c_min = d.coupling.of(Coupling.SPECTRAL).c_min
    assert c_min >= 1 / least  # sound: never below the true bound
    assert c_min == pytest.approx(1 / least, rel=1e-5), kind
    assert d.coupling.of(Coupling.SPECTRAL).c_min <= d.lemma3.c_min  # never more conservative (M5)


def test_platoon_spectral_bound_is_one_while_lemma3_grows():
    edges = [[i, i + 1] for i in range(1, 40)]
    d = _design(_lf(edges, 40))
    assert d.coupling.of(Coupling.SPECTRAL).c_min == pytest.approx(1.0, rel=1e-5)
    assert d.lemma3.c_min > 1000  # 1146 in the issue
    assert d.c == pytest.approx(1.1, rel=1e-5) and d.coupling.route is Coupling.SPECTRAL  # c omitted
    assert Coupling.EXACT in d.coupling.claims


# ------------------------------------------------------------------ routes and refusals


def test_a_c_below_every_bound_is_certified_by_the_exact_route_only():
    doc = load_config("yf22")
    doc["design"]["c"] = 1.0
    d = _design(doc)
    assert d.coupling.claims == (Coupling.EXACT,) and d.coupling.route is Coupling.EXACT
    assert d.coupling.exact.rate > 0


@pytest.mark.parametrize("route, field", [("lemma3", "design.c"), ("spectral", "design.c")])
def test_an_explicit_route_that_does_not_certify_c_is_refused_with_numbers(route, field):
    doc = load_config("yf22")
    doc["design"].update(c=5.0, coupling=route)
    if route == "spectral":
        doc["design"]["c"] = 5.0  # below 5.53
    with pytest.raises(DesignError) as info:
        _design(doc)
    err = info.value
    assert err.field == field and "c_min" in err.message and "use c >=" in err.message


def test_explicit_lemma3_route_claims_only_lemma3():
    doc = load_config("yf22")
    doc["design"]["coupling"] = "lemma3"
    d = _design(doc)
    assert d.coupling.claims == (Coupling.LEMMA3,) and d.coupling.route is Coupling.LEMMA3
    assert list(d.document()["certificates"]["coupling"]["claims"]) == ["lemma3"]


# ------------------------------------------------------------------ objectives


def test_decay_rate_unmet_by_zero_k_names_the_slowest_mode():
    doc = load_config("yf22")
    doc["design"].update(K="zero", decay_rate=0.5)
    with pytest.raises(DesignError) as info:
        _design(doc)
    assert info.value.field == "design.decay_rate" and "-0.284" in info.value.message


def test_decay_rate_is_certified_and_recorded():
    doc = load_config("yf22")
    doc["design"].update(decay_rate=0.5)
    del doc["design"]["c"]
    d = _design(doc)
    decay = d.document()["certificates"]["decay"]
    assert decay["required"] == 0.5 and decay["rate"] > 0.5
    assert decay["feedback_rate"] > 0.5 and decay["error_rate"] > 0.5
    A, B = d.spec.system.A, d.spec.system.B
    assert np.linalg.eigvals(A - B @ d.feedback.K).real.max() < -0.5


def test_decay_rate_met_in_simulation():
    """Fit the slope of log disagreement over the second half of the horizon."""
    from cdr_design.simulation.initial import initial_states
    from cdr_design.simulation.simulator import simulate

    doc = load_config("yf22")
    doc["design"].update(decay_rate=0.8)
    del doc["design"]["c"]
    doc["simulation"]["horizon"] = 20
    d = _design(doc)
    g = d.document()["gains"]
    x0, w0 = initial_states(d.spec)
    sim = simulate(mode="leader-follower", A=d.spec.system.A, B=d.spec.system.B, S=d.spec.system.S,
                   F=np.array(g["F"]), adjacency=d.spec.graph.adjacency(), K=np.array(g["K"]),
                   G_x=np.array(g["G_x"]), G_w=np.array(g["G_w"]), c=g["c"], c0=None, leader=0,
                   x0=x0, w0=w0, horizon=20.0, samples=401)
    dis = sim.disagreement
    keep = (sim.t >= 6.0) & (dis > 1e-9 * dis.max())
    slope = np.polyfit(sim.t[keep], np.log(dis[keep]), 1)[0]
    assert slope < -0.8, slope


def test_gain_bound_is_met_and_rechecked():
    doc = load_config("yf22")
    free = _design(doc).observer.norm_G
    doc["design"]["gain_bound"] = 0.8 * free
    d = _design(doc)
    assert np.linalg.norm(d.observer.G, 2) <= 0.8 * free
    assert d.document()["certificates"]["gain"]["bound"] == 0.8 * free
    assert d.certificate.ok


def test_gain_bound_infeasible_with_decay_rate_exits_with_the_best_bound():
    doc = load_config("yf22")
    doc["design"].update(decay_rate=1.0, gain_bound=1.0)
    with pytest.raises(DesignError) as info:
        _design(doc)
    assert info.value.field == "design.gain_bound" and "2.85" in info.value.message


# ------------------------------------------------------------------ the verifier re-checks each claim


def _failed(doc, spec):
    """The failed checks but the transient ones (made at the stored c: an edit of c breaks them
    too, by design; test_transient.py tests them)."""
    return {c.key for c in check_document(doc, spec).checks if c.failed and not c.key.startswith("transient.")}


@pytest.mark.parametrize("path, value, key", [
    (("coupling", "claims", "exact", "rate"), lambda v: v * 1.05, "coupling.exact.rate"),
    (("coupling", "claims", "spectral", "lower"), lambda v: v * 1.01, "coupling.spectral.lower"),
    (("coupling", "claims", "spectral", "c_min"), lambda v: v * 0.9, "coupling.spectral.c_min"),
    (("coupling", "claims", "lemma3", "c_min"), lambda v: v * 0.5, "coupling.lemma3.c_min"),
    (("coupling", "route"), lambda v: "lemma3", "coupling.route"),
    (("coupling", "requested"), lambda v: "exact", "coupling.requested"),
    (("decay", "error_rate"), lambda v: v * 1.5, "decay.error_rate"),
    (("decay", "feedback_rate"), lambda v: v + 1.0, "decay.feedback_rate"),
    (("decay", "rate"), lambda v: v * 2, "decay.rate"),
    (("observer", "rate"), lambda v: v * 1.5, "observer.rate"),
    (("observer", "decay_target"), lambda v: 0.3, "observer.decay_target"),
])
def test_each_new_claim_is_rechecked(docs, path, value, key):
    doc = copy.deepcopy(docs["yf22"])
    node = doc["certificates"]
    for p in path[:-1]:
        node = node[p]
    node[path[-1]] = value(node[path[-1]])
    assert key in _failed(doc, parse_spec(doc["spec"]))


def test_a_false_exact_claim_fails_even_when_lemma3_certifies_c(docs):
    doc = copy.deepcopy(docs["yf22"])
    doc["gains"]["c"] = 10.0
    doc["certificates"]["coupling"]["claims"]["exact"]["rate"] = 5.0
    failed = _failed(doc, parse_spec(doc["spec"]))
    assert "coupling.exact.rate" in failed and "coupling.lemma3.c" not in failed


def test_fastest_c_moved_is_caught(docs):
    doc = copy.deepcopy(docs["yf22_fastest"])
    spec = parse_spec(doc["spec"])
    assert not _failed(doc, spec)
    doc["gains"]["c"] *= 2.0
    assert {"coupling.exact.rate", "coupling.exact.abscissa"} <= _failed(doc, spec)
    # a consistent forgery: the exact claim re-certified at the moved c; only gains.c can catch it
    from cdr_design.synthesis.enclosure import follower_enclosure
    from cdr_design.synthesis.exact import certified_rate
    from cdr_design.synthesis.observer import augmented

    A_H, H = augmented(spec.system.A, spec.system.D, spec.system.S)
    G = np.vstack([np.array(doc["gains"]["G_x"]), np.array(doc["gains"]["G_w"])])
    lbar, _ = follower_block(laplacian(spec.graph.adjacency()), 0)
    cert = certified_rate(A_H, G, H, doc["gains"]["c"], follower_enclosure(lbar))
    exact = doc["certificates"]["coupling"]["claims"]["exact"]
    exact.update(rate=cert.rate, abscissa=cert.abscissa)
    doc["certificates"]["coupling"]["fastest"]["rate"] = cert.rate
    decay = doc["certificates"]["decay"]
    decay.update(error_rate=cert.rate, rate=min(cert.rate, decay["feedback_rate"]))
    assert _failed(doc, spec) == {"gains.c"}


def test_gain_bound_tamper_is_caught():
    doc = load_config("yf22")
    d = _design(doc)
    doc["design"]["gain_bound"] = 0.9 * d.observer.norm_G
    d = _design(doc)
    gains = d.document()
    spec = parse_spec(gains["spec"])
    gains["gains"]["G_x"][0][0] *= 1.5
    assert "gain.norm" in _failed(gains, spec) or "observer.G" in _failed(gains, spec)
    gains = d.document()
    gains["certificates"]["gain"]["norm_G"] *= 0.5
    assert "gain.norm_G" in _failed(gains, spec)


# ------------------------------------------------------------------ the README's comparison table


def _rows(d):
    return {r.label: r for r in d.conservatism.rows}


def test_readme_table_yf22(config_designs):
    d = config_designs["yf22"]
    rows = list(d.conservatism.rows)
    paper = next(r for r in rows if "paper recipe" in r.label)
    spectral = next(r for r in rows if r.route is Coupling.SPECTRAL)
    assert paper.rate_at_default == pytest.approx(0.475, abs=1e-3)
    assert spectral.rate_at_default == pytest.approx(0.508, abs=1e-3)
    assert d.coupling.exact.rate == pytest.approx(0.4758, abs=2e-4)


def test_readme_table_platoon40(config_designs):
    d = config_designs["platoon40"]
    rows = list(d.conservatism.rows)
    by_recipe = {r.label.split(",")[1].split()[0]: r.c_min for r in rows if r.route is Coupling.LEMMA3}
    assert by_recipe["paper"] == pytest.approx(1146.3, abs=0.1)
    assert by_recipe["transpose"] == pytest.approx(75.25, abs=0.01)
    assert by_recipe["qu"] == pytest.approx(2475.7, abs=0.1)
    spectral = next(r for r in rows if r.route is Coupling.SPECTRAL)
    grid = next(r for r in rows if r.kind == "grid")
    assert spectral.c_min == pytest.approx(1.0, rel=1e-5)
    assert 0.0316 < grid.c_min <= 0.0563
    assert d.c == pytest.approx(1.1, rel=1e-5) and d.coupling.route is Coupling.SPECTRAL
    assert d.coupling.exact.rate == pytest.approx(0.411, abs=1e-3)
    assert d.decay["required"] == 0.2 and d.decay["rate"] > 0.2


def test_fastest_search_bounds_are_rechecked(docs):
    doc = copy.deepcopy(docs["yf22_fastest"])
    doc["certificates"]["coupling"]["fastest"]["hi"] *= 10
    assert "coupling.fastest.bounds" in _failed(doc, parse_spec(doc["spec"]))


def test_cli_bad_objective_exits_2_and_unmet_rate_exits_1(tmp_path):
    import yaml
    from typer.testing import CliRunner

    from cdr_design.cli.design import app

    out = tmp_path / "gains.json"
    for design_keys, code, words in (
            ({"c": "fastest", "coupling": "lemma3"}, 2, "design.c: 'fastest' searches c"),
            ({"decay_rate": -1}, 2, "design.decay_rate: expected a decay rate beta >= 0"),
            ({"gain_bound": 0}, 2, "design.gain_bound: expected a bound g > 0"),
            ({"coupling": "tight"}, 2, "design.coupling: expected one of auto, lemma3, spectral, exact"),
            ({"K": "zero", "decay_rate": 0.5}, 1, "A's slowest mode is -0.284"),
            ({"decay_rate": 1.0, "gain_bound": 1.0}, 1, "design.gain_bound")):
        doc = load_config("yf22")
        doc["design"].update(design_keys)
        spec = tmp_path / "spec.yaml"
        spec.write_text(yaml.safe_dump(doc))
        result = CliRunner().invoke(app, [str(spec), "-o", str(out)])
        assert result.exit_code == code, (design_keys, result.output)
        assert words in " ".join(result.output.split()), result.output
        assert "Traceback" not in result.output and not out.exists()


@pytest.mark.parametrize("name", ["yf22", "yf22_leaderless"])
def test_graph_c_min_is_rechecked_in_release_two(docs, name):
    doc = copy.deepcopy(docs[name])
    doc["certificates"]["graph"]["c_min"] *= 1.01
    if "lemma3" in doc["certificates"]["coupling"]["claims"]:
        doc["certificates"]["coupling"]["claims"]["lemma3"]["c_min"] = doc["certificates"]["graph"]["c_min"]
    assert "graph.c_min" in _failed(doc, parse_spec(doc["spec"]))


@pytest.mark.numerics
def test_fastest_is_judged_numeric_with_numeric():
    """tests/data/fastest_certified_gap.yaml: at the fastest c the certified rate sits 2.2e-3 below
    the numeric one (the block of in-degree 3e4 has norm near 7e9, and the Lyapunov test's rounding
    allowance costs that much), so comparing the certified rate with a fresh search's numeric rate
    (to FASTEST_RTOL = 1e-3) failed the design's own re-check although the verifier's search found
    the same c.  The verifier now compares the numeric rate at the stored c with the fresh numeric
    best; the certified rate is the exact claim's, proven on its own."""
    from conftest import ROOT
    from test_exact import abscissa60

    from cdr_design.rules import FASTEST_RTOL
    from cdr_design.spec import load_spec
    from cdr_design.synthesis.enclosure import follower_enclosure
    from cdr_design.synthesis.exact import certified_rate, rate_estimate
    from cdr_design.synthesis.observer import augmented

    d = design(load_spec(ROOT / "tests" / "data" / "fastest_certified_gap.yaml"))
    cr, spec = d.coupling, d.spec
    A_H, H = augmented(spec.system.A, spec.system.D, spec.system.S)
    G = d.observer.G
    numeric = rate_estimate(A_H, G, H, d.c, cr.enclosure.centers)
    assert numeric == cr.fastest.estimate and d.c == pytest.approx(2.7e4, rel=2e-2)
    # 60 digits: Lbar is triangular, its eigenvalues are the weights; the numeric rate is the truth
    true = -max(abscissa60(A_H, G, H, d.c, lam) for lam in (3e4, 3.3333e-5, 1.0))
    assert numeric == pytest.approx(true, rel=1e-9)
    # the certified rate is sound and the gap is the certificate's cost, above the old tolerance
    assert cr.exact.certified and cr.exact.rate < true
    assert (numeric - cr.exact.rate) / numeric > FASTEST_RTOL  # 2.2e-3 measured
    statuses = {c.key: c.status.value for c in d.certificate.checks}
    assert statuses["gains.c"] == "ok" and statuses["coupling.fastest.bounds"] == "ok"
    # and gains.c still catches a c moved off the peak (a consistent forgery: the exact claim
    # re-certified at the moved c): c x 0.9 loses 1.6e-2 of the numeric rate
    doc = d.document()
    doc["gains"]["c"] = d.c * 0.9
    lbar, _ = follower_block(laplacian(spec.graph.adjacency()), 0)
    cert = certified_rate(A_H, G, H, doc["gains"]["c"], follower_enclosure(lbar))
    doc["certificates"]["coupling"]["claims"]["exact"].update(rate=cert.rate, abscissa=cert.abscissa)
    doc["certificates"]["coupling"]["fastest"]["rate"] = cert.rate
    decay = doc["certificates"]["decay"]
    decay.update(error_rate=cert.rate, rate=min(cert.rate, decay["feedback_rate"]))
    assert _failed(doc, spec) == {"gains.c"}


# ------------------------------------------- the spectral route refused: what actually failed


def _ring_doc(mode: str) -> dict:
    """tests/test_spectrum.py's ring of 210 agents (least nonzero real part of L 1.8543e-6 at 60
    digits), leaderless; or the same ring as followers of a leader feeding one of them with 1e-7."""
    from test_spectrum import RING_WEIGHTS

    doc = load_config("yf22_leaderless")
    n = RING_WEIGHTS.size
    if mode == "leaderless":
        weights = RING_WEIGHTS.copy()
        weights[106] = 1e7  # where the Lyapunov proof's rounding wins (tests/test_spectrum.py)
        edges = [[i + 1, (i + 1) % n + 1, float(w)] for i, w in enumerate(weights)]
        doc["graph"] = {"agents": n, "edges": edges}
        doc["design"] = {"mode": "leaderless", "coupling": "spectral"}
    else:
        weights = RING_WEIGHTS.copy()
        weights[106] = 1e7
        edges = [[1, 2, 1e-7]] + [[i + 2, (i + 1) % n + 2, float(w)] for i, w in enumerate(weights)]
        doc["graph"] = {"agents": n + 1, "edges": edges}
        doc["design"] = {"mode": "leader-follower", "leader": 1, "coupling": "spectral"}
    return doc


@pytest.mark.numerics
@pytest.mark.parametrize("mode, what, alternatives", [
    ("leaderless", "agent 1 (size 210; the source component of L): the computed least real part of its "
                   "nonzero eigenvalues is 1.85e-06, but",
     "use coupling exact or lemma3, or auto (which tries every route), or mode leader-follower."),
    ("leader-follower", "agent 2 (size 210; a Z-matrix block): the computed least real part of its "
                        "eigenvalues is 9.7e-10, but",
     "use coupling exact or lemma3, or auto (which tries every route)."),
])
def test_spectral_refusal_says_what_failed(tmp_path, mode, what, alternatives):
    """Was 'min Re eig is not positive', which is false (1.8543e-6 and 9.7e-10 at 60 digits,
    tests/test_spectrum.py): the certificate could not prove a positive bound.  Exit 1."""
    import yaml
    from typer.testing import CliRunner

    from cdr_design.cli.design import app

    doc = _ring_doc(mode)
    with pytest.raises(DesignError) as info:
        _design(doc)
    msg = info.value.message
    assert info.value.field == "design.coupling" and "is not positive" not in msg
    assert msg.startswith("the spectral route is not available on this graph: no positive lower bound on "
                          "min Re eig could be certified for the strongly connected component of " + what)
    assert msg.endswith(alternatives)
    spec, out = tmp_path / "spec.yaml", tmp_path / "gains.json"
    spec.write_text(yaml.safe_dump(doc))
    result = CliRunner().invoke(app, [str(spec), "-o", str(out)])
    assert result.exit_code == 1 and not out.exists() and "no positive lower bound" in result.output
