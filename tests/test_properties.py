"""Property-based tests: generated specs and gains files, valid and corrupted, through both CLIs.

Every property runs the console apps in-process (typer's CliRunner) and demands what
the README promises of any input whatsoever:

* the exit code is 0, 1 or 2; no exception escapes the command (``cdr-design`` and
  ``cdr-verify`` would turn one into exit 3, "internal error", which is always a bug);
  no traceback is printed;
* no output file unless the exit code is 0, an older output file is left untouched
  otherwise, and no temporary file is left behind;
* bad input (a string where a number belongs, an unknown or duplicate key, a
  non-finite or out-of-range number, a 1-D matrix, unreadable text) is exit 2 with a
  message that names the field;
* a file written by ``cdr-design`` verifies (``cdr-verify --certificates-only`` exits 0),
  and a gains file whose checked content was tampered with never does.

Examples are bounded and derandomised (the whole file runs in well under 25 s on the
project's 2-core machine when every property holds); strategies live in
``tests/strategies.py``.  Some of these properties fail on purpose until the
code is fixed: they are written as the properties should hold, not as the code is.
"""

from __future__ import annotations

import copy
import json
import math
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

import strategies as S
from cdr_design.cli.design import app as design_app
from cdr_design.cli.verify import app as verify_app
from cdr_design.gains.format import FORMAT, LEGACY_FORMAT

ROOT = Path(__file__).resolve().parents[1]
runner = CliRunner()

#: Bytes of the "older output file" that a failed run must leave untouched.
OLD = b'{"an older file": "must survive a failed run"}\n'


#: Shrinking a failing example can run thousands of designs (minutes); it is off unless
#: CDR_SHRINK=1, so a failing property still fails within the file's time budget.  Set it
#: to get the minimal example when fixing a failure.
SHRINK = os.environ.get("CDR_SHRINK") == "1"
PHASES = tuple(Phase) if SHRINK else (Phase.explicit, Phase.reuse, Phase.generate)


def budget(examples: int):
    """Bounded, reproducible settings; no example database (nothing written to the tree)."""
    return settings(max_examples=examples, deadline=None, derandomize=True, database=None,
                    phases=PHASES, report_multiple_bugs=True,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                           HealthCheck.filter_too_much])


