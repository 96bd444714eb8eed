"""Exact proof of the observer certificate for the deployed G (issue 8, section 1;
docs/maths.md, M2 and M16).

The Lyapunov argument of M2 needs a symmetric ``Q > 0`` with ``Q G = H'`` *exactly* for
the G that is deployed, and ``M(Q) = Q A_H + A_H' Q - 2 H'H < 0``.  The stored Q solves
``Q G = H'`` only to rounding, so it is a witness, not the proof:

* ``G_x = H G`` must be exactly invertible (then G has full column rank), and exactly
  symmetric: every Q of the affine set ``{Q symmetric : Q G = H'}`` has
  ``G' Q G = G' H' = G_x'``, so the set is empty unless ``G_x = G_x'``.  Since
  ``G' Q G`` is positive definite for ``Q > 0``, ``G_x > 0`` is necessary too.
* The witness is ``Q_e = Q_s + Delta``, ``Q_s = (Q + Q')/2``, with ``R = H' - Q_s G``,
  ``G^+ = (G'G)^-1 G'`` and ``Delta = R G^+ + (G^+)' R' - (G^+)' G' R G^+``: then
  ``Delta G = R + (G^+)' (R'G - G'R)``, and ``G'R = G_x' - G' Q_s G`` is symmetric iff
  ``G_x`` is, so ``Q_e G = H'`` exactly.  ``Delta`` is the Frobenius-least symmetric
  correction (it is zero on the orthogonal complement of range(G) from both sides).
  ``Q_e G == H'`` is asserted exactly, not assumed.
* ``Q_e > 0`` and ``M_beta(Q_e) < 0`` (``A_H + beta I``, beta the spec's decay_rate)
  are then decided exactly on the congruent ``T' X T``, ``T = [G, N]``, ``N = [0; I_s]``
  (invertible iff G_x is; Sylvester's law of inertia keeps the signs): its leading block
  ``G' X G`` is ``G_x`` for Q_e and ``H A_H G + G' A_H' H' - 2 G_x' G_x`` for M, the same for
  every witness and with the data's bits only, and the s x s Schur complement carries the
  witness's big denominators (:func:`schur_sign`, :mod:`cdr_design.proof.linalg`: signs of
  the exact characteristic polynomials).  Measured (python-flint 0.9, loaded machine): the
  paper's example (k = 6) 3 ms; k = 24 0.3 s, half of it building Q_e (whose entries have
  ~5000-bit denominators), against 1.7 s for the charpolys of the whole k x k matrices.
  A refutation of ``G' M G < 0`` refutes every witness, and says so.  cdr-gains/2 also stores the rate rho that Q certifies:
  ``M_rho(Q_e) <= 0`` proves that every block with ``c Re(lambda) >= 1`` decays at rate rho
  (``V = e* Q_e e``: ``V' = e* (M_0 - 2 (c Re(lambda) - 1) H'H) e <= -2 rho V``).

No float decides anything here; a claim the method cannot reach is ``not proven`` and
says why (an asymmetric G_x of an older document, a singular G_x).
"""

from __future__ import annotations

from fractions import Fraction

from flint import fmpq, fmpq_mat

from cdr_design.gains.format import FORMAT
from cdr_design.proof.linalg import Sign, positive_definite, positive_semidefinite, q, qmat, shifted, show
from cdr_design.proof.outcome import Proof
from cdr_design.proof.rational import ExactProblem, block, zeros

__all__ = ["prove_observer", "witness", "basis", "congruent_sign", "schur_sign", "lmi_blocks", "exact_text", "max_abs"]

_P = "exact.observer."


def max_abs(M: fmpq_mat) -> fmpq:
    """The largest ``|entry|`` of M, exact (0 for an empty matrix)."""
    return max((abs(fmpq(x)) for x in M.entries()), default=fmpq(0))


