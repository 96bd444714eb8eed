"""The certificate checker: honest documents pass, tampered ones fail the named check,
and each bound is tight (moved a hair past its bound, the check fails)."""

import copy

import numpy as np
import pytest

from cdr_design.certify.checks import check_document
from cdr_design.synthesis.observer import augmented
from cdr_design.certify.evidence import Status
from cdr_design.certify.verify import check_gains
from cdr_design.errors import SpecError
from cdr_design.files import write_json_atomic
from cdr_design.spec import Coupling, Mode, parse_spec
from cdr_design.synthesis.coupling import c_rtol


def failed_keys(doc):
    """The failed checks but the transient ones: those claims are made at the stored c, so an
    edit of c breaks them too, by design (they have their own tests, test_transient.py)."""
    spec = parse_spec(doc["spec"])
    return {c.key for c in check_document(doc, spec).failed if not c.key.startswith("transient.")}


def refusal(doc):
    """The SpecError (exit 2) that check_document raises on a malformed document."""
    with pytest.raises(SpecError) as err:
        check_document(doc, parse_spec(doc["spec"]))
    return err.value




@pytest.fixture(scope="module")
def routed():
    """Real designs with an explicit ``design.coupling``: {(config, route): document}.  With one
    route requested, only that route is claimed, so its bound can be moved on its own."""
    from conftest import load_config
    from cdr_design.pipeline import design

    out = {}
    for name in ("yf22", "yf22_leaderless", "lemma3_counterexample"):
        for route in (Coupling.LEMMA3, Coupling.SPECTRAL):
            spec = load_config(name)
            spec["design"]["coupling"] = route.value
            out[name, route] = design(parse_spec(spec)).document()
    return out


def routed_doc(routed, name, route):
    doc = copy.deepcopy(routed[name, route])
    assert list(doc["certificates"]["coupling"]["claims"]) == [route.value]  # the premise
    return doc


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


# cdr-gains/1's "c below c_min fails" (and its tightness) is tested on the release-1 files
# in test_legacy_format.py; here each /2 route is held to its own c_min.


def test_c_below_lemma3_c_min_fails_the_lemma3_claim(routed):
    doc = routed_doc(routed, "yf22", Coupling.LEMMA3)
    set_c(doc, 9.0)  # below 2 p_max / r0 = 9.31
    assert failed_keys(doc) == {"coupling.lemma3.c"}


def test_c_below_spectral_c_min_fails_the_spectral_claim(routed):
    doc = routed_doc(routed, "yf22", Coupling.SPECTRAL)
    set_c(doc, 5.0)  # below 1 / lower = 5.53
    assert failed_keys(doc) == {"coupling.spectral.c"}


def test_c_below_every_route_fails_the_claims(yf22):
    """design.coupling auto: c = 5 is below lemma3's 9.31 and the spectral 5.53; the stored
    claims (made for c = 10) fail, whatever the exact route says at c = 5."""
    set_c(yf22, 5.0)
    failed = failed_keys(yf22)
    assert {"coupling.lemma3.c", "coupling.spectral.c"} <= failed
    assert not check_document(yf22, parse_spec(yf22["spec"])).ok


def test_auto_c_below_lemma3_is_fine_when_another_route_certifies_it(routed):
    """In /2, graph.c_min is lemma3's only: c may lie below it when spectral certifies c."""
    doc = routed_doc(routed, "yf22", Coupling.SPECTRAL)
    set_c(doc, 9.0)  # below lemma3's 9.31, above 1 / lower = 5.53
    assert doc["gains"]["c"] < doc["certificates"]["graph"]["c_min"]
    assert failed_keys(doc) == set()


@pytest.mark.parametrize("route", [Coupling.LEMMA3, Coupling.SPECTRAL])
def test_gains_c_must_be_the_specs_c(routed, route):
    doc = routed_doc(routed, "yf22", route)
    doc["gains"]["c"] = 20.0  # certified, but not the problem's c = 10
    assert failed_keys(doc) == {"gains.c"}


@pytest.mark.parametrize("route", [Coupling.LEMMA3, Coupling.SPECTRAL])
def test_default_c_must_be_1_1_c_min(routed, route):
    doc = routed_doc(routed, "lemma3_counterexample", route)  # design.c omitted
    doc["gains"]["c"] *= 1.01
    assert failed_keys(doc) == {"gains.c"}


@pytest.mark.parametrize("edit, key", [
    (lambda d: d["certificates"]["graph"].__setitem__("c_min", 1.0), "coupling.lemma3.c_min"),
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
                                          ("certificates", "coupling"), ("certificates", "decay"),
                                          ("provenance", "solver")])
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


def test_tightness_r0(routed):
    doc = routed_doc(routed, "yf22", Coupling.LEMMA3)
    graph = doc["certificates"]["graph"]
    claim = doc["certificates"]["coupling"]["claims"]["lemma3"]
    lbar_sym_min = min(t["lambda_min"] for t in graph["tried"] if t["recipe"] == graph["recipe"])

    def set_r0(r0):  # a consistent edit: c_min, the tried entry and the lemma3 claim follow r0
        graph["r0"] = graph["tried"][0]["r0"] = r0
        graph["c_min"] = graph["tried"][0]["c_min"] = claim["c_min"] = 2 * max(graph["P"]) / r0

    set_r0(lbar_sym_min * (1 - 1e-9))
    assert failed_keys(doc) == set()
    set_r0(lbar_sym_min * (1 + 1e-9))
    assert failed_keys(doc) == {"lemma3.inequality"}


