"""The simulator's integrator routes and the observer's routes (LMI, Riccati) at their edges.

Each ``xfail(strict=True)`` test fails today because of the defect its reason names; the
other tests pin behaviours that were checked and hold.

Tolerance of the route comparisons: every route is held to the accuracy contract of
issue 9 against the dense exact expm (1e-6 relative to the largest state over the run).
The series' truncation budget is 1e-9 and what was measured on these cases is 1e-13 to
1e-10, so 1e-8 of the largest state is a wide margin for rounding on any BLAS kernel
while a wrong or missing term (1e-3 and more) cannot pass it.
"""

from __future__ import annotations

from cdr_design.rules import resolvable_growth
from cdr_design.simulation.integrators import BDF_ATOL_SCALE, BDF_RTOL

import io
import re
import json
import warnings

import numpy as np
import pytest
import scipy.sparse as sp
import yaml
from typer.testing import CliRunner

from cdr_design.synthesis import observer_route as orr
from cdr_design.errors import DesignError, SimulationError, SpecError
from cdr_design.simulation import integrators as ig
from cdr_design.simulation.operator import closed_loop
from cdr_design.cli.progress import terminal_progress
from cdr_design.simulation.simulator import simulate
from cdr_design.spec import ObserverRoute, parse_spec, spec_sha256

from conftest import CONFIGS

RTOL = 1e-8  # module docstring


@pytest.fixture(scope="module")
def yf22_gains(docs):
    """The paper's plant and the default design's gains (c = 10 on the paper's graph)."""
    doc = docs["yf22"]
    sysd = doc["spec"]["system"]
    A, B, S, F = (np.array(sysd[k], dtype=float) for k in "ABSF")
    g = doc["gains"]
    return dict(A=A, B=B, S=S, F=F, K=np.array(g["K"], float), G_x=np.array(g["G_x"], float),
                G_w=np.array(g["G_w"], float))


def _chain(N: int, weight: float = 1.0) -> np.ndarray:
    """Leader 0, agent i receives from agent i - 1 (a path: a Jordan block in L)."""
    adj = np.zeros((N, N))
    adj[np.arange(1, N), np.arange(N - 1)] = weight
    return adj


def _run(gains, adj, c, horizon, samples, method, leader=0, seed=0):
    N = adj.shape[0]
    rng = np.random.default_rng(seed)
    return simulate(mode="leaderless" if leader is None else "leader-follower", **gains, adjacency=adj,
                    c=c, c0=None, leader=leader, x0=rng.standard_normal((N, 4)),
                    w0=rng.standard_normal((N, 2)), horizon=horizon, samples=samples, method=method)


def _states(r) -> np.ndarray:
    return np.concatenate([r.x, r.w, r.chi, r.z], axis=2)


def _assert_matches_expm(gains, adj, c, horizon, samples, leader=0, method="series"):
    dense = _run(gains, adj, c, horizon, samples, "expm", leader)
    got = _run(gains, adj, c, horizon, samples, method, leader)
    assert np.abs(_states(got) - _states(dense)).max() <= RTOL * np.abs(_states(dense)).max()
    return got


# ------------------------------------------------------------------ defects (series)


@pytest.mark.numerics
@pytest.mark.parametrize("scale", [1e5, 1e-6])
def test_series_depends_on_c_L_only_not_on_how_it_is_split(yf22_gains, scale):
    """``c L`` is what the closed loop sees: weights times 1e5 with c / 1e5 is the same
    system as the paper's c = 10 on unit weights (which the series handles to 1e-12)."""
    adj = _chain(6, weight=scale)
    _assert_matches_expm(yf22_gains, adj, 10.0 / scale, 5.0, 11)


