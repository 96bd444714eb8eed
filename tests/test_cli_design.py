"""cdr-design through Typer's CliRunner: exit codes, messages, and no partial output."""

import json
import re
import subprocess
import sys

import pytest
import yaml
from typer.testing import CliRunner

from cdr_design.cli.design import app
from conftest import CONFIGS

runner = CliRunner()


def run(args):
    return runner.invoke(app, [str(a) for a in args])


def test_yf22_writes_gains_and_prints_the_papers_numbers(tmp_path):
    out = tmp_path / "gains.json"
    result = run([CONFIGS / "yf22.yaml", "-o", out, "--verbose"])
    assert result.exit_code == 0, result.output
    for text in ["diag(0.25, 0.142857, 0.2, 0.166667)", "0.0537", "9.31", "c_min = 2 p_max / r0", "lemma3 route: claimed"]:
        assert text in result.output
    assert re.search(r"Lemma 3, paper recipe: 2 p_max / r0 +9\.31295 +1\.074 ", result.output), result.output
    doc = json.loads(out.read_text(encoding="utf-8"))
    assert doc["format"] == "cdr-gains/2" and doc["mode"] == "leader-follower"
    assert doc["gains"]["c"] == 10 and "lemma3" in doc["certificates"]["coupling"]["claims"]
    for key in ["K", "F", "G_x", "G_w", "c"]:
        assert key in doc["gains"]
    for key in ["Q", "lmi_max_eig", "Q_min_eig"]:
        assert key in doc["certificates"]["observer"]
    for key in ["P", "r0", "c_min", "recipe"]:
        assert key in doc["certificates"]["graph"]
    assert doc["provenance"]["solver"] == "CLARABEL"
    assert len(doc["provenance"]["spec_sha256"]) == 64
    assert doc["certificates"]["graph"]["c_min"] == pytest.approx(9.312952, rel=1e-6)
    assert doc["spec"]["graph"]["agents"] == ["1", "2", "3", "4", "5"]


def _write(tmp_path, doc_or_text, name="spec.yaml"):
    path = tmp_path / name
    path.write_text(doc_or_text if isinstance(doc_or_text, str) else yaml.safe_dump(doc_or_text))
    return path


def _yf22():
    return yaml.safe_load((CONFIGS / "yf22.yaml").read_text())


def _mutate(fn):
    doc = _yf22()
    fn(doc)
    return doc


# Each needle is the field path followed by the specific wording, so that it cannot be
# matched by the "cdr-design: error:" prefix or by another field's message.
BAD_INPUTS = {
    "unknown key": (_mutate(lambda d: d["design"].update(gain=3)),
                    "design.gain: unknown key 'gain'; allowed keys are mode, leader, K, c, c0, recipe"),
    "wrong shape": (_mutate(lambda d: d["system"].update(B=[[20.168], [0.544], [-39.085]])),
                    "system.B: expected 4 rows to match A (4 x 4), found 3"),
    "non-numeric entry": (_mutate(lambda d: d["system"]["A"][0].__setitem__(0, "fast")),
                          "system.A[0][0]: expected a number, found 'fast'"),
    "non-finite entry": (_mutate(lambda d: d["system"]["A"][1].__setitem__(1, float("nan"))),
                         "system.A[1][1]: expected a finite number, found nan"),
    "unknown agent": (_mutate(lambda d: d["graph"]["edges"].append([6, 2])),
                      "graph.edges[5]: unknown agent '6' (from); agents are 1..5"),
    "negative weight": (_mutate(lambda d: d["graph"]["edges"].append([1, 3, -1.0])),
                        "graph.edges[5]: expected a weight > 0, found -1.0"),
    "self-loop": (_mutate(lambda d: d["graph"]["edges"].append([3, 3])),
                  "graph.edges[5]: self-loop: agent '3' cannot receive its own state"),
    "bool as number": (_mutate(lambda d: d["design"].update(c=True)),
                       "design.c: expected a coupling gain > 0 or auto, fastest, found the boolean true"),
    "1-D B": (_mutate(lambda d: d["system"].update(B=[20.168, 0.544, -39.085, 0])),
              "system.B: expected a list of rows (an n x m matrix); for a single input write"),
    "huge c": (_mutate(lambda d: d["design"].update(c=1.0e308)), "design.c: expected a coupling gain of at most"),
    "tiny weight": (_mutate(lambda d: d["graph"]["edges"].append([1, 3, 1.0e-300])),
                    "graph.edges[5]: expected a weight between"),
    "huge entry": (_mutate(lambda d: d["system"]["B"][0].__setitem__(0, 1.0e300)),
                   "system.B[0][0]: expected an entry of magnitude at most"),
    "huge horizon": (_mutate(lambda d: d["simulation"].update(horizon=1.0e300)),
                     "simulation.horizon: expected a horizon in seconds of at most"),
}


