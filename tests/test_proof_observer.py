"""cdr_design.proof.observer and .feedback: exact proofs of the observer and the feedback
for the deployed gains (issue 8, sections 1 and 2).

Every verdict asserted here is exact (rational arithmetic); floats appear only to build a
perturbation or to show what a float check would have said, and then only with a margin
far above rounding (stated where used), never on the last bits.
"""

from __future__ import annotations

import copy
import json
from fractions import Fraction

import numpy as np
import pytest
from flint import fmpq, fmpq_mat

from cdr_design.gains.format import FORMAT, LEGACY_FORMAT
from cdr_design.files import json_text
from cdr_design.proof.feedback import prove_feedback
from cdr_design.proof.linalg import negative_definite, q, qmat
from cdr_design.proof.observer import basis, congruent_sign, exact_text, lmi_blocks, prove_observer, witness
from cdr_design.proof.outcome import ProofOutcome
from cdr_design.proof.rational import ExactProblem, exact_json, exact_problem, identity, zeros
from conftest import ROOT

DATA = ROOT / "tests" / "data"
LYAPUNOV = ("exact.observer.Q_positive", "exact.observer.lmi")


# ------------------------------------------------------------------ helpers


def by_key(proofs) -> dict:
    out = {p.key: p for p in proofs}
    assert len(out) == len(proofs), "duplicate keys"
    return out


def householder(v) -> fmpq_mat:
    """``I - 2 v v' / (v'v)``: an exactly orthogonal rational matrix."""
    v = qmat([[x] for x in v])
    return identity(v.nrows()) - (2 / (v.transpose() * v)[0, 0]) * (v * v.transpose())


def diag(values) -> fmpq_mat:
    out = fmpq_mat(len(values), len(values))
    for i, x in enumerate(values):
        out[i, i] = q(x)
    return out


def sub(M: fmpq_mat, rows, cols) -> fmpq_mat:
    return fmpq_mat(len(rows), len(cols), [M[i, j] for i in rows for j in cols])


def as_float(M: fmpq_mat) -> np.ndarray:
    """Each entry correctly rounded to a double (float(Fraction) is)."""
    return np.array([[float(x) for x in row] for row in as_fraction_rows(M)])


def problem(A_H: fmpq_mat, n: int, G: fmpq_mat, Q: fmpq_mat, *, fmt: str = LEGACY_FORMAT, rate=None,
            beta=None, A=None, B=None, K=None, F=None, D=None, decay=None) -> ExactProblem:
    """A planted ExactProblem: the observer part reads A_H, H, G, Q (and rate, beta); the
    feedback part A, B, K, F, D (and decay)."""
    k = A_H.nrows()
    H = fmpq_mat(n, k)
    for i in range(n):
        H[i, i] = 1
    observer = {"Q": [[Q[i, j] for j in range(k)] for i in range(k)]}
    if rate is not None:
        observer["rate"] = q(rate)
    certificates = {"observer": observer}
    if decay is not None:
        certificates["decay"] = {"feedback_rate": q(decay)}
    document = {"format": fmt, "spec": {"design": {} if beta is None else {"decay_rate": q(beta)}},
                "certificates": certificates}
    A = sub(A_H, range(n), range(n)) if A is None else A
    B = identity(n) if B is None else B
    K = zeros(B.ncols(), n) if K is None else K
    F = zeros(B.ncols(), k - n) if F is None else F
    return ExactProblem(A=A, B=B, S=sub(A_H, range(n, k), range(n, k)), D=B * F if D is None else D, A_H=A_H, H=H,
                        K=K, F=F, G=G, c=fmpq(10), c0=None, weights={}, N=1, leader=None, mode="leader-follower",
                        document=document)


