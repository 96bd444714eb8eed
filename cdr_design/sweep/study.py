"""The study file of ``cdr-sweep``: what to vary, over which base spec, and what to measure.

A study is YAML (read by the spec's strict loader: duplicate keys refused, ``1e-3`` a
number)::

    name: formation-growth            # optional
    description: c_min against N      # optional
    base: configs/yf22.yaml           # a spec, relative to the study file
    vary:                             # the cartesian product of these, in order
      graph:                          # generated graphs replace base.graph
        family: formation             # ring | path | star | formation | erdos_renyi | small_world | base
        agents: [10, 100, 1000]       # an integer or a list (not with family base)
        seeds: {from: 0, to: 19}      # an integer, a list, or {from, to} inclusive (random families)
        in_degree: 3                  # family parameters: a value or a list of values
        undirected: false             # default: true in adaptive mode (Assumption 5), else false
      failures: each_edge             # none | each_edge | {random: K, seeds: ...}: links removed
      design.c: [auto, fastest]       # any dotted spec path, with a list of values
    measure: [design, certificates]   # and simulate, exact

``parse_study`` checks all of it and raises :class:`~cdr_design.errors.SpecError`
naming the field (``vary.graph.family``, ``vary.design.x``, ``measure[2]``) before
anything is run or written.  The expansion into points is :mod:`cdr_design.sweep.points`.

Decisions (the README's study contract says the same):

* ``failures`` depends on the graph, so it is expanded with the graph whatever its
  place in ``vary``; the other entries nest in file order, the last varying fastest.
* A generated graph names its agents 1..N with agent 1 the root; in leader-follower
  mode the leader becomes agent 1, and the base's ``simulation.x0`` and ``w0`` (sized
  for the base's N) are dropped, so the initial states come from ``simulation.seed``.
* Dotted paths name a key of the spec format (``design.c``, ``system.S``,
  ``simulation.horizon``, ``name``); ``graph.*`` is varied through ``vary.graph``.
* A value repeated in one list would be the same point twice: refused.
"""

from __future__ import annotations

import itertools
import json
import numbers
from dataclasses import dataclass

from cdr_design.spec.model import Word
from pathlib import Path
from typing import Any

from cdr_design.errors import SpecError
from cdr_design.spec import Mode, Spec, parse_spec
from cdr_design.spec.fields import describe, did_you_mean, integer, section, string
from cdr_design.spec.parser import SECTION_KEYS, TOP_KEYS
from cdr_design.spec.yamlio import load_yaml_file
from cdr_design.sweep import graphs

__all__ = ["by_value", "Measure", "GraphAxis", "Failures", "FailureKind", "PathAxis", "Study", "parse_study",
           "load_study", "BASE_FAMILY", "MAX_SEEDS"]

_TOP = ("name", "description", "base", "vary", "measure")
_GRAPH = ("family", "agents", "seeds", "undirected")
_RANDOM_FAILURES = ("random", "seeds")

#: The family that keeps the base spec's own graph.
BASE_FAMILY = "base"
#: Most seeds (or points of one list) a study may ask for: beyond it a typo such as
#: ``to: 1e9`` would try to expand a billion points before saying anything.
MAX_SEEDS = 1_000_000


class Measure(Word):
    """What each point runs (``design`` always; the rest when listed)."""

    DESIGN = "design"
    CERTIFICATES = "certificates"
    SIMULATE = "simulate"
    EXACT = "exact"


class FailureKind(Word):
    NONE = "none"
    EACH_EDGE = "each_edge"
    RANDOM = "random"


@dataclass(frozen=True)
class GraphAxis:
    """``vary.graph``: a family, its sizes, seeds and parameter sets.

    ``combos`` holds each combination of the parameters' values (defaults filled, in
    the family's parameter order); ``listed`` names the parameters given as lists
    (they become columns)."""

    family: str
    agents: tuple[int, ...]
    seeds: tuple[int, ...]
    undirected: bool
    combos: tuple[tuple[tuple[str, Any], ...], ...]
    listed: tuple[str, ...]

    @property
    def random(self) -> bool:
        return self.family in graphs.RANDOM


