"""The one door into the simulator: a certified design's spec and gains, simulated and judged.

:func:`simulate` is what ``cdr.simulate``, ``Design.simulate``, ``cdr-verify`` and the
sweep's workers call.  It validates every option once (method, horizon, samples, x0, w0,
progress, and the memory the run needs), builds the simulator's arrays from the spec and
the gains (:func:`cdr_design.simulation.simulator.simulate`), judges the trajectories
(:func:`cdr_design.simulation.verdicts.verdicts`) and, when a decay verdict fails while
the certificates hold, explains it with the exact decay rate
(:func:`cdr_design.simulation.verdicts.explain`).  Errors name the option as the caller
passed it (``horizon``, ``x0``, ``method``...); the command line renames them to its own
options.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from cdr_design.errors import InputError, SimulationError, SpecError
from cdr_design.simulation.initial import initial_states
from cdr_design.simulation.methods import check_method
from cdr_design.spec import Mode, Spec
from cdr_design.threads import one_blas_thread

__all__ = ["simulate", "simulation_spec", "check_simulation_memory", "simulate_gains"]


def _initial(value: Any, where: str, spec: Spec) -> np.ndarray:
    from cdr_design.spec.parser import initial_states as parse_initial

    if hasattr(value, "__array__") and not isinstance(value, (list, tuple)):  # an array-like
        value = np.asarray(value)
    return parse_initial(value, where, spec.system, spec.graph.N)


def simulation_spec(spec: Spec, *, horizon: Any = None, x0: Any = None, w0: Any = None,
                    samples: Any = None) -> Spec:
    """``spec`` with its ``simulation`` section changed as asked (None: unchanged), each value
    checked by the spec reader's own rule and named by its option (``horizon``, ``x0``...)."""
    from cdr_design.spec.fields import horizon as horizon_rule
    from cdr_design.spec.fields import integer

    changes: dict[str, Any] = {}
    if horizon is not None:
        changes["horizon"] = horizon_rule(horizon, "horizon")
    if samples is not None:
        changes["samples"] = integer(samples, "samples", 2)
    if x0 is not None:
        changes["x0"] = _initial(x0, "x0", spec)
    if w0 is not None:
        changes["w0"] = _initial(w0, "w0", spec)
    if not changes:
        return spec
    return dataclasses.replace(spec, simulation=dataclasses.replace(spec.simulation, **changes))


def check_simulation_memory(spec: Spec, given: bool = False) -> None:
    """Refuse, before simulating, a run that would not fit in this machine's memory (exit 2):
    named ``samples`` when the caller's ``samples=`` asked for the run (``given``), else the
    embedded spec's field."""
    from cdr_design.spec.limits import check_memory
    from cdr_design.spec.model import DEFAULT_SAMPLES

    g, sy, sim = spec.graph, spec.system, spec.simulation
    try:
        named = {"samples_field": "samples", "run": "this simulation"} if given else {}
        check_memory(g.N, g.E, sy.n, sy.s, sim.samples, samples_given=True, default_samples=DEFAULT_SAMPLES, **named)
    except SpecError as exc:
        raise (exc if exc.field == "samples" else exc.under("spec")) from None


class _CallerRaised(BaseException):
    """The caller's progress callback raised: carried through the integrators (which turn a
    numerical failure into a SimulationError) untouched, and re-raised as it was."""

    def __init__(self, error: BaseException):
        super().__init__(error)
        self.error = error


class _Told:
    """The caller's progress callback, its last fraction remembered, its failures its own."""

    def __init__(self, progress):
        self.progress, self.last = progress, None

    def __call__(self, fraction: float) -> None:
        self.last = float(fraction)
        try:
            self.progress(fraction)
        except Exception as exc:  # noqa: BLE001 - any failure of the caller's code is the caller's
            raise _CallerRaised(exc) from exc