def planted(m_eigs, q_eigs=(1, 2, 3, 5), *, n: int = 2, beta=0, **kw) -> ExactProblem:
    """k = 4, n = 2: Q = V diag(q_eigs) V' and A_H such that Q (A_H + beta I) + (A_H + beta I)' Q
    - 2 H'H = U diag(m_eigs) U' EXACTLY (U, V rational Householder reflections, a rational
    skew part W hides the symmetric construction): A_H = Q^-1 (T/2 + H'H + W) - beta I.
    G = Q^-1 H' exactly, so G_x = H Q^-1 H' is exactly symmetric and Q_e = Q."""
    V, U = householder([1, -2, 3, 1]), householder([2, 1, -1, 3])
    Q = V * diag(q_eigs) * V.transpose()
    T = U * diag(m_eigs) * U.transpose()
    W = qmat([[0, 1, -2, 3], [-1, 0, 4, -1], [2, -4, 0, 5], [-3, 1, -5, 0]]) / 7
    H = fmpq_mat(n, 4)
    for i in range(n):
        H[i, i] = 1
    A_H = Q.inv() * (T / 2 + H.transpose() * H + W) - q(beta) * identity(4)
    return problem(A_H, n, Q.inv() * H.transpose(), Q, beta=beta if beta else None, **kw)


def lmi(Q, A_H, H) -> fmpq_mat:
    QA = Q * A_H
    return QA + QA.transpose() - 2 * (H.transpose() * H)


# ------------------------------------------------------------------ the projection


def test_the_projection_closed_form_lands_exactly_on_the_affine_set_and_is_least():
    rng = np.random.default_rng(8)
    n, s = 3, 2
    k = n + s
    Gx = rng.integers(-9, 10, (n, n))
    Gx = Gx + Gx.T + 30 * np.eye(n, dtype=int)  # exactly symmetric (integers)
    G = qmat(np.vstack([Gx, rng.integers(-9, 10, (s, n))]).tolist()) / 7
    H = qmat(np.hstack([np.eye(n, dtype=int), np.zeros((n, s), dtype=int)]).tolist())
    X = rng.integers(-50, 50, (k, k))
    Q = qmat(X.tolist()) / 13  # not symmetric, far from the set
    Q_e, Delta = witness(Q, G, H)
    assert Q_e * G == H.transpose()  # exactly on the set
    assert Q_e == Q_e.transpose() and Delta == Delta.transpose()
    assert Q_e == (Q + Q.transpose()) / 2 + Delta
    # least in the Frobenius norm: Delta is orthogonal to every symmetric E with E G = 0
    Gp = (G.transpose() * G).inv() * G.transpose()
    P = identity(k) - G * Gp  # the projector onto range(G)'s complement
    for seed in range(3):
        Y = qmat(np.random.default_rng(seed).integers(-9, 10, (k, k)).tolist())
        E = P * (Y + Y.transpose()) * P
        assert E * G == zeros(k, n) and E != zeros(k, k)
        assert sum((Delta * E)[i, i] for i in range(k)) == 0
    # the identity needs G_x symmetric: with a nudged G_x the projection misses the set
    G2 = fmpq_mat(G)
    G2[0, 1] = G2[0, 1] + fmpq(1, 10 ** 15)
    Q_e2, _ = witness(Q, G2, H)
    assert Q_e2 * G2 != H.transpose()


def test_congruence_decides_like_the_whole_matrix():
    """The Schur-complement route through T = [G, N] gives the same verdict as the plain
    charpoly test on X, on definite, indefinite and singular planted matrices."""
    V = householder([1, 2, -1, 3])
    G = qmat([[3, 1], [1, 2], [1, -1], [2, 5]]) / 4
    T = basis(G)
    assert T.det() == (sub(G, range(2), range(2))).det()
    for eigs, definite in [((1, 2, 3, 4), True), ((1, 2, 3, "1e-13"), True), ((1, 2, 3, "-1e-13"), False),
                           ((1, 2, 3, 0), False), ((-1, 2, 3, 4), False)]:
        X = V * diag(eigs) * V.transpose()
        got = congruent_sign(X, T, 2, "X")
        assert got.holds is definite, (eigs, got.detail)
        assert negative_definite(-X).holds is definite
    semi = congruent_sign(V * diag((1, 2, 3, 0)) * V.transpose(), T, 2, "X", semidefinite=True)
    assert semi.holds
    assert not congruent_sign(V * diag((1, 2, 3, "-1e-30")) * V.transpose(), T, 2, "X", semidefinite=True).holds