@pytest.mark.numerics
def test_auto_route_simulates_a_heavy_weight_network(yf22_gains):
    adj = _chain(51, weight=1e5)  # 51 x 12 = 612 states: past EXPM_MAX_STATES
    L = sp.csr_matrix(np.diag(adj.sum(axis=1)) - adj)
    op = closed_loop(yf22_gains["A"], yf22_gains["B"], yf22_gains["B"] @ yf22_gains["F"], yf22_gains["S"],
                     yf22_gains["K"], yf22_gains["F"], yf22_gains["G_x"], yf22_gains["G_w"], L, 1e-4, 0)
    assert ig.choose_integrator(op.states, ig.coupling_strength(op), 1.0) == "series"
    _assert_matches_expm(yf22_gains, adj, 1e-4, 1.0, 3, method="auto")


def test_series_refusal_for_too_many_substeps_says_why(yf22_gains):
    adj = _chain(4, weight=1e6)  # kappa h / 16 = 1e6 x 18 x 0.5 / 16: beyond 2**16 substeps
    with pytest.raises(SimulationError) as info:
        _run(yf22_gains, adj, 1.0, 1.0, 3, "series")
    assert "terms too large" not in str(info.value) and "--method stiff" in str(info.value)


# ------------------------------------------------------------- what holds (series)


@pytest.mark.numerics
def test_series_matches_expm_below_the_stiff_threshold(yf22_gains):
    """c = 300 on a chain (Jordan block in Lbar): 190 substeps per sample, kappa T 2.7e4."""
    got = _assert_matches_expm(yf22_gains, _chain(5), 300.0, 5.0, 11)
    substeps = int(re.search(r"(\d+) step\(s\)", got.method).group(1))
    assert substeps > 100  # the case exercises many substeps per sample


@pytest.mark.numerics
def test_series_matches_expm_with_a_large_in_degree_spread(yf22_gains):
    """Followers 1..18 receive from the leader only; the last from everyone (in-degree 19)."""
    N = 20
    adj = np.zeros((N, N))
    adj[1:, 0] = 1.0
    adj[N - 1, 1:N - 1] = 1.0
    _assert_matches_expm(yf22_gains, adj, 1.0, 5.0, 26)


@pytest.mark.numerics
@pytest.mark.parametrize("horizon, samples", [(1e-3, 2), (50.0, 2), (1e-3, 40)])
def test_series_matches_expm_at_extreme_sample_steps(yf22_gains, horizon, samples):
    """Two samples over 50 s (563 substeps in one output step) and tiny steps."""
    _assert_matches_expm(yf22_gains, _chain(5), 10.0, horizon, samples)


@pytest.mark.numerics
@pytest.mark.parametrize("adj, leader", [(np.zeros((1, 1)), 0), (np.array([[0.0, 0.0], [1.0, 0.0]]), 0),
                                         (np.array([[0.0, 1.0], [1.0, 0.0]]), None)])
def test_series_matches_expm_on_the_smallest_networks(yf22_gains, adj, leader):
    got = _assert_matches_expm(yf22_gains, adj, 10.0, 5.0, 11, leader=leader)
    if leader is not None:
        assert np.all(got.chi[:, leader] == 0.0) and np.all(got.z[:, leader] == 0.0)


def test_choose_integrator_at_its_thresholds():
    T = ig.SERIES_MAX_STRENGTH_TIME
    assert ig.choose_integrator(ig.EXPM_MAX_STATES, 1e9, 1.0) == "expm"
    assert ig.choose_integrator(ig.EXPM_MAX_STATES + 1, T, 1.0) == "series"
    assert ig.choose_integrator(ig.EXPM_MAX_STATES + 1, T * (1 + 1e-12), 1.0) == "stiff"
    assert ig.choose_integrator(ig.EXPM_MAX_STATES + 1, 0.0, 1e300) == "series"


def test_series_on_absurd_numbers_is_exit_one_not_a_hang(yf22_gains):
    """A coupling of 1e300 is refused before any squaring (a SimulationError naming the route)."""
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")
        with pytest.raises(SimulationError, match="series integration failed"):
            _run(yf22_gains, _chain(3), 1e300, 1.0, 3, "series")


# --------------------------------------------------------------------- CLI / progress


