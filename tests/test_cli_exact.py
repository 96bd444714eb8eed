"""cdr-verify --exact and cdr-design's own exact proof, through the CLI (docs/maths.md, M16)."""

from __future__ import annotations

import copy
import re

import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from flint import fmpq
from typer.testing import CliRunner

from cdr_design.cli.design import app as design_app
from cdr_design.cli.verify import app as verify_app
from cdr_design.proof.rational import exact_json, exact_problem
from conftest import CONFIGS, load_config

DATA = Path(__file__).parent / "data"
runner = CliRunner()


def _design(tmp_path, spec=CONFIGS / "yf22.yaml", *extra):
    out = tmp_path / "gains.json"
    result = runner.invoke(design_app, [str(spec), "-o", str(out), *extra])
    return result, out


def test_cdr_design_proves_its_own_output_and_cdr_verify_agrees(tmp_path):
    result, out = _design(tmp_path)
    assert result.exit_code == 0, result.output
    assert re.search(r"exact proof +\d+ exact proofs: \d+ proven in", result.output), result.output
    assert "every claim holds exactly" in result.output
    verified = runner.invoke(verify_app, [str(out), "--exact", "--certificates-only", "--verbose"])
    assert verified.exit_code == 0, verified.output
    assert "Exact proofs (rational arithmetic" in verified.output
    assert "refuted" not in verified.output and "not proven" not in verified.output
    assert "exact proofs:" in verified.output.splitlines()[-1]  # the summary line, with the time


def test_no_exact_skips_the_proof_and_says_how_to_run_it(tmp_path):
    result, out = _design(tmp_path, CONFIGS / "yf22.yaml", "--no-exact")
    assert result.exit_code == 0, result.output
    assert f"skipped (--no-exact); prove it with cdr-verify --exact --certificates-only {out}" in result.output


def test_a_release_one_file_is_not_proven_exactly():
    """Its G_x is not exactly symmetric, so no symmetric Q has Q G = H' exactly: not proven,
    never rounded away; the float checks still pass."""
    result = runner.invoke(verify_app, [str(DATA / "release1_yf22.json"), "--exact", "--certificates-only"])
    assert result.exit_code == 1, result.output
    assert "not proven" in result.output and "NOT PROVEN:" in result.output


def test_a_decimal_is_the_rational_it_writes(tmp_path):
    """0.1 in the spec is 1/10 in the proof, not the binary float nearest to it."""
    doc = load_config("yf22")
    doc["graph"]["edges"][0] = [1, 2, 0.1]
    spec = tmp_path / "spec.yaml"
    spec.write_text(yaml.safe_dump(doc))
    result, out = _design(tmp_path, spec)
    assert result.exit_code == 0, result.output
    problem = exact_problem(exact_json(out.read_text()))
    weight = problem.weights[(1, 0)]
    assert weight == fmpq(1, 10)
    assert weight != fmpq(*(0.1).as_integer_ratio())


def test_exact_verification_does_not_import_cvxpy(tmp_path):
    result, out = _design(tmp_path)
    assert result.exit_code == 0
    code = ("import sys\nfrom typer.testing import CliRunner\nfrom cdr_design.cli.verify import app\n"
            f"r = CliRunner().invoke(app, [{str(out)!r}, '--exact', '--certificates-only'])\n"
            "assert r.exit_code == 0, r.output\nprint('cvxpy' in sys.modules)")
    ran = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert ran.stdout.strip() == "False"


def test_a_forged_coupling_claim_is_refuted_exactly(tmp_path):
    """A rate above the true one, consistent everywhere a float check looks (the float
    checks see it too: exit 1 either way), is refuted by the exact proof on its own."""
    from cdr_design.proof.document import prove_text

    result, out = _design(tmp_path)
    doc = json.loads(out.read_text())
    doc["certificates"]["coupling"]["claims"]["exact"]["rate"] = 0.5  # true rate 0.4758
    report = prove_text(json.dumps(doc))
    assert any(p.key.startswith("exact.coupling") and p.outcome.value == "refuted" for p in report.proofs), \
        [(p.key, p.outcome.value) for p in report.proofs]
    assert not report.proven


