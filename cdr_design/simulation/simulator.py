"""Closed-loop simulation of the three consensus disturbance rejection designs.

The *true* network is simulated in physical coordinates: plant states ``x_i``,
disturbance (exosystem) states ``w_i`` and observer states ``chi_i``, ``z_i`` of
Ding (IEEE TIE, 2015), from plain arrays.  It depends on the rest of the toolkit
only for its error family (:mod:`cdr_design.errors`: a bad argument is a
``SpecError`` naming the argument, a failed integration a ``SimulationError``) and
for the one rule that decides whether a graph is undirected
(:func:`cdr_design.rules.edge_asymmetry`, the rule Assumption 5 applies), so that
the design, the verifier and the simulator cannot disagree about a graph.  With ``D = B F``, ``L = diag(adjacency @ 1) - adjacency`` and
``zeta_i = sum_j l_ij x_j = sum_j a_ij (x_i - x_j)``, every agent runs

* plant and exosystem (1), (2): ``x_i' = A x_i + B u_i + D w_i``, ``w_i' = S w_i``;
* control (10), (26), (43): ``u_i = -K chi_i - F z_i``;

and the observers of the chosen design:

``"leaderless"`` (Theorem 4, (11), (12))
    ``chi_i' = (A - B K) chi_i + c G_x (zeta_i - sum_j l_ij chi_j)`` and
    ``z_i' = S z_i + c G_w (zeta_i - sum_j l_ij chi_j)``.
``"leader-follower"`` (Theorem 6, (43)-(45))
    the leader receives from no one, takes no control (``u_leader = 0``) and runs no
    observer (its ``chi``, ``z`` are reported as zero), so its own disturbance is not
    rejected: the followers track the *disturbed* leader (``docs/maths.md``, M7).  Followers
    run (11), (12) with the sum over ``chi_j`` restricted to followers (``Lbar``),
    while ``zeta_i`` includes the leader's state.
``"adaptive"`` (Theorem 5, (27)-(29), undirected graph)
    ``rho_i = x_i - chi_i``; one gain ``c_e`` per undirected edge ``e = {i, j}``, so
    ``c_ij = c_ji`` by construction (``docs/maths.md``, M8), ``c_e(0) = c0``;
    ``chi_i' = (A - B K) chi_i + G_x sum_j c_ij a_ij (rho_i - rho_j)``,
    ``z_i' = S z_i + G_w sum_j c_ij a_ij (rho_i - rho_j)`` and
    ``c_e' = |rho_i - rho_j|^2`` (unweighted, as in the paper).

Observers start at zero.

Integrators
-----------
All three designs share one closed-loop operator (:mod:`cdr_design.simulation.operator`):
on the (N, d) state matrix ``X`` (``d = 2(n + s)``, one row ``[x, w, chi, z]`` per agent),
``X' = X M' + (Lw (X R')) P'`` with a per-agent block M, the exchanged ``rho = x - chi``
and a Laplacian ``Lw``: ``c L`` for the fixed-gain designs, the gain-weighted Laplacian
of the adaptive one.  The trajectories fill one (T, N, d) array; the result's x, w,
chi, z are read-only views of it and u is computed on demand.

The fixed-gain designs are linear time-invariant; :mod:`cdr_design.simulation.integrators`
integrates them along one of four routes, ``"auto"`` choosing from the operator's
measured size and coupling strength (:func:`~cdr_design.simulation.integrators.choose_route`):
dense ``expm`` of the assembled matrix for small networks, the Laplacian ``series`` on
the structured operator (the default beyond), the stiff route (``bdf``, on the
assembled sparse matrix) when a large c makes the coupling stiff; ``sparse``
(``expm_multiply``) on request.  ``make bench`` times them against scipy.

The adaptive design is nonlinear and is integrated with ``solve_ivp`` (method
:data:`ADAPTIVE_METHOD`, tolerances :data:`ADAPTIVE_RTOL`, :data:`ADAPTIVE_ATOL`),
on the same operator, its coupling applied edge by edge through a sparse
edge-by-agent incidence matrix (one gain per undirected edge); BDF with its exact
sparse Jacobian when a large c0 makes it stiff (:data:`ADAPTIVE_STIFF_NORM_TIME`).
The explicit RK45 was chosen over the stiff LSODA and BDF, which build dense
finite-difference Jacobians and were about ten times slower on a 50-agent network
(all three agreed to about 1e-6).  A network whose common mode diverges is stopped
where its disagreement can no longer be resolved (:func:`cdr_design.rules.resolvable_growth`).
"""

