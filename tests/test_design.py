"""The whole design: paper numbers, certificates, and every refusal with its message.

Expected values are computed here independently of the code under test: the Laplacian
is built from the spec's edge list with numpy, Lemma 3's recipes are applied by hand,
the LQR gain comes from the Hamiltonian's stable subspace (not scipy's Riccati solver),
and leaderless alpha from an exact characteristic polynomial.
"""

from fractions import Fraction

import numpy as np
import pytest
import scipy.optimize as so
import yaml
from numpy.testing import assert_allclose

from cdr_design.pipeline import design
from cdr_design.errors import AssumptionError, DesignError
from cdr_design.spec import Coupling, parse_spec
from conftest import CONFIGS, load_config


def config(name):
    return yaml.safe_load((CONFIGS / f"{name}.yaml").read_text())


def laplacian_from_edges(agents, edges):
    """L = D - A with a[to, from] = weight, from the spec's [from, to(, w)] list (agents 1..N)."""
    lap = np.zeros((agents, agents))
    for edge in edges:
        i, j, w = edge[1] - 1, edge[0] - 1, (edge[2] if len(edge) > 2 else 1.0)
        lap[i, j] -= w
        lap[i, i] += w
    return lap


def lbar_of(name):
    cfg = config(name)
    lap = laplacian_from_edges(cfg["graph"]["agents"], cfg["graph"]["edges"])
    return lap[1:, 1:]  # the leader is agent 1 in both leader-follower configs


def lemma3_c_min(lbar, p):
    """2 p_max / lambda_min(P Lbar + Lbar' P): Lemma 3's coupling bound for a given diagonal P."""
    sym = np.diag(p) @ lbar + lbar.T @ np.diag(p)
    return 2 * p.max() / np.linalg.eigvalsh(sym).min()


def closed_forms(lbar):
    ones = np.ones(len(lbar))
    x, q = np.linalg.solve(lbar, ones), np.linalg.solve(lbar.T, ones)
    return {"paper": 1 / x, "transpose": q, "qu": q / x}


def test_yf22_reproduces_the_paper(yf22_design):
    d = yf22_design
    assert d.mode == "leader-follower"
    assert_allclose(d.lemma3.p, [0.25, 1 / 7, 0.2, 1 / 6], rtol=1e-12)  # the paper's Section VII
    assert round(d.lemma3.r0, 4) == 0.0537 and round(d.lemma3.c_min, 2) == 9.31
    # the same numbers from the adjacency, by hand: P = diag(Lbar^-1 1)^-1 and 2 p_max / r0
    # (the design's r0 keeps two rounding bounds of slack: agreement to 1e-9 relative)
    assert_allclose(d.lemma3.c_min, lemma3_c_min(lbar_of("yf22"), closed_forms(lbar_of("yf22"))["paper"]), rtol=1e-9)
    assert d.c == 10.0
    assert d.feedback.K.shape == (1, 4) and not d.feedback.K.any()  # A Hurwitz: K = 0
    assert_allclose(d.spectrum.least_real_part, 0.18083, atol=1e-5)  # eig(Lbar) min real part


def test_yf22_numbers_are_reproduced_in_numpy(yf22_design):
    d = yf22_design
    sysm = d.spec.system
    n, s = sysm.n, sysm.s
    A_H = np.block([[sysm.A, sysm.D], [np.zeros((s, n)), sysm.S]])
    H = np.hstack([np.eye(n), np.zeros((n, s))])
    Q = d.observer.Q
    M = Q @ A_H + A_H.T @ Q - 2 * H.T @ H
    assert np.linalg.eigvalsh(Q).min() > 0.1
    assert_allclose(np.linalg.eigvalsh(M).max(), d.observer.lmi_max_eig, rtol=1e-10)
    assert d.observer.lmi_max_eig < -0.1
    assert_allclose(np.vstack([d.observer.G_x, d.observer.G_w]), np.linalg.solve(Q, H.T), rtol=1e-10)


def _reduced_laplacian(lap, mode, leader=0):
    """A matrix whose eigenvalues are those the error dynamics run over: Lbar (leader-follower),
    or the nonzero eigenvalues of L via disagreements from agent 1: L22 - 1 l12'."""
    if mode == "leader-follower":
        return np.delete(np.delete(lap, leader, 0), leader, 1)
    return lap[1:, 1:] - np.outer(np.ones(len(lap) - 1), lap[0, 1:])


