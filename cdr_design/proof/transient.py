"""Exact proofs of the transient and string claims (``certificates.transient``; docs/maths.md
M21), for the deployed gains and the edge weights as written.

* each class's per-link gain: the bounded-real matrix with the verifier's float witness X
  (read exactly) is negative definite in rationals, for the exact ``k = c d``;
* the amplification bound: a path-gain vector (a float witness, read exactly) is a strict
  supersolution of ``d_i g_i / gamma_i - sum_j a_ij g_j > b_i``, exactly, and its largest entry
  is at most the stored bound;
* a dissipation claim: the bounded-real inequality per class at its rate, the weights'
  inequality at every follower, and ``rho^2 >= max_i w_i u_i / min_i w_i l_i`` with exact
  eigenvalue bounds ``l I < X < u I`` of each class's X.

* a Lyapunov-method claim (followers with a cycle), up to a network order of
  :data:`LYAPUNOV_ORDER`: the network's inequality for ``P = W (x) Q`` in one charpoly, and
  ``rho^2 >= cond P``; above it, not proven (and said so).

A witness that does not show a claim (the verifier's X, its eigenvalue bounds, its path
gains) leaves it not proven, never refuted: another witness might.  The time to the
tolerance is a logarithm of rho: the float check re-derives it.
"""

from __future__ import annotations

import numpy as np
from flint import fmpq, fmpq_mat

from cdr_design.proof.linalg import negative_definite, positive_definite, q, qmat, show
from cdr_design.proof.outcome import Proof
from cdr_design.proof.rational import ExactProblem, block, identity

__all__ = ["prove_transient", "EXACT_FOLLOWERS", "LYAPUNOV_ORDER"]

#: Above this many followers the exact transient proofs are not attempted (O(edges) exact
#: sums with numerators growing along the network); the float checks still judge them.
EXACT_FOLLOWERS = 5000
#: A Lyapunov-method claim is proven exactly up to this network order ``followers x (n + s)``:
#: one characteristic polynomial of that order (0.12 s at 96, python-flint; M16).
LYAPUNOV_ORDER = 120


def _floats(M: fmpq_mat) -> np.ndarray:
    return np.array([[float(M[i, j]) for j in range(M.ncols())] for i in range(M.nrows())])


class _Net:
    """The exact followers' rows, in-degrees, links and leader weights, and float copies."""

    def __init__(self, p: ExactProblem):
        rows, _ = p.follower_rows()
        self.n = len(rows)
        self.d = [rows[i].get(i, fmpq(0)) for i in range(self.n)]
        self.links = [(i, j, -v) for i in range(self.n) for j, v in rows[i].items() if j != i]
        a_in = [fmpq(0)] * self.n
        for i, _, a in self.links:
            a_in[i] += a
        self.b = [self.d[i] - a_in[i] for i in range(self.n)]


def _class_of(net: _Net, stored: list[dict]) -> list[int] | None:
    """Each follower's stored class: the stored in-degree nearest its exact one (the float
    classes are the float degrees, one rounding from the exact)."""
    degrees = np.array([float(r["in_degree"]) for r in stored])
    out = []
    for d in net.d:
        j = int(np.argmin(np.abs(degrees - float(d))))
        if abs(degrees[j] - float(d)) > 1e-12 * max(1.0, abs(float(d))):
            return None
        out.append(j)
    return out


def _brl(p: ExactProblem, X: np.ndarray, k: fmpq, gamma: fmpq, beta: fmpq, what: str):
    Xq = qmat(0.5 * (X + X.T))
    dim = p.A_H.nrows()
    A_k = p.A_H + beta * identity(dim) - k * (p.G * p.H)
    top = A_k.transpose() * Xq + Xq * A_k + p.H.transpose() * p.H
    XB = k * (Xq * p.G)
    M = block([[top, XB], [XB.transpose(), -(gamma * gamma) * identity(p.H.nrows())]])
    return negative_definite(M, what)


def _gains(p, net, classes, stored_gammas, beta, label) -> tuple[list[Proof], dict]:
    """Prove every exact class's gain (the stored gamma of its float class); ``{exact d: X}``."""
    from cdr_design.synthesis.link_gain import rebuilt_x

    A_H, H, G = _floats(p.A_H), _floats(p.H), _floats(p.G)
    Q = np.array([[float(x) for x in row] for row in p.document["certificates"]["observer"]["Q"]])
    c = p.c
    exact = sorted(set(net.d))
    witnesses, worst = {}, None
    for d in exact:
        j = classes[net.d.index(d)]
        gamma = stored_gammas[j]
        k = c * d
        Xs, ok = rebuilt_x(Q, A_H, H, G, np.array([float(k)]), np.array([float(gamma)]), float(beta))
        sign = _brl(p, Xs[0], k, gamma, beta, f"the bounded-real matrix at k = {show(k)}")
        witnesses[d] = Xs[0]
        if not sign.holds:
            worst = (d, sign)
            break
    key, name = f"exact.transient.{label}.gains", f"{label}: every per-link gain (bounded-real, exact)"
    if worst is None:
        proof = Proof.decided(key, name, True,
                              f"{len(exact)} exact in-degree classes, each bounded-real matrix negative definite")
    else:  # the verifier's X does not prove it: a witness's failure, not a refutation of the gain
        proof = Proof.not_proven(key, name, f"with the verifier's witness X: {worst[1].detail}")
    return [proof], witnesses


