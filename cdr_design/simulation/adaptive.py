"""The adaptive design (Theorem 5, (27)-(29)): one gain per undirected edge, integrated by
``solve_ivp`` on the shared closed-loop operator (:mod:`cdr_design.simulation.operator`),
its coupling applied edge by edge through a sparse edge-by-agent incidence matrix.

RK45 (:data:`ADAPTIVE_METHOD`, tolerances :data:`ADAPTIVE_RTOL`, :data:`ADAPTIVE_ATOL`) was
chosen over the stiff LSODA and BDF, which build dense finite-difference Jacobians and were
about ten times slower on a 50-agent network (all three agreed to about 1e-6); BDF with
the exact sparse Jacobian takes over when a large c0 makes the coupling stiff
(:data:`ADAPTIVE_STIFF_NORM_TIME`).  A network whose common mode diverges is stopped
where its disagreement can no longer be resolved (:func:`cdr_design.rules.resolvable_growth`).
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import numpy as np
import scipy.integrate
import scipy.sparse as sp

from cdr_design.errors import SimulationError
from cdr_design.rules import resolvable_growth, spectral_abscissa
from cdr_design.simulation.integrators import Progress
from cdr_design.simulation.operator import ClosedLoop, closed_loop
from cdr_design.simulation.problem import Problem, numerical_failures, trajectory_array

__all__ = ["ADAPTIVE_METHOD", "ADAPTIVE_RTOL", "ADAPTIVE_ATOL", "ADAPTIVE_STIFF_NORM_TIME", "simulate_adaptive"]

#: ``solve_ivp`` method for the adaptive design.
ADAPTIVE_METHOD: str = "RK45"
#: Relative tolerance of the adaptive design's integrator.
ADAPTIVE_RTOL: float = 1e-8
#: Absolute tolerance of the adaptive design's integrator.
ADAPTIVE_ATOL: float = 1e-10


def _undirected_edges(adj: sp.csr_matrix) -> tuple[np.ndarray, np.ndarray]:
    """Edges ``(i, j)``, ``i < j``, of a symmetric adjacency and their weights ``(a_ij + a_ji) / 2``.

    Returns
    -------
    edges : ndarray of int, shape (E, 2)
    weights : ndarray, shape (E,)
    """
    # The two directions of an edge may differ by the few ulps that
    # rules.edge_asymmetry allows; the edge's weight is their mean (exactly a_ij
    # when they are equal), so the result does not depend on which one is read.
    sym = sp.csr_matrix(adj, dtype=float)
    upper = sp.triu((sym + sym.T) * 0.5, k=1).tocoo()
    order = np.lexsort((upper.col, upper.row))
    edges = np.column_stack([upper.row[order], upper.col[order]]).astype(np.int64)
    return edges.reshape(-1, 2), upper.data[order].astype(float)


def _incidence(edges: np.ndarray, N: int) -> sp.csr_matrix:
    """Edge-by-agent incidence, shape (E, N): row e is ``+1`` at i and ``-1`` at j."""
    E = edges.shape[0]
    rows = np.repeat(np.arange(E), 2)
    data = np.tile([1.0, -1.0], E)
    return sp.csr_matrix((data, (rows, edges.ravel())), shape=(E, N))


def _adaptive_operator(A, B, D, S, K, F, G_x, G_w, edges: np.ndarray, N: int) -> ClosedLoop:
    """The shared closed-loop operator with ``c = 1``: the gains sit in the weighted Laplacian."""
    unweighted = sp.csr_matrix((N, N))  # the coupling is passed to ClosedLoop.local
    return closed_loop(A, B, D, S, K, F, G_x, G_w, unweighted, 1.0)


def _make_adaptive_rhs(
    A: np.ndarray,
    B: np.ndarray,
    D: np.ndarray,
    S: np.ndarray,
    K: np.ndarray,
    F: np.ndarray,
    G_x: np.ndarray,
    G_w: np.ndarray,
    edges: np.ndarray,
    weights: np.ndarray,
    N: int,
) -> Callable[[float, np.ndarray], np.ndarray]:
    """Right-hand side of the adaptive closed loop (27)-(29), on the shared operator.

    The state is ``y = [X.ravel(), c]``: the agent-major ``(N, d)`` state matrix
    (``[x, w, chi, z]`` per agent, as for the fixed-gain designs) and the E edge gains;
    ``edges`` (E, 2) and ``weights`` (E,) are the undirected edges and their ``a_ij``.
    ``X' = X M' + (L_c rho) P'`` with ``L_c = inc' diag(c a) inc`` applied edge by edge.
    """
    op = _adaptive_operator(A, B, D, S, K, F, G_x, G_w, edges, N)
    inc = _incidence(edges, N)
    inc_t = inc.T.tocsr()
    size = N * op.d

    def rhs(_t: float, y: np.ndarray) -> np.ndarray:
        X, c = y[:size].reshape(N, op.d), y[size:]
        diff = inc @ op.rho(X)  # (E, n): rho_i - rho_j
        flow = inc_t @ ((c * weights)[:, None] * diff)  # (N, n): sum_j c_ij a_ij (rho_i - rho_j)
        dc = np.einsum("ek,ek->e", diff, diff)
        return np.concatenate([op.local(X, flow).ravel(), dc])

    return rhs


def _make_adaptive_jacobian(
    A: np.ndarray, B: np.ndarray, D: np.ndarray, S: np.ndarray, K: np.ndarray, F: np.ndarray,
    G_x: np.ndarray, G_w: np.ndarray, edges: np.ndarray, weights: np.ndarray, N: int,
) -> Callable[[float, np.ndarray], sp.csc_matrix]:
    """The exact sparse Jacobian of :func:`_make_adaptive_rhs`, for the stiff route.

    With ``L_c = inc' diag(c a) inc`` (the gain-weighted Laplacian), ``C = P R`` the
    operator's coupling block and ``diff = inc (X R')``: ``dX'/dX = I (x) M + L_c (x) C``;
    ``dX_i'/dc_e = inc_ei a_e P diff_e``; ``dc_e'/dX_j = 2 inc_ej diff_e' R``.
    """
    op = _adaptive_operator(A, B, D, S, K, F, G_x, G_w, edges, N)
    d, n = op.d, op.n
    E = edges.shape[0]
    size = N * d
    inc = _incidence(edges, N).tocoo()
    inc_csr = inc.tocsr()
    C = op.coupling_block()
    R = np.zeros((n, d))
    R[:, :n], R[:, n + op.s:2 * n + op.s] = np.eye(n), -np.eye(n)
    const = sp.bmat([[sp.kron(sp.identity(N, format="csr"), sp.csr_matrix(op.M)), None],
                     [None, sp.csr_matrix((E, E))]], format="csr")
    er, ag, sign = inc.row, inc.col, inc.data  # one entry per (edge, agent) incidence
    width = np.arange(d)[None, :]
    rows_top = (ag[:, None] * d + width).ravel()
    cols_top = np.repeat(er, d)
    rows_bottom = np.repeat(er, d)

    def jac(_t: float, y: np.ndarray) -> sp.csc_matrix:
        X, c = y[:size].reshape(N, d), y[size:]
        diff = inc_csr @ op.rho(X)  # (E, n)
        lap = (inc_csr.T @ sp.diags(c * weights) @ inc_csr).tocsr()
        dX_dX = sp.kron(lap, sp.csr_matrix(C))
        dX_dc = sp.csr_matrix(((sign[:, None] * ((diff * weights[:, None]) @ op.P.T)[er]).ravel(),
                               (rows_top, cols_top)), shape=(size, E))
        dc_dX = sp.csr_matrix(((2.0 * sign[:, None] * (diff @ R)[er]).ravel(), (rows_bottom, rows_top)),
                              shape=(E, size))
        varying = sp.bmat([[dX_dX, dX_dc], [dc_dX, None]], format="csr")
        return (const + varying).tocsc()

    return jac


#: Above this ``c0 ||G H|| 2 max_i sum_j a_ij x horizon`` (about the number of RK45 steps
#: the coupling's stiffness forces, since the gains only grow from c0), the adaptive
#: design is integrated by BDF with its exact sparse Jacobian instead of RK45.
ADAPTIVE_STIFF_NORM_TIME: float = 2e4


def simulate_adaptive(p: Problem, tolerance: float,
                       progress: Progress | None) -> tuple[np.ndarray, np.ndarray, np.ndarray, str]:
    """Adaptive design: (x, w, chi, z) as (T, N, d), gains (T, E), edges (E, 2), label.

    The integration stops, with a SimulationError, once the states have grown past
    :func:`cdr_design.rules.resolvable_growth` times their initial size: beyond it
    the disagreement is below the integrator's noise (and RK45 grinds on tiny steps).
    """
    edges, weights = _undirected_edges(p.adjacency)
    rhs = _make_adaptive_rhs(p.A, p.B, p.D, p.S, p.K, p.F, p.G_x, p.G_w, edges, weights, p.N)
    N, d = p.N, 2 * (p.n + p.s)
    states_end = N * d
    X0 = trajectory_array(dataclasses.replace(p, t=p.t[:1]))[0]
    y0 = np.concatenate([X0.ravel(), np.full(edges.shape[0], p.c0)])
    growth = resolvable_growth(tolerance, ADAPTIVE_RTOL)
    limit = growth * max(1.0, float(np.abs(y0[:states_end]).max()))
    span = float(p.t[-1] - p.t[0])

    def grown(time: float, y: np.ndarray) -> float:
        if progress is not None:
            progress((time - p.t[0]) / span)
        return limit - float(np.abs(y[:states_end]).max())

    grown.terminal = True
    degree = float(np.asarray(abs(p.adjacency).sum(axis=1)).max())
    stiffness = p.c0 * float(np.linalg.norm(np.vstack([p.G_x, p.G_w]), 2)) * 2.0 * degree
    method, extra = ADAPTIVE_METHOD, {}
    if stiffness * span > ADAPTIVE_STIFF_NORM_TIME:
        method = "BDF"
        extra = {"jac": _make_adaptive_jacobian(p.A, p.B, p.D, p.S, p.K, p.F, p.G_x, p.G_w, edges,
                                                weights, p.N)}
    with numerical_failures(f"adaptive ({method})"):
        sol = scipy.integrate.solve_ivp(
            rhs, (p.t[0], p.t[-1]), y0, method=method, t_eval=p.t, rtol=ADAPTIVE_RTOL,
            atol=ADAPTIVE_ATOL, events=grown, **extra,
        )
    if sol.status == 1:
        t_stop = float(sol.t_events[0][0])
        absc = spectral_abscissa(p.A)
        raise SimulationError(
            "simulation",
            f"the states grew to {growth:g} times their initial size by t = {t_stop:.3g} s, beyond "
            f"which the integrator's relative accuracy {ADAPTIVE_RTOL:g} cannot resolve a disagreement "
            f"of {tolerance:g} of the initial one. The network's mean follows A (spectral abscissa "
            f"{absc:.3g}): the adaptive protocol feeds back relative states only, so it does not "
            "stabilise the common trajectory of an unstable plant. Shorten simulation.horizon, or "
            "stabilise A in the plant model.",
        )
    if not sol.success:
        raise SimulationError("simulation", f"adaptive integration failed: {sol.message}")
    T = p.t.size
    states = sol.y[:states_end].T.reshape(T, N, d)
    gains = sol.y[states_end:].T
    label = f"adaptive: solve_ivp {method}" + (", exact sparse Jacobian" if extra else "") + \
        f", rtol={ADAPTIVE_RTOL:g}, atol={ADAPTIVE_ATOL:g}"
    return states, gains, edges, label


