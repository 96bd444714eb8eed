"""How much memory a problem needs, and the parse-time refusal of one that cannot fit.

This module is the one home of the memory estimate and its constants.  What it counts
(bytes; a float64 is 8 bytes):

* **The design and its certificate** (``cdr-design``, and ``cdr-verify`` re-checking
  it) need O(N + E): the agent names, the sparse Laplacian and follower block, the
  ARPACK vectors of the spectral bounds, the normalised spec and the gains document
  (edges as JSON lists).  Counted as :data:`DESIGN_BYTES_PER_AGENT` per agent plus
  :data:`DESIGN_BYTES_PER_EDGE` per edge.  Below ``DENSE_LIMIT`` agents (1,500, see
  :data:`cdr_design.rules.DENSE_LIMIT`) the spectra are dense: :data:`DENSE_COPIES`
  N x N float64 matrices more.
* **The simulation** (``cdr-verify`` without ``--certificates-only``) stores the
  trajectories: ``samples x N x 2(n + s)`` float64 (plant, exosystem and both
  observers of every agent at every sample), held :data:`SIMULATION_COPIES` times at
  most (the simulator fills one (T, N, d) array whose views are the result's x, w, chi
  and z, u is computed on demand and the verdicts work on blocks of samples, so the
  series route holds 1.2 copies, measured; the BDF fallback holds solve_ivp's output
  and its list of samples besides, 3.2 copies with its matrix and LU, measured), plus
  the sparse closed-loop matrix, about
  ``(N + E) x (2(n + s))^2`` entries of 16 bytes (value and index) held
  :data:`CLOSED_LOOP_COPIES` times (assembly, CSR/CSC, the integrator's copy),
  and for small networks the dense matrices of the exact ``expm`` route
  (:data:`EXPM_COPIES` of at most :data:`EXPM_STATES` squared float64).
  Not counted: the stiff route's sparse LU factors (simulation/stiff.py), whose fill
  depends on the graph (6 million nonzeros, about 115 MiB, for the 1,000-agent
  formation at Lemma 3's c); only a large network at a large c reaches that route.

Measured (tracemalloc peak, YF-22 plant n = 4, s = 2, leader-follower, 401 samples):
the design of a 2,000-agent, 4,060-edge formation 29 MB and of a 10,000-agent,
19,965-edge one 37 MB, of a 100,000-agent, 199,998-edge one 119 MB (max RSS of
the whole process, with the parse and the imports, 431 MB): about 1 KB per agent
and its two edges.  The 2,000-agent simulation with its verdicts: by the stiff
route (BDF) 3.16 times the 77 MB of one copy of the trajectories, by the series route
1.17 times; its closed-loop matrix 55 nonzeros per agent-or-edge.  The 100,000-agent
formation over 20 s with 101 samples (0.97 GB of trajectories) by the series route:
1.54 GB peak RSS for the whole process, design included.
The design constants are about twice what was measured; the simulation's bound the
stiff route's peak.
For the 100,000-agent, 200,000-edge formation with the default 401 samples that is
0.4 GB for the design and 13 GB for the simulation (one copy of its trajectories is
3.85 GB): a spec that asks for it is refused on a machine with less available.

The spec itself fixes every number the estimate needs (N, E, n, s, and
``simulation.samples``), so :func:`check_memory` runs at parse time and refuses a
spec that could not be designed or whose own simulation settings could not be
simulated on this machine, before anything proportional to N is allocated.  It
says so in the message: the refusal is about what ``cdr-verify`` would need for
the spec's own ``simulation`` settings, which are part of the spec.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

from cdr_design.errors import SpecError
from cdr_design.files import read_system_text
from cdr_design.rules import DENSE_LIMIT

__all__ = ["MemoryEstimate", "estimate_memory", "available_memory", "check_memory", "format_bytes",
           "DESIGN_BYTES_PER_AGENT", "DESIGN_BYTES_PER_EDGE", "DENSE_COPIES", "SIMULATION_COPIES",
           "CLOSED_LOOP_COPIES", "EXPM_COPIES", "EXPM_STATES", "FLOAT_BYTES", "SPARSE_ENTRY_BYTES"]

#: Bytes of one float64.
FLOAT_BYTES = 8
#: Bytes of one stored sparse entry (a float64 value and an int64 index).
SPARSE_ENTRY_BYTES = 16
#: Design and certificate, per agent (measured about 1 KB per agent with its edges).
DESIGN_BYTES_PER_AGENT = 2_000
#: Design and certificate, per edge (the edge arrays, the Laplacian, the JSON lists).
DESIGN_BYTES_PER_EDGE = 1_000
#: Dense N x N float64 matrices held below the dense-spectrum limit (L, its spectrum,
#: Lbar, the Lemma 3 symmetric part and their LAPACK work copies).
DENSE_COPIES = 8
#: Copies of the sampled trajectories the simulation holds at its peak, for its most
#: demanding route: the stiff route's solve_ivp output, its list of samples and the
#: result's array (tracemalloc, 2,000 agents, 401 samples: 3.16 with the sparse matrix
#: and its LU; the series route 1.17, the result's array and its working rows).
SIMULATION_COPIES = 3
#: Copies of the sparse closed-loop matrix (assembly, CSR/CSC, the integrator's own),
#: each counted at its bound of (N + E) x (2(n + s))^2 entries: measured 55 entries
#: per agent-or-edge for the YF-22 plant against that bound's 144, so two copies of
#: the bound hold about five of the measured matrix.
CLOSED_LOOP_COPIES = 2
#: Dense matrices of the small networks' exact route (``expm`` of the closed loop, at
#: most ``EXPM_MAX_STATES`` square, see :mod:`cdr_design.simulation.simulator`): the
#: dense closed loop, its exponential and scipy's Pade work arrays.
EXPM_COPIES = 8
#: ``cdr_design.simulation.simulator.EXPM_MAX_STATES``, held here so that reading a spec
#: does not import the simulator (tests/test_limits.py checks the two agree).
EXPM_STATES = 600


def format_bytes(count: float) -> str:
    """``count`` bytes as a short decimal figure: ``"53 GB"``, ``"1.5 TB"``, ``"640 MB"``."""
    for unit, size in (("EB", 1e18), ("PB", 1e15), ("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if count >= size:
            return f"{count / size:.2g} {unit}" if count / size < 10 else f"{count / size:.0f} {unit}"
    return f"{count:.0f} bytes"


@dataclass(frozen=True)
class MemoryEstimate:
    """The estimate of :func:`estimate_memory`, in bytes.

    Attributes
    ----------
    design : int
        The design and its certificate.
    simulation : int
        The simulation, beyond the design.
    trajectory : int
        One copy of the sampled trajectories (``samples x N x 2(n + s) x 8``).
    """

    design: int
    simulation: int
    trajectory: int


def estimate_memory(agents: int, edges: int, n: int, s: int, samples: int) -> MemoryEstimate:
    """Bytes the design and the simulation of a problem of this size need (see the module).

    Parameters
    ----------
    agents, edges : int
        N and E.
    n, s : int
        Plant and exosystem orders.
    samples : int
        ``simulation.samples``.

    Returns
    -------
    MemoryEstimate
    """
    N, E = int(agents), int(edges)
    dense = DENSE_COPIES * FLOAT_BYTES * N * N if N < DENSE_LIMIT else 0
    design = DESIGN_BYTES_PER_AGENT * N + DESIGN_BYTES_PER_EDGE * E + dense
    d = 2 * (n + s)
    trajectory = int(samples) * N * d * FLOAT_BYTES
    closed_loop = CLOSED_LOOP_COPIES * SPARSE_ENTRY_BYTES * (N + E) * d * d
    expm = EXPM_COPIES * FLOAT_BYTES * min(N * d, EXPM_STATES) ** 2
    return MemoryEstimate(design, SIMULATION_COPIES * trajectory + closed_loop + expm, trajectory)


def available_memory() -> int | None:
    """Bytes of memory available to a new allocation on this machine, or None if unknown.

    ``MemAvailable`` of ``/proc/meminfo`` (Linux: free memory plus what the page
    cache would give back); else ``os.sysconf`` free pages times the page size.
    """
    for line in (read_system_text("/proc/meminfo") or "").splitlines():
        if line.startswith("MemAvailable:"):
            try:
                return int(line.split()[1]) * 1024  # the value is in kB
            except (ValueError, IndexError):
                break
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (OSError, ValueError, AttributeError):
        return None


def check_memory(agents: int, edges: int, n: int, s: int, samples: int, *,
                 samples_given: bool, default_samples: int,
                 available: int | None = None, simulation: bool = True,
                 samples_field: str = "simulation.samples",
                 run: str = "the simulation that cdr-verify runs with this spec's own settings") -> MemoryEstimate:
    """Refuse a problem whose design, or whose simulation as its spec sets it, cannot fit.

    Parameters
    ----------
    agents, edges, n, s, samples : int
        As for :func:`estimate_memory`.
    samples_given : bool
        Whether ``simulation.samples`` was written in the spec (then it is blamed
        when the default would have fitted).
    default_samples : int
        The default of ``simulation.samples``.
    available : int or None
        Bytes available; default :func:`available_memory`.  Unknown: no refusal.
    simulation : bool
        Also refuse what the spec's simulation would need (cdr-design, and cdr-verify
        before it simulates); False judges the design and its certificate only
        (``cdr-verify --certificates-only`` on a document made on a larger machine).
    samples_field, run : str
        How the caller names the samples (``cdr.simulate(samples=)``: ``samples``) and the run.

    Returns
    -------
    MemoryEstimate

    Raises
    ------
    SpecError
        Field ``graph.agents`` (or ``graph.edges`` when the edges dominate the
        design's share), or ``simulation.samples`` when the samples asked for are
        what does not fit.
    """
    est = estimate_memory(agents, edges, n, s, samples)
    if available is None:
        available = available_memory()
    if available is None:
        return est
    have = f"(available: {format_bytes(available)})"
    graph_field = "graph.edges" if DESIGN_BYTES_PER_EDGE * edges > DESIGN_BYTES_PER_AGENT * agents \
        else "graph.agents"
    size = f"{agents:,} agents and {edges:,} edges"
    if est.design > available:
        raise SpecError(graph_field,
                        f"{size} need an estimated {format_bytes(est.design)} for the design and its "
                        f"certificate alone {have}; the design needs O(N + E) memory: use a smaller "
                        "network or a machine with more memory")
    total = est.design + est.simulation
    if not simulation or total <= available:
        return est
    what = (f"need an estimated {format_bytes(total)} for {run} ({samples:,} samples x {agents:,} agents x "
            f"{2 * (n + s)} states x {FLOAT_BYTES} bytes, held about {SIMULATION_COPIES} times, "
            f"plus the design's {format_bytes(est.design)}) {have}")
    default = estimate_memory(agents, edges, n, s, default_samples)
    if samples_given and samples > default_samples and default.design + default.simulation <= available:
        raise SpecError(samples_field,
                        f"{samples:,} samples of {size} {what}; the memory grows with "
                        f"{samples_field} x N: use fewer samples (the default {default_samples} "
                        "fits)")
    raise SpecError(graph_field,
                    f"{size} {what}; the design alone would need "
                    f"{format_bytes(est.design)}, but the spec is refused now rather than after it: "
                    "use a smaller network or fewer simulation.samples")