def test_the_lmi_blocks_are_those_of_t_m_t(yf22_exact):
    """lmi_blocks computes T' M T from Q_e's last s columns only; on the paper's example
    (where the projection really moved Q) and at two rates it equals the congruence itself."""
    p = exact_problem(yf22_exact)
    Q_e, Delta = witness(qmat(p.document["certificates"]["observer"]["Q"]), p.G, p.H)
    assert Delta != zeros(6, 6)
    T, k, n = basis(p.G), 6, 4
    for rate in (fmpq(0), q(p.document["certificates"]["observer"]["rate"])):
        M = lmi(Q_e, p.A_H + rate * identity(k), p.H)
        C = T.transpose() * M * T
        C11, C12, C22 = lmi_blocks(Q_e, p.A_H, p.H, p.G, rate)
        assert C11 == sub(C, range(n), range(n)) and C12 == sub(C, range(n), range(n, k))
        assert C22 == sub(C, range(n, k), range(n, k))
        # C11 = G' M G is the same for every witness: Q_e + 5 P (P the projector onto range(G)'s
        # complement, P G = 0) is another point of the affine set, with the same C11
        Gt = p.G.transpose()
        P = identity(k) - p.G * (Gt * p.G).inv() * Gt
        other = Q_e + 5 * P
        assert other * p.G == p.H.transpose() and other != Q_e
        assert C11 == Gt * lmi(other, p.A_H + rate * identity(k), p.H) * p.G


# ------------------------------------------------------------------ planted observers


def test_planted_margins_one_e_minus_13_are_decided_exactly():
    good = by_key(prove_observer(planted((-1, -2, -3, "-1e-13"))))
    assert all(p.outcome is ProofOutcome.PROVEN for p in good.values()), {k: p.detail for k, p in good.items()}
    assert "0 exactly" not in good["exact.observer.lmi"].detail
    bad = by_key(prove_observer(planted((-1, -2, -3, "1e-13"))))
    assert bad["exact.observer.Q_positive"].outcome is ProofOutcome.PROVEN
    assert bad["exact.observer.lmi"].outcome is ProofOutcome.REFUTED
    assert bad["exact.observer.lmi"].detail.startswith("lambda_max(M) >= 0")
    assert "exact sign" in bad["exact.observer.lmi"].detail
    # the same on Q's side
    q_good = by_key(prove_observer(planted((-1, -2, -3, -4), (1, 2, 3, "1e-13"))))
    assert q_good["exact.observer.Q_positive"].outcome is ProofOutcome.PROVEN
    q_bad = by_key(prove_observer(planted((-1, -2, -3, -4), (1, 2, 3, "-1e-13"))))
    assert q_bad["exact.observer.Q_positive"].outcome is ProofOutcome.REFUTED
    assert q_bad["exact.observer.Q_positive"].detail.startswith("lambda_min(Q_e) <= 0")


def test_an_exactly_singular_q_is_refuted():
    # Q = V diag(1, 2, 3, 0) V' with V fixing e1, e2: H' lies in range(Q), so Q G = H' has the
    # exact solution G = [I; 0] and the stored Q is already on the affine set
    V = householder([0, 0, 1, 2])
    Q = V * diag((1, 2, 3, 0)) * V.transpose()
    assert Q.det() == 0
    G = qmat([[1, 0], [0, fmpq(1, 2)], [0, 0], [0, 0]])
    A_H = qmat([[-1, 0, 1, 0], [0, -1, 0, 1], [0, 0, 0, 1], [0, 0, -1, 0]])
    p = problem(A_H, 2, G, Q)
    assert Q * G == p.H.transpose()
    got = by_key(prove_observer(p))
    assert got["exact.observer.witness"].outcome is ProofOutcome.PROVEN
    assert "Delta = 0 exactly" in got["exact.observer.witness"].detail
    assert got["exact.observer.Q_positive"].outcome is ProofOutcome.REFUTED
    assert "0 exactly" in got["exact.observer.Q_positive"].detail


