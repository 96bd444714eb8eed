"""Graph families and link failures for ``cdr-sweep``, generated reproducibly from a seed.

The agents are ``1..N``; agent 1 is the root (the leader in leader-follower).  An edge
``(a, b)`` means that ``b`` receives from ``a``.  :func:`generate` returns the edges
sorted, without self-loops or duplicates; with ``undirected=True`` every link appears in
both directions.  The random families draw from ``numpy.random.default_rng(seed)`` and
nothing else, so ``(family, N, seed, parameters)`` names one graph on any machine with
the same numpy (its integer draws and uniform doubles are bit-exact; the one draw that
calls the C library's floating-point functions is the binomial count of
``erdos_renyi``); the other families ignore the seed.  The bench (``bench/workloads.py``) and the tests build their graphs here.

Families (their parameters, with defaults and ranges, are in :data:`PARAMETERS`):

``ring``
    ``a -> a+1`` for ``a < N``, and ``N -> 1``.
``path``
    ``a -> a+1`` for ``a < N``: a spanning tree from agent 1.
``star``
    ``1 -> b`` for every ``b >= 2``.
``formation`` (``in_degree``, default 3)
    For ``i = 2..N`` in order: ``count = 1`` if ``in_degree == 1``, else
    ``rng.integers(1, in_degree + 1)``; then ``count`` senders ``rng.integers(1, i)``
    (duplicates collapse) and the edges ``(j, i)``.  Each follower receives from 1 to
    ``in_degree`` agents of smaller index, so every agent is reachable from agent 1.
    With ``in_degree == 1`` the N - 1 draws are made in one call with a bound per agent,
    which consumes the generator's stream exactly as one draw per agent does (the tests
    compare it with the loop).
``erdos_renyi`` (``p``, required)
    Directed: each ordered pair ``a != b`` is an edge independently with probability
    ``p``; undirected: each unordered pair is a link (both directions) with probability
    ``p``.  Drawn as ``E = rng.binomial(M, p)`` for the ``M`` pairs, then ``E`` distinct
    pair numbers ``rng.choice(M, E, replace=False)`` (numpy's Floyd sampling: O(E)
    memory, not O(N^2)), decoded to pairs with integer arithmetic only.  Conditioned on
    its size a uniform subset is what independent coins give, so the two are the same
    law.  The count is the one draw that goes through floating point (numpy's binomial
    sampler); the pair numbers and their decoding are integer-exact.
``small_world`` (``k``, even, default 4; ``beta``, default 0.1)
    Watts-Strogatz: the ring lattice in which each agent is linked to its ``k/2``
    nearest neighbours on each side (``k < N``), then for ``j = 1..k/2`` and for each
    ``a = 1..N`` in order the lattice link ``(a, a+j mod N)`` is rewired with
    probability ``beta``: ``a`` keeps the link, its other end moves to an agent drawn
    uniformly among those that are neither ``a`` nor already linked to ``a`` (if there
    is none, the link is kept).  The coins of round ``j`` are drawn first
    (``rng.random(N) < beta``), then the new ends by rejection (``rng.integers(1, N +
    1)``), which is uniform on the allowed agents.  Rewiring keeps the number of links,
    ``N k / 2``.  A small world is always undirected: its links are in both directions
    whatever ``undirected`` says (``N k`` directed edges).

Link failures: a *link* is one directed edge, or (undirected) one unordered pair
``a < b`` whose removal removes both directions.  :func:`each_link` removes the links
one at a time, :func:`random_links` removes ``count`` distinct links drawn with
``default_rng(seed)``; each returns :class:`Removal` values, which carry the edges left.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Iterable

import numpy as np

from cdr_design.errors import SpecError
from cdr_design.spec.fields import describe, integer, real

__all__ = ["FAMILIES", "RANDOM", "Parameter", "PARAMETERS", "check_parameters", "generate",
           "Removal", "links", "each_link", "random_links"]

FAMILIES: tuple[str, ...] = ("ring", "path", "star", "formation", "erdos_renyi", "small_world")

#: The families whose graph depends on the seed.
RANDOM: frozenset[str] = frozenset({"formation", "erdos_renyi", "small_world"})

Edges = tuple[tuple[int, int], ...]


@dataclass(frozen=True)
class Parameter:
    """One parameter of a family: its type, default (``None`` = required) and range.

    ``minimum`` and ``maximum`` are inclusive unless ``exclusive_minimum``
    (``maximum = math.inf``: no upper bound); ``even`` asks for an even integer.  :meth:`expected` is the phrase the refusals use.
    """

    name: str
    kind: type  # int or float
    default: int | float | None
    minimum: int | float
    maximum: int | float
    doc: str
    exclusive_minimum: bool = False
    even: bool = False

    def expected(self) -> str:
        if self.kind is int:
            what = "an even integer" if self.even else "an integer"
            return f"{what} in [{self.minimum}, {self.maximum}]" if math.isfinite(self.maximum) \
                else f"{what} >= {self.minimum}"
        low = "(" if self.exclusive_minimum else "["
        return f"a number in {low}{self.minimum:g}, {self.maximum:g}]"


#: The largest ``in_degree``: agent i draws up to ``in_degree`` senders (one array of
#: that many integers), so the work of a formation is about ``N in_degree / 2`` draws.
#: A follower with more than 1000 senders is a dense graph, which ``erdos_renyi`` says
#: better; the bound keeps a typo (``in_degree: 1e9`` written as an integer) from
#: asking for gigabytes.
MAX_IN_DEGREE = 1000

PARAMETERS: dict[str, tuple[Parameter, ...]] = {
    "ring": (),
    "path": (),
    "star": (),
    "formation": (
        Parameter("in_degree", int, 3, 1, MAX_IN_DEGREE,
                  "each follower receives from 1..in_degree agents of smaller index "
                  "(exactly one when 1: a random spanning tree)"),
    ),
    "erdos_renyi": (
        Parameter("p", float, None, 0.0, 1.0, "probability of each possible link",
                  exclusive_minimum=True),
    ),
    "small_world": (
        Parameter("k", int, 4, 2, math.inf,
                  "lattice degree: each agent is linked to k/2 neighbours on each side (k < N)",
                  even=True),
        Parameter("beta", float, 0.1, 0.0, 1.0, "probability that a lattice link is rewired"),
    ),
}


def _family(family: Any, where: str) -> str:
    if not isinstance(family, str) or family not in PARAMETERS:
        raise SpecError(f"{where}.family", f"expected one of {', '.join(FAMILIES)}, found {describe(family)}")
    return family


def _value(p: Parameter, value: Any, where: str) -> int | float:
    field = f"{where}.{p.name}"
    if p.kind is int:
        try:
            out = integer(value, field, p.minimum)
        except SpecError:
            raise SpecError(field, f"expected {p.expected()}, found {describe(value)}") from None
        if out > p.maximum or (p.even and out % 2):
            raise SpecError(field, f"expected {p.expected()}, found {out}")
        return out
    out = real(value, field, p.expected())
    if out < p.minimum or out > p.maximum or (p.exclusive_minimum and out == p.minimum):
        raise SpecError(field, f"expected {p.expected()}, found {value!r}")
    return out


def check_parameters(family: str, params: dict, where: str) -> dict:
    """``params`` checked against ``PARAMETERS[family]``, with the defaults filled in.

    Returns ``{name: value}`` for every parameter of the family, in its order.  Raises
    :class:`SpecError` on ``f"{where}.{name}"`` for an unknown name (the message lists
    the family's parameters), a missing required one, or a value of the wrong type or
    out of range.  ``None`` counts as absent.  ``k < N`` is checked by :func:`generate`.
    """
    known = PARAMETERS[_family(family, where)]
    names = tuple(p.name for p in known)
    for name in params:
        if name not in names:
            allowed = (f"its parameters are {', '.join(names)}" if names
                       else "it takes no parameters")
            raise SpecError(f"{where}.{name}", f"unknown parameter '{name}' of the {family} family; {allowed}")
    out = {}
    for p in known:
        value = params.get(p.name)
        if value is None:
            if p.default is None:
                raise SpecError(f"{where}.{p.name}", f"required by the {family} family: expected "
                                                     f"{p.expected()} ({p.doc}), found nothing")
            value = p.default
        out[p.name] = _value(p, value, where)
    return out


# ------------------------------------------------------------------ generation


def _edges(senders: np.ndarray, receivers: np.ndarray, N: int, undirected: bool) -> Edges:
    """Sorted distinct ``(sender, receiver)`` pairs without self-loops (both ways if undirected)."""
    a = np.asarray(senders, dtype=np.int64)
    b = np.asarray(receivers, dtype=np.int64)
    if undirected:
        a, b = np.concatenate([a, b]), np.concatenate([b, a])
    keep = a != b
    code = np.unique(a[keep] * (N + 1) + b[keep])  # sorted by (a, b), as 1 <= a, b <= N
    return tuple(zip((code // (N + 1)).tolist(), (code % (N + 1)).tolist()))


def _ring(N: int) -> tuple[np.ndarray, np.ndarray]:
    a = np.arange(1, N + 1)
    return a, a % N + 1


def _path(N: int) -> tuple[np.ndarray, np.ndarray]:
    a = np.arange(1, N)
    return a, a + 1


def _star(N: int) -> tuple[np.ndarray, np.ndarray]:
    return np.ones(N - 1, dtype=np.int64), np.arange(2, N + 1)


def _formation(N: int, rng: np.random.Generator, in_degree: int) -> tuple[np.ndarray, np.ndarray]:
    if N < 2:
        return np.empty(0, np.int64), np.empty(0, np.int64)
    receivers = np.arange(2, N + 1)
    if in_degree == 1:  # one call, one bound per agent: the same stream as a draw per agent
        return rng.integers(1, receivers), receivers
    integers, high = rng.integers, in_degree + 1
    senders: list[int] = []
    counts = np.empty(N - 1, dtype=np.int64)
    for k, i in enumerate(range(2, N + 1)):
        count = integers(1, high)
        counts[k] = count
        if count == 1:  # a scalar draw consumes the stream exactly as size=1 does
            senders.append(integers(1, i))
        else:
            senders.extend(integers(1, i, size=count).tolist())
    return np.array(senders, dtype=np.int64), np.repeat(receivers, counts)


def _erdos_renyi(N: int, rng: np.random.Generator, p: float, undirected: bool) -> tuple[np.ndarray, np.ndarray]:
    M = N * (N - 1) // 2 if undirected else N * (N - 1)
    if M == 0:
        return np.empty(0, np.int64), np.empty(0, np.int64)
    E = int(rng.binomial(M, p))
    code = np.sort(rng.choice(M, size=E, replace=False, shuffle=False).astype(np.int64))
    if not undirected:  # code = a (N - 1) + r over ordered pairs, b skips a (0-based)
        a, r = np.divmod(code, N - 1)
        return a + 1, r + (r >= a) + 1
    # Unordered pairs as (a, a + d mod N): d = 1..ceil(N/2)-1 for every a, and for N
    # even also d = N/2 for a < N/2; every pair {a, b} is one of these exactly once.
    half = (N - 1) // 2
    full = N * half
    a = np.where(code < full, code % N, code - full)
    d = np.where(code < full, code // N + 1, N // 2)
    return a + 1, (a + d) % N + 1


def _small_world(N: int, rng: np.random.Generator, k: int, beta: float, where: str) -> tuple[np.ndarray, np.ndarray]:
    if k >= N:
        raise SpecError(f"{where}.k", f"expected an even integer k < N = {N} (each agent is linked to "
                                      f"k/2 neighbours on each side of the ring), found {k}")
    half = k // 2
    base = np.arange(N)
    ends = np.stack([(base + j) % N for j in range(1, half + 1)])  # ends[j-1, a]: 0-based
    if beta > 0:
        neighbours = [set() for _ in range(N)]
        for j in range(half):
            for a, b in zip(base.tolist(), ends[j].tolist()):
                neighbours[a].add(b)
                neighbours[b].add(a)
        integers = rng.integers
        for j in range(half):
            for a in np.flatnonzero(rng.random(N) < beta).tolist():
                near = neighbours[a]
                if len(near) >= N - 1:
                    continue  # no agent left to link to: kept
                w = int(integers(N))
                while w == a or w in near:
                    w = int(integers(N))
                b = int(ends[j, a])
                near.discard(b)
                neighbours[b].discard(a)
                near.add(w)
                neighbours[w].add(a)
                ends[j, a] = w
    return np.tile(base, half) + 1, ends.ravel() + 1


def generate(family: str, N: int, seed: int, *, undirected: bool, where: str = "vary.graph",
             **params) -> Edges:
    """The edges ``(sender, receiver)`` of ``family`` on agents ``1..N``: sorted, distinct,
    without self-loops, both directions of every link when ``undirected`` (always for
    ``small_world``).  Deterministic in ``(family, N, seed, params)``; the seed is
    ignored by the families not in :data:`RANDOM`.  Parameters are checked and filled as
    by :func:`check_parameters` (refusals on ``f"{where}.<name>"``)."""
    values = check_parameters(family, params, where)
    N = integer(N, f"{where}.agents", 1)
    seed = integer(seed, f"{where}.seeds", 0)
    if family == "ring":
        a, b = _ring(N)
    elif family == "path":
        a, b = _path(N)
    elif family == "star":
        a, b = _star(N)
    elif family == "formation":
        a, b = _formation(N, np.random.default_rng(seed), values["in_degree"])
    elif family == "erdos_renyi":
        a, b = _erdos_renyi(N, np.random.default_rng(seed), values["p"], undirected)
    else:
        a, b = _small_world(N, np.random.default_rng(seed), values["k"], values["beta"], where)
        undirected = True
    return _edges(a, b, N, undirected)


def edge_bound(family: str, N: int, *, undirected: bool, **params) -> int:
    """A bound on the directed edges :func:`generate` gives, known before drawing them:
    what the memory check of a study judges before a graph is built.  Exact for the
    deterministic families and ``small_world`` (``N k``); ``formation``: ``in_degree``
    per follower; ``erdos_renyi``: the mean plus 10 standard deviations of the binomial
    count (a larger draw has probability below 1e-23), capped at every pair."""
    values = check_parameters(family, params, "vary.graph")
    both = 2 if undirected else 1
    if family in ("ring", "path", "star"):
        return both * N
    if family == "formation":
        return both * min(values["in_degree"], N) * (N - 1)
    if family == "small_world":
        return N * values["k"]
    pairs = N * (N - 1) // (2 if undirected else 1)
    p = values["p"]
    mean = pairs * p
    return both * min(pairs, int(mean + 10.0 * math.sqrt(mean * (1.0 - p)) + 10))


# --------------------------------------------------------------------- failures


@dataclass(frozen=True)
class Removal:
    """Links taken out of a graph.

    ``label`` names them (``"3->5"`` a directed edge, ``"3-5"`` an undirected link,
    several joined by ``", "`` in sorted order, ``""`` for none); ``links`` are the
    removed links (sorted; undirected ones as ``(a, b)`` with ``a < b``); ``edges`` are
    the directed edges left, in their original order.
    """

    label: str
    links: tuple[tuple[int, int], ...]
    edges: Edges


def links(edges: Iterable[tuple[int, int]], undirected: bool) -> tuple[tuple[int, int], ...]:
    """The links of a graph, sorted: each directed edge, or (undirected) each unordered
    pair ``(a, b)``, ``a < b``, once."""
    if undirected:
        return tuple(sorted({(min(a, b), max(a, b)) for a, b in edges}))
    return tuple(sorted(set(edges)))


def _removal(edges: Edges, removed: tuple[tuple[int, int], ...], undirected: bool) -> Removal:
    arrow = "-" if undirected else "->"
    label = ", ".join(f"{a}{arrow}{b}" for a, b in removed)
    gone = set(removed)
    if undirected:
        gone |= {(b, a) for a, b in removed}
    return Removal(label, removed, tuple(e for e in edges if e not in gone))


def each_link(edges: Iterable[tuple[int, int]], *, undirected: bool) -> tuple[Removal, ...]:
    """One :class:`Removal` per link, in sorted link order.

    Each carries its own copy of the edges left, so L links cost about L^2 references
    (2,000 links: 4 million, some 32 MB)."""
    edges = tuple(edges)
    return tuple(_removal(edges, (link,), undirected) for link in links(edges, undirected))


def random_links(edges: Iterable[tuple[int, int]], count: int, seed: int, *, undirected: bool,
                 where: str = "vary.failures") -> Removal:
    """``count`` distinct links drawn with ``default_rng(seed)`` (``rng.choice`` over the
    sorted links, without replacement), removed.  More links than the graph has:
    :class:`SpecError` on ``f"{where}.random"``."""
    edges = tuple(edges)
    every = links(edges, undirected)
    count = integer(count, f"{where}.random", 0)
    seed = integer(seed, f"{where}.seeds", 0)
    if count > len(every):
        kind = "undirected links" if undirected else "directed links"
        raise SpecError(f"{where}.random", f"expected at most {len(every)} links to remove (the graph has "
                                           f"{len(every)} {kind}), found {count}")
    pick = np.random.default_rng(seed).choice(len(every), size=count, replace=False)
    return _removal(edges, tuple(every[i] for i in sorted(pick.tolist())), undirected)
