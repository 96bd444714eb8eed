"""The certificate checker: honest documents pass, tampered ones fail the named check,
and each bound is tight (moved a hair past its bound, the check fails)."""

import copy

import numpy as np
import pytest

from cdr_design.certify.checks import check_document
from cdr_design.design.observer import augmented
from cdr_design.certify.evidence import Status
from cdr_design.certify.verify import check_gains
from cdr_design.errors import SpecError
from cdr_design.gains.writer import write_json_atomic
from cdr_design.spec import parse_spec


def failed_keys(doc):
    spec = parse_spec(doc["spec"])
    return {c.key for c in check_document(doc, spec).failed}


def refusal(doc):
    """The SpecError (exit 2) that check_document raises on a malformed document."""
    with pytest.raises(SpecError) as err:
        check_document(doc, parse_spec(doc["spec"]))
    return err.value




def recompute_abscissa(doc):
    """Store the error-dynamics abscissa for the document's (edited) c: a consistent edit."""
    spec = parse_spec(doc["spec"])
    A_H, H = augmented(spec.system.A, spec.system.D, spec.system.S)
    G = np.vstack([doc["gains"]["G_x"], doc["gains"]["G_w"]])
    adj = spec.graph.adjacency().toarray()
    lap = np.diag(adj.sum(1)) - adj
    if spec.design.mode.value == "leader-follower":
        lam = np.linalg.eigvals(np.delete(np.delete(lap, spec.design.leader, 0), spec.design.leader, 1))
    else:
        lam = np.linalg.eigvals(lap)
        lam = np.delete(lam, np.argmin(np.abs(lam)))
    c = doc["gains"]["c"]
    doc["certificates"]["error_dynamics"]["spectral_abscissa"] = max(
        np.linalg.eigvals(A_H - c * l * G @ H).real.max() for l in lam)


def test_honest_documents_pass_after_a_json_round_trip(docs, tmp_path):
    """Written to disk and read back strictly, every config's document passes; nothing is
    skipped on these small graphs, and the informational sections are listed as such."""
    for name, doc in docs.items():
        ver = check_gains(write_json_atomic(tmp_path / f"{name}.json", doc))
        assert ver.ok and not [c.key for c in ver.checks if c.failed], name
        statuses = {c.key: c.status for c in ver.checks}
        assert Status.SKIP not in statuses.values(), name
        assert statuses["info:margins"] is Status.INFO and statuses["info:notes"] is Status.INFO
        assert statuses["provenance.spec_sha256"] is Status.PASS


def fifth_digit(x):
    """Change x in its fifth significant digit."""
    exponent = np.floor(np.log10(abs(x)))
    return x + 10.0 ** (exponent - 4)


def test_q_changed_in_fifth_digit_fails(yf22):
    q = yf22["certificates"]["observer"]["Q"]
    q[0][0] = fifth_digit(q[0][0])
    assert "observer.G" in failed_keys(yf22)


def test_q_off_diagonal_changed_fails_symmetry(yf22):
    q = yf22["certificates"]["observer"]["Q"]
    q[0][1] = fifth_digit(q[0][1])
    assert {"observer.Q_symmetric", "observer.G"} <= failed_keys(yf22)


def set_c(doc, c):
    """Change c in the gains and in the embedded spec alike (a consistent edit)."""
    doc["gains"]["c"] = c
    doc["spec"]["design"]["c"] = c


def test_c_below_c_min_fails(yf22):
    set_c(yf22, 9.0)
    recompute_abscissa(yf22)
    assert failed_keys(yf22) == {"coupling"}


def test_gains_c_must_be_the_specs_c(yf22):
    yf22["gains"]["c"] = 20.0  # certified, but not the problem's c = 10
    recompute_abscissa(yf22)
    assert failed_keys(yf22) == {"gains.c"}


def test_default_c_must_be_1_1_c_min(docs):
    doc = copy.deepcopy(docs["lemma3_counterexample"])  # design.c omitted
    doc["gains"]["c"] *= 1.01
    recompute_abscissa(doc)
    assert failed_keys(doc) == {"gains.c"}


@pytest.mark.parametrize("edit, key", [
    (lambda d: d["certificates"]["graph"].__setitem__("c_min", 1.0), "graph.c_min"),
    (lambda d: d["certificates"]["graph"].__setitem__("recipe", "transpose"), "lemma3.P_recipe"),
    (lambda d: d["certificates"]["graph"].__setitem__("recipe", "transpose"), "lemma3.recipe"),
    (lambda d: d["gains"]["F"][0].__setitem__(1, 1e-10), "gains.F"),
    (lambda d: d["gains"]["K"][0].__setitem__(0, 1e-10), "gains.K"),
])
def test_small_or_structural_tampering_fails(yf22, edit, key):
    edit(yf22)
    assert key in failed_keys(yf22)