@pytest.fixture(scope="module")
def base(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("properties")


def fresh(base: Path) -> Path:
    """A new empty folder per example (hypothesis does not mix with function-scoped tmp_path)."""
    return Path(tempfile.mkdtemp(dir=base))


def clean(result, prog: str) -> None:
    """The promises that hold for every run: exit 0/1/2, no escaped exception, no traceback."""
    exc = result.exception
    assert exc is None or isinstance(exc, SystemExit), (
        f"{prog}: uncaught {type(exc).__name__}: {exc!s:.300} (exit 3, internal error, "
        f"from the console script)")
    assert result.exit_code in (0, 1, 2), f"{prog}: exit {result.exit_code}: {result.output[-500:]}"
    assert "Traceback" not in result.output, result.output[-2000:]
    assert "internal error" not in result.output, result.output[-500:]


def no_leftovers(folder: Path) -> None:
    tmp = sorted(p.name for p in folder.glob(".*.tmp"))
    assert tmp == [], f"temporary files left behind: {tmp}"


def run_design(folder: Path, spec: str | bytes, preexisting: bool):
    """cdr-design on ``spec`` (text or bytes), output to folder/gains.json; checks output hygiene."""
    spec_path = folder / "spec.yaml"
    if isinstance(spec, bytes):
        spec_path.write_bytes(spec)
    else:
        spec_path.write_text(spec, encoding="utf-8")
    out = folder / "gains.json"
    if preexisting:
        out.write_bytes(OLD)
    result = runner.invoke(design_app, [str(spec_path), "-o", str(out), "-q"])
    clean(result, "cdr-design")
    if result.exit_code == 0:
        doc = json.loads(out.read_text(encoding="utf-8"))
        assert doc["format"] == FORMAT
    else:
        assert "cdr-design: error:" in result.output, result.output[-500:]
        if preexisting:
            assert out.read_bytes() == OLD, "a failed cdr-design changed the older output file"
        else:
            assert not out.exists(), f"cdr-design exited {result.exit_code} but wrote {out.name}"
    no_leftovers(folder)
    return result, out


def run_verify(folder: Path, gains: Path, certificates_only: bool = True, save: bool = False,
               preexisting: bool = False):
    args = [str(gains)]
    out = folder / "traj.npz"
    if certificates_only:
        args.append("--certificates-only")
    if save:
        args += ["--save", str(out)]
        if preexisting:
            out.write_bytes(OLD)
    result = runner.invoke(verify_app, args)
    clean(result, "cdr-verify")
    if save:
        if result.exit_code == 0 and not certificates_only:
            assert out.read_bytes()[:2] == b"PK"  # an .npz is a zip file
        elif result.exit_code == 1 and "(marked FAILED)" in result.output:
            # a failed verdict still writes what was asked for, marked as a failed run
            import numpy as np

            with np.load(out) as saved:
                assert str(saved["verdict"]).startswith("FAILED: sim.")
        elif preexisting:
            assert out.read_bytes() == OLD, "a failed cdr-verify changed the older --save file"
        else:
            assert not out.exists(), f"cdr-verify exited {result.exit_code} but wrote {out.name}"
    no_leftovers(folder)
    return result


def field_name(path: tuple) -> str:
    """The dotted field a message must name for a corruption at ``path`` (its first two keys)."""
    keys = [p for p in path[:2] if isinstance(p, str)]
    return ".".join(keys)


# ====================================================================== specs

#: One small, certified design per mode (and a leader-follower one with c, a K matrix and D).
BASE_SPECS = {
    "leaderless": {
        "name": "base-leaderless",
        "system": {"A": [[0.0, 1.0], [-1.5, 0.0]], "B": [[0.0], [1.0]],
                   "S": [[0.0, 0.0, 0.0], [0.0, 0.0, 3.0], [0.0, -3.0, 0.0]], "F": [[1.0, 1.0, 0.0]]},
        "graph": {"agents": ["a", "b", "c", "d"],
                  "edges": [["a", "b"], ["b", "c"], ["c", "d"], ["d", "a"], ["b", "d", 0.5]]},
        "design": {"mode": "leaderless", "K": "auto"},
        "simulation": {"horizon": 60.0, "samples": 61, "seed": 3, "tolerance": 0.01},
    },
    "adaptive": {
        "name": "base-adaptive",
        "system": {"A": [[-0.5, 1.0], [0.0, -1.0]], "B": [[0.0], [1.0]], "S": [[0.0, 2.0], [-2.0, 0.0]],
                   "F": [[1.0, 0.5]]},
        "graph": {"agents": 3, "edges": [[1, 2, 2.0], [2, 1, 2.0], [2, 3], [3, 2]]},
        "design": {"mode": "adaptive", "c0": 0.5},
        "simulation": {"horizon": 80.0, "samples": 41, "tolerance": 0.05},
    },
    "leader-follower": {
        "name": "base-lf",
        "system": {"A": [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, -2.0, -1.0]], "B": [[0.0], [0.0], [1.0]],
                   "S": [[0.0, 0.5], [-0.5, 0.0]], "F": [[1.0, -1.0]]},
        "graph": {"agents": ["L", "f1", "f2"], "edges": [["L", "f1"], ["f1", "f2", 1.5], ["f2", "f1"]]},
        "design": {"mode": "leader-follower", "leader": "L"},
        "simulation": {"horizon": 60.0, "samples": 61, "tolerance": 0.01},
    },
    "leader-follower-c": {
        "name": "base-lf-c",
        "system": {"A": [[-1.0, 0.5], [0.0, -2.0]], "B": [[1.0, 0.0], [0.0, 1.0]],
                   "S": [[0.0, 1.0], [-1.0, 0.0]], "D": [[1.0, 0.0], [0.5, 1.0]]},
        "graph": {"agents": 3, "adjacency": [[0, 0, 0], [1.0, 0, 0], [0.5, 2.0, 0]]},
        "design": {"mode": "leader-follower", "leader": 1, "K": [[0.5, 0.0], [0.0, 0.5]], "c": 20.0,
                   "recipe": "transpose"},
        "simulation": {"horizon": 40.0, "samples": 41, "tolerance": 0.01},
    },
    # cdr-gains/2's optional sections: the fastest search, a decay-rate target, a gain bound
    "leader-follower-fastest": {
        "name": "base-lf-fastest",
        "system": {"A": [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, -2.0, -1.0]], "B": [[0.0], [0.0], [1.0]],
                   "S": [[0.0, 0.5], [-0.5, 0.0]], "F": [[1.0, -1.0]]},
        "graph": {"agents": ["L", "f1", "f2"], "edges": [["L", "f1"], ["f1", "f2", 1.5], ["f2", "f1"]]},
        "design": {"mode": "leader-follower", "leader": "L", "c": "fastest", "decay_rate": 0.05,
                   "gain_bound": 100.0},
        "simulation": {"horizon": 60.0, "samples": 61, "tolerance": 0.01},
    },
}

