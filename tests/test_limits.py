"""The memory limit: refused at parse time, before anything of size N is allocated,
with the estimate and the available memory in the message; the defaults cover the
100,000-agent formation; the estimate is not below what a simulation really uses."""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest
from typer.testing import CliRunner

from cdr_design.errors import SpecError
from cdr_design.spec import limits, parse_spec
from cdr_design.spec.limits import (FLOAT_BYTES, SIMULATION_COPIES, available_memory, check_memory,
                                    estimate_memory, format_bytes)
from cdr_design.spec.model import DEFAULT_SAMPLES

GB = 10**9


@pytest.fixture
def machine(monkeypatch):
    """A machine with 16 GB available, whatever this one has."""
    monkeypatch.setattr(limits, "available_memory", lambda: 16 * GB)


def _refused(doc) -> SpecError:
    with pytest.raises(SpecError) as info:
        parse_spec(doc)
    return info.value


def test_the_100000_agent_formation_fits_with_default_settings():
    est = estimate_memory(100_000, 200_000, 4, 2, DEFAULT_SAMPLES)
    # one copy of the trajectories: 401 samples x 100,000 agents x 12 states x 8 bytes
    assert est.trajectory == 401 * 100_000 * 12 * 8
    # this project's machine has about 23 GB available: the formation takes at most 70% of 20 GB
    assert est.design + est.simulation < 0.7 * 20 * GB
    assert est.design < 1 * GB  # cdr-design itself: O(N + E)
    assert check_memory(100_000, 200_000, 4, 2, DEFAULT_SAMPLES, samples_given=False,
                        default_samples=DEFAULT_SAMPLES, available=20 * GB) == est


def test_the_boundary_is_the_estimate():
    est = estimate_memory(1000, 3000, 4, 2, 5000)
    need = est.design + est.simulation
    check_memory(1000, 3000, 4, 2, 5000, samples_given=True, default_samples=401, available=need)
    with pytest.raises(SpecError) as info:
        check_memory(1000, 3000, 4, 2, 5000, samples_given=True, default_samples=401,
                     available=need - 1)
    assert info.value.field == "simulation.samples"
    assert f"need an estimated {format_bytes(need)}" in info.value.message


def test_a_billion_samples_are_refused_at_parse_time(yf22_doc, machine):
    yf22_doc["simulation"]["samples"] = 1_000_000_000
    err = _refused(yf22_doc)
    assert err.field == "simulation.samples"
    # 1e9 samples x 5 agents x 12 states x 8 bytes = 480 GB, held about 3 times
    need = 1_000_000_000 * 5 * 12 * FLOAT_BYTES * SIMULATION_COPIES
    assert err.message.startswith("1,000,000,000 samples of 5 agents and 5 edges need an estimated "
                                  f"{format_bytes(need)} for the simulation that cdr-verify runs "
                                  "with this spec's own settings")
    assert "(available: 16 GB)" in err.message
    assert "the default 401 fits" in err.message


def test_a_hundred_million_agents_are_refused_before_any_allocation(yf22_doc, machine):
    yf22_doc["graph"]["agents"] = 100_000_000
    tracemalloc.start()
    try:
        err = _refused(yf22_doc)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 20 * 10**6, f"{peak / 1e6:.0f} MB allocated before the refusal"
    assert err.field == "graph.agents"
    est = estimate_memory(100_000_000, 5, 4, 2, DEFAULT_SAMPLES)
    assert err.message.startswith(f"100,000,000 agents and 5 edges need an estimated "
                                  f"{format_bytes(est.design)} for the design")
    assert "(available: 16 GB)" in err.message and "O(N + E)" in err.message