def test_forcing_an_lti_method_on_the_adaptive_design_is_exit_two(docs, tmp_path):
    from cdr_design.cli.verify import app

    path = tmp_path / "g.json"
    path.write_text(json.dumps(docs["yf22_adaptive"]))
    res = CliRunner().invoke(app, [str(path), "--method", "series", "-q", "--save", str(tmp_path / "t.npz")])
    assert res.exit_code == 2
    assert "--method" in res.output and "expected auto, found series" in res.output
    assert "Traceback" not in res.output and not (tmp_path / "t.npz").exists()


def test_progress_is_silent_on_a_stream_that_is_not_a_terminal():
    stream = io.StringIO()
    with terminal_progress("x", stream=stream, delay=0.0, interval=0.0) as progress:
        assert progress is None
    assert stream.getvalue() == ""

    class Tty(io.StringIO):
        def isatty(self):
            return True

    tty = Tty()
    with terminal_progress("sim", stream=tty, delay=0.0, interval=0.0) as progress:
        progress(0.5)
        assert "sim:  50%" in tty.getvalue()
    assert tty.getvalue().endswith("\r")  # erased on the way out
    quiet = Tty()
    with terminal_progress("sim", stream=quiet, quiet=True) as progress:
        assert progress is None


# ---------------------------------------------------------------------- observer route


def _yf22_spec(**design) -> dict:
    doc = yaml.safe_load((CONFIGS / "yf22.yaml").read_text())
    doc["design"].update(design)
    return doc


@pytest.mark.parametrize("value", [True, False, "RICCATI", "Lmi", 1, [], "", " riccati"])
def test_observer_key_refuses_anything_but_the_three_lowercase_names(value):
    with pytest.raises(SpecError) as info:
        parse_spec(_yf22_spec(observer=value))
    assert info.value.field == "design.observer" and "auto, lmi, riccati" in str(info.value)


def test_observer_key_hash_is_unchanged_by_an_explicit_auto_and_changed_by_a_route():
    absent = spec_sha256(parse_spec(_yf22_spec()))
    assert spec_sha256(parse_spec(_yf22_spec(observer="auto"))) == absent
    lmi, ric = (spec_sha256(parse_spec(_yf22_spec(observer=v))) for v in ("lmi", "riccati"))
    assert len({absent, lmi, ric}) == 3
    assert parse_spec(_yf22_spec(observer="riccati")).normalised()["design"]["observer"] == "riccati"


def test_riccati_with_a_gain_bound_is_refused_naming_the_key():
    with pytest.raises(SpecError) as info:
        parse_spec(_yf22_spec(observer="riccati", gain_bound=5.0))
    assert info.value.field == "design.observer" and "gain_bound" in str(info.value)


def test_auto_switches_route_between_orders_24_and_25():
    assert orr.choose_observer_route(ObserverRoute.AUTO, 24, None).route is ObserverRoute.LMI
    assert orr.choose_observer_route(ObserverRoute.AUTO, 25, None).route is ObserverRoute.RICCATI
    assert orr.choose_observer_route(ObserverRoute.AUTO, 25, 3.0).route is ObserverRoute.LMI
    assert orr.choose_observer_route(ObserverRoute.LMI, 200, None).route is ObserverRoute.LMI


def _observable_pair(n: int, seed: int):
    """``A_H = [[A, D], [0, S]]``, ``H = [I, 0]`` (the structure the observer assumes: its
    G_x = H Q^-1 H' is stored symmetric), two oscillator modes, D dense (observable)."""
    rng = np.random.default_rng(seed)
    s = 4
    S = np.zeros((s, s))
    S[0, 1], S[1, 0], S[2, 3], S[3, 2] = 1.0, -1.0, 2.0, -2.0
    A_H = np.zeros((n + s, n + s))
    A_H[:n, :n] = rng.standard_normal((n, n)) / np.sqrt(n) - 0.5 * np.eye(n)
    A_H[:n, n:] = rng.standard_normal((n, s))
    A_H[n:, n:] = S
    H = np.hstack([np.eye(n), np.zeros((n, s))])
    return A_H, H


