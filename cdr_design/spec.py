"""The problem specification: validate a YAML document into frozen data classes.

A spec has the top-level keys ``name``, ``description`` (optional), ``system``,
``graph``, ``design`` and ``simulation`` (optional); see the project README for
the format.  :func:`parse_spec` checks every field and raises
:class:`~cdr_design.errors.SpecError` naming the dotted field path (for example
``system.B``, ``graph.edges[2]``, ``design.c``) and what was expected.

Conventions
-----------
* For every *optional* key, ``null`` means the same as leaving the key out.
* Agents are named by strings; ``agents: 5`` names them ``"1"`` ... ``"5"``.
  An edge ``[from, to]`` (or ``[from, to, weight]``) means that agent ``to``
  receives the relative state of agent ``from``: ``a[to, from] = weight``.  An
  ``adjacency`` matrix uses the paper's convention ``a_ij > 0`` when agent ``i``
  receives agent ``j``.  Edges are stored sorted by (receiver, sender).
* :meth:`Spec.normalised` is itself a valid spec document and
  ``parse_spec(spec.normalised())`` reproduces ``spec`` exactly.  To keep that
  exact, the normalised system holds ``F`` and ``D`` only as the user gave them
  (the one not given is ``null``), the graph is always written as named edges,
  and design keys that do not belong to the mode are ``null``.
"""

from __future__ import annotations

import dataclasses
import difflib
import hashlib
import json
import math
import numbers
import os
from dataclasses import dataclass, field
from enum import Enum
from functools import cached_property
from typing import Any, Callable

import numpy as np
import scipy.sparse

from .errors import SpecError
from .yamlio import load_yaml_file

__all__ = [
    "Mode",
    "Recipe",
    "System",
    "Graph",
    "DesignSpec",
    "SimulationSpec",
    "Spec",
    "parse_spec",
    "load_spec",
    "spec_sha256",
]

K_CHOICES = ("auto", "zero", "lqr")
DEFAULT_HORIZON = 40.0
DEFAULT_SEED = 0
DEFAULT_TOLERANCE = 1e-3
DEFAULT_SAMPLES = 401
DEFAULT_C0 = 1.0
_BF_RTOL = 1e-9


class Mode(str, Enum):
    """Which protocol of the paper is designed."""

    LEADERLESS = "leaderless"
    ADAPTIVE = "adaptive"
    LEADER_FOLLOWER = "leader-follower"


