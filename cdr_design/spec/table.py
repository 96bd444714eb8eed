"""THE table of the spec format's fields: one record per key, driving both the parser
(:mod:`cdr_design.spec.parser`: its key lists, required keys and defaults) and the
published JSON Schema (:mod:`cdr_design.spec.schema`, ``docs/spec.schema.json``).

Each :class:`Field` has a dotted path (``system.A``, ``graph.edges.from``), a type from
the toolkit's one vocabulary (:mod:`cdr_design.vocabulary`: ``Number``, ``Integer``,
``Text``, ``Choice``, ``ListOf``, ``Row``, ``Union``, ``Section``), whether it is
required, its default (None: none) and a one-line description.  A section's keys are
the fields whose path is ``<section>.<key>``, in the table's order (the order the
parser's messages list them in); the top level is the section ``""``.

The bounds in the types are the parser's own (:mod:`cdr_design.spec.fields`); the
choices are the Enums of :mod:`cdr_design.spec.model` and the defaults its DEFAULT_*
constants, so each has one home.  What a JSON type cannot say (a shape against another
matrix, a conditional requirement) the parser checks in code; :data:`GIVEN` and
:attr:`Field.modes` record the conditions a schema can express.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Union as _U

from cdr_design.spec.fields import (GAIN_BOUND_RANGE, MAX_DECAY_RATE, MAX_ENTRY, MAX_GAIN, MAX_HORIZON, MIN_HORIZON,
                                    MAX_INTEGER, WEIGHT_RANGE)
from cdr_design.spec.model import (DEFAULT_C0, DEFAULT_HORIZON, DEFAULT_SAMPLES, DEFAULT_SEED,
                                   DEFAULT_TOLERANCE, CChoice, Coupling, KChoice, Mode, ObserverRoute,
                                   Recipe)
from cdr_design.vocabulary import Choice, Integer, ListOf, Number, Row, Section, Text, Union

__all__ = ["Type", "Field",
           "Given", "FIELDS", "GIVEN", "SECTIONS", "field", "keys", "required", "default", "matrix"]

# ---------------------------------------------------------------- the vocabulary
# The types are the one vocabulary of cdr_design.vocabulary (gains.json is written in it too).

Type = _U[Number, Integer, Text, Choice, ListOf, Row, Union, Section]

def _count(minimum: int) -> Integer:
    """A count or a seed: at most an int64, which numpy's generators and the memory estimate take."""
    return Integer(minimum=minimum, maximum=MAX_INTEGER)


def matrix(entry: Type) -> ListOf:
    """A non-empty list of non-empty rows of ``entry`` (the parser's ``fields.matrix``:
    rows of equal length, which a JSON type cannot say, are checked there)."""
    return ListOf(ListOf(entry, min_items=1), min_items=1)


# ------------------------------------------------------------------- the records


@dataclass(frozen=True)
class Field:
    """One key of the spec format.

    ``modes``: the design modes in which the key may be given (None: every mode); in
    any other mode the parser refuses it unless it is null.
    """

    path: str
    type: Type
    required: bool
    default: Any
    description: str
    modes: frozenset[Mode] | None = None

    @property
    def section(self) -> str:
        return self.path.rpartition(".")[0]

    @property
    def key(self) -> str:
        return self.path.rpartition(".")[2]


@dataclass(frozen=True)
class Given:
    """Of the keys ``keys`` of ``section``, at least one (``exactly_one``: exactly one) is
    given (not null): a requirement the parser checks in code, recorded for the schema."""

    section: str
    keys: tuple[str, ...]
    exactly_one: bool
    description: str


#: An entry of a matrix: finite, magnitude at most MAX_ENTRY (``fields.matrix``).
_ENTRY = Number(minimum=-MAX_ENTRY, maximum=MAX_ENTRY)
#: An edge weight (``fields.weight``): in WEIGHT_RANGE.
_WEIGHT = Number(minimum=WEIGHT_RANGE[0], maximum=WEIGHT_RANGE[1])
#: An adjacency entry: 0 (no edge) or a weight (``graph_parser._parse_adjacency``).
_ADJACENCY = Union((Number(minimum=0, maximum=0), _WEIGHT))
#: An agent's name: a string or an integer (``graph_parser._agent_names``).
_AGENT = Union((Text(min_length=1), Integer()))
_LABELS = ListOf(Text(min_length=1), unique=True)
_GAIN = Number(exclusive_minimum=0, maximum=MAX_GAIN)
_FIXED = frozenset({Mode.LEADERLESS, Mode.LEADER_FOLLOWER})
_LF = frozenset({Mode.LEADER_FOLLOWER})

