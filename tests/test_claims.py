"""Every claim a gains document makes is re-checked or refused, or declared informational.

The judge is tested on documents it must refuse: each edit below leaves a well-formed
document whose claims are false, and the check that catches it is named by key.
"""

import copy
import json

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from cdr_design.certify.checks import check_document, info_sections
from cdr_design.certify.evidence import Status
from cdr_design.certify.verify import check_gains
from cdr_design.cli.verify import app
from cdr_design.errors import SpecError
from cdr_design.gains.format import INFORMATIONAL
from cdr_design.files import write_json_atomic
from cdr_design.pipeline import design
from cdr_design.report import format_report, summary
from cdr_design.spec import parse_spec, spec_sha256
from conftest import CONFIGS

DATA = __import__("pathlib").Path(__file__).parent / "data"

runner = CliRunner()




def verify(doc, tmp_path):
    """check_gains on the document written to a file (the whole verifier)."""
    return check_gains(write_json_atomic(tmp_path / "gains.json", doc))


def failed_keys(doc, tmp_path):
    return {c.key for c in verify(doc, tmp_path).checks if c.failed}


def rehash(doc):
    """Re-normalise the embedded spec and recompute its hash: only the edit itself is wrong."""
    spec = parse_spec(doc["spec"])
    doc["spec"] = spec.normalised()
    doc["provenance"]["spec_sha256"] = spec_sha256(spec)


# --------------------------------------------------------------- claims re-checked


# certificates.error_dynamics is a cdr-gains/1 key: its tests are in test_legacy_format.py.
# In /2 the numeric abscissa lives in the exact claim.


def test_exact_claim_abscissa_is_rechecked(yf22, tmp_path):
    yf22["certificates"]["coupling"]["claims"]["exact"]["abscissa"] = 5.0
    assert failed_keys(yf22, tmp_path) == {"coupling.exact.abscissa"}


def test_exact_claim_enclosure_is_rechecked(yf22, tmp_path):
    yf22["certificates"]["coupling"]["claims"]["exact"]["components"] = 3
    assert failed_keys(yf22, tmp_path) == {"coupling.exact.components"}


def test_exact_claim_rate_beyond_the_proof_fails(yf22, tmp_path):
    """A rate the Lyapunov test cannot prove (past the numeric abscissa 0.4758): the claim
    fails, and so does the decay section built on it."""
    exact = yf22["certificates"]["coupling"]["claims"]["exact"]
    exact["rate"] = yf22["certificates"]["decay"]["error_rate"] = 0.48
    # the transient claims' rates are a grid of the error rate: they no longer fit it either
    assert failed_keys(yf22, tmp_path) == {"coupling.exact.rate", "transient.peak.rate", "transient.settle.rate"}


def test_spectral_claim_lower_is_rechecked(yf22, tmp_path):
    """A stored lower bound above the certified one is not certified; c_min must follow it."""
    spectral = yf22["certificates"]["coupling"]["claims"]["spectral"]
    spectral["lower"] *= 1.01
    spectral["c_min"] = 1.0 / spectral["lower"]
    assert failed_keys(yf22, tmp_path) == {"coupling.spectral.lower"}


def test_decay_rate_is_the_least_of_error_and_feedback(yf22, tmp_path):
    yf22["certificates"]["decay"]["rate"] = yf22["certificates"]["decay"]["error_rate"]  # 0.476 > 0.284
    assert failed_keys(yf22, tmp_path) == {"decay.rate"}


def test_deleted_exact_claim_abscissa_is_malformed(yf22, tmp_path):
    del yf22["certificates"]["coupling"]["claims"]["exact"]["abscissa"]
    with pytest.raises(SpecError) as err:
        verify(yf22, tmp_path)
    assert err.value.field == "certificates.coupling.claims.exact.abscissa"


@pytest.mark.parametrize("index, field, value, key", [
    (0, "holds", False, "assumptions.1"),
    (1, "margin", 0.7, "assumptions.2"),                  # PBH margin 0.662
    (1, "eigenvalues", [[0.0, 2.1], [0.0, -2.1]], "assumptions.2"),
    (1, "max_abs_real_part", 1e-3, "assumptions.2"),
    (2, "margin", 0.036, "assumptions.lemma1"),           # 0.03597...: a change in the 4th digit
    (3, "title", "anything", "assumptions.6"),
    (3, "margin", 1.0, "assumptions.6"),                  # Assumption 6 has no margin (null)
])
def test_every_assumption_entry_is_rechecked(yf22, tmp_path, index, field, value, key):
    yf22["assumptions"][index][field] = value
    assert failed_keys(yf22, tmp_path) == {key}