@dataclass(frozen=True)
class Failures:
    """``vary.failures``: none, each link once, or ``count`` random links per seed."""

    kind: FailureKind
    count: int = 0
    seeds: tuple[int, ...] = ()


@dataclass(frozen=True)
class PathAxis:
    """A dotted spec path and its values (as loaded from YAML)."""

    path: str
    values: tuple


@dataclass(frozen=True)
class Study:
    """A checked study: its base spec (document and parsed), its axes and measures."""

    source: str
    name: str
    description: str | None
    base_path: Path
    base_document: dict
    base: Spec
    graph: GraphAxis | None
    failures: Failures
    paths: tuple[PathAxis, ...]
    measures: tuple[Measure, ...]
    order: tuple[str, ...]  # the vary keys in file order
    document: dict  # the study as written (for study.json)

    @property
    def mode(self) -> Mode:
        return self.base.design.mode

    def measured(self, measure: Measure) -> bool:
        return measure in self.measures


def _values(value: Any, where: str) -> tuple:
    """A non-empty list of values, none repeated (a scalar is refused: say it as a list)."""
    if not isinstance(value, list):
        raise SpecError(where, f"expected a list of values, found {describe(value)}")
    if not value:
        raise SpecError(where, "expected a non-empty list of values, found an empty list")
    if len(value) > MAX_SEEDS:
        raise SpecError(where, f"expected at most {MAX_SEEDS} values, found {len(value)}")
    seen: dict[str, int] = {}
    for k, v in enumerate(value):
        text = json.dumps(by_value(v), sort_keys=True, default=repr)
        if text in seen:
            raise SpecError(f"{where}[{k}]", f"repeats {where}[{seen[text]}] ({json.dumps(v, default=repr)}): "
                                             "the same point twice")
        seen[text] = k
    return tuple(value)


def by_value(value: Any) -> Any:
    """A value as the spec reads it, for comparing and hashing: ``10`` and ``10.0`` are one
    number (integers beyond 2^53 stay exact, so no two of them merge); a boolean is not a
    number; lists and mappings element by element."""
    if isinstance(value, bool):
        return value
    if isinstance(value, int):
        return float(value) if abs(value) < 2 ** 53 else value
    if isinstance(value, list):
        return [by_value(v) for v in value]
    if isinstance(value, dict):
        return {str(k): by_value(v) for k, v in value.items()}
    return value


def _integers(value: Any, where: str, minimum: int) -> tuple[int, ...]:
    """An integer, a list of integers, or ``{from, to}`` (inclusive)."""
    if isinstance(value, dict):
        sec = section(value, where, ("from", "to"), ("from", "to"))
        lo = integer(sec["from"], f"{where}.from", minimum)
        hi = integer(sec["to"], f"{where}.to", minimum)
        if lo > hi:
            raise SpecError(where, f"expected from <= to, found from = {lo} > to = {hi}")
        if hi - lo + 1 > MAX_SEEDS:
            raise SpecError(where, f"expected at most {MAX_SEEDS} values, found {hi - lo + 1}")
        return tuple(range(lo, hi + 1))
    if isinstance(value, list):
        items = _values(value, where)
        return tuple(integer(v, f"{where}[{k}]", minimum) for k, v in enumerate(items))
    if isinstance(value, numbers.Integral) and not isinstance(value, bool):
        return (integer(value, where, minimum),)
    raise SpecError(where, f"expected an integer >= {minimum}, a list of them, or {{from, to}}, "
                           f"found {describe(value)}")


