"""How long a simulation will take, said before it starts: a cost model per route.

Each route's work is counted from what is known before it runs (N, d, the Laplacian's
entries, the output samples, the coupling strength ``kappa``, the route's own plan) and
priced at rates measured on the 2-core machine this toolkit is developed on
(:data:`RATES`).  It is an estimate, not a bound: a faster machine runs faster, a loaded
one slower, and the stiff route decides its substeps by a-posteriori checks that no
count can foresee, so its number is a model of its ladder
(:mod:`cdr_design.simulation.stiff`) fitted to directed rings.  ``make bench`` prints
every estimate beside the measured time.

What is counted, per route (T output steps, ``n = N d`` states):

``expm``
    one dense exponential of ``n x n`` (about ``(12 + squarings) 2 n^3`` flops) and T
    dense products (``2 n^2`` each).
``series``
    its own plan (:func:`cdr_design.simulation.integrators.plan_series`, computed: d x d
    work): T x substeps x (order sparse products with the ``N x |J|`` error states,
    ``order + 1`` dense ``N x d`` ones).
``spectral``
    the basis (FFT; eigh or the real Schur form and its block diagonalisation, ``c N^3``
    with c measured), N block exponentials, ``T N (b d)^2`` flops of block products and the
    back transform (``2 N^2 d`` per sample, or an FFT).
``stiff``
    the rational propagator's ladder: the rung expected to pass (one substep when every
    eigenvalue of L is real, as on undirected graphs and formations whose components are
    single agents; else ``0.5 (kappa H)^(2/3)`` substeps, rounded up to a power of two, the
    fit to the directed rings), every cheaper rung tried before it, each a number of
    sparse LU solves priced by an estimate of the factors' size; beyond its last rung the
    route falls back to BDF, priced at one solve per ``1 / (0.05 kappa)`` seconds simulated.
``sparse``, ``bdf``
    ``expm_multiply``: about ``||A||_1 t`` sparse products; BDF: as in the stiff fallback.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.csgraph

from cdr_design.simulation.modes import is_symmetric
from cdr_design.simulation.operator import ClosedLoop

__all__ = ["RATES", "DEFAULT_MAX_SECONDS", "Estimate", "estimate", "real_spectrum"]

#: Seconds a simulation may be expected to take before it is refused (exit 2, with the
#: estimate and what would make it feasible): one hour, ``max_seconds`` / ``--max-seconds``
#: to change it.
DEFAULT_MAX_SECONDS: float = 3600.0

#: Measured on this 2-core machine (OpenBLAS, two threads for the dense work; one for
#: the many small products, as the routes run them).
RATES = {
    "dense_flops": 5e10,         # large GEMM and LAPACK decompositions, flops per second
    "small_flops": 3e9,          # batched small products (einsum over d x d blocks)
    "sparse_entries": 4e8,       # sparse x dense: stored entries times columns per second
    # SuperLU on h A - z I (stiff.ORDERING), against the block model of _lu_model, measured
    # on rings, formations, random digraphs (100 to 5,000 agents) and random geometric
    # graphs (500 to 2,000), d = 12: solves 1.6e8 to 4.6e8 factor entries per second; the
    # factors 0.13 to 0.7 of the model's entries and 1.3e9 to 2e10 of its flops per second,
    # except on the undirected geometric graphs, where minimum degree on the whole matrix
    # fills far more: 1 to 10 times the entries, 1.5e7 to 5e7 flops per second
    "lu_solve_entries": 2.5e8,   # SuperLU triangular solves: factor entries per second
    "lu_factor_flops": 2e9,      # SuperLU factorisation: the pattern's block flops per second
    "lu_block_fill": 0.5,        # factor entries per d^2 entries of the pattern's factors
    "lu_factor_flops_symmetric": 3e7,  # the same, L symmetric
    "lu_block_fill_symmetric": 5.0,
    "eigh_n3": 1.2e-10,          # seconds per N^3, numpy.linalg.eigh
    "schur_n3": 8e-10,           # seconds per N^3, the Schur route's basis
    "expm_block_flops": 80.0,    # flops per (block size)^3 of one small expm
}


@dataclass(frozen=True)
class Estimate:
    """``seconds`` expected by ``route``, and ``detail``: what was counted.  ``fails``: the
    route cannot plan this run (it will say why itself, as a SimulationError, at once)."""

    route: str
    seconds: float
    detail: str
    fails: bool = False


def real_spectrum(L: sp.spmatrix) -> bool:
    """Every eigenvalue of L is real by structure: L symmetric, or every strongly connected
    component a single agent (L is triangular in the components' order)."""
    if is_symmetric(L):
        return True
    csr = sp.csr_array(L)
    count = scipy.sparse.csgraph.connected_components(csr, directed=True, connection="strong")[0]
    return count == csr.shape[0]


def _expm(op: ClosedLoop, steps: int, h: float) -> Estimate:
    n = op.states
    norm = h * float(abs(op.assembled()).sum(axis=0).max()) if n <= 20000 else math.inf
    squarings = max(0, math.ceil(math.log2(max(norm, 1.0))))
    work = (12 + squarings) * 2.0 * n ** 3 / RATES["dense_flops"] + steps * 2.0 * n * n / RATES["small_flops"]
    return Estimate("expm", work, f"one dense exponential of {n} x {n} and {steps} products")


def _series(op: ClosedLoop, steps: int, h: float) -> Estimate:
    from cdr_design.simulation.integrators import _error_coordinates, plan_series

    try:
        plan = plan_series(op, h, steps)
    except FloatingPointError as exc:
        return Estimate("series", math.inf, f"the series has no plan here ({exc})", fails=True)
    _, J, I = _error_coordinates(op)
    N, d, K = op.N, op.d, plan.order
    per = (K * plan.Ls.nnz * J.size / RATES["sparse_entries"]
           + (K * 2.0 * N * J.size * I.size + 2.0 * N * d * d) / RATES["small_flops"])
    return Estimate("series", steps * plan.substeps * per,
                    f"{plan.substeps} substep(s) of order {K} per output step, {steps} steps")


def _spectral(op: ClosedLoop, steps: int, kind: str, modes=None) -> Estimate:
    """The basis (not yet computed: ``modes`` None, blocks of 2 agents guessed for the
    Schur route), one exponential per block, the steps and the back transform.  Given the
    computed :class:`~cdr_design.simulation.modes.Modes`, the blocks are its own and the
    basis is already paid for."""
    N, d = op.N, op.d
    words = 4.0 if kind == "fft" else 1.0  # complex arithmetic
    if modes is None:
        basis = {"fft": 0.0, "eigh": RATES["eigh_n3"] * N ** 3, "schur": RATES["schur_n3"] * N ** 3}[kind]
        b = 1 if kind in ("fft", "eigh") else 2
        sizes = [(N / b, b)]
    else:
        basis = 0.0
        sizes = [(g.count, g.size) for g in modes.groups]
        words = 4.0 if modes.complex else 1.0
    exps = sum(n * RATES["expm_block_flops"] * (b * d) ** 3 for n, b in sizes) * words / RATES["small_flops"]
    run = steps * sum(n * 2.0 * (b * d) ** 2 for n, b in sizes) * words / RATES["small_flops"]
    back = (steps * N * d * 5.0 * math.log2(max(N, 2)) / RATES["small_flops"] if kind == "fft"
            else steps * 2.0 * N * N * d / RATES["dense_flops"])
    largest = max(b for _, b in sizes)
    return Estimate("spectral", basis + exps + run + back,
                    f"a {kind} basis of {N} agents, blocks of up to {largest:g} agent(s), {steps} steps")


def _lu_model(op: ClosedLoop) -> tuple[float, float]:
    """Entries and seconds of one factorisation of ``h A - z I``, from the LU of the
    Laplacian's own pattern (N x N, the same ordering): the closed loop's pattern is L's
    with a d x d block per entry, so its factors hold about ``lu_block_fill`` d^2 entries per
    entry of the pattern's, and eliminating block column j costs about ``8 d^3 (l_j + 1)
    (u_j + 1)`` flops (complex), ``l_j``, ``u_j`` the pattern's counts below and right of
    its diagonal.  A symmetric L has its own measured rates (:data:`RATES`)."""
    import scipy.sparse.linalg as spla

    if "_lu_model" in op.__dict__:  # one factorisation of the pattern per operator
        return op.__dict__["_lu_model"]
    N, d = op.N, op.d
    pattern = (abs(op.laplacian) + sp.identity(N, format="csr")).tocsc()
    try:
        lu = spla.splu(pattern, permc_spec="MMD_AT_PLUS_A")
    except RuntimeError:  # pragma: no cover - L + I with L a Laplacian is never singular
        return RATES["lu_block_fill"] * d * d * pattern.nnz, math.inf
    below = np.diff(sp.csc_matrix(lu.L).indptr) - 1.0
    right = np.diff(sp.csr_matrix(lu.U).indptr) - 1.0
    flops = 8.0 * d ** 3 * float(np.sum((below + 1.0) * (right + 1.0)))
    suffix = "_symmetric" if is_symmetric(op.laplacian) else ""
    model = (RATES["lu_block_fill" + suffix] * d * d * lu.nnz, flops / RATES["lu_factor_flops" + suffix])
    object.__setattr__(op, "_lu_model", model)  # a cache on the frozen operator, not a field
    return model


def _stiff(op: ClosedLoop, steps: int, h: float, kappa: float, fallback_only: bool = False) -> Estimate:
    from cdr_design.simulation.stiff import LADDER, START_REFINE, Route

    entries, factor = _lu_model(op)
    solve = entries / RATES["lu_solve_entries"]
    bdf_steps = steps + 0.05 * kappa * h * steps
    bdf = Estimate("bdf", bdf_steps * (solve + 4.0 * op.states * 1e-9) + 10 * factor,
                   f"BDF, about {bdf_steps:.3g} steps of one sparse LU solve")
    if fallback_only:
        return bdf
    if real_spectrum(op.laplacian):
        need = 1
    else:
        need = 2 ** max(0, math.ceil(math.log2(max(1.0, 0.5 * (kappa * h) ** (2.0 / 3.0)))))
    seconds, tried = 0.0, 0
    for route, m in LADDER:
        tried += 1
        # a rung that fails does so at its start check (the first output interval, refined);
        # the rung that passes runs every step
        if route is Route.UNIFORM:  # 7 complex solves a uniform step, 3 a Pade one
            seconds += (m + m * START_REFINE) * 7 * solve + 14 * factor
            if m >= need:
                seconds += steps * 3 * solve * m + 3 * factor
        else:
            seconds += 2 * m * 3 * solve + 6 * factor
            if m >= need:
                seconds += steps * m * 3 * solve
        if m >= need:
            return Estimate("stiff", seconds, f"the rational propagator at {m} substep(s) per output step "
                                              f"({tried} attempt(s)), about {entries:.3g} LU entries each")
    return Estimate("stiff", seconds + bdf.seconds,
                    f"the rational propagator's {tried} attempts up to {LADDER[-1][1]} substeps, then "
                    f"{bdf.detail} (its substeps would be about {need})")


def estimate(op: ClosedLoop, route: str, t: np.ndarray, kappa: float, kind: str | None = None,
             modes=None) -> Estimate:
    """The expected seconds of ``route`` on this operator and time grid (module docstring).

    ``kappa``: :func:`cdr_design.simulation.integrators.coupling_strength`; ``kind``: the
    spectral basis (:func:`cdr_design.simulation.modes.spectral_kind`), for that route;
    ``modes``: that basis once computed (its real block sizes).
    """
    steps = int(t.size - 1)
    h = float(t[1] - t[0])
    if route == "expm":
        return _expm(op, steps, h)
    if route == "series":
        return _series(op, steps, h)
    if route == "spectral":
        return _spectral(op, steps, modes.kind if modes is not None else (kind or "schur"), modes)
    if route == "stiff":
        return _stiff(op, steps, h, kappa)
    if route == "bdf":
        return _stiff(op, steps, h, kappa, fallback_only=True)
    # sparse: expm_multiply takes about ||A||_1 t products with the assembled matrix
    A = op.assembled()
    products = float(abs(A).sum(axis=0).max()) * float(t[-1] - t[0]) + steps
    return Estimate("sparse", products * A.nnz / RATES["sparse_entries"],
                    f"about {products:.3g} sparse products (||A||_1 t)")
