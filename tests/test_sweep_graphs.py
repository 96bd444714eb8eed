"""The graph families and link failures of cdr-sweep (cdr_design/sweep/graphs.py)."""

from __future__ import annotations

import math
from collections import Counter, deque

import numpy as np
import pytest

from cdr_design.errors import SpecError
from cdr_design.sweep import graphs
from cdr_design.sweep.graphs import (FAMILIES, PARAMETERS, RANDOM, check_parameters, each_link,
                                     generate, links, random_links)

PARAMS = {"formation": {}, "erdos_renyi": {"p": 0.2}, "small_world": {"k": 4, "beta": 0.3}}


def _both(edges) -> set:
    return set(edges) | {(b, a) for a, b in edges}


def _well_formed(edges, N: int) -> None:
    assert list(edges) == sorted(set(edges)), "sorted, no duplicates"
    assert all(a != b and 1 <= a <= N and 1 <= b <= N for a, b in edges)
    assert all(type(a) is int and type(b) is int for a, b in edges)


# -------------------------------------------------------------- the families


@pytest.mark.parametrize("family, directed", [
    ("ring", {(1, 2), (2, 3), (3, 4), (4, 1)}),
    ("path", {(1, 2), (2, 3), (3, 4)}),
    ("star", {(1, 2), (1, 3), (1, 4)}),
])
def test_deterministic_families_on_four_agents(family, directed):
    assert generate(family, 4, 0, undirected=False) == tuple(sorted(directed))
    assert generate(family, 4, 0, undirected=True) == tuple(sorted(_both(directed)))
    assert generate(family, 4, 5, undirected=False) == generate(family, 4, 0, undirected=False)


def test_ring_of_two_has_no_duplicate():
    assert generate("ring", 2, 0, undirected=False) == ((1, 2), (2, 1))
    assert generate("ring", 2, 0, undirected=True) == ((1, 2), (2, 1))


def test_the_family_tables_agree():
    assert set(PARAMETERS) == set(FAMILIES)
    assert RANDOM <= set(FAMILIES)
    assert RANDOM == {"formation", "erdos_renyi", "small_world"}


@pytest.mark.parametrize("family", sorted(RANDOM))
@pytest.mark.parametrize("undirected", [False, True])
def test_random_families_are_reproducible_and_depend_on_the_seed(family, undirected):
    N = 30
    first = generate(family, N, 3, undirected=undirected, **PARAMS[family])
    assert generate(family, N, 3, undirected=undirected, **PARAMS[family]) == first
    _well_formed(first, N)
    others = {generate(family, N, s, undirected=undirected, **PARAMS[family]) for s in (4, 5, 6)}
    assert first not in others and len(others) == 3


def _reachable(edges, N: int) -> set:
    out = {a: [] for a in range(1, N + 1)}
    for a, b in edges:
        out[a].append(b)
    seen, todo = {1}, deque([1])
    while todo:
        for b in out[todo.popleft()]:
            if b not in seen:
                seen.add(b)
                todo.append(b)
    return seen


@pytest.mark.parametrize("in_degree", [1, 2, 3, 6])
def test_formation_is_a_spanning_formation_from_agent_1(in_degree):
    N = 200
    edges = generate("formation", N, 7, undirected=False, in_degree=in_degree)
    _well_formed(edges, N)
    assert _reachable(edges, N) == set(range(1, N + 1))
    assert all(a < b for a, b in edges), "followers receive from agents of smaller index"
    indeg = Counter(b for _, b in edges)
    assert 1 not in indeg
    assert all(1 <= indeg[i] <= in_degree for i in range(2, N + 1))
    if in_degree == 1:
        assert len(edges) == N - 1
    else:  # with 199 followers drawing 1..in_degree senders, some draw more than one
        assert max(indeg.values()) > 1


def _formation_by_definition(N: int, seed: int, in_degree: int) -> set:
    """The family's definition, one agent at a time (the bench's generator)."""
    rng = np.random.default_rng(seed)
    edges = set()
    for i in range(2, N + 1):
        count = 1 if in_degree == 1 else rng.integers(1, in_degree + 1)
        for j in rng.integers(1, i, size=count):
            edges.add((int(j), i))
    return edges


