"""The paper's Assumptions 1, 2, 3, 5 and 6 (and Lemma 1), each with its margin.

A check never raises: it returns an ``AssumptionCheck`` holding the number it rests
on; ``require`` turns the first failure into an ``AssumptionError`` (exit 1).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from cdr_design.spec import Mode

from cdr_design.errors import AssumptionError
from cdr_design.synthesis.graph import source_components, unreached_from
from cdr_design.rules import (EDGE_SYMMETRY_ULPS, MATCHED_RTOL, STRUCTURE_RTOL, digits, edge_asymmetry,
                              imaginary_axis_bound, matched_residual, pbh_margin)

__all__ = [
    "AssumptionCheck",
    "assumption1",
    "assumption2",
    "lemma1",
    "assumption3",
    "assumption5",
    "assumption6",
    "graph_assumptions",
    "system_assumptions",
    "assumption_list",
    "require",
]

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
    """Matched disturbance: D = B F (rule :func:`cdr_design.rules.matched_residual`)."""
    v = matched_residual(B, F, D)
    detail = (f"D = B F with relative residual {v.value:.2e}" if v.holds else
              f"Assumption 1 fails: the disturbance is not matched: F leaves "
              f"||D - B F||_F / max(||D||_F, ||B||_F ||F||_F) = {v.value:.3e} (must be at most "
              f"{MATCHED_RTOL:g}); D must lie in the range of B.")
    return AssumptionCheck("1", "matched disturbance D = B F", v.holds, v.value, detail)


def assumption2(S: np.ndarray, D: np.ndarray) -> AssumptionCheck:
    """Eigenvalues of S distinct and on the imaginary axis; (S, D) observable (scale-free PBH)."""
    s = S.shape[0]
    bound = imaginary_axis_bound(S)
    eig = np.linalg.eigvals(S)
    off_axis = float(np.abs(eig.real).max())
    gaps = np.abs(eig[:, None] - eig[None, :]) + np.diag(np.full(s, np.inf))
    separation = float(gaps.min()) if s > 1 else np.inf
    pbh = pbh_margin(S, D)
    numbers = {"max_abs_real_part": off_axis, "min_eigenvalue_separation": separation,
               "pbh_relative_margin": pbh.value,
               "eigenvalues": [[float(v.real), float(v.imag)] for v in eig]}
    problems = []
    if off_axis > bound:
        problems.append(f"an eigenvalue of S has real part {off_axis:.3e} (must be 0: on the imaginary "
                        f"axis, within {STRUCTURE_RTOL:g} x max(1, ||S||) = {bound:.1e})")
    if separation <= bound:
        problems.append(f"two eigenvalues of S are {separation:.3e} apart (they must be distinct, "
                        f"more than {STRUCTURE_RTOL:g} x max(1, ||S||) = {bound:.1e})")
    if not pbh.holds:
        problems.append(f"(S, D) is unobservable or numerically ill-conditioned: the least singular value "
                        f"of [(lambda I - S) / ||S||; D / ||D||] over the eigenvalues of S (in the given or the "
                        f"balanced coordinates, whichever is larger) is {pbh.value:.3e}, not above {STRUCTURE_RTOL:g}")
    holds = not problems
    detail = ("eigenvalues of S distinct and imaginary; (S, D) observable, relative PBH margin "
              f"{pbh.value:.4g}" if holds else "Assumption 2 fails: " + "; ".join(problems) + ".")
    return AssumptionCheck("2", "exosystem: distinct imaginary eigenvalues, (S, D) observable",
                           holds, pbh.value, detail, numbers)


def lemma1(A_H: np.ndarray, H: np.ndarray) -> AssumptionCheck:
    """(A_H, H) observable (follows from Assumption 2 by Lemma 1); scale-free PBH margin.

    :func:`cdr_design.rules.pbh_margin` takes the larger of the margin in the given
    coordinates and after diagonal balancing, so D x 1e8 or A x 1e4 (which cannot
    change observability) do not fail here; whether the LMI can then be solved at
    that scale is the observer's to say (``cdr_design.synthesis.observer``).
    """
    pbh = pbh_margin(A_H, H)
    detail = (f"(A_H, H) observable, relative PBH margin {pbh.value:.4g}" if pbh.holds else
              f"Lemma 1 fails: (A_H, H) is unobservable or numerically ill-conditioned (relative PBH "
              f"margin {pbh.value:.3e} in the given and the balanced coordinates, not above {STRUCTURE_RTOL:g}), "
              "so the LMI (4) has no reliable solution; rescale the states or check D and S.")
    return AssumptionCheck("lemma1", "(A_H, H) observable", pbh.holds, pbh.value, detail)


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
    """The graph is undirected: ``a_ij = a_ji`` per edge (rule :func:`cdr_design.rules.edge_asymmetry`)."""
    worst = edge_asymmetry(adjacency)
    if worst is None:
        return AssumptionCheck("5", "undirected graph", True, None,
                               f"undirected graph (a_ij = a_ji for every edge, to {EDGE_SYMMETRY_ULPS} ulps)")
    i, j = worst.i, worst.j
    back = (f"with a = {digits(worst.a_ji)}" if worst.a_ji else "not at all")
    detail = (f"Assumption 5 fails: the graph is directed: agent {names[i]} receives from agent "
              f"{names[j]} with a = {digits(worst.a_ij)}, but agent {names[j]} receives from agent "
              f"{names[i]} {back} (relative difference {worst.relative_gap:.3g}; an undirected edge's two "
              f"weights may differ by at most {EDGE_SYMMETRY_ULPS} eps = {worst.bound:.2g} of the larger). "
              "The adaptive design (Theorem 5) needs an undirected graph; use mode leaderless for a "
              "directed one.")
    return AssumptionCheck("5", "undirected graph", False, worst.relative_gap, detail)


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


def graph_assumptions(mode: Mode, adjacency: sp.sparray, names: tuple[str, ...],
                      leader: int | None = None, alpha: float | None = None) -> list[AssumptionCheck]:
    """The graph assumptions a design mode rests on: 6 (leader-follower), 3, and 5 (adaptive)."""
    if Mode(mode) is Mode.LEADER_FOLLOWER:
        return [assumption6(adjacency, leader, names)]
    checks = [assumption3(adjacency, names, alpha)]
    if Mode(mode) is Mode.ADAPTIVE:
        checks.append(assumption5(adjacency, names))
    return checks


def system_assumptions(spec, A_H: np.ndarray, H: np.ndarray) -> list[AssumptionCheck]:
    """The assumptions on one agent, in order: 1 (D = B F), 2 (the exosystem), Lemma 1."""
    sysm = spec.system
    return [assumption1(sysm.B, sysm.F, sysm.D), assumption2(sysm.S, sysm.D), lemma1(A_H, H)]


def assumption_list(spec, A_H: np.ndarray, H: np.ndarray, adjacency: sp.sparray,
                    alpha: float | None = None) -> list[AssumptionCheck]:
    """Every assumption a design of ``spec`` rests on, in the order a document lists them:
    :func:`system_assumptions`, then :func:`graph_assumptions` (6; or 3 with the
    connectivity ``alpha`` as its margin when it is known, and 5 for adaptive)."""
    return system_assumptions(spec, A_H, H) + graph_assumptions(
        spec.design.mode, adjacency, spec.graph.agents, spec.design.leader, alpha)


def require(checks) -> None:
    """Raise AssumptionError with the first failed check's message."""
    for check in checks:
        if not check.holds:
            raise AssumptionError("", check.detail, assumption=check.key)