def test_the_simulation_alone_blames_the_network_when_the_default_would_not_fit(yf22_doc, monkeypatch):
    N = 1_000_000
    est = estimate_memory(N, 5, 4, 2, DEFAULT_SAMPLES)
    monkeypatch.setattr(limits, "available_memory", lambda: est.design + est.simulation // 2)
    yf22_doc["graph"]["agents"] = N
    err = _refused(yf22_doc)
    assert err.field == "graph.agents"
    assert "for the simulation that cdr-verify runs with this spec's own settings" in err.message
    assert f"the design alone would need {format_bytes(est.design)}" in err.message


def test_many_edges_blame_the_edges():
    with pytest.raises(SpecError) as info:
        check_memory(10, 10**9, 4, 2, 401, samples_given=False, default_samples=401, available=GB)
    assert info.value.field == "graph.edges"


def test_an_adjacency_is_checked_with_its_own_count(yf22_doc, monkeypatch):
    monkeypatch.setattr(limits, "available_memory", lambda: 1000)
    del yf22_doc["graph"]["agents"], yf22_doc["graph"]["edges"]
    yf22_doc["graph"]["adjacency"] = [[0, 1], [1, 0]]
    err = _refused(yf22_doc)
    assert err.field == "graph.agents" and err.message.startswith("2 agents and 0 edges")


def test_unknown_available_memory_refuses_nothing(yf22_doc, monkeypatch):
    monkeypatch.setattr(limits, "available_memory", lambda: None)
    yf22_doc["simulation"]["samples"] = 10**12
    assert parse_spec(yf22_doc).simulation.samples == 10**12


def test_available_memory_is_memavailable():
    with open("/proc/meminfo") as fh:
        kb = next(int(line.split()[1]) for line in fh if line.startswith("MemAvailable:"))
    got = available_memory()
    # both read a moving value: the same to within 10% of it (or 200 MB)
    assert abs(got - kb * 1024) <= max(0.1 * kb * 1024, 200e6)


def test_the_estimate_covers_a_real_simulation(config_designs):
    """tracemalloc peak of simulating and judging the leaderless YF-22 example with
    20,001 samples (the trajectories dominate) lies between one copy of the
    trajectories and the estimate.  (Leaderless: the leader-follower verdict
    recomputes expm at every sample, which is slow under tracemalloc.)"""
    from cdr_design.simulation.initial import initial_states
    from cdr_design.simulation.simulator import simulate
    from cdr_design.simulation.verdicts import verdicts

    d = config_designs["yf22_leaderless"]
    spec, gains = d.spec, d.document()["gains"]
    samples = 20_001
    x0, w0 = initial_states(spec)
    tracemalloc.start()
    try:
        sim = simulate(mode="leaderless", A=spec.system.A, B=spec.system.B, S=spec.system.S,
                       F=np.array(gains["F"]), adjacency=spec.graph.adjacency(), K=np.array(gains["K"]),
                       G_x=np.array(gains["G_x"]), G_w=np.array(gains["G_w"]), c=gains["c"], c0=None,
                       leader=None, x0=x0, w0=w0, horizon=40.0, samples=samples)
        verdicts(spec, sim)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    est = estimate_memory(spec.graph.N, spec.graph.E, spec.system.n, spec.system.s, samples)
    print(f"peak {peak / est.trajectory:.2f} x one copy of the trajectories; estimate {est.simulation / est.trajectory:.2f} x")
    assert est.trajectory < peak <= est.simulation, (peak, est)


def test_the_expm_bound_is_the_simulators():
    from cdr_design.simulation.simulator import EXPM_MAX_STATES

    assert limits.EXPM_STATES == EXPM_MAX_STATES


@pytest.mark.parametrize("count, text", [(53e9, "53 GB"), (1.5e12, "1.5 TB"), (640e6, "640 MB"),
                                         (999, "999 bytes"), (2.5e3, "2.5 kB")])
def test_format_bytes(count, text):
    assert format_bytes(count) == text


def test_cli_refuses_with_exit_2(tmp_path, machine):
    import yaml

    from cdr_design.cli.design import app
    from conftest import load_config

    doc = load_config("yf22")
    doc["simulation"]["samples"] = 1_000_000_000
    spec = tmp_path / "spec.yaml"
    spec.write_text(yaml.safe_dump(doc))
    result = CliRunner().invoke(app, [str(spec), "-o", str(tmp_path / "g.json")])
    assert result.exit_code == 2
    assert "cdr-design: error: simulation.samples: 1,000,000,000 samples of 5 agents" in result.output
    assert not (tmp_path / "g.json").exists()
