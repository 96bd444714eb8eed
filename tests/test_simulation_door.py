"""The doors of issue 17 attacked: the one door into the simulator, the warning for a slow
c, the observer's two rates, gains.json's schema against its reader, the sweep's c_min,
and what the docstrings and docs/architecture.md say against what the code does.

An adversarial review found the defects these tests now pin as fixed.
"""

from __future__ import annotations

import ast
import copy
import json
import subprocess
import sys

import numpy as np
import pytest

import cdr_design as cdr
from conftest import CONFIGS, ROOT

PACKAGE = ROOT / "cdr_design"


@pytest.fixture(scope="module")
def paper(config_designs):
    return config_designs["yf22"]


def short(name: str, horizon: float, **design_keys):
    """A shipped config designed for a shorter simulation horizon."""
    spec = cdr.load_spec(CONFIGS / f"{name}.yaml").replace(simulation={"horizon": horizon})
    return cdr.design(spec, **design_keys)


# ----------------------------------------------------------------------------- defects


@pytest.mark.parametrize("horizon, method", [(1e-310, "stiff"), (5e-324, "bdf")])
def test_a_subnormal_horizon_is_refused_by_name_or_simulated(paper, horizon, method):
    try:
        run = cdr.simulate(paper, horizon=horizon, method=method)
    except cdr.CdrError as err:
        assert (err.field, err.exit_code) == ("horizon", 2)
    else:
        assert run.t.size == paper.spec.simulation.samples


def test_an_adaptive_design_whose_feedback_is_too_slow_for_the_horizon_is_warned():
    d = short("yf22_adaptive", 10)  # A - BK decays at 0.284 1/s: ln(1000) / 0.284 = 24 s > 10 s
    assert not cdr.simulate(d).ok  # what the warning would have said
    assert len(d.warnings) == 1 and "A - BK" in d.warnings[0] and "horizon" in d.warnings[0]
    assert d.warnings[0] in d.notes and d.margins.get("warnings") == list(d.warnings)


def test_the_ill_conditioned_observer_message_names_the_lyapunov_rate_as_such(monkeypatch):
    import re

    import cdr_design.synthesis.observer as observer
    from cdr_design.rules.core import Verdict

    # the observer's abscissa test fails as on an ill-conditioned plant: the message is the subject
    monkeypatch.setattr(observer, "hurwitz", lambda m: Verdict(False, -1e-20, -1e-13, 1e-13 - 1e-20))
    with pytest.raises(cdr.DesignError) as err:
        cdr.design(CONFIGS / "yf22.yaml")
    message = err.value.message
    lyapunov = 0.11291  # -lambda_max(M) / lambda_max(Q) on the paper's example
    assert "ill-conditioned" in message
    for value in re.findall(r"certified decay rate ([-+0-9.e]+)", message):
        assert abs(float(value) - lyapunov) > 1e-3 * lyapunov, message


def test_the_method_list_loads_no_numpy():
    code = "import sys, cdr_design.simulation.methods; print('numpy' in sys.modules, 'scipy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT).stdout
    assert out.split() == ["False", "False"]


def _direct_io(path):
    """Calls that read or write a file without cdr_design/files.py: open(), os.open, os.write,
    Path.read_bytes/read_text/write_bytes/write_text."""
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if not isinstance(node, ast.Call):
            continue
        f = node.func
        if isinstance(f, ast.Name) and f.id == "open":
            found.append(f"{path.relative_to(ROOT)}:{node.lineno} open()")
        elif isinstance(f, ast.Attribute) and f.attr in ("read_bytes", "read_text", "write_bytes", "write_text"):
            found.append(f"{path.relative_to(ROOT)}:{node.lineno} .{f.attr}()")
        elif (isinstance(f, ast.Attribute) and f.attr in ("open", "write") and isinstance(f.value, ast.Name)
              and f.value.id == "os"):
            found.append(f"{path.relative_to(ROOT)}:{node.lineno} os.{f.attr}()")
    return found


def test_every_byte_read_or_written_goes_through_files_py():
    found = [hit for path in sorted(PACKAGE.rglob("*.py")) if path.name != "files.py" for hit in _direct_io(path)]
    assert not found, found


