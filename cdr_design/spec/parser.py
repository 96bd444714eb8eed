"""Parse a spec document (as loaded from YAML) into the frozen data model.

:func:`parse_spec` checks every field and raises :class:`~cdr_design.errors.SpecError`
naming the dotted field path (for example ``system.B``, ``graph.edges[2]``,
``design.c``) and what was expected.

Conventions
-----------
* For every *optional* key, ``null`` means the same as leaving the key out.
* Agents are named by strings; ``agents: 5`` names them ``"1"`` ... ``"5"``.
  An edge ``[from, to]`` (or ``[from, to, weight]``) means that agent ``to``
  receives the relative state of agent ``from``: ``a[to, from] = weight``.  An
  ``adjacency`` matrix uses the paper's convention ``a_ij > 0`` when agent ``i``
  receives agent ``j``; with an adjacency, ``agents`` may be left out (the agents
  are then ``"1"`` ... ``"N"`` from the matrix's size), and a given count or list
  of names must match the matrix.  Edges are stored sorted by (receiver, sender).
* Before anything proportional to the number of agents is allocated, the memory
  the design and the spec's own simulation settings would need is checked against
  the machine's (:mod:`cdr_design.spec.limits`).
"""

from __future__ import annotations

import numbers
import os
from itertools import repeat
from operator import itemgetter
from typing import Any, Callable

import numpy as np

from cdr_design.errors import SpecError
from cdr_design.spec.fields import (GAIN_BOUND_RANGE, MAX_DECAY_RATE, MAX_INTEGER, MAX_GAIN, WEIGHT_RANGE, agents_phrase, at_most, did_you_mean, horizon as horizon_field, choice, cols, column_hint, describe, fmt, integer, labels, matrix, positive, real, row_hint, rows, section, square, string, weight)
from cdr_design.spec.model import (K_CHOICES, CChoice, Coupling, DesignSpec, KChoice, Graph, Mode, ObserverRoute, Recipe,
                                   SimulationSpec, Spec, System)
from cdr_design.spec.limits import check_memory
from cdr_design.spec.table import default, keys, required
from cdr_design.spec.yamlio import load_yaml_file
from cdr_design.rules import MATCHED_RTOL, matched_residual

# ----------------------------------------------------------------------- parts

#: Each section's keys and required keys, in the table's order (which the messages list).
_TOP, _SYSTEM, _GRAPH, _COMPACT, _DESIGN, _SIMULATION = (
    keys(s) for s in ("", "system", "graph", "graph.edges", "design", "simulation"))

#: The spec format's keys: the top-level ones, and each section's (a study's dotted paths
#: are checked against these: cdr_design.sweep.study).
TOP_KEYS: tuple[str, ...] = _TOP
SECTION_KEYS: dict[str, tuple[str, ...]] = {"system": _SYSTEM, "graph": _GRAPH, "design": _DESIGN,
                                            "simulation": _SIMULATION}

_DEFAULT_HORIZON, _DEFAULT_SEED, _DEFAULT_TOLERANCE, _DEFAULT_SAMPLES, _DEFAULT_C0 = (
    default(p) for p in ("simulation.horizon", "simulation.seed", "simulation.tolerance", "simulation.samples",
                         "design.c0"))


