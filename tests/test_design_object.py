"""A notebook user's Design against its promises (an adversarial review found the defects
these tests now pin as fixed).

The one ``Design`` is a frozen object whose ``gains`` are a read-only mapping of
read-only arrays, whose document is built once and saved as built, that copies and
pickles like any value, whose design keys are overridden through the spec parser, and
whose choices come with "did you mean".
"""

from __future__ import annotations

import copy
import json
import os
import pickle
import time

import numpy as np
import pytest

import cdr_design as cdr
from conftest import CONFIGS


@pytest.fixture(scope="module")
def paper():
    return cdr.design(CONFIGS / "yf22.yaml")


def fresh():
    """A design nobody else has touched (its caches are its own)."""
    return cdr.design(CONFIGS / "yf22.yaml")


# ----------------------------------------------------------------------------- defects


def test_editing_the_margins_a_design_hands_out_does_not_change_what_it_saves(tmp_path):
    d = fresh()
    try:
        d.margins["c"] = 99.0
        d.margins["warnings"] = ["edited"]
    except TypeError:
        pass  # a read-only mapping is right too
    saved = json.loads(d.save(tmp_path / "g.json").read_text())["margins"]
    assert saved["c"] == 10.0 and "warnings" not in saved
    assert d.document()["margins"]["c"] == 10.0


def test_the_read_only_gains_cannot_be_resized_in_place():
    d = fresh()
    K = d.gains["K"]
    try:
        K.resize((2, 2), refcheck=False)
    except ValueError:
        pass  # refused: right
    assert d.gains["K"].shape == (1, 4)
    assert np.array_equal(d.gains["K"], np.array(d.document()["gains"]["K"]))


@pytest.mark.parametrize("how", ["deepcopy", "pickle"])
def test_a_design_whose_gains_were_read_still_copies_and_pickles(how):
    d = fresh()
    assert d.gains["c"] == 10.0  # what a notebook does first
    other = copy.deepcopy(d) if how == "deepcopy" else pickle.loads(pickle.dumps(d))
    assert other.gains["c"] == 10.0 and not other.gains["K"].flags.writeable
    assert other.document() == d.document()


def test_design_keys_can_switch_a_leader_follower_spec_to_leaderless(paper):
    d = cdr.design(paper.spec, mode="leaderless", leader=None)
    assert d.mode.value == "leaderless" and d.spec.normalised()["design"]["recipe"] is None
    assert cdr.design(paper.spec, mode="leaderless").mode.value == "leaderless"  # leader: not read there, dropped


@pytest.mark.parametrize("call, suggestion", [
    (lambda d: cdr.simulate(d, method="BDF", horizon=1), "'bdf'"),
    (lambda d: d.to_statespace("observer-error"), "'observer_error'"),
], ids=["simulate-method", "to_statespace-kind"])
def test_an_option_choice_off_by_its_case_or_a_dash_says_did_you_mean(paper, call, suggestion):
    with pytest.raises(cdr.CdrError) as err:
        call(paper)
    assert err.value.exit_code == 2 and f"did you mean {suggestion}" in err.value.message


def test_design_save_prints_nothing_when_it_cleans_up_a_temporary(paper, tmp_path, capfd):
    stale = tmp_path / ".g.json.abcd1234.tmp"
    stale.write_text("left by a killed run")
    old = time.time() - 3600
    os.utime(stale, (old, old))
    capfd.readouterr()
    paper.save(tmp_path / "g.json")
    assert capfd.readouterr() == ("", "")


@pytest.mark.parametrize("series", ["disagreement", "observer_error"])
def test_a_runs_cached_series_are_read_only(paper, series):
    run = cdr.simulate(paper, horizon=2, samples=21)
    values = getattr(run, series)
    with pytest.raises(ValueError, match="read-only"):
        values[0] = 0.0


@pytest.mark.parametrize("wrap", ["\ufeff{}", "[{}]"], ids=["byte-order mark", "in a list"])
def test_verify_of_json_text_that_is_not_a_bare_object_is_refused_briefly(paper, wrap):
    text = wrap.format(json.dumps(paper.document()))
    with pytest.raises(cdr.CdrError) as err:
        cdr.verify(text)
    assert err.value.exit_code == 2 and len(str(err.value)) <= 1000


# ----------------------------------------------------------------------------- right behaviour


