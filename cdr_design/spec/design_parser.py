"""The spec's ``design`` section read into a :class:`~cdr_design.spec.model.DesignSpec`: one
function per key or group of keys, each naming its field (``design.c``, ``design.K``).

A key read in some modes only (``leader``, ``recipe``: leader-follower; ``c``, ``coupling``,
``decay_rate``: the fixed-gain modes) is refused in the others unless it is null, with the
reason; the table (:mod:`cdr_design.spec.table`) records which, for the JSON Schema.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from cdr_design.errors import SpecError
from cdr_design.rules import imaginary_axis_frequencies
from cdr_design.spec.fields import (GAIN_BOUND_RANGE, MAX_DECAY_RATE, MAX_GAIN, MAX_HORIZON, at_most, choice, cols, describe,
                                    did_you_mean, fmt, matrix, positive, real, row_hint, rows, section)
from cdr_design.spec.graph_parser import agent_lookup
from cdr_design.spec.model import (K_CHOICES, CChoice, Coupling, DesignSpec, Graph, KChoice, Mode, ObserverRoute,
                                   Recipe, System)
from cdr_design.spec.table import default, keys, required

__all__ = ["parse_design"]

_FIXED = ", ".join(m.value for m in Mode if m is not Mode.ADAPTIVE)


class _Section:
    """The design section with its mode: what each key's reader needs to know."""

    def __init__(self, sec: dict, mode: Mode):
        self.sec, self.mode = sec, mode

    def get(self, key: str) -> Any:
        return self.sec.get(key)

    def only(self, key: str, allowed: Mode) -> Any:
        """The key's value; refused (unless null) in any mode but ``allowed``."""
        value = self.sec.get(key)
        if value is not None and self.mode is not allowed:
            raise SpecError(f"design.{key}", f"only allowed in {allowed.value} mode (mode is {self.mode.value})")
        return value

    def fixed_gain_only(self, key: str, why: str) -> Any:
        """The key's value; refused (unless null) in adaptive mode, saying ``why``."""
        value = self.sec.get(key)
        if value is not None and self.mode is Mode.ADAPTIVE:
            raise SpecError(f"design.{key}", f"not allowed in adaptive mode: {why}")
        return value


def _leader(d: _Section, graph: Graph) -> int | None:
    raw = d.only("leader", Mode.LEADER_FOLLOWER)
    if d.mode is not Mode.LEADER_FOLLOWER:
        return None
    return 0 if raw is None else agent_lookup(graph._index, graph.agents)(raw, "design.leader", "")


def _feedback(d: _Section, system: System) -> KChoice | np.ndarray:
    raw = d.get("K")
    if raw is None:
        return default("design.K")
    bad = f"expected one of {', '.join(K_CHOICES)} or an m x n matrix, found {describe(raw)}"
    if isinstance(raw, str):
        if raw not in K_CHOICES:
            raise SpecError("design.K", bad + did_you_mean(raw, K_CHOICES))
        return KChoice(raw)
    if not isinstance(raw, (list, tuple, np.ndarray)):
        raise SpecError("design.K", bad)
    n, m = system.n, system.m
    K = matrix(raw, "design.K", "an m x n", row_hint("for a single input", "an m x n"))
    rows(K, "design.K", m, f"(one per input: K is m x n = {m} x {n})")
    cols(K, "design.K", n, f"(one per state: K is m x n = {m} x {n})")
    return K


def _coupling(d: _Section) -> Coupling:
    raw = d.fixed_gain_only("coupling", "there is no fixed c to certify (the coupling gains adapt); it is read in "
                                        f"{_FIXED} mode")
    if raw is None:
        return default("design.coupling")
    return choice(raw, "design.coupling", Coupling, "the route that certifies c")


def _gain(d: _Section, coupling: Coupling) -> float | CChoice | None:
    """``design.c``: a number, ``fastest`` (the exact route's search), or auto / absent (None)."""
    c = d.fixed_gain_only("c", "the coupling gains adapt on their own; c0 is the adaptive-mode knob")
    words = [w.value for w in CChoice]
    if isinstance(c, str):
        if c not in words:
            raise SpecError("design.c", f"expected a coupling gain > 0 or {', '.join(words)}, found {describe(c)}"
                                        f"{did_you_mean(c, words)}")
        c = CChoice(c)
    if c is None or c is CChoice.AUTO:
        return None  # the default; normalised as an omitted key
    if c is CChoice.FASTEST:
        if coupling in (Coupling.LEMMA3, Coupling.SPECTRAL):
            raise SpecError(
                "design.c",
                f"'fastest' searches c for the fastest decay of the error dynamics, and only the exact route "
                f"certifies a decay rate at a chosen c; design.coupling {coupling.value} certifies a lower bound "
                "on c, not a rate at each c. Use design.coupling auto or exact, or give c as a number")
        return c
    return at_most(positive(c, "design.c", f"a coupling gain > 0 or {', '.join(words)}"), "design.c",
                   "a coupling gain", MAX_GAIN)