from __future__ import annotations

import functools
import dataclasses
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Callable

import numpy as np
import scipy.integrate
import scipy.linalg
import scipy.sparse as sp
import scipy.sparse.linalg  # noqa: F401 - tests patch the integrators' scipy through this module

from cdr_design.errors import SimulationError, SpecError
from cdr_design.synthesis.graph import laplacian
from cdr_design.rules import edge_asymmetry, resolvable_growth, spectral_abscissa
from cdr_design.simulation.integrators import (BDF_ATOL_SCALE, BDF_CLAIM, BDF_RTOL, EXPM_MAX_STATES, ROUTE_RTOL,
                                             SERIES_MAX_STRENGTH_TIME, Progress, choose_route,
                                             coupling_strength, integrate)
from cdr_design.simulation.operator import ClosedLoop, closed_loop
from cdr_design.spec import Mode

__all__ = [
    "MODES",
    "METHODS",
    "EXPM_MAX_STATES",
    "SERIES_MAX_STRENGTH_TIME",
    "ADAPTIVE_METHOD",
    "ADAPTIVE_RTOL",
    "ADAPTIVE_ATOL",
    "SimulationResult",
    "simulate",
]

#: The three designs: Theorem 4, Theorem 5, Theorem 6.
MODES: tuple[str, ...] = tuple(m.value for m in Mode)
#: Integrator choices for the fixed-gain (LTI) designs.
#: ``"auto"`` is :func:`cdr_design.simulation.integrators.choose_route`.
METHODS: tuple[str, ...] = ("auto", "expm", "series", "sparse", "stiff", "bdf")
#: ``solve_ivp`` method for the adaptive design.
ADAPTIVE_METHOD: str = "RK45"
#: Relative tolerance of the adaptive design's integrator.
ADAPTIVE_RTOL: float = 1e-8
#: Absolute tolerance of the adaptive design's integrator.
ADAPTIVE_ATOL: float = 1e-10


# --------------------------------------------------------------------------- result