#: What the verifier re-checks: tests/strategies.py's CHECKED (written for cdr-gains/1) and
#: the sections cdr-gains/2 added, every leaf of which is a claim (docs: coupling_checks.py).
CHECKED = S.CHECKED + (("certificates", "coupling"), ("certificates", "decay"), ("certificates", "gain"),
                       ("certificates", "observer", "decay_target"), ("certificates", "observer", "rate"))

#: Keys of ``certificates`` that the /2 schema lets be absent (Optional): a deletion there is
#: a well-formed document, judged on its claims (see test_a_deleted_key_...).
OPTIONAL_CERTIFICATES = {("certificates", "coupling", "claims", r) for r in ("lemma3", "spectral", "exact")} | {
    ("certificates", "coupling", "fastest")}

#: Numbers of a /2 document that are exact copies (compared with ==): a nudge never verifies.
COPIED = {("gains", "F"), ("gains", "c0"), ("certificates", "observer", "decay_target"),
          ("certificates", "decay", "error_rate"), ("certificates", "decay", "rate"),
          ("certificates", "coupling", "claims", "lemma3", "c_min"),
          ("certificates", "coupling", "claims", "exact", "rate"),
          ("certificates", "coupling", "fastest", "rate"), ("certificates", "gain", "bound")}


def checked(path: tuple) -> bool:
    return any(path[:len(c)] == c for c in CHECKED)


def copied(path: tuple) -> bool:
    return any(path[:len(c)] == c for c in COPIED)




@given(doc=S.specs(), preexisting=st.booleans())
@budget(30)
def test_a_well_formed_spec_designs_or_fails_cleanly_and_its_design_verifies(base, doc, preexisting):
    """A well-formed spec is never bad input (exit 0 or 1); a design it yields verifies.

    With --certificates-only the verdict must be 0 (the design and the verifier share
    one judge); the full run (a simulation of at most 6 agents, 300 samples, 60 s) may
    say 1 (consensus not reached within the horizon) but must not crash, and --save
    obeys the output rules.
    """
    folder = fresh(base)
    result, out = run_design(folder, S.dump_yaml(doc), preexisting)
    assert result.exit_code in (0, 1), f"a well-formed spec was refused as bad input: {result.output}"
    if result.exit_code != 0:
        return
    ver = run_verify(folder, out, certificates_only=True)
    assert ver.exit_code == 0, f"a file written by cdr-design does not verify:\n{ver.output}"
    assert "VERIFIED" in ver.output
    full = run_verify(folder, out, certificates_only=False, save=True, preexisting=preexisting)
    assert full.exit_code in (0, 1), full.output[-1000:]


