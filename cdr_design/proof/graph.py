"""Exact proofs of a document's graph and coupling claims (issue 8, sections 3 and 4).

:func:`prove_graph` judges, in exact rationals, what the document claims about the
graph for the deployed c (or c0):

* adaptive (docs/maths.md, M8): every edge weight equals its reverse exactly, the graph is
  connected (Assumption 5, combinatorially), and c0 > 0;
* fixed-gain modes: c > 0, and a cdr-gains/2 document must claim some route (else not proven);
* leader-follower, the Lemma 3 evidence (M5), when the lemma3 route is claimed (cdr-gains/1
  documents always claim it): the stored ``P`` is positive, ``r0 >
  0`` and ``Z = P Lbar + Lbar' P - r0 I >= 0``, by exact diagonal dominance (O(nnz),
  sufficient: a symmetric matrix whose diagonal dominates its rows is semidefinite, by
  Gershgorin) or, up to :data:`PSD_CAP` followers, by the exact charpoly test (decides);
* the coupling claims, each only if the document claims it: ``lemma3`` (``c r0 >= 2 p_max``;
  leaderless, Theorem 4: every nonzero eigenvalue of L has ``Re >= 1 / c``), ``spectral``
  (the stored lower bound a > 0, M6, then ``c a >= 1``) and ``exact`` (the stored rate,
  which must be positive, M4);
  a cdr-gains/1 document claims lemma3 (or Theorem 4) and, where
  ``certificates.error_dynamics`` is present, the error dynamics Hurwitz (rate 0).

The eigenvalue arguments are in :mod:`cdr_design.proof.spectral` and
:mod:`cdr_design.proof.lyapunov`.
"""

from __future__ import annotations

from flint import fmpq, fmpq_mat

from cdr_design.gains.format import LEGACY_FORMAT
from cdr_design.proof.linalg import positive_semidefinite, q, show
from cdr_design.proof.lyapunov import prove_rate
from cdr_design.proof.outcome import Proof
from cdr_design.proof.rational import ExactProblem
from cdr_design.proof.spectral import Bound, Components, components, prove_lower
from cdr_design.spec import Mode

__all__ = ["prove_graph", "PSD_CAP", "lemma3_matrix", "diagonally_dominant"]

#: Up to this many followers ``Z >= 0`` is decided by the exact charpoly (a 150 x 150
#: charpoly of 17-digit decimals costs well under a second); above, diagonal dominance only.
PSD_CAP = 150


def _proof(key: str, name: str, b: Bound) -> Proof:
    return Proof(key, name, b.outcome, b.detail)


# ---------------------------------------------------------------- adaptive


def _adaptive(p: ExactProblem) -> list[Proof]:
    bad = next(((i, j) for (i, j), w in p.weights.items() if p.weights.get((j, i)) != w), None)
    names = [p.name(i) for i in range(p.N)]
    if bad is None:
        sym = Proof.decided("exact.graph.symmetric", "graph exactly symmetric", True,
                            f"every one of the {len(p.weights):,} edge weights equals its reverse exactly")
    else:
        i, j = bad
        back = p.weights.get((j, i))
        sym = Proof.decided("exact.graph.symmetric", "graph exactly symmetric", False,
                            f"the edge {names[j]} -> {names[i]} has weight {show(p.weights[bad])} but "
                            f"{names[i]} -> {names[j]} has {show(back) if back is not None else 'no edge'} "
                            "(Theorem 5 needs a_ij = a_ji exactly)")
    c0 = p.c0
    pos = Proof.decided("exact.coupling.c0", "c0 > 0", c0 is not None and c0 > 0,
                        f"c0 = {show(c0)} (exact sign)")
    return [sym, _connected(p, names), pos]


def _connected(p: ExactProblem, names: list[str]) -> Proof:
    """Theorem 5 needs a connected undirected graph (Assumption 5): decided combinatorially."""
    import numpy as np
    import scipy.sparse as sp
    import scipy.sparse.csgraph as csg

    rows = [i for (i, j) in p.weights]
    cols = [j for (i, j) in p.weights]
    pattern = sp.csr_array((np.ones(len(rows)), (rows, cols)), shape=(p.N, p.N))
    count = int(csg.connected_components(pattern, directed=False)[0])
    return Proof.decided("exact.graph.connected", "graph connected (Assumption 5)", count == 1,
                         f"{count} connected component{'s' if count != 1 else ''} of {p.N} agents"
                         + ("" if count == 1 else ": the agents of different components never agree"))


# ------------------------------------------------------------ Lemma 3 evidence


def lemma3_matrix(rows: list[dict], P: list[fmpq], r0: fmpq) -> list[dict]:
    """``Z = P Lbar + Lbar' P - r0 I`` as exact symmetric rows, O(nnz)."""
    Z: list[dict] = [{} for _ in rows]
    for i, row in enumerate(rows):
        for j, v in row.items():
            t = P[i] * v
            Z[i][j] = Z[i].get(j, fmpq(0)) + t
            Z[j][i] = Z[j].get(i, fmpq(0)) + t
    for i in range(len(rows)):
        Z[i][i] = Z[i].get(i, fmpq(0)) - r0
    return Z


def diagonally_dominant(Z: list[dict]) -> int | None:
    """None when ``z_ii >= sum_(j != i) |z_ij|`` for every row exactly, else the first row that fails."""
    for i, row in enumerate(Z):
        off = sum((abs(v) for j, v in row.items() if j != i), fmpq(0))
        if row.get(i, fmpq(0)) < off:
            return i
    return None


