"""Coupling routes and objectives (decay rate, the feedback's rate, c: fastest) against false claims and hostile weights.

Each test demonstrates one defect found in review and is marked
``xfail(strict=True)``: it fails today for the reason given, and turns the suite red
(XPASS) once the defect is fixed, so that the marker is then removed.

Exact arithmetic is used where a float claim is judged: the closed-loop matrix
``A - BK`` is formed in rationals (``fractions.Fraction``) from the stored floats, and
whether ``A - BK + r I`` is Hurwitz is decided by the Lienard-Chipart (Routh-Hurwitz)
conditions on its exact characteristic polynomial (Faddeev-LeVerrier, exact), so no
verdict of these tests depends on the last bits of a float or on a BLAS kernel.
"""

from __future__ import annotations

import copy
from fractions import Fraction

import numpy as np
import yaml
from typer.testing import CliRunner

from cdr_design.certify.checks import check_document
from cdr_design.synthesis.enclosure import follower_enclosure
from cdr_design.synthesis.exact import feedback_rate_holds
from cdr_design.synthesis.feedback import _lqr, choose_feedback
from cdr_design.synthesis.graph import follower_block, laplacian
from cdr_design.pipeline import design
from cdr_design.spec import parse_spec
from conftest import load_config


# --------------------------------------------------------------- exact arithmetic


def _exact(mat) -> list[list[Fraction]]:
    return [[Fraction(float(x)) for x in row] for row in np.asarray(mat, dtype=float)]


def _closed_loop(A, B, K) -> list[list[Fraction]]:
    """``A - B K`` in exact rational arithmetic from the stored floats."""
    A, B, K = _exact(A), _exact(B), _exact(K)
    n, m = len(A), len(K)
    return [[A[i][j] - sum(B[i][k] * K[k][j] for k in range(m)) for j in range(n)] for i in range(n)]


def _charpoly(M: list[list[Fraction]]) -> list[Fraction]:
    """Exact ``det(sI - M) = s^n + a_1 s^(n-1) + ... + a_n``: ``[1, a_1, ..., a_n]`` (Faddeev-LeVerrier)."""
    n = len(M)
    coeffs = [Fraction(1)]
    Mk = [[Fraction(0)] * n for _ in range(n)]
    for k in range(1, n + 1):
        Mk = [[Mk[i][j] + (coeffs[-1] if i == j else 0) for j in range(n)] for i in range(n)]
        AM = [[sum(M[i][l] * Mk[l][j] for l in range(n)) for j in range(n)] for i in range(n)]
        coeffs.append(-sum(AM[i][i] for i in range(n)) / k)
        Mk = AM
    return coeffs


def _hurwitz_exact(M: list[list[Fraction]], shift: float) -> bool:
    """Exactly: every eigenvalue of ``M + shift I`` (4 x 4) has negative real part (Lienard-Chipart)."""
    s = Fraction(float(shift))
    a0, a1, a2, a3, a4 = _charpoly([[M[i][j] + (s if i == j else 0) for j in range(4)] for i in range(4)])
    return a1 > 0 and a3 > 0 and a4 > 0 and a1 * a2 * a3 > a3 * a3 * a0 + a1 * a1 * a4


def _exact_rate(M: list[list[Fraction]]) -> float:
    """``-abscissa(M)`` to within 1e-12 relative (bisection on the exact Hurwitz test)."""
    lo, hi = 0.0, 1000.0
    assert _hurwitz_exact(M, lo) and not _hurwitz_exact(M, hi)
    for _ in range(60):
        mid = (lo + hi) / 2.0
        lo, hi = (mid, hi) if _hurwitz_exact(M, mid) else (lo, mid)
    return lo


def test_exact_rate_helper_against_known_spectra():
    """The exact machinery itself: known spectra (a companion matrix with roots -1, -2, -3 +- 4i)."""
    # (s+1)(s+2)(s^2+6s+25) = s^4 + 9 s^3 + 45 s^2 + 87 s + 50
    comp = [[0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1], [-50, -87, -45, -9]]
    assert abs(_exact_rate(_exact(comp)) - 1.0) < 1e-9
    A = parse_spec(load_config("yf22")).system.A  # upper triangular in its first column: -0.284
    assert abs(_exact_rate(_exact(A)) - 0.284) < 1e-9


# ---------------------------------------------------------------- D1: feedback rate


def _fast_gains(system):
    """User gains K: LQR on A + beta I for fast rates, rounded to 6..9 significant digits
    (what a user types).  A - BK then has ||.||_1 ~ 1e7..1e8 and eigenvector condition ~1e10."""
    out = []
    for beta in (30.0, 35.0, 40.0, 45.0, 50.0):
        K = _lqr(system.A, system.B, beta)
        for digits in (6, 7, 8, 9):
            out.append(np.array([[float(f"{x:.{digits}g}") for x in K[0]]]))
    return out


# fixed:  certificates.decay.feedback_rate is 'proven' by rules.hurwitz (computed abscissa below 1e3 eps ||M||_1), a noise margin, not an enclosure (rules.hurwitz_margin says so): for an ill-conditioned A - BK the computed abscissa errs by ~0.5 while the margin is ~1e-5, so the verifier accepts rates that ar
def test_feedback_rate_rule_accepts_only_true_rates():
    system = parse_spec(load_config("yf22")).system
    false_accepts = []
    for K in _fast_gains(system):
        M = _closed_loop(system.A, system.B, K)
        true = _exact_rate(M)
        # The rates a forger (or the design) may store just above the true one: all false.
        for r in np.linspace(true, true * 1.01, 21)[1:]:
            if feedback_rate_holds(system.A, system.B, K, float(r)):  # what decay.feedback_rate demands
                false_accepts.append((K[0, 0], true, float(r)))
    assert not false_accepts, f"{len(false_accepts)} false feedback rates accepted, e.g. {false_accepts[:3]}"