@given(case=S.corrupted_specs(), preexisting=st.booleans())
@budget(45)
def test_a_corrupted_spec_is_refused_cleanly(base, gains_docs, case, preexisting):
    """Wrong types, negative, huge and non-finite numbers, unknown and duplicate keys,
    1-D matrices, truncated text, random bytes: never a crash, never a stray file; bad
    input is exit 2.  The same file given to ``cdr-verify --spec`` obeys the same rules."""
    text, must_refuse, what = case
    folder = fresh(base)
    result, _ = run_design(folder, text, preexisting)
    if must_refuse:
        assert result.exit_code == 2, f"{what}: expected exit 2 (bad input), got {result.exit_code}: " \
                                      f"{result.output[-600:]}"
    gains = folder / "base.json"
    gains.write_text(dump(gains_docs["leaderless"]), encoding="utf-8")
    check = runner.invoke(verify_app, [str(gains), "--spec", str(folder / "spec.yaml"), "--certificates-only"])
    clean(check, "cdr-verify --spec")
    if must_refuse:
        assert check.exit_code == 2, f"{what}: cdr-verify --spec gives exit {check.exit_code}"
    else:
        assert check.exit_code in (1, 2), f"{what}: a corrupted copy is not the leaderless base problem"


@given(doc=S.specs(), data=st.data())
@budget(30)
def test_a_bad_field_is_named_in_the_message(base, doc, data):
    """Exit 2 for a wrong-typed matrix entry, gain or setting, and the message names it."""
    all_paths = [p for p in S.paths(doc) if S.kind_of(doc, p) in {"entry", "weight", "c", "c0", "horizon",
                                                                  "tolerance", "samples", "seed"}]
    if not all_paths:
        return
    path = data.draw(st.sampled_from(all_paths), label="path")
    value = data.draw(st.sampled_from([True, "1.0", [1.0], {"x": 1}, math.nan]), label="value")
    S.put(doc, path, value)
    folder = fresh(base)
    result, _ = run_design(folder, S.dump_yaml(doc), preexisting=False)
    assert result.exit_code == 2, result.output[-600:]
    assert field_name(path) in result.output, f"message does not name {field_name(path)}: {result.output}"


@given(name=st.sampled_from(sorted(BASE_SPECS)), samples=st.sampled_from([10**8, 10**9, 10**12, 10**400]))
@budget(6)
def test_a_huge_sample_count_is_refused(base, name, samples):
    """simulation.samples = 10**9 asks cdr-verify for 8 GB per time series: bad input (exit 2)."""
    doc = copy.deepcopy(BASE_SPECS[name])
    doc["simulation"]["samples"] = samples
    folder = fresh(base)
    result, _ = run_design(folder, S.dump_yaml(doc), preexisting=True)
    assert result.exit_code == 2, f"{name}: samples = {samples!r:.20} accepted: exit {result.exit_code}"
    assert "simulation.samples" in result.output


def test_huge_agent_count_is_refused_without_exhausting_memory(tmp_path):
    """graph.agents: 10**9 must be refused as bad input, not built (10**9 names).

    Run as the console script in a subprocess limited to 1 GiB of address space (so a
    failure is a MemoryError there, not an exhausted shared machine) and 60 s."""
    spec = {"name": "many", "system": {"A": [[-1.0]], "B": [[1.0]], "S": [[0.0]], "F": [[1.0]]},
            "graph": {"agents": 10**9, "edges": [[1, 2]]}, "design": {"mode": "leader-follower"}}
    path = tmp_path / "spec.yaml"
    path.write_text(yaml.safe_dump(spec))
    code = ("import resource, sys; resource.setrlimit(resource.RLIMIT_AS, (1 << 30, 1 << 30)); "
            "from cdr_design.cli.design import main; "
            f"sys.argv = ['cdr-design', {str(path)!r}, '-o', {str(tmp_path / 'g.json')!r}]; main()")
    env = dict(os.environ, PYTHONPATH=str(ROOT), OPENBLAS_NUM_THREADS="1")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, env=env)
    assert proc.returncode == 2, f"exit {proc.returncode}: {proc.stderr[-400:]}"
    assert "graph.agents" in proc.stderr
    assert not (tmp_path / "g.json").exists()


