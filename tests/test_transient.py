"""Certified transients and string gains (docs/maths.md, M21), each tested against an
independent computation that could disagree: dense matrix exponentials of the network's
error dynamics, a dense frequency sweep of each link, and a brute-force simulation of a
chain driven by a sinusoid at its leader."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.sparse as sp

import cdr_design as cdr
from cdr_design.certify.checks import check_document
from cdr_design.errors import DesignError, SpecError
from cdr_design.spec import parse_spec
from cdr_design.synthesis.graph import follower_block, laplacian
from cdr_design.synthesis.observer import augmented

DI = dict(A=[[0, 1], [0, 0]], B=[[0], [1]], S=[[0, 1], [-1, 0]], F=[[1, 0]])


def _spec(edges, N, **design):
    return cdr.Spec.from_matrices(DI["A"], DI["B"], DI["S"], DI["F"], graph=edges, agents=N, mode="leader-follower",
                                  leader=1, K="lqr", **design)


def _chain(N):
    return [[i, i + 1] for i in range(1, N)]


def _tree(depth):  # a binary tree: agent i hears agent i // 2
    N = 2 ** depth - 1
    return [[i // 2, i] for i in range(2, N + 1)], N


def _formation(N):  # each follower hears its two predecessors, with unequal weights
    edges = [[1, 2, 1.0]]
    for i in range(3, N + 1):
        edges += [[i - 1, i, 0.7], [i - 2, i, 0.5]]
    return edges


def _cyclic(leader_weight=1.0, back=0.5):
    """The leader feeds 2; 2 -> 3 -> 4 -> 2 is a strongly connected block; 4 -> 5 -> 6."""
    return [[1, 2, leader_weight], [2, 3], [3, 4], [4, 2, back], [4, 5], [5, 6]], 6


def _parts(d):
    doc = d.document()
    sysm = d.spec.system
    A_H, H = augmented(sysm.A, sysm.D, sysm.S)
    G = np.vstack([np.array(doc["gains"]["G_x"]), np.array(doc["gains"]["G_w"])])
    lbar, _ = follower_block(laplacian(d.spec.graph.adjacency()), d.spec.design.leader)
    return doc, A_H, H, G, lbar.toarray(), float(doc["gains"]["c"])


def _dense_norms(A_H, H, G, lbar, c, times):
    """||exp(M t)||_2 at each time, one dense expm per time (no stepping)."""
    n = lbar.shape[0]
    M = np.kron(np.eye(n), A_H) - c * np.kron(lbar, G @ H)
    return np.array([np.linalg.norm(sla.expm(M * t), 2) for t in times])


CASES = {
    "chain10_c1.1": (_chain(11), 11, 1.1),
    "chain10_c3": (_chain(11), 11, 3.0),
    "tree15": (*_tree(4), 1.5),
    "formation12": (_formation(13), 13, 2.0),
    "cycle_block": (*_cyclic(), 2.0),  # agent 2 mostly hears the leader: the loop's gain is below 1
    "cycle_tight": (*_cyclic(0.1, 1.0), 20.0),  # agent 2 mostly hears agent 4: no small gain
}


@pytest.fixture(scope="module")
def designs():
    return {name: cdr.design(_spec(edges, N, c=c)) for name, (edges, N, c) in CASES.items()}


@pytest.mark.parametrize("name", list(CASES))
def test_certified_bound_holds_for_dense_exponentials(designs, name):
    """||exp(M t)|| <= rho exp(-beta t) at every sampled t, for both stored claims, and the
    numeric peak is the dense one (to the grid)."""
    d = designs[name]
    doc, A_H, H, G, lbar, c = _parts(d)
    tr = doc["certificates"]["transient"]
    times = np.concatenate([np.linspace(0.0, 2.0, 81), np.linspace(2.25, 30.0, 112), np.linspace(31.0, 120.0, 30)])
    norms = _dense_norms(A_H, H, G, lbar, c, times)
    for claim in ("peak", "settle"):
        rho, beta = tr[claim]["rho"], tr[claim]["rate"]
        assert np.all(norms <= rho * np.exp(-beta * times) * (1 + 1e-9)), (claim, rho, beta)
    assert tr["peak"]["rho"] >= norms.max()
    # the numeric peak is a sample of the same function: it cannot exceed the dense maximum by
    # more than the dense grid misses, nor fall far below it
    assert tr["numeric_peak"] == pytest.approx(norms.max(), rel=0.05)
    expected = "lyapunov" if name == "cycle_tight" else "dissipation"
    assert tr["peak"]["method"] == expected
    assert d.certificate.ok


def test_depth_is_the_longest_path(designs):
    assert designs["chain10_c1.1"].document()["certificates"]["transient"]["depth"] == 10
    assert designs["tree15"].document()["certificates"]["transient"]["depth"] == 3
    assert designs["formation12"].document()["certificates"]["transient"]["depth"] == 12
    assert "depth" not in designs["cycle_block"].document()["certificates"]["transient"]
    assert designs["cycle_block"].document()["certificates"]["transient"]["string"]["amplification"] > 1


@pytest.mark.parametrize("name", ["chain10_c1.1", "formation12", "tree15"])
def test_certified_gamma_bounds_a_frequency_sweep(designs, name):
    """Each class's certified gain is at least max_w sigma_max(T_k(jw)) on a dense sweep, the
    numeric norm agrees with the sweep, and at the exosystem's frequency the gain is >= 1."""
    d = designs[name]
    doc, A_H, H, G, lbar, c = _parts(d)
    rows = doc["certificates"]["transient"]["string"]["classes"]
    ws = np.concatenate([[0.0, 1.0], np.logspace(-3, 3, 3000)])
    for row in rows:
        k = row["k"]
        A_k = A_H - k * G @ H
        sweep = [np.linalg.svd(k * H @ np.linalg.solve(1j * w * np.eye(4) - A_k, G), compute_uv=False)[0] for w in ws]
        assert row["gamma"] >= max(sweep)
        assert row["numeric"] == pytest.approx(max(sweep), rel=1e-4)
        assert sweep[1] >= 1.0 - 1e-9  # omega = 1 is S's frequency: the floor
        assert row["gamma"] >= 1.0
    assert doc["certificates"]["transient"]["string"]["floor"] is True


