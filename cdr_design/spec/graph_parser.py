"""The spec's ``graph`` section read into a :class:`~cdr_design.spec.model.Graph`: the agents,
and the edges as a list, as parallel lists or as an adjacency matrix.

Agents are named by strings; ``agents: 5`` names them ``"1"`` ... ``"5"``.  An edge ``[from,
to]`` (or ``[from, to, weight]``) means that agent ``to`` receives the relative state of agent
``from``: ``a[to, from] = weight``.  An ``adjacency`` matrix uses the paper's convention
``a_ij > 0`` when agent ``i`` receives agent ``j``; with an adjacency, ``agents`` may be left
out (the agents are then ``"1"`` ... ``"N"``), and a given count or list of names must match
the matrix.  Edges are stored sorted by (receiver, sender).  Well-formed edges are read
column-wise with numpy (10^5 edges in milliseconds); the first bad edge is named by the
per-edge checks, so the messages are the same either way.
"""

from __future__ import annotations

import numbers
from itertools import repeat
from operator import itemgetter
from typing import Any, Callable

import numpy as np

from cdr_design.errors import SpecError
from cdr_design.spec.fields import MAX_INTEGER, WEIGHT_RANGE, agents_phrase, describe, integer, matrix, section, weight
from cdr_design.spec.model import Graph
from cdr_design.spec.table import keys, required

__all__ = ["parse_graph", "agent_lookup", "agents_mismatch", "Lookup", "Limit"]

_GRAPH, _COMPACT = keys("graph"), keys("graph.edges")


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
            f"found {describe(value)}",
        )
    if len(value) < 2:
        raise SpecError(where, f"expected at least 2 agent names, found {len(value)}")
    if set(map(type, value)) <= {str, int}:  # the common case, at C speed
        names = tuple(map(str, value))
        distinct = set(names)
        if len(distinct) == len(names) and "" not in distinct:
            return names
    names: list[str] = []
    seen: dict[str, int] = {}
    for k, raw in enumerate(value):
        ok = isinstance(raw, str) or (
            isinstance(raw, numbers.Integral) and not isinstance(raw, (bool, np.bool_))
        )
        if not ok or raw == "":
            raise SpecError(
                f"{where}[{k}]",
                f"expected an agent name (a string or an integer), found {describe(raw)}",
            )
        name = str(raw)
        if name in seen:
            raise SpecError(
                f"{where}[{k}]", f"duplicate agent name '{name}' (also {where}[{seen[name]}])"
            )
        seen[name] = k
        names.append(name)
    return tuple(names)


Lookup = Callable[[Any, str, str], int]


def agent_lookup(index: dict[str, int], agents: tuple[str, ...]) -> Lookup:
    def lookup(raw: Any, where: str, role: str) -> int:
        if isinstance(raw, str) or (
            isinstance(raw, numbers.Integral) and not isinstance(raw, (bool, np.bool_))
        ):
            k = index.get(str(raw))
            if k is not None:
                return k
            raise SpecError(where, f"unknown agent '{raw}'{role}; {agents_phrase(agents)}")
        raise SpecError(where, f"expected an agent name{role}, found {describe(raw)}")

    return lookup


def _indices(raw: list, index: dict[str, int], numbered: bool) -> np.ndarray | None:
    """The index of each agent named in ``raw``, -1 where no agent has that name; None
    when ``raw`` holds anything but strings and ints (the per-edge path then says what).
    ``numbered``: the agents are ``"1"`` ... ``"N"`` (then int names are read by numpy)."""
    kinds = set(map(type, raw))
    if not kinds <= {str, int}:
        return None
    if numbered and kinds == {int}:
        try:
            names = np.array(raw, dtype=np.int64)
        except OverflowError:
            return None
        return np.where((names >= 1) & (names <= len(index)), names - 1, -1)
    keys = raw if kinds == {str} else map(str, raw)
    return np.fromiter(map(index.get, keys, repeat(-1)), dtype=np.int64, count=len(raw))


def _weights(raw: list) -> np.ndarray | None:
    """``raw`` as float64 when it holds only ints and floats that fit, else None."""
    if not set(map(type, raw)) <= {int, float}:
        return None
    try:
        return np.array(raw, dtype=np.float64)
    except OverflowError:
        return None