def test_an_lmi_that_floats_call_negative_definite_is_refuted():
    """M = U diag(-1, -2, -3, +1e-20) U' exactly (Q = I, G = H'): the floats of the data
    (A_H rounded entry by entry to the nearest double, as a float verifier reads it)
    make an LMI that is exactly negative definite, with lambda_max in (-1e-16, 0); the
    data themselves do not."""
    U = householder([1, 1, 4, 4])  # one of many; found by trying small integer vectors
    T = U * diag((-1, -2, -3, "1e-20")) * U.transpose()
    H = qmat([[1, 0, 0, 0], [0, 1, 0, 0]])
    W = qmat([[0, 1, -2, 3], [-1, 0, 4, -1], [2, -4, 0, 5], [-3, 1, -5, 0]]) / 7
    A_H = T / 2 + H.transpose() * H + W
    assert lmi(identity(4), A_H, H) == T
    # what floats see: each entry of A_H correctly rounded (float(Fraction) is), then the LMI exactly
    rounded = qmat([[float(x) for x in row] for row in as_fraction_rows(A_H)])
    M_float = lmi(identity(4), rounded, H)
    assert negative_definite(M_float).holds  # the float data's LMI IS negative definite ...
    assert not negative_definite(M_float + q("1e-16") * identity(4)).holds  # ... by less than 1e-16
    lam = np.linalg.eigvalsh(as_float(M_float)).max()
    assert abs(lam) < 1e-14  # and a float eigensolver cannot resolve its sign (noise ~ 1e-16)
    got = by_key(prove_observer(problem(A_H, 2, H.transpose(), identity(4))))
    assert got["exact.observer.Q_positive"].outcome is ProofOutcome.PROVEN
    assert got["exact.observer.lmi"].outcome is ProofOutcome.REFUTED
    assert got["exact.observer.lmi"].detail.startswith("lambda_max(M) >= 0")


def as_fraction_rows(M: fmpq_mat):
    return [[Fraction(int(M[i, j].p), int(M[i, j].q)) for j in range(M.ncols())] for i in range(M.nrows())]


def test_a_singular_g_x_is_refuted_and_nothing_after_it_is_proven():
    p = planted((-1, -2, -3, -4))
    G = fmpq_mat(p.G)
    for i in range(4):
        G[i, 1] = G[i, 0] * 3  # rank 1
    got = by_key(prove_observer(_with(p, G=G)))
    assert got["exact.observer.G_x_invertible"].outcome is ProofOutcome.REFUTED
    assert "det(G_x) = 0 exactly" in got["exact.observer.G_x_invertible"].detail
    assert all(got[k].outcome is ProofOutcome.NOT_PROVEN for k in LYAPUNOV)


def _with(p: ExactProblem, **changes) -> ExactProblem:
    fields = {f: getattr(p, f) for f in p.__dataclass_fields__}
    fields.update(changes)
    return ExactProblem(**fields)


def test_a_stored_rate_is_proven_up_to_its_exact_bound_and_refuted_above():
    """A_H built so that Q (A_H + 0.5 I) + (A_H + 0.5 I)' Q - 2 H'H = U diag(-1, -2, -3, 0) U':
    the rate 1/2 is exactly the boundary (semidefinite), so it is proven; 1/2 + 1e-15 refuted."""
    base = planted((-1, -2, -3, 0), beta=fmpq(1, 2))
    assert by_key(prove_observer(base))["exact.observer.lmi"].outcome is ProofOutcome.REFUTED  # singular: not < 0
    on = by_key(prove_observer(_with(base, document={**base.document, "format": FORMAT, "spec": {"design": {}},
                                                     "certificates": {"observer": {**base.document[
                                                         "certificates"]["observer"], "rate": fmpq(1, 2)}}})))
    assert on["exact.observer.lmi"].outcome is ProofOutcome.PROVEN  # beta = 0: M_0 = M_rho - Q < 0
    assert on["exact.observer.rate"].outcome is ProofOutcome.PROVEN
    above = by_key(prove_observer(_with(base, document={**base.document, "format": FORMAT, "spec": {"design": {}},
                                                        "certificates": {"observer": {**base.document[
                                                            "certificates"]["observer"],
                                                            "rate": q("0.500000000000001")}}})))
    assert above["exact.observer.rate"].outcome is ProofOutcome.REFUTED
    assert above["exact.observer.rate"].detail.startswith("lambda_max(M_rho) > 0")