def test_a_count_written_as_a_float_is_the_one_documented_split_of_schema_and_reader(
        paper, every_document_follows_the_gains_schema):
    """JSON Schema's integer takes 1.0 for 1; the reader refuses a count written with a fraction
    (exit 2, naming it).  The schema cannot say otherwise, and gains/schema.py says so."""
    import cdr_design.gains.schema as schema

    doc = json.loads(json.dumps(paper.document()))
    doc["certificates"]["coupling"]["claims"]["exact"]["components"] = 1.0
    assert every_document_follows_the_gains_schema.is_valid(doc)
    with pytest.raises(cdr.SpecError) as err:
        cdr.verify(doc)
    assert err.value.field == "certificates.coupling.claims.exact.components" and err.value.exit_code == 2
    assert "a count written ``3.0``" in schema.__doc__


def test_too_many_samples_for_the_machine_is_named_by_the_callers_option(paper):
    with pytest.raises(cdr.CdrError) as err:
        cdr.simulate(paper, samples=10**9)
    assert (err.value.field, err.value.exit_code) == ("samples", 2)


def test_the_grid_threshold_gets_no_c_over_c_min_ratio(paper):
    line = next(x for x in paper.report(verbose=True).splitlines() if "[grid]" in x and "exact" in x)
    assert f"{paper.c / paper.grid_threshold:.4g}" not in line, line


@pytest.mark.parametrize("written, meant", [("each-edge", "each_edge"), ("Each_Edge", "each_edge"), ("nne", "none")])
def test_a_misspelt_failures_word_says_did_you_mean(tmp_path, written, meant):
    from cdr_design.sweep.study import load_study

    study = tmp_path / "study.yaml"
    study.write_text(f"base: {CONFIGS / 'yf22.yaml'}\nvary:\n  failures: {written}\nmeasure: [design]\n")
    with pytest.raises(cdr.SpecError) as err:
        load_study(study)
    assert (err.value.field, err.value.exit_code) == ("vary.failures", 2)
    assert f"did you mean '{meant}'" in err.value.message


@pytest.mark.parametrize("text, field, meant", [
    ("vary:\n  graph:\n    family: formaton\n    agents: [5]\nmeasure: [design]", "vary.graph.family", "formation"),
    ("vary:\n  failures: each_edge\nmeasure: [desing]", "measure[0]", "design"),
])
def test_the_study_files_other_words_say_did_you_mean(tmp_path, text, field, meant):
    from cdr_design.sweep.study import load_study

    study = tmp_path / "study.yaml"
    study.write_text(f"base: {CONFIGS / 'yf22.yaml'}\n{text}\n")
    with pytest.raises(cdr.SpecError) as err:
        load_study(study)
    assert err.value.field == field and f"did you mean '{meant}'" in err.value.message


def test_every_integrator_tells_progress_that_the_run_is_done(paper):
    for method in ("expm", "series", "sparse", "stiff", "bdf"):
        seen = []
        cdr.simulate(paper, horizon=2, samples=21, method=method, progress=seen.append)
        assert seen and float(seen[-1]) == 1.0, method


def test_a_failing_progress_callback_is_not_blamed_on_the_integrator(paper):
    def progress(fraction):
        raise ZeroDivisionError("the caller's own bug")

    with pytest.raises(Exception) as err:
        cdr.simulate(paper, horizon=2, samples=21, method="expm", progress=progress)
    if isinstance(err.value, cdr.CdrError):
        assert err.value.field == "progress", err.value
    else:
        assert isinstance(err.value, ZeroDivisionError)


def test_the_explanation_of_a_slow_run_names_the_callers_option(paper):
    run = cdr.simulate(paper, horizon=3, samples=31)
    assert run.explanation is not None and "73" in run.explanation
    assert "--horizon" not in run.explanation, run.explanation[-80:]


# ----------------------------------------------------------------------------- right behaviour


@pytest.mark.parametrize("name", ["yf22", "yf22_leaderless"])
def test_a_feedback_too_slow_for_the_horizon_is_designed_with_a_warning_everywhere(name):
    d = short(name, 10)
    assert len(d.warnings) == 1
    text = d.warnings[0]
    assert "longer than simulation.horizon = 10 s" in text and "A - BK itself is too slow" in text
    assert text in d.notes and d.margins["warnings"] == [text] and text in d.document()["notes"]
    assert text.removeprefix("warning: ") in d.report()


def test_a_slow_c_on_the_exact_route_is_warned_with_a_c_that_would_do():
    d = short("yf22", 130, c=0.05)  # certified 0.0203 1/s: ln(1000) / 0.0203 = 339 s
    slow = [w for w in d.warnings if "decay rate" in w]  # beside it, the transient's (M21)
    assert d.route.value == "exact" and d.c == 0.05 and len(slow) == 1
    text = slow[0]
    assert "339 s, longer than simulation.horizon = 130 s" in text and "c = 6.08315" in text
    better = short("yf22", 130, c=6.08315)
    assert better.warnings == () and better.decay["rate"] * 130 > np.log(1000)