def exact_text(x: fmpq) -> str:
    """``x`` written exactly: a finite decimal in scientific notation (``2.5e-16``, every digit)
    when its denominator is ``2^a 5^b`` (a difference of JSON decimals always is), else ``p/q``."""
    f = Fraction(int(x.p), int(x.q))
    d, twos, fives = f.denominator, 0, 0
    while d % 2 == 0:
        d, twos = d // 2, twos + 1
    while d % 5 == 0:
        d, fives = d // 5, fives + 1
    if d != 1:
        return f"{f.numerator}/{f.denominator} (about {show(x)})"
    digits = max(twos, fives)
    mantissa = str(abs(f.numerator) * 2 ** (digits - twos) * 5 ** (digits - fives))  # |x| = mantissa e-digits
    exponent = len(mantissa) - 1 - digits
    tail = mantissa[1:].rstrip("0")
    body = ("-" if f < 0 else "") + mantissa[0] + (f".{tail}" if tail else "") + (f"e{exponent}" if exponent else "")
    return body


def witness(Q: fmpq_mat, G: fmpq_mat, H: fmpq_mat) -> tuple[fmpq_mat, fmpq_mat]:
    """``(Q_e, Delta)``: the exact projection of ``(Q + Q')/2`` onto ``{Q symmetric : Q G = H'}``
    (module docstring).  ``Q_e G = H'`` holds iff ``H G`` is symmetric; G must have full
    column rank."""
    Qs = (Q + Q.transpose()) / 2
    Gt = G.transpose()
    Gp = (Gt * G).inv() * Gt                   # G^+ = (G'G)^-1 G', exact
    R = H.transpose() - Qs * G
    RGp = R * Gp
    Delta = RGp + RGp.transpose() - Gp.transpose() * (Gt * RGp)
    return Qs + Delta, Delta


def _sub(M: fmpq_mat, rows: range, cols: range) -> fmpq_mat:
    return fmpq_mat(len(rows), len(cols), [M[i, j] for i in rows for j in cols])


def basis(G: fmpq_mat) -> fmpq_mat:
    """``T = [G, N]``, ``N = [0; I_s]``: invertible iff ``G_x`` is (``det T = det G_x``)."""
    k, n = G.nrows(), G.ncols()
    T = fmpq_mat(k, k)
    for i in range(k):
        for j in range(n):
            T[i, j] = G[i, j]
    for j in range(n, k):
        T[j, j] = 1
    return T


def congruent_sign(X: fmpq_mat, T: fmpq_mat, n: int, what: str, semidefinite: bool = False) -> Sign:
    """``X > 0`` (``X >= 0`` when ``semidefinite``) for symmetric X, decided on ``C = T' X T``.

    Sylvester's law of inertia: X and C have the same signs of eigenvalues when T is
    invertible; :func:`schur_sign` decides C from its blocks split after n rows."""
    k = X.nrows()
    C = T.transpose() * X * T
    return schur_sign(_sub(C, range(n), range(n)), _sub(C, range(n), range(n, k)), _sub(C, range(n, k), range(n, k)),
                      what, semidefinite)


def schur_sign(C11: fmpq_mat, C12: fmpq_mat, C22: fmpq_mat, what: str, semidefinite: bool = False) -> Sign:
    """``C = [[C11, C12], [C12', C22]] > 0`` (``>= 0`` when ``semidefinite``), C congruent to X
    by ``T = [G, N]`` (so the verdict is X's).

    ``C > 0`` iff ``C11 > 0`` and the Schur complement ``C22 - C12' C11^-1 C12 > 0``; ``C >= 0``
    iff the complement is ``>= 0`` when ``C11 > 0`` (if ``C11`` is only semidefinite, the whole
    C is tested).  For the observer ``C11 = G' X G`` has the bits of the data only
    (``G' Q_e = H`` exactly), so the witness's big denominators stay in the s x s complement
    and the exact characteristic polynomials are cheap (docs/maths.md, M16)."""
    head = f"G' {what} G"
    first = positive_definite(C11, head)
    if not first.holds:
        return positive_semidefinite(block([[C11, C12], [C12.transpose(), C22]]), f"T' {what} T") \
            if semidefinite else first
    if C22.nrows() == 0:
        return first
    schur = C22 - C12.transpose() * (C11.inv() * C12)
    test = positive_semidefinite if semidefinite else positive_definite
    second = test(schur, f"the Schur complement of {head} in T' {what} T")
    verdict = "positive semidefinite" if semidefinite else "positive definite"
    if second.holds:
        return Sign(True, second.value, f"{what} is {verdict} (exact, by congruence with T = [G, N]: {head} > 0 and "
                                        f"its Schur complement {'>= 0' if semidefinite else '> 0'}; "
                                        f"least determinant {show(min(first.value, second.value))})")
    return Sign(False, second.value, f"{what} is not {verdict}: {second.detail}")