# ================================================================= gains files

class Bases(dict):
    """{name: parsed gains.json}, shown briefly in hypothesis' failure reports."""

    def __repr__(self) -> str:
        return f"<the base gains files {', '.join(self)}>"


@pytest.fixture(scope="module")
def gains_docs(base) -> Bases:
    """Each base spec designed by cdr-design: {name: parsed gains.json}."""
    out = Bases()
    for name, spec in BASE_SPECS.items():
        folder = fresh(base)
        result, path = run_design(folder, S.dump_yaml(spec), preexisting=False)
        assert result.exit_code == 0, result.output
        out[name] = json.loads(path.read_text(encoding="utf-8"))
    return out


def verify_text(base: Path, text: str | bytes, **kw):
    folder = fresh(base)
    path = folder / "gains.json"
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text, encoding="utf-8")
    return run_verify(folder, path, **kw)


def dump(doc) -> str:
    return json.dumps(doc, indent=1, ensure_ascii=False) + "\n"


def pick_base(data, gains_docs) -> tuple[str, dict]:
    name = data.draw(st.sampled_from(sorted(gains_docs)), label="base")
    return name, copy.deepcopy(gains_docs[name])


def test_every_base_design_verifies(base, gains_docs):
    """The starting points of the tampering properties are honest files: they verify."""
    for name, doc in gains_docs.items():
        result = verify_text(base, dump(doc))
        assert result.exit_code == 0, f"{name}:\n{result.output}"
        full = verify_text(base, dump(doc), certificates_only=False, save=True)
        assert full.exit_code == 0, f"{name}:\n{full.output[-1500:]}"


@given(data=st.data())
@budget(60)
def test_a_checked_leaf_of_another_type_never_verifies(base, gains_docs, data):
    """A leaf the verifier re-checks (gains, the README's certificates, the embedded spec,
    format, mode, the spec hash), given another type -- a number's string, a bool, null,
    a list, a dict, a 400-digit integer, 1e300 -- is exit 1 or 2, never VERIFIED."""
    name, doc = pick_base(data, gains_docs)
    path = data.draw(st.sampled_from([p for p in S.leaves(doc) if checked(p)]), label="path")
    options = S.other_type(S.get(doc, path))
    if len(path) == 3 and path[0] == "spec" and path not in REQUIRED_SPEC:
        options = [v for v in options if v is not None]  # null = absent: may be the same problem
    value = data.draw(st.sampled_from(options), label="value")
    S.put(doc, path, value)
    result = verify_text(base, dump(doc))
    assert result.exit_code in (1, 2), f"{name}: {path} = {value!r:.60} gives exit {result.exit_code}"


#: Keys of the embedded spec that may not be null or missing.
REQUIRED_SPEC = {("spec", k) for k in ("name", "system", "graph", "design")} | {
    ("spec", "system", "A"), ("spec", "system", "B"), ("spec", "system", "S"),
    ("spec", "graph", "agents"), ("spec", "design", "mode")}


@given(data=st.data())
@budget(30)
def test_a_stored_certificate_of_another_type_never_verifies(base, gains_docs, data):
    """The rest of ``certificates`` (the error-dynamics abscissa, its 'exact' flag, the
    methods): a certificate that is not even of its own type is not a certificate."""
    name, doc = pick_base(data, gains_docs)
    options = [p for p in S.leaves(doc) if p[0] == "certificates" and not checked(p)]
    path = data.draw(st.sampled_from(options), label="path")
    value = data.draw(st.sampled_from(S.other_type(S.get(doc, path))), label="value")
    S.put(doc, path, value)
    result = verify_text(base, dump(doc))
    assert result.exit_code in (1, 2), f"{name}: {path} = {value!r:.60} gives exit {result.exit_code}"