@pytest.mark.parametrize("name", ["yf22", "yf22_leaderless", "lemma3_counterexample", "oscillators"])
def test_error_abscissa_is_that_of_the_whole_network(config_designs, name):
    """The stored abscissa against the eigenvalues of the whole N (n+s) error matrix
    I (x) A_H - c Lr (x) G H, built here without the block decomposition the code uses."""
    d = config_designs[name]
    sysm = d.spec.system
    n, s = sysm.n, sysm.s
    A_H = np.block([[sysm.A, sysm.D], [np.zeros((s, n)), sysm.S]])
    H = np.hstack([np.eye(n), np.zeros((n, s))])
    adj = d.spec.graph.adjacency().toarray()
    lr = _reduced_laplacian(np.diag(adj.sum(1)) - adj, d.mode.value, d.spec.design.leader or 0)
    big = np.kron(np.eye(len(lr)), A_H) - d.c * np.kron(lr, d.observer.G @ H)
    whole = np.linalg.eigvals(big).real.max()
    assert whole < 0
    assert_allclose(d.error_abscissa, whole, atol=1e-8)  # eigenvalues of a 30 x 30 nonnormal matrix


def test_counterexample_reports_both_recipes(config_designs):
    d = config_designs["lemma3_counterexample"]
    assert [t.recipe for t in d.lemma3_tried] == ["paper", "transpose"]
    assert d.lemma3_tried[0].r0 < 0 and d.lemma3.recipe == "transpose"
    lbar = lbar_of("lemma3_counterexample")
    forms = closed_forms(lbar)
    sym = np.diag(forms["paper"]) @ lbar + lbar.T @ np.diag(forms["paper"])
    assert_allclose(np.linalg.eigvalsh(sym).min(), -0.0813, atol=1e-4)  # the counterexample of docs/maths.md, M5
    c_min = lemma3_c_min(lbar, forms["transpose"])
    assert_allclose(c_min, 17.35, atol=5e-3)
    assert_allclose(d.lemma3.c_min, c_min, rtol=1e-9)
    # design.c omitted, coupling auto: 1.1 x the least certified c_min, here the spectral one
    spectral = d.coupling.of(Coupling.SPECTRAL).c_min
    assert spectral < c_min
    assert_allclose(d.c, 1.1 * spectral, rtol=1e-9)
    doc = d.document()
    assert [t["recipe"] for t in doc["certificates"]["graph"]["tried"]] == ["paper", "transpose"]
    assert any("not valid on this graph" in note for note in doc["notes"])


def _charpoly(mat):
    """Exact characteristic polynomial (Faddeev-LeVerrier in rationals), highest power first."""
    k = len(mat)
    A = [[Fraction(x) for x in row] for row in mat]
    M = [[Fraction(0)] * k for _ in range(k)]
    coeffs = [Fraction(1)]
    for step in range(1, k + 1):
        M = [[sum(A[i][t] * M[t][j] for t in range(k)) + (coeffs[-1] if i == j else 0) for j in range(k)]
             for i in range(k)]
        AM = [[sum(A[i][t] * M[t][j] for t in range(k)) for j in range(k)] for i in range(k)]
        coeffs.append(-sum(AM[i][i] for i in range(k)) / step)
    return coeffs


def test_leaderless_c_min_from_the_exact_characteristic_polynomial(config_designs):
    """On yf22_leaderless, det(lambda I - L) = lambda (lambda^2 - 2 lambda + 2) (lambda - 2)^2
    exactly (in rationals): the nonzero eigenvalues are 1 +- i and a double 2, so alpha = 1
    and c_min = 1 / alpha = 1 (the complex pair is what sets it)."""
    d = config_designs["yf22_leaderless"]
    cfg = config("yf22_leaderless")
    lap = laplacian_from_edges(cfg["graph"]["agents"], cfg["graph"]["edges"])
    factored = np.polymul(np.polymul([1, 0], [1, -2, 2]), np.polymul([1, -2], [1, -2]))
    assert _charpoly(lap.astype(int).tolist()) == [Fraction(int(c)) for c in factored]
    assert_allclose(d.coupling.of(Coupling.LEMMA3).c_min, 1.0, rtol=1e-12)  # Theorem 4
    assert np.abs(d.spectrum.eigenvalues.imag).max() > 0.5