class _EdgeForm:
    """How one form of ``graph.edges`` names an edge and its parts in messages."""

    def __init__(self, compact: bool):
        self.compact = compact

    def part(self, k: int, key: str) -> str:
        return f"graph.edges.{key}[{k}]" if self.compact else f"graph.edges[{k}]"

    def edge(self, k: int) -> str:
        return f"edge {k} of graph.edges (from[{k}], to[{k}])" if self.compact else f"graph.edges[{k}]"


#: An edge written without a weight (weight 1); a weight written as null is refused.
_UNWEIGHTED = object()


def _check_edge(k: int, sender: Any, receiver: Any, w: Any, form: _EdgeForm,
                agents: tuple[str, ...], lookup: Lookup) -> tuple[int, int, float]:
    """Edge ``k`` checked one field at a time, in the order the messages promise
    (sender, receiver, self-loop, weight); ``w`` :data:`_UNWEIGHTED` means weight 1."""
    j = lookup(sender, form.part(k, "from"), " (from)")
    i = lookup(receiver, form.part(k, "to"), " (to)")
    if i == j:
        raise SpecError(
            form.part(k, "to"),
            f"self-loop: agent '{agents[i]}' cannot receive its own state; remove this edge",
        )
    return j, i, 1.0 if w is _UNWEIGHTED else weight(w, form.part(k, "weight"))


def _first_bad(senders: np.ndarray, receivers: np.ndarray, weights: np.ndarray) -> int | None:
    """The first edge the per-edge checks would refuse (unknown agent, self-loop, a weight
    outside WEIGHT_RANGE or not finite), or None."""
    lo, hi = WEIGHT_RANGE
    bad = (senders < 0) | (receivers < 0) | (senders == receivers) | ~((weights >= lo) & (weights <= hi))
    hits = np.flatnonzero(bad)
    return int(hits[0]) if hits.size else None