@given(data=st.data(), certificates_only=st.booleans(), preexisting=st.booleans())
@budget(40)
def test_any_leaf_of_another_type_is_handled_cleanly(base, gains_docs, data, certificates_only, preexisting):
    """Anywhere in the file (margins, notes, provenance too): exit 0/1/2, no crash, and
    --save writes only on exit 0.  The simulation runs only when the embedded spec is intact."""
    name, doc = pick_base(data, gains_docs)
    path = data.draw(st.sampled_from(S.leaves(doc)), label="path")
    value = data.draw(st.sampled_from(S.other_type(S.get(doc, path))), label="value")
    S.put(doc, path, value)
    full = not certificates_only and path[0] != "spec"
    verify_text(base, dump(doc), certificates_only=not full, save=full, preexisting=preexisting)


@given(data=st.data())
@budget(40)
def test_a_deleted_key_is_handled_and_a_checked_one_never_verifies(base, gains_docs, data):
    """Without a checked key (or a required key of the embedded spec, or a whole top-level
    section) the file never verifies; any other deletion is handled cleanly.  (An optional
    key of the embedded spec may be deleted: absent is its default, perhaps the same problem.)"""
    name, doc = pick_base(data, gains_docs)
    options = [p for p in S.paths(doc) if isinstance(S.get(doc, p[:-1]), dict)]
    path = data.draw(st.sampled_from(options), label="path")
    del S.get(doc, path[:-1])[path[-1]]
    result = verify_text(base, dump(doc))
    if path in OPTIONAL_CERTIFICATES:
        # an optional claim that the route does not rest on may be dropped (a weaker, true
        # document: see test_certificate's strict xfail on auto's claims); the route's claim,
        # or the fastest search when design.c is 'fastest', may not
        coupling = gains_docs[name]["certificates"]["coupling"]
        if path[-1] in (coupling["route"], "fastest"):
            assert result.exit_code in (1, 2), f"{name}: without {path} the file gives exit {result.exit_code}"
    elif (checked(path) and path[0] != "spec") or path in REQUIRED_SPEC or len(path) == 1:
        assert result.exit_code in (1, 2), f"{name}: without {path} the file gives exit {result.exit_code}"


@given(data=st.data())
@budget(30)
def test_an_unknown_key_in_the_embedded_spec_is_bad_input(base, gains_docs, data):
    """The embedded spec obeys the spec's rules: an unknown key is exit 2."""
    name, doc = pick_base(data, gains_docs)
    where = data.draw(st.sampled_from([("spec",)] + [p for p in S.paths(doc) if p[0] == "spec"
                                                     and isinstance(S.get(doc, p), dict)]), label="where")
    S.get(doc, where)["unexpected"] = data.draw(st.sampled_from([1, "x", None, [1]]), label="value")
    result = verify_text(base, dump(doc))
    assert result.exit_code == 2, f"{name}: unknown key in {where}: exit {result.exit_code}"


@given(data=st.data())
@budget(30)
def test_an_unknown_key_elsewhere_is_handled_cleanly(base, gains_docs, data):
    name, doc = pick_base(data, gains_docs)
    where = data.draw(st.sampled_from([()] + [p for p in S.paths(doc) if p[0] != "spec"
                                              and isinstance(S.get(doc, p), dict)]), label="where")
    S.get(doc, where)[data.draw(st.sampled_from(["extra", "Q2", "c"]), label="key")] = [1, {"a": None}]
    verify_text(base, dump(doc))


