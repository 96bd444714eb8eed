"""The problem specification's data model: frozen data classes, normalisation, hashing.

:meth:`Spec.normalised` is itself a valid spec document and
``parse_spec(spec.normalised())`` reproduces ``spec`` exactly.  To keep that
exact, the normalised system holds ``F`` and ``D`` only as the user gave them
(the one not given is ``null``), the graph is written as named edges, and design
keys that do not belong to the mode are ``null``.

Two encodings of the edges, one hash.  Up to :data:`COMPACT_EDGES` edges they are
a list of ``[from, to, weight]`` (readable); above it, parallel lists
``{"from": [...], "to": [...], "weight": [...]}`` (the names as integers when the
agents are 1..N, as a spec with ``agents: N`` writes them): three lists instead of
10^5 small ones, which JSON reads and the parser checks column-wise.  The hash (:func:`spec_sha256`) is always of the
list encoding's canonical JSON, so it does not depend on the encoding and is the
hash cdr-gains/1 and earlier cdr-gains/2 files carry for the same spec.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass, field
from enum import Enum
from functools import cached_property
from typing import Any

import numpy as np
import scipy.sparse

from cdr_design.spec.fields import agents_phrase

__all__ = ["Word", "Mode", "Recipe", "Coupling", "CChoice", "ObserverRoute", "System", "Graph", "DesignSpec", "SimulationSpec", "Spec", "spec_sha256",
           "KChoice", "K_CHOICES", "DEFAULT_HORIZON", "DEFAULT_SEED", "DEFAULT_TOLERANCE", "DEFAULT_SAMPLES",
           "DEFAULT_C0", "COMPACT_EDGES"]

#: Above this many edges :meth:`Spec.normalised` writes the edges as parallel lists
#: (module docstring); at or below it, as ``[from, to, weight]`` rows that people read.
COMPACT_EDGES = 1000


class Word(str, Enum):
    """A choice of the spec format: it prints, formats and shows as the word the YAML file
    writes (``leader-follower``, not ``Mode.LEADER_FOLLOWER``)."""

    def __str__(self) -> str:
        return self.value

    def __format__(self, spec: str) -> str:
        return format(self.value, spec)

    def __repr__(self) -> str:
        return self.value


class KChoice(Word):
    """How the state feedback K is chosen when it is not given as a matrix."""

    AUTO = "auto"
    ZERO = "zero"
    LQR = "lqr"


#: The names ``design.K`` accepts besides a matrix (one list, for messages).
K_CHOICES = tuple(k.value for k in KChoice)
DEFAULT_HORIZON = 40.0
DEFAULT_SEED = 0
DEFAULT_TOLERANCE = 1e-3
DEFAULT_SAMPLES = 401
DEFAULT_C0 = 1.0


class Mode(Word):
    """Which protocol of the paper is designed."""

    LEADERLESS = "leaderless"
    ADAPTIVE = "adaptive"
    LEADER_FOLLOWER = "leader-follower"


class Coupling(Word):
    """Which certificate the coupling gain c is held to (``design.coupling``; docs/maths.md, M12).

    ``auto`` evaluates every route the graph allows and claims each that certifies c.
    """

    AUTO = "auto"
    LEMMA3 = "lemma3"
    SPECTRAL = "spectral"
    EXACT = "exact"


class ObserverRoute(Word):
    """How the observer's Q of LMI (4) is found (``design.observer``; docs/maths.md, M2-M3).

    ``lmi``: the margin SDP (cvxpy; Clarabel, SCS above order 24); ``riccati``: Q = Y^-1
    from the stabilising Riccati solution on ``A_H + beta I`` (no SDP); ``auto``: chosen by
    the order n + s and the objectives (:func:`cdr_design.synthesis.observer_route.choose_observer_route`).
    Whatever the route, Q is certified and re-checked the same way.
    """

    AUTO = "auto"
    LMI = "lmi"
    RICCATI = "riccati"


class CChoice(Word):
    """``design.c`` given as a word instead of a number.

    ``auto`` is the default (1.1 x the least certified c_min), the same as leaving ``c``
    out: the parser reads it as absent, so it normalises and hashes as an omitted key.
    """

    AUTO = "auto"
    FASTEST = "fastest"


class Recipe(Word):
    """How the leader-follower observer gain is chosen."""

    AUTO = "auto"
    PAPER = "paper"
    TRANSPOSE = "transpose"
    QU = "qu"
    OPTIMAL = "optimal"


# --------------------------------------------------------------------------- data


def _frozen(value: Any, dtype: type = np.float64) -> np.ndarray:
    """``value`` as a read-only array of ``dtype`` (copied unless already so)."""
    if isinstance(value, np.ndarray) and value.dtype == dtype and not value.flags.writeable:
        return value
    arr = np.array(value, dtype=dtype)
    arr.setflags(write=False)
    return arr


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return (
            isinstance(a, np.ndarray)
            and isinstance(b, np.ndarray)
            and a.shape == b.shape
            and a.dtype == b.dtype
            and bool(np.array_equal(a, b))
        )
    return bool(a == b)


class _ArrayEq:
    """Field-wise equality that compares array fields with ``np.array_equal``."""

    def __eq__(self, other: object) -> bool:
        if type(other) is not type(self):
            return NotImplemented
        return all(
            _same(getattr(self, f.name), getattr(other, f.name))
            for f in dataclasses.fields(self)  # type: ignore[arg-type]
            if f.compare
        )

    __hash__ = None  # type: ignore[assignment]  # holds arrays: not hashable


@dataclass(frozen=True, eq=False)
class System(_ArrayEq):
    """The agent dynamics ``x' = A x + B (u + F w)``, ``w' = S w``, ``D = B F``.

    Attributes
    ----------
    A : ndarray, shape (n, n)
    B : ndarray, shape (n, m)
    S : ndarray, shape (s, s)
        The exosystem generating the disturbance.
    F : ndarray, shape (m, s)
        As given, or the least-squares solution of ``B F = D`` when only ``D``
        was given (the residual is judged by the assumptions module).
    D : ndarray, shape (n, s)
        As given, or ``B F`` when only ``F`` was given.
    f_given, d_given : bool
        Which of ``F`` and ``D`` the user wrote.
    states, inputs : tuple of str or None
        Optional labels for the n states and m inputs.
    """

    A: np.ndarray
    B: np.ndarray
    S: np.ndarray
    F: np.ndarray
    D: np.ndarray
    f_given: bool = True
    d_given: bool = False
    states: tuple[str, ...] | None = None
    inputs: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        for name in ("A", "B", "S", "F", "D"):
            object.__setattr__(self, name, _frozen(getattr(self, name)))

    @property
    def n(self) -> int:
        """Number of states."""
        return int(self.A.shape[0])

    @property
    def m(self) -> int:
        """Number of inputs."""
        return int(self.B.shape[1])

    @property
    def s(self) -> int:
        """Order of the exosystem."""
        return int(self.S.shape[0])


@dataclass(frozen=True, eq=False)
class Graph(_ArrayEq):
    """The communication graph as weighted edge arrays (row = receiver).

    Attributes
    ----------
    agents : tuple of str
        Agent names; the index of a name is its position.
    senders : ndarray of int64, shape (E,)
        Index ``j`` of the agent whose state is sent.
    receivers : ndarray of int64, shape (E,)
        Index ``i`` of the agent that receives it.
    weights : ndarray of float64, shape (E,)
        ``a_ij > 0``.  Edges are sorted by (receiver, sender), without repeats.
    """

    agents: tuple[str, ...]
    senders: np.ndarray
    receivers: np.ndarray
    weights: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "agents", tuple(map(str, self.agents)))
        object.__setattr__(self, "senders", _frozen(self.senders, np.int64))
        object.__setattr__(self, "receivers", _frozen(self.receivers, np.int64))
        object.__setattr__(self, "weights", _frozen(self.weights))

    @property
    def N(self) -> int:
        """Number of agents."""
        return len(self.agents)

    @property
    def E(self) -> int:
        """Number of edges."""
        return int(self.weights.shape[0])

    @cached_property
    def _index(self) -> dict[str, int]:
        return {name: i for i, name in enumerate(self.agents)}

    def index_of(self, name: str | int) -> int:
        """Index of the agent called ``name`` (an int is compared as its string).

        Raises
        ------
        KeyError
            If no agent has that name.
        """
        try:
            return self._index[str(name)]
        except KeyError:
            raise KeyError(f"unknown agent '{name}'; {agents_phrase(self.agents)}") from None

    def adjacency(self) -> scipy.sparse.csr_array:
        """The weighted adjacency matrix, ``[i, j] = a_ij`` (row = receiver).

        Returns
        -------
        scipy.sparse.csr_array, shape (N, N)
        """
        return scipy.sparse.csr_array(
            (self.weights, (self.receivers, self.senders)), shape=(self.N, self.N)
        )


@dataclass(frozen=True, eq=False)
class DesignSpec(_ArrayEq):
    """What to design.

    Attributes
    ----------
    mode : Mode
    leader : int or None
        Index of the leader agent (leader-follower mode only; default 0).
    K : str or ndarray
        A :class:`KChoice` or a read-only (m, n) feedback gain.
    c : float, CChoice or None
        Coupling gain, if fixed by the user (not in adaptive mode); ``CChoice.FASTEST``
        asks for the c that maximises the certified decay rate.
    c0 : float or None
        Adaptive mode only (default 1.0).
    recipe : Recipe
        Leader-follower observer recipe; ``AUTO`` in the other modes.
    coupling : Coupling
        The route that certifies c (``AUTO`` in adaptive mode, where it is not read).
    decay_rate, gain_bound, string_gain, settle : float or None
        beta >= 0: every error and disagreement decays like exp(-beta t); g > 0: ``||G||_2 <= g``;
        leader-follower (docs/maths.md, M21): every certified per-link gain at most g > 1, and a
        certified time to the tolerance of at most T > 0.
    observer : ObserverRoute
        How Q is found (``design.observer``; default ``AUTO``).
    """

    mode: Mode
    leader: int | None = None
    K: KChoice | np.ndarray = KChoice.AUTO
    c: float | CChoice | None = None
    c0: float | None = None
    recipe: Recipe = Recipe.AUTO
    coupling: Coupling = Coupling.AUTO
    decay_rate: float | None = None
    gain_bound: float | None = None
    observer: ObserverRoute = ObserverRoute.AUTO
    string_gain: float | None = None
    settle: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "mode", Mode(self.mode))
        object.__setattr__(self, "recipe", Recipe(self.recipe))
        object.__setattr__(self, "coupling", Coupling(self.coupling))
        object.__setattr__(self, "observer", ObserverRoute(self.observer))
        if isinstance(self.c, str):
            object.__setattr__(self, "c", CChoice(self.c))
        if isinstance(self.K, str):
            object.__setattr__(self, "K", KChoice(self.K))
        else:
            object.__setattr__(self, "K", _frozen(self.K))

    @property
    def fastest(self) -> bool:
        """``design.c: fastest``."""
        return self.c is CChoice.FASTEST

    @property
    def c_value(self) -> float | None:
        """``design.c`` when it is a number, else None."""
        return None if self.c is None or isinstance(self.c, CChoice) else float(self.c)

    #: What :attr:`uses_release2` looks for, as messages name it.
    RELEASE2_KEYS = ("design.coupling", "design.decay_rate", "design.gain_bound", "design.observer",
                     "design.c: fastest", "design.string_gain", "design.settle")

    @property
    def uses_release2(self) -> bool:
        """Whether the spec uses a design key that cdr-gains/1 did not have (:attr:`RELEASE2_KEYS`)."""
        return (self.coupling is not Coupling.AUTO or isinstance(self.c, CChoice) or self.observer is not ObserverRoute.AUTO
                or any(x is not None for x in (self.decay_rate, self.gain_bound, self.string_gain, self.settle)))


@dataclass(frozen=True, eq=False)
class SimulationSpec(_ArrayEq):
    """Simulation settings (all optional in the spec).

    Attributes
    ----------
    horizon : float
        Seconds, > 0.
    seed : int
        Seed for random initial states, >= 0.
    x0 : ndarray (N, n) or None
    w0 : ndarray (N, s) or None
    tolerance : float
        In (0, 1).
    samples : int
        Number of output time points, >= 2.
    """

    horizon: float = DEFAULT_HORIZON
    seed: int = DEFAULT_SEED
    x0: np.ndarray | None = None
    w0: np.ndarray | None = None
    tolerance: float = DEFAULT_TOLERANCE
    samples: int = DEFAULT_SAMPLES

    def __post_init__(self) -> None:
        for name in ("x0", "w0"):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, _frozen(getattr(self, name)))


@dataclass(frozen=True, eq=False)
class Spec(_ArrayEq):
    """A validated problem specification.

    ``source`` (where it was read from) is not compared and not normalised.
    """

    name: str
    description: str | None
    system: System
    graph: Graph
    design: DesignSpec
    simulation: SimulationSpec
    source: str = field(default="<spec>", compare=False)

    @cached_property
    def _sha256(self) -> str:
        return _canonical_sha256(self)

    def normalised(self) -> dict[str, Any]:
        """The spec as a JSON-able document that :func:`parse_spec` accepts.

        Returns
        -------
        dict
            Keys ``name``, ``description``, ``system``, ``graph``, ``design``,
            ``simulation``, every key always present.  Matrices are nested lists
            of floats.  ``system.F`` / ``system.D`` are ``null`` unless the user
            gave them; the graph is ``agents`` (names) plus ``edges`` in
            (receiver, sender) order: ``[from, to, weight]`` rows, or above
            :data:`COMPACT_EDGES` edges the parallel lists ``from``, ``to``,
            ``weight`` (integer names when the agents are 1..N; the module
            docstring); ``design.leader``
            is a name; keys that do not belong to the mode are ``null``.  The design
            keys added with cdr-gains/2 (``coupling``, ``decay_rate``, ``gain_bound``,
            ``observer``) appear only when set, so a spec that does not use them normalises (and
            hashes) exactly as it did in cdr-gains/1.
        """
        g = self.graph
        if g.E > COMPACT_EDGES:
            if g.agents == tuple(map(str, range(1, g.N + 1))):  # agents 1..N: names as integers
                ends = ((g.senders + 1).tolist(), (g.receivers + 1).tolist())
            else:
                ends = (list(map(g.agents.__getitem__, g.senders.tolist())),
                        list(map(g.agents.__getitem__, g.receivers.tolist())))
            return self._document({"from": ends[0], "to": ends[1], "weight": g.weights.tolist()})
        return self._document([list(e) for e in self._edge_rows()])

    def _edge_rows(self) -> list[tuple[str, str, float]]:
        """``(from, to, weight)`` per edge in (receiver, sender) order (tuples: JSON writes
        them as lists, the same bytes)."""
        g = self.graph
        names = g.agents
        return list(zip(map(names.__getitem__, g.senders.tolist()),
                        map(names.__getitem__, g.receivers.tolist()), g.weights.tolist()))

    def _document(self, edges: Any) -> dict[str, Any]:
        sy, g, d, sim = self.system, self.graph, self.design, self.simulation
        names = g.agents
        design = {
            "mode": d.mode.value,
            "leader": names[d.leader] if d.leader is not None else None,
            "K": d.K.value if isinstance(d.K, KChoice) else d.K.tolist(),
            "c": d.c.value if isinstance(d.c, CChoice) else d.c,
            "c0": d.c0,
            "recipe": d.recipe.value if d.mode is Mode.LEADER_FOLLOWER else None,
        }
        if d.coupling is not Coupling.AUTO:
            design["coupling"] = d.coupling.value
        if d.decay_rate is not None:
            design["decay_rate"] = d.decay_rate
        if d.gain_bound is not None:
            design["gain_bound"] = d.gain_bound
        if d.observer is not ObserverRoute.AUTO:
            design["observer"] = d.observer.value
        design.update({k: getattr(d, k) for k in ("string_gain", "settle") if getattr(d, k) is not None})
        return {
            "name": self.name,
            "description": self.description,
            "system": {
                "A": sy.A.tolist(),
                "B": sy.B.tolist(),
                "S": sy.S.tolist(),
                "F": sy.F.tolist() if sy.f_given else None,
                "D": sy.D.tolist() if sy.d_given else None,
                "states": list(sy.states) if sy.states is not None else None,
                "inputs": list(sy.inputs) if sy.inputs is not None else None,
            },
            "graph": {"agents": list(names), "edges": edges},
            "design": design,
            "simulation": {
                "horizon": sim.horizon,
                "seed": sim.seed,
                "x0": sim.x0.tolist() if sim.x0 is not None else None,
                "w0": sim.w0.tolist() if sim.w0 is not None else None,
                "tolerance": sim.tolerance,
                "samples": sim.samples,
            },
        }


def spec_sha256(spec: Spec) -> str:
    """SHA-256 (hex) of the canonical JSON of :meth:`Spec.normalised` with the edges as
    ``[from, to, weight]`` rows whatever their number (so the hash does not depend on the
    encoding, and is what every earlier release wrote); computed once per Spec: a Spec is
    frozen, and at 10^5 edges the canonical text costs a tenth of a second."""
    return spec._sha256


def _canonical_sha256(spec: Spec) -> str:
    text = json.dumps(spec._document(spec._edge_rows()), sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()