@pytest.mark.parametrize("in_degree", [1, 3])
@pytest.mark.parametrize("seed", [0, 1, 7])
def test_formation_draws_exactly_as_its_definition(in_degree, seed):
    """The generator (one vectorised draw when in_degree = 1) matches the loop."""
    N = 300
    expected = _formation_by_definition(N, seed, in_degree)
    assert generate("formation", N, seed, undirected=False, in_degree=in_degree) == tuple(sorted(expected))
    assert generate("formation", N, seed, undirected=True, in_degree=in_degree) == tuple(sorted(_both(expected)))


def test_formation_edges_of_the_bench_is_this_family():
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
    from workloads import formation_edges

    assert formation_edges(40, False, 1) == sorted(_formation_by_definition(40, 1, 3))
    assert formation_edges(40, True, 1) == sorted(_both(_formation_by_definition(40, 1, 1)))


@pytest.mark.parametrize("undirected", [False, True])
def test_erdos_renyi_edge_count_is_binomial(undirected):
    """The number of links is Binomial(M, p); it must fall within 6 standard deviations
    of its mean (the exact binomial tail beyond that is 2.1e-9 here, so a correct
    generator fails this for about one seed in 10^8)."""
    N, p = 400, 0.05
    M = N * (N - 1) // (2 if undirected else 1)
    mean, sd = M * p, math.sqrt(M * p * (1 - p))
    for seed in (0, 1):
        edges = generate("erdos_renyi", N, seed, undirected=undirected, p=p)
        _well_formed(edges, N)
        count = len(links(edges, undirected))
        assert abs(count - mean) <= 6 * sd, (count, mean, sd)
        if undirected:
            assert set(edges) == _both(edges)
            assert len(edges) == 2 * count


def test_erdos_renyi_pairs_are_spread_over_the_agents():
    """Every agent's out- and in-degree is Binomial(N - 1, p): all 800 within 6 sd of
    the mean (exact tail 6.7e-8 each, so a correct generator fails for about one seed in
    2 * 10^4); a decoding that crowds the pairs onto some agents fails it."""
    N, p = 400, 0.05
    edges = generate("erdos_renyi", N, 2, undirected=False, p=p)
    mean, sd = (N - 1) * p, math.sqrt((N - 1) * p * (1 - p))
    for degree in (Counter(a for a, _ in edges), Counter(b for _, b in edges)):
        assert all(abs(degree[a] - mean) <= 6 * sd for a in range(1, N + 1))


@pytest.mark.parametrize("N", [6, 7])
def test_erdos_renyi_with_p_1_is_complete(N):
    """p = 1 takes every pair number once: the decoding reaches each pair exactly once."""
    complete = tuple((a, b) for a in range(1, N + 1) for b in range(1, N + 1) if a != b)
    assert generate("erdos_renyi", N, 0, undirected=False, p=1.0) == complete
    assert generate("erdos_renyi", N, 0, undirected=True, p=1.0) == complete


def test_erdos_renyi_large_and_sparse():
    """N = 10^4, p = 1e-3: about 10^5 edges, drawn without the N^2 pairs (6 sd as
    above: exact tail 2.0e-9)."""
    N, p = 10_000, 1e-3
    edges = generate("erdos_renyi", N, 0, undirected=False, p=p)
    M = N * (N - 1)
    assert abs(len(edges) - M * p) <= 6 * math.sqrt(M * p * (1 - p))


