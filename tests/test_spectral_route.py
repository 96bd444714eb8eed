"""The spectral route (Laplacian modes) and the time estimate, against dense expm of the
assembled closed loop.

Tolerances as in test_simulate: ``|actual - expected| <= r * max|expected|``.  Each route
must also keep its own claim: the difference is at most ``rtol`` (what the result says of
itself) times the largest state, and at most the 1e-6 contract of every route.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from test_simulate import kwargs, laplacian, random_plant, undirected_graph

from cdr_design.errors import InputError
from cdr_design.simulation.choice import check_max_seconds, choose_route
from cdr_design.simulation.modes import SPECTRAL_MAX_AGENTS, circulant_column, laplacian_modes, spectral_kind
from cdr_design.simulation.operator import closed_loop
from cdr_design.simulation.simulator import simulate

PLANT = random_plant(7)

# ------------------------------------------------------------------ graphs (row = receiver)


def ring(N: int) -> np.ndarray:
    adj = np.zeros((N, N))
    adj[np.arange(N), (np.arange(N) - 1) % N] = 1.0
    return adj


def weighted_circulant(N: int) -> np.ndarray:
    adj = np.zeros((N, N))
    for offset, w in ((1, 1.0), (3, 0.5), (-2, 0.25)):
        adj[np.arange(N), (np.arange(N) - offset) % N] = w
    return adj


def random_digraph(N: int, seed: int) -> np.ndarray:
    """Strongly connected (a ring with random weights) with random extra edges: not normal."""
    rng = np.random.default_rng(seed)
    adj = ring(N) * rng.uniform(0.2, 1.2, N)[:, None]
    for _ in range(N):
        i, j = rng.choice(N, size=2, replace=False)
        adj[i, j] = rng.uniform(0.1, 1.0)
    return adj


#: A strongly connected digraph whose Laplacian has a Jordan block (eigenvalue 2, rank of
#: L - 2I is 3): agent 1 receives from 2 and 4, 2 from 3, 3 from 1, 4 from 1.
JORDAN = np.array([[0, 1, 0, 1], [0, 0, 1, 0], [1, 0, 0, 0], [1, 0, 0, 0]], dtype=float)


def jordan_graph() -> np.ndarray:
    return JORDAN.copy()


def mixed(leader: bool) -> np.ndarray:
    """Several components: a root (a leader, or a 2-cycle) feeds a ring of 5, which feeds two
    copies of the Jordan component (equal eigenvalues in two components)."""
    N = 1 + 5 + 4 + 4
    adj = np.zeros((N, N))
    if leader:
        adj[1, 0] = 1.0
    else:
        adj[0, 1], adj[1, 0] = 1.0, 1.0
    for k in range(5):
        adj[1 + (k + 1) % 5, 1 + k] = 1.0
    for off in (6, 10):
        adj[off:off + 4, off:off + 4] = JORDAN
        adj[off, 2] = 1.0
    return adj


def with_leader(adj: np.ndarray) -> np.ndarray:
    """Agent 0 a leader that feeds agent 1 of ``adj`` (its row is zero)."""
    N = adj.shape[0] + 1
    out = np.zeros((N, N))
    out[1:, 1:] = adj
    out[1, 0] = 1.0
    return out


GRAPHS = {
    "ring": lambda: ring(30),
    "weighted circulant": lambda: weighted_circulant(30),
    "undirected": lambda: undirected_graph(30, seed=3),
    "non-normal digraph": lambda: random_digraph(30, seed=4),
    "jordan block": jordan_graph,
    "mixed": lambda: mixed(leader=False),
}


def problem(name: str, mode: str, c: float, horizon: float = 4.0, samples: int = 41) -> dict:
    adj = GRAPHS[name]()
    if mode == "leader-follower":
        if name == "mixed":
            adj = mixed(leader=True)
        else:
            adj = with_leader(adj)
    return kwargs(PLANT, mode, adj, c=c, leader=0 if mode == "leader-follower" else None,
                  horizon=horizon, samples=samples)


def largest_error(res, ref) -> float:
    """The largest difference of any state over the run, relative to the largest state."""
    keys = ("x", "w", "chi", "z")
    diff = max(float(np.abs(getattr(res, k) - getattr(ref, k)).max()) for k in keys)
    return diff / max(float(np.abs(getattr(ref, k)).max()) for k in keys)


@pytest.mark.parametrize("mode", ["leaderless", "leader-follower"])
@pytest.mark.parametrize("name", list(GRAPHS))
@pytest.mark.parametrize("route", ["spectral", "series", "stiff"])
def test_every_route_matches_dense_expm(name, mode, route):
    kw = problem(name, mode, c=10.0)
    ref = simulate(**kw, method="expm")
    res = simulate(**kw, method=route)
    assert res.method.startswith(route)
    err = largest_error(res, ref)
    assert err <= 1e-6, (res.method, err)
    assert err <= max(res.rtol, 1e-12), (res.method, err, res.rtol)


@pytest.mark.parametrize("mode", ["leaderless", "leader-follower"])
@pytest.mark.parametrize("name", ["ring", "undirected", "non-normal digraph", "mixed"])
def test_the_spectral_route_has_no_stiffness_at_a_large_coupling_gain(name, mode):
    """c = 3000: c lambda in the thousands, where the series needs thousands of terms; the
    modes are exponentials whatever c is.  Both sides are then exact only to about
    ``eps ||h A||`` per step (scaling and squaring's backward error), so the reference
    is allowed that too: ten times ``eps ||h A_cl||_1`` per step."""
    kw = problem(name, mode, c=3000.0, horizon=2.0, samples=21)
    ref = simulate(**kw, method="expm")
    res = simulate(**kw, method="spectral")
    n = PLANT.n
    op = closed_loop(PLANT.A, PLANT.B, PLANT.D, PLANT.S, PLANT.K, PLANT.F, PLANT.G[:n], PLANT.G[n:],
                     sp.csr_matrix(laplacian(kw["adjacency"].toarray())), 3000.0)
    reference = 10 * np.finfo(float).eps * 20 * 0.1 * abs(op.assembled()).sum(axis=0).max()
    err = largest_error(res, ref)
    assert err <= min(1e-6, res.rtol + reference), (res.method, err, res.rtol, reference)


def test_each_graph_gets_the_basis_its_structure_allows():
    kinds = {name: spectral_kind(sp.csr_matrix(laplacian(make()))) for name, make in GRAPHS.items()}
    assert kinds == {"ring": "fft", "weighted circulant": "fft", "undirected": "eigh",
                     "non-normal digraph": "schur", "jordan block": "schur", "mixed": "schur"}


def test_the_jordan_block_is_one_block_of_the_schur_route():
    """Eigenvalue 2 of JORDAN is defective: no eigenvector basis exists, so its two
    computed eigenvalues (1.5e-8 apart) must share a block, which is exponentiated whole;
    the block's eigenvalues are those of L."""
    modes = laplacian_modes(sp.csr_matrix(laplacian(JORDAN)))
    assert not isinstance(modes, str)
    assert modes.largest_block == 2 and modes.cond < 100
    blocks = [np.linalg.eigvals(D) for g in modes.groups for D in g.D]
    pair = [b for b in blocks if b.size == 2]
    assert len(pair) == 1 and np.allclose(pair[0], 2.0, atol=1e-6)
    found = np.sort_complex(np.concatenate(blocks))
    assert np.allclose(found, np.sort_complex(np.linalg.eigvals(laplacian(JORDAN))), atol=1e-6)


def test_the_schur_basis_diagonalises_the_laplacian():
    """``L V = V D`` and ``W V = I`` for the Schur route's basis, checked by dense products."""
    L = laplacian(random_digraph(60, seed=9))
    modes = laplacian_modes(sp.csr_matrix(L))
    D = np.zeros_like(L)
    # the blocks in the basis's (regrouped) order
    for g in modes.groups:
        for k in range(g.count):
            r = g.start + k * g.size
            D[r:r + g.size, r:r + g.size] = g.D[k]
    V, W = modes.basis, modes.inverse
    assert np.abs(L @ V - V @ D).max() <= 1e-12 * np.abs(L).sum(axis=1).max() * modes.cond
    assert np.abs(W @ V - np.eye(60)).max() <= 1e-12 * modes.cond
    assert np.allclose(np.linalg.norm(V, axis=0), 1.0)


# ------------------------------------------------------------------ circulant detection


def test_fft_route_detects_a_circulant_exactly():
    L = sp.csr_matrix(laplacian(weighted_circulant(12)))
    column = circulant_column(L)
    assert column is not None and np.array_equal(column, laplacian(weighted_circulant(12))[:, 0])
    near = L.toarray()
    near[5, 4] = np.nextafter(near[5, 4], 0.0)  # one weight off by one unit of roundoff
    assert circulant_column(sp.csr_matrix(near)) is None
    missing = laplacian(ring(12))
    missing[3, 2] = 0.0  # one link missing
    assert circulant_column(sp.csr_matrix(missing)) is None
    perm = np.random.default_rng(1).permutation(12)  # the same ring, agents relabelled
    relabelled = laplacian(ring(12))[np.ix_(perm, perm)]
    assert circulant_column(sp.csr_matrix(relabelled)) is None
    assert spectral_kind(sp.csr_matrix(relabelled)) == "schur"  # still simulated spectrally


# ------------------------------------------------------------------ refusals and fallbacks


def test_spectral_on_the_adaptive_design_is_refused_by_name():
    kw = kwargs(PLANT, "adaptive", undirected_graph(6, seed=1), c0=1.0, horizon=1.0, samples=5)
    with pytest.raises(InputError) as err:
        simulate(**kw, method="spectral")
    assert err.value.field == "method" and "adaptive" in err.value.message


def test_spectral_on_a_network_too_large_for_a_dense_schur_form_is_refused_with_the_reason():
    adj = sp.lil_matrix((SPECTRAL_MAX_AGENTS + 1, SPECTRAL_MAX_AGENTS + 1))
    for i in range(1, SPECTRAL_MAX_AGENTS + 1):
        adj[i, i - 1] = 1.0  # a chain: neither circulant nor symmetric
    kw = kwargs(PLANT, "leader-follower", adj.tocsr(), leader=0, horizon=1.0, samples=3)
    with pytest.raises(InputError) as err:
        simulate(**kw, method="spectral")
    assert err.value.field == "method"
    assert f"more than the {SPECTRAL_MAX_AGENTS}" in err.value.message and "Schur" in err.value.message


def nearly_defective(N: int) -> np.ndarray:
    """A directed cycle closed by a link of weight 1e-9: almost a chain, whose Laplacian
    is one Jordan block of size N - 1."""
    adj = np.zeros((N, N))
    adj[np.arange(1, N), np.arange(N - 1)] = 1.0
    adj[0, N - 1] = 1e-9
    return adj


def test_a_nearly_defective_laplacian_has_no_spectral_basis_and_auto_keeps_its_route():
    adj = nearly_defective(70)
    reason = laplacian_modes(sp.csr_matrix(laplacian(adj)))
    assert isinstance(reason, str) and ("condition number" in reason or "lie within" in reason)
    kw = kwargs(PLANT, "leaderless", adj, c=10.0, horizon=1.0, samples=5)
    with pytest.raises(InputError) as err:
        simulate(**kw, method="spectral")
    assert err.value.field == "method" and reason in err.value.message
    n = PLANT.n
    op = closed_loop(PLANT.A, PLANT.B, PLANT.D, PLANT.S, PLANT.K, PLANT.F, PLANT.G[:n], PLANT.G[n:],
                     sp.csr_matrix(laplacian(adj)), 3000.0)
    t = np.linspace(0.0, 1.0, 5)
    choice = choose_route(op, t, "auto", np.inf)
    assert choice.route in ("series", "stiff") and choice.modes is None


# ------------------------------------------------------------------ the time estimate


def test_max_seconds_must_be_a_positive_number():
    assert check_max_seconds(None) == 3600.0 and check_max_seconds(np.inf) == np.inf
    for bad in (0, -1.0, float("nan"), True, "10"):
        with pytest.raises(InputError) as err:
            check_max_seconds(bad)
        assert err.value.field == "max_seconds"


def test_a_run_over_the_time_limit_is_refused_with_the_estimate_and_what_fits():
    kw = problem("undirected", "leaderless", c=10.0)
    with pytest.raises(InputError) as err:
        simulate(**kw, method="series", max_seconds=1e-9)
    message = err.value.message
    assert err.value.field == "max_seconds"
    assert "by the series route" in message and "more than the limit of 1e-09 s" in message
    # nothing fits in a nanosecond, not even a shorter horizon with the same samples
    assert "nor any shorter horizon: fewer samples" in message


def _op(adj: np.ndarray, c: float):
    n = PLANT.n
    return closed_loop(PLANT.A, PLANT.B, PLANT.D, PLANT.S, PLANT.K, PLANT.F, PLANT.G[:n], PLANT.G[n:],
                       sp.csr_matrix(laplacian(adj)), c)


def test_a_suggested_horizon_fits_when_it_is_followed():
    """The refusal's horizon keeps the samples (the command line cannot change them), so
    simulating it is accepted under the same limit; the suggestion is not a ratio that
    the basis's fixed cost would defeat."""
    import re

    op = _op(with_leader(random_digraph(40, seed=5)), 30.0)
    t = np.linspace(0.0, 40.0, 401)
    full = choose_route(op, t, "series", np.inf).estimate.seconds
    limit = full / 8
    with pytest.raises(InputError) as err:
        choose_route(op, t, "series", limit)
    found = re.search(r"a horizon of ([0-9.e+-]+) s would fit by the (\w+) route", err.value.message)
    if found is None:  # another route fits instead: then it is said, and it fits
        route = re.search(r"the (\w+) route would take", err.value.message).group(1)
        assert choose_route(op, t, route, limit).estimate.seconds <= limit
        return
    horizon, route = float(found.group(1)), found.group(2)
    assert 0 < horizon < 40.0
    choice = choose_route(op, np.linspace(0.0, horizon, 401), route, limit)  # no refusal
    assert choice.estimate.seconds <= limit


def chain(N: int) -> np.ndarray:
    """A leader and a path of N - 1 followers: Lbar one Jordan block of size N - 1."""
    adj = np.zeros((N, N))
    adj[np.arange(1, N), np.arange(N - 1)] = 1.0
    return adj


def test_the_spectral_estimate_counts_the_real_blocks():
    """A chain of 32 followers is one block of 32 agents: the estimate with the computed
    modes is far above the guess before them (blocks of 2), and says the block size."""
    op = _op(chain(33), 10.0)
    t = np.linspace(0.0, 4.0, 41)
    modes = laplacian_modes(op.laplacian)
    assert not isinstance(modes, str) and modes.largest_block == 32
    from cdr_design.simulation.estimate import estimate

    guess = estimate(op, "spectral", t, 1.0, "schur")
    real = estimate(op, "spectral", t, 1.0, modes=modes)
    assert real.seconds > 10 * guess.seconds and "blocks of up to 32 agent(s)" in real.detail
    assert choose_route(op, t, "spectral", np.inf).estimate.seconds == pytest.approx(real.seconds)


def test_a_refusal_does_not_offer_the_spectral_route_where_it_would_be_refused():
    op = _op(chain(52), 10.0)  # 51 followers in one Jordan block: no Schur basis
    assert isinstance(laplacian_modes(op.laplacian), str)
    with pytest.raises(InputError) as err:
        choose_route(op, np.linspace(0.0, 4.0, 41), "bdf", 1e-9)
    assert "spectral" not in err.value.message


def test_one_heavy_link_does_not_merge_eigenvalues_that_are_apart():
    """A directed ring of 40 with one link of weight 1e4: ||L||_1 is 1e4, and 1e-3 of it
    would put 39 distinct eigenvalues (least gap about 0.16) in one block; the fine
    tolerance comes first and gives a well-conditioned basis, checked against L."""
    adj = ring(40)
    adj[5, 4] = 1e4
    L = laplacian(adj)
    modes = laplacian_modes(sp.csr_matrix(L))
    assert not isinstance(modes, str), modes
    assert modes.largest_block <= 2 and modes.cond < 100
    V, W = modes.basis, modes.inverse
    assert np.abs(W @ V - np.eye(40)).max() < 1e-9
    D = np.zeros((40, 40))
    for g in modes.groups:
        for k in range(g.count):
            a = g.start + k * g.size
            D[a:a + g.size, a:a + g.size] = g.D[k]
    assert np.abs(L @ V - V @ D).max() <= 1e-12 * np.abs(L).sum(axis=0).max()


def test_an_integer_past_the_float_range_is_refused_as_a_limit():
    with pytest.raises(InputError) as err:
        check_max_seconds(10 ** 400)
    assert err.value.field == "max_seconds" and "too large for a float" in err.value.message


def test_the_time_estimate_refuses_the_1600_ring_by_the_stiff_route_and_accepts_it_spectrally():
    """The paper's system on a directed ring of 1,600 agents at its default c (1.1 / alpha,
    about 142,660): the stiff route would need more substeps than its ladder has and fall
    back to BDF (the issue measured it killed at 900 s); the spectral route simulates it."""
    import cdr_design as cdr
    from conftest import load_config

    doc = load_config("yf22_leaderless")
    N = 1600
    doc["graph"] = {"agents": N, "edges": [[i + 1, (i + 1) % N + 1] for i in range(N)]}
    design = cdr.design(doc)
    assert design.gains["c"] == pytest.approx(142660, rel=1e-3)
    with pytest.raises(InputError) as err:
        design.simulate(method="stiff")
    assert err.value.field == "max_seconds" and "by the stiff route" in err.value.message
    assert "the spectral route would take" in err.value.message
    run = design.simulate(samples=101)
    assert run.method.startswith("spectral: 1600 modes in the unitary DFT")
    assert run.ok and run.rtol < 1e-6  # the contract of every route, with c lambda near 3e5