def _dense(Z: list[dict]) -> fmpq_mat:
    n = len(Z)
    out = fmpq_mat(n, n)
    for i, row in enumerate(Z):
        for j, v in row.items():
            out[i, j] = v
    return out


def _lemma3_evidence(rows: list[dict], P: list[fmpq], r0: fmpq) -> list[Proof]:
    out = []
    bad = next((i for i, x in enumerate(P) if x <= 0), None)
    out.append(Proof.decided("exact.graph.P", "P > 0 (diagonal)", bad is None,
                             f"every one of the {len(P)} entries of P is positive exactly" if bad is None else
                             f"P's entry {bad + 1} is {show(P[bad])} (exact sign; must be positive)"))
    out.append(Proof.decided("exact.graph.r0", "r0 > 0", r0 > 0, f"r0 = {show(r0)} (exact sign)"))
    name = "P Lbar + Lbar' P - r0 I >= 0"
    Z = lemma3_matrix(rows, P, r0)
    row = diagonally_dominant(Z)
    if row is None:
        out.append(Proof.decided("exact.graph.lemma3", name, True,
                                 "Z is diagonally dominant exactly in every row (Gershgorin: Z >= 0)"))
    elif len(rows) <= PSD_CAP:
        out.append(Proof.of("exact.graph.lemma3", name, positive_semidefinite(_dense(Z), what="P Lbar + Lbar' P - r0 I")))
    else:
        out.append(Proof.not_proven("exact.graph.lemma3", name,
                                    f"not diagonally dominant at row {row + 1}, and {len(rows):,} followers is "
                                    f"above the exact semidefiniteness cap {PSD_CAP}"))
    return out


# ------------------------------------------------------------------ claims


def _claims(doc: dict) -> dict:
    return doc["certificates"].get("coupling", {}).get("claims", {})


def _theorem4(comps: Components, c: fmpq) -> Proof:
    name = "c alpha >= 1 (Theorem 4)"
    if c <= 0:
        return Proof.decided("exact.coupling.lemma3", name, False, f"c = {show(c)} is not positive")
    b = prove_lower(comps, 1 / c, "L (nonzero eigenvalues)")
    return _proof("exact.coupling.lemma3", name, Bound(b.outcome, f"with a = 1/c: {b.detail}"))


def _spectral(comps: Components, claim: dict, c: fmpq, what: str) -> list[Proof]:
    a = q(claim["lower"])
    if not a > 0:
        return [Proof.decided("exact.coupling.spectral", f"min Re eig >= {show(a)} > 0", False,
                              f"the stored lower bound {show(a)} is not positive: it certifies no c")]
    b = prove_lower(comps, a, what)
    return [_proof("exact.coupling.spectral", f"min Re eig >= {show(a)}", b),
            Proof.decided("exact.coupling.spectral_c", "c a >= 1", c * a >= 1,
                          f"c a - 1 = {show(c * a - 1)} (exact sign)")]


def prove_graph(p: ExactProblem) -> list[Proof]:
    """Every graph and coupling claim of the document, judged exactly (keys ``exact.graph.*``,
    ``exact.coupling.*``)."""
    mode = Mode(p.mode)
    if mode is Mode.ADAPTIVE:
        return _adaptive(p)
    doc = p.document
    legacy = doc["format"] == LEGACY_FORMAT
    claims = _claims(doc)
    c = p.c
    out: list[Proof] = [Proof.decided("exact.coupling.c", "c > 0", c is not None and c > 0,
                                      f"c = {show(c)} (exact sign)")]
    if not legacy and not claims:
        out.append(Proof.not_proven("exact.coupling.claims", "a route that certifies c",
                                    "the document claims no route (certificates.coupling.claims is empty): "
                                    "nothing proves c"))
    GH = p.G * p.H
    if mode is Mode.LEADER_FOLLOWER:
        rows, _ = p.follower_rows()
        comps = components(rows, leaderless=False)
        graph = doc["certificates"]["graph"]
        P = [q(x) for x in graph["P"]]
        r0 = q(graph["r0"])
        if legacy or "lemma3" in claims:  # Lemma 3's P and r0 are proven when the route is claimed
            out += _lemma3_evidence(rows, P, r0)
        if legacy or "lemma3" in claims:
            pmax = max(P)
            out.append(Proof.decided("exact.coupling.lemma3", "c r0 >= 2 p_max", c * r0 >= 2 * pmax,
                                     f"c r0 - 2 p_max = {show(c * r0 - 2 * pmax)} (exact sign)"))
        what = "Lbar"
    else:
        comps = components(p.laplacian_rows(), leaderless=True)
        if legacy or "lemma3" in claims:
            out.append(_theorem4(comps, c))
        what = "L (nonzero eigenvalues)"
    if "spectral" in claims:
        out += _spectral(comps, claims["spectral"], c, what)
    if "exact" in claims:
        rho = q(claims["exact"]["rate"])
        if not rho > 0:
            out.append(Proof.decided("exact.coupling.exact", f"error dynamics decay at rate {show(rho)} > 0",
                                     False, f"the stored rate {show(rho)} is not positive: it certifies no c"))
        else:
            out.append(_proof("exact.coupling.exact", f"error dynamics decay at rate {show(rho)}",
                              prove_rate(comps, p.A_H, GH, c, rho)))
    if legacy and "error_dynamics" in doc["certificates"]:
        out.append(_proof("exact.coupling.error_dynamics", "error dynamics Hurwitz",
                          prove_rate(comps, p.A_H, GH, c, fmpq(0))))
    return out