def test_no_shipped_config_is_warned_but_the_amplifying_platoon(config_designs):
    """platoon40 at its c = 1.1 amplifies its observer error (numeric peak 31, docs/maths.md
    M21): that warning, and no other config warned."""
    warned = {name: d.warnings for name, d in config_designs.items() if d.warnings}
    assert set(warned) == {"platoon40"}
    [text] = warned["platoon40"]
    assert "grows before it decays: numeric peak 31" in text and "design.string_gain" in text


@pytest.mark.parametrize("options, field", [
    (dict(samples=True), "samples"), (dict(samples=1), "samples"), (dict(samples="5"), "samples"),
    (dict(horizon=float("nan")), "horizon"), (dict(x0=np.zeros((4, 5))), "x0"),
    (dict(x0=np.full((5, 4), np.nan)), "x0[0][0]"), (dict(x0=np.ones((5, 4), bool)), "x0[0][0]"),
    (dict(w0=np.zeros((5, 4))), "w0"), (dict(method="BDF"), "method"), (dict(progress="yes"), "progress"),
])
def test_every_door_into_the_simulator_names_the_option_alike(paper, options, field):
    fields = set()
    for call in (lambda: cdr.simulate(paper, **options), lambda: paper.simulate(**options),
                 lambda: cdr.simulate(cdr.verify(paper), **options)):
        with pytest.raises(cdr.CdrError) as err:
            call()
        fields.add((err.value.field, err.value.exit_code))
    assert fields == {(field, 2)}


def test_the_reader_never_accepts_what_the_published_schema_refuses(paper, every_document_follows_the_gains_schema):
    from cdr_design.certify.verify import _embedded_spec
    from cdr_design.gains.reader import parse_gains_text, validate_document

    validator = every_document_follows_the_gains_schema
    base = json.loads(json.dumps(paper.document()))

    def leaves(node, path=()):
        yield path
        if isinstance(node, dict):
            for key, value in node.items():
                yield from leaves(value, path + (key,))
        elif isinstance(node, list) and node:
            yield from leaves(node[0], path + (0,))

    def reader_accepts(doc) -> bool:
        try:
            text = json.dumps(doc)
            parsed = parse_gains_text(text, "<doc>")
            validate_document(parsed, _embedded_spec(parsed, "<doc>"))
        except cdr.SpecError:
            return False
        return True

    wrong = []
    for path in leaves(base):
        if path[:1] in ((), ("spec",), ("margins",)):
            continue
        for value in (None, "x", True, -1, 0.5, [], {}):
            doc = copy.deepcopy(base)
            node = doc
            for key in path[:-1]:
                node = node[key]
            node[path[-1]] = value
            if reader_accepts(doc) and not validator.is_valid(doc):
                wrong.append((path, value))
    assert not wrong, wrong[:5]


@pytest.mark.parametrize("key, value", [("lyapunov_rate", "fast"), ("grid_threshold", -1.0), ("c_min", None),
                                        ("warnings", ["edited"]), ("observer_rate", 99.0)])
def test_the_margins_are_informational_whatever_they_say(paper, key, value):
    doc = paper.document()
    doc["margins"][key] = value
    report = cdr.verify(doc)
    assert report.ok
    assert any(c.status.value == "info" and "margins" in c.key for c in report.checks)


def test_tampering_a_certified_c_min_with_null_is_exit_2_naming_it(paper):
    doc = paper.document()
    doc["certificates"]["graph"]["c_min"] = None
    with pytest.raises(cdr.SpecError) as err:
        cdr.verify(doc)
    assert (err.value.field, err.value.exit_code) == ("certificates.graph.c_min", 2)


@pytest.mark.parametrize("coupling, c_min_empty", [("exact", True), ("spectral", False)])
def test_a_sweep_point_has_no_c_min_on_the_exact_route_and_its_grid_threshold_apart(coupling, c_min_empty):
    from cdr_design.sweep.worker import run_point

    document = copy.deepcopy(cdr.load_spec(CONFIGS / "yf22.yaml").normalised())
    document["design"]["coupling"] = coupling
    row = run_point({"document": document, "measures": ["design"], "source": "<point>"})
    assert row["outcome"] == "ok" and row["route"] == coupling
    assert (row["c_min"] is None) == c_min_empty
    assert row["grid_threshold_exact"] == pytest.approx(0.000553013824955839, rel=1e-6)
    assert row["c_min_spectral"] == pytest.approx(5.53013824955839, rel=1e-6)