def test_adaptive_c0_must_be_the_specs(docs):
    doc = copy.deepcopy(docs["yf22_adaptive"])
    doc["gains"]["c0"] = 2.0
    assert failed_keys(doc) == {"gains.c0", "graph.c0"}


@pytest.mark.parametrize("path, key", [
    (("gains", "G_x", 1, 2), "observer.G"),
    (("gains", "G_w", 0, 0), "observer.G"),
    (("gains", "F", 0, 1), "gains.F.matched"),
    (("gains", "K", 0, 0), "gains.K"),
])
def test_edited_gain_fails(yf22, path, key):
    node = yf22
    for part in path[:-1]:
        node = node[part]
    node[path[-1]] = node[path[-1]] + 0.01
    assert key in failed_keys(yf22)


@pytest.mark.parametrize("section, key", [("certificates", "observer"), ("gains", "c"),
                                          ("gains", "G_w"), ("certificates", "graph"),
                                          ("certificates", "error_dynamics"), ("provenance", "solver")])
def test_missing_key_is_malformed_naming_it(yf22, section, key):
    """A document without a required key is not a cdr-gains document: exit 2, the field named."""
    del yf22[section][key]
    err = refusal(yf22)
    assert err.field == f"{section}.{key}" and err.exit_code == 2
    assert "required key missing" in err.message


def test_unknown_recipe_is_malformed(yf22):
    yf22["certificates"]["graph"]["recipe"] = "bogus"
    assert refusal(yf22).field == "certificates.graph.recipe"


def test_lowered_p_fails_lemma3(yf22):
    yf22["certificates"]["graph"]["P"][1] *= 0.5
    assert {"lemma3.inequality", "lemma3.P_recipe"} <= failed_keys(yf22)


def test_tightness_r0(yf22):
    graph = yf22["certificates"]["graph"]
    lbar_sym_min = min(t["lambda_min"] for t in graph["tried"] if t["recipe"] == graph["recipe"])
    def set_r0(r0):  # a consistent edit: c_min and the tried entry follow r0
        graph["r0"] = graph["tried"][0]["r0"] = r0
        graph["c_min"] = graph["tried"][0]["c_min"] = 2 * max(graph["P"]) / r0

    set_r0(lbar_sym_min * (1 - 1e-9))
    assert failed_keys(yf22) == set()
    set_r0(lbar_sym_min * (1 + 1e-9))
    assert failed_keys(yf22) == {"lemma3.inequality"}


def test_tightness_c_leader_follower(yf22):
    graph = yf22["certificates"]["graph"]
    c_min = 2 * max(graph["P"]) / graph["r0"]
    for factor, failed in ((1 + 1e-12, set()), (1, {"coupling"}), (1 - 1e-12, {"coupling"})):
        set_c(yf22, c_min * factor)  # a zero margin (factor 1) is a failure
        recompute_abscissa(yf22)
        assert failed_keys(yf22) == failed, factor


def test_tightness_c_leaderless(docs):
    doc = copy.deepcopy(docs["yf22_leaderless"])
    alpha = doc["certificates"]["graph"]["alpha"]
    for factor, failed in ((1 + 1e-6, set()), (1, {"coupling"}), (1 - 1e-6, {"coupling"})):
        set_c(doc, factor / alpha)  # a zero margin (factor 1) is a failure
        recompute_abscissa(doc)
        assert failed_keys(doc) == failed, factor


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

    assert "observer.lmi" not in failed_keys(with_scale(lo * (1 - 1e-6)))
    assert "observer.lmi" in failed_keys(with_scale(hi * (1 + 1e-6)))


def test_adaptive_c0_must_be_positive(docs):
    doc = copy.deepcopy(docs["yf22_adaptive"])
    doc["gains"]["c0"] = 0.0
    assert "adaptive.c0_positive" in failed_keys(doc)


def test_leaderless_alpha_tampered(docs):
    doc = copy.deepcopy(docs["yf22_leaderless"])
    doc["certificates"]["graph"]["alpha"] *= 1.001
    assert "graph.alpha" in failed_keys(doc)


def test_an_unresolvable_error_abscissa_is_skipped_not_a_veto():
    """Found in review: weights from 1e-6 to 1e6 need c = 1.3e6, where the abscissa (-0.43)
    is inside its rounding bound (about 3).  The exact check is a cross-check of the
    Lyapunov certificate and must not veto it: it is skipped, and the design stands."""
    from conftest import ROOT
    from cdr_design.certify.evidence import Status
    from cdr_design.pipeline import design
    from cdr_design.spec import load_spec

    d = design(load_spec(ROOT / "tests" / "data" / "wide_weights_lf40.yaml"))
    check = d.certificate.get("error_dynamics")
    assert check.status is Status.SKIP
    assert "not resolvable in floating point at this scale" in check.detail
    assert d.certificate.get("coupling").status is Status.PASS  # Theorem 6 certifies c
    assert d.c > 1e5