def test_adaptive_design_has_c0_not_c(config_designs):
    d = config_designs["yf22_adaptive"]
    doc = d.document()
    assert "c" not in doc["gains"] and doc["gains"]["c0"] == 1.0
    assert doc["certificates"]["graph"]["kind"] == "adaptive"


# --------------------------------------------------------------- design.K and design.recipe


def test_k_zero_gives_zero_gain(yf22_doc):
    yf22_doc["design"]["K"] = "zero"
    d = design(parse_spec(yf22_doc))
    assert not d.feedback.K.any() and not np.array(d.document()["gains"]["K"]).any()
    # A's first column is -0.284 e_1: -0.284 is an exact eigenvalue; the other three are those
    # of the trailing 3 x 3 block, further left
    A = np.array(yf22_doc["system"]["A"], dtype=float)
    assert np.linalg.eigvals(A[1:, 1:]).real.max() < -0.284
    assert_allclose(d.feedback.abscissa, -0.284, rtol=1e-9)


def _lqr_by_hamiltonian(A, B):
    """K = B' X with X the stabilising solution of A'X + XA - XBB'X + I = 0, from the stable
    invariant subspace of the Hamiltonian (eigenvectors, not scipy's Schur-based solver)."""
    n = len(A)
    ham = np.block([[A, -B @ B.T], [-np.eye(n), -A.T]])
    vals, vecs = np.linalg.eig(ham)
    stable = vecs[:, vals.real < 0]
    X = np.real(stable[n:] @ np.linalg.inv(stable[:n]))
    return B.T @ X


def test_k_lqr_is_the_riccati_gain(yf22_doc):
    yf22_doc["design"]["K"] = "lqr"
    d = design(parse_spec(yf22_doc))
    A = np.array(yf22_doc["system"]["A"], dtype=float)
    B = np.array(yf22_doc["system"]["B"], dtype=float)
    K = _lqr_by_hamiltonian(A, B)
    assert_allclose(d.feedback.K, K, rtol=1e-7, atol=1e-9)  # two algorithms: agreement to ~1e-9
    assert d.feedback.K.any() and np.linalg.eigvals(A - B @ K).real.max() < 0


@pytest.mark.parametrize("recipe", ["paper", "qu", "transpose"])
def test_closed_form_recipes_through_design(yf22_doc, recipe):
    yf22_doc["design"]["recipe"] = recipe
    del yf22_doc["design"]["c"]
    d = design(parse_spec(yf22_doc))
    p = closed_forms(lbar_of("yf22"))[recipe]
    assert d.lemma3.recipe == recipe
    assert_allclose(d.lemma3.p, p, rtol=1e-12)
    assert_allclose(d.lemma3.c_min, lemma3_c_min(lbar_of("yf22"), p), rtol=1e-9)
    assert d.document()["certificates"]["graph"]["recipe"] == recipe


def test_paper_recipe_refused_where_it_is_not_valid():
    cfg = config("lemma3_counterexample")
    cfg["design"]["recipe"] = "paper"
    with pytest.raises(DesignError, match="'paper' recipe is not valid on this graph") as err:
        design(parse_spec(cfg))
    assert err.value.field == "design.recipe"


def test_optimal_recipe_beats_every_closed_form(yf22_doc):
    """The SDP recipe on the paper's graph: c_min about 6.658, no worse than any closed form,
    and no diagonal P found by a derivative-free search does better."""
    yf22_doc["design"]["recipe"] = "optimal"
    del yf22_doc["design"]["c"]
    d = design(parse_spec(yf22_doc))
    lbar = lbar_of("yf22")
    assert d.lemma3.recipe == "optimal"
    assert abs(d.lemma3.c_min - 6.658) < 1e-3
    for name, p in closed_forms(lbar).items():
        assert d.lemma3.c_min <= lemma3_c_min(lbar, p), name

    def ratio(u):  # scale-free: any positive diagonal P
        p = np.exp(u)
        lam = np.linalg.eigvalsh(np.diag(p) @ lbar + lbar.T @ np.diag(p)).min()
        return 2 * p.max() / lam if lam > 0 else np.inf

    best = min(so.minimize(ratio, np.log(p0), method="Nelder-Mead",
                           options={"xatol": 1e-10, "fatol": 1e-12, "maxiter": 4000}).fun
               for p0 in closed_forms(lbar).values())
    assert d.lemma3.c_min <= best * (1 + 1e-6)  # the SDP optimum is a lower bound for every P