def _amplification(p, net, gam_agent, stored) -> Proof:
    from cdr_design.synthesis.string_gain import path_gains
    import scipy.sparse as sp

    name = "string: the amplification bound along the network (exact)"
    rows = [i for i, _, _ in net.links]
    cols = [j for _, j, _ in net.links]
    L = sp.csr_array((np.r_[[float(x) for x in net.d], [-float(a) for _, _, a in net.links]],
                      (np.r_[np.arange(net.n), rows], np.r_[np.arange(net.n), cols])), shape=(net.n, net.n))
    g, why = path_gains(L, np.array([float(x) for x in gam_agent]))
    if g is None:
        return Proof.not_proven("exact.transient.string.amplification", name, f"no float witness: {why}")
    # the solve itself (strict: it was solved with every gamma 1e-6 larger); its maximum leaves the
    # stored bound's room 1 + TRANSIENT_STORE
    gq = [q(float(x)) for x in g]
    lhs = [net.d[i] * gq[i] / gam_agent[i] - net.b[i] for i in range(net.n)]
    for i, j, a in net.links:
        lhs[i] -= a * gq[j]
    bad = next((i for i in range(net.n) if not lhs[i] > 0), None)
    if bad is not None:
        return Proof.not_proven("exact.transient.string.amplification", name,
                                f"the float witness is not a strict supersolution at follower {bad} ({show(lhs[bad])})")
    top = max(gq)
    return Proof.decided("exact.transient.string.amplification", name, top <= stored,
                         f"strict supersolution at every follower; max g = {show(top)} against the stored {show(stored)}")


def _dissipation(p, net, claim, classes, label) -> list[Proof]:
    beta, rho = q(claim["rate"]), q(claim["rho"])
    gammas = [q(r["gamma"]) for r in claim["classes"]]
    out, witnesses = _gains(p, net, classes, gammas, beta, label)
    if not out[0].proven:
        return out
    w = [q(x) for x in claim["weights"]]
    gam = [gammas[classes[i]] for i in range(net.n)]
    demand = [fmpq(0)] * net.n
    for i, j, a in net.links:
        demand[j] += w[i] * gam[i] * gam[i] * a / net.d[i]
    bad = next((j for j in range(net.n) if not w[j] >= demand[j]), None)
    out.append(Proof.decided(f"exact.transient.{label}.weights", f"{label}: the weights pay for every link (exact)",
                             bad is None and all(x > 0 for x in w),
                             "w_j >= sum_(i <- j) w_i gamma_i^2 a_ij / d_i at every follower" if bad is None else
                             f"fails at follower {bad}: {show(w[bad] - demand[bad])}"))
    bounds = {}
    for d, X in witnesses.items():
        got = _eigen_bounds(X)
        if got is None:
            out.append(Proof.not_proven(f"exact.transient.{label}.rho", f"{label}: rho", "an eigenvalue bound of X "
                                        "could not be shown exactly"))
            return out
        bounds[d] = got
    out.append(_rho(label, rho, [w[i] * bounds[net.d[i]][1] for i in range(net.n)],
                    [w[i] * bounds[net.d[i]][0] for i in range(net.n)], "blkdiag(w_i X_i)"))
    return out


def _eigen_bounds(X: np.ndarray) -> tuple[fmpq, fmpq] | None:
    """Rationals ``0 < l <= lambda_min(X)``, ``u >= lambda_max(X)``, shown exactly (``X - l I > 0``,
    ``u I - X > 0``): the float extremes moved by 64 eps ||X|| (the eigensolver's error is a few eps
    ||X||), and by 1e-10 ||X|| if that is not enough.  None when neither shows."""
    Xs = 0.5 * (X + X.T)
    ev = np.linalg.eigvalsh(Xs)
    Xq = qmat(Xs)
    n = Xq.nrows()
    for slack in (64 * np.finfo(float).eps, 1e-10):
        lo, hi = q(float(ev[0]) - slack * float(ev[-1])), q(float(ev[-1]) * (1 + slack))
        if lo > 0 and positive_definite(Xq - lo * identity(n)).holds and positive_definite(hi * identity(n) - Xq).holds:
            return lo, hi
    return None