def _parse_system(sec: Any) -> System:
    sec = section(sec, "system", _SYSTEM, required("system"))
    A = matrix(sec["A"], "system.A", "an n x n")
    square(A, "system.A", "n x n")
    n = A.shape[0]
    B = matrix(sec["B"], "system.B", "an n x m", column_hint("for a single input", "an n x m"))
    rows(B, "system.B", n, f"to match A ({n} x {n})")
    m = B.shape[1]
    S = matrix(sec["S"], "system.S", "an s x s")
    square(S, "system.S", "s x s")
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
        F = matrix(F_raw, "system.F", "an m x s", row_hint("for a single input", "an m x s"))
        rows(F, "system.F", m, f"to match the columns of B ({n} x {m})")
        cols(F, "system.F", s, f"to match S ({s} x {s})")
    if D_raw is not None:
        hint = column_hint("for a single exosystem state", "an n x s")
        D = matrix(D_raw, "system.D", "an n x s", hint)
        rows(D, "system.D", n, f"to match A ({n} x {n})")
        cols(D, "system.D", s, f"to match S ({s} x {s})")
    if F is not None and D is not None:
        matched = matched_residual(B, F, D)
        if not matched.holds:
            raise SpecError(
                "system.D",
                f"does not equal B F: ||D - B F||_F / max(||D||_F, ||B||_F ||F||_F) = "
                f"{matched.value:.3g}, more than {MATCHED_RTOL:g}; give only F (then D = B F), "
                "only D, or make them agree",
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
        states=labels(sec.get("states"), "system.states", n, "state"),
        inputs=labels(sec.get("inputs"), "system.inputs", m, "input"),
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


_Lookup = Callable[[Any, str, str], int]


def _agent_lookup(index: dict[str, int], agents: tuple[str, ...]) -> _Lookup:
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
                agents: tuple[str, ...], lookup: _Lookup) -> tuple[int, int, float]:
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
                   lookup: _Lookup) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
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
              lookup: _Lookup) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every edge checked one at a time (the slow path: names or weights of other types)."""
    senders = np.empty(E, dtype=np.int64)
    receivers = np.empty(E, dtype=np.int64)
    weights = np.ones(E, dtype=np.float64)
    for k in range(E):
        senders[k], receivers[k], weights[k] = _check_edge(k, *edge(k), form, agents, lookup)
    return senders, receivers, weights


def _refuse_first_bad(senders: np.ndarray, receivers: np.ndarray, weights: np.ndarray,
                      edge: Callable[[int], tuple], form: _EdgeForm, agents: tuple[str, ...],
                      lookup: _Lookup) -> None:
    """Raise the per-edge message of the first edge the column-wise check flags, if any."""
    bad = _first_bad(senders, receivers, weights)
    if bad is not None:
        _check_edge(bad, *edge(bad), form, agents, lookup)
        raise AssertionError(f"edge {bad}: the column-wise and the per-edge checks disagree")  # pragma: no cover


def _parse_edges(value: Any, agents: tuple[str, ...], lookup: _Lookup,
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
_Limit = Callable[[int, int], None]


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


def _parse_graph(sec: Any, limit: _Limit) -> Graph:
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
        senders, receivers, weights = _parse_edges(edges, agents, _agent_lookup(index, agents),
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


def _parse_design(sec: Any, system: System, graph: Graph) -> DesignSpec:
    sec = section(sec, "design", _DESIGN, required("design"))
    mode = choice(sec["mode"], "design.mode", Mode)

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

    K: KChoice | np.ndarray = default("design.K")
    raw_K = sec.get("K")
    bad_K = (f"expected one of {', '.join(K_CHOICES)} or an m x n matrix, found {describe(raw_K)}"
             f"{did_you_mean(raw_K, K_CHOICES)}")
    if isinstance(raw_K, str):
        if raw_K not in K_CHOICES:
            raise SpecError("design.K", bad_K)
        K = KChoice(raw_K)
    elif raw_K is not None:
        if not isinstance(raw_K, (list, tuple, np.ndarray)):
            raise SpecError("design.K", bad_K)
        n, m = system.n, system.m
        K = matrix(raw_K, "design.K", "an m x n", row_hint("for a single input", "an m x n"))
        rows(K, "design.K", m, f"(one per input: K is m x n = {m} x {n})")
        cols(K, "design.K", n, f"(one per state: K is m x n = {m} x {n})")

    fixed = ", ".join(m.value for m in Mode if m is not Mode.ADAPTIVE)

    def fixed_gain_only(key: str, why: str) -> Any:
        value = sec.get(key)
        if value is not None and mode is Mode.ADAPTIVE:
            raise SpecError(f"design.{key}", f"not allowed in adaptive mode: {why}")
        return value

    coupling = default("design.coupling")
    raw_coupling = fixed_gain_only("coupling", "there is no fixed c to certify (the coupling gains "
                                   f"adapt); it is read in {fixed} mode")
    if raw_coupling is not None:
        coupling = choice(raw_coupling, "design.coupling", Coupling, "the route that certifies c")

    c = fixed_gain_only("c", "the coupling gains adapt on their own; c0 is the adaptive-mode knob")
    words = ", ".join(w.value for w in CChoice)
    if isinstance(c, str):
        if c not in {w.value for w in CChoice}:
            raise SpecError("design.c", f"expected a coupling gain > 0 or {words}, found {describe(c)}"
                                        f"{did_you_mean(c, [w.value for w in CChoice])}")
        c = CChoice(c)
    if c is CChoice.AUTO:
        c = None  # the default; normalised as an omitted key
    elif isinstance(c, CChoice):
        if coupling in (Coupling.LEMMA3, Coupling.SPECTRAL):
            raise SpecError(
                "design.c",
                f"'fastest' searches c for the best certified decay rate, which only the exact route "
                f"certifies at each c; design.coupling {coupling.value} certifies a lower bound on c, "
                "not a rate at each c. Use design.coupling auto or exact, or give c as a number")
    elif c is not None:
        c = at_most(positive(c, "design.c", f"a coupling gain > 0 or {words}"), "design.c",
                    "a coupling gain", MAX_GAIN)

    decay_rate = fixed_gain_only("decay_rate", "Theorem 5 certifies convergence, not a rate; "
                                 f"it is read in {fixed} mode")
    if decay_rate is not None:
        decay_rate = real(decay_rate, "design.decay_rate", "a decay rate beta >= 0 (1/s)")
        if decay_rate < 0:
            raise SpecError("design.decay_rate",
                            f"expected a decay rate beta >= 0 (1/s), found {fmt(decay_rate)}")
        decay_rate = at_most(decay_rate, "design.decay_rate", "a decay rate", MAX_DECAY_RATE)

    gain_bound = sec.get("gain_bound")
    if gain_bound is not None:
        lo, hi = GAIN_BOUND_RANGE
        gain_bound = positive(gain_bound, "design.gain_bound", "a bound g > 0 on ||G||_2")
        if not lo <= gain_bound <= hi:
            raise SpecError("design.gain_bound",
                            f"expected a bound on ||G||_2 between {lo:g} and {hi:g}, found {gain_bound:g}")

    # c0 is read in adaptive mode only, but accepted (and validated) in every mode:
    # the spec contract's own example carries it in a leader-follower spec.
    c0 = sec.get("c0")
    if c0 is not None:
        c0 = at_most(positive(c0, "design.c0", "a number > 0"), "design.c0", "an initial gain",
                      MAX_GAIN)
    elif mode is Mode.ADAPTIVE:
        c0 = _DEFAULT_C0

    recipe = default("design.recipe")
    raw_recipe = only("recipe", Mode.LEADER_FOLLOWER)
    if raw_recipe is not None:
        recipe = choice(raw_recipe, "design.recipe", Recipe)

    observer = default("design.observer")
    raw_observer = sec.get("observer")
    if raw_observer is not None:
        observer = choice(raw_observer, "design.observer", ObserverRoute, "how the observer's Q of LMI (4) is found")
    if observer is ObserverRoute.RICCATI and gain_bound is not None:
        raise SpecError("design.observer",
                        "'riccati' cannot honour design.gain_bound: the bound ||G||_2 <= g is certified by the "
                        "LMI's constraint Q >= I / g (docs/maths.md, M15), which the Riccati solution does not "
                        "impose. Use design.observer lmi or auto with a gain_bound, or drop the gain_bound")

    return DesignSpec(mode=mode, leader=leader, K=K, c=c, c0=c0, recipe=recipe, coupling=coupling,
                      decay_rate=decay_rate, gain_bound=gain_bound, observer=observer)


def _peek_samples(sec: Any) -> tuple[int, bool]:
    """``simulation.samples`` if given as a valid integer, for the memory check
    (which runs before the simulation section is parsed; a bad value is reported then)."""
    raw = sec.get("samples") if isinstance(sec, dict) else None
    if isinstance(raw, numbers.Integral) and not isinstance(raw, (bool, np.bool_)) and raw >= 2:
        return integer(raw, "simulation.samples", 2), True
    return _DEFAULT_SAMPLES, False


def initial_states(value: Any, where: str, system: System, N: int) -> np.ndarray:
    """``x0`` (N x n) or ``w0`` (N x s, when ``where`` ends in ``w0``): one row per agent."""
    disturbance = where.endswith("w0")
    arr = matrix(value, where, "an N x s" if disturbance else "an N x n")
    rows(arr, where, N, "(one per agent)")
    cols(arr, where, system.s if disturbance else system.n,
         "(one per exosystem state)" if disturbance else "(one per state)")
    return arr


def _parse_simulation(sec: Any, system: System, graph: Graph) -> SimulationSpec:
    if sec is None:
        return SimulationSpec()
    sec = section(sec, "simulation", _SIMULATION, required("simulation"))
    get = sec.get
    horizon = _DEFAULT_HORIZON if get("horizon") is None else horizon_field(get("horizon"), "simulation.horizon")
    seed = _DEFAULT_SEED if get("seed") is None else integer(get("seed"), "simulation.seed", 0)
    samples = _DEFAULT_SAMPLES if get("samples") is None else integer(
        get("samples"), "simulation.samples", 2
    )
    tolerance = _DEFAULT_TOLERANCE
    if get("tolerance") is not None:
        tolerance = real(get("tolerance"), "simulation.tolerance", "a number in (0, 1)")
        if not 0 < tolerance < 1:
            raise SpecError(
                "simulation.tolerance", f"expected a number in (0, 1), found {fmt(tolerance)}"
            )
    x0 = None if get("x0") is None else initial_states(get("x0"), "simulation.x0", system, graph.N)
    w0 = None if get("w0") is None else initial_states(get("w0"), "simulation.w0", system, graph.N)
    return SimulationSpec(
        horizon=horizon, seed=seed, x0=x0, w0=w0, tolerance=tolerance, samples=samples
    )


# ------------------------------------------------------------------------ entry


def parse_spec(doc: object, source: str = "<spec>", *, simulation_memory: bool = True) -> Spec:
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
            source, f"expected a mapping with keys {', '.join(required(''))}, found {describe(doc)}"
        )
    doc = section(doc, "", _TOP, required(""))
    name = string(doc["name"], "name")
    if not name.strip():
        raise SpecError("name", "expected a non-empty string, found ''")
    description = doc.get("description")
    if description is not None:
        description = string(description, "description")
    system = _parse_system(doc["system"])
    samples, samples_given = _peek_samples(doc.get("simulation"))

    def limit(agents: int, edges: int) -> None:
        check_memory(agents, edges, system.n, system.s, samples, samples_given=samples_given,
                     default_samples=_DEFAULT_SAMPLES, simulation=simulation_memory)

    graph = _parse_graph(doc["graph"], limit)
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



def replace_spec(spec: Spec, **sections: Any) -> Spec:
    """A new spec: ``spec`` with sections changed, read again by :func:`parse_spec` (every
    check and message of a YAML file; ``Spec.replace``).

    ``spec.replace(design={"c": 5, "decay_rate": 0.3}, simulation={"horizon": 60})`` merges
    each mapping into its section (a key given as None is removed, as null is in YAML);
    ``name=`` and ``description=`` replace the text; ``system=`` and ``graph=`` merge like
    the others (``graph={"edges": [...]}``; give ``adjacency`` with ``edges=None``).

    Raises
    ------
    SpecError
        An unknown section, or a value the spec format refuses (named ``design.c``...).
    """
    doc = spec.normalised()
    for key, value in sections.items():
        if key not in TOP_KEYS:
            raise SpecError(key, f"unknown section '{key}'; the spec's sections are {', '.join(TOP_KEYS)}")
        if isinstance(value, dict) and isinstance(doc.get(key), dict):
            merged = {**doc[key], **value}
            doc[key] = {k: v for k, v in merged.items() if v is not None}
        else:
            doc[key] = value
    return parse_spec(doc, source=spec.source)
