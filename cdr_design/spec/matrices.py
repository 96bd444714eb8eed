"""A spec from Python objects: ``Spec.from_matrices(A, B, S, F=..., graph=..., mode=...)``.

The arrays, the graph and the design keys are put into a spec document and read by the
parser (:func:`cdr_design.spec.parser.parse_spec`), so every check, default, message and
normalisation is the spec file's: a non-square ``A`` is ``system.A``'s error, a NaN is
named by its entry (``system.A[1][0]``), a self-loop or a negative weight by its edge.

Accepted forms:

* ``A``: an n x n array, or a continuous-time ``control.StateSpace`` with ``B=None``
  (A and B are the model's; its C and D are not used: the agents are full-state, and
  the disturbance enters as ``D = B F`` given by ``F`` or ``D``);
* ``graph``: an edge list ``[(from, to), ...]`` or ``[(from, to, weight), ...]`` (agent
  ``to`` receives from ``from``), an N x N adjacency (numpy or ``scipy.sparse``;
  ``a[i, j] > 0`` when agent i+1 receives from agent j+1, the paper's convention), or a
  networkx ``DiGraph`` (an edge u -> v: v receives from u) or ``Graph`` (each edge both
  ways), with the weight attribute ``weight`` (default ``"weight"``; absent: 1).
  Agents are the nodes, in the graph's node order, named by the nodes (strings or
  integers); with an edge list, pass ``agents=`` (a count or names) or they are the
  numbers 1..N that the edges use.
"""

from __future__ import annotations

import numbers
from typing import Any

import numpy as np

from cdr_design.errors import InputError, SpecError
from cdr_design.spec.fields import describe
from cdr_design.spec.graph_parser import agents_mismatch
from cdr_design.spec.parser import parse_spec

__all__ = ["from_matrices", "graph_section", "statespace_matrices", "control_module"]

_DESIGN_KEYS = ("leader", "K", "c", "c0", "recipe", "coupling", "decay_rate", "gain_bound", "observer",
                "string_gain", "settle")