def test_tightness_c_leader_follower(routed):
    doc = routed_doc(routed, "yf22", Coupling.LEMMA3)
    graph = doc["certificates"]["graph"]
    c_min = 2 * max(graph["P"]) / graph["r0"]
    for factor, failed in ((1 + 1e-12, set()), (1, {"coupling.lemma3.c"}), (1 - 1e-12, {"coupling.lemma3.c"})):
        set_c(doc, c_min * factor)  # a zero margin (factor 1) is a failure
        assert failed_keys(doc) == failed, factor


def test_tightness_c_leaderless(routed):
    doc = routed_doc(routed, "yf22_leaderless", Coupling.LEMMA3)
    alpha = doc["certificates"]["graph"]["alpha"]
    for factor, failed in ((1 + 1e-6, set()), (1, {"coupling.lemma3.c"}), (1 - 1e-6, {"coupling.lemma3.c"})):
        set_c(doc, factor / alpha)  # a zero margin (factor 1) is a failure
        assert failed_keys(doc) == failed, factor


@pytest.mark.parametrize("name", ["yf22", "yf22_leaderless", "lemma3_counterexample"])
def test_tightness_c_spectral(routed, name):
    """The spectral route: c must beat 1 / lower by more than c_rtol(mode, spectral) = 16 eps.
    c = (1 / lower)(1 + f) is rounded twice and c / c_min - 1 once more: at most a few eps of
    error in the computed margin, so f = 100 r passes, and f = r / 2 (margin 8 eps, less than
    r by 8 eps, more than the rounding) fails, as do a zero margin and a c below."""
    doc = routed_doc(routed, name, Coupling.SPECTRAL)
    mode = Mode(doc["mode"])
    r = c_rtol(mode, Coupling.SPECTRAL)
    assert 1e-15 < r < 1e-13  # a rounding tolerance, not a design margin
    c_min = 1.0 / doc["certificates"]["coupling"]["claims"]["spectral"]["lower"]
    for factor, failed in ((1 + 100 * r, set()), (1 + r / 2, {"coupling.spectral.c"}),
                           (1, {"coupling.spectral.c"}), (1 - 1e-12, {"coupling.spectral.c"})):
        set_c(doc, c_min * factor)
        assert failed_keys(doc) == failed, (factor - 1) / r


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


def test_a_huge_c_is_certified_not_vetoed_by_rounding():
    """Found in review: weights from 1e-6 to 1e6 need c near 1e6, where the numeric error
    abscissa (-0.43) is inside its rounding bound (about 3).  In cdr-gains/1 the exact
    cross-check was skipped there (that path is tested in test_legacy_format.py); in /2 the
    spectral route certifies c and the exact route proves a rate by the robust Lyapunov
    test, so the design stands and nothing is skipped."""
    from conftest import ROOT
    from cdr_design.pipeline import design
    from cdr_design.spec import load_spec

    d = design(load_spec(ROOT / "tests" / "data" / "wide_weights_lf40.yaml"))
    statuses = {c.key: c.status for c in d.certificate.checks}
    assert d.certificate.ok and Status.SKIP not in statuses.values()
    assert statuses["coupling.spectral.c"] is Status.PASS  # c beats 1 / lower
    assert statuses["coupling.exact.rate"] is Status.PASS
    doc = d.document()
    assert doc["certificates"]["coupling"]["claims"]["exact"]["rate"] > 0
    assert d.c > 1e5


# ------------------------------------------------------------- /2 keys that must be re-derived
# Found while porting these tests to cdr-gains/2 (verifier bugs, now fixed).


def test_graph_c_min_is_rederived_without_a_lemma3_claim(docs):
    doc = copy.deepcopy(docs["lemma3_counterexample"])  # auto: exact and spectral claimed, not lemma3
    assert "lemma3" not in doc["certificates"]["coupling"]["claims"]
    doc["certificates"]["graph"]["c_min"] = 1.0  # 2 p_max / r0 = 17.35
    assert failed_keys(doc)


@pytest.mark.parametrize("name", ["yf22", "yf22_leaderless"])
def test_graph_c_min_and_the_lemma3_claim_changed_together_fail(docs, name):
    doc = copy.deepcopy(docs[name])
    doc["certificates"]["graph"]["c_min"] = 1e-3
    doc["certificates"]["coupling"]["claims"]["lemma3"]["c_min"] = 1e-3
    assert failed_keys(doc)


def test_exact_claim_disc_count_is_informational(yf22):
    """How many rectangles the design's Lyapunov test used depends on its clustering; the
    verifier proves the rate again with its own, so the count is declared informational."""
    from cdr_design.gains.format import INFORMATIONAL

    assert "certificates.coupling.claims.exact.discs" in INFORMATIONAL
    yf22["certificates"]["coupling"]["claims"]["exact"]["discs"] += 1
    assert not failed_keys(yf22)


@pytest.mark.parametrize("end", ["lo", "hi"])
def test_fastest_search_interval_is_rechecked(docs, end):
    doc = copy.deepcopy(docs["yf22_fastest"])
    doc["certificates"]["coupling"]["fastest"][end] *= 2.0
    assert failed_keys(doc)


@pytest.mark.parametrize("name, claim", [("yf22", "lemma3"), ("yf22", "spectral"),
                                         ("lemma3_counterexample", "exact")])
def test_auto_must_claim_every_route_that_certifies_c(docs, name, claim):
    doc = copy.deepcopy(docs[name])
    assert doc["certificates"]["coupling"]["route"] != claim  # the route does not rest on it
    del doc["certificates"]["coupling"]["claims"][claim]
    assert failed_keys(doc)