FIELDS: tuple[Field, ...] = (
    # -- top level
    Field("name", Text(nonblank=True), True, None, "Free text naming the problem (not blank)."),
    Field("description", Text(), False, None, "Optional free text."),
    Field("system", Section("system"), True, None,
          "The agent dynamics x' = A x + B (u + F w), w' = S w (docs/maths.md, M1)."),
    Field("graph", Section("graph"), True, None,
          "The communication graph: agents, and edges or an adjacency matrix."),
    Field("design", Section("design"), True, None, "What to design: the protocol and its knobs."),
    Field("simulation", Section("simulation"), False, None, "How cdr-verify simulates the network."),
    # -- system
    Field("system.A", matrix(_ENTRY), True, None, "The state matrix, n x n (a list of rows)."),
    Field("system.B", matrix(_ENTRY), True, None,
          "The input matrix, n x m (a list of rows; a 1-D B is refused, never transposed)."),
    Field("system.S", matrix(_ENTRY), True, None, "The exosystem generating the disturbance, s x s."),
    Field("system.F", matrix(_ENTRY), False, None,
          "m x s, the disturbance enters as D = B F; give F, or D, or both (then D must equal B F)."),
    Field("system.D", matrix(_ENTRY), False, None,
          "n x s, the disturbance's input matrix; give F, or D, or both (then D must equal B F)."),
    Field("system.states", _LABELS, False, None, "Optional labels, one per state (n)."),
    Field("system.inputs", _LABELS, False, None, "Optional labels, one per input (m)."),
    # -- graph
    Field("graph.agents", Union((_count(2), ListOf(_AGENT, min_items=2, unique=True))), False, None,
          "A count (agents named 1..N) or a list of names (strings or integers); required "
          "unless graph.adjacency is given (then N is the matrix's size)."),
    Field("graph.edges", Union((ListOf(Row((_AGENT, _AGENT, _WEIGHT), min_items=2)), Section("graph.edges"))),
          False, None,
          "[from, to] or [from, to, weight] rows (agent to receives agent from's relative state), "
          "or parallel lists {from, to, weight}; give edges or adjacency, not both."),
    Field("graph.adjacency", matrix(_ADJACENCY), False, None,
          "N x N, a_ij > 0 when agent i receives agent j, zero diagonal; instead of edges."),
    Field("graph.edges.from", ListOf(_AGENT), True, None, "The sender of each edge."),
    Field("graph.edges.to", ListOf(_AGENT), True, None, "The receiver of each edge (as many as from)."),
    Field("graph.edges.weight", ListOf(_WEIGHT), False, None,
          "The weight of each edge (as many as from); default: every weight 1."),
    # -- design
    Field("design.mode", Choice(Mode), True, None,
          "leaderless (Theorem 4) | adaptive (Theorem 5) | leader-follower (Theorem 6)."),
    Field("design.leader", _AGENT, False, None,
          "Leader-follower only: the leader's name; default: the first agent.", _LF),
    Field("design.K", Union((Choice(KChoice), matrix(_ENTRY))), False, KChoice.AUTO,
          "The state feedback: auto | zero | lqr | an m x n matrix."),
    Field("design.c", Union((_GAIN, Choice(CChoice))), False, CChoice.AUTO,
          "The coupling gain c > 0, or auto (1.1 x the route's certified c_min) or fastest "
          "(the c of the fastest decay on the exact route's grid, certified by the exact route); not in adaptive mode.",
          _FIXED),
    Field("design.c0", _GAIN, False, DEFAULT_C0,
          "Adaptive mode: the initial value of every coupling gain c_ij (> 0); read in adaptive mode only."),
    Field("design.recipe", Choice(Recipe), False, Recipe.AUTO,
          "Leader-follower only: how the observer gain is chosen: auto | paper | transpose | qu | optimal.",
          _LF),
    Field("design.coupling", Choice(Coupling), False, Coupling.AUTO,
          "The route that certifies c: auto | lemma3 | spectral | exact (docs/maths.md, M12); "
          "not in adaptive mode.", _FIXED),
    Field("design.decay_rate", Number(minimum=0, maximum=MAX_DECAY_RATE), False, None,
          "beta >= 0 (1/s): every error and disagreement decays like exp(-beta t); not in adaptive mode.",
          _FIXED),
    Field("design.gain_bound", Number(minimum=GAIN_BOUND_RANGE[0], maximum=GAIN_BOUND_RANGE[1]), False, None,
          "g > 0: the observer gain is held to ||G||_2 <= g (docs/maths.md, M15)."),
    Field("design.string_gain", Number(exclusive_minimum=1, maximum=MAX_GAIN), False, None,
          "Leader-follower only: g > 1, every certified per-link gain of the observer error at most g "
          "(docs/maths.md, M21); an omitted c is raised until it holds. Every gain is at least 1 "
          "(Assumption 2's exosystem: at its frequencies a follower reproduces its neighbour's motion).", _LF),
    Field("design.settle", Number(exclusive_minimum=0, maximum=MAX_HORIZON), False, None,
          "Leader-follower only: T > 0 (s), a certified time to simulation.tolerance of at most T, transient "
          "included (docs/maths.md, M21); an omitted c is raised until it holds.", _LF),
    Field("design.observer", Choice(ObserverRoute), False, ObserverRoute.AUTO,
          "How Q of LMI (4) is found: auto | lmi | riccati (auto: by the order and the objectives)."),
    # -- simulation
    Field("simulation.horizon", Number(minimum=MIN_HORIZON, maximum=MAX_HORIZON), False, DEFAULT_HORIZON,
          "The simulated time in seconds (> 0)."),
    Field("simulation.seed", _count(0), False, DEFAULT_SEED,
          "x0 and w0 are drawn from it (standard normal) unless given."),
    Field("simulation.x0", matrix(_ENTRY), False, None, "Optional initial states, N x n (one row per agent)."),
    Field("simulation.w0", matrix(_ENTRY), False, None,
          "Optional initial exosystem states, N x s (one row per agent)."),
    Field("simulation.tolerance", Number(exclusive_minimum=0, exclusive_maximum=1), False, DEFAULT_TOLERANCE,
          "Consensus is reached when the final disagreement is below this fraction of the initial one."),
    Field("simulation.samples", _count(2), False, DEFAULT_SAMPLES, "The number of output time points."),
)