def test_a_design_whose_gains_were_not_read_pickles_with_read_only_gains(paper):
    other = pickle.loads(pickle.dumps(fresh()))
    assert repr(other) == repr(paper) and other.document() == paper.document()
    assert not other.gains["K"].flags.writeable and not other.gains["G_x"].flags.writeable


def test_writing_into_the_gains_is_refused(paper):
    with pytest.raises(ValueError, match="read-only"):
        paper.gains["G_x"][0, 0] = 1.0
    with pytest.raises(TypeError):
        paper.gains["c"] = 1.0  # type: ignore[index]
    assert paper.document()["gains"]["G_x"][0][0] == paper.gains["G_x"][0, 0]


@pytest.mark.parametrize("name, start", [
    ("yf22_adaptive", "<Design yf22-adaptive: adaptive, N = 6; adaptive, c0 = 1; "),
    ("yf22_leaderless", "<Design yf22-leaderless: leaderless, N = 5; c = 1.1 (spectral route); "),
])
def test_adaptive_and_leaderless_designs_show_in_one_short_line(config_designs, name, start):
    text = repr(config_designs[name])
    assert text.startswith(start) and len(text) < 200 and "\n" not in text


def test_a_hostile_spec_name_and_agent_names_are_escaped_in_html():
    evil = "<script>alert(1)</script>"
    names = ["<b>a</b>", "b", "c", "d", "e"]
    spec = cdr.load_spec(CONFIGS / "yf22.yaml").replace(
        name=evil, graph={"agents": names, "edges": [["<b>a</b>", "b"], ["c", "b"], ["e", "c"], ["b", "d"], ["d", "e"]]},
        design={"leader": "<b>a</b>"})
    d = cdr.design(spec)
    for html in (d._repr_html_(), cdr.verify(d)._repr_html_()):
        assert "<script" not in html and "<b>a" not in html and "&lt;script&gt;" in html


def test_the_exact_route_has_no_c_min_and_a_labelled_grid_threshold(paper):
    assert paper.route.value == "exact" and paper.c_min is None
    assert paper.grid_threshold is not None and 0 < paper.grid_threshold < paper.c
    m = paper.margins
    assert m["c_min"] is None and m["c_over_c_min"] is None and m["grid_threshold"] == paper.grid_threshold
    assert "grid threshold" in paper.report() and "not a certificate" in paper.report()


def test_the_two_observer_rates_have_two_names(paper):
    m = paper.margins
    assert m["lyapunov_rate"] == pytest.approx(0.1129, rel=1e-3)
    assert m["observer_rate"] == pytest.approx(m["lyapunov_rate"] / 2, rel=1e-6)
    assert m["observer_rate"] == paper.document()["certificates"]["observer"]["rate"]
    line = next(x for x in paper.report().splitlines() if x.lstrip().startswith("observer"))
    assert "decays at >= 0.0565" in line and "V = e'Qe at 0.113" in line


def test_design_keys_go_through_the_parser_with_its_words():
    base = cdr.load_spec(CONFIGS / "yf22.yaml")
    for keys, field in ((dict(c=True), "design.c"), (dict(c="5"), "design.c"), (dict(K="LQR"), "design.K"),
                        (dict(design={"c": 5}), "design.design")):
        with pytest.raises(cdr.SpecError) as err:
            cdr.design(base, **keys)
        assert (err.value.field, err.value.exit_code) == (field, 2)
    with pytest.raises(cdr.SpecError) as err:
        cdr.design(base, K="LQR")
    assert "did you mean 'lqr'?" in err.value.message


@pytest.mark.parametrize("name", sorted(p.stem for p in CONFIGS.glob("*.yaml")))
def test_spec_replace_of_nothing_is_the_same_problem(name):
    from cdr_design.spec import spec_sha256

    spec = cdr.load_spec(CONFIGS / f"{name}.yaml")
    assert spec_sha256(spec.replace()) == spec_sha256(spec.replace(design={}, simulation={})) == spec_sha256(spec)


def test_spec_replace_refuses_odd_values_by_field():
    spec = cdr.load_spec(CONFIGS / "yf22.yaml")
    for changes, field in ((dict(name=None), "name"), (dict(name=5), "name"), (dict(design=None), "design"),
                           (dict(design=[]), "design"), (dict(design={1: 2}), "design.1"),
                           (dict(simulation={"horizon": float("inf")}), "simulation.horizon")):
        with pytest.raises(cdr.SpecError) as err:
            spec.replace(**changes)
        assert (err.value.field, err.value.exit_code) == (field, 2), changes