def lmi_blocks(Q_e: fmpq_mat, A_H: fmpq_mat, H: fmpq_mat, G: fmpq_mat, rate) -> tuple[fmpq_mat, fmpq_mat, fmpq_mat]:
    """The blocks of ``T' M T``, ``M = Q_e (A_H + rate I) + (A_H + rate I)' Q_e - 2 H'H``,
    ``T = [G, N]``, valid when ``Q_e = Q_e'`` and ``Q_e G = H'`` exactly (checked before).

    With ``A = A_H + rate I``, ``Y = Q_e N`` (Q_e's last s columns), ``Q_e T = [H', Y]`` and
    ``H T = [G_x, 0]``, so ``C11 = H A G + (H A G)' - 2 G_x' G_x`` (the same for every witness),
    ``C12 = H A N + (Y' A G)'`` and ``C22 = Y' A N + (Y' A N)'``: only Y, s columns, carries the
    witness's big denominators."""
    k, n = G.nrows(), G.ncols()
    A = shifted(A_H, rate) if rate != 0 else A_H
    G_x = H * G
    HA = H * A
    HAG = HA * G
    C11 = HAG + HAG.transpose() - 2 * (G_x.transpose() * G_x)
    YtA = _sub(Q_e, range(k), range(n, k)).transpose() * A
    C12 = _sub(HA, range(n), range(n, k)) + (YtA * G).transpose()
    YtAN = _sub(YtA, range(k - n), range(n, k))
    return C11, C12, YtAN + YtAN.transpose()


def _skipped(key: str, name: str, why: str) -> Proof:
    return Proof.not_proven(_P + key, name, why)