# fixed:  the design itself stores a feedback_rate above the true -abscissa(A - BK) (rules.stored_feedback_rate trusts eigvals of an ill-conditioned matrix) and cdr-verify accepts it: e.g. K = LQR on A + 35 I rounded to 8 digits stores 64.615 while A - BK + 64.615 I has an eigenvalue with Re = +0.011 (exact 
def test_designed_feedback_rate_is_true():
    system = parse_spec(load_config("yf22")).system
    false = []
    for K in _fast_gains(system)[4:12]:  # LQR at 35 and 40: the ill-conditioned ones
        fb = choose_feedback(system.A, system.B, K)  # fb.rate is what a document stores
        true = _exact_rate(_closed_loop(system.A, system.B, K))
        if fb.rate >= true:
            false.append((fb.rate, true))
    assert not false, f"stored feedback rates above the exact rate: {false}"


# fixed:  a stabilising user K whose loop is ill-conditioned (LQR on A + 40 I, unrounded: exact rate 77.87) makes cdr-design refuse with 'the design did not pass its own certificate re-check' (decay.feedback_rate), even with no decay_rate: issue 6's feedback-rate record broke a spec that needs no rate. The s
def test_ill_conditioned_user_k_still_designs():
    system = parse_spec(load_config("yf22")).system
    failures = []
    for beta in (40.0, 45.0, 50.0):
        doc = load_config("yf22")
        doc["design"]["K"] = _lqr(system.A, system.B, beta).tolist()
        try:
            design(parse_spec(doc))
        except Exception as exc:  # noqa: BLE001 - the message is the evidence
            failures.append((beta, str(exc)[:160]))
    assert not failures, failures


# ----------------------------------------------------- D2: exit 3 with c: fastest


# fixed:  c: fastest on a graph with edge weights 1e9 and 1e-9: grid_threshold returns threshold = inf (the top of the grid is not Hurwitz) and routes.certify_coupling passes it to exact.fastest_c, which raises ValueError('need 0 < lo <= hi, got inf, ...'): cdr-design exits 3 (internal error). Should be a De
def test_fastest_with_wide_weights_is_not_an_internal_error(tmp_path):
    from cdr_design.cli.design import app

    doc = load_config("yf22")
    doc["graph"] = {"agents": 4, "edges": [[1, 2, 1e9], [2, 3, 1e-9], [3, 4, 1.0]]}
    doc["design"] = {"mode": "leader-follower", "leader": 1, "c": "fastest"}
    spec, out = tmp_path / "spec.yaml", tmp_path / "gains.json"
    spec.write_text(yaml.safe_dump(doc))
    result = CliRunner().invoke(app, [str(spec), "-o", str(out)])
    assert result.exception is None or isinstance(result.exception, SystemExit), repr(result.exception)
    assert result.exit_code == 1 and "design.c" in result.output and not out.exists()


# --------------------------------------------- D3: a dropped claim still verifies


# fixed:  design.coupling auto must 'try every route the graph allows ... and report all of them', but a cdr-gains/2 document whose exact claim is deleted (route set to spectral, decay.error_rate to the LMI rate) still VERIFIES: coupling.route only checks that route is the least conservative of the claims th
def test_auto_document_missing_the_exact_claim_fails(docs):
    doc = copy.deepcopy(docs["yf22"])
    section = doc["certificates"]["coupling"]
    assert section["requested"] == "auto" and "exact" in section["claims"]
    del section["claims"]["exact"]
    section["route"] = "spectral"
    decay = doc["certificates"]["decay"]
    rate = doc["certificates"]["observer"]["rate"]
    decay.update(error_rate=rate, error_route="spectral", rate=min(rate, decay["feedback_rate"]))
    failed = {c.key for c in check_document(doc, parse_spec(doc["spec"])).checks if c.failed}
    assert failed, "a document that omits a route auto certifies still verifies"


# --------------------------------------- D4: a singleton disc of radius 0 that misses


# fixed:  enclosure/spectrum._roundings counts 0 roundings for a follower row with one off-diagonal entry whose stored degree equals that entry, assuming 'no leader edge, or its weight absorbed, the safe side'. Safe for a lower bound (spectral route), NOT for a disc (exact route): agent 3 receives 1e9 from a
def test_singleton_disc_contains_the_exact_degree():
    doc = load_config("yf22")
    doc["graph"] = {"agents": 3, "edges": [[1, 2], [2, 3, 1e9], [1, 3, 1e-9]]}
    doc["design"] = {"mode": "leader-follower", "leader": 1}
    lbar, _ = follower_block(laplacian(parse_spec(doc).graph.adjacency()), 0)
    enc = follower_enclosure(lbar)
    exact = Fraction(1e9) + Fraction(1e-9)  # agent 3's in-degree, an eigenvalue of Lbar (triangular)
    inside = any(abs(Fraction(float(c.real)) - exact) <= Fraction(float(r)) and c.imag == 0
                 for c, r in zip(enc.centers, enc.radii))
    assert inside, f"discs {list(zip(enc.centers, enc.radii))} miss the exact eigenvalue {float(exact)!r} + 1e-9"
