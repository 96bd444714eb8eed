"""The simulator's validated inputs: every argument checked by shape and value (an
error names the argument), the Laplacian built once, the trajectory array allocated,
and numerical failures of the arithmetic turned into ``SimulationError``."""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from cdr_design.errors import SimulationError, SpecError
from cdr_design.rules import edge_asymmetry
from cdr_design.spec import Mode
from cdr_design.synthesis.graph import laplacian

__all__ = ["MODES", "Problem", "validate", "trajectory_array", "numerical_failures"]

#: The three designs: Theorem 4, Theorem 5, Theorem 6.
MODES: tuple[str, ...] = tuple(m.value for m in Mode)


@dataclass(frozen=True)
class Problem:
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


def validate(mode, A, B, S, F, adjacency, K, G_x, G_w, c, c0, leader, x0, w0, horizon, samples,
              D=None) -> Problem:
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
    return Problem(
        mode=canonical, A=A, B=B, D=D, S=S, F=F, K=K, G_x=G_x, G_w=G_w, adjacency=adj,
        L=_laplacian(adj), c=c, c0=c0, leader=leader, x0=x0, w0=w0, t=t,
    )


# ------------------------------------------------------------------ fixed-gain (LTI)


@contextmanager
def numerical_failures(route: str):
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

def trajectory_array(p: Problem) -> np.ndarray:
    """The one (T, N, d) array of the run, ``[x, w, chi, z]`` per agent, row 0 the initial state."""
    out = np.empty((p.t.size, p.N, 2 * (p.n + p.s)))
    out[0, :, :p.n], out[0, :, p.n:p.n + p.s] = p.x0, p.w0
    out[0, :, p.n + p.s:] = 0.0  # observers start at zero
    return out