def test_c_below_c_min_is_refused_with_both_numbers(yf22_doc):
    yf22_doc["design"].update(c=9.0, coupling="lemma3")
    with pytest.raises(DesignError, match=r"c = 9 is below the certified minimum c_min = 2 p_max / r0 = 9\.3129") as err:
        design(parse_spec(yf22_doc))
    assert err.value.field == "design.c"


def test_given_k_that_is_not_stabilising_is_refused(yf22_doc):
    yf22_doc["design"]["K"] = [[-1.0, 0.0, 0.0, 0.0]]  # positive speed feedback: abscissa 16.2
    with pytest.raises(DesignError, match="design.K: A - BK is not Hurwitz"):
        design(parse_spec(yf22_doc))


def test_assumption6_leader_receiving(yf22_doc):
    yf22_doc["graph"]["edges"].append([2, 1])
    with pytest.raises(AssumptionError, match="Assumption 6 fails: agent 1 is the leader but receives from agent 2"):
        design(parse_spec(yf22_doc))


def test_assumption6_unreached_followers(yf22_doc):
    yf22_doc["graph"]["edges"] = [[1, 2], [3, 2], [2, 4], [4, 5]]  # agent 3 hears no one
    with pytest.raises(AssumptionError, match="never reaches agents 3"):
        design(parse_spec(yf22_doc))


def test_assumption3_two_roots(yf22_doc):
    yf22_doc["design"] = {"mode": "leaderless"}
    yf22_doc["graph"]["edges"] = [[1, 2], [3, 4], [4, 5]]
    with pytest.raises(AssumptionError, match="Assumption 3 fails: L has 2 zero eigenvalues"):
        design(parse_spec(yf22_doc))


def test_assumption5_directed_graph_in_adaptive_mode(yf22_doc):
    yf22_doc["design"] = {"mode": "adaptive"}
    with pytest.raises(AssumptionError, match="Assumption 5 fails: the graph is directed"):
        design(parse_spec(yf22_doc))


def test_assumption1_unmatched_disturbance(yf22_doc):
    del yf22_doc["system"]["F"]
    yf22_doc["system"]["D"] = [[1, 0], [0, 0], [0, 0], [0, 1]]
    with pytest.raises(AssumptionError, match="Assumption 1 fails"):
        design(parse_spec(yf22_doc))


def test_assumption2_eigenvalue_off_axis(yf22_doc):
    yf22_doc["system"]["S"] = [[-0.1, 2.0], [-2.0, -0.1]]
    with pytest.raises(AssumptionError, match="Assumption 2 fails: an eigenvalue of S has real part"):
        design(parse_spec(yf22_doc))


def test_assumption2_repeated_eigenvalue(yf22_doc):
    yf22_doc["system"]["S"] = [[0, 0], [0, 0]]
    with pytest.raises(AssumptionError, match="Assumption 2 fails: two eigenvalues of S"):
        design(parse_spec(yf22_doc))


def test_assumption2_unobservable(yf22_doc):
    yf22_doc["system"]["S"] = [[0, 0, 0], [0, 0, 2.0], [0, -2.0, 0]]
    yf22_doc["system"]["F"] = [[0, 1, 0]]  # the constant never reaches the plant
    with pytest.raises(AssumptionError, match=r"\(S, D\) is unobservable or numerically ill-conditioned"):
        design(parse_spec(yf22_doc))


def test_unstable_plant_gets_lqr(config_designs):
    d = config_designs["oscillators"]
    assert d.feedback.source.startswith("auto: lqr")
    A, B = d.spec.system.A, d.spec.system.B
    assert np.linalg.eigvals(A).real.max() >= 0
    assert_allclose(d.feedback.K, _lqr_by_hamiltonian(np.array(A), np.array(B)), rtol=1e-7, atol=1e-9)