def test_auto_falls_back_to_the_lmi_and_says_so_when_riccati_does_not_certify(monkeypatch):
    def refuses(A_H, H, *, decay_rate=0.0):
        raise DesignError("", "test: margins within rounding")

    monkeypatch.setattr(orr, "riccati_design", refuses)
    A_H, H = _observable_pair(21, 1)  # k = 25
    got = orr.design_observer(A_H, H, ObserverRoute.AUTO)
    assert got.choice.route is ObserverRoute.RICCATI and got.route is ObserverRoute.LMI
    assert "test: margins within rounding" in got.fallback and "auto solved the LMI" in got.fallback
    assert got.observer.solver in ("SCS", "CLARABEL") and got.observer.rate > 0
    with pytest.raises(DesignError) as info:
        orr.design_observer(A_H, H, ObserverRoute.RICCATI)
    assert info.value.field == "design.observer" and "test: margins within rounding" in str(info.value)


@pytest.mark.parametrize("rate", [None, 2.0])
def test_a_riccati_design_is_verified_without_cvxpy_and_proven_exactly(tmp_path, rate):
    """design.observer riccati (with and without a decay rate) on the paper's plant: the
    document says riccati, cdr-verify re-checks it and --exact proves it."""
    from cdr_design.cli.verify import app
    from cdr_design.pipeline import design

    extra = {"observer": "riccati"} | ({} if rate is None else {"decay_rate": rate})
    spec = _yf22_spec(**extra)
    spec["design"].pop("c")
    doc = design(parse_spec(spec)).document()
    assert doc["margins"]["observer_route"]["route"] == "riccati"
    path = tmp_path / "g.json"
    path.write_text(json.dumps(doc))
    res = CliRunner().invoke(app, [str(path), "--certificates-only", "--exact"])
    assert res.exit_code == 0, res.output
    assert "VERIFIED" in res.output


def _k25_spec(**design) -> dict:
    """A leader-follower spec with n + s = 21 + 4 = 25: auto's Riccati side of the boundary."""
    rng = np.random.default_rng(3)
    n, s, m = 21, 4, 2
    A = rng.standard_normal((n, n)) / np.sqrt(n) - np.eye(n)
    S = np.zeros((s, s))
    S[0, 1], S[1, 0], S[2, 3], S[3, 2] = 1.0, -1.0, 2.0, -2.0
    return dict(name="k25", system=dict(A=A.round(3).tolist(), B=rng.standard_normal((n, m)).round(3).tolist(),
                                        S=S.tolist(), F=rng.standard_normal((m, s)).round(3).tolist()),
                graph=dict(agents=3, edges=[[1, 2], [2, 3]]),
                design=dict(mode="leader-follower", leader=1, K="auto", **design), simulation=dict(horizon=10))


def test_the_document_and_report_tell_which_route_produced_q_after_a_fallback(monkeypatch, tmp_path):
    """auto at k = 25 whose Riccati Q does not certify: the LMI's Q is used, and the
    document, the notes and the report say so; cdr-verify accepts the document."""
    from cdr_design.certify.verify import check_gains
    from cdr_design.pipeline import design
    from cdr_design.report import format_report

    plain = design(parse_spec(_k25_spec())).document()["margins"]["observer_route"]
    assert (plain["requested"], plain["route"]) == ("auto", "riccati") and "fallback" not in plain

    def refuses(A_H, H, *, decay_rate=0.0):
        raise DesignError("", "test: margins within rounding")

    monkeypatch.setattr(orr, "riccati_design", refuses)
    d = design(parse_spec(_k25_spec()))
    route = d.document()["margins"]["observer_route"]
    assert route["route"] == "lmi" and route["requested"] == "auto" and "test: margins" in route["fallback"]
    assert any(n.startswith("design.observer auto:") for n in d.notes)
    assert "lmi: " in format_report(d) and "fell back to the LMI" in format_report(d)
    path = tmp_path / "g.json"
    path.write_text(json.dumps(d.document()))
    assert not [c.key for c in check_gains(path, None).checks if c.failed]