def _plain(value: Any) -> Any:
    """Arrays (and array-likes: anything with ``__array__``, such as a DataFrame) as nested
    lists (the parser reads those), enums as their values."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if hasattr(value, "__array__") and not isinstance(value, (str, bytes, dict, list, tuple)):
        return np.asarray(value).tolist()
    if hasattr(value, "value") and isinstance(getattr(value, "value"), str):  # an Enum of the spec
        return value.value
    if isinstance(value, np.generic):
        return value.item()
    return value


def _is_model(obj: Any) -> bool:
    """A python-control system (a StateSpace, or a transfer function to convert)."""
    return (type(obj).__module__ or "").startswith("control.")


_MISSING = "needs python-control: pip install -e '.[control]'"


def control_module():
    """The ``control`` module, or the InputError that says how to install it."""
    try:
        import control
    except ImportError:  # absent, or blocked (sys.modules["control"] = None)
        raise InputError("control", _MISSING) from None
    return control


# ----------------------------------------------------------------------------- input


def statespace_matrices(sys, *, F=None, D=None, where: str = "system.A") -> tuple[np.ndarray, np.ndarray]:
    """A and B of a continuous-time ``control.StateSpace`` agent model.

    The toolkit's agents are full-state (docs/maths.md M1: every agent measures x_i), so the
    StateSpace's C and D are ignored; its D is not the disturbance matrix D = B F, which is
    given separately (``F`` or ``D``) and only checked here for shape against the model.

    Parameters
    ----------
    sys : control.StateSpace
        Continuous time: ``sys.dt`` is 0 or None.
    F : array_like (m, s), optional
        Checked: 2-D, finite, m rows with m the StateSpace's inputs.
    D : array_like (n, s), optional
        Checked: 2-D, finite, n rows with n the StateSpace's states.
    where : str
        The field the StateSpace was given as (the ``A`` slot of ``Spec.from_matrices``).

    Returns
    -------
    (A, B) : new float arrays, (n, n) and (n, m).

    Raises
    ------
    InputError
        Field ``control``: python-control is not installed.
    SpecError
        Field ``where``: not a StateSpace, or a discrete-time one; ``system.A`` /
        ``system.B``: a non-finite or complex entry, no states or no inputs;
        ``system.F`` / ``system.D``: wrong rows.
    """
    control = control_module()
    if not isinstance(sys, control.StateSpace):
        hint = " (convert it with control.ss(...))" if isinstance(sys, control.LTI) else ""
        raise SpecError(where, f"expected a continuous-time control.StateSpace (with B = None), found "
                               f"{type(sys).__module__}.{type(sys).__qualname__}{hint}")
    if not (sys.dt is None or (not isinstance(sys.dt, bool) and sys.dt == 0)):
        raise SpecError(where, f"expected a continuous-time StateSpace (dt = 0 or None), found a "
                               f"discrete-time one with dt = {sys.dt!r}; the toolkit designs for "
                               "x' = A x + B u (convert with control.d2c or give the continuous model)")
    A = _entries("system.A", sys.A)
    B = _entries("system.B", sys.B)
    n, m = B.shape
    if n == 0:
        raise SpecError("system.A", "the StateSpace has no states: expected A of shape n x n with n >= 1")
    if m == 0:
        raise SpecError("system.B", "the StateSpace has no inputs: expected B of shape n x m with m >= 1 "
                             "(the disturbance is matched, D = B F, so the agents need an input)")
    if F is not None:
        _rows("system.F", F, m, f"expected m x s with m = {m} (the inputs of the StateSpace), since D = B F")
    if D is not None:
        _rows("system.D", D, n, f"expected n x s with n = {n} (the states of the StateSpace)")
    return A, B


def _entries(name: str, value) -> np.ndarray:
    """A real, finite float copy of a StateSpace matrix; the first bad entry named."""
    arr = np.array(value)
    if np.iscomplexobj(arr):
        bad = np.argwhere(arr.imag != 0)
        if bad.size:
            i, j = bad[0]
            raise SpecError(name, f"expected real entries, found {arr[i, j]!r} at row {i + 1}, "
                                  f"column {j + 1} of the StateSpace's {name.rsplit('.', 1)[-1]}")
        arr = arr.real
    arr = np.array(arr, dtype=float)
    bad = np.argwhere(~np.isfinite(arr))
    if bad.size:
        i, j = bad[0]
        raise SpecError(name, f"expected finite numbers, found {arr[i, j]!r} at row {i + 1}, column "
                              f"{j + 1} of the StateSpace's {name.rsplit('.', 1)[-1]}")
    return arr


def _rows(name: str, value, rows: int, expected: str) -> None:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise SpecError(name, f"{expected}; found something that is not a real matrix ({exc})") from None
    if arr.ndim != 2 or arr.shape[0] != rows:
        raise SpecError(name, f"{expected}; found shape {arr.shape}")
    if not np.isfinite(arr).all():
        raise SpecError(name, f"{expected}, with finite entries; found a non-finite one")



def _networkx(graph: Any) -> bool:
    module = type(graph).__module__ or ""
    return module.startswith("networkx") and hasattr(graph, "nodes") and hasattr(graph, "edges")


def graph_section(graph: Any, *, agents: Any = None, weight: str = "weight") -> dict:
    """The ``graph`` section of a spec document for ``graph`` (the module docstring).

    Raises
    ------
    SpecError
        ``graph``: a form that is none of the accepted ones; the parser names the rest.
    """
    if _networkx(graph):
        if agents is not None:
            raise SpecError("graph.agents", "expected no agents= with a networkx graph: its nodes are the agents")
        nodes = list(graph.nodes)
        directed = bool(graph.is_directed())
        edges = []
        for u, v, data in graph.edges(data=True):
            w = data.get(weight, 1.0) if isinstance(data, dict) else 1.0
            edges.append([_plain(u), _plain(v), _plain(w)])
            if not directed:
                edges.append([_plain(v), _plain(u), _plain(w)])
        return {"agents": [_plain(n) for n in nodes], "edges": edges}
    try:
        import scipy.sparse as sp

        sparse = sp.issparse(graph)
    except ImportError:  # pragma: no cover - scipy is a core dependency
        sparse = False
    if sparse or (isinstance(graph, np.ndarray) and graph.ndim == 2):
        if sparse:
            if graph.shape[0] != graph.shape[1]:
                raise SpecError("graph.adjacency", f"expected a square N x N adjacency, found "
                                                   f"{graph.shape[0]} x {graph.shape[1]}")
            return _sparse_section(graph, agents)
        section = {"adjacency": graph.tolist()}
        if agents is not None:
            section["agents"] = _plain(agents)
        return section
    if isinstance(graph, (list, tuple)):
        edges = []
        for k, e in enumerate(graph):
            if not isinstance(e, (list, tuple, np.ndarray)) or len(e) not in (2, 3):
                raise SpecError(f"graph.edges[{k}]", f"expected an edge (from, to) or (from, to, weight), found "
                                                     f"{describe(_plain(e))}")
            edges.append(list(map(_plain, e)))
        if agents is None:
            ends = [x for e in edges if isinstance(e, list) for x in e[:2]]
            numbered = ends and all(isinstance(x, numbers.Integral) and not isinstance(x, bool) for x in ends)
            agents = max(ends) if numbered else sorted({str(x) for x in ends})
        return {"agents": _plain(agents), "edges": edges}
    raise SpecError("graph", "expected an edge list [(from, to[, weight]), ...], an N x N adjacency (numpy or "
                             f"scipy.sparse) or a networkx Graph/DiGraph, found {describe(graph)}")


def _sparse_section(graph: Any, agents: Any) -> dict:
    """A scipy.sparse adjacency as edges, its entries judged as the dense form's are (and
    named by their place in the matrix, ``graph.adjacency[i][j]``), and ``agents`` (a count
    or a list or tuple of names) held to the matrix's size as the dense form's is."""
    coo = graph.tocoo()
    data = np.asarray(coo.data)
    if np.iscomplexobj(data) or data.dtype == bool or not np.issubdtype(data.dtype, np.number):
        raise SpecError("graph.adjacency", f"expected real weights, found entries of type {data.dtype}")
    data = data.astype(float)
    N = int(graph.shape[0])
    for i, j, w in zip(coo.row.tolist(), coo.col.tolist(), data.tolist()):
        if not np.isfinite(w) or w < 0:
            raise SpecError(f"graph.adjacency[{i}][{j}]", f"expected a weight >= 0, found {w!r}")
        if i == j and w != 0:
            raise SpecError(f"graph.adjacency[{i}]", f"self-loop: the diagonal entry of row {i} is {w!r}, expected 0")
    names = _plain(agents) if agents is not None else None
    if isinstance(names, tuple):
        names = list(names)
    listed = isinstance(names, list)
    count = None  # anything but a count or names: the parser says what it expected
    if listed:
        count = len(names)
    elif isinstance(names, numbers.Integral) and not isinstance(names, bool):
        count = int(names)
    if count is not None and count != N:
        if count < 2:  # refused by the parser with its own message, before any edge is read
            return {"agents": names, "edges": []}
        raise agents_mismatch(count, "a list of names" if listed else "a count", (N, N))
    if listed:
        end = names.__getitem__
    else:
        end = lambda k: k + 1  # noqa: E731 - agents 1..N
    edges = [[end(j), end(i), w] for i, j, w in zip(coo.row.tolist(), coo.col.tolist(), data.tolist()) if w != 0]
    return {"agents": names if names is not None else N, "edges": edges}


def from_matrices(A: Any, B: Any, S: Any, F: Any = None, D: Any = None, *, graph: Any, mode: Any,
                  agents: Any = None, weight: str = "weight", name: str = "spec", description: str | None = None,
                  states: Any = None, inputs: Any = None, simulation: dict | None = None, **design: Any):
    """A :class:`~cdr_design.spec.model.Spec` from arrays, a graph and design keys.

    Parameters
    ----------
    A : array_like (n, n) or control.StateSpace
        The agent's state matrix, or its continuous-time model (then ``B`` is None).
    B : array_like (n, m) or None
    S : array_like (s, s)
        The exosystem (disturbance generator).
    F, D : array_like, optional
        The matched disturbance ``D = B F`` (m x s), or ``D`` (n x s); one at least.
    graph : edge list, adjacency (numpy or scipy.sparse), or networkx Graph/DiGraph
        See the module docstring; ``agents`` and ``weight`` as there.
    mode : str or Mode
        ``"leaderless"``, ``"adaptive"`` or ``"leader-follower"``.
    name, description, states, inputs : optional
        As in a spec file.
    simulation : dict, optional
        The spec's ``simulation`` section (horizon, seed, x0, w0, tolerance, samples).
    **design
        Any key of the spec's ``design`` section: ``leader``, ``K``, ``c``, ``c0``,
        ``recipe``, ``coupling``, ``decay_rate``, ``gain_bound``, ``observer``, ``string_gain``, ``settle``.

    Returns
    -------
    Spec

    Raises
    ------
    SpecError
        Naming the field as the spec loader does (``system.A``, ``graph.edges[2]``,
        ``design.c``); an unknown design keyword is ``design.<name>``.
    """
    if _is_model(A):
        if B is not None:
            raise SpecError("system.B", "expected B = None with a control.StateSpace in place of A (A and B "
                                        f"are the model's), found {describe(_plain(B))}")
        A, B = statespace_matrices(A, F=F, D=D)
    unknown = [k for k in design if k not in _DESIGN_KEYS]
    if unknown:
        raise SpecError(f"design.{unknown[0]}", f"unknown design key {unknown[0]!r}; expected one of "
                                                f"{', '.join(_DESIGN_KEYS)}")
    system = {"A": _plain(A), "B": _plain(B), "S": _plain(S)}
    for key, value in (("F", F), ("D", D), ("states", states), ("inputs", inputs)):
        if value is not None:
            system[key] = _plain(value)
    doc: dict[str, Any] = {"name": name, "system": system, "graph": graph_section(graph, agents=agents, weight=weight),
                           "design": {"mode": _plain(mode)} | {k: _plain(v) for k, v in design.items()}}
    if description is not None:
        doc["description"] = description
    if simulation is not None:
        if not isinstance(simulation, dict):
            raise SpecError("simulation", "expected a mapping of horizon, seed, x0, w0, tolerance, samples, found "
                                          f"{describe(_plain(simulation))}")
        doc["simulation"] = {k: _plain(v) for k, v in simulation.items()}
    return parse_spec(doc, source="Spec.from_matrices")