@given(data=st.data(), depth=st.sampled_from([40, 1_000, 100_000]))
@budget(20)
def test_deep_nesting_is_bad_input_not_a_crash(base, gains_docs, data, depth):
    """A checked leaf replaced by [[[...1.0...]]] nested ``depth`` deep: exit 1 or 2."""
    name, doc = pick_base(data, gains_docs)
    path = data.draw(st.sampled_from([p for p in S.leaves(doc) if checked(p)]), label="path")
    S.put(doc, path, S.deep(depth))
    sys_limit = sys.getrecursionlimit()
    text = dump_nested(doc)
    assert sys.getrecursionlimit() == sys_limit
    result = verify_text(base, text)
    assert result.exit_code in (1, 2), f"{name}: {path} nested {depth} deep: exit {result.exit_code}"


def dump_nested(doc) -> str:
    """JSON text of a document that may hold a list nested deeper than json.dumps recurses."""
    marker = "\u0000NEST\u0000"
    found = []

    def strip(node):
        if isinstance(node, list) and len(node) == 1 and isinstance(node[0], list):
            depth, inner = 0, node
            while isinstance(inner, list) and len(inner) == 1 and isinstance(inner[0], list):
                inner, depth = inner[0], depth + 1
            if depth > 20:
                found.append((depth, inner))
                return marker
        if isinstance(node, dict):
            return {k: strip(v) for k, v in node.items()}
        if isinstance(node, list):
            return [strip(v) for v in node]
        return node

    text = json.dumps(strip(doc), indent=1, ensure_ascii=False) + "\n"
    for depth, inner in found:
        text = text.replace(json.dumps(marker), "[" * depth + json.dumps(inner) + "]" * depth, 1)
    return text


@given(data=st.data(), first=st.booleans())
@budget(30)
def test_a_duplicate_key_in_the_json_is_bad_input(base, gains_docs, data, first):
    """Two values for one key: which one was audited?  Refused (exit 2), as in the YAML spec."""
    name, doc = pick_base(data, gains_docs)
    maps = [()] + [p for p in S.paths(doc) if isinstance(S.get(doc, p), dict) and S.get(doc, p)]
    where = data.draw(st.sampled_from(maps), label="where")
    key = data.draw(st.sampled_from(sorted(S.get(doc, where))), label="key")
    original = S.get(doc, where)[key]
    other = data.draw(st.sampled_from([v for v in S.other_type(original) if v != 10**400] or [0]), label="other")
    text = S.dumps_with_duplicate(doc, where, key, other, first)
    result = verify_text(base, text)
    assert result.exit_code == 2, f"{name}: key {key!r} of {where} given twice: exit {result.exit_code}"


@given(data=st.data())
@budget(40)
def test_truncated_json_is_bad_input(base, gains_docs, data):
    name, doc = pick_base(data, gains_docs)
    text = dump(doc)
    cut = data.draw(st.integers(0, len(text.rstrip()) - 1), label="cut")
    result = verify_text(base, text[:cut])
    assert result.exit_code == 2, f"{name}: truncated at {cut}: exit {result.exit_code}"


@given(data=st.data(), junk=st.binary(max_size=300))
@budget(30)
def test_random_bytes_are_bad_input(base, gains_docs, data, junk):
    result = verify_text(base, junk)
    assert result.exit_code == 2, f"{junk[:40]!r}: exit {result.exit_code}"


@given(data=st.data(), fmt=st.sampled_from(["cdr-gains/3", "cdr-gains/0", "CDR-GAINS/1", "cdr-gains/1 ",
                                            "", "cdr-gains", "cdr-gains/1.0", "cdr-gains/2 ", LEGACY_FORMAT]))
@budget(12)
def test_a_changed_format_string_is_bad_input(base, gains_docs, data, fmt):
    name, doc = pick_base(data, gains_docs)
    doc["format"] = fmt
    result = verify_text(base, dump(doc))
    assert result.exit_code == 2, f"{name}: format {fmt!r}: exit {result.exit_code}"


@given(data=st.data(), rel=st.sampled_from([1e-15, -1e-12, 1e-9, -1e-6, 1e-3]),
       certificates_only=st.booleans())