def _graph(value: Any, mode: Mode) -> GraphAxis | None:
    where = "vary.graph"
    if not isinstance(value, dict):
        raise SpecError(where, f"expected a mapping with keys family, agents, seeds and the family's "
                               f"parameters, found {describe(value)}")
    family = value.get("family")
    choices = graphs.FAMILIES + (BASE_FAMILY,)
    if family is None:
        raise SpecError(f"{where}.family", "required key missing" if "family" not in value
                        else "is required, found null")
    if not isinstance(family, str) or family not in choices:
        raise SpecError(f"{where}.family", f"expected one of {', '.join(choices)}, found {describe(family)}"
                                           f"{did_you_mean(family, choices)}")
    if family == BASE_FAMILY:
        section(value, where, ("family",))
        return None
    params = graphs.PARAMETERS[family]
    sec = section(value, where, _GRAPH + tuple(p.name for p in params), ("family", "agents"))
    agents = _integers(sec["agents"], f"{where}.agents", 2)
    if family in graphs.RANDOM:
        seeds = _integers(sec["seeds"], f"{where}.seeds", 0) if sec.get("seeds") is not None else (0,)
    elif sec.get("seeds") is not None:
        raise SpecError(f"{where}.seeds", f"the {family} family does not depend on a seed (random families: "
                                          f"{', '.join(sorted(graphs.RANDOM))}); drop seeds")
    else:
        seeds = (0,)
    undirected = sec.get("undirected")
    if undirected is None:
        undirected = mode is Mode.ADAPTIVE
    elif not isinstance(undirected, bool):
        raise SpecError(f"{where}.undirected", f"expected true or false, found {describe(undirected)}")
    lists: dict[str, tuple] = {}
    for p in params:
        raw = sec.get(p.name)
        if raw is not None:
            lists[p.name] = _values(raw, f"{where}.{p.name}") if isinstance(raw, list) else (raw,)
    combos = []
    for values in itertools.product(*lists.values()):  # each combination checked, defaults filled
        filled = graphs.check_parameters(family, dict(zip(lists, values)), where)
        combos.append(tuple((p.name, filled[p.name]) for p in params))
    listed = tuple(name for name in lists if isinstance(sec[name], list))
    return GraphAxis(family, agents, seeds, bool(undirected), tuple(combos), listed)


def _failures(value: Any) -> Failures:
    where = "vary.failures"
    if isinstance(value, str):
        if value == FailureKind.NONE.value:
            return Failures(FailureKind.NONE)
        if value == FailureKind.EACH_EDGE.value:
            return Failures(FailureKind.EACH_EDGE)
    if isinstance(value, dict):
        sec = section(value, where, _RANDOM_FAILURES, ("random",))
        count = integer(sec["random"], f"{where}.random", 1)
        seeds = (0,)
        if sec.get("seeds") is not None:
            raw = sec["seeds"]
            if isinstance(raw, numbers.Integral) and not isinstance(raw, bool):  # a count of seeds
                seeds = tuple(range(integer(raw, f"{where}.seeds", 1, MAX_SEEDS)))
            else:
                seeds = _integers(raw, f"{where}.seeds", 0)
        return Failures(FailureKind.RANDOM, count, seeds)
    words = (FailureKind.NONE.value, FailureKind.EACH_EDGE.value)
    raise SpecError(where, f"expected none, each_edge or {{random: K, seeds: S}} (K links removed, S seeds: "
                           f"a count, a list or {{from, to}}), found {describe(value)}{did_you_mean(value, words)}")


def _path(path: str) -> None:
    """Refuse a dotted path that is not a key of the spec format."""
    where = f"vary.{path}"
    parts = path.split(".")
    sections = ", ".join(f"{s}.<key>" for s in SECTION_KEYS)
    if len(parts) == 1:
        if path in TOP_KEYS and path not in SECTION_KEYS:
            return
        raise SpecError(where, f"unknown entry '{path}': expected graph, failures, or a dotted spec path "
                               f"({sections}, name, description)")
    if len(parts) != 2 or parts[0] not in SECTION_KEYS:
        raise SpecError(where, f"'{path}' is not a path of the spec format: expected section.key with a "
                               f"section of {', '.join(SECTION_KEYS)} (a matrix is varied whole)")
    sec, key = parts
    if sec == "graph":
        raise SpecError(where, "the graph is varied by vary.graph (a family, agents and seeds, or family "
                               "base) and vary.failures, not by a dotted path")
    if key not in SECTION_KEYS[sec]:
        raise SpecError(where, f"'{path}' is not a path of the spec format: {sec} has the keys "
                               f"{', '.join(SECTION_KEYS[sec])}")


