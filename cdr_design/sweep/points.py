"""A study expanded into points: each a resolved spec document and a key.

The key of a point is a hash of its resolved spec and its measures (:func:`point_key`):
what a rerun compares to reuse a result, and the name of ``--emit-specs DIR/<key>.yaml``.
Two points with the same resolved spec (a random removal that repeats, say) share a key
and are run once.

The network axis (the graph, and the links removed from it) is expanded first, one
graph at a time, so that a graph is generated once for all its removals and spec
values; the points are then listed in the study's order (``vary`` in file order, the
last entry varying fastest, the failures right after their graph).
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
from dataclasses import dataclass
from typing import Any

from cdr_design.errors import SpecError
from cdr_design.spec import Mode
from cdr_design.spec.limits import check_memory
from cdr_design.sweep import graphs
from cdr_design.sweep.study import BASE_FAMILY, FailureKind, Measure, Study, by_value

__all__ = ["Point", "Network", "KEY_FORMAT", "varied_columns", "expand", "resolve", "point_key", "cell_text"]

#: Part of every key: a change to what a point means (not to the code's speed) bumps it,
#: so that a rerun does not reuse results of another meaning.
KEY_FORMAT = "cdr-sweep/1"
#: Hex digits of the SHA-256 kept in a key (64 bits: no collision among 10^9 points is
#: likelier than 3e-2 ... 10^6 points: 3e-8).
KEY_DIGITS = 16


@dataclass(frozen=True)
class Network:
    """One entry of the network axis: a graph (generated or the base's) and a removal."""

    family: str
    N: int
    seed: int | None
    params: tuple[tuple[str, Any], ...]
    removed: tuple                 # links removed (agent numbers 1..N)
    label: str                     # failures.removed
    failure_seed: int | None


@dataclass(frozen=True)
class Point:
    """A point of the study: its position, key, column values, network and spec values."""

    index: int
    key: str
    values: tuple[tuple[str, Any], ...]
    network: Network | None        # None: the base graph as written
    assignments: tuple[tuple[str, Any], ...]


def cell_text(value: Any) -> str:
    """A varied value as its column shows it: text as written, anything else as JSON."""
    return value if isinstance(value, str) else json.dumps(value, default=repr)


def varied_columns(study: Study) -> tuple[str, ...]:
    """The varied columns, in the study's order (see :mod:`cdr_design.sweep.columns`)."""
    out: list[str] = []
    for key in _axes(study):
        if key == "network":
            if study.graph is not None:
                g = study.graph
                out += ["graph.family", "graph.agents"] + [f"graph.{p}" for p in g.listed]
                out += ["graph.seed"] if g.random else []
            if study.failures.kind is not FailureKind.NONE:
                out.append("failures.removed")
                out += ["failures.seed"] if study.failures.kind is FailureKind.RANDOM else []
        else:
            out.append(key)
    return tuple(out)


def _axes(study: Study) -> list[str]:
    """``"network"`` at the place of graph/failures (when either varies), and each path."""
    axes: list[str] = []
    for key in study.order:
        if key in ("graph", "failures"):
            if "network" not in axes and (study.graph is not None
                                          or study.failures.kind is not FailureKind.NONE):
                axes.append("network")
        else:
            axes.append(key)
    return axes


def _base_graph(study: Study) -> tuple[tuple[str, ...], dict[tuple[int, int], float]]:
    """The base spec's agents and its edges as ``{(sender, receiver): weight}`` (1-based)."""
    g = study.base.graph
    edges = {(int(a) + 1, int(b) + 1): float(w)
             for a, b, w in zip(g.senders.tolist(), g.receivers.tolist(), g.weights.tolist())}
    return g.agents, edges


def _graph_edges(study: Study, family: str, N: int, seed: int | None, params) -> tuple:
    """The generated graph; in leader-follower mode without the leader's incoming links
    (the leader, agent 1, receives from no one: Theorem 6), so that a ring, a random graph
    or a small world is a network the leader drives rather than an Assumption 6 failure."""
    g = study.graph
    edges = graphs.generate(family, N, 0 if seed is None else seed, undirected=g.undirected, **dict(params))
    if study.mode is Mode.LEADER_FOLLOWER:
        edges = tuple(e for e in edges if e[1] != 1)
    return edges


def _check_size(study: Study, N: int, params) -> None:
    """Refuse a graph too large for this machine before it is drawn (the spec's memory
    estimate, :mod:`cdr_design.spec.limits`, on a bound of its edges)."""
    g, base = study.graph, study.base
    edges = graphs.edge_bound(g.family, N, undirected=g.undirected, **dict(params))
    sim = base.simulation
    try:
        check_memory(N, edges, base.system.n, base.system.s, sim.samples, samples_given=False,
                     default_samples=sim.samples, simulation=Measure.SIMULATE in study.measures)
    except SpecError as exc:
        raise SpecError("vary.graph.agents", f"{N:,} agents ({g.family}, up to {edges:,} edges): "
                                             f"{exc.message}") from None


def _removals(study: Study, edges, names: tuple[str, ...] | None) -> list[tuple[tuple, str, int | None]]:
    """``(links, label, seed)`` per removal of ``study.failures`` from ``edges``."""
    f = study.failures
    undirected = _undirected(study)
    if f.kind is FailureKind.NONE:
        return [((), "", None)]
    if f.kind is FailureKind.EACH_EDGE:
        # graphs.links, not each_link: the points keep the removed link only (each_link's
        # copies of the remaining edges cost L^2 for L links)
        return [((link,), _label((link,), undirected, names), None)
                for link in graphs.links(edges, undirected)]
    out = []
    for seed in f.seeds:
        r = graphs.random_links(edges, f.count, seed, undirected=undirected)
        out.append((r.links, _label(r.links, undirected, names), seed))
    return out


def _undirected(study: Study) -> bool:
    if study.graph is not None:
        return study.graph.undirected or study.graph.family == "small_world"
    return study.mode is Mode.ADAPTIVE


def _label(links, undirected: bool, names: tuple[str, ...] | None) -> str:
    sep = "-" if undirected else "->"
    name = (lambda k: str(k)) if names is None else (lambda k: names[k - 1])
    return ", ".join(f"{name(a)}{sep}{name(b)}" for a, b in sorted(links))


def _networks(study: Study):
    """Yield ``(Network, edges)`` for each entry of the network axis, in order."""
    g = study.graph
    if g is None:  # the base's graph, with its failures
        names, weighted = _base_graph(study)
        edges = tuple(sorted(weighted))
        for links, label, fseed in _removals(study, edges, names):
            yield Network(BASE_FAMILY, study.base.graph.N, None, (), tuple(links), label, fseed), edges
        return
    for N in g.agents:
        for combo in g.combos:
            _check_size(study, N, combo)
            for seed in (g.seeds if g.random else (None,)):
                edges = _graph_edges(study, g.family, N, seed, combo)
                for links, label, fseed in _removals(study, edges, None):
                    yield Network(g.family, N, seed, combo, tuple(links), label, fseed), edges


def _network_values(study: Study, net: Network) -> list[tuple[str, Any]]:
    out: list[tuple[str, Any]] = []
    g = study.graph
    if g is not None:
        out += [("graph.family", net.family), ("graph.agents", net.N)]
        out += [(f"graph.{p}", cell_text(dict(net.params)[p])) for p in g.listed]
        out += [("graph.seed", net.seed)] if g.random else []
    if study.failures.kind is not FailureKind.NONE:
        out.append(("failures.removed", net.label))
        out += [("failures.seed", net.failure_seed)] if study.failures.kind is FailureKind.RANDOM else []
    return out


def _document(study: Study, net: Network | None, edges, assignments) -> dict:
    """The resolved spec: the base with the network and the dotted values put in."""
    doc = {k: v for k, v in study.base_document.items() if k != "graph"}
    doc = copy.deepcopy(doc)
    if net is None:
        doc["graph"] = copy.deepcopy(study.base_document["graph"])
    elif net.family == BASE_FAMILY:
        names, weighted = _base_graph(study)
        gone = _expand_links(net.removed, _undirected(study))
        doc["graph"] = {"agents": list(names),
                        "edges": [[names[a - 1], names[b - 1], w] for (a, b), w in sorted(weighted.items())
                                  if (a, b) not in gone]}
    else:
        gone = _expand_links(net.removed, _undirected(study))
        doc["graph"] = {"agents": net.N, "edges": [[a, b] for a, b in edges if (a, b) not in gone]}
        if study.mode is Mode.LEADER_FOLLOWER:
            doc["design"]["leader"] = 1
        sim = doc.get("simulation")
        if isinstance(sim, dict):  # sized for the base's N
            sim.pop("x0", None)
            sim.pop("w0", None)
    for path, value in assignments:
        parts = path.split(".")
        if len(parts) == 1:
            doc[path] = copy.deepcopy(value)
        else:
            sec = doc.get(parts[0])
            if not isinstance(sec, dict):
                sec = doc[parts[0]] = {}
            sec[parts[1]] = copy.deepcopy(value)
    return doc


def _expand_links(links, undirected: bool) -> set[tuple[int, int]]:
    out = set(links)
    if undirected:
        out |= {(b, a) for a, b in links}
    return out


def point_key(document: dict, measures) -> str:
    """The hash of a resolved spec and its measures (:data:`KEY_DIGITS` hex digits); numbers
    count by value, not by how they are written."""
    text = json.dumps({"format": KEY_FORMAT, "measures": [m.value for m in measures],
                       "spec": by_value(document)},
                      sort_keys=True, separators=(",", ":"), default=repr)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:KEY_DIGITS]