#: Requirements on a group of keys that the parser checks in code.
GIVEN: tuple[Given, ...] = (
    Given("system", ("F", "D"), False, "give F (m x s) or D (n x s), or both"),
    Given("graph", ("agents", "adjacency"), False, "graph.agents may be left out only when graph.adjacency is given"),
    Given("graph", ("edges", "adjacency"), True, "give either edges or adjacency, not both"),
)

#: The sections (mappings) of the format: "" is the top level.
SECTIONS: tuple[str, ...] = ("",) + tuple(f.path for f in FIELDS if isinstance(f.type, Section)) + tuple(
    a.path for f in FIELDS if isinstance(f.type, Union) for a in f.type.alternatives if isinstance(a, Section))

_BY_PATH = {f.path: f for f in FIELDS}


def field(path: str) -> Field:
    """The field at a dotted path (KeyError if the format has none)."""
    return _BY_PATH[path]


def keys(section: str) -> tuple[str, ...]:
    """A section's keys, in the table's order."""
    return tuple(f.key for f in FIELDS if f.section == section)


def required(section: str) -> tuple[str, ...]:
    """A section's required keys (given and not null), in the table's order."""
    return tuple(f.key for f in FIELDS if f.section == section and f.required)


def default(path: str) -> Any:
    """The default of the field at ``path`` (None: none)."""
    return _BY_PATH[path].default