@pytest.mark.parametrize("kind", sorted(BAD_INPUTS))
def test_bad_input_exits_2_without_output(tmp_path, kind):
    doc, needle = BAD_INPUTS[kind]
    out = tmp_path / "gains.json"
    result = run([_write(tmp_path, doc), "-o", out])
    assert result.exit_code == 2, result.output
    assert f"cdr-design: error: {needle}" in result.output
    assert len(result.output.strip().splitlines()) == 1  # one paragraph
    assert "Traceback" not in result.output
    assert not out.exists()
    assert not list(tmp_path.glob(".gains.json.*"))


@pytest.mark.parametrize("text, needle", [
    ("", "empty"),
    ("# only a comment\n", "empty"),
    ("name: [unclosed\n", "line"),
    ("name: a\nname: b\n", "duplicate key 'name'"),
    ("- just\n- a list\n", "mapping"),
])
def test_unreadable_yaml_exits_2(tmp_path, text, needle):
    out = tmp_path / "gains.json"
    result = run([_write(tmp_path, text), "-o", out])
    assert result.exit_code == 2, result.output
    assert needle in result.output and "Traceback" not in result.output
    assert not out.exists()


def test_missing_file_exits_2(tmp_path):
    # our message, not Click's usage error (which would also exit 2)
    missing = tmp_path / "nope.yaml"
    result = run([missing, "-o", tmp_path / "gains.json"])
    assert result.exit_code == 2
    assert f"cdr-design: error: {missing}: spec file not found" in result.output
    assert "Usage:" not in result.output
    assert not (tmp_path / "gains.json").exists()


def test_scientific_notation_is_a_number(tmp_path):
    text = (CONFIGS / "yf22.yaml").read_text().replace("tolerance: 1.0e-3", "tolerance: 1e-3")
    assert "tolerance: 1e-3" in text
    out = tmp_path / "gains.json"
    result = run([_write(tmp_path, text), "-o", out])
    assert result.exit_code == 0, result.output
    assert json.loads(out.read_text())["spec"]["simulation"]["tolerance"] == 0.001


def test_assumption_violation_exits_1_without_output(tmp_path):
    doc = _mutate(lambda d: d["graph"]["edges"].append([2, 1]))
    out = tmp_path / "gains.json"
    result = run([_write(tmp_path, doc), "-o", out])
    assert result.exit_code == 1
    assert "Assumption 6 fails: agent 1 is the leader but receives from agent 2" in result.output
    assert not out.exists()


def test_c_below_minimum_exits_1_and_keeps_an_older_file(tmp_path):
    out = tmp_path / "gains.json"
    out.write_text("old")
    doc = _mutate(lambda d: d["design"].update(c=5, coupling="lemma3"))  # auto: exact certifies c = 5
    result = run([_write(tmp_path, doc), "-o", out])
    assert result.exit_code == 1
    # the paper's example: c_min = 2 p_max / r0 = 0.5 / 0.0536887 = 9.3130 (to 5 digits)
    msg = re.search(r"c = 5 is below the certified minimum c_min = 2 p_max / r0 = (9\.31[0-9]+)",
                    result.output)
    assert msg is not None, result.output
    assert abs(float(msg.group(1)) - 0.5 / 0.0536887) < 1e-4
    assert out.read_text() == "old"


def _suggested_c(output: str) -> float:
    found = re.search(r"use c >= ([0-9.e+-]+)", output)
    assert found is not None, output
    return float(found.group(1))