@pytest.mark.parametrize("name", sorted(p.stem for p in CONFIGS.glob("*.yaml")))
def test_every_shipped_config_is_proven_exactly(tmp_path, name):
    result, out = _design(tmp_path, CONFIGS / f"{name}.yaml")
    assert result.exit_code == 0, result.output
    verified = runner.invoke(verify_app, [str(out), "--exact", "--certificates-only"])
    assert verified.exit_code == 0, verified.output


def _tamper(doc, path, value):
    node = doc
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value(node[path[-1]]) if callable(value) else value


@pytest.mark.parametrize("name, path, value", [
    ("yf22", ("gains", "c"), 4.0),                       # below the claimed lemma3 and spectral c_min
    ("yf22", ("gains", "K"), [[0.5, 0.0, 0.0, 0.0]]),                             # A - BK unstable
    ("yf22", ("gains", "G_x"), lambda g: [[-x for x in row] for row in g]),       # negated G_x
    ("yf22", ("certificates", "observer", "rate"), lambda r: 2 * r),
    ("yf22", ("certificates", "decay", "feedback_rate"), lambda r: r + 0.1),
    ("yf22", ("certificates", "coupling", "claims", "spectral", "lower"), 0.2),
    ("yf22", ("certificates", "graph", "r0"), 0.5),
    ("platoon40", ("certificates", "coupling", "claims", "exact", "rate"), 0.5),
    ("yf22_leaderless", ("gains", "c"), 0.5),
    ("yf22_adaptive", ("gains", "c0"), -1.0),
])
def test_claim_tampers_are_refuted_exactly(config_designs, name, path, value):
    """The suite's claim tampers, judged by the exact proof alone: never proven."""
    from cdr_design.files import json_text
    from cdr_design.proof.document import prove_text

    doc = config_designs[name].document()
    assert prove_text(json_text(doc)).proven  # the honest document is proven
    _tamper(doc, path, value)
    report = prove_text(json_text(doc))
    assert not report.proven
    assert report.refuted, [(p.key, p.outcome.value, p.detail) for p in report.proofs if not p.proven]


def _verify_text(tmp_path, text: str):
    path = tmp_path / "gains.json"
    path.write_text(text)
    return runner.invoke(verify_app, [str(path), "--exact", "--certificates-only"])


def test_a_number_of_more_digits_than_pythons_int_limit_is_read_exactly(tmp_path, yf22):
    """40.000...0 (5,000 zeros) and 1.0e-000...03 (an exponent of 5,000 digits): the float
    reader accepts them (40.0 and 0.001, the same spec hash), and the exact reader reads the
    same numbers (it stopped at Python's 4,300-digit limit for int(): exit 3)."""
    from cdr_design.files import json_text

    text = json_text(yf22)
    # the tolerance twice: the spec's and the transient claim's (docs/maths.md M21)
    assert text.count('"horizon": 40.0') == 1 and text.count('"tolerance": 0.001') == 2
    text = text.replace('"horizon": 40.0', '"horizon": 40.' + "0" * 5000)
    text = text.replace('"tolerance": 0.001', '"tolerance": 1.0e-' + "0" * 5000 + "3")
    result = _verify_text(tmp_path, text)
    assert result.exit_code == 0, result.output[-2000:]
    assert "VERIFIED" in result.output and "internal error" not in result.output
    simulation = exact_json(text)["spec"]["simulation"]
    assert simulation["horizon"] == 40 and simulation["tolerance"] == fmpq(1, 1000)


def test_a_zero_written_with_a_large_exponent_is_zero_to_both_readers(tmp_path, yf22):
    """0e999 is 0.0 to the float reader; the exact reader refused it (its exponent is beyond
    the +-400 it reads), so the same file was accepted by one reader and refused by the other."""
    from cdr_design.files import json_text

    text = json_text(yf22)
    assert text.count('"K": [[0.0, 0.0, 0.0, 0.0]]') == 1
    text = text.replace('"K": [[0.0, 0.0, 0.0, 0.0]]', '"K": [[0e999, -0.0e-999, 0.000E+5000, 0]]')
    result = _verify_text(tmp_path, text)
    assert result.exit_code == 0, result.output[-2000:]
    assert exact_problem(exact_json(text)).K.entries() == [0, 0, 0, 0]


