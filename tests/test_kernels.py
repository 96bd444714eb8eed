"""A gains file designed under one OpenBLAS kernel verifies under another.

Results differ in their last bits between kernels (AVX-512 against Haswell's AVX2):
every shipped config is designed in a subprocess under one kernel and its
certificates re-checked (``cdr-verify --certificates-only``) in a subprocess under
the other, both ways.  ``OPENBLAS_VERBOSE=2`` makes OpenBLAS print the core it runs,
so each leg also asserts that the kernel it asked for is the one that ran.
The SkylakeX leg needs AVX-512 (``avx512f`` in /proc/cpuinfo); without it the
test is skipped (another kernel standing in could be Haswell itself, and then the
test would compare a kernel with itself); Haswell's kernel runs on every x86-64 machine.
"""

from __future__ import annotations

import json
import os
import platform
import re
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import CONFIGS, ROOT

#: Every shipped config, plus two that stress a kernel difference: an LQR gain on an
#: ill-conditioned Riccati equation (K differs between kernels by about 1e-12 relative)
#: and edge weights from 1e-6 to 1e6 (an error abscissa below its rounding bound).
CONFIG_PATHS = sorted(CONFIGS.glob("*.yaml")) + [ROOT / "tests" / "data" / "lqr_ill_conditioned.yaml",
                                                 ROOT / "tests" / "data" / "wide_weights_lf40.yaml"]

pytestmark = pytest.mark.skipif(platform.machine() not in ("x86_64", "AMD64"),
                                reason="OpenBLAS core types are x86-64 names")


def _has_avx512() -> bool:
    try:
        return bool(re.search(r"\bavx512f\b", Path("/proc/cpuinfo").read_text()))
    except OSError:
        return False


# Runs in the subprocess: every (spec, output) pair through the console script's
# Typer app, printing one JSON line of exit codes and outputs.
_DESIGN = """
import json, sys
from typer.testing import CliRunner
from cdr_design.cli.design import app
pairs = json.loads(sys.argv[1])
codes = [CliRunner().invoke(app, [spec, "-o", out, "--quiet"]) for spec, out in pairs]
print("RESULT " + json.dumps([[r.exit_code, r.output[-400:]] for r in codes]))
"""

_VERIFY = """
import json, sys
from typer.testing import CliRunner
from cdr_design.cli.verify import app
pairs = json.loads(sys.argv[1])
codes = [CliRunner().invoke(app, [out, "--spec", spec, "--certificates-only"]) for spec, out in pairs]
print("RESULT " + json.dumps([[r.exit_code, r.output[-400:]] for r in codes]))
"""


def _run(script: str, pairs, coretype: str | None) -> list:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + [p for p in [os.environ.get("PYTHONPATH")] if p])
    env["OPENBLAS_VERBOSE"] = "2"
    env.pop("OPENBLAS_CORETYPE", None)
    if coretype is not None:
        env["OPENBLAS_CORETYPE"] = coretype
    proc = subprocess.run([sys.executable, "-c", script, json.dumps(pairs)], env=env, cwd=ROOT,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    cores = set(re.findall(r"^Core: (\S+)", proc.stdout + proc.stderr, flags=re.M))
    if coretype is not None:
        assert cores == {coretype}, f"asked for {coretype}, OpenBLAS ran {cores}"
    line = next(l for l in proc.stdout.splitlines() if l.startswith("RESULT "))
    return json.loads(line[len("RESULT "):])


LEGS = [
    pytest.param("SkylakeX", "Haswell", id="skylakex-to-haswell"),
    pytest.param("Haswell", "SkylakeX", id="haswell-to-skylakex"),
]


@pytest.mark.parametrize("design_core, verify_core", LEGS)
def test_gains_designed_under_one_kernel_verify_under_the_other(tmp_path, design_core, verify_core):
    if "SkylakeX" in (design_core, verify_core) and not _has_avx512():
        pytest.skip("no AVX-512 here: the SkylakeX kernel cannot run, so there is no second kernel to compare")
    pairs = [[str(p), str(tmp_path / f"{p.stem}.json")] for p in CONFIG_PATHS]
    designed = _run(_DESIGN, pairs, design_core)
    for (spec, _), (code, output) in zip(pairs, designed):
        assert code == 0, f"cdr-design {spec} under {design_core}: exit {code}: {output}"
    verified = _run(_VERIFY, pairs, verify_core)
    for (spec, out), (code, output) in zip(pairs, verified):
        assert code == 0, f"cdr-verify {out} under {verify_core} (designed under {design_core}): exit {code}: {output}"
        assert "VERIFIED" in output
    assert len(pairs) == len(CONFIG_PATHS) == 10  # eight configs, the ill-conditioned LQR and the wide weights