@dataclass(frozen=True)
class SimulationResult:
    """Sampled closed-loop trajectories of one design (arrays are read-only).

    Attributes
    ----------
    mode : str
        ``"leaderless"``, ``"adaptive"`` or ``"leader-follower"``.
    t : ndarray, shape (T,)
        Sample times, ``linspace(0, horizon, samples)``.
    x : ndarray, shape (T, N, n)
        Plant states.  ``x``, ``w``, ``chi`` and ``z`` are read-only views of one
        ``(T, N, 2(n + s))`` array (no copies).
    w : ndarray, shape (T, N, s)
        Disturbance (exosystem) states.
    chi : ndarray, shape (T, N, n)
        State observers; zero for the leader.
    z : ndarray, shape (T, N, s)
        Disturbance observers; zero for the leader.
    gains : ndarray, shape (T, E), or None
        Adaptive gains, one per undirected edge (adaptive design only).
    edges : ndarray of int, shape (E, 2), or None
        The undirected edges ``(i, j)``, ``i < j``, in the order of ``gains``.
    leader : int or None
        Index of the leader (leader-follower design only).
    method : str
        The integrator used, with its tolerances.
    rtol : float
        The route's relative accuracy (:data:`ROUTE_RTOL`): a disagreement smaller than
        ``rtol`` times the largest state is below its noise.
    K, F : ndarray
        The feedback gains, from which :attr:`u` is computed.
    spec : Spec or None
        The spec simulated (set by ``cdr.simulate``; :meth:`plot` needs it).
    checks : tuple of Check
        The verdicts on the run (consensus, observer error, ...; set by ``cdr.simulate``).
    """

    mode: str
    t: np.ndarray
    x: np.ndarray
    w: np.ndarray
    chi: np.ndarray
    z: np.ndarray
    gains: np.ndarray | None
    edges: np.ndarray | None
    leader: int | None
    method: str
    rtol: float = 0.0
    K: np.ndarray | None = None
    F: np.ndarray | None = None
    spec: object = None
    checks: tuple = ()

    def plot(self) -> list:
        """The run's figures (the paper's Figs. 1-3, the disagreement, the adaptive gains)
        as matplotlib ``Figure`` objects: nothing is shown or saved (``fig.savefig``).

        Raises
        ------
        SimulationError
            Field ``spec``: a run made without its spec (``cdr.simulate`` sets it).
        """
        if self.spec is None:
            raise SimulationError("spec", "plot() needs the spec this run simulated (agent names, states, "
                                          "tolerance): simulate with cdr.simulate")
        from cdr_design.simulation.plots import iter_figures

        return [fig for _, fig in iter_figures(self.spec, self)]

    @property
    def u(self) -> np.ndarray:
        """Inputs ``u_i = -K chi_i - F z_i``, shape (T, N, m), computed on each access (not
        stored: at 100,000 agents every stored (T, N, .) array costs as much as a state);
        exactly zero for the leader."""
        u = -(self.chi @ self.K.T) - self.z @ self.F.T
        if self.leader is not None:
            u[:, self.leader] = 0.0
        return u

    @functools.cached_property
    def disagreement(self) -> np.ndarray:
        """Consensus error over time (computed once).

        Returns
        -------
        ndarray, shape (T,)
            Leader-follower: ``max_i ||x_i - x_leader||_2``; otherwise
            ``max_i ||x_i - mean_j x_j||_2``.
        """
        return self._per_block(self._disagreement)

    @functools.cached_property
    def observer_error(self) -> np.ndarray:
        """Observer error over time (computed once).

        Returns
        -------
        ndarray, shape (T,)
            Leaderless / adaptive: ``max_i ||e_i - mean_j e_j||_2`` with
            ``e_i = [x_i - chi_i; w_i - z_i]``.  Leader-follower: the maximum over
            followers of ``||[x_i - x_l - chi_i; w_i - w_l - z_i]||_2``.
        """
        return self._per_block(self._observer_error)

    def _per_block(self, series) -> np.ndarray:
        """``series(slice)`` over blocks of samples: the temporaries stay a fraction of one
        state array (:data:`SAMPLE_BLOCK` samples at a time), whatever the run's length."""
        T = self.t.size
        return np.concatenate([series(slice(k, min(k + SAMPLE_BLOCK, T))) for k in range(0, T, SAMPLE_BLOCK)])

    def _disagreement(self, block: slice) -> np.ndarray:
        x = self.x[block]
        if self.leader is not None:
            ref = x[:, self.leader : self.leader + 1, :]
        else:
            ref = x.mean(axis=1, keepdims=True)
        return np.linalg.norm(x - ref, axis=2).max(axis=1)

    def _observer_error(self, block: slice) -> np.ndarray:
        x, w, chi, z = self.x[block], self.w[block], self.chi[block], self.z[block]
        if self.leader is not None:
            l = self.leader
            e = np.concatenate([x - x[:, l : l + 1] - chi, w - w[:, l : l + 1] - z], axis=2)
            e = np.delete(e, l, axis=1)
            if e.shape[1] == 0:  # a leader alone
                return np.zeros(x.shape[0])
        else:
            e = np.concatenate([x - chi, w - z], axis=2)
            e = e - e.mean(axis=1, keepdims=True)
        return np.linalg.norm(e, axis=2).max(axis=1)


#: Samples per block of :meth:`SimulationResult.disagreement` and ``observer_error``.
SAMPLE_BLOCK: int = 16


# ----------------------------------------------------------------------- validation


@dataclass(frozen=True)
class _Problem:
    """Validated inputs; ``D = B F``, ``L`` the sparse Laplacian (CSR)."""

    mode: str
    A: np.ndarray
    B: np.ndarray
    D: np.ndarray
    S: np.ndarray
    F: np.ndarray
    K: np.ndarray
    G_x: np.ndarray
    G_w: np.ndarray
    adjacency: sp.csr_matrix
    L: sp.csr_matrix
    c: float | None
    c0: float | None
    leader: int | None
    x0: np.ndarray
    w0: np.ndarray
    t: np.ndarray

    @property
    def N(self) -> int:
        return self.x0.shape[0]

    @property
    def n(self) -> int:
        return self.A.shape[0]

    @property
    def s(self) -> int:
        return self.S.shape[0]


