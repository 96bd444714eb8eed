"""cdr_design.rules: every rule at its bound and just past it (the verdict flips), and the
issue's per-edge symmetry cases through the design, the verifier and the simulator.

Tightness tests move a margin by a small relative amount (1 %, or one unit in the last
place where the rule counts ulps) on inputs whose judged number is computed exactly or
to a few ulps, far inside that 1 %, so they do not depend on the BLAS kernel.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.sparse as sp
import yaml

from cdr_design import rules
from cdr_design.synthesis.assumptions import assumption2, assumption5
from cdr_design.synthesis.observer import augmented
from cdr_design.errors import AssumptionError, SpecError
from cdr_design.rules import EPS, SQRT_EPS
from conftest import CONFIGS

pytestmark = pytest.mark.numerics

BELOW, ABOVE = 0.99, 1.01  # a margin moved by 1 % either side of the bound


# ------------------------------------------------------------ definiteness


@pytest.mark.parametrize("factor, holds", [(ABOVE, True), (BELOW, False)])
def test_positive_definite_flips_at_its_rounding_bound(factor, holds):
    # diag(t, 1): eigvalsh of a diagonal matrix is exact; the bound is 16 n eps ||M||_F
    bound = 16 * 2 * EPS * math.hypot(1.0, 0.0)
    t = factor * bound
    v = rules.positive_definite(np.diag([t, 1.0]))
    assert v.holds is holds
    assert v.value == t and v.bound == pytest.approx(bound, rel=1e-12)
    assert (v.margin > 0) is holds


@pytest.mark.parametrize("factor, holds", [(ABOVE, True), (BELOW, False)])
def test_negative_definite_flips_at_its_rounding_bound(factor, holds):
    bound = 16 * 2 * EPS
    v = rules.negative_definite(np.diag([-factor * bound, -1.0]))
    assert v.holds is holds and (v.margin > 0) is holds


def test_definiteness_bound_is_relative_to_the_whole_matrix():
    # the same matrix times 2^40: the verdict and the relative margin do not change
    M = np.diag([ABOVE * 32 * EPS, 1.0])
    a, b = rules.positive_definite(M), rules.positive_definite(M * 2.0**40)
    assert a.holds and b.holds
    assert b.margin / 2.0**40 == pytest.approx(a.margin, rel=1e-9)


# ------------------------------------------------------------------ Hurwitz


def _rotated(diag_values, seed=0):
    """``V diag V^-1`` with a well-conditioned V: eigenvalues known, entries dense."""
    rng = np.random.default_rng(seed)
    V = np.eye(len(diag_values)) + 0.1 * rng.standard_normal((len(diag_values),) * 2)
    return V @ np.diag(diag_values) @ np.linalg.inv(V)


@pytest.mark.parametrize("factor, holds", [(ABOVE, True), (BELOW, False)])
def test_hurwitz_flips_at_its_margin(factor, holds):
    M = np.diag([-1.0, 0.0])
    margin = rules.hurwitz_margin(M)
    assert margin == 1e3 * EPS  # ||M||_1 = 1
    M[1, 1] = -factor * margin
    v = rules.hurwitz(M)
    assert v.holds is holds and (v.margin > 0) is holds


@pytest.mark.parametrize("scale", [1e3, 2.0**20])
@pytest.mark.parametrize("factor", [ABOVE * 1.2, BELOW / 1.2])
def test_hurwitz_verdict_does_not_flip_when_the_matrix_is_scaled(scale, factor):
    # A - B K with A, B scaled by 1e3 (K fixed) is (A - B K) x 1e3: the margin is
    # relative to ||M||_1, so the verdict near the bound is the same at both scales.
    base = _rotated([-3.0, -1.0, 0.0])
    target = -factor * rules.hurwitz_margin(base)
    M = _rotated([-3.0, -1.0, target])
    assert rules.hurwitz(M).holds == rules.hurwitz(scale * M).holds == (factor > 1)


def test_abscissa_rounding_scales_with_the_matrices():
    A_H, H = augmented(np.array([[-1.0, 2.0], [0.0, -3.0]]), np.array([[1.0], [0.5]]), np.array([[0.0]]))
    G = np.array([[1.0, 0.0], [0.0, 2.0], [0.5, 0.5]])
    lam = np.array([0.5, 1.0 + 1.0j])
    one = rules.abscissa_rounding(A_H, G, H, 10.0, lam)
    assert one == pytest.approx(1e3 * EPS * (np.linalg.norm(A_H, 1) + 10 * abs(lam).max() * np.linalg.norm(G @ H, 1)))
    assert rules.abscissa_rounding(1e3 * A_H, 1e3 * G, H, 10.0, lam) == pytest.approx(1e3 * one, rel=1e-12)


# --------------------------------------------------------- per-edge symmetry


def _pair(a_ij, a_ji, extra=None):
    adj = np.zeros((6, 6))
    adj[1, 4], adj[4, 1] = a_ij, a_ji
    for (i, j), w in (extra or {}).items():
        adj[i, j] = w
    return sp.csr_array(adj)


@pytest.mark.parametrize("ulps, symmetric", [(rules.EDGE_SYMMETRY_ULPS, True), (rules.EDGE_SYMMETRY_ULPS + 1, False)])
def test_edge_symmetry_flips_after_four_ulps(ulps, symmetric):
    # spacing of floats in [1, 2) is eps: 1 + k eps is exact, relative gap k eps / (1 + k eps)
    found = rules.edge_asymmetry(_pair(1.0, 1.0 + ulps * EPS))
    assert (found is None) is symmetric
    if found is not None:
        assert found.relative_gap == pytest.approx(ulps * EPS, rel=1e-12)
        assert found.bound == rules.EDGE_SYMMETRY_ULPS * EPS


def test_one_way_edge_beside_a_huge_chord_is_directed():
    # [2, 5, 1e-4] one way, next to a 1e9 chord both ways: relative to the largest
    # weight it would look symmetric (1e-4 / 1e9 = 1e-13); per edge it is one-way.
    adj = _pair(1e-4, 0.0, {(0, 3): 1e9, (3, 0): 1e9})
    found = rules.edge_asymmetry(adj)
    assert found is not None and (found.i, found.j) == (1, 4)
    assert found.a_ij == 1e-4 and found.a_ji == 0.0 and found.relative_gap == 1.0


def test_small_asymmetry_on_a_unit_edge_is_directed():
    found = rules.edge_asymmetry(_pair(1.0, 1.001))
    assert found is not None and found.relative_gap == pytest.approx(1e-3 / 1.001, rel=1e-9)


def test_edge_asymmetry_judges_each_edge_against_its_own_weights():
    # the same relative gap on a tiny and on a huge edge gives the same verdict
    for w in (1e-9, 1.0, 1e9):
        assert rules.edge_asymmetry(_pair(w, w * (1 + 2 * EPS))) is None
        assert rules.edge_asymmetry(_pair(w, w * (1 + 1e-12))) is not None


def _adaptive_doc(edges):
    doc = yaml.safe_load((CONFIGS / "yf22_adaptive.yaml").read_text())
    doc["graph"]["edges"] = doc["graph"]["edges"] + edges
    return doc


def _design(doc):
    from cdr_design.pipeline import design
    from cdr_design.spec import parse_spec

    return design(parse_spec(doc))


def test_design_refuses_one_way_edge_beside_a_1e9_chord():
    doc = _adaptive_doc([[2, 5, 1e-4], [3, 6, 1e9], [6, 3, 1e9]])
    with pytest.raises(AssumptionError, match=r"Assumption 5 fails.*agent 5 receives from agent 2 with a = 0\.0001"
                                              r".*not at all"):
        _design(doc)


def test_design_refuses_1e_3_asymmetry_on_a_unit_edge():
    doc = _adaptive_doc([[2, 5, 1.0], [5, 2, 1.001]])
    with pytest.raises(AssumptionError, match="Assumption 5 fails"):
        _design(doc)


def _tiny_asymmetry_spec(rel):
    """yf22_adaptive with the edge 1 -> 2 given weight 1 + rel one way (1 the other)."""
    from cdr_design.spec import parse_spec

    doc = yaml.safe_load((CONFIGS / "yf22_adaptive.yaml").read_text())
    edges = [list(e) for e in doc["graph"]["edges"]]
    edges[edges.index([1, 2])] = [1, 2, 1.0 + rel]
    doc["graph"]["edges"] = edges
    return parse_spec(doc)


def _simulate_spec(spec, gains_doc):
    from cdr_design.simulation.initial import initial_states
    from cdr_design.simulation.simulator import simulate

    g = gains_doc["gains"]
    x0, w0 = initial_states(spec)
    return simulate(mode="adaptive", A=spec.system.A, B=spec.system.B, S=spec.system.S, F=np.array(g["F"]),
                    adjacency=spec.graph.adjacency(), K=np.array(g["K"]), G_x=np.array(g["G_x"]),
                    G_w=np.array(g["G_w"]), c=None, c0=g["c0"], leader=None, x0=x0, w0=w0,
                    horizon=1.0, samples=3, D=spec.system.D)


def test_relative_asymmetry_of_1e_14_is_judged_alike_by_design_verifier_and_simulator(config_designs):
    from cdr_design.certify.checks import check_document

    honest = config_designs["yf22_adaptive"].document()
    spec = _tiny_asymmetry_spec(1e-14)  # 1e-14 is about 45 eps: beyond the 4-ulp rule
    worst = rules.edge_asymmetry(spec.graph.adjacency())
    assert worst is not None and worst.relative_gap == pytest.approx(1e-14, rel=1e-2)
    with pytest.raises(AssumptionError, match="Assumption 5 fails"):
        _design(spec.normalised())
    report = check_document(honest, spec)
    failed = {c.key for c in report.failed}
    assert "assumption:5" in failed
    with pytest.raises(SpecError, match=r"^adjacency: the adaptive design needs an undirected") as err:
        _simulate_spec(spec, honest)
    assert err.value.field == "adjacency" and err.value.exit_code == 2
    # within the rule (2 ulps): all three accept it
    ok = _tiny_asymmetry_spec(2 * EPS)
    assert rules.edge_asymmetry(ok.graph.adjacency()) is None
    assert assumption5(ok.graph.adjacency(), ok.graph.agents).holds
    assert "assumption:5" not in {c.key for c in check_document(honest, ok).failed}
    sim = _simulate_spec(ok, honest)
    assert np.all(np.isfinite(sim.x))


def test_cdr_design_exits_1_not_3_on_a_tiny_asymmetry(tmp_path):
    from typer.testing import CliRunner

    from cdr_design.cli.design import app

    doc = yaml.safe_load((CONFIGS / "yf22_adaptive.yaml").read_text())
    edges = [list(e) for e in doc["graph"]["edges"]]
    edges[edges.index([1, 2])] = [1, 2, 1.0 + 1e-14]
    doc["graph"]["edges"] = edges
    path = tmp_path / "spec.yaml"
    path.write_text(yaml.safe_dump(doc))
    out = tmp_path / "gains.json"
    result = CliRunner().invoke(app, [str(path), "-o", str(out)])
    assert result.exit_code == 1, result.output
    assert "Assumption 5 fails" in result.output and not out.exists()


# ------------------------------------------------------------------ D = B F


@pytest.mark.parametrize("factor, holds", [(BELOW, True), (ABOVE, False)])
@pytest.mark.parametrize("scale", [1.0, 1e6])
def test_matched_residual_flips_at_its_bound_at_any_scale(factor, holds, scale):
    r = factor * rules.MATCHED_RTOL
    B = scale * np.array([[1.0], [0.0]])
    D = scale * np.array([[1.0], [r]])
    v = rules.matched_residual(B, np.array([[1.0]]), D)
    assert v.holds is holds
    assert v.value == pytest.approx(r / math.hypot(1.0, r), rel=1e-9)


def test_no_disturbance_is_matched():
    assert rules.matched_residual(np.ones((2, 1)), np.zeros((1, 1)), np.zeros((2, 1))).holds


# ------------------------------------------------------------- observability


def _nearly_unobservable(eps_c):
    # S = diag(0, 1), C = [1, eps_c]: the mode at 1 is seen only through eps_c.  At
    # lambda = 1 the stacked matrix is [[1, 0], [0, 0], [1, eps_c] / r], r = |C|; its
    # Gram matrix has determinant eps_c^2 / r^2 and trace 2 + O(eps_c^2), so the least
    # singular value is eps_c / (r sqrt 2) up to a relative O(eps_c^2).
    return np.diag([0.0, 1.0]), np.array([[1.0, eps_c]])


@pytest.mark.parametrize("factor, holds", [(ABOVE, True), (BELOW, False)])
def test_pbh_margin_flips_at_structure_rtol(factor, holds):
    S, C = _nearly_unobservable(factor * math.sqrt(2) * rules.STRUCTURE_RTOL)
    v = rules.pbh_margin(S, C)
    assert v.holds is holds
    assert v.value == pytest.approx(factor * rules.STRUCTURE_RTOL, rel=1e-6)


@pytest.mark.parametrize("s_scale, c_scale", [(1e6, 1.0), (1.0, 1e-6), (1e-4, 1e8)])
def test_pbh_margin_is_scale_free(s_scale, c_scale):
    S, C = _nearly_unobservable(ABOVE * math.sqrt(2) * rules.STRUCTURE_RTOL)
    assert rules.pbh_margin(s_scale * S, c_scale * C).holds
    S, C = _nearly_unobservable(BELOW * math.sqrt(2) * rules.STRUCTURE_RTOL)
    assert not rules.pbh_margin(s_scale * S, c_scale * C).holds


YF22_A = np.array([[-0.284, -23.096, 2.420, 9.913], [0, -4.117, 0.843, 0.272],
                   [0, -33.884, -8.263, -19.543], [0, 0, 1, 0]])
YF22_B = np.array([[20.168], [0.544], [-39.085], [0]])
YF22_S = np.array([[0, 2.0], [-2.0, 0]])


@pytest.mark.parametrize("a_scale, d_scale", [(1.0, 1.0), (1e4, 1.0), (1.0, 1e8), (1.0, 1e-6)])
def test_pbh_margin_of_a_h_survives_block_scalings(a_scale, d_scale):
    # (A_H, H) is observable iff (S, D) is (Lemma 1), whatever A is; D x k is a change
    # of coordinates w -> w / k.  The plain margin at D x 1e8 was 4.6e-10 (refused).
    A_H, H = augmented(a_scale * YF22_A, d_scale * YF22_B @ np.array([[1.0, 0.0]]), YF22_S)
    v = rules.pbh_margin(A_H, H)
    assert v.holds and v.value > 10 * rules.STRUCTURE_RTOL


def test_pbh_margin_keeps_an_unobservable_pair_unobservable_after_balancing():
    # second disturbance mode never reaches x (zero column of D): exactly unobservable
    D = np.hstack([1e8 * YF22_B, np.zeros((4, 1))])
    A_H, H = augmented(YF22_A, D, np.zeros((2, 2)))
    assert rules.pbh_margin(A_H, H).value < 1e-12


@pytest.mark.parametrize("factor, on_axis", [(BELOW, True), (ABOVE, False)])
def test_imaginary_axis_bound_flips_assumption_2(factor, on_axis):
    omega = 2.0
    bound = rules.imaginary_axis_bound(np.array([[0.0, omega], [-omega, 0.0]]))
    assert bound == pytest.approx(rules.STRUCTURE_RTOL * omega, rel=1e-12)
    d = factor * bound
    S = np.array([[d, omega], [-omega, d]])  # eigenvalues d +- 2i
    check = assumption2(S, np.array([[1.0, 0.0]]))
    assert ("an eigenvalue of S has real part" not in check.detail) is on_axis
    assert check.holds is on_axis


@pytest.mark.parametrize("factor, distinct", [(ABOVE, True), (BELOW, False)])
def test_eigenvalue_separation_flips_assumption_2(factor, distinct):
    w1 = 2.0
    S1 = np.array([[0.0, w1], [-w1, 0.0]])
    gap = factor * rules.imaginary_axis_bound(S1) * (1 + 1e-7)  # ||S|| grows with w2
    w2 = w1 + gap
    S = np.zeros((4, 4))
    S[:2, :2], S[2:, 2:] = S1, np.array([[0.0, w2], [-w2, 0.0]])
    check = assumption2(S, np.array([[1.0, 0.0, 1.0, 0.0]]))
    assert ("two eigenvalues of S are" not in check.detail) is distinct


# ------------------------------------------------------------ c against c_min


@pytest.mark.parametrize("c_min", [1.0, 0.37, 9.312952212392323, 745.3])
def test_coupling_flips_at_its_required_margin(c_min):
    # sqrt(eps) is 6.7e7 ulps: a 1 % move is far above the rounding of c / c_min - 1
    # (16 eps is too close to one ulp for a 1 % move: see the exact test below)
    required = rules.LEADERLESS_C_RTOL
    assert rules.coupling(c_min * (1 + ABOVE * required), c_min, required).holds
    assert not rules.coupling(c_min * (1 + BELOW * required), c_min, required).holds
    assert not rules.coupling(c_min, c_min, required).holds  # zero margin fails
    assert not rules.coupling(c_min * (1 - required), c_min, required).holds


@pytest.mark.parametrize("c_min", [1.0, 0.5, 8.0])
def test_coupling_at_exactly_sixteen_ulps(c_min):
    # c_min a power of two: c = c_min (1 + k eps) is exact and so is c / c_min - 1 = k eps
    r = rules.LEADER_FOLLOWER_C_RTOL
    assert rules.coupling(c_min * (1 + 17 * EPS), c_min, r).holds
    assert not rules.coupling(c_min * (1 + 16 * EPS), c_min, r).holds  # at the bound: not beyond it
    assert not rules.coupling(c_min * (1 - 16 * EPS), c_min, r).holds


@pytest.mark.parametrize("required", [rules.LEADERLESS_C_RTOL, rules.LEADER_FOLLOWER_C_RTOL])
@pytest.mark.parametrize("c_min", [1.0000000000000018, 0.37, 9.312952212392323, 745.3, 1e-5, 123456.789])
def test_suggest_c_passes_with_six_digits_and_little_room(required, c_min):
    c = rules.suggest_c(c_min, required)
    assert rules.coupling(c, c_min, required).holds
    assert float(f"{c:.6g}") == c
    assert c <= c_min * (1 + 4 * required) * (1 + 1e-6) * (1 + 2e-5)  # one step of the 6th digit


def test_leaderless_rtol_covers_a_defective_double_eigenvalue():
    # J = [[2, 1], [0, 2]] perturbed by one rounding of its norm moves the double
    # eigenvalue by sqrt(eps ||J||): inside eigenvalue_rtol(2) = sqrt(eps) x 2
    J = np.array([[2.0, 1.0], [0.0, 2.0]])
    delta = EPS * np.linalg.norm(J, 2)
    moved = np.linalg.eigvals(J + np.array([[0.0, 0.0], [delta, 0.0]]))
    shift = float(np.abs(moved - 2.0).max())
    assert shift == pytest.approx(math.sqrt(delta), rel=1e-3)
    assert shift <= rules.eigenvalue_rtol(2.0)
    assert rules.eigenvalue_rtol(1e-3) == SQRT_EPS and rules.eigenvalue_rtol(-1e3) == 1e3 * SQRT_EPS


# ------------------------------------------------------------- stored numbers


@pytest.mark.parametrize("spacings, holds", [(rules.Q_SYMMETRY_SPACINGS, True), (rules.Q_SYMMETRY_SPACINGS + 1, False)])
def test_q_symmetry_flips_after_a_hundred_spacings(spacings, holds):
    Q = 2.0 * np.eye(3)
    Q[0, 1] = spacings * np.spacing(2.0)  # exact; ||Q||_1 stays in [2, 4)
    v = rules.q_symmetry(Q)
    assert v.holds is holds and v.value == Q[0, 1]


@pytest.mark.parametrize("factor, holds", [(BELOW, True), (ABOVE, False)])
def test_observer_gain_residual_flips_at_sixteen_k_eps(factor, holds):
    n, s = 2, 1
    k = n + s
    H = np.hstack([np.eye(n), np.zeros((n, s))])
    Q = np.eye(k)
    delta = factor * 16 * k * EPS * math.sqrt(k * n)
    G = H.T.copy()
    G[k - 1, 0] = delta  # Q G - H' = delta e_k e_1'
    v = rules.observer_gain_residual(Q, G, H)
    assert v.holds is holds
    assert v.value == pytest.approx(delta / math.sqrt(k * (n + delta**2)), rel=1e-12)


@pytest.mark.parametrize("factor, holds", [(BELOW, True), (ABOVE, False)])
def test_stored_eigenvalue_flips_at_its_tolerance(factor, holds):
    rounding = 1e-12
    recomputed = -0.25
    stored = recomputed + factor * (rules.STORED_RTOL * 0.25 + rounding)
    assert rules.stored_eigenvalue(stored, recomputed, rounding).holds is holds


def test_digits_round_trip():
    for x in (0.1, 1 / 3, 9.312952212392323, 1e-300, 2.0**-1074):
        assert float(rules.digits(x)) == x


def test_spectral_abscissa_and_extremes():
    assert rules.spectral_abscissa(np.zeros((0, 0))) == -np.inf
    M = _rotated([-2.0, -1.0 + 3.0j, -1.0 - 3.0j][:1] + [-0.5], seed=4)
    assert rules.spectral_abscissa(M) == pytest.approx(-0.5, rel=1e-12)
    lo, hi = rules.sym_eig_extremes(np.diag([3.0, -1.0, 2.0]))
    assert (lo, hi) == (-1.0, 3.0)
    X = np.array([[1.0, 2.0], [0.0, 1.0]])
    assert np.array_equal(rules.symmetrise(X), np.array([[1.0, 1.0], [1.0, 1.0]]))


def test_gershgorin_slack_covers_the_rounding_of_a_row_bound():
    # a row of k equal-magnitude entries summed in float: the computed sum may differ
    # from the exact by (k - 1) eps sum |m_ij|; the slack is 4 k eps sum |m_ij|
    rng = np.random.default_rng(3)
    from fractions import Fraction

    for k in (1, 3, 50, 400):
        row = rng.uniform(0.1, 10.0, k) * (1 + rng.random(k))
        exact = sum(Fraction(float(v)) for v in row)
        computed = Fraction(float(np.sum(row)))
        slack = rules.gershgorin_slack(np.array([float(exact)]), np.array([k]))[0]
        assert abs(computed - exact) <= Fraction(slack) / 4
        assert slack == 4 * k * EPS * float(exact)
