"""Parse a spec document (as loaded from YAML) into the frozen data model.

:func:`parse_spec` checks every field and raises :class:`~cdr_design.errors.SpecError`
naming the dotted field path (for example ``system.B``, ``graph.edges[2]``,
``design.c``) and what was expected.  This module reads the top level, ``system`` and
``simulation``; the graph is :mod:`cdr_design.spec.graph_parser`'s, the design
:mod:`cdr_design.spec.design_parser`'s.

Conventions
-----------
* For every *optional* key, ``null`` means the same as leaving the key out.
* Before anything proportional to the number of agents is allocated, the memory
  the design and the spec's own simulation settings would need is checked against
  the machine's (:mod:`cdr_design.spec.limits`).
"""

from __future__ import annotations

import numbers
import os
from typing import Any

import numpy as np

from cdr_design.errors import SpecError
from cdr_design.spec.fields import (horizon as horizon_field, cols, column_hint, describe, fmt, integer, labels,
                                    matrix, real, row_hint, rows, section, square, string)
from cdr_design.spec.model import Graph, SimulationSpec, Spec, System
from cdr_design.spec.design_parser import parse_design
from cdr_design.spec.graph_parser import parse_graph
from cdr_design.spec.limits import check_memory
from cdr_design.spec.table import default, keys, required
from cdr_design.spec.yamlio import load_yaml_file
from cdr_design.rules import MATCHED_RTOL, matched_residual

# ----------------------------------------------------------------------- parts

#: Each section's keys and required keys, in the table's order (which the messages list).
_TOP, _SYSTEM, _GRAPH, _DESIGN, _SIMULATION = (keys(s) for s in ("", "system", "graph", "design", "simulation"))

#: The spec format's keys: the top-level ones, and each section's (a study's dotted paths
#: are checked against these: cdr_design.sweep.study).
TOP_KEYS: tuple[str, ...] = _TOP
SECTION_KEYS: dict[str, tuple[str, ...]] = {"system": _SYSTEM, "graph": _GRAPH, "design": _DESIGN,
                                            "simulation": _SIMULATION}

_DEFAULT_HORIZON, _DEFAULT_SEED, _DEFAULT_TOLERANCE, _DEFAULT_SAMPLES = (
    default(p) for p in ("simulation.horizon", "simulation.seed", "simulation.tolerance", "simulation.samples"))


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

    graph = parse_graph(doc["graph"], limit)
    design = parse_design(doc["design"], system, graph)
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

    What the normalised spec wrote for the user (a key at its default, ``recipe: auto``,
    ``c0: 1`` in adaptive mode) is not the user's: it is dropped before the merge, and so is
    a key that the new ``design.mode`` does not read (``leader`` when a leader-follower spec
    becomes leaderless), unless this call gives it.

    Raises
    ------
    SpecError
        An unknown section, or a value the spec format refuses (named ``design.c``...).
    """
    from cdr_design.spec.table import field

    doc = spec.normalised()
    for key, value in sections.items():
        if key not in TOP_KEYS:
            raise SpecError(key, f"unknown section '{key}'; the spec's sections are {', '.join(TOP_KEYS)}")
        if isinstance(value, dict) and isinstance(doc.get(key), dict):
            old = doc[key]
            if key == "design":
                mode = value.get("mode", old.get("mode"))
                old = {k: v for k, v in old.items() if k == "mode" or not _written_for_the_user(
                    field(f"design.{k}"), v, mode)}
            merged = {**old, **value}
            doc[key] = {k: v for k, v in merged.items() if v is not None}
        else:
            doc[key] = value
    return parse_spec(doc, source=spec.source)


def _written_for_the_user(f, value: Any, mode: Any) -> bool:
    """Whether a normalised design key can go without changing the problem: null, its
    default, or a key that ``mode`` does not read (``Field.modes``)."""
    default_value = getattr(f.default, "value", f.default)
    if value is None or (isinstance(value, (str, int, float)) and not isinstance(value, bool)
                         and value == default_value):
        return True
    return f.modes is not None and mode not in {m.value for m in f.modes}