def test_assumption_list_must_be_the_modes(yf22, tmp_path):
    del yf22["assumptions"][2]  # Lemma 1 dropped
    assert failed_keys(yf22, tmp_path) == {"assumptions"}


def test_assumption_3_margin_is_alpha(docs, tmp_path):
    doc = copy.deepcopy(docs["yf22_leaderless"])
    doc["assumptions"][3]["margin"] *= 1 + 1e-6
    assert failed_keys(doc, tmp_path) == {"assumptions.3"}


@pytest.mark.parametrize("index, field, value", [
    (0, "r0", 0.0537),            # stored 0.053688..., the rounded value of the paper
    (0, "c_min", 9.31),
    (0, "lambda_min", 0.06),
    (1, "valid", True),
])
def test_tried_recipes_are_rederived(docs, tmp_path, index, field, value):
    doc = copy.deepcopy(docs["lemma3_counterexample"])  # tried: paper (invalid), transpose
    doc["certificates"]["graph"]["tried"][index if field != "valid" else 0][field] = value
    recipe = doc["certificates"]["graph"]["tried"][index if field != "valid" else 0]["recipe"]
    assert failed_keys(doc, tmp_path) == {f"lemma3.tried.{recipe}"}


def test_tried_list_must_be_what_the_recipe_evaluates(docs, tmp_path):
    doc = copy.deepcopy(docs["lemma3_counterexample"])
    doc["certificates"]["graph"]["tried"].pop(0)  # hide that the paper's recipe failed
    assert failed_keys(doc, tmp_path) == {"lemma3.tried"}


def test_auto_must_choose_the_papers_recipe_when_valid(yf22, tmp_path):
    """With design.recipe auto, a valid paper recipe is the choice: 'transpose' (a true P for
    its own recipe) is still the wrong claim."""
    graph = yf22["certificates"]["graph"]
    graph["recipe"] = "transpose"
    assert "lemma3.recipe" in failed_keys(yf22, tmp_path)


@pytest.mark.parametrize("edit, key", [
    (lambda g: g.__setitem__("followers", ["2", "3", "5", "4"]), "graph.followers"),
    (lambda g: g.__setitem__("r0_method", "gershgorin"), "lemma3.r0_method"),
])
def test_other_graph_claims_are_rechecked(yf22, tmp_path, edit, key):
    edit(yf22["certificates"]["graph"])
    assert failed_keys(yf22, tmp_path) == {key}


def test_leaderless_method_and_adaptive_alpha_are_rechecked(docs, tmp_path):
    doc = copy.deepcopy(docs["yf22_leaderless"])
    doc["certificates"]["graph"]["method"] = "arpack-shift-invert"
    assert failed_keys(doc, tmp_path) == {"graph.method"}
    doc = copy.deepcopy(docs["yf22_adaptive"])
    doc["certificates"]["graph"]["alpha"] = 0.5
    assert failed_keys(doc, tmp_path) == {"graph.alpha"}


# --------------------------------------------------------------- informational sections


def test_margins_and_notes_are_informational_and_said_so(yf22, tmp_path):
    yf22["margins"]["c_min"] = 1.0
    yf22["notes"] = ["anything at all"]
    ver = verify(yf22, tmp_path)
    assert ver.ok
    info = {c.key: c for c in ver.checks if c.status is Status.INFO}
    assert {"info:margins", "info:notes"} <= set(info)
    assert "not re-checked" in info["info:margins"].detail
    assert "provenance.solver_status" in info["info:provenance"].detail


def _leaves(node, path=()):
    """(path, value) of every leaf; a path is a tuple of keys and indices (a margins key
    such as ``rate_at_1.1_c_min`` holds a dot, so dotted strings would not do)."""
    if isinstance(node, dict):
        for key, value in node.items():
            yield from _leaves(value, path + (key,))
    elif isinstance(node, list) and node and not all(isinstance(x, (int, float)) for x in node):
        for i, value in enumerate(node):
            yield from _leaves(value, path + (i,))
    elif isinstance(node, list) and len(node) > 2:  # a long row of numbers: its ends
        yield path + (0,), node[0]
        yield path + (len(node) - 1,), node[-1]
    elif isinstance(node, list):
        for i, value in enumerate(node):
            yield path + (i,), value
    else:
        yield path, node


