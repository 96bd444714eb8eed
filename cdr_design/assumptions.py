"""The paper's Assumptions 1, 2, 3, 5 and 6 (and Lemma 1), each with its margin.

A check never raises: it returns an ``AssumptionCheck`` holding the number it rests
on; ``require`` turns the first failure into an ``AssumptionError`` (exit 1).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from .errors import AssumptionError
from .graph import asymmetric_pair, source_components, unreached_from

__all__ = [
    "AssumptionCheck",
    "assumption1",
    "assumption2",
    "lemma1",
    "assumption3",
    "assumption5",
    "assumption6",
    "graph_assumptions",
    "require",
]

#: Relative tolerance for "on the imaginary axis", "distinct" and PBH rank tests.
#: Eigenvalues of a nearly defective S are only accurate to about sqrt(eps).
STRUCTURE_RTOL = 1e-8


@dataclass(frozen=True)
class AssumptionCheck:
    """One assumption: whether it holds, the number it rests on, and why."""

    key: str
    title: str
    holds: bool
    margin: float | None
    detail: str
    numbers: dict = field(default_factory=dict)

    def to_json(self) -> dict:
        return {"assumption": self.key, "title": self.title, "holds": self.holds,
                "margin": self.margin, "detail": self.detail, **self.numbers}


def _agents(names: tuple[str, ...], idx) -> str:
    idx = list(idx)
    shown = ", ".join(names[i] for i in idx[:8])
    return shown + (f", ... ({len(idx)} in all)" if len(idx) > 8 else "")


def assumption1(B: np.ndarray, F: np.ndarray, D: np.ndarray) -> AssumptionCheck:
    """Matched disturbance: D = B F; the margin is the relative residual."""
    resid = float(np.linalg.norm(D - B @ F) / max(1.0, np.linalg.norm(D)))
    holds = resid <= 1e-9
    detail = (f"D = B F with relative residual {resid:.2e}" if holds else
              f"Assumption 1 fails: the disturbance is not matched: the best F leaves "
              f"||D - B F|| / max(1, ||D||) = {resid:.3e} (must be below 1e-9); D must lie in the range of B.")
    return AssumptionCheck("1", "matched disturbance D = B F", holds, resid, detail)


def _pbh_min(S: np.ndarray, C: np.ndarray) -> float:
    """Least over eigenvalues lambda of S of sigma_min([lambda I - S; C])."""
    k = S.shape[0]
    worst = np.inf
    for lam in np.linalg.eigvals(S):
        stacked = np.vstack([lam * np.eye(k) - S, C.astype(complex)])
        worst = min(worst, float(np.linalg.svd(stacked, compute_uv=False)[-1]))
    return worst


def assumption2(S: np.ndarray, D: np.ndarray) -> AssumptionCheck:
    """Eigenvalues of S distinct and on the imaginary axis; (S, D) observable."""
    s = S.shape[0]
    scale = max(1.0, float(np.linalg.norm(S, 2)))
    eig = np.linalg.eigvals(S)
    off_axis = float(np.abs(eig.real).max())
    gaps = np.abs(eig[:, None] - eig[None, :]) + np.diag(np.full(s, np.inf))
    separation = float(gaps.min()) if s > 1 else np.inf
    pbh = _pbh_min(S, D)
    pbh_scale = max(scale, float(np.linalg.norm(D, 2)))
    numbers = {"max_abs_real_part": off_axis, "min_eigenvalue_separation": separation,
               "pbh_min_singular_value": pbh,
               "eigenvalues": [[float(v.real), float(v.imag)] for v in eig]}
    problems = []
    if off_axis > STRUCTURE_RTOL * scale:
        problems.append(f"an eigenvalue of S has real part {off_axis:.3e} (must be 0: on the imaginary "
                        f"axis, within {STRUCTURE_RTOL:g} x max(1, ||S||) = {STRUCTURE_RTOL * scale:.1e})")
    if separation <= STRUCTURE_RTOL * scale:
        problems.append(f"two eigenvalues of S are {separation:.3e} apart (they must be distinct, "
                        f"more than {STRUCTURE_RTOL * scale:.1e})")
    if pbh <= STRUCTURE_RTOL * pbh_scale:
        problems.append(f"(S, D) is not observable: the least PBH singular value is {pbh:.3e}, not above "
                        f"{STRUCTURE_RTOL:g} x max(1, ||S||, ||D||) = {STRUCTURE_RTOL * pbh_scale:.1e}")
    holds = not problems
    detail = ("eigenvalues of S distinct and imaginary; (S, D) observable, least PBH singular value "
              f"{pbh:.4g}" if holds else "Assumption 2 fails: " + "; ".join(problems) + ".")
    return AssumptionCheck("2", "exosystem: distinct imaginary eigenvalues, (S, D) observable",
                           holds, pbh, detail, numbers)


def lemma1(A_H: np.ndarray, H: np.ndarray) -> AssumptionCheck:
    """(A_H, H) observable (follows from Assumption 2 by Lemma 1); PBH margin."""
    pbh = _pbh_min(A_H, H)
    holds = pbh > STRUCTURE_RTOL * max(1.0, float(np.linalg.norm(A_H, 2)))
    detail = (f"(A_H, H) observable, least PBH singular value {pbh:.4g}" if holds else
              f"Lemma 1 fails: (A_H, H) is not observable (least PBH singular value {pbh:.3e}), "
              "so the LMI (4) has no solution.")
    return AssumptionCheck("lemma1", "(A_H, H) observable", holds, pbh, detail)


def assumption3(adjacency: sp.sparray, names: tuple[str, ...], alpha: float | None = None) -> AssumptionCheck:
    """L has a single zero eigenvalue: the graph has a directed spanning tree."""
    groups = source_components(adjacency)
    holds = len(groups) == 1
    if holds:
        roots = groups[0]
        detail = (f"directed spanning tree (possible roots: agents {_agents(names, roots)})"
                  + (f"; connectivity alpha = {alpha:.6g}" if alpha is not None else ""))
    else:
        shown = "; ".join("{" + _agents(names, g) + "}" for g in groups[:5])
        detail = (f"Assumption 3 fails: L has {len(groups)} zero eigenvalues, because the graph has no "
                  f"directed spanning tree: {len(groups)} groups of agents receive from no one outside "
                  f"their group: {shown}. Add edges so that one agent's information reaches every agent.")
    return AssumptionCheck("3", "L has a single zero eigenvalue (directed spanning tree)", holds,
                           alpha, detail, {"source_groups": len(groups)})


def assumption5(adjacency: sp.sparray, names: tuple[str, ...]) -> AssumptionCheck:
    """The graph is undirected (a_ij = a_ji)."""
    pair = asymmetric_pair(adjacency)
    holds = pair is None
    if holds:
        detail = "undirected graph (a_ij = a_ji)"
    else:
        adj = sp.csr_array(adjacency)
        i, j = pair
        detail = (f"Assumption 5 fails: the graph is directed: agent {names[i]} receives from agent "
                  f"{names[j]} (a = {adj[i, j]:g}) but agent {names[j]} receives from agent {names[i]} "
                  f"with a = {adj[j, i]:g}. The adaptive design (Theorem 5) needs an undirected graph; "
                  "use mode leaderless for a directed one.")
    return AssumptionCheck("5", "undirected graph", holds, None, detail)


def assumption6(adjacency: sp.sparray, leader: int, names: tuple[str, ...]) -> AssumptionCheck:
    """A spanning tree rooted at the leader, who receives from no one (so L's row is zero)."""
    adj = sp.csr_array(adjacency)
    row = adj[[leader]].tocoo()
    senders = row.col[row.data > 0]
    if senders.size:
        detail = (f"Assumption 6 fails: agent {names[leader]} is the leader but receives from agent "
                  f"{names[int(senders[0])]}; the leader's row of the adjacency must be zero.")
        return AssumptionCheck("6", "spanning tree rooted at the leader", False, None, detail)
    missed = unreached_from(adj, leader)
    if missed.size:
        detail = (f"Assumption 6 fails: there is no spanning tree rooted at the leader, agent "
                  f"{names[leader]}: its information never reaches agents {_agents(names, missed)}.")
        return AssumptionCheck("6", "spanning tree rooted at the leader", False, None, detail,
                               {"unreached": int(missed.size)})
    return AssumptionCheck("6", "spanning tree rooted at the leader", True, None,
                           f"spanning tree rooted at the leader, agent {names[leader]}")


def graph_assumptions(mode: str, adjacency: sp.sparray, names: tuple[str, ...],
                      leader: int | None = None, alpha: float | None = None) -> list[AssumptionCheck]:
    """The graph assumptions a design mode rests on: 6 (leader-follower), 3, and 5 (adaptive)."""
    if mode == "leader-follower":
        return [assumption6(adjacency, leader, names)]
    checks = [assumption3(adjacency, names, alpha)]
    if mode == "adaptive":
        checks.append(assumption5(adjacency, names))
    return checks


def require(checks) -> None:
    """Raise AssumptionError with the first failed check's message."""
    for check in checks:
        if not check.holds:
            raise AssumptionError(check.detail)