def test_sinusoid_at_the_leader_grows_no_more_than_the_bound(designs):
    """A sinusoid at the worst frequency relayed by the leader: a brute-force simulation of the
    forced chain (exact discretisation of chain plus oscillator), after the transient has
    decayed, grows along the chain by no more than the path-gain bound."""
    d = designs["chain10_c1.1"]
    doc, A_H, H, G, lbar, c = _parts(d)
    sg = d.performance.string
    n = lbar.shape[0]
    k = sg.ks[0]
    A_k = A_H - k * G @ H
    ws = np.linspace(0.05, 3.0, 600)
    gains = [np.linalg.svd(k * H @ np.linalg.solve(1j * w * np.eye(4) - A_k, G), compute_uv=False)[0] for w in ws]
    w0 = float(ws[int(np.argmax(gains))])
    # the leader relays y_0 = v sin(w0 t) along the worst input direction at w0
    U, s, Vh = np.linalg.svd(k * H @ np.linalg.solve(1j * w0 * np.eye(4) - A_k, G))
    v = np.real(Vh[0].conj())
    v /= np.linalg.norm(v)
    M = np.kron(np.eye(n), A_H) - c * np.kron(lbar, G @ H)
    b = np.zeros((4 * n, 2))  # follower 1 hears the leader with weight 1: + c G y_0
    osc = np.array([[0.0, w0], [-w0, 0.0]])  # z = (sin, cos)
    b[:4, 0] = 0.0
    drive = np.zeros((4 * n, 2))
    drive[:4, 0] = c * G @ v  # y_0 = v z_1
    big = np.block([[M, drive], [np.zeros((2, 4 * n)), osc]])
    dt = 0.01
    step = sla.expm(big * dt)
    x = np.zeros(4 * n + 2)
    x[-1] = 1.0  # z = (sin 0, cos 0)
    peak = np.zeros(n)
    for j in range(int(160 / dt)):
        x = step @ x
        if j * dt > 160 - 2 * np.pi / w0 * 2:
            y = x[:4 * n].reshape(n, 4)[:, :2]
            peak = np.maximum(peak, np.linalg.norm(y, axis=1))
    ratio = peak  # the leader's amplitude is 1
    assert np.all(ratio <= sg.agent_gain * (1 + 1e-6))
    assert np.all(ratio <= sg.gammas[0] ** np.arange(1, n + 1) * (1 + 1e-6))
    assert ratio[-1] > 1.5  # the chain does amplify (the test can tell a bound from nothing)