def test_constant_disturbance_s1_writes_and_verifies(yf22_doc, tmp_path):
    """s = 1 (S = 0, a constant disturbance): S has one eigenvalue, so its 'separation' is
    infinite; the document writes it as null (JSON has no infinity) and verifies."""
    from cdr_design.certify.verify import check_gains
    from cdr_design.files import write_json_atomic

    yf22_doc["system"]["S"] = [[0]]
    yf22_doc["system"]["F"] = [[1]]
    doc = design(parse_spec(yf22_doc)).document()
    entry = next(a for a in doc["assumptions"] if a["assumption"] == "2")
    assert entry["min_eigenvalue_separation"] is None
    ver = check_gains(write_json_atomic(tmp_path / "s1.json", doc))
    assert ver.ok
    doc["assumptions"][1]["min_eigenvalue_separation"] = 1.0  # a finite claim for an infinite number
    ver = check_gains(write_json_atomic(tmp_path / "s1.json", doc))
    assert [c.key for c in ver.checks if c.failed] == ["assumptions.2"]


def test_a_c_certifying_a_decay_too_slow_for_the_horizon_is_designed_with_a_warning(tmp_path):
    """c = 1e-5 on the paper's example is certified (the exact route) at a rate of about 4e-6
    1/s: the tolerance 1e-3 is reached only after ln(1000) / rate seconds, far beyond the 40 s
    horizon.  Not refused (a slow c may be meant), but never silent: a warning in the report,
    the notes and the margins, with the time it needs."""
    import math

    import cdr_design as cdr

    slow = cdr.design(CONFIGS / "yf22.yaml", c=1e-5)
    rate = slow.decay["rate"]
    assert 0 < rate < 1e-5 and slow.route.value == "exact"
    [warning] = [w for w in slow.warnings if "decay rate" in w]  # beside it, the transient's (M21)
    assert f"ln(1/0.001) / {rate:.3g} = {math.log(1e3) / rate:.3g} s, longer than simulation.horizon = 40 s" in warning
    assert warning in slow.notes and warning in slow.margins["warnings"]
    assert "warning" in slow.report() and "consensus verdict will fail" in slow.report()
    assert cdr.design(CONFIGS / "yf22.yaml").warnings == ()  # the paper's c = 10: 0.284 1/s, 24 s < 40 s


def test_the_warning_names_the_default_c_when_its_certified_rate_suffices():
    """c = 1e-3 (the exact route, rate about 4e-4) with a 150 s horizon: too slow, but the
    default c, 1.1 x the spectral c_min 5.53, certifies the LMI's rate 0.0565 1/s, which
    reaches the tolerance in ln(1000) / 0.0565 = 122 s < 150 s: the warning names that c."""
    import math

    import cdr_design as cdr

    spec = cdr.load_spec(CONFIGS / "yf22.yaml").replace(simulation={"horizon": 150})
    d = cdr.design(spec, c=1e-3)
    [warning] = [w for w in d.warnings if "decay rate" in w]  # beside it, the transient's (M21)
    lmi = d.observer.rate
    assert math.log(1e3) / lmi < 150 < math.log(1e3) / d.decay["rate"]
    assert f"c = {1.1 * 5.53013824955839:.6g} (1.1 x the least certified c_min, the default) certifies " \
           f"{lmi:.3g} 1/s, enough within the horizon" in warning


# --------------------------------------------- c: fastest on weights spanning ten decades


def _wide(w: float) -> dict:
    """The paper's plant on a chain leader -> 2 -> 3 -> 4 with weights w, 1 / w, 1 and c: fastest."""
    doc = load_config("yf22")
    doc["graph"] = {"agents": 4, "edges": [[1, 2, w], [2, 3, 1.0 / w], [3, 4, 1.0]]}
    doc["design"] = {"mode": "leader-follower", "leader": 1, "c": "fastest"}
    return doc


def _true_rate(d, lams) -> float:
    """min over lambda of -abscissa(A_H - c lambda G H) at the design's c, in 60-digit arithmetic."""
    from test_exact import abscissa60

    from cdr_design.synthesis.observer import augmented

    A_H, H = augmented(d.spec.system.A, d.spec.system.D, d.spec.system.S)
    return -max(abscissa60(A_H, d.observer.G, H, d.c, lam) for lam in lams)