def _measures(value: Any) -> tuple[Measure, ...]:
    if value is None:
        return (Measure.DESIGN, Measure.CERTIFICATES)
    if not isinstance(value, list) or not value:
        raise SpecError("measure", f"expected a non-empty list of {', '.join(m.value for m in Measure)}, "
                                   f"found {describe(value)}")
    out: list[Measure] = []
    for k, v in enumerate(value):
        try:
            m = Measure(v) if isinstance(v, str) else None
        except ValueError:
            m = None
        if m is None:
            raise SpecError(f"measure[{k}]", f"expected one of {', '.join(x.value for x in Measure)}, "
                                             f"found {describe(v)}{did_you_mean(v, [x.value for x in Measure])}")
        if m in out:
            raise SpecError(f"measure[{k}]", f"{m.value} is listed twice")
        out.append(m)
    if Measure.DESIGN not in out:
        out.insert(0, Measure.DESIGN)  # every point is designed; the others need the design
    return tuple(sorted(out, key=list(Measure).index))


def parse_study(doc: Any, source: str, folder: Path) -> Study:
    """Check a study document; ``folder`` is where ``base`` is relative to.

    Raises
    ------
    SpecError
        Naming the field (exit 2); a base spec that is not a valid spec is named under
        ``base`` (e.g. ``base: configs/x.yaml: design.c: ...``).
    """
    if not isinstance(doc, dict):
        raise SpecError(source, f"expected a study: a mapping with keys {', '.join(_TOP)}, found {describe(doc)}")
    doc = section(doc, "", _TOP, ("base",))
    base_raw = string(doc["base"], "base")
    base_path = Path(base_raw) if Path(base_raw).is_absolute() else folder / base_raw
    try:
        base_doc = load_yaml_file(base_path)
        base = parse_spec(base_doc, source=str(base_path))
    except SpecError as exc:
        raise SpecError("base", f"{base_raw}: {exc}") from None
    name = string(doc["name"], "name") if doc.get("name") is not None else (base.name or "study")
    description = string(doc["description"], "description") if doc.get("description") is not None else None
    vary = doc.get("vary")
    if vary is None:
        vary = {}
    if not isinstance(vary, dict):
        raise SpecError("vary", f"expected a mapping of graph, failures and dotted spec paths to lists of "
                                f"values, found {describe(vary)}")
    graph, failures, paths = None, Failures(FailureKind.NONE), []
    for key, value in vary.items():
        if not isinstance(key, str):
            raise SpecError("vary", f"expected text keys, found {describe(key)}")
        if key == "graph":
            graph = _graph(value, base.design.mode)
        elif key == "failures":
            failures = _failures(value)
        else:
            _path(key)
            paths.append(PathAxis(key, _values(value, f"vary.{key}")))
    if graph is not None and any(p.path == "design.mode" for p in paths):
        raise SpecError("vary.design.mode", "a generated graph depends on the mode (in leader-follower the "
                                            "leader, agent 1, receives from no one; adaptive graphs are "
                                            "undirected): vary design.mode with family base, or run one study "
                                            "per mode")
    return Study(source=source, name=name, description=description, base_path=base_path,
                 base_document=base_doc, base=base, graph=graph, failures=failures, paths=tuple(paths),
                 measures=_measures(doc.get("measure")), order=tuple(vary), document=doc)


def load_study(path: str | Path) -> Study:
    """Read and check a study file (:func:`parse_study`); ``base`` is relative to its folder."""
    p = Path(path)
    return parse_study(load_yaml_file(p, what="study file", keys=", ".join(_TOP)), str(p), p.parent)