def test_string_gain_design_on_a_chain_of_100():
    d = cdr.design(_spec(_chain(101), 101, string_gain=1.1))
    assert d.certificate.ok
    doc = d.document()
    tr = doc["certificates"]["transient"]
    assert max(r["gamma"] for r in tr["string"]["classes"]) <= 1.1
    assert d.certificate.get("transient.string_objective").status.value == "ok"
    # the simulated error from a random start stays within the certified rho
    _, A_H, H, G, lbar, c = _parts(d)
    M = sp.csr_array(sp.kron(sp.eye(100), A_H) - c * sp.kron(sp.csr_array(lbar), G @ H))
    rng = np.random.default_rng(1)
    e0 = rng.standard_normal(400)
    from scipy.sparse.linalg import expm_multiply

    traj = expm_multiply(M, e0, start=0.0, stop=60.0, num=241, endpoint=True)
    ratio = np.linalg.norm(traj, axis=1) / np.linalg.norm(e0)
    assert ratio.max() <= tr["peak"]["rho"]
    # c was raised from the default 1.1 until the gains met 1.1, and not beyond the next digit
    assert c > 1.1
    from cdr_design.synthesis.string_gain import worst_gain

    assert worst_gain(d.observer.Q, A_H, H, G, d.spec.system.S, lbar, c * 0.999) > 1.1


def test_string_gain_with_a_fixed_c_that_cannot_meet_it():
    with pytest.raises(DesignError) as exc:
        cdr.design(_spec(_chain(31), 31, c=1.1, string_gain=1.1))
    assert exc.value.field == "design.string_gain"
    assert "1.27" in exc.value.message and "c >= 2.9" in exc.value.message


@pytest.mark.parametrize("value, words", [
    (1.0, "above the floor 1"), (0.5, "above the floor 1"), (0, "g > 1"), (-2, "g > 1"), ("fast", "a bound"),
    (True, "a bound"),
])
def test_string_gain_bad_input(value, words):
    with pytest.raises(SpecError) as exc:
        _spec(_chain(5), 5, string_gain=value)
    assert exc.value.field == "design.string_gain"
    assert words in exc.value.message


def test_string_gain_refused_with_fastest_and_in_leaderless_mode():
    with pytest.raises(SpecError) as exc:
        _spec(_chain(5), 5, c="fastest", string_gain=1.2)
    assert exc.value.field == "design.string_gain" and "fastest" in exc.value.message
    with pytest.raises(SpecError) as exc:
        cdr.Spec.from_matrices(DI["A"], DI["B"], DI["S"], DI["F"], graph=[[1, 2], [2, 1]], agents=2,
                               mode="leaderless", string_gain=1.2)
    assert exc.value.field == "design.string_gain"


TAMPER = {
    "peak.rho": lambda t: t["peak"].__setitem__("rho", t["peak"]["rho"] * 0.5),
    "settle.rho": lambda t: t["settle"].__setitem__("rho", t["settle"]["rho"] * 0.5),
    "weights": lambda t: t["peak"]["weights"].__setitem__(-1, t["peak"]["weights"][-1] * 1e3),
    "rate": lambda t: t["peak"].__setitem__("rate", t["peak"]["rate"] * 3.0),
    "gamma": lambda t: t["string"]["classes"][0].__setitem__("gamma", t["string"]["classes"][0]["gamma"] * 0.9),
    "class_gamma": lambda t: t["peak"]["classes"][0].__setitem__("gamma", t["peak"]["classes"][0]["gamma"] * 0.9),
    "depth": lambda t: t.__setitem__("depth", t["depth"] + 1),
    "amplification": lambda t: t["string"].__setitem__("amplification", t["string"]["amplification"] * 0.5),
    "time": lambda t: t.__setitem__("time", t["time"] * 0.5),
    "floor": lambda t: t["string"].__setitem__("floor", False),
    "agents": lambda t: t["string"]["classes"][0].__setitem__("agents", 3),
    # a larger bound is still true, but it is not the design's number
    "rho_up": lambda t: t["peak"].__setitem__("rho", t["peak"]["rho"] * 1.001),
    "gamma_up": lambda t: t["string"]["classes"][0].__setitem__("gamma", t["string"]["classes"][0]["gamma"] * 1.001),
    "amplification_up": lambda t: t["string"].__setitem__("amplification", t["string"]["amplification"] * 1.001),
    # found by an adversarial run: each once verified
    "time_without_settle": lambda t: t.pop("settle"),
    "kappa_on_dissipation": lambda t: t["peak"].__setitem__("kappa", 0.9),
    "rate_off_grid": lambda t: t["peak"].__setitem__("rate", t["peak"]["rate"] * (1 + 1e-7)),
    "gamma_null": lambda t: t["string"]["classes"][0].__setitem__("gamma", None),
    "weight_rescaled": lambda t: t["peak"].__setitem__("weights", [2.0 * x for x in t["peak"]["weights"]]),
}