class Recipe(str, Enum):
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
        object.__setattr__(self, "agents", tuple(str(a) for a in self.agents))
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
            raise KeyError(f"unknown agent '{name}'; {_agents_phrase(self.agents)}") from None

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
        ``"auto"``, ``"zero"``, ``"lqr"`` or a read-only (m, n) feedback gain.
    c : float or None
        Coupling gain, if fixed by the user (not in adaptive mode).
    c0 : float or None
        Adaptive mode only (default 1.0).
    recipe : Recipe
        Leader-follower observer recipe; ``AUTO`` in the other modes.
    """

    mode: Mode
    leader: int | None = None
    K: str | np.ndarray = "auto"
    c: float | None = None
    c0: float | None = None
    recipe: Recipe = Recipe.AUTO

    def __post_init__(self) -> None:
        object.__setattr__(self, "mode", Mode(self.mode))
        object.__setattr__(self, "recipe", Recipe(self.recipe))
        if not isinstance(self.K, str):
            object.__setattr__(self, "K", _frozen(self.K))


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

    def normalised(self) -> dict[str, Any]:
        """The spec as a JSON-able document that :func:`parse_spec` accepts.

        Returns
        -------
        dict
            Keys ``name``, ``description``, ``system``, ``graph``, ``design``,
            ``simulation``, every key always present.  Matrices are nested lists
            of floats.  ``system.F`` / ``system.D`` are ``null`` unless the user
            gave them; the graph is ``agents`` (names) plus ``edges``
            ``[from, to, weight]`` in (receiver, sender) order; ``design.leader``
            is a name; keys that do not belong to the mode are ``null``.
        """
        sy, g, d, sim = self.system, self.graph, self.design, self.simulation
        names = g.agents
        edges = [
            [names[j], names[i], w]
            for j, i, w in zip(g.senders.tolist(), g.receivers.tolist(), g.weights.tolist())
        ]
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
            "design": {
                "mode": d.mode.value,
                "leader": names[d.leader] if d.leader is not None else None,
                "K": d.K if isinstance(d.K, str) else d.K.tolist(),
                "c": d.c,
                "c0": d.c0,
                "recipe": d.recipe.value if d.mode is Mode.LEADER_FOLLOWER else None,
            },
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
    """SHA-256 (hex) of the canonical JSON of :meth:`Spec.normalised`."""
    text = json.dumps(spec.normalised(), sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


# --------------------------------------------------------------------- messages


def _describe(value: Any) -> str:
    """Short description of a found value, for messages."""
    if value is None:
        return "null"
    if isinstance(value, (bool, np.bool_)):
        return f"the boolean {'true' if value else 'false'}"
    if isinstance(value, str):
        text = value if len(value) <= 40 else value[:37] + "..."
        return f"'{text}' (a string)"
    if isinstance(value, numbers.Number):
        return repr(value)
    if isinstance(value, (list, tuple)):
        if len(value) <= 4 and all(isinstance(x, (str, int, float)) for x in value):
            return "[" + ", ".join(_fmt(x) for x in value) + "]"
        return f"a list of {len(value)} item{'s' * (len(value) != 1)}"
    if isinstance(value, dict):
        return "a mapping"
    return f"a value of type {type(value).__name__}"


def _plural(count: int, word: str) -> str:
    return f"{count} {word}{'s' * (count != 1)}"


def _agents_phrase(agents: tuple[str, ...]) -> str:
    if agents == tuple(str(k) for k in range(1, len(agents) + 1)):
        return f"agents are 1..{len(agents)}"
    if len(agents) <= 12:
        return "agents are " + ", ".join(agents)
    return "agents are " + ", ".join(agents[:10]) + f", ... ({len(agents)} in all)"


def _fmt(x: Any) -> str:
    return repr(x) if isinstance(x, (int, float)) and not isinstance(x, bool) else str(x)


# ------------------------------------------------------------------- primitives


def _is_real(x: Any) -> bool:
    return isinstance(x, numbers.Real) and not isinstance(x, (bool, np.bool_))


def _real(value: Any, where: str, what: str = "a number") -> float:
    """A finite real number (int or float, not bool, not string)."""
    if not _is_real(value):
        hint = ""
        if isinstance(value, str):
            try:
                float(value)
                hint = "; write numbers without quotes"
            except ValueError:
                pass
        raise SpecError(where, f"expected {what}, found {_describe(value)}{hint}")
    try:
        out = float(value)
    except OverflowError:
        raise SpecError(where, f"expected {what}, found an integer too large for a float") from None
    if not math.isfinite(out):
        raise SpecError(where, f"expected a finite number, found {out!r}")
    return out


def _positive(value: Any, where: str, what: str = "a number > 0") -> float:
    out = _real(value, where, what)
    if out <= 0:
        raise SpecError(where, f"expected {what}, found {_fmt(value)}")
    return out


#: Sane ranges: beyond them the linear algebra overflows or a matrix turns singular
#: in floating point, so a value there is refused as bad input rather than failing
#: later with a numerical error.
MAX_ENTRY = 1e12
WEIGHT_RANGE = (1e-9, 1e9)
MAX_GAIN = 1e12
MAX_HORIZON = 1e6


def _at_most(value: float, where: str, what: str, limit: float) -> float:
    if value > limit:
        raise SpecError(where, f"expected {what} of at most {limit:g}, found {value:g}")
    return value


def _weight(value: Any, where: str) -> float:
    lo, hi = WEIGHT_RANGE
    out = _positive(value, where, "a weight > 0")
    if not lo <= out <= hi:
        raise SpecError(where, f"expected a weight between {lo:g} and {hi:g}, found {out:g}")
    return out


def _integer(value: Any, where: str, minimum: int) -> int:
    if not isinstance(value, numbers.Integral) or isinstance(value, (bool, np.bool_)):
        raise SpecError(where, f"expected an integer >= {minimum}, found {_describe(value)}")
    if value < minimum:
        raise SpecError(where, f"expected an integer >= {minimum}, found {value}")
    return int(value)


def _string(value: Any, where: str) -> str:
    if not isinstance(value, str):
        raise SpecError(where, f"expected a string, found {_describe(value)}")
    return value


def _section(
    value: Any, where: str, allowed: tuple[str, ...], required: tuple[str, ...] = ()
) -> dict:
    """Check a mapping's keys; return it.  ``null`` for an optional key = absent."""
    if not isinstance(value, dict):
        raise SpecError(
            where, f"expected a mapping with keys {', '.join(allowed)}, found {_describe(value)}"
        )
    for key in value:
        if key not in allowed:
            name = str(key)
            close = [a for a in allowed if a.lower() == name.lower()]
            close = close or difflib.get_close_matches(name, allowed, n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            raise SpecError(
                f"{where}.{name}" if where else name,
                f"unknown key '{name}'{hint}; allowed keys are {', '.join(allowed)}",
            )
    for key in required:
        if value.get(key) is None:
            problem = "is required, found null" if key in value else "required key missing"
            raise SpecError(f"{where}.{key}" if where else key, problem)
    return value


_Hint = Callable[[list], str]


def _column_hint(what: str, shape: str) -> _Hint:
    def hint(flat: list) -> str:
        shown = ", ".join(f"[{_fmt(x)}]" for x in flat[:2])
        return f"expected a list of rows ({shape} matrix); {what} write [{shown}, ...]"

    return hint


def _row_hint(what: str, shape: str) -> _Hint:
    def hint(flat: list) -> str:
        row = ", ".join(map(_fmt, flat))
        return f"expected a list of rows ({shape} matrix); {what} write [[{row}]]"

    return hint


def _matrix(value: Any, where: str, shape: str, one_d: _Hint | None = None) -> np.ndarray:
    """A rectangular, non-empty list of rows of finite reals, as float64 (read-only)."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if not isinstance(value, (list, tuple)):
        raise SpecError(
            where, f"expected a list of rows ({shape} matrix), found {_describe(value)}"
        )
    if len(value) == 0:
        raise SpecError(where, f"expected a non-empty list of rows ({shape} matrix), found []")
    if not any(isinstance(row, (list, tuple)) for row in value):
        if all(_is_real(x) for x in value) and one_d is not None:
            raise SpecError(where, one_d(list(value)))
        raise SpecError(
            where,
            f"expected a list of rows ({shape} matrix), found a flat list; "
            "write each row as its own list, e.g. [[1, 0], [0, 1]]",
        )
    width = -1
    for i, row in enumerate(value):
        if not isinstance(row, (list, tuple)):
            raise SpecError(
                f"{where}[{i}]", f"expected a row (a list of numbers), found {_describe(row)}"
            )
        if width < 0:
            width = len(row)
            if width == 0:
                raise SpecError(
                    f"{where}[0]", f"expected a non-empty row ({shape} matrix), found []"
                )
        elif len(row) != width:
            raise SpecError(
                f"{where}[{i}]",
                f"rows must all have the same length: row 0 has {width} "
                f"entr{'y' if width == 1 else 'ies'}, row {i} has {len(row)}",
            )
        if not set(map(type, row)) <= {float, int}:
            for j, x in enumerate(row):
                _real(x, f"{where}[{i}][{j}]")
    try:
        arr = np.array(value, dtype=np.float64)
    except OverflowError:
        raise SpecError(where, "an entry is an integer too large for a float") from None
    bad = ~np.isfinite(arr)
    if bad.any():
        i, j = (int(k) for k in np.argwhere(bad)[0])
        found = float(arr[i, j])
        raise SpecError(f"{where}[{i}][{j}]", f"expected a finite number, found {found!r}")
    big = np.abs(arr) > MAX_ENTRY
    if big.any():
        i, j = (int(k) for k in np.argwhere(big)[0])
        raise SpecError(f"{where}[{i}][{j}]",
                        f"expected an entry of magnitude at most {MAX_ENTRY:g}, found {float(arr[i, j]):g}")
    arr.setflags(write=False)
    return arr


def _rows(arr: np.ndarray, where: str, rows: int, because: str) -> None:
    if arr.shape[0] != rows:
        raise SpecError(where, f"expected {_plural(rows, 'row')} {because}, found {arr.shape[0]}")


def _cols(arr: np.ndarray, where: str, cols: int, because: str) -> None:
    if arr.shape[1] != cols:
        expected = _plural(cols, "column")
        raise SpecError(where, f"expected {expected} {because}, found {arr.shape[1]}")


def _square(arr: np.ndarray, where: str, what: str) -> None:
    r, c = arr.shape
    if r != c:
        raise SpecError(where, f"expected a square matrix ({what}), found {r} x {c}")


def _labels(value: Any, where: str, count: int, what: str) -> tuple[str, ...] | None:
    if value is None:
        return None
    if not isinstance(value, (list, tuple)):
        expected = f"a list of {_plural(count, 'name')} (one per {what})"
        raise SpecError(where, f"expected {expected}, found {_describe(value)}")
    if len(value) != count:
        expected = f"{_plural(count, 'name')} (one per {what})"
        raise SpecError(where, f"expected {expected}, found {len(value)}")
    seen: dict[str, int] = {}
    for k, label in enumerate(value):
        if not isinstance(label, str) or not label:
            raise SpecError(
                f"{where}[{k}]", f"expected a non-empty string, found {_describe(label)}"
            )
        if label in seen:
            raise SpecError(
                f"{where}[{k}]", f"duplicate name '{label}' (also {where}[{seen[label]}])"
            )
        seen[label] = k
    return tuple(value)


# ----------------------------------------------------------------------- parts

_TOP = ("name", "description", "system", "graph", "design", "simulation")
_SYSTEM = ("A", "B", "S", "F", "D", "states", "inputs")
_GRAPH = ("agents", "edges", "adjacency")
_DESIGN = ("mode", "leader", "K", "c", "c0", "recipe")
_SIMULATION = ("horizon", "seed", "x0", "w0", "tolerance", "samples")


def _parse_system(sec: Any) -> System:
    sec = _section(sec, "system", _SYSTEM, ("A", "B", "S"))
    A = _matrix(sec["A"], "system.A", "an n x n")
    _square(A, "system.A", "n x n")
    n = A.shape[0]
    B = _matrix(sec["B"], "system.B", "an n x m", _column_hint("for a single input", "an n x m"))
    _rows(B, "system.B", n, f"to match A ({n} x {n})")
    m = B.shape[1]
    S = _matrix(sec["S"], "system.S", "an s x s")
    _square(S, "system.S", "s x s")
    s = S.shape[0]
    F_raw, D_raw = sec.get("F"), sec.get("D")
    if F_raw is None and D_raw is None:
        raise SpecError(
            "system.F",
            "required key missing: give F (m x s, the disturbance enters as D = B F) "
            "or D (n x s), or both",
        )
    F = D = None
    if F_raw is not None:
        F = _matrix(F_raw, "system.F", "an m x s", _row_hint("for a single input", "an m x s"))
        _rows(F, "system.F", m, f"to match the columns of B ({n} x {m})")
        _cols(F, "system.F", s, f"to match S ({s} x {s})")
    if D_raw is not None:
        hint = _column_hint("for a single exosystem state", "an n x s")
        D = _matrix(D_raw, "system.D", "an n x s", hint)
        _rows(D, "system.D", n, f"to match A ({n} x {n})")
        _cols(D, "system.D", s, f"to match S ({s} x {s})")
    if F is not None and D is not None:
        resid = float(np.linalg.norm(D - B @ F))
        allowed = _BF_RTOL * max(1.0, float(np.linalg.norm(B)) * float(np.linalg.norm(F)))
        if resid > allowed:
            raise SpecError(
                "system.D",
                f"does not equal B F: ||D - B F|| = {resid:.3g} > {allowed:.3g} "
                f"(1e-9 * max(1, ||B|| ||F||)); give only F (then D = B F), only D, "
                "or make them agree",
            )
    elif F is None:
        F = np.linalg.lstsq(B, D, rcond=None)[0]
    else:
        D = B @ F
    return System(
        A=A,
        B=B,
        S=S,
        F=F,
        D=D,
        f_given=F_raw is not None,
        d_given=D_raw is not None,
        states=_labels(sec.get("states"), "system.states", n, "state"),
        inputs=_labels(sec.get("inputs"), "system.inputs", m, "input"),
    )


def _agent_names(value: Any) -> tuple[str, ...]:
    where = "graph.agents"
    if isinstance(value, numbers.Integral) and not isinstance(value, (bool, np.bool_)):
        if value < 2:
            raise SpecError(where, f"expected at least 2 agents, found {value}")
        return tuple(str(k) for k in range(1, int(value) + 1))
    if not isinstance(value, (list, tuple)):
        raise SpecError(
            where,
            "expected a number of agents (an integer >= 2) or a list of names, "
            f"found {_describe(value)}",
        )
    if len(value) < 2:
        raise SpecError(where, f"expected at least 2 agent names, found {len(value)}")
    names: list[str] = []
    seen: dict[str, int] = {}
    for k, raw in enumerate(value):
        ok = isinstance(raw, str) or (
            isinstance(raw, numbers.Integral) and not isinstance(raw, (bool, np.bool_))
        )
        if not ok or raw == "":
            raise SpecError(
                f"{where}[{k}]",
                f"expected an agent name (a string or an integer), found {_describe(raw)}",
            )
        name = str(raw)
        if name in seen:
            raise SpecError(
                f"{where}[{k}]", f"duplicate agent name '{name}' (also {where}[{seen[name]}])"
            )
        seen[name] = k
        names.append(name)
    return tuple(names)


_Lookup = Callable[[Any, str, str], int]


def _agent_lookup(index: dict[str, int], agents: tuple[str, ...]) -> _Lookup:
    def lookup(raw: Any, where: str, role: str) -> int:
        if isinstance(raw, str) or (
            isinstance(raw, numbers.Integral) and not isinstance(raw, (bool, np.bool_))
        ):
            k = index.get(str(raw))
            if k is not None:
                return k
            raise SpecError(where, f"unknown agent '{raw}'{role}; {_agents_phrase(agents)}")
        raise SpecError(where, f"expected an agent name{role}, found {_describe(raw)}")

    return lookup


def _parse_edges(value: Any, agents: tuple[str, ...], lookup: _Lookup) -> tuple[np.ndarray, ...]:
    if not isinstance(value, (list, tuple)):
        raise SpecError(
            "graph.edges",
            f"expected a list of [from, to] or [from, to, weight], found {_describe(value)}",
        )
    E = len(value)
    senders = np.empty(E, dtype=np.int64)
    receivers = np.empty(E, dtype=np.int64)
    weights = np.ones(E, dtype=np.float64)
    for k, edge in enumerate(value):
        where = f"graph.edges[{k}]"
        if not isinstance(edge, (list, tuple)) or len(edge) not in (2, 3):
            raise SpecError(
                where, f"expected [from, to] or [from, to, weight], found {_describe(edge)}"
            )
        j = lookup(edge[0], where, " (from)")
        i = lookup(edge[1], where, " (to)")
        if i == j:
            raise SpecError(
                where,
                f"self-loop: agent '{agents[i]}' cannot receive its own state; remove this edge",
            )
        if len(edge) == 3:
            weights[k] = _weight(edge[2], where)
        senders[k] = j
        receivers[k] = i
    order = np.lexsort((senders, receivers))
    senders, receivers, weights = senders[order], receivers[order], weights[order]
    dup = np.flatnonzero((receivers[1:] == receivers[:-1]) & (senders[1:] == senders[:-1]))
    if dup.size:
        p = int(dup[0])
        first, again = sorted((int(order[p]), int(order[p + 1])))
        raise SpecError(
            f"graph.edges[{again}]",
            f"duplicate edge [{agents[senders[p]]}, {agents[receivers[p]]}], already given as "
            f"graph.edges[{first}]; give each edge once (use a weight for a stronger link)",
        )
    return senders, receivers, weights


def _parse_adjacency(value: Any, agents: tuple[str, ...]) -> tuple[np.ndarray, ...]:
    N = len(agents)
    adj = _matrix(value, "graph.adjacency", "an N x N")
    if adj.shape != (N, N):
        raise SpecError(
            "graph.adjacency",
            f"expected a {N} x {N} matrix (one row and column per agent), "
            f"found {adj.shape[0]} x {adj.shape[1]}",
        )
    negative = np.argwhere(adj < 0)
    if negative.size:
        i, j = (int(k) for k in negative[0])
        found = float(adj[i, j])
        raise SpecError(f"graph.adjacency[{i}][{j}]", f"expected a weight >= 0, found {found!r}")
    diag = np.flatnonzero(np.diagonal(adj))
    if diag.size:
        i = int(diag[0])
        raise SpecError(
            f"graph.adjacency[{i}]",
            f"self-loop: the diagonal entry of row {i} (agent '{agents[i]}') is "
            f"{float(adj[i, i])!r}, expected 0",
        )
    receivers, senders = np.nonzero(adj)  # row-major: already sorted by (receiver, sender)
    for i, j in zip(receivers.tolist(), senders.tolist()):
        if not WEIGHT_RANGE[0] <= adj[i, j] <= WEIGHT_RANGE[1]:
            _weight(float(adj[i, j]), f"graph.adjacency[{i}][{j}]")
    return senders.astype(np.int64), receivers.astype(np.int64), adj[receivers, senders]


def _parse_graph(sec: Any) -> Graph:
    sec = _section(sec, "graph", _GRAPH, ("agents",))
    agents = _agent_names(sec["agents"])
    edges, adjacency = sec.get("edges"), sec.get("adjacency")
    if edges is not None and adjacency is not None:
        raise SpecError("graph", "give either edges or adjacency, not both")
    if adjacency is not None:
        senders, receivers, weights = _parse_adjacency(adjacency, agents)
    elif edges is not None:
        index = {name: k for k, name in enumerate(agents)}
        senders, receivers, weights = _parse_edges(edges, agents, _agent_lookup(index, agents))
    else:
        raise SpecError(
            "graph.edges",
            "required key missing: give edges (a list of [from, to] or [from, to, weight]) "
            "or adjacency (an N x N matrix)",
        )
    return Graph(agents=agents, senders=senders, receivers=receivers, weights=weights)


def _parse_design(sec: Any, system: System, graph: Graph) -> DesignSpec:
    sec = _section(sec, "design", _DESIGN, ("mode",))
    raw = sec["mode"]
    choices = ", ".join(m.value for m in Mode)
    if not isinstance(raw, str) or raw not in {m.value for m in Mode}:
        raise SpecError("design.mode", f"expected one of {choices}, found {_describe(raw)}")
    mode = Mode(raw)

    def only(key: str, allowed_mode: Mode) -> Any:
        value = sec.get(key)
        if value is not None and mode is not allowed_mode:
            raise SpecError(
                f"design.{key}",
                f"only allowed in {allowed_mode.value} mode (mode is {mode.value})",
            )
        return value

    leader = None
    raw_leader = only("leader", Mode.LEADER_FOLLOWER)
    if mode is Mode.LEADER_FOLLOWER:
        leader = 0
        if raw_leader is not None:
            leader = _agent_lookup(graph._index, graph.agents)(raw_leader, "design.leader", "")

    K: str | np.ndarray = "auto"
    raw_K = sec.get("K")
    bad_K = f"expected one of {', '.join(K_CHOICES)} or an m x n matrix, found {_describe(raw_K)}"
    if isinstance(raw_K, str):
        if raw_K not in K_CHOICES:
            raise SpecError("design.K", bad_K)
        K = raw_K
    elif raw_K is not None:
        if not isinstance(raw_K, (list, tuple, np.ndarray)):
            raise SpecError("design.K", bad_K)
        n, m = system.n, system.m
        K = _matrix(raw_K, "design.K", "an m x n", _row_hint("for a single input", "an m x n"))
        _rows(K, "design.K", m, f"(one per input: K is m x n = {m} x {n})")
        _cols(K, "design.K", n, f"(one per state: K is m x n = {m} x {n})")

    c = sec.get("c")
    if c is not None:
        if mode is Mode.ADAPTIVE:
            raise SpecError(
                "design.c",
                "not allowed in adaptive mode: the coupling gains adapt on their own; "
                "c0 is the adaptive-mode knob",
            )
        c = _at_most(_positive(c, "design.c", "a coupling gain > 0"), "design.c", "a coupling gain",
                     MAX_GAIN)

    # c0 is read in adaptive mode only, but accepted (and validated) in every mode:
    # the spec contract's own example carries it in a leader-follower spec.
    c0 = sec.get("c0")
    if c0 is not None:
        c0 = _at_most(_positive(c0, "design.c0", "a number > 0"), "design.c0", "an initial gain",
                      MAX_GAIN)
    elif mode is Mode.ADAPTIVE:
        c0 = DEFAULT_C0

    recipe = Recipe.AUTO
    raw_recipe = only("recipe", Mode.LEADER_FOLLOWER)
    if raw_recipe is not None:
        if not isinstance(raw_recipe, str) or raw_recipe not in {r.value for r in Recipe}:
            raise SpecError(
                "design.recipe",
                f"expected one of {', '.join(r.value for r in Recipe)}, "
                f"found {_describe(raw_recipe)}",
            )
        recipe = Recipe(raw_recipe)

    return DesignSpec(mode=mode, leader=leader, K=K, c=c, c0=c0, recipe=recipe)


def _parse_simulation(sec: Any, system: System, graph: Graph) -> SimulationSpec:
    if sec is None:
        return SimulationSpec()
    sec = _section(sec, "simulation", _SIMULATION)
    get = sec.get
    horizon = DEFAULT_HORIZON if get("horizon") is None else _at_most(_positive(
        get("horizon"), "simulation.horizon", "a horizon in seconds > 0"), "simulation.horizon",
        "a horizon in seconds", MAX_HORIZON
    )
    seed = DEFAULT_SEED if get("seed") is None else _integer(get("seed"), "simulation.seed", 0)
    samples = DEFAULT_SAMPLES if get("samples") is None else _integer(
        get("samples"), "simulation.samples", 2
    )
    tolerance = DEFAULT_TOLERANCE
    if get("tolerance") is not None:
        tolerance = _real(get("tolerance"), "simulation.tolerance", "a number in (0, 1)")
        if not 0 < tolerance < 1:
            raise SpecError(
                "simulation.tolerance", f"expected a number in (0, 1), found {_fmt(tolerance)}"
            )
    N = graph.N
    x0 = w0 = None
    if get("x0") is not None:
        x0 = _matrix(get("x0"), "simulation.x0", "an N x n")
        _rows(x0, "simulation.x0", N, "(one per agent)")
        _cols(x0, "simulation.x0", system.n, "(one per state)")
    if get("w0") is not None:
        w0 = _matrix(get("w0"), "simulation.w0", "an N x s")
        _rows(w0, "simulation.w0", N, "(one per agent)")
        _cols(w0, "simulation.w0", system.s, "(one per exosystem state)")
    return SimulationSpec(
        horizon=horizon, seed=seed, x0=x0, w0=w0, tolerance=tolerance, samples=samples
    )


# ------------------------------------------------------------------------ entry


def parse_spec(doc: object, source: str = "<spec>") -> Spec:
    """Validate a spec document (as loaded from YAML) into a :class:`Spec`.

    Parameters
    ----------
    doc : object
        The document: a mapping with keys ``name``, ``system``, ``graph``,
        ``design`` and optionally ``description`` and ``simulation``.
    source : str
        Where the document came from; kept in :attr:`Spec.source`.

    Returns
    -------
    Spec

    Raises
    ------
    SpecError
        Naming the dotted path of the first invalid field.
    """
    if not isinstance(doc, dict):
        raise SpecError(
            "",
            f"{source}: expected a mapping with keys name, system, graph, design, "
            f"found {_describe(doc)}",
        )
    doc = _section(doc, "", _TOP, ("name", "system", "graph", "design"))
    name = _string(doc["name"], "name")
    if not name.strip():
        raise SpecError("name", "expected a non-empty string, found ''")
    description = doc.get("description")
    if description is not None:
        description = _string(description, "description")
    system = _parse_system(doc["system"])
    graph = _parse_graph(doc["graph"])
    design = _parse_design(doc["design"], system, graph)
    simulation = _parse_simulation(doc.get("simulation"), system, graph)
    return Spec(
        name=name,
        description=description,
        system=system,
        graph=graph,
        design=design,
        simulation=simulation,
        source=source,
    )


def load_spec(path: str | os.PathLike[str]) -> Spec:
    """Read and validate a YAML spec file.

    Parameters
    ----------
    path : str or os.PathLike
        The file.

    Returns
    -------
    Spec

    Raises
    ------
    SpecError
        If the file cannot be read or parsed, or the spec is invalid.
    """
    return parse_spec(load_yaml_file(path), source=str(path))