def test_following_the_suggested_c_succeeds(tmp_path):
    """The message's advice must work: the suggested c passes, just below it fails."""
    doc = _mutate(lambda d: d["design"].update(c=5, coupling="lemma3"))
    first = run([_write(tmp_path, doc), "-o", tmp_path / "g.json"])
    suggested = _suggested_c(first.output)
    doc["design"]["c"] = suggested
    again = run([_write(tmp_path, doc), "-o", tmp_path / "g.json"])
    assert again.exit_code == 0, again.output


def test_c_equal_to_c_min_is_refused_as_zero_margin(tmp_path):
    doc = yaml.safe_load((CONFIGS / "yf22_leaderless.yaml").read_text())
    doc["design"].update(c=1.0, coupling="lemma3")  # alpha = 1 here: c alpha - 1 = 0 within rounding
    result = run([_write(tmp_path, doc), "-o", tmp_path / "g.json"])
    assert result.exit_code == 1
    # one message whichever side of 1 the computed alpha falls (it differs by BLAS kernel)
    assert "c = 1 is within rounding of the certified minimum c_min = 1 / alpha" in result.output
    assert "the rule demands more than 1.5e-08" in result.output
    suggested = _suggested_c(result.output)
    doc["design"]["c"] = suggested
    again = run([_write(tmp_path, doc), "-o", tmp_path / "g.json"])
    assert again.exit_code == 0, again.output


@pytest.mark.parametrize("alpha", [1.0 - 2e-15, 1.0, 1.0 + 2e-15, 1.0 + 1e-9, 1.0 - 1e-9])
def test_within_rounding_message_is_the_same_on_both_sides(alpha):
    """Unit check of the policy behind the flaky test: c = 1 against c_min = 1 / alpha."""
    from cdr_design.synthesis.coupling import bound_verdict, c_rtol
    from cdr_design.spec import Mode

    holds, text = bound_verdict(1.0, 1.0 / alpha, c_rtol(Mode.LEADERLESS), "1 / alpha")
    assert not holds
    assert "c = 1 is within rounding of the certified minimum" in text


