"""A notebook user's view of the API: short representations, HTML tables, read-only gains,
enum values as their YAML words, design keys as keyword arguments, Spec.replace."""

from __future__ import annotations

import numpy as np
import pytest

import cdr_design as cdr
from cdr_design.spec import Coupling, Mode
from conftest import CONFIGS


@pytest.fixture(scope="module")
def paper():
    return cdr.design(CONFIGS / "yf22.yaml")


def test_a_design_shows_itself_in_one_line_and_as_a_table(paper):
    text = repr(paper)
    assert len(text) < 200 and text.startswith("<Design yf22-formation: leader-follower, N = 5; c = 10 (exact route)")
    assert "every disagreement decays at >= 0.284 1/s" in text
    html = paper._repr_html_()
    assert html.startswith("<table>") and html.count("<tr>") == 9 and "c_min lemma3 9.31" in html  # one row a part
    assert "re-check</th><td style='text-align:left'>70 checks hold" in html
    assert "<script" not in html


def test_a_verification_and_a_run_show_themselves_in_one_line(paper, tmp_path):
    report = cdr.verify(paper.save(tmp_path / "g.json"))
    assert repr(report).startswith("<CertificateReport yf22-formation (leader-follower, N = 5): VERIFIED; ")
    assert report._repr_html_().count("<tr>") == len(report.checks) + 1
    run = cdr.simulate(paper, horizon=4.0, samples=41)
    assert repr(run) == ("<SimulationResult leader-follower: N = 5, 41 samples over 4 s (expm); FAILED: "
                         "sim.consensus, sim.observer_error>")  # 4 s is too short for the tolerance


def test_enum_values_print_as_their_yaml_words(paper):
    assert repr(paper.route) == "exact" and str(paper.mode) == "leader-follower" and f"{paper.route:>7}" == "  exact"
    assert paper.route is Coupling.EXACT and paper.mode == "leader-follower" and Mode("adaptive") is Mode.ADAPTIVE


def test_design_keys_are_keyword_arguments_read_by_the_spec_parser():
    d = cdr.design(CONFIGS / "yf22.yaml", c=5, decay_rate=0.1)
    assert d.c == 5 and d.spec.design.decay_rate == 0.1 and d.decay["error_rate"] > 0.1
    with pytest.raises(cdr.SpecError) as err:
        cdr.design(CONFIGS / "yf22.yaml", c=-1)
    assert err.value.field == "design.c" and err.value.exit_code == 2
    with pytest.raises(cdr.SpecError) as err:
        cdr.design(CONFIGS / "yf22.yaml", coupling="exakt")
    assert err.value.field == "design.coupling" and "did you mean 'exact'?" in err.value.message
    with pytest.raises(cdr.SpecError) as err:
        cdr.design(CONFIGS / "yf22.yaml", speed=3)
    assert err.value.field == "design.speed"


def test_spec_replace_changes_a_section_through_the_parser():
    spec = cdr.load_spec(CONFIGS / "yf22.yaml")
    longer = spec.replace(simulation={"horizon": 60}, name="yf22-long")
    assert longer.simulation.horizon == 60 and longer.name == "yf22-long" and longer.system == spec.system
    assert spec.simulation.horizon == 40  # the original is untouched (frozen)
    auto = spec.replace(design={"c": None})  # None removes a key, as null does in YAML
    assert auto.design.c is None and cdr.design(auto).c == pytest.approx(1.1 * 5.53013824955839, rel=1e-9)
    with pytest.raises(cdr.SpecError) as err:
        spec.replace(simulation={"horizon": 0})
    assert err.value.field == "simulation.horizon"
    with pytest.raises(cdr.SpecError) as err:
        spec.replace(sytem={})
    assert err.value.field == "sytem" and "system" in err.value.message


def test_gains_are_read_only_arrays_of_the_documents_numbers(paper):
    g = paper.gains
    assert set(g) == {"K", "F", "G_x", "G_w", "c"} and g["c"] == 10
    doc = paper.document()["gains"]
    for key in ("K", "F", "G_x", "G_w"):
        assert isinstance(g[key], np.ndarray) and not g[key].flags.writeable
        assert np.array_equal(g[key], np.array(doc[key]))


def test_the_package_loads_nothing_heavy_until_asked():
    import subprocess
    import sys

    code = ("import sys, cdr_design as cdr; before = sorted(m for m in ('numpy', 'typer', 'cdr_design.api') "
            "if m in sys.modules); v = cdr.__version__; cdr.Spec; print(before, v, 'cdr_design.api' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["[]", "0.1.0", "True"]


def test_a_design_pickles_and_copies_with_its_gains_still_read_only(paper):
    import copy
    import pickle

    for other in (pickle.loads(pickle.dumps(paper)), copy.deepcopy(paper)):
        assert repr(other) == repr(paper) and other.document() == paper.document()
        assert not other.gains["K"].flags.writeable and np.array_equal(other.gains["G_x"], paper.gains["G_x"])