@pytest.mark.parametrize("name", ["yf22", "yf22_fastest"])
@pytest.mark.parametrize("leader", ["null", "absent"])
def test_a_leader_left_out_is_the_first_agent_to_both_readers(tmp_path, docs, name, leader):
    """design.leader null, or no leader key: the float reader takes the first agent (the spec
    hash is the same), and so does the exact proof now; it took none, and ended in exit 3
    (yf22: an IndexError) or refuted the true rate of a c: fastest design (yf22_fastest)."""
    from cdr_design.files import json_text

    doc = copy.deepcopy(docs[name])
    design = doc["spec"]["design"]
    assert design["leader"] == doc["spec"]["graph"]["agents"][0]
    if leader == "null":
        design["leader"] = None
    else:
        del design["leader"]
    text = json_text(doc)
    result = _verify_text(tmp_path, text)
    assert result.exit_code == 0, result.output[-2000:]
    assert "VERIFIED" in result.output and "refuted" not in result.output
    problem = exact_problem(exact_json(text))
    assert problem.leader == 0 and problem.follower_rows()[1] == [1, 2, 3, 4]


@pytest.mark.parametrize("form", ["rows", "compact", "compact unweighted", "adjacency", "count"])
def test_the_exact_weights_are_the_parsed_edges_as_written(yf22, form):
    """Every graph form: the edges are the float reader's, each weight the decimal as written
    (1/10, not the float nearest to 0.1), and an edge written without one weighs exactly 1."""
    from cdr_design.files import json_text

    graph = yf22["spec"]["graph"]
    names = graph["agents"]
    written = [[a, b, 0.1 if (a, b) == ("1", "2") else 2.5] for a, b, _ in graph["edges"]]
    expected = {(names.index(b), names.index(a)): fmpq(1, 10) if (a, b) == ("1", "2") else fmpq(5, 2)
                for a, b, _ in written}
    if form == "rows":
        graph["edges"] = written[::-1]  # in any order: not the parser's (receiver, sender) order
    elif form == "compact":
        graph["edges"] = {"from": [e[0] for e in written], "to": [e[1] for e in written],
                          "weight": [e[2] for e in written]}
    elif form == "compact unweighted":
        graph["edges"] = {"from": [e[0] for e in written], "to": [e[1] for e in written]}
        expected = dict.fromkeys(expected, fmpq(1))
    elif form == "adjacency":
        del graph["edges"]
        graph["adjacency"] = [[0] * len(names) for _ in names]
        for a, b, w in written:
            graph["adjacency"][names.index(b)][names.index(a)] = w
        del graph["agents"]
    else:  # a count, integer names, two edges without a weight
        graph["agents"] = len(names)
        graph["edges"] = [[int(a), int(b), w] if k >= 2 else [int(a), int(b)] for k, (a, b, w) in enumerate(written)]
        yf22["spec"]["design"]["leader"] = 1
        for a, b, _ in written[:2]:
            expected[(names.index(b), names.index(a))] = fmpq(1)
    problem = exact_problem(exact_json(json_text(yf22)))
    assert problem.weights == expected and problem.names == tuple(names) and problem.leader == 0


def test_a_document_for_another_mode_than_its_spec_is_refused_by_the_exact_reader(yf22):
    """The mode is the spec's too: a document whose mode differs (cdr-verify fails its 'mode'
    check first) is refused, not proven as the other problem."""
    from cdr_design.errors import SpecError
    from cdr_design.proof.document import prove_text

    yf22["mode"] = "leaderless"
    with pytest.raises(SpecError) as info:
        prove_text(json.dumps(yf22))
    assert info.value.field == "mode" and "'leader-follower'" in info.value.message