def test_an_scs_answer_that_does_not_recheck_is_solved_again_with_clarabel(monkeypatch):
    from cdr_design.synthesis import observer_sdp as ob

    real = ob._margin_sdp
    asked: list[str] = []

    def scs_is_wrong(A_H, H, beta, g_target, solver):
        asked.append(solver)
        Q, mu, status = real(A_H, H, beta, g_target, solver)
        return (-Q if solver == "SCS" else Q), mu, status

    monkeypatch.setattr(ob, "_margin_sdp", scs_is_wrong)
    A_H, H = _observable_pair(21, 2)  # k = 25 > CLARABEL_MAX_ORDER: SCS first
    got = ob.lmi_observer(A_H, H)
    assert asked == ["SCS", "CLARABEL"] and got.solver == "CLARABEL" and got.rate > 0


def test_riccati_meets_a_large_decay_rate_on_the_papers_observer_pair(docs):
    """M3: the Riccati solution on A_H + beta I certifies (4) at beta: measured up to 300
    (where the LMI's Q no longer re-checks; at 1000 both routes' margins are within rounding)."""
    from cdr_design.synthesis.riccati import riccati_design

    sysd = docs["yf22"]["spec"]["system"]
    A, B, S, F = (np.array(sysd[k], dtype=float) for k in "ABSF")
    n, s = A.shape[0], S.shape[0]
    A_H = np.block([[A, B @ F], [np.zeros((s, n)), S]])
    H = np.hstack([np.eye(n), np.zeros((n, s))])
    for beta in (10.0, 300.0):
        got = riccati_design(A_H, H, decay_rate=beta)
        assert got.method == "riccati" and got.rate >= beta


def test_riccati_requested_whose_q_does_not_certify_is_exit_one_naming_the_key(monkeypatch):
    from cdr_design.pipeline import design

    def refuses(A_H, H, *, decay_rate=0.0):
        raise DesignError("", "test: margins within rounding")

    monkeypatch.setattr(orr, "riccati_design", refuses)
    with pytest.raises(DesignError) as info:
        design(parse_spec(_k25_spec(observer="riccati")))
    assert info.value.field == "design.observer" and "Use design.observer lmi or auto" in str(info.value)


# ------------------------------------------------------------------ Ctrl-C / outputs


def _write_gains(docs, tmp_path) -> str:
    path = tmp_path / "yf22.json"
    path.write_text(json.dumps(docs["yf22"]))
    return str(path)


def test_no_progress_line_when_stderr_is_not_a_terminal(docs, tmp_path, monkeypatch, capsys):
    """Even with the delay and interval at zero (every sample would report): nothing on a pipe."""
    import sys

    import cdr_design.cli.progress as progress
    from cdr_design.cli.verify import main

    monkeypatch.setattr(progress, "DELAY", 0.0)
    monkeypatch.setattr(progress, "INTERVAL", 0.0)
    monkeypatch.setattr(sys, "argv", ["cdr-verify", _write_gains(docs, tmp_path), "--horizon", "5"])
    with pytest.raises(SystemExit):
        main()
    out = capsys.readouterr()
    assert "simulating" not in out.err and "%" not in out.err and "\r" not in out.err


def test_ctrl_c_while_writing_keeps_the_previous_runs_figures(docs, tmp_path, monkeypatch, capsys):
    import sys

    import cdr_design.simulation.plots as plots
    from cdr_design.cli.verify import main
    from cdr_design.files import write_bytes_atomic

    def first_figure_then_interrupt(spec, sim, folder, out):
        out.add(write_bytes_atomic(folder / "fig1_first_state.png", lambda fh: fh.write(b"new"), "--plots"))
        raise KeyboardInterrupt

    figs = tmp_path / "figs"
    figs.mkdir()
    (figs / "fig1_first_state.png").write_bytes(b"previous run")
    monkeypatch.setattr(plots, "write_figures", first_figure_then_interrupt)
    monkeypatch.setattr(sys, "argv", ["cdr-verify", _write_gains(docs, tmp_path), "--plots", str(figs), "-q"])
    with pytest.raises(SystemExit) as exc:
        main()
    assert exc.value.code == 130
    assert (figs / "fig1_first_state.png").read_bytes() == b"previous run"
    assert sorted(p.name for p in figs.iterdir()) == ["fig1_first_state.png"]  # no backup left behind