def test_help_does_not_import_cvxpy():
    code = ("import sys\nfrom typer.testing import CliRunner\nfrom cdr_design.cli.design import app\n"
            "r = CliRunner().invoke(app, ['--help'])\nassert r.exit_code == 0, r.output\n"
            "print('cvxpy' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


ISSUE_EXAMPLE = """\
name: yf22-formation            # free text; description: optional
system:
  A: [[-0.284, -23.096, 2.420, 9.913], [0, -4.117, 0.843, 0.272], [0, -33.884, -8.263, -19.543], [0, 0, 1, 0]]
  B: [[20.168], [0.544], [-39.085], [0]]
  S: [[0, 2.0], [-2.0, 0]]      # exosystem, s x s
  F: [[1, 0]]                   # m x s, the disturbance enters as D = B F
  states: [V, alpha, q, theta]  # optional labels; inputs: optional labels too
graph:
  agents: 5                     # a count (agents are then named 1..N, as in the paper) or a list of names
  edges: [[1, 2], [3, 2], [5, 3], [2, 4], [4, 5]]   # [from, to] or [from, to, weight]
design:
  mode: leader-follower         # leaderless (Theorem 4) | adaptive (Theorem 5) | leader-follower (Theorem 6)
  leader: 1                     # leader-follower only; default: the first agent
  K: auto                       # auto | zero | lqr | an m x n matrix
  c: 10                         # optional coupling gain; default: 1.1 x the certified minimum
  c0: 1.0                       # adaptive only: initial value of every c_ij
simulation:                     # read by cdr-verify (next issue); validate it here
  horizon: 40                   # seconds
  seed: 0                       # initial plant and disturbance states are drawn from it unless given
  x0: null                      # optional N x n; w0: optional N x s
  tolerance: 1.0e-3             # consensus: final disagreement / initial disagreement
"""


def test_the_contracts_example_spec_designs(tmp_path):
    out = tmp_path / "gains.json"
    result = run([_write(tmp_path, ISSUE_EXAMPLE), "-o", out])
    assert result.exit_code == 0, result.output
    doc = json.loads(out.read_text())
    assert doc["gains"]["c"] == 10.0
    assert any("c0" in note and "ignored" in note for note in doc["notes"])


def test_unwritable_output_exits_2(tmp_path):
    result = run([CONFIGS / "yf22.yaml", "-o", tmp_path / "missing-folder" / "gains.json"])
    assert result.exit_code == 2
    assert f"cdr-design: error: -o: the output folder {str(tmp_path / 'missing-folder')!r} does not exist" \
        in result.output


def test_the_default_report_is_a_summary_of_a_few_lines(tmp_path):
    """The paper's example: one line per part, the numbers that decide, at most 25 lines."""
    out = tmp_path / "gains.json"
    result = run([CONFIGS / "yf22.yaml", "-o", out])
    assert result.exit_code == 0, result.output
    lines = result.output.splitlines()
    assert len(lines) <= 25 and lines[-1] == f"wrote {out}"
    text = result.output
    assert re.search(r"assumptions +1, 2, lemma1, 6 hold", text)
    assert re.search(r"coupling +c = 10, certified by the exact route \(also spectral, lemma3\)", text)
    assert re.search(r"c_min lemma3 9\.31 \(paper recipe\); spectral 5\.53; exact: no certified minimum "
                     r"\(grid threshold 0\.000553, not a certificate\)", text), text
    assert re.search(r"observer error decays at >= 0\.0565 1/s \(V = e'Qe at 0\.113\)", text), text
    assert re.search(r"every disagreement >= 0\.284 1/s", text) and "28 exact proofs: 28 proven" in text
    verbose = run([CONFIGS / "yf22.yaml", "-o", out, "--verbose"])
    assert verbose.exit_code == 0 and len(verbose.output.splitlines()) > 45 and "Conservatism" in verbose.output


def test_json_prints_the_report_as_json_only(tmp_path):
    out = tmp_path / "gains.json"
    result = run([CONFIGS / "yf22.yaml", "-o", out, "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.output)  # nothing but the JSON on stdout
    assert report["margins"]["c"] == 10 and report["margins"]["c_min"] is None  # exact route: no certified c_min
    assert report["margins"]["grid_threshold"] == pytest.approx(5.53014e-4, rel=1e-5)
    assert report["certificate"]["ok"] and report["output"] == str(out) and "28 proven" in report["exact_proof"]
    assert report["margins"]["lyapunov_rate"] == pytest.approx(2 * report["margins"]["observer_rate"], rel=1e-6)
    assert json.loads(out.read_text())["gains"]["c"] == 10


def test_quiet_prints_no_report_but_writes_the_file(tmp_path):
    out = tmp_path / "gains.json"
    loud = run([CONFIGS / "yf22.yaml", "-o", out, "--verbose"])
    assert loud.exit_code == 0 and "Conservatism" in loud.output
    out.unlink()
    result = run([CONFIGS / "yf22.yaml", "-o", out, "--quiet"])
    assert result.exit_code == 0, result.output
    assert result.output.strip() == f"wrote {out}"
    assert json.loads(out.read_text())["gains"]["c"] == 10.0


def test_unexpected_exception_is_exit_3_one_line_no_traceback(tmp_path, monkeypatch, capsys):
    import cdr_design.pipeline
    from cdr_design.cli.design import main

    def broken(spec):
        raise ZeroDivisionError("a bug\nover two lines")

    monkeypatch.setattr(cdr_design.pipeline, "design", broken)
    out = tmp_path / "gains.json"
    monkeypatch.setattr(sys, "argv", ["cdr-design", str(CONFIGS / "yf22.yaml"), "-o", str(out)])
    with pytest.raises(SystemExit) as info:
        main()
    assert info.value.code == 3
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("cdr-design: internal error (ZeroDivisionError: a bug over two lines)")
    assert "Traceback" not in captured.err + captured.out
    assert not out.exists() and not list(tmp_path.glob(".gains.json.*"))


def test_main_prints_a_bad_input_as_one_paragraph(tmp_path, monkeypatch, capsys):
    from cdr_design.cli.design import main

    spec = _write(tmp_path, _mutate(lambda d: d["design"].update(c="ten")))
    monkeypatch.setattr(sys, "argv", ["cdr-design", str(spec), "-o", str(tmp_path / "g.json")])
    with pytest.raises(SystemExit) as info:
        main()
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert err == "cdr-design: error: design.c: expected a coupling gain > 0 or auto, fastest, found 'ten' (a string)\n"