def _rho(label: str, rho: fmpq, tops: list, bottoms: list, what: str) -> Proof:
    top, bottom = max(tops), min(bottoms)
    key, name = f"exact.transient.{label}.rho", f"{label}: rho^2 >= cond({what}) (exact)"
    detail = f"max w_i u_i / min w_i l_i = {show(top / bottom)}, rho^2 = {show(rho * rho)}"
    if top <= rho * rho * bottom:
        return Proof.decided(key, name, True, detail)
    return Proof.not_proven(key, name, detail + " (with the verifier's eigenvalue bounds: not a refutation)")


def _lyapunov(p, net, claim, label) -> list[Proof]:
    """``P = W (x) Q``: ``-(P M + M' P + 2 beta P) > 0`` for the exact error dynamics (one charpoly of
    the network's order), and ``rho^2 >= cond P``."""
    beta, rho = q(claim["rate"]), q(claim["rho"])
    w = [q(x) for x in claim["weights"]]
    Q = qmat(p.document["certificates"]["observer"]["Q"])
    k = Q.nrows()
    N = net.n
    P = fmpq_mat(N * k, N * k)
    M = fmpq_mat(N * k, N * k)
    GH = p.G * p.H
    L = [[fmpq(0)] * N for _ in range(N)]
    for i in range(N):
        L[i][i] = net.d[i]
    for i, j, a in net.links:
        L[i][j] -= a
    for i in range(N):
        for r in range(k):
            for s_ in range(k):
                P[i * k + r, i * k + s_] = w[i] * Q[r, s_]
        for j in range(N):
            if L[i][j] == 0 and i != j:
                continue
            for r in range(k):
                for s_ in range(k):
                    M[i * k + r, j * k + s_] = (p.A_H[r, s_] if i == j else fmpq(0)) - p.c * L[i][j] * GH[r, s_]
    S = -(P * M + M.transpose() * P + 2 * beta * P)
    sign = positive_definite(S, f"-(P M + M' P + 2 beta P), P = W (x) Q, of order {N * k}")
    out = [Proof.decided(f"exact.transient.{label}.lyapunov", f"{label}: the network's Lyapunov inequality (exact)",
                         sign.holds, sign.detail)]
    bounds = _eigen_bounds(np.array([[float(Q[r, s_]) for s_ in range(k)] for r in range(k)]))
    if bounds is None:
        out.append(Proof.not_proven(f"exact.transient.{label}.rho", f"{label}: rho", "an eigenvalue bound of Q "
                                    "could not be shown exactly"))
        return out
    out.append(_rho(label, rho, [x * bounds[1] for x in w], [x * bounds[0] for x in w], "W (x) Q"))
    return out


def prove_transient(p: ExactProblem) -> list[Proof]:
    """Keys ``exact.transient.*``; nothing for documents without the section.  A float witness
    that cannot be formed from the stored numbers (an edited gain of 0, a rate of 1e300) leaves
    the claim not proven, with the reason: the method ran out, nothing is decided."""
    try:
        return _prove(p)
    except (np.linalg.LinAlgError, ValueError, ArithmeticError, KeyError, IndexError) as exc:
        return [Proof.not_proven("exact.transient.witness", "transient and string claims",
                                 f"a floating-point witness could not be formed ({type(exc).__name__}: {exc})")]


def _prove(p: ExactProblem) -> list[Proof]:
    sec = p.document["certificates"].get("transient")
    if sec is None or p.mode != "leader-follower" or p.c is None:
        return []
    net = _Net(p)
    if net.n > EXACT_FOLLOWERS:
        return [Proof.not_proven("exact.transient", "transient and string claims",
                                 f"not attempted above {EXACT_FOLLOWERS} followers ({net.n}); the float checks judge them")]
    stored = sec["string"]["classes"]
    classes = _class_of(net, stored)
    if classes is None:
        return [Proof.decided("exact.transient.classes", "the classes are the in-degrees", False,
                              "a follower's exact in-degree matches no stored class")]
    out: list[Proof] = []
    string_gammas = [None if r["gamma"] is None else q(r["gamma"]) for r in stored]
    if all(g is not None for g in string_gammas):
        proofs, _ = _gains(p, net, classes, string_gammas, fmpq(0), "string")
        out += proofs
        amp = sec["string"]["amplification"]
        if proofs[0].proven and amp is not None:
            out.append(_amplification(p, net, [string_gammas[classes[i]] for i in range(net.n)], q(amp)))
    for label in ("peak", "settle"):
        claim = sec.get(label)
        if claim is None:
            continue
        if claim["method"] == "dissipation":
            out += _dissipation(p, net, claim, classes, label)
        elif net.n * p.A_H.nrows() <= LYAPUNOV_ORDER:
            out += _lyapunov(p, net, claim, label)
        else:
            out.append(Proof.not_proven(f"exact.transient.{label}", f"{label}: the Lyapunov method's claim",
                                        f"its matrix has the network's order N (n + s) = {net.n * p.A_H.nrows()}, above "
                                        f"{LYAPUNOV_ORDER}: not attempted exactly; the float check proves it with its "
                                        "rounding"))
    return out