def _matrix(name: str, value, shape: tuple[int | None, int | None]) -> np.ndarray:
    """A finite real 2-D float array of the given shape (``None``: any size)."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise SpecError(name, f"expected a real matrix ({exc})") from None
    expected = tuple("?" if d is None else d for d in shape)
    if arr.ndim != 2 or any(d is not None and d != a for d, a in zip(shape, arr.shape)):
        exp = "(" + ", ".join(str(d) for d in expected) + ")"
        raise SpecError(name, f"expected {exp}, found {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise SpecError(name, "entries must be finite")
    return arr


def _scalar(name: str, value, *, positive: bool) -> float:
    """A finite real number, positive (or nonnegative)."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise SpecError(name, f"expected a real number, found {value!r}")
    v = float(value)
    if not np.isfinite(v) or (v <= 0 if positive else v < 0):
        raise SpecError(name, f"expected a finite {'positive' if positive else 'nonnegative'} number, found {v}")
    return v


def _adjacency(value) -> sp.csr_matrix:
    """A nonnegative square sparse adjacency with zero diagonal (row = receiver)."""
    try:
        adj = sp.csr_matrix(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise SpecError("adjacency", f"expected a sparse or dense (N, N) matrix ({exc})") from None
    if adj.ndim != 2 or adj.shape[0] != adj.shape[1] or adj.shape[0] == 0:
        raise SpecError("adjacency", f"expected a square (N, N) matrix with N >= 1, found {adj.shape}")
    adj.eliminate_zeros()
    if not np.all(np.isfinite(adj.data)) or np.any(adj.data < 0):
        raise SpecError("adjacency", "weights must be finite and nonnegative")
    if np.any(adj.diagonal() != 0):
        raise SpecError("adjacency", "diagonal must be zero (no self-loops)")
    return adj


def _laplacian(adj: sp.csr_matrix) -> sp.csr_matrix:
    """``L = diag(adj @ 1) - adj`` (:func:`cdr_design.synthesis.graph.laplacian`: one home), CSR."""
    return sp.csr_matrix(laplacian(adj))


def _check_mode_parameters(mode: str, adj: sp.csr_matrix, c, c0, leader, N: int):
    """Validate ``c``, ``c0``, ``leader`` and the graph for the chosen design."""
    if mode is Mode.ADAPTIVE:
        if c is not None:
            raise SpecError("c", "not used by the adaptive design (pass None; gains start at c0)")
        c0 = _scalar("c0", c0, positive=False)
        worst = edge_asymmetry(adj)
        if worst is not None:
            back = f"with a = {worst.a_ji!r}" if worst.a_ji else "not at all"
            raise SpecError(
                "adjacency",
                f"the adaptive design needs an undirected (symmetric) graph: agent {worst.i} receives "
                f"from agent {worst.j} with a = {worst.a_ij!r}, but agent {worst.j} receives from agent "
                f"{worst.i} {back} (relative difference {worst.relative_gap:.3g}; rule "
                f"cdr_design.rules.edge_asymmetry allows {worst.bound:.2g} per edge)")
    else:
        if c0 is not None:
            raise SpecError("c0", f"only used by the adaptive design (pass None for {mode!r})")
        c = _scalar("c", c, positive=True)
    if mode is Mode.LEADER_FOLLOWER:
        if isinstance(leader, bool) or not isinstance(leader, (int, np.integer)) or not 0 <= leader < N:
            raise SpecError("leader", f"expected an agent index in [0, {N}), found {leader!r}")
        leader = int(leader)
        if adj[leader].nnz:
            raise SpecError("adjacency", f"the leader (agent {leader}) must receive from no one")
    elif leader is not None:
        raise SpecError("leader", f"only used by the leader-follower design (pass None for {mode!r})")
    return (None if c is None else float(c)), (None if c0 is None else float(c0)), leader


def _validate(mode, A, B, S, F, adjacency, K, G_x, G_w, c, c0, leader, x0, w0, horizon, samples,
              D=None) -> _Problem:
    """Check shapes and values; every error names the offending argument."""
    canonical = Mode(mode) if isinstance(mode, str) and mode in MODES else None
    if canonical is None:
        raise SpecError("mode", f"expected one of {MODES}, found {mode!r}")
    A = _matrix("A", A, (None, None))
    n = A.shape[0]
    A = _matrix("A", A, (n, n))
    B = _matrix("B", B, (n, None))
    m = B.shape[1]
    S = _matrix("S", S, (None, None))
    s = S.shape[0]
    S = _matrix("S", S, (s, s))
    F = _matrix("F", F, (m, s))
    D = B @ F if D is None else _matrix("D", D, (n, s))
    K = _matrix("K", K, (m, n))
    G_x = _matrix("G_x", G_x, (n, n))
    G_w = _matrix("G_w", G_w, (s, n))
    adj = _adjacency(adjacency)
    N = adj.shape[0]
    x0 = _matrix("x0", x0, (N, n))
    w0 = _matrix("w0", w0, (N, s))
    c, c0, leader = _check_mode_parameters(canonical, adj, c, c0, leader, N)
    horizon = _scalar("horizon", horizon, positive=True)
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 2:
        raise SpecError("samples", f"expected an integer >= 2, found {samples!r}")
    t = np.linspace(0.0, horizon, int(samples))
    return _Problem(
        mode=canonical, A=A, B=B, D=D, S=S, F=F, K=K, G_x=G_x, G_w=G_w, adjacency=adj,
        L=_laplacian(adj), c=c, c0=c0, leader=leader, x0=x0, w0=w0, t=t,
    )


# ------------------------------------------------------------------ fixed-gain (LTI)


@contextmanager
def _numerical_failures(route: str):
    """Turn a numerical failure inside an integrator into a ``SimulationError``.

    The arguments are validated before this point, so what can still fail is the
    arithmetic on valid numbers (a singular BDF iteration matrix, an overflowing
    exponential, SuperLU's "factor is exactly singular"): a property of the
    document's numbers, reported as exit 1, never an internal error.  A Ctrl-C
    (KeyboardInterrupt) passes through.
    """
    try:
        yield
    except SimulationError:
        raise
    except (np.linalg.LinAlgError, ArithmeticError, RuntimeError) as exc:  # not ValueError: a bug
        raise SimulationError("simulation", f"the {route} integration failed on these numbers: "
                              f"{type(exc).__name__}: {exc}") from None


def _operator(p: _Problem, c: float) -> ClosedLoop:
    return closed_loop(p.A, p.B, p.D, p.S, p.K, p.F, p.G_x, p.G_w, p.L, c, p.leader)


def _trajectory_array(p: _Problem) -> np.ndarray:
    """The one (T, N, d) array of the run, ``[x, w, chi, z]`` per agent, row 0 the initial state."""
    out = np.empty((p.t.size, p.N, 2 * (p.n + p.s)))
    out[0, :, :p.n], out[0, :, p.n:p.n + p.s] = p.x0, p.w0
    out[0, :, p.n + p.s:] = 0.0  # observers start at zero
    return out


def _simulate_lti(p: _Problem, method: str, progress: Progress | None,
                  tolerance: float) -> tuple[np.ndarray, str, float]:
    """Fixed-gain designs: trajectories (T, N, d), the label and the route's relative accuracy.

    A trajectory that leaves the floating-point range (a diverging network over a long
    horizon) is a SimulationError that says when, not a verdict judged on inf and nan.
    """
    op = _operator(p, p.c)
    if method == "auto":
        method = choose_route(op.states, coupling_strength(op), float(p.t[-1] - p.t[0]))
    out = _trajectory_array(p)
    with _numerical_failures(method):
        label, rtol = integrate(op, method, out, p.t, progress,
                                growth=resolvable_growth(tolerance, BDF_RTOL))
    for k in range(p.t.size):  # one sample at a time: no full-size temporary
        if not np.isfinite(out[k]).all():
            raise SimulationError(
                "simulation", f"the states left the floating-point range by t = {p.t[k]:.4g} s: the network "
                              f"diverges (A's spectral abscissa is {spectral_abscissa(p.A):.3g}; an uncontrolled "
                              "leader, or the common trajectory, follows A). Shorten simulation.horizon "
                              "(--horizon).")
    return out, label, rtol


# ------------------------------------------------------------------------- adaptive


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


def _simulate_adaptive(p: _Problem, tolerance: float,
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
    X0 = _trajectory_array(dataclasses.replace(p, t=p.t[:1]))[0]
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
    with _numerical_failures(f"adaptive ({method})"):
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


# ------------------------------------------------------------------------------ API


def _frozen(a: np.ndarray | None) -> np.ndarray | None:
    """The array made read-only, without a copy; None passes."""
    if a is None:
        return None
    a = a.view()
    a.flags.writeable = False
    return a


def simulate(
    *,
    mode: str,
    A,
    B,
    S,
    F,
    adjacency,
    K,
    G_x,
    G_w,
    c: float | None,
    c0: float | None,
    leader: int | None,
    x0,
    w0,
    horizon: float,
    samples: int,
    method: str = "auto",
    D=None,
    tolerance: float = 1e-3,
    progress: Progress | None = None,
) -> SimulationResult:
    """Simulate the true closed-loop network of one design.

    Parameters
    ----------
    mode : {"leaderless", "adaptive", "leader-follower"}
        Theorem 4, Theorem 5 or Theorem 6 of the paper.
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    S : array_like, shape (s, s)
        Exosystem matrix.
    F : array_like, shape (m, s)
        Matched disturbance, ``D = B F``.
    adjacency : scipy.sparse matrix or array_like, shape (N, N)
        ``a_ij > 0`` when agent i receives agent j (row = receiver); nonnegative,
        zero diagonal.  Symmetric for ``"adaptive"``; the leader's row is zero for
        ``"leader-follower"``.
    K : array_like, shape (m, n)
        State feedback, ``A - B K`` Hurwitz.
    G_x : array_like, shape (n, n)
    G_w : array_like, shape (s, n)
        Observer gain ``G = [G_x; G_w]``.
    c : float or None
        Coupling gain (> 0) of the fixed-gain designs; None for ``"adaptive"``.
    c0 : float or None
        Initial value (>= 0) of every adaptive gain; None for the fixed-gain designs.
    leader : int or None
        Leader index for ``"leader-follower"``; None otherwise.
    x0 : array_like, shape (N, n)
        Initial plant states.
    w0 : array_like, shape (N, s)
        Initial disturbance states.  Observers start at zero.
    horizon : float
        Final time (> 0).
    samples : int
        Number (>= 2) of output times ``linspace(0, horizon, samples)``.
    D : array_like, shape (n, s), optional
        The plant's disturbance matrix; default ``B F``.  Pass the spec's own D
        when it was given (it equals B F only to the Assumption 1 tolerance).
    tolerance : float, optional
        The consensus tolerance the result will be judged against (adaptive design:
        the integration stops once the states have grown too far to resolve it, see
        :func:`cdr_design.rules.resolvable_growth`).
    method : {"auto", "expm", "series", "sparse", "stiff", "bdf"}
        Integrator of the fixed-gain designs (:mod:`cdr_design.simulation.integrators`):
        dense ``expm`` of the output step, the Laplacian ``series`` on the structured
        operator, sparse ``expm_multiply``, the stiff route (``stiff``: rational steps with
        sparse LU, on the assembled matrix) or ``bdf`` (solve_ivp BDF, its fallback); ``"auto"`` is :func:`~cdr_design.simulation.integrators.choose_route`.
        The adaptive design accepts only ``"auto"`` (it always uses ``solve_ivp``).
    progress : callable or None
        Called with the fraction of the run done (in [0, 1]) as it goes.

    Returns
    -------
    SimulationResult

    Raises
    ------
    cdr_design.errors.SpecError
        A wrong shape or value (a ``ValueError`` too); ``field`` is the argument's
        name and the message starts with it, e.g. ``"x0: expected (5, 4), found (4, 4)"``.
    cdr_design.errors.SimulationError
        The integration failed on valid numbers (exit 1).
    """
    if method not in METHODS:
        raise SpecError("method", f"expected one of {METHODS}, found {method!r}")
    p = _validate(mode, A, B, S, F, adjacency, K, G_x, G_w, c, c0, leader, x0, w0, horizon, samples, D)
    gains = edges = None
    if p.mode is Mode.ADAPTIVE:
        if method != "auto":
            raise SpecError("method", f"the adaptive design is nonlinear and uses solve_ivp; pass 'auto', found {method!r}")
        states, gains, edges, label = _simulate_adaptive(p, tolerance, progress)
        rtol = ADAPTIVE_RTOL
    else:
        states, label, rtol = _simulate_lti(p, method, progress, tolerance)
    n, s = p.n, p.s
    states.flags.writeable = False  # x, w, chi, z below are views of this one array
    return SimulationResult(
        mode=p.mode.value,
        t=_frozen(p.t),
        x=states[..., :n],
        w=states[..., n:n + s],
        chi=states[..., n + s:2 * n + s],
        z=states[..., 2 * n + s:],
        gains=_frozen(gains),
        edges=_frozen(edges),
        leader=p.leader,
        method=label,
        rtol=rtol,
        K=_frozen(p.K),
        F=_frozen(p.F),
    )