@budget(40)
def test_a_slightly_perturbed_number_is_handled_and_copied_ones_never_verify(base, gains_docs, data, rel,
                                                                             certificates_only):
    """Any float nudged: exit 0/1/2 and no crash.  A nudged number of the embedded spec
    (its hash changes), or one that is an exact copy (COPIED: gains.F of the spec, gains.c0 =
    design.c0, and /2's decay target, decay rates, lemma3 c_min, exact and fastest rates and
    gain bound, each compared with ==) never verifies."""
    name, doc = pick_base(data, gains_docs)
    floats = [p for p in S.leaves(doc) if type(S.get(doc, p)) is float and math.isfinite(S.get(doc, p))]
    path = data.draw(st.sampled_from(floats), label="path")
    S.put(doc, path, S.perturb(S.get(doc, path), rel))
    full = not certificates_only and path[0] != "spec"
    result = verify_text(base, dump(doc), certificates_only=not full, save=full, preexisting=True)
    if path[0] == "spec" or copied(path):
        assert result.exit_code in (1, 2), f"{name}: {path} x (1 {rel:+g}) gives exit {result.exit_code}"


# ============================================== every cdr-gains/2 key, deterministically

def _release2_leaves(doc) -> list[tuple]:
    """The leaves of the sections and keys that cdr-gains/2 added (each is a claim)."""
    new = CHECKED[len(S.CHECKED):]
    return [p for p in S.leaves(doc) if any(p[:len(c)] == c for c in new)]


def _verdict(doc, folder: Path) -> str:
    """'refused' (exit 2), 'failed' (exit 1) or 'verified', by the verifier on the file."""
    from cdr_design.certify.verify import check_gains
    from cdr_design.errors import SpecError

    path = folder / "gains.json"
    path.write_text(dump(doc), encoding="utf-8")
    try:
        return "verified" if check_gains(path).ok else "failed"
    except SpecError:
        return "refused"


def test_every_release2_key_is_covered_by_the_tampering_rules(gains_docs, tmp_path):
    """The random properties above draw from every leaf; this sweep makes sure that each leaf
    cdr-gains/2 added (coupling, decay, gain, observer.decay_target and .rate) is tried by
    their rules on every base: another type never verifies (exit 1 or 2), a deletion never verifies (but for
    an optional claim the route does not rest on), and a nudged exact copy fails."""
    escaped = []
    tried = 0
    for name, honest in gains_docs.items():
        leaves = _release2_leaves(honest)
        assert (name == "adaptive") or any(p[:2] == ("certificates", "coupling") for p in leaves), name
        for path in leaves:
            value = S.get(honest, path)
            for other in (json.dumps(value) if not isinstance(value, str) else True, None, [value]):
                if other is None and value is None:
                    continue
                doc = copy.deepcopy(honest)
                S.put(doc, path, other)
                tried += 1
                if _verdict(doc, tmp_path) == "verified":
                    escaped.append((name, path, "type", other))
            if type(value) is float and copied(path):
                for rel in (1e-15, -1e-9):
                    doc = copy.deepcopy(honest)
                    S.put(doc, path, S.perturb(value, rel))
                    tried += 1
                    if _verdict(doc, tmp_path) == "verified":
                        escaped.append((name, path, "nudge", rel))
        keys = {p[:k] for p in leaves for k in range(3, len(p) + 1)
                if isinstance(S.get(honest, p[:k - 1]), dict)}
        for path in sorted(keys, key=str):
            coupling = honest["certificates"].get("coupling", {})
            if path in OPTIONAL_CERTIFICATES and path[-1] not in (coupling.get("route"), "fastest"):
                continue
            doc = copy.deepcopy(honest)
            del S.get(doc, path[:-1])[path[-1]]
            tried += 1
            if _verdict(doc, tmp_path) == "verified":
                escaped.append((name, path, "deleted", None))
    assert tried > 200 and escaped == []
