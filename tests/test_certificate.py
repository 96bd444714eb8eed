"""The certificate checker: honest documents pass, tampered ones fail the named check,
and each bound is tight (moved a hair past its bound, the check fails)."""

import copy

import numpy as np
import pytest

from cdr_design.certify.checks import check_document
from cdr_design.design.observer import augmented
from cdr_design.spec import parse_spec


def failed_names(doc):
    spec = parse_spec(doc["spec"])
    return {c.name for c in check_document(doc, spec).failed}


@pytest.fixture(scope="module")
def docs(config_designs):
    return {name: d.document() for name, d in config_designs.items()}


@pytest.fixture
def yf22(docs):
    return copy.deepcopy(docs["yf22"])


def test_honest_documents_pass(docs):
    for name, doc in docs.items():
        assert failed_names(doc) == set(), name


def fifth_digit(x):
    """Change x in its fifth significant digit."""
    exponent = np.floor(np.log10(abs(x)))
    return x + 10.0 ** (exponent - 4)


def test_q_changed_in_fifth_digit_fails(yf22):
    q = yf22["certificates"]["observer"]["Q"]
    q[0][0] = fifth_digit(q[0][0])
    assert "G = Q^-1 H' (G_x, G_w)" in failed_names(yf22)


def test_q_off_diagonal_changed_fails_symmetry(yf22):
    q = yf22["certificates"]["observer"]["Q"]
    q[0][1] = fifth_digit(q[0][1])
    assert {"Q symmetric", "G = Q^-1 H' (G_x, G_w)"} <= failed_names(yf22)


def set_c(doc, c):
    """Change c in the gains and in the embedded spec alike (a consistent edit)."""
    doc["gains"]["c"] = c
    doc["spec"]["design"]["c"] = c


def test_c_below_c_min_fails(yf22):
    set_c(yf22, 9.0)
    assert failed_names(yf22) == {"Theorem 6: c >= 2 p_max / r0"}


def test_gains_c_must_be_the_specs_c(yf22):
    yf22["gains"]["c"] = 20.0  # certified, but not the problem's c = 10
    assert failed_names(yf22) == {"gains.c is what the spec gives"}


def test_default_c_must_be_1_1_c_min(docs):
    doc = copy.deepcopy(docs["lemma3_counterexample"])  # design.c omitted
    doc["gains"]["c"] *= 1.01
    assert failed_names(doc) == {"gains.c is what the spec gives"}


@pytest.mark.parametrize("edit, name", [
    (lambda d: d["certificates"]["graph"].__setitem__("c_min", 1.0), "certificates.graph.c_min reproduced"),
    (lambda d: d["certificates"]["graph"].__setitem__("recipe", "bogus"), "certificates.graph.recipe known"),
    (lambda d: d["certificates"]["graph"].__setitem__("recipe", "transpose"), "P reproduced from its recipe"),
    (lambda d: d.pop("margins"), "margins present"),
    (lambda d: d["provenance"].pop("solver"), "provenance.solver present"),
    (lambda d: d["gains"]["F"][0].__setitem__(1, 1e-10), "gains.F is the spec's F"),
    (lambda d: d["gains"]["K"][0].__setitem__(0, 1e-10), "gains.K is what design.K gives"),
])
def test_small_or_structural_tampering_fails(yf22, edit, name):
    edit(yf22)
    assert name in failed_names(yf22)


def test_adaptive_c0_must_be_the_specs(docs):
    doc = copy.deepcopy(docs["yf22_adaptive"])
    doc["gains"]["c0"] = 2.0
    assert failed_names(doc) == {"gains.c0 is design.c0"}


@pytest.mark.parametrize("path, name", [
    (("gains", "G_x", 1, 2), "G = Q^-1 H' (G_x, G_w)"),
    (("gains", "G_w", 0, 0), "G = Q^-1 H' (G_x, G_w)"),
    (("gains", "F", 0, 1), "D = B F (gains.F)"),
    (("gains", "K", 0, 0), "gains.K is what design.K gives"),
])
def test_edited_gain_fails(yf22, path, name):
    node = yf22
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = node[path[-1]] + 0.01
    assert name in failed_names(yf22)


@pytest.mark.parametrize("section, key", [("certificates", "observer"), ("gains", "c"),
                                          ("gains", "G_w"), ("certificates", "graph")])