def prove_observer(p: ExactProblem) -> list[Proof]:
    """Prove the observer certificate exactly for the deployed G (module docstring).

    Keys: ``exact.observer.`` + ``G_x_invertible``, ``G_x_symmetric``, ``G_x_positive``,
    ``witness``, ``Q_positive``, ``lmi`` and, for cdr-gains/2, ``rate``."""
    H, G, A_H = p.H, p.G, p.A_H
    n = p.n
    G_x = H * G
    beta = p.beta
    shift = f"(A_H + {show(beta)} I)" if beta != 0 else "A_H"
    lyapunov = [("Q_positive", "Q_e > 0 exactly"),
                ("lmi", f"Q_e {shift} + {shift}' Q_e - 2 H'H < 0 exactly")]
    stored_rate = None
    if p.document.get("format") == FORMAT:
        stored_rate = q(p.document["certificates"]["observer"]["rate"])
        lyapunov.append(("rate", f"Q_e (A_H + rho I) + (A_H + rho I)' Q_e - 2 H'H <= 0 exactly, "
                                 f"rho = certificates.observer.rate = {show(stored_rate)}"))
    proofs: list[Proof] = []

    det = G_x.det()
    proofs.append(Proof.decided(
        _P + "G_x_invertible", "G_x = H G exactly invertible (G has full column rank)", det != 0,
        f"det(G_x) = {show(det)} (exact)" if det != 0 else
        "det(G_x) = 0 exactly: no Q > 0 has Q G = H' (G' Q G = G_x' would be singular), so the "
        "deployed G cannot be certified"))
    if det == 0:
        why = "not attempted: G_x is exactly singular (refuted above)"
        return proofs + [_skipped("G_x_symmetric", "G_x exactly symmetric", why)] + \
            [_skipped(k, name, why) for k, name in [("G_x_positive", "G_x > 0 exactly"),
                                                    ("witness", "Q_e G = H' exactly")] + lyapunov]

    asym = max_abs(G_x - G_x.transpose())
    if asym != 0:
        why = (f"G_x is not exactly symmetric: max |G_x - G_x'| = {exact_text(asym)} exactly (relative to "
               f"max |G_x|: {show(asym / max_abs(G_x))}), so the affine set {{Q symmetric : Q G = H'}} is "
               "empty (G' Q G = G_x' would be symmetric) and no exact Lyapunov witness exists for the "
               "deployed G; a document written with G_x symmetrised as floats is provable")
        proofs.append(_skipped("G_x_symmetric", "G_x exactly symmetric", why))
        then = "not proven: G_x is not exactly symmetric (see exact.observer.G_x_symmetric)"
        return proofs + [_skipped(k, name, then) for k, name in [("G_x_positive", "G_x > 0 exactly"),
                                                                 ("witness", "Q_e G = H' exactly")] + lyapunov]
    proofs.append(Proof.decided(_P + "G_x_symmetric", "G_x exactly symmetric", True,
                                "G_x = G_x' entry by entry, exactly"))
    gx = positive_definite(G_x, "G_x")
    proofs.append(Proof.decided(
        _P + "G_x_positive", "G_x > 0 exactly (necessary: G_x' = G' Q G for every witness Q)", gx.holds,
        gx.detail if gx.holds else f"{gx.detail}: G' Q G = G_x' for every Q with Q G = H', so no Q > 0 "
                                   "certifies the deployed G"))

    Q = qmat(p.document["certificates"]["observer"]["Q"])
    Q_e, Delta = witness(Q, G, H)
    moved = max_abs(Delta)
    scale = max_abs(Q)
    relative = moved / scale if scale != 0 else None
    exact_fit = Q_e == Q_e.transpose() and Q_e * G == H.transpose()
    proofs.append(Proof.decided(
        _P + "witness", "Q_e = Q_e' and Q_e G = H' exactly (Q_e: the stored Q projected onto {Q = Q' : Q G = H'})", exact_fit,
        ((f"the projection moved Q by max |Delta| = {show(moved)}"
          + (f", {show(relative)} of max |Q|" if relative is not None else "")) if moved != 0 else
         "the stored Q is already on the affine set (Delta = 0 exactly)")
        + ("" if exact_fit else "; yet Q_e is not exactly symmetric or Q_e G != H' (the projection's identity failed)")))
    if not exact_fit:  # cannot happen when G_x is symmetric: kept as a refusal, never a proof
        why = "not attempted: Q_e = Q_e' with Q_e G = H' does not hold exactly"
        return proofs + [_skipped(k, name, why) for k, name in lyapunov]

    k = Q_e.nrows()
    # T' Q_e T = [[G_x, 0], [0, Q_e[n:, n:]]] since G' Q_e = H and H N = 0 (exactly, checked above)
    pd = schur_sign(G_x, zeros(n, k - n), _sub(Q_e, range(n, k), range(n, k)), "Q_e")
    proofs.append(Proof.decided(
        _P + "Q_positive", lyapunov[0][1], pd.holds,
        pd.detail if pd.holds else f"lambda_min(Q_e) <= 0: {pd.detail}"))
    nd = schur_sign(*(-X for X in lmi_blocks(Q_e, A_H, H, G, beta)), "-M")
    proofs.append(Proof.decided(
        _P + "lmi", lyapunov[1][1], nd.holds,
        nd.detail.replace("-M is positive definite", "M is negative definite", 1) if nd.holds else
        f"lambda_max(M) >= 0: {nd.detail}" + (
            " (G' M G = H A_H G + G' A_H' H' - 2 G_x' G_x is the same for every Q with Q G = H': no witness "
            "can prove the deployed G)" if nd.detail.startswith("G' -M G") else "")))
    if stored_rate is not None:
        nsd = schur_sign(*(-X for X in lmi_blocks(Q_e, A_H, H, G, stored_rate)), "-M_rho", semidefinite=True)
        proofs.append(Proof.decided(
            _P + "rate", lyapunov[2][1], nsd.holds and pd.holds,
            (nsd.detail.replace("-M_rho is positive semidefinite", "M_rho is negative semidefinite", 1) if pd.holds else "Q_e is not positive definite, so V = e* Q_e e proves no rate")
            if nsd.holds else f"lambda_max(M_rho) > 0: {nsd.detail}"))
    return proofs