# ------------------------------------------------------------------ designed documents


def exact_doc(document: dict, *, symmetrise: bool) -> dict:
    """The float document as written, G_x symmetrised as floats when asked (what cdr-design
    will write), read back exactly."""
    doc = json.loads(json_text(document))
    if symmetrise:
        Gx = doc["gains"]["G_x"]
        doc["gains"]["G_x"] = [[(Gx[i][j] + Gx[j][i]) / 2 for j in range(len(Gx))] for i in range(len(Gx))]
    return exact_json(json.dumps(doc))


CONFIG_NAMES = ["lemma3_counterexample", "oscillators", "platoon40", "yf22", "yf22_adaptive", "yf22_fastest",
                "yf22_leaderless"]


@pytest.mark.parametrize("name", CONFIG_NAMES)
def test_every_shipped_design_is_proven_once_g_x_is_symmetric(config_designs, name):
    doc = config_designs[name].document()
    p = exact_problem(exact_doc(doc, symmetrise=True))
    observer, feedback = by_key(prove_observer(p)), by_key(prove_feedback(p))
    assert all(x.outcome is ProofOutcome.PROVEN for x in [*observer.values(), *feedback.values()]), \
        {k: x.detail for k, x in {**observer, **feedback}.items() if not x.proven}
    assert ("exact.observer.rate" in observer) is (doc["format"] == FORMAT)
    assert ("exact.feedback.rate" in feedback) is ("decay" in doc["certificates"])
    assert ("exact.feedback.decay_rate" in feedback) is (p.beta != 0)
    if doc["mode"] == "adaptive":
        assert "exact.feedback.rate" not in feedback
    # the projection only repairs rounding: it moves Q by a few units of the last place
    moved = observer["exact.observer.witness"].detail
    if "Delta = 0 exactly" not in moved:
        rel = float(moved.rsplit("= ", 1)[1].split(",")[1].split()[0])
        assert 0 < rel < 1e-12


@pytest.mark.parametrize("name", CONFIG_NAMES)
def test_an_unsymmetrised_g_x_is_not_proven_and_says_by_how_much(config_designs, name):
    doc = exact_doc(config_designs[name].document(), symmetrise=False)
    p = exact_problem(doc)
    Gx = p.H * p.G
    asym = max(abs(x) for x in (Gx - Gx.transpose()).entries())
    observer = by_key(prove_observer(p))
    if asym == 0:  # a design whose G_x happens to round symmetrically is provable as it is
        assert all(x.proven for x in observer.values())
        return
    sym = observer["exact.observer.G_x_symmetric"]
    assert sym.outcome is ProofOutcome.NOT_PROVEN and exact_text(asym) in sym.detail
    assert all(observer[k].outcome is ProofOutcome.NOT_PROVEN for k in LYAPUNOV)
    assert all(x.proven for x in prove_feedback(p))


@pytest.fixture(scope="module")
def yf22_exact(config_designs) -> dict:
    return exact_doc(config_designs["yf22"].document(), symmetrise=True)


def perturbed(doc: dict, scale: float, seed: int = 12) -> dict:
    """G + scale * max|G| * E, E random with entries in [-1, 1] and E_x symmetric (so G_x stays
    exactly symmetric), applied as floats and written as the JSON a document would hold."""
    rng = np.random.default_rng(seed)
    Gx = np.array([[float(x) for x in r] for r in doc["gains"]["G_x"]])
    Gw = np.array([[float(x) for x in r] for r in doc["gains"]["G_w"]])
    big = max(abs(Gx).max(), abs(Gw).max())
    E = rng.uniform(-1, 1, Gx.shape)
    Gx2 = Gx + scale * big * (E + E.T) / 2
    Gx2 = (Gx2 + Gx2.T) / 2
    Gw2 = Gw + scale * big * rng.uniform(-1, 1, Gw.shape)
    out = copy.deepcopy(doc)
    out["gains"]["G_x"], out["gains"]["G_w"] = Gx2.tolist(), Gw2.tolist()
    return exact_json(json.dumps(_floats(out)))