@pytest.mark.parametrize("what", list(TAMPER))
def test_each_tampered_claim_is_refused(designs, what):
    d = designs["chain10_c3"]
    doc = d.document()
    tr = doc["certificates"]["transient"]
    TAMPER[what](tr)
    report = check_document(doc, parse_spec(doc["spec"]))
    assert not report.ok
    assert any(c.key.startswith("transient") for c in report.failed)


def test_a_weakly_grounded_cycle_at_a_small_c_is_not_certified_and_says_why():
    """At c = 2 the tight cycle's Lbar - (kappa / c) I is no M-matrix (its least eigenvalue is
    about 0.03) and its loop gain is above 1: no transient claim, and the report says so."""
    edges, N = _cyclic(0.1, 1.0)
    d = cdr.design(_spec(edges, N, c=2.0))
    tr = d.document()["certificates"]["transient"]
    assert "peak" not in tr and "settle" not in tr
    assert tr["string"]["amplification"] is None  # the small-gain condition fails around the cycle
    assert "not certified" in dict(d.report() and __import__("cdr_design.report").report.transient_rows(d))["transient"]
    assert d.certificate.ok


def test_a_document_without_the_section_still_verifies(designs):
    doc = designs["tree15"].document()
    del doc["certificates"]["transient"]
    report = check_document(doc, parse_spec(doc["spec"]))
    assert report.ok
    assert report.get("transient").status.value == "info"


def test_platoon_warns_and_the_paper_does_not(config_designs):
    platoon = config_designs["platoon40"]
    assert any("grows before it decays" in w for w in platoon.warnings)
    assert platoon.performance.string.gammas.max() > 1.0
    yf22 = config_designs["yf22"]
    assert not any("grows before it decays" in w for w in yf22.warnings)
    assert yf22.c == 10


def test_the_exact_proof_proves_each_claim_and_refutes_an_edited_one(designs, monkeypatch):
    """``--exact``: on a chain every transient and string claim is proven in rationals; a rho
    edited below what the weights and X allow is refuted exactly; the Lyapunov method's
    claims are 'not proven' with the reason."""
    from cdr_design.proof.document import prove_document
    from cdr_design.proof.outcome import ProofOutcome

    d = designs["chain10_c3"]
    report = d.prove()
    keys = {p.key: p for p in report.proofs if p.key.startswith("exact.transient")}
    assert {"exact.transient.string.gains", "exact.transient.string.amplification", "exact.transient.peak.rho",
            "exact.transient.peak.weights", "exact.transient.settle.rho"} <= set(keys)
    assert all(p.proven for p in keys.values())
    # an edited claim the witnesses cannot show is not proven (another witness might), not refuted
    doc = d.document()
    doc["certificates"]["transient"]["peak"]["rho"] *= 0.9
    edited = {p.key: p for p in prove_document(doc).proofs}
    assert edited["exact.transient.peak.rho"].outcome is ProofOutcome.NOT_PROVEN
    doc = d.document()
    doc["certificates"]["transient"]["string"]["classes"][0]["gamma"] = 1.0
    edited = {p.key: p for p in prove_document(doc).proofs}
    assert edited["exact.transient.string.gains"].outcome is ProofOutcome.NOT_PROVEN
    # edited weights that no longer pay for a link are refuted: that is a claim about stored numbers
    doc = d.document()
    doc["certificates"]["transient"]["peak"]["weights"][0] *= 0.5
    edited = {p.key: p for p in prove_document(doc).proofs}
    assert edited["exact.transient.peak.weights"].outcome is ProofOutcome.REFUTED
    # the Lyapunov method's claim: one charpoly of the network's order, proven up to LYAPUNOV_ORDER
    tight = {p.key: p for p in designs["cycle_tight"].prove().proofs}
    assert tight["exact.transient.peak.lyapunov"].proven and tight["exact.transient.peak.rho"].proven
    import cdr_design.proof.transient as exact_transient

    monkeypatch.setattr(exact_transient, "LYAPUNOV_ORDER", 10)
    tight = {p.key: p for p in designs["cycle_tight"].prove().proofs}
    assert tight["exact.transient.peak"].outcome is ProofOutcome.NOT_PROVEN
    assert "network's order" in tight["exact.transient.peak"].detail


