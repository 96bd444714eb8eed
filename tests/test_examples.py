"""The scripts in examples/ run, and say what they should."""

from __future__ import annotations

import json
import re
import subprocess
import sys

from conftest import ROOT


def run(script: str, out) -> str:
    proc = subprocess.run([sys.executable, str(ROOT / "examples" / script), str(out)], capture_output=True,
                          text=True, timeout=300, cwd=ROOT)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert proc.stderr == "", proc.stderr
    return proc.stdout


def test_the_papers_example_from_arrays(tmp_path):
    text = run("paper_from_arrays.py", tmp_path)
    assert "P = diag(0.25, 0.142857, 0.2, 0.166667)" in text and "c_min = 9.313" in text
    assert re.search(r"28 exact proofs: 28 proven", text), text  # 20 before the transient claims (M21)
    doc = json.loads((tmp_path / "gains.json").read_text())
    assert doc["gains"]["c"] == 10 and doc["spec"]["name"] == "yf22-from-arrays"


def test_a_networkx_formation_designed_simulated_plotted_and_exported(tmp_path):
    text = run("networkx_formation.py", tmp_path)
    links = int(re.search(r"30 agents, (\d+) links", text).group(1))
    assert 29 <= links <= 34, text  # the grown tree's 29 links and at most 5 extra
    assert "consensus reached: ok" in text
    pngs = sorted(tmp_path.glob("formation_*.png"))
    assert len(pngs) == 5 and all(p.read_bytes()[:4] == b"\x89PNG" for p in pngs)  # with the string figure
    slowest = float(re.search(r"slowest pole at (-?[0-9.e+-]+)", text).group(1))
    assert slowest < 0
    assert re.search(r"python-control: \d+ observer-error systems", text), text


def test_the_readmes_python_snippet_runs(tmp_path, monkeypatch):
    text = (ROOT / "README.md").read_text()
    section = text.split("## From Python", 1)[1]
    code = section.split("```python\n", 1)[1].split("```", 1)[0]
    monkeypatch.chdir(tmp_path)
    scope: dict = {}
    exec(compile(code, "README.md (From Python)", "exec"), scope)
    assert scope["report"].ok and scope["report"].exact.proven
    assert scope["run"].checks[0].key == "sim.consensus" and scope["run"].checks[0].status.value == "ok"
    assert len(scope["figures"]) == 5 and (tmp_path / "gains.json").exists()  # with the string figure