def _floats(x):
    if isinstance(x, fmpq):
        return float(Fraction(int(x.p), int(x.q))) if x.q != 1 else int(x.p)
    if isinstance(x, dict):
        return {k: _floats(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_floats(v) for v in x]
    return x


def float_margins(p: ExactProblem) -> tuple[float, float]:
    """(lambda_min(Q_e), lambda_max(M(Q_e))) in floats, for a scale where they are far from 0."""
    Q_e, _ = witness(qmat(p.document["certificates"]["observer"]["Q"]), p.G, p.H)
    Qf, Af = as_float(Q_e), as_float(p.A_H)
    Hf = as_float(p.H)
    M = Qf @ Af + Af.T @ Qf - 2 * Hf.T @ Hf
    return float(np.linalg.eigvalsh(Qf).min()), float(np.linalg.eigvalsh(M).max())


def test_g_perturbed_in_the_12th_digit_is_still_proven(yf22_exact):
    doc = perturbed(yf22_exact, 1e-12)
    p = exact_problem(doc)
    assert p.G != exact_problem(yf22_exact).G
    got = by_key(prove_observer(p))
    assert all(x.proven for x in got.values()), {k: x.detail for k, x in got.items()}
    rel = float(got["exact.observer.witness"].detail.split(", ")[1].split()[0])
    assert 1e-14 < rel < 1e-9  # the projection absorbed a real move, of the perturbation's order


@pytest.mark.parametrize("scale", [3e-2, 3e-1])
def test_g_perturbed_beyond_the_margin_is_never_proven(yf22_exact, scale):
    p = exact_problem(perturbed(yf22_exact, scale))
    q_min, m_max = float_margins(p)
    # the scale really breaks the certificate: a float margin of 1e-3 is ~1e9 times rounding here
    assert q_min < -1e-3 or m_max > 1e-3
    got = by_key(prove_observer(p))
    assert not all(got[k].proven for k in LYAPUNOV)
    assert all(got[k].outcome in (ProofOutcome.REFUTED, ProofOutcome.NOT_PROVEN) for k in LYAPUNOV if not got[k].proven)
    # G' M G = H A_H G + G' A_H' H' - 2 G_x' G_x is the same for every witness Q: when floats put
    # its lambda_max far above rounding (1e-3 against ~1e-14 here), no witness exists at all
    Gf, Af = as_float(p.G), as_float(p.A_H)
    HAG = Af[: p.n] @ Gf
    head = np.linalg.eigvalsh(HAG + HAG.T - 2 * Gf[: p.n].T @ Gf[: p.n]).max()
    if head > 1e-3:
        assert "no witness can prove the deployed G" in got["exact.observer.lmi"].detail
    elif head > -1e-3:
        pytest.fail("the planted scale should leave G' M G clearly definite or clearly not")


def test_a_negated_g_is_refuted(yf22_exact):
    doc = copy.deepcopy(yf22_exact)
    doc["gains"]["G_x"] = [[-x for x in r] for r in doc["gains"]["G_x"]]
    doc["gains"]["G_w"] = [[-x for x in r] for r in doc["gains"]["G_w"]]
    got = by_key(prove_observer(exact_problem(doc)))
    assert got["exact.observer.G_x_positive"].outcome is ProofOutcome.REFUTED
    assert got["exact.observer.Q_positive"].outcome is ProofOutcome.REFUTED
    assert not any(got[k].proven for k in ("exact.observer.lmi", "exact.observer.rate"))


def test_a_stored_observer_rate_above_the_proven_one_is_refuted(yf22_exact):
    doc = copy.deepcopy(yf22_exact)
    rate = doc["certificates"]["observer"]["rate"]
    doc["certificates"]["observer"]["rate"] = rate * 2 + 1  # far above: Q certifies ~0.05
    got = by_key(prove_observer(exact_problem(doc)))
    assert got["exact.observer.lmi"].proven
    assert got["exact.observer.rate"].outcome is ProofOutcome.REFUTED


@pytest.mark.parametrize("path", sorted(DATA.glob("release1_*.json")), ids=lambda p: p.stem)
def test_release1_files_observer_not_proven_feedback_proven(path):
    p = exact_problem(exact_json(path.read_text()))
    assert p.document["format"] == LEGACY_FORMAT
    observer = by_key(prove_observer(p))
    assert "exact.observer.rate" not in observer  # /1 stores no rate
    assert observer["exact.observer.G_x_invertible"].proven
    assert observer["exact.observer.G_x_symmetric"].outcome is ProofOutcome.NOT_PROVEN
    assert "max |G_x - G_x'| = " in observer["exact.observer.G_x_symmetric"].detail
    assert all(observer[k].outcome is ProofOutcome.NOT_PROVEN for k in LYAPUNOV)
    feedback = by_key(prove_feedback(p))
    assert set(feedback) == {"exact.feedback.hurwitz", "exact.feedback.disturbance_match"}
    assert all(x.proven for x in feedback.values())


# ------------------------------------------------------------------ feedback


def feedback_problem(A, B, K, *, decay=None, beta=None, D=None, F=None):
    A, B, K = qmat(A), qmat(B), qmat(K)
    n = A.nrows()
    S = qmat([[0, 1], [-1, 0]])
    F = qmat([[1, 0]]) if F is None else qmat(F)
    D = B * F if D is None else qmat(D)
    A_H = fmpq_mat(n + 2, n + 2)
    for i in range(n):
        for j in range(n):
            A_H[i, j] = A[i, j]
        for j in range(2):
            A_H[i, n + j] = D[i, j]
    for i in range(2):
        for j in range(2):
            A_H[n + i, n + j] = S[i, j]
    return problem(A_H, n, zeros(n + 2, n), identity(n + 2), fmt=FORMAT if decay is not None else LEGACY_FORMAT,
                   rate=0, beta=beta, A=A, B=B, K=K, F=F, D=D, decay=decay)


A2, B2 = [[0, 1], [-2, -3]], [[0], [1]]  # eigenvalues -1 and -2


def test_feedback_hurwitz_and_rates_at_their_exact_boundary():
    ok = by_key(prove_feedback(feedback_problem(A2, B2, [[0, 0]], decay="0.999999999999999", beta="0.5")))
    assert all(x.proven for x in ok.values()) and set(ok) == {
        "exact.feedback.hurwitz", "exact.feedback.decay_rate", "exact.feedback.rate", "exact.feedback.disturbance_match"}
    edge = by_key(prove_feedback(feedback_problem(A2, B2, [[0, 0]], decay=1)))  # A + I: eigenvalue 0 exactly
    assert edge["exact.feedback.rate"].outcome is ProofOutcome.REFUTED
    assert "0 exactly" in edge["exact.feedback.rate"].detail
    beta = by_key(prove_feedback(feedback_problem(A2, B2, [[0, 0]], beta=1)))
    assert beta["exact.feedback.decay_rate"].outcome is ProofOutcome.REFUTED
    # K = [-3, 0]: A - BK = [[0, 1], [1, -3]] has a positive eigenvalue
    unstable = by_key(prove_feedback(feedback_problem(A2, B2, [[-3, 0]])))
    assert unstable["exact.feedback.hurwitz"].outcome is ProofOutcome.REFUTED
    # K = [-2, -3]: A - BK = [[0, 1], [0, 0]], a Jordan block at 0 (floats put it at +-1e-8)
    jordan = by_key(prove_feedback(feedback_problem(A2, B2, [[-2, -3]])))
    assert jordan["exact.feedback.hurwitz"].outcome is ProofOutcome.REFUTED


def test_a_disturbance_not_matched_exactly_is_not_proven_with_its_exact_residual():
    D = [[0, 0], [q(1) + q("1e-15"), 0]]
    got = by_key(prove_feedback(feedback_problem(A2, B2, [[0, 0]], D=D)))
    match = got["exact.feedback.disturbance_match"]
    assert match.outcome is ProofOutcome.NOT_PROVEN
    assert "max |D - B F| = 1e-15 exactly" in match.detail and "1e-15 of max |D|" in match.detail
    assert got["exact.feedback.hurwitz"].proven


def test_a_tampered_feedback_rate_in_a_design_is_refuted(config_designs):
    doc = exact_doc(config_designs["platoon40"].document(), symmetrise=True)
    p = exact_problem(doc)
    assert by_key(prove_feedback(p))["exact.feedback.rate"].proven
    closed = np.array([[float(x) for x in r] for r in doc["gains"]["K"]])
    A = as_float(p.A) - as_float(p.B) @ closed
    abscissa = float(np.linalg.eigvals(A).real.max())
    doc["certificates"]["decay"]["feedback_rate"] = fmpq(int(-abscissa * 1000) + 50, 1000)  # 0.05 beyond the abscissa
    got = by_key(prove_feedback(exact_problem(doc)))
    assert got["exact.feedback.rate"].outcome is ProofOutcome.REFUTED


# ------------------------------------------------------------------ exact text


def test_exact_text_writes_every_digit():
    assert exact_text(fmpq(25, 10 ** 17)) == "2.5e-16"
    assert exact_text(fmpq(-3, 4)) == "-7.5e-1"
    assert exact_text(fmpq(0)) == "0"
    assert exact_text(fmpq(123456789012345678, 10 ** 40)) == "1.23456789012345678e-23"
    assert exact_text(fmpq(1, 3)).startswith("1/3")


def test_a_g_x_asymmetric_by_1e_minus_17_is_not_proven():
    p = planted((-1, -2, -3, -4))
    G = fmpq_mat(p.G)
    G[0, 1] = G[0, 1] + q("1e-17")
    got = by_key(prove_observer(_with(p, G=G)))
    sym = got["exact.observer.G_x_symmetric"]
    assert sym.outcome is ProofOutcome.NOT_PROVEN and "max |G_x - G_x'| = 1e-17 exactly" in sym.detail
    assert all(got[k].outcome is ProofOutcome.NOT_PROVEN for k in ("exact.observer.witness", *LYAPUNOV))
    # the untouched planted problem is proven, so it is the 1e-17 that stops the proof
    assert all(x.proven for x in prove_observer(p))


def k24_spec() -> dict:
    """k = n + s = 24: a random stable A (20 x 20, abscissa -0.5 before rounding to 6 digits),
    two inputs, S two oscillators (1 and 3 rad/s), on the paper's graph, c by default."""
    from conftest import load_config
    rng = np.random.default_rng(24)
    n = 20
    X = rng.standard_normal((n, n))
    A = X - (max(np.linalg.eigvals(X).real) + 0.5) * np.eye(n)
    S = np.zeros((4, 4))
    S[0, 1], S[1, 0], S[2, 3], S[3, 2] = 1.0, -1.0, 3.0, -3.0
    doc = load_config("yf22")
    doc["system"] = {"A": A.round(6).tolist(), "B": rng.standard_normal((n, 2)).round(6).tolist(), "S": S.tolist(),
                     "F": rng.standard_normal((2, 4)).round(6).tolist()}
    doc["design"].pop("c")
    doc.pop("simulation")
    doc["name"] = "k24"
    return doc


def test_a_k24_design_is_proven_exactly():
    from cdr_design.pipeline import design
    from cdr_design.spec import parse_spec
    result = design(parse_spec(k24_spec()))
    p = exact_problem(exact_doc(result.document(), symmetrise=True))
    assert p.n + p.s == 24
    proofs = [*prove_observer(p), *prove_feedback(p)]
    assert all(x.proven for x in proofs), {x.key: x.detail for x in proofs if not x.proven}