# ------------------------------------------------------- unstable plant (the leader diverges)


@pytest.fixture(scope="module")
def unstable_lf(tmp_path_factory):
    """The paper's formation with A[0, 0] = +0.5: a valid leader-follower design (Theorem 6
    needs no stable A), whose leader takes no control and diverges like e^(0.5 t)."""
    from cdr_design.pipeline import design

    spec = yaml.safe_load((CONFIGS / "yf22.yaml").read_text())
    spec["system"]["A"][0][0] = 0.5
    doc = design(parse_spec(spec)).document()
    path = tmp_path_factory.mktemp("unstable") / "g.json"
    path.write_text(json.dumps(doc))
    sysd, g = doc["spec"]["system"], doc["gains"]
    gains = {k: np.array(sysd[k], dtype=float) for k in "ABSF"}
    gains.update({k: np.array(g[k], dtype=float) for k in ("K", "G_x", "G_w")})
    adj = np.zeros((5, 5))
    for e in doc["spec"]["graph"]["edges"]:
        adj[int(e[1]) - 1, int(e[0]) - 1] = e[2] if len(e) > 2 else 1.0
    return dict(path=path, gains=gains, adj=adj, c=g["c"])


class _Budget(Exception):
    """Raised by the progress callback once the integrator has evaluated too often."""


@pytest.mark.xfail(strict=True, reason=(
    f"BDF (rtol {BDF_RTOL:g}, atol {BDF_ATOL_SCALE:g} x max |y0|) grinds on ever smaller steps once a "
    "diverging leader's states pass what its absolute tolerance resolves, long before the growth stop "
    f"(rules.resolvable_growth(1e-3, {BDF_RTOL:g}) = {resolvable_growth(1e-3, BDF_RTOL):g} times the "
    "initial size) ends the run: more than 5,000 evaluations over the spec's 40 s on 5 agents. BDF is the "
    "stiff route's fallback and --method bdf only (auto takes the rational propagator)"))
def test_stiff_route_on_a_diverging_leader_stops_or_finishes(unstable_lf):
    calls = 0

    def budget(_fraction):
        nonlocal calls
        calls += 1
        if calls > 5_000:  # a count of evaluations, not a time: 10 s took 2,000 at rtol 1e-8
            raise _Budget

    rng = np.random.default_rng(0)
    try:
        simulate(mode="leader-follower", **unstable_lf["gains"], adjacency=unstable_lf["adj"],
                 c=unstable_lf["c"], c0=None, leader=0, x0=rng.standard_normal((5, 4)),
                 w0=rng.standard_normal((5, 2)), horizon=40.0, samples=41, method="bdf", progress=budget)
    except SimulationError:
        pass  # stopped, saying why: what the adaptive design does


def test_an_overflowing_fixed_gain_run_is_not_judged_on_nan(unstable_lf):
    from cdr_design.cli.verify import app

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = CliRunner().invoke(app, [str(unstable_lf["path"]), "-q", "--horizon", "2000"])
    assert res.exit_code == 1  # holds today: the run fails
    assert not re.search(r"\bnan\b", res.output, re.IGNORECASE)


def test_a_diverging_leader_over_the_specs_horizon_is_judged_with_an_explanation(unstable_lf):
    """Over 40 s (growth 1e9) the default route (expm) runs, fails consensus and says the
    disagreement is not resolvable at that growth: exit 1, numbers, no NaN."""
    from cdr_design.cli.verify import app

    res = CliRunner().invoke(app, [str(unstable_lf["path"]), "-q"])
    assert res.exit_code == 1 and "not resolvable" in res.output
    assert not re.search(r"\bnan\b", res.output, re.IGNORECASE)