def _list_edges(value: list | tuple, index: dict[str, int], numbered: bool
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Edges ``[from, to]`` / ``[from, to, weight]`` read column-wise; None when a row is
    not a 2- or 3-list of names (and a number), or some name or weight is of another type."""
    if not set(map(type, value)) <= {list, tuple} or not set(map(len, value)) <= {2, 3}:
        return None
    senders = _indices(list(map(itemgetter(0), value)), index, numbered)
    receivers = _indices(list(map(itemgetter(1), value)), index, numbered)
    if senders is None or receivers is None:
        return None
    weights = np.ones(len(value), dtype=np.float64)
    weighted = [k for k, edge in enumerate(value) if len(edge) == 3]
    if weighted:
        given = _weights([value[k][2] for k in weighted])
        if given is None:
            return None
        weights[weighted] = given
    return senders, receivers, weights


def _compact_edges(value: dict, index: dict[str, int], agents: tuple[str, ...], numbered: bool,
                   lookup: Lookup) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``graph.edges`` as parallel lists ``from``, ``to`` and (optional) ``weight``."""
    sec = section(value, "graph.edges", _COMPACT, required("graph.edges"))
    froms = sec["from"]
    if not isinstance(froms, (list, tuple)):
        raise SpecError("graph.edges.from",
                        f"expected a list of agent names (the sender of each edge), found {describe(froms)}")
    E = len(froms)
    columns = {"from": froms}
    for key, what in (("to", "the receiver of each edge"), ("weight", "the weight of each edge")):
        raw = sec.get(key)
        if raw is None:
            continue
        if not isinstance(raw, (list, tuple)):
            raise SpecError(f"graph.edges.{key}", f"expected a list ({what}), found {describe(raw)}")
        if len(raw) != E:
            raise SpecError(f"graph.edges.{key}",
                            f"expected {E} entries (one per edge, as in graph.edges.from), found {len(raw)}")
        columns[key] = raw
    tos, ws = columns["to"], columns.get("weight")
    senders, receivers = _indices(list(froms), index, numbered), _indices(list(tos), index, numbered)
    weights = np.ones(E, dtype=np.float64) if ws is None else _weights(list(ws))
    if senders is None or receivers is None or weights is None:
        return _per_edge(E, lambda k: (froms[k], tos[k], _UNWEIGHTED if ws is None else ws[k]),
                         _EdgeForm(compact=True), agents, lookup)
    _refuse_first_bad(senders, receivers, weights, lambda k: (froms[k], tos[k], _UNWEIGHTED if ws is None else ws[k]),
                      _EdgeForm(compact=True), agents, lookup)
    return senders, receivers, weights


def _per_edge(E: int, edge: Callable[[int], tuple], form: _EdgeForm, agents: tuple[str, ...],
              lookup: Lookup) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every edge checked one at a time (the slow path: names or weights of other types)."""
    senders = np.empty(E, dtype=np.int64)
    receivers = np.empty(E, dtype=np.int64)
    weights = np.ones(E, dtype=np.float64)
    for k in range(E):
        senders[k], receivers[k], weights[k] = _check_edge(k, *edge(k), form, agents, lookup)
    return senders, receivers, weights


def _refuse_first_bad(senders: np.ndarray, receivers: np.ndarray, weights: np.ndarray,
                      edge: Callable[[int], tuple], form: _EdgeForm, agents: tuple[str, ...],
                      lookup: Lookup) -> None:
    """Raise the per-edge message of the first edge the column-wise check flags, if any."""
    bad = _first_bad(senders, receivers, weights)
    if bad is not None:
        _check_edge(bad, *edge(bad), form, agents, lookup)
        raise AssertionError(f"edge {bad}: the column-wise and the per-edge checks disagree")  # pragma: no cover


def _parse_edges(value: Any, agents: tuple[str, ...], lookup: Lookup,
                 index: dict[str, int] | None = None, numbered: bool = False) -> tuple[np.ndarray, ...]:
    """``graph.edges`` as (senders, receivers, weights) sorted by (receiver, sender).

    Column-wise with numpy when every edge is well-formed (``index``: name -> position;
    ``numbered``: the agents are 1..N); otherwise, and to name the first bad edge, one
    edge at a time, so the messages are the same either way.
    """
    if index is None:
        index = {name: k for k, name in enumerate(agents)}
    if isinstance(value, dict):
        senders, receivers, weights = _compact_edges(value, index, agents, numbered, lookup)
        form = _EdgeForm(compact=True)
    else:
        if not isinstance(value, (list, tuple)):
            raise SpecError(
                "graph.edges",
                f"expected a list of [from, to] or [from, to, weight] (or a mapping of lists "
                f"from, to, weight), found {describe(value)}",
            )
        form = _EdgeForm(compact=False)

        def edge(k: int) -> tuple:
            raw = value[k]
            if not isinstance(raw, (list, tuple)) or len(raw) not in (2, 3):
                raise SpecError(f"graph.edges[{k}]",
                                f"expected [from, to] or [from, to, weight], found {describe(raw)}")
            return raw[0], raw[1], raw[2] if len(raw) == 3 else _UNWEIGHTED

        columns = _list_edges(value, index, numbered)
        if columns is None:
            senders, receivers, weights = _per_edge(len(value), edge, form, agents, lookup)
        else:
            senders, receivers, weights = columns
            _refuse_first_bad(senders, receivers, weights, edge, form, agents, lookup)
    order = np.lexsort((senders, receivers))
    senders, receivers, weights = senders[order], receivers[order], weights[order]
    dup = np.flatnonzero((receivers[1:] == receivers[:-1]) & (senders[1:] == senders[:-1]))
    if dup.size:
        p = int(dup[0])
        first, again = sorted((int(order[p]), int(order[p + 1])))
        raise SpecError(
            form.part(again, "to") if form.compact else f"graph.edges[{again}]",
            f"duplicate edge [{agents[senders[p]]}, {agents[receivers[p]]}], already given as "
            f"{form.edge(first)}; give each edge once (use a weight for a stronger link)",
        )
    return senders, receivers, weights


def agents_mismatch(count: int, agents_field: str | None, shape: tuple[int, int]) -> SpecError:
    """The error for ``graph.agents`` giving ``count`` agents (``agents_field``: "a count" or
    "a list of names") where the adjacency is ``shape``; the dense and the sparse form's."""
    rows, cols = shape
    return SpecError(
        "graph.adjacency",
        f"graph.agents gives {count} agents ({agents_field}), so expected a {count} x {count} matrix "
        f"(one row and column per agent), found {rows} x {cols}; give {rows} agents or leave "
        f"graph.agents out (then the agents are 1..{rows})",
    )


def _parse_adjacency(value: Any, agents: tuple[str, ...] | None,
                     agents_field: str | None) -> tuple[tuple[str, ...], tuple[np.ndarray, ...]]:
    """The adjacency's edges, and the agents: as given, or ``1..N`` from the matrix's size.

    ``agents_field`` says how the agents were given ("a count" / "a list of names"),
    for the message when their number differs from the matrix's.
    """
    adj = matrix(value, "graph.adjacency", "an N x N")
    if adj.shape[0] != adj.shape[1]:
        raise SpecError(
            "graph.adjacency",
            f"expected a square N x N matrix (one row and column per agent), "
            f"found {adj.shape[0]} x {adj.shape[1]}",
        )
    if agents is None:
        if adj.shape[0] < 2:
            raise SpecError("graph.adjacency",
                            f"expected at least 2 agents (a 2 x 2 matrix or larger), found "
                            f"{adj.shape[0]} x {adj.shape[1]}")
        agents = tuple(str(k) for k in range(1, adj.shape[0] + 1))
    N = len(agents)
    if adj.shape != (N, N):
        raise agents_mismatch(N, agents_field, adj.shape)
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
            weight(float(adj[i, j]), f"graph.adjacency[{i}][{j}]")
    return agents, (senders.astype(np.int64), receivers.astype(np.int64), adj[receivers, senders])


#: Called with (N, E) before anything proportional to N is allocated (the memory check).
Limit = Callable[[int, int], None]


def _agent_count(value: Any) -> int | None:
    """The number of agents ``graph.agents`` asks for, if it is well-formed enough to say."""
    if isinstance(value, numbers.Integral) and not isinstance(value, (bool, np.bool_)):
        if value > MAX_INTEGER:
            integer(value, "graph.agents", 2)  # refused, naming the limit
        return int(value)
    if isinstance(value, (list, tuple)):
        return len(value)
    return None


def _edge_count(edges: Any) -> int:
    """How many edges ``graph.edges`` gives, if it is well-formed enough to say (for the
    memory check): a list's length, or the length of a compact form's ``from``."""
    if isinstance(edges, (list, tuple)):
        return len(edges)
    if isinstance(edges, dict) and isinstance(edges.get("from"), (list, tuple)):
        return len(edges["from"])
    return 0


def _numbered(N: int) -> tuple[str, ...]:
    return tuple(map(str, range(1, N + 1)))


def parse_graph(sec: Any, limit: Limit) -> Graph:
    sec = section(sec, "graph", _GRAPH, required("graph"))
    raw_agents = sec.get("agents")
    edges, adjacency = sec.get("edges"), sec.get("adjacency")
    if edges is not None and adjacency is not None:
        raise SpecError("graph", "give either edges or adjacency, not both")
    if raw_agents is None and adjacency is None:
        problem = "is required, found null" if "agents" in sec else "required key missing"
        raise SpecError("graph.agents", f"{problem}: give a number of agents or a list of names "
                                        "(it may be left out only when graph.adjacency is given)")
    count = _agent_count(raw_agents)
    if count is None and isinstance(adjacency, (list, tuple)):
        count = len(adjacency)
    if count is not None and count >= 2:  # before the names (or anything of size N) are made
        limit(count, _edge_count(edges))
    agents = _agent_names(raw_agents) if raw_agents is not None else None
    index = None
    if adjacency is not None:
        how = "a list of names" if isinstance(raw_agents, (list, tuple)) else "a count"
        agents, (senders, receivers, weights) = _parse_adjacency(adjacency, agents, how)
        limit(len(agents), int(weights.size))
    elif edges is not None:
        index = {name: k for k, name in enumerate(agents)}
        numbered = not isinstance(raw_agents, (list, tuple)) or agents == _numbered(len(agents))
        senders, receivers, weights = _parse_edges(edges, agents, agent_lookup(index, agents),
                                                   index, numbered)
    else:
        raise SpecError(
            "graph.edges",
            "required key missing: give edges (a list of [from, to] or [from, to, weight]) "
            "or adjacency (an N x N matrix)",
        )
    graph = Graph(agents=agents, senders=senders, receivers=receivers, weights=weights)
    if index is not None:  # Graph._index (a cached_property) is this dict: build it once
        graph.__dict__["_index"] = index
    return graph