def _lattice(N: int, k: int) -> set:
    return _both({(a, (a - 1 + j) % N + 1) for a in range(1, N + 1) for j in range(1, k // 2 + 1)})


@pytest.mark.parametrize("k, beta", [(2, 0.2), (4, 0.1), (6, 0.5), (4, 1.0)])
def test_small_world_is_symmetric_with_N_k_edges(k, beta):
    N = 60
    edges = generate("small_world", N, 1, undirected=False, k=k, beta=beta)
    _well_formed(edges, N)
    assert set(edges) == _both(edges)
    assert len(edges) == N * k
    degree = Counter(a for a, _ in edges)
    assert sum(degree.values()) == N * k
    assert generate("small_world", N, 1, undirected=True, k=k, beta=beta) == edges


def test_small_world_beta_0_is_the_lattice_and_beta_1_rewires_most():
    N, k = 200, 4
    assert set(generate("small_world", N, 0, undirected=False, k=k, beta=0.0)) == _lattice(N, k)
    rewired = set(generate("small_world", N, 0, undirected=False, k=k, beta=1.0))
    kept = len(rewired & _lattice(N, k)) / (N * k)
    # Every link moves to an agent not linked to its end; landing back on one of the
    # k lattice places among ~N others is rare (~k/N = 2%): under 20% is a wide margin.
    assert kept < 0.2, kept
    some = set(generate("small_world", N, 0, undirected=False, k=k, beta=0.3))
    assert 0.5 < len(some & _lattice(N, k)) / (N * k) < 0.9


def _small_world_by_definition(N: int, seed: int, k: int, beta: float) -> set:
    """Watts-Strogatz as the module's docstring defines it, on a plain set of links
    (each agent's neighbours recomputed from it at every step, 0-based inside)."""
    rng = np.random.default_rng(seed)
    lattice = [frozenset((a, (a + j) % N)) for j in range(1, k // 2 + 1) for a in range(N)]
    edges = set(lattice)
    for j in range(1, k // 2 + 1):
        for a in np.flatnonzero(rng.random(N) < beta).tolist():
            near = {x for link in edges if a in link for x in link if x != a}
            if len(near) == N - 1:
                continue
            w = int(rng.integers(N))
            while w == a or w in near:
                w = int(rng.integers(N))
            edges.remove(frozenset((a, (a + j) % N)))  # the slot's link, never rewired before
            edges.add(frozenset((a, w)))
    return _both({tuple(sorted(x + 1 for x in link)) for link in edges})


@pytest.mark.parametrize("N, k, beta", [(12, 4, 0.5), (6, 4, 1.0), (9, 6, 0.7), (30, 2, 1.0)])
def test_small_world_draws_exactly_as_its_definition(N, k, beta):
    for seed in range(3):
        assert set(generate("small_world", N, seed, undirected=True, k=k, beta=beta)) == \
            _small_world_by_definition(N, seed, k, beta)


def test_small_world_keeps_a_link_with_nowhere_to_go():
    """N = 5, k = 4 is the complete graph: no agent can take a new link, so all are kept."""
    complete = tuple((a, b) for a in range(1, 6) for b in range(1, 6) if a != b)
    assert generate("small_world", 5, 0, undirected=False, k=4, beta=1.0) == complete


# ----------------------------------------------------------------- parameters


def test_check_parameters_fills_defaults():
    assert check_parameters("small_world", {}, "vary.graph") == {"k": 4, "beta": 0.1}
    assert check_parameters("formation", {}, "vary.graph") == {"in_degree": 3}
    assert check_parameters("ring", {}, "vary.graph") == {}
    got = check_parameters("small_world", {"k": 6, "beta": 1}, "vary.graph")
    assert got == {"k": 6, "beta": 1.0} and type(got["beta"]) is float
    assert check_parameters("erdos_renyi", {"p": 1}, "vary.graph") == {"p": 1.0}


@pytest.mark.parametrize("family, params, field, words", [
    ("small_world", {"q": 3}, "vary.graph.q", ["unknown parameter 'q'", "k, beta"]),
    ("ring", {"k": 4}, "vary.graph.k", ["unknown parameter 'k'", "no parameters"]),
    ("erdos_renyi", {}, "vary.graph.p", ["required", "(0, 1]"]),
    ("erdos_renyi", {"p": 0}, "vary.graph.p", ["(0, 1]", "found 0"]),
    ("erdos_renyi", {"p": 1.5}, "vary.graph.p", ["(0, 1]", "found 1.5"]),
    ("erdos_renyi", {"p": True}, "vary.graph.p", ["(0, 1]", "boolean"]),
    ("erdos_renyi", {"p": "0.1"}, "vary.graph.p", ["without quotes"]),
    ("small_world", {"k": 3}, "vary.graph.k", ["even integer", "found 3"]),
    ("small_world", {"k": 0}, "vary.graph.k", ["even integer >= 2", "found 0"]),
    ("small_world", {"k": 4.0}, "vary.graph.k", ["even integer", "found 4.0"]),
    ("small_world", {"beta": 1.5}, "vary.graph.beta", ["[0, 1]", "found 1.5"]),
    ("small_world", {"beta": -0.1}, "vary.graph.beta", ["[0, 1]", "found -0.1"]),
    ("formation", {"in_degree": 0}, "vary.graph.in_degree", ["integer in [1, 1000]", "found 0"]),
    ("formation", {"in_degree": False}, "vary.graph.in_degree", ["boolean"]),
    ("formation", {"in_degree": 10**6}, "vary.graph.in_degree", ["[1, 1000]", "found 1000000"]),
])
def test_check_parameters_refusals_name_the_field(family, params, field, words):
    with pytest.raises(SpecError) as err:
        check_parameters(family, params, "vary.graph")
    assert err.value.field == field
    for word in words:
        assert word in err.value.message, err.value.message


def test_generate_checks_its_parameters_too():
    with pytest.raises(SpecError) as err:
        generate("small_world", 4, 0, undirected=True, k=4)
    assert err.value.field == "vary.graph.k"
    assert "k < N = 4" in err.value.message and "found 4" in err.value.message
    with pytest.raises(SpecError) as err:
        generate("small_world", 10, 0, undirected=True, where="study.g", k=10)
    assert err.value.field == "study.g.k"
    with pytest.raises(SpecError) as err:
        generate("erdos_renyi", 10, 0, undirected=True, p=0.0)
    assert err.value.field == "vary.graph.p"
    with pytest.raises(SpecError) as err:
        generate("torus", 10, 0, undirected=True)
    assert err.value.field == "vary.graph.family" and "small_world" in err.value.message


# ------------------------------------------------------------------- failures


def test_links_counts_an_undirected_link_once():
    ring = generate("ring", 5, 0, undirected=True)
    assert links(ring, undirected=True) == ((1, 2), (1, 5), (2, 3), (3, 4), (4, 5))
    assert len(links(ring, undirected=False)) == 10


def test_each_link_of_a_directed_ring():
    ring = generate("ring", 5, 0, undirected=False)
    removals = each_link(ring, undirected=False)
    assert [r.label for r in removals] == ["1->2", "2->3", "3->4", "4->5", "5->1"]
    for r in removals:
        assert len(r.links) == 1 and len(r.edges) == 4
        assert set(r.edges) == set(ring) - set(r.links)


def test_each_link_of_an_undirected_ring_removes_both_directions():
    ring = generate("ring", 5, 0, undirected=True)
    removals = each_link(ring, undirected=True)
    assert [r.label for r in removals] == ["1-2", "1-5", "2-3", "3-4", "4-5"]
    for r in removals:
        (a, b), = r.links
        assert a < b and len(r.edges) == 8
        assert set(r.edges) == set(ring) - {(a, b), (b, a)}


@pytest.mark.parametrize("undirected", [False, True])
def test_random_links_are_distinct_reproducible_and_seeded(undirected):
    edges = generate("formation", 40, 0, undirected=undirected, in_degree=2)
    every = links(edges, undirected)
    r = random_links(edges, 3, 11, undirected=undirected)
    assert len(set(r.links)) == 3 and set(r.links) <= set(every)
    assert list(r.links) == sorted(r.links)
    arrow = "-" if undirected else "->"
    assert r.label == ", ".join(f"{a}{arrow}{b}" for a, b in r.links)
    gone = _both(r.links) if undirected else set(r.links)
    assert set(r.edges) == set(edges) - gone
    assert len(r.edges) == len(edges) - len(gone)
    assert random_links(edges, 3, 11, undirected=undirected) == r
    assert len({random_links(edges, 3, s, undirected=undirected).links for s in range(5)}) > 1
    everything = random_links(edges, len(every), 0, undirected=undirected)
    assert everything.edges == () and everything.links == every
    nothing = random_links(edges, 0, 0, undirected=undirected)
    assert nothing.label == "" and nothing.links == () and nothing.edges == edges


def test_random_links_refuses_more_links_than_the_graph_has():
    ring = generate("ring", 5, 0, undirected=True)
    with pytest.raises(SpecError) as err:
        random_links(ring, 6, 0, undirected=True)
    assert err.value.field == "vary.failures.random"
    assert "found 6" in err.value.message and "5 undirected links" in err.value.message
    with pytest.raises(SpecError) as err:
        random_links(ring, 11, 0, undirected=False, where="study.failures")
    assert err.value.field == "study.failures.random" and "10 directed links" in err.value.message
    assert len(random_links(ring, 10, 0, undirected=False).links) == 10


def test_module_exports_what_the_study_uses():
    assert set(graphs.__all__) >= {"FAMILIES", "RANDOM", "Parameter", "PARAMETERS", "check_parameters",
                                   "generate", "Removal", "links", "each_link", "random_links"}