def _decay_rate(d: _Section) -> float | None:
    raw = d.fixed_gain_only("decay_rate", f"Theorem 5 certifies convergence, not a rate; it is read in {_FIXED} mode")
    if raw is None:
        return None
    beta = real(raw, "design.decay_rate", "a decay rate beta >= 0 (1/s)")
    if beta < 0:
        raise SpecError("design.decay_rate", f"expected a decay rate beta >= 0 (1/s), found {fmt(beta)}")
    return at_most(beta, "design.decay_rate", "a decay rate", MAX_DECAY_RATE)


def _gain_bound(d: _Section) -> float | None:
    raw = d.get("gain_bound")
    if raw is None:
        return None
    lo, hi = GAIN_BOUND_RANGE
    g = positive(raw, "design.gain_bound", "a bound g > 0 on ||G||_2")
    if not lo <= g <= hi:
        raise SpecError("design.gain_bound", f"expected a bound on ||G||_2 between {lo:g} and {hi:g}, found {g:g}")
    return g


def _string_gain(d: _Section, system: System, c) -> float | None:
    """``design.string_gain``: leader-follower only, a number above the floor 1 (Assumption 2's
    S has imaginary-axis eigenvalues, at whose frequencies every follower reproduces its
    neighbour's motion exactly, docs/maths.md M21); it chooses c, so ``c: fastest`` is
    refused beside it."""
    raw = d.only("string_gain", Mode.LEADER_FOLLOWER)
    if raw is None:
        return None
    g = at_most(positive(raw, "design.string_gain", "a bound g > 1 on every per-link gain"), "design.string_gain",
                "a per-link gain bound", MAX_GAIN)
    if g <= 1.0:
        axis = imaginary_axis_frequencies(system.S)
        where = (f"S has eigenvalues on the imaginary axis (omega = {', '.join(f'{w:.4g}' for w in axis)}), where "
                 if axis else "Assumption 2 asks for an S with imaginary-axis eigenvalues, at whose frequencies ")
        raise SpecError("design.string_gain",
                        f"expected a bound above the floor 1, found {fmt(g)}: {where}every follower reproduces its "
                        "neighbour's motion exactly, so no per-link gain is below 1")
    if isinstance(c, CChoice):
        raise SpecError("design.string_gain", "cannot be combined with design.c: fastest (each chooses c); "
                                              "omit design.c, or give it as a number to have it checked")
    return g


def _settle(d: _Section, c) -> float | None:
    """``design.settle``: leader-follower only, seconds > 0; it chooses c, so not with ``c: fastest``."""
    raw = d.only("settle", Mode.LEADER_FOLLOWER)
    if raw is None:
        return None
    T = at_most(positive(raw, "design.settle", "a time T > 0 (s) to the simulation's tolerance"), "design.settle",
                "a settling time", MAX_HORIZON)
    if isinstance(c, CChoice):
        raise SpecError("design.settle", "cannot be combined with design.c: fastest (each chooses c); "
                                         "omit design.c, or give it as a number to have it checked")
    return T


def _initial_gain(d: _Section) -> float | None:
    """``design.c0``: read in adaptive mode only, but accepted (and validated) in every mode:
    the spec contract's own example carries it in a leader-follower spec."""
    raw = d.get("c0")
    if raw is not None:
        return at_most(positive(raw, "design.c0", "a number > 0"), "design.c0", "an initial gain", MAX_GAIN)
    return default("design.c0") if d.mode is Mode.ADAPTIVE else None


def _observer(d: _Section, gain_bound: float | None) -> ObserverRoute:
    raw = d.get("observer")
    route = default("design.observer") if raw is None else choice(
        raw, "design.observer", ObserverRoute, "how the observer's Q of LMI (4) is found")
    if route is ObserverRoute.RICCATI and gain_bound is not None:
        raise SpecError("design.observer",
                        "'riccati' cannot honour design.gain_bound: the bound ||G||_2 <= g is certified by the "
                        "LMI's constraint Q >= I / g (docs/maths.md, M15), which the Riccati solution does not "
                        "impose. Use design.observer lmi or auto with a gain_bound, or drop the gain_bound")
    return route


def parse_design(sec: Any, system: System, graph: Graph) -> DesignSpec:
    """The ``design`` section (``system`` and ``graph`` already read: K's shape, the leader's name)."""
    sec = section(sec, "design", keys("design"), required("design"))
    d = _Section(sec, choice(sec["mode"], "design.mode", Mode))
    # read in the order the messages have always come in, when a section has several faults
    leader = _leader(d, graph)
    K = _feedback(d, system)
    coupling = _coupling(d)
    c = _gain(d, coupling)
    decay_rate = _decay_rate(d)
    gain_bound = _gain_bound(d)
    string_gain = _string_gain(d, system, c)
    settle = _settle(d, c)
    c0 = _initial_gain(d)
    raw_recipe = d.only("recipe", Mode.LEADER_FOLLOWER)
    recipe = default("design.recipe") if raw_recipe is None else choice(raw_recipe, "design.recipe", Recipe)
    return DesignSpec(mode=d.mode, leader=leader, K=K, c=c, c0=c0, recipe=recipe, coupling=coupling,
                      decay_rate=decay_rate, gain_bound=gain_bound, observer=_observer(d, gain_bound),
                      string_gain=string_gain, settle=settle)