#: Most points one study may have: each costs a design (a tenth of a second and up), and
#: the client holds each point's key; a study beyond it is a typo or a job for several.
MAX_POINTS = 1_000_000


def _count_bound(study: Study) -> int:
    """An upper bound on the points, known before any graph is drawn."""
    paths = math.prod(len(p.values) for p in study.paths)
    f, g = study.failures, study.graph
    if g is None:
        links = study.base.graph.E
        graphs_ = [links]
    else:
        graphs_ = [graphs.edge_bound(g.family, N, undirected=g.undirected, **dict(combo))
                   for N in g.agents for combo in g.combos] * len(g.seeds if g.random else (None,))
    if f.kind is FailureKind.EACH_EDGE:
        nets = sum(graphs_)
    elif f.kind is FailureKind.RANDOM:
        nets = len(graphs_) * len(f.seeds)
    else:
        nets = len(graphs_)
    return nets * paths


def expand(study: Study) -> tuple[Point, ...]:
    """Every point of the study, in order.

    Raises
    ------
    SpecError
        A parameter that depends on N (``vary.graph.k`` >= N), more links to remove
        than a graph has (``vary.failures.random``), a graph too large for the machine
        (``vary.graph.agents``) or more than :data:`MAX_POINTS` points (``vary``).
    """
    bound = _count_bound(study)
    if bound > MAX_POINTS:
        raise SpecError("vary", f"the study has up to {bound:,} points; at most {MAX_POINTS:,} are run in one "
                                "study: split it, or vary fewer values")
    axes = _axes(study)
    path_axes = {p.path: p.values for p in study.paths}
    paths_only = [a for a in axes if a != "network"]
    combos = list(itertools.product(*(range(len(path_axes[a])) for a in paths_only)))
    nets: list[Network | None] = []
    keys: dict[tuple[int, tuple[int, ...]], str] = {}
    source = _networks(study) if "network" in axes else iter([(None, None)])
    for n, (net, edges) in enumerate(source):
        nets.append(net)
        for combo in combos:
            assignments = [(a, path_axes[a][k]) for a, k in zip(paths_only, combo)]
            keys[n, combo] = point_key(_document(study, net, edges, assignments), study.measures)
    sizes = [len(nets) if a == "network" else len(path_axes[a]) for a in axes]
    points: list[Point] = []
    for index in itertools.product(*(range(s) for s in sizes)):
        n = index[axes.index("network")] if "network" in axes else 0
        combo = tuple(k for a, k in zip(axes, index) if a != "network")
        net = nets[n]
        assignments = tuple((a, path_axes[a][k]) for a, k in zip(paths_only, combo))
        values = _network_values(study, net) if net is not None else []
        values += [(a, cell_text(v)) for a, v in assignments]
        points.append(Point(len(points), keys[n, combo], tuple(_ordered(values, study)), net, assignments))
    return tuple(points)


def _ordered(values: list[tuple[str, Any]], study: Study) -> list[tuple[str, Any]]:
    order = {c: k for k, c in enumerate(varied_columns(study))}
    return sorted(values, key=lambda cv: order[cv[0]])


def resolve(study: Study, point: Point) -> dict:
    """The resolved spec document of ``point`` (its graph generated again)."""
    net = point.network
    edges = None
    if net is not None and net.family != BASE_FAMILY:
        edges = _graph_edges(study, net.family, net.N, net.seed, net.params)
    return _document(study, net, edges, point.assignments)