def test_the_simulation_reports_its_peak_beside_the_certified_rho(designs):
    d = designs["chain10_c1.1"]
    run = d.simulate(horizon=20.0)
    check = next(c for c in run.checks if c.key == "sim.transient")
    assert check.status.value == "ok" and check.bound == d.document()["certificates"]["transient"]["peak"]["rho"]
    norm, peak = run.error_transient
    assert check.value == pytest.approx(norm.max() / norm[0])
    assert [name for name, _ in __import__("cdr_design.simulation.plots").simulation.plots.iter_figures(
        run.spec, run)][-1] == "fig6_string.png"


def test_the_readme_numbers_of_the_30_path_and_the_100_chain():
    """README: the 30-follower double-integrator path at c = 1.1 peaks at 44.7 (numeric) with a
    certified bound of 6.8e3; the 100-chain's string_gain 1.1 gives c = 2.936."""
    d = cdr.design(_spec(_chain(31), 31, c=1.1))
    p = d.performance
    assert p.numeric_peak == pytest.approx(44.7, rel=2e-3)
    assert p.peak.rho == pytest.approx(6.8e3, rel=0.02)
    assert p.string.gammas[0] == pytest.approx(1.2793, abs=1e-4) and p.string.numeric[0] == pytest.approx(1.2780, abs=1e-4)
    chain = cdr.design(_spec(_chain(101), 101, string_gain=1.1))
    assert chain.c == pytest.approx(2.936, abs=1e-3)


def test_settle_raises_c_until_the_certified_time_meets_it_and_the_network_settles_by_then():
    """design.settle: 60 s on the 30-path (default c: certified 115 s): c is raised, the
    certified time is at most 60 s, the verifier accepts it, and a simulation of 60 s (an
    independent computation) reaches the tolerance."""
    d = cdr.design(_spec(_chain(31), 31, settle=60))
    assert d.performance.settle.time <= 60 and d.c > 1.1 and d.certificate.ok
    assert d.c == pytest.approx(3.633, abs=2e-3)  # README and docs/maths.md M21 (i')
    assert d.certificate.get("transient.settle_objective").status.value == "ok"
    run = d.simulate(horizon=60.0)
    assert run.checks[0].key == "sim.consensus" and run.checks[0].status.value == "ok"
    with pytest.raises(DesignError) as exc:
        cdr.design(_spec(_chain(31), 31, c=1.1, settle=60))
    assert exc.value.field == "design.settle" and "115" in exc.value.message


@pytest.mark.parametrize("value", [0, -1.0, "soon", True, 1e7])
def test_settle_bad_input(value):
    with pytest.raises(SpecError) as exc:
        _spec(_chain(5), 5, settle=value)
    assert exc.value.field == "design.settle"


def test_settle_refused_with_fastest():
    with pytest.raises(SpecError) as exc:
        _spec(_chain(5), 5, c="fastest", settle=30)
    assert exc.value.field == "design.settle" and "fastest" in exc.value.message


@pytest.mark.parametrize("x, want", [(2.93512, 2.936), (7.8789999, 7.879), (0.0012345, 0.001235), (9.9999, 10.0),
                                     (4.037, 4.037), (1234567.0, 1235000.0)])
def test_a_searched_c_is_four_digits_as_written_and_never_below_the_search(x, want):
    from cdr_design.synthesis.string_gain import four_digits_up

    got = four_digits_up(x)
    assert got == want and got >= x and repr(got) == repr(want)