def test_missing_key_fails_naming_it(yf22, section, key):
    del yf22[section][key]
    names = failed_names(yf22)
    assert any(n.endswith("present") and key in n for n in names), names


def test_lowered_p_fails_lemma3(yf22):
    yf22["certificates"]["graph"]["P"][1] *= 0.5
    assert {"Lemma 3: P Lbar + Lbar' P >= r0 I", "P reproduced from its recipe"} <= failed_names(yf22)


def test_tightness_r0(yf22):
    graph = yf22["certificates"]["graph"]
    lbar_sym_min = min(t["lambda_min"] for t in graph["tried"] if t["recipe"] == graph["recipe"])
    def set_r0(r0):  # a consistent edit: c_min follows r0
        graph["r0"] = r0
        graph["c_min"] = 2 * max(graph["P"]) / r0

    set_r0(lbar_sym_min * (1 - 1e-9))
    assert failed_names(yf22) == set()
    set_r0(lbar_sym_min * (1 + 1e-9))
    assert failed_names(yf22) == {"Lemma 3: P Lbar + Lbar' P >= r0 I"}


def test_tightness_c_leader_follower(yf22):
    graph = yf22["certificates"]["graph"]
    c_min = 2 * max(graph["P"]) / graph["r0"]
    set_c(yf22, c_min * (1 + 1e-12))
    assert failed_names(yf22) == set()
    set_c(yf22, c_min)  # a zero margin is a failure
    assert failed_names(yf22) == {"Theorem 6: c >= 2 p_max / r0"}
    set_c(yf22, c_min * (1 - 1e-12))
    assert failed_names(yf22) == {"Theorem 6: c >= 2 p_max / r0"}


def test_tightness_c_leaderless(docs):
    doc = copy.deepcopy(docs["yf22_leaderless"])
    alpha = doc["certificates"]["graph"]["alpha"]
    set_c(doc, (1 + 1e-6) / alpha)
    assert failed_names(doc) == set()
    set_c(doc, 1 / alpha)  # a zero margin is a failure
    assert failed_names(doc) == {"Theorem 4: c alpha >= 1"}
    set_c(doc, (1 - 1e-6) / alpha)
    assert failed_names(doc) == {"Theorem 4: c alpha >= 1"}


def test_tightness_lmi(docs):
    """Scale Q until lambda_max(Q A_H + A_H' Q - 2 H'H) crosses 0; the LMI check must follow."""
    doc = copy.deepcopy(docs["yf22"])
    spec = parse_spec(doc["spec"])
    A_H, H = augmented(spec.system.A, spec.system.D, spec.system.S)
    Q0 = np.array(doc["certificates"]["observer"]["Q"])

    def lmax(scale):
        Q = scale * Q0
        M = Q @ A_H + A_H.T @ Q - 2 * H.T @ H
        return np.linalg.eigvalsh((M + M.T) / 2).max()

    lo, hi = 1.0, 2.0
    while lmax(hi) < 0:
        hi *= 2
    for _ in range(200):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if lmax(mid) < 0 else (lo, mid)
    n = spec.system.n

    def with_scale(scale):
        d = copy.deepcopy(doc)
        Q = scale * Q0
        G = np.linalg.solve(Q, H.T)
        d["certificates"]["observer"].update(Q=Q.tolist(), lmi_max_eig=float(lmax(scale)),
                                             Q_min_eig=float(np.linalg.eigvalsh(Q).min()))
        d["gains"].update(G_x=G[:n].tolist(), G_w=G[n:].tolist())
        return d

    lmi = "LMI (4): Q A_H + A_H' Q - 2 H'H < 0"
    assert lmi not in failed_names(with_scale(lo * (1 - 1e-6)))
    assert lmi in failed_names(with_scale(hi * (1 + 1e-6)))


def test_adaptive_c0_must_be_positive(docs):
    doc = copy.deepcopy(docs["yf22_adaptive"])
    doc["gains"]["c0"] = 0.0
    assert "Theorem 5: c0 > 0" in failed_names(doc)


def test_leaderless_alpha_tampered(docs):
    doc = copy.deepcopy(docs["yf22_leaderless"])
    doc["certificates"]["graph"]["alpha"] *= 1.001
    assert "certificates.graph.alpha reproduced" in failed_names(doc)
