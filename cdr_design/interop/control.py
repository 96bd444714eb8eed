"""python-control interop: an agent model given as a ``control.StateSpace``, and a design's
closed loops returned as ``control.StateSpace`` objects.

python-control is an optional extra (``pip install -e '.[control]'``); it is imported inside
the functions, and without it they raise ``InputError("control", ...)``.  Library calls
raise, never print and never exit.

**The network** (``to_statespace(design, "network")``, docs/maths.md M1 and M7).  The
simulator's closed loop (:mod:`cdr_design.simulation.operator`) carries ``q_i = [x_i; w_i;
chi_i; z_i]`` per agent with ``X' = X M' + c L (X R') P'``.  Since ``w_i' = S w_i`` does not
depend on the rest, the assembled matrix is block triangular in (rest, w); the StateSpace
is its (rest, rest) block with the (rest, w) block as B:

* states, agent-major: ``[x_i; chi_i; z_i]`` for every agent (2n + s each), except that the
  leader of a leader-follower design contributes ``x_leader`` only: it runs no observer and
  takes no control (``u_leader = 0``, M7), so its ``chi``, ``z`` do not exist (the simulator
  reports them as zero); keeping them would add modes, eig(S) on the imaginary axis among
  them, that no input reaches and no output sees;
* inputs: the stacked exosystem states ``w = [w_1; ...; w_N]`` (N s, agent-major);
* outputs: the disagreement, N n rows, agent-major: ``x_i - x_leader`` (leader-follower: the
  leader's own n rows are kept, identically zero, so that the output always reshapes to
  (N, n)), or ``x_i - mean_j x_j`` (leaderless); D = 0.

Its poles are (M1, M4, M7) ``eig(A - B K)`` once per agent with an observer, the
error-dynamics poles ``eig(A_H - c lambda G H)`` over the coupling matrix's eigenvalues, and
the uncontrolled modes: ``eig(A)`` of the leader (leader-follower), or ``eig(A_H)`` of the
common error (leaderless, the zero eigenvalue of L).

**The observer errors** (``kind="observer_error"``, M4): one StateSpace per eigenvalue
lambda of Lbar (leader-follower) or per nonzero eigenvalue of L (leaderless), with
``A = A_H - c lambda G H`` (k = n + s states), ``B = I``, ``C = I``, ``D = 0`` (the free
response from an initial error is ``control.initial_response``; B = I makes every error
state an input).  A complex pair lambda, conj(lambda) is one real 2k-state system
``[[Re M, -Im M], [Im M, Re M]]`` with ``M = A_H - c lambda G H``, whose eigenvalues are
those of M and of conj(M) together: the blocks of lambda and conj(lambda).  The
eigenvalues are found per strong component (:func:`observer_error_eigenvalues`), as the
design's enclosures find them.  A defective eigenvalue inside one component (a Jordan
block) is computed only to about eps^(1/m) (M6 c), and may come as a conjugate pair a few
1e-8 off the real axis: one 2k-state system then stands for the two real blocks.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.csgraph as csg

from cdr_design.synthesis.graph import follower_block, laplacian
from cdr_design.synthesis.observer import augmented
from cdr_design.errors import InputError, did_you_mean
from cdr_design.rules import DENSE_LIMIT
# the StateSpace reader is the spec's (one home: Spec.from_matrices uses it)
from cdr_design.spec.matrices import control_module as _control, statespace_matrices
from cdr_design.simulation.operator import closed_loop
from cdr_design.spec import Mode

__all__ = ["KINDS", "STATESPACE_MAX_STATES", "statespace_matrices", "to_statespace", "observer_error_eigenvalues"]

#: What :func:`to_statespace` can return.
KINDS: tuple[str, ...] = ("network", "observer_error")

#: Most states of the dense "network" StateSpace.  A limit on resources, not a tolerance:
#: ``control.StateSpace`` holds A densely (8 x 2000^2 bytes = 32 MB) and its poles, step and
#: Bode responses are O(states^3) dense eigen-decompositions and matrix exponentials
#: (``control.poles`` took 35 s at 1994 states, best of 3 on a shared 2-core machine; ten
#: times the states is a thousand times that); larger networks are what the toolkit's own
#: structured simulator (``cdr_design.simulation``) is for.
STATESPACE_MAX_STATES = 2000

# ---------------------------------------------------------------------------- output


def to_statespace(design, kind: str = "network"):
    """The closed loops of a fixed-gain design as python-control systems (see the module docstring).

    Parameters
    ----------
    design : cdr_design.pipeline.Design
        Leaderless or leader-follower (fixed c).
    kind : {"network", "observer_error"}

    Returns
    -------
    control.StateSpace ("network") or tuple of control.StateSpace ("observer_error").

    Raises
    ------
    InputError
        Field ``kind``: an unknown kind, the adaptive design, or a network too large for a
        dense StateSpace; field ``control``: python-control is not installed.
    """
    if kind not in KINDS:
        raise InputError("kind", f"expected network or observer_error, found {kind!r}{did_you_mean(kind, KINDS)}")
    if design.mode is Mode.ADAPTIVE:
        raise InputError("kind", "the adaptive closed loop is nonlinear (its gains adapt): no StateSpace")
    control = _control()
    if kind == "network":
        return _network(control, design)
    return _observer_errors(control, design)


def _labels(design) -> tuple[list[str], list[str], list[str]]:
    """Per-agent labels of x (n) and w (s), and the agent names, as python-control signal names.

    python-control refuses a '.' in a name (it means ``system.signal``) and silently merges
    equal names, so a '.' becomes '_' and, should that make two labels equal, the plain
    indices (1-based) are used instead.
    """
    sysm = design.spec.system
    xs = _unique([str(x) for x in sysm.states] if sysm.states else [], [f"x{k + 1}" for k in range(sysm.n)])
    ws = [f"w{k + 1}" for k in range(sysm.s)]
    agents = _unique([str(a) for a in design.spec.graph.agents], [str(k + 1) for k in range(design.spec.graph.N)])
    return xs, ws, agents


def _unique(names: list[str], fallback: list[str]) -> list[str]:
    clean = [name.replace(".", "_") for name in names]
    return clean if clean and len(set(clean)) == len(clean) else fallback


def _network(control, design):
    spec, ob = design.spec, design.observer
    sysm, N = spec.system, spec.graph.N
    n, s = sysm.n, sysm.s
    leader = spec.design.leader if design.mode is Mode.LEADER_FOLLOWER else None
    states = N * (2 * n + s) - (n + s if leader is not None else 0)
    if states > STATESPACE_MAX_STATES:
        raise InputError("kind", f"the network StateSpace would have {states} states (N = {N} agents of "
                                 f"2n + s = {2 * n + s}); control.StateSpace is dense and its poles and "
                                 f"responses cost O(states^3), so at most {STATESPACE_MAX_STATES} are "
                                 "built: simulate a network this large with cdr_design.simulation")
    op = closed_loop(sysm.A, sysm.B, sysm.D, sysm.S, design.feedback.K, sysm.F, ob.G_x, ob.G_w,
                     laplacian(spec.graph.adjacency()), design.c, leader)
    d = op.d
    local = np.arange(d)
    x_loc, w_loc = local[:n], local[n:n + s]
    obs_loc = local[n + s:]
    keep, inputs = [], []
    for i in range(N):
        keep.extend(i * d + x_loc)
        if i != leader:
            keep.extend(i * d + obs_loc)
        inputs.extend(i * d + w_loc)
    keep, inputs = np.asarray(keep), np.asarray(inputs)
    full = op.assembled()
    rows = full[keep]
    a = rows[:, keep].toarray()
    b = rows[:, inputs].toarray()
    # which columns of the state are each agent's x
    x_cols = np.empty((N, n), dtype=int)
    pos = 0
    for i in range(N):
        x_cols[i] = pos + np.arange(n)
        pos += n if i == leader else 2 * n + s
    weights = np.eye(N)
    if leader is not None:
        weights[:, leader] -= 1.0  # row i: x_i - x_leader; the leader's own row is zero
    else:
        weights -= 1.0 / N  # row i: x_i - mean_j x_j
    c_mat = np.zeros((N * n, states))
    c_mat[:, x_cols.ravel()] = np.kron(weights, np.eye(n))  # columns (agent j, state k), agent-major
    xs, ws, agents = _labels(design)
    state_names = []
    for i, agent in enumerate(agents):
        state_names += [f"x_{lab}_{agent}" for lab in xs]
        if i != leader:
            state_names += [f"chi_{lab}_{agent}" for lab in xs] + [f"z_{lab}_{agent}" for lab in ws]
    return control.ss(a, b, c_mat, np.zeros((N * n, N * s)), name="network",
                      states=state_names, inputs=[f"{lab}_{agent}" for agent in agents for lab in ws],
                      outputs=[f"e_{lab}_{agent}" for agent in agents for lab in xs])


def _coupling_matrix(design) -> sp.csr_array:
    """Lbar (leader-follower) or L (leaderless): the matrix whose eigenvalues scale c G H."""
    lap = laplacian(design.spec.graph.adjacency())
    if design.mode is Mode.LEADER_FOLLOWER:
        return follower_block(lap, design.spec.design.leader)[0]
    return sp.csr_array(lap)


def observer_error_eigenvalues(design) -> tuple[complex, ...]:
    """The lambda of each ``to_statespace(design, "observer_error")`` system, in its order.

    The eigenvalues of Lbar, or the nonzero ones of L (the one of least modulus, L's simple
    zero under Assumption 3, dropped), with multiplicity, found per strongly connected
    component: in their order the matrix is block triangular, so its eigenvalues are its
    diagonal blocks' (docs/maths.md M6 a).  A singleton's is its diagonal entry, exactly;
    a larger block's come from a dense ``eigvals``.  This is what the design's enclosures
    do (M13), and it keeps a chain of equal components from acting as one Jordan block:
    five strongly connected pairs ``[[2, -1], [-1, 1]]`` in a chain (M13's example) have
    eigenvalues (3 -+ sqrt 5) / 2 five times each, found so to 1e-16, while ``eigvals`` of
    the whole 10 x 10 Lbar misses them by 7.5e-4.  LAPACK returns a real matrix's eigenvalues
    in exact conjugate pairs; each real one and the upper member (Im > 0) of each pair is
    kept, sorted by real then imaginary part.  (A python-control system name cannot hold
    a '.', so the systems are named ``observer_error_1``, ``observer_error_2``, ... in this
    order.)

    Raises
    ------
    InputError
        Field ``kind``: the coupling matrix's order exceeds ``rules.DENSE_LIMIT``.
    """
    mat = _coupling_matrix(design)
    order = mat.shape[0]
    if order > DENSE_LIMIT:
        raise InputError("kind", f"the observer-error systems are one per eigenvalue of the {order}-by-{order} "
                                 f"coupling matrix ({'Lbar' if design.mode is Mode.LEADER_FOLLOWER else 'L'}), "
                                 f"found densely (O(N^3) in its largest strong component), which the toolkit does "
                                 f"only up to cdr_design.rules.DENSE_LIMIT = {DENSE_LIMIT}: a network this large "
                                 "is certified by its enclosures and Lemma 3 (docs/maths.md M13) instead")
    ncomp, labels = csg.connected_components(mat, directed=True, connection="strong")
    csr = sp.csr_array(mat)
    lams = []
    for k in range(ncomp):
        idx = np.flatnonzero(labels == k)
        if idx.size == 1:
            lams.append(np.array([complex(csr[idx[0], idx[0]])]))
        else:
            lams.append(sla.eigvals(csr[idx][:, idx].toarray()))
    vals = np.concatenate(lams)  # N >= 2 (the spec reader): at least one component
    if design.mode is not Mode.LEADER_FOLLOWER:
        vals = np.delete(vals, np.argmin(np.abs(vals)))
    return tuple(sorted((complex(lam) for lam in vals if lam.imag >= 0), key=lambda z: (z.real, z.imag)))


def _observer_errors(control, design) -> tuple:
    kept = observer_error_eigenvalues(design)
    spec, ob = design.spec, design.observer
    sysm = spec.system
    A_H, H = augmented(sysm.A, sysm.D, sysm.S)
    GH = ob.G @ H
    c = design.c
    xs, ws, _ = _labels(design)
    labels = [f"e_{lab}" for lab in xs + ws]
    out = []
    for index, lam in enumerate(kept):
        re = A_H - c * lam.real * GH
        if lam.imag == 0:
            a, names = re, labels
        else:
            im = -c * lam.imag * GH
            a = np.block([[re, -im], [im, re]])
            names = [f"re_{x}" for x in labels] + [f"im_{x}" for x in labels]
        size = a.shape[0]
        out.append(control.ss(a, np.eye(size), np.eye(size), np.zeros((size, size)),
                              name=f"observer_error_{index + 1}",
                              states=names, inputs=[f"u_{x}" for x in names], outputs=names))
    return tuple(out)