def _mutated(value):
    if isinstance(value, bool):
        return not value
    if isinstance(value, int):
        return value + 1
    if isinstance(value, float):
        return value * (1 + 1e-3) + 1e-3
    if isinstance(value, str):
        return value + "x"
    return 1.0  # null


def _assign(doc, path, value):
    node = doc
    for part in path[:-1]:
        node = node[part]
    node[path[-1]] = value


def _generic(path) -> str:
    """``certificates.graph.tried[].r0``: the path as INFORMATIONAL names fields."""
    out = ""
    for part in path:
        out += "[]" if isinstance(part, int) else (f".{part}" if out else part)
    return out


def _informational(path):
    generic = _generic(path)
    return any(generic == p or generic.startswith(p + ".") or generic.startswith(p + "[")
               for p in INFORMATIONAL)


def _escapes(honest, tmp_path):
    """The paths whose one-value change the verifier misjudges (see the test below)."""
    escaped = []
    for path, value in _leaves({k: v for k, v in honest.items() if k != "spec"}):
        doc = copy.deepcopy(honest)
        _assign(doc, path, _mutated(value))
        try:
            ok = verify(doc, tmp_path).ok
        except SpecError:
            ok = False
        if ok != _informational(path):
            escaped.append(_generic(path) if _informational(path) else ".".join(map(str, path)))
    return escaped


@pytest.mark.parametrize("name", ["yf22", "lemma3_counterexample", "yf22_leaderless", "yf22_adaptive",
                                  "yf22_fastest"])
def test_every_claim_is_checked_or_informational(docs, tmp_path, name):
    """Change any one value of the document (the embedded spec's hash guards the spec): the
    verifier must refuse it (exit 2) or fail a check, unless the format declares the
    field informational, in which case the change must not matter.  The paths in
    KNOWN_UNCHECKED are verifier bugs (strict xfail tests in test_certificate.py): listed
    exactly, so that a fix (or a new escape) fails here too."""
    assert _escapes(docs[name], tmp_path) == KNOWN_UNCHECKED.get(name, [])


#: One-value changes that verify although the field is neither re-checked nor informational
#: (verifier bugs): none.  The port to cdr-gains/2 found four (graph.c_min without a lemma3
#: claim, the fastest search's bounds, the exact claim's disc count), all fixed.
KNOWN_UNCHECKED: dict[str, list[str]] = {}


@pytest.mark.parametrize("name", ["yf22", "lemma3_counterexample", "yf22_leaderless"])
def test_every_claim_of_a_release1_file_is_checked_or_informational(tmp_path, name):
    """The same on the real cdr-gains/1 files (error_dynamics and the /1 c_min included)."""
    honest = json.loads((DATA / f"release1_{name}.json").read_text())
    assert _escapes(honest, tmp_path) == []


# --------------------------------------------------------------- Lemma 3 recipe label


def test_relabelling_paper_as_optimal_is_caught(yf22, tmp_path):
    """The yf22 P is the paper's (c_min 9.31); labelled 'optimal' (and the spec asking for
    optimal, hash recomputed), it loses to transpose (c_min 7.78): an SDP optimum cannot."""
    yf22["certificates"]["graph"]["recipe"] = "optimal"
    yf22["certificates"]["graph"]["tried"][0]["recipe"] = "optimal"
    yf22["spec"]["design"]["recipe"] = "optimal"
    rehash(yf22)
    ver = verify(yf22, tmp_path)
    failed = {c.key: c for c in ver.checks if c.failed}
    assert set(failed) == {"lemma3.P_recipe"}
    assert "transpose" in failed["lemma3.P_recipe"].detail
    path = tmp_path / "relabelled.json"
    path.write_text(json.dumps(yf22))
    result = runner.invoke(app, [str(path), "--certificates-only"])
    assert result.exit_code == 1 and "P is as good as its recipe" in result.output.split("FAILED", 1)[1]


def test_optimal_label_needs_the_spec_to_ask_for_it(yf22, tmp_path):
    yf22["certificates"]["graph"]["recipe"] = "optimal"  # design.recipe is auto
    assert "lemma3.recipe" in failed_keys(yf22, tmp_path)


# --------------------------------------------------------------- never raise when well-typed