def simulate_gains(spec: Spec, gains: dict, method: str = "auto", progress=None, max_seconds: float | None = None):
    """Simulate ``spec``'s closed loop with ``gains`` (a gains document's ``gains`` section
    or ``Design.gains``: lists or arrays), unjudged: the simulator's ``SimulationResult``."""
    from cdr_design.simulation.simulator import simulate as simulate_arrays

    x0, w0 = initial_states(spec)
    fixed = spec.design.mode is not Mode.ADAPTIVE
    try:
        return simulate_arrays(
            mode=spec.design.mode.value, A=spec.system.A, B=spec.system.B, S=spec.system.S,
            F=np.asarray(gains["F"], dtype=float), adjacency=spec.graph.adjacency(),
            K=np.asarray(gains["K"], dtype=float), G_x=np.asarray(gains["G_x"], dtype=float),
            G_w=np.asarray(gains["G_w"], dtype=float), c=gains.get("c") if fixed else None,
            c0=None if fixed else gains.get("c0"),
            leader=spec.design.leader if spec.design.mode is Mode.LEADER_FOLLOWER else None,
            x0=x0, w0=w0, horizon=spec.simulation.horizon, samples=spec.simulation.samples,
            method=method, D=spec.system.D, tolerance=spec.simulation.tolerance, progress=progress,
            max_seconds=max_seconds,
        )
    except RuntimeError as exc:
        raise SimulationError("simulation", f"the integrator failed ({exc})") from None


def simulate(spec: Spec, gains: dict, *, certificates=(), horizon: float | None = None, x0: Any = None,
             w0: Any = None, samples: int | None = None, method: str = "auto", progress=None,
             max_seconds: float | None = None):
    """Simulate the closed-loop network of a certified design and judge it.

    Parameters
    ----------
    spec : Spec
        The problem; its ``simulation`` section gives the defaults of every option.
    gains : mapping
        ``K``, ``F``, ``G_x``, ``G_w`` and ``c`` (or ``c0``): certified, not re-checked here.
    certificates : sequence of Check
        The certificate checks the gains passed (for the explanation of a slow verdict).
    horizon : float, optional
        Seconds to simulate (default ``simulation.horizon``).
    x0, w0 : array_like (N, n) and (N, s), optional
        Initial plant and disturbance states (default: the spec's, or drawn from its
        ``simulation.seed``).  The observers start at zero.
    samples : int, optional
        Output times ``linspace(0, horizon, samples)`` (default ``simulation.samples``).
    method : str
        The integrator, one of :data:`cdr_design.simulation.methods.METHODS`.
    progress : callable, optional
        Told the fraction of the run done, in [0, 1].
    max_seconds : float, optional
        Refuse, before any work, a fixed-gain run whose time estimate is longer
        (:func:`cdr_design.simulation.choice.choose_route`; default
        :data:`~cdr_design.simulation.estimate.DEFAULT_MAX_SECONDS`, ``inf``: no limit).  The
        adaptive design's run (solve_ivp, nonlinear) has no estimate: the limit does not apply.

    Returns
    -------
    SimulationResult
        With ``spec`` (as simulated), ``checks`` (the verdicts), ``explanation`` and ``decay``.

    Raises
    ------
    InputError, SpecError
        A bad option, named as given (``horizon``, ``samples``, ``x0``, ``w0``,
        ``method``, ``progress``, ``max_seconds``), a run too large for this machine's
        memory, or one expected to take longer than ``max_seconds`` (exit 2).
    SimulationError
        The integration failed on valid numbers (exit 1).
    """
    from cdr_design.simulation.decay import decay_rate
    from cdr_design.simulation.verdicts import DECAY_KEYS, explain, transient_verdict, verdicts

    from cdr_design.simulation.choice import check_max_seconds

    check_method(spec.design.mode, method, "method")
    check_max_seconds(max_seconds)
    if progress is not None and not callable(progress):
        raise InputError("progress", f"expected a callable told the fraction done, found {type(progress).__name__}")
    spec = simulation_spec(spec, horizon=horizon, x0=x0, w0=w0, samples=samples)
    check_simulation_memory(spec, given=samples is not None)
    told = _Told(progress) if progress is not None else None
    try:
        with one_blas_thread():
            sim = simulate_gains(spec, gains, method, told, max_seconds)
    except _CallerRaised as raised:  # the caller's own callback failed: its exception, not the integrator's
        raise raised.error from None
    if told is not None and told.last != 1.0:
        progress(1.0)  # every route ends by saying the run is done
    with one_blas_thread():
        judged = verdicts(spec, sim)
        peak = transient_verdict(sim, tuple(certificates))
        judged = judged + ((peak,) if peak is not None else ())
        slow = any(c.failed and c.key in DECAY_KEYS for c in judged)
        decay = decay_rate(spec, gains) if slow else None
    return dataclasses.replace(sim, spec=spec, checks=judged, decay=decay,
                               explanation=explain(spec, tuple(certificates), judged, decay))