@pytest.mark.numerics
def test_fastest_designs_where_the_weights_span_1e10():
    """Was refused: 'not Hurwitz even at the top of the grid' although the truth at every grid
    point is Hurwitz (the largest block's abscissa is -0.43349 at 60 digits)."""
    from conftest import ROOT
    from cdr_design.spec import load_spec

    d = design(load_spec(ROOT / "tests" / "data" / "wide_weights_1e5.yaml"))
    cr = d.coupling
    assert d.certificate.ok and cr.route is Coupling.EXACT
    assert cr.grid.threshold == pytest.approx(10.0, rel=1e-5) and cr.grid.top == pytest.approx(10 ** 6.25, rel=1e-5)
    assert cr.fastest.hi == cr.grid.top and cr.grid.lo <= d.c <= cr.grid.top
    # the fastest c: where the block of lambda = 1e-5 (rising) meets that of 1e5 (the limit 0.4335)
    assert d.c == pytest.approx(2.7e4, rel=2e-2)
    true = _true_rate(d, [1e5, 1e-5, 1.0])  # Lbar is triangular: its eigenvalues are the weights
    assert true == pytest.approx(0.43349, abs=1e-4)  # G is the SDP's, defined to its tolerance
    assert 0.43 < cr.exact.rate < true  # certified, and below the truth


@pytest.mark.numerics
def test_fastest_on_the_wide_weights_fixture_designs():
    """tests/data/wide_weights_lf40.yaml (weights 4e-6 .. 1e6) with c: fastest: was refused as not
    Hurwitz at the top of the grid; the top seven points are undecided, the search stops below
    the proven ones, and the design certifies a rate the 60-digit truth confirms."""
    from fractions import Fraction as Fr

    from conftest import ROOT

    doc = yaml.safe_load((ROOT / "tests" / "data" / "wide_weights_lf40.yaml").read_text())
    doc["design"]["c"] = "fastest"
    d = design(parse_spec(doc))
    cr = d.coupling
    assert d.certificate.ok and cr.exact.certified
    assert cr.grid.verdicts.count("undecided") == 7 and cr.grid.verdicts[-1] == "undecided"
    assert cr.grid.lo <= d.c <= cr.grid.top < cr.grid.hi
    # every follower has its own strong component (39 singletons): the eigenvalues of Lbar are the
    # exact in-degrees, summed here in rationals from the spec's weights
    degree = {}
    for sender, receiver, w in doc["graph"]["edges"]:
        degree[receiver] = degree.get(receiver, Fr(0)) + Fr(w)
    assert cr.enclosure.method.startswith("components: 39 singletons")
    true = _true_rate(d, [float(v) for v in degree.values()])
    assert 0.3 < cr.exact.rate < true


def test_fastest_says_when_rounding_cannot_decide(tmp_path):
    """Weights 1e9 and 1e-9: no grid point can be judged in floating point (the truth, -0.4335 at
    every point, is in tests/test_exact.py).  The refusal says so, with the numbers, and never
    'not Hurwitz'; cdr-design exits 1 (a design matter, not an input error)."""
    from typer.testing import CliRunner

    from cdr_design.cli.design import app

    with pytest.raises(DesignError) as info:
        design(parse_spec(_wide(1e9)))
    msg = str(info.value)
    assert info.value.field == "design.c" and "not Hurwitz" not in msg
    assert "floating-point rounding cannot decide whether the error dynamics are Hurwitz at 25 of the 25 grid points" in msg
    assert "at c = 1e+05 the block of |lambda| = 1e+09 has computed abscissa" in msg
    assert "inside its rounding bound 2" in msg and "no Lyapunov matrix proves it Hurwitz" in msg
    assert "because the edge weights span 1e-09 to 1e+09 (a ratio of 1e+18)" in msg
    spec, out = tmp_path / "spec.yaml", tmp_path / "gains.json"
    spec.write_text(yaml.safe_dump(_wide(1e9)))
    result = CliRunner().invoke(app, [str(spec), "-o", str(out)])
    assert result.exit_code == 1 and not out.exists()
    assert "rounding cannot decide" in result.output and "not Hurwitz" not in result.output