def test_changed_leader_fails_assumption_6_not_linalg(yf22, tmp_path):
    yf22["spec"]["design"]["leader"] = "2"  # agent 2 receives from 1 and 3
    rehash(yf22)
    ver = verify(yf22, tmp_path)
    statuses = {c.key: c.status for c in ver.checks}
    assert not ver.ok
    assert statuses["assumption:6"] is Status.FAIL and statuses["assumptions.6"] is Status.FAIL
    assert statuses["graph"] is Status.SKIP
    skipped = next(c for c in ver.checks if c.key == "graph")
    assert "Assumption 6 fails" in skipped.detail
    path = tmp_path / "leader.json"
    path.write_text(json.dumps(yf22))
    result = runner.invoke(app, [str(path), "--certificates-only"])
    assert result.exit_code == 1 and "Assumption 6" in result.output


@pytest.mark.parametrize("edit", [
    lambda d: d["certificates"]["observer"].__setitem__("Q", [[1e308] * 6] * 6),
    lambda d: d["certificates"]["graph"].__setitem__("P", [1e308, 1e-308, 1.0, 1.0]),
    lambda d: d["certificates"]["graph"].__setitem__("r0", 1e-320),
    lambda d: d["gains"].__setitem__("G_x", [[1e308] * 4] * 4),
    lambda d: d["gains"].__setitem__("c", 1e308),
    lambda d: d["gains"].__setitem__("c", 0),
])
def test_hostile_numbers_fail_checks_and_never_raise(yf22, edit):
    edit(yf22)
    with np.errstate(all="ignore"):
        report = check_document(yf22, parse_spec(yf22["spec"]))
    assert report.failed  # and no exception


def test_mode_mismatch_fails_and_skips_the_graph(docs, tmp_path):
    doc = copy.deepcopy(docs["yf22_leaderless"])
    doc["spec"]["design"]["mode"] = "adaptive"  # the directed graph then also fails Assumption 5
    doc["spec"]["design"]["c0"] = 1.0
    rehash(doc)
    ver = verify(doc, tmp_path)
    statuses = {c.key: c.status for c in ver.checks}
    assert statuses["mode"] is Status.FAIL and statuses["graph"] is Status.SKIP


# --------------------------------------------------------------- skipped is counted apart


def test_report_counts_skipped_and_informational_apart(monkeypatch):
    """A cdr-gains/1 file above the dense limit (lowered to 3: the release-1 yf22 file has 4
    followers) skips the exact error-dynamics check: the summary says so instead of counting
    it as holding."""
    import cdr_design.synthesis.graph as graph

    monkeypatch.setattr(graph, "DENSE_LIMIT", 3)
    doc = json.loads((DATA / "release1_yf22.json").read_text())
    report = check_document(doc, parse_spec(doc["spec"]))
    statuses = [c.status for c in report.checks]
    skipped, info = statuses.count(Status.SKIP), statuses.count(Status.INFO)
    assert skipped == 1 and info == len(info_sections()) == 5  # margins, notes, assumptions, certificates, provenance
    assert next(c for c in report.checks if c.status is Status.SKIP).key == "error_dynamics"
    held = statuses.count(Status.PASS)
    assert held == len(statuses) - skipped - info and report.ok
    assert summary(report.checks) == f"{len(statuses)} checks: {held} checks hold, 1 skipped, {info} informational"


def test_a_release2_design_above_the_dense_limit_skips_nothing():
    """Above 1,500 followers (a star of 1,601 agents) /2 certifies c by every route without a
    dense spectrum: nothing is skipped, and the report's last line counts every check."""
    spec = yaml.safe_load((CONFIGS / "yf22.yaml").read_text())
    n = 1601
    spec["graph"] = {"agents": n, "edges": [[1, k] for k in range(2, n + 1)]}  # a star
    spec["design"].pop("c")
    d = design(parse_spec(spec))
    statuses = [c.status for c in d.certificate.checks]
    info = statuses.count(Status.INFO)
    assert Status.SKIP not in statuses and info == len(info_sections()) == 5
    assert {"coupling.exact.rate", "coupling.spectral.c", "coupling.lemma3.c"} <= \
        {c.key for c in d.certificate.checks if c.status is Status.PASS}
    last = format_report(d).splitlines()[-1]
    held = statuses.count(Status.PASS)
    assert held == len(statuses) - info
    assert last == f"Certificate re-check: {len(statuses)} checks: {held} checks hold, {info} informational"


def test_summary_counts_failures():
    from cdr_design.certify.evidence import Check

    checks = [Check.of("a", "a", True), Check.of("b", "b", False), Check.skipped("c", "c", "why"),
              Check.info("d", "d")]
    assert summary(checks) == "4 checks: 1 check holds, 1 failed, 1 skipped, 1 informational"
