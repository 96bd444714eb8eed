"""The gains.json format: its version, the declarative schema of every field, and which
sections are informational.

One home for the format: :mod:`cdr_design.gains.reader` reads and validates against it,
:mod:`cdr_design.gains.document` builds documents, :mod:`cdr_design.files` writes them,
:mod:`cdr_design.certify.checks` judges them, and :mod:`cdr_design.gains.schema` publishes
it as ``docs/gains.schema.json``.

The schema is data, in the toolkit's one vocabulary (:mod:`cdr_design.vocabulary`, which
the spec's field table uses too): each field is a node (``Number``, ``Matrix``, ``Record``,
...) whose shape is named by the embedded spec's dimensions (``m``, ``n``, ``s``,
``n+s``, ``followers`` = N - 1).  Every key of a record is required unless wrapped in
:class:`Optional`; a key the schema does not list is refused.  A document that breaks
the schema (a missing required key included) is not a cdr-gains document: the reader
refuses it with exit 2, naming the field.  Every field is either re-checked by
:mod:`cdr_design.certify.checks` or listed in :data:`INFORMATIONAL`.

The embedded ``spec`` is a spec document (:func:`cdr_design.spec.parse_spec` reads it,
so a malformed one is exit 2 naming ``spec.<field>``); the writer stores
:meth:`cdr_design.spec.Spec.normalised`.  Its graph has two encodings, both cdr-gains/2:
``edges`` as ``[from, to, weight]`` rows (up to ``spec.model.COMPACT_EDGES`` edges, and
every file written before), or as the parallel lists ``{"from": [...], "to": [...],
"weight": [...]}`` (above it: three lists instead of one small list per edge, read
column-wise).
``provenance.spec_sha256`` is the hash of the row encoding's canonical JSON in both
cases, so it is the same number for the same spec whichever encoding a file holds.
Not a new version, because no claim, certificate or key of the format changes meaning,
and cdr-gains/2 has always admitted every graph form the spec parser reads (a count of
agents, an adjacency); docs/gains-format.md says what an older reader does with it.
"""

from __future__ import annotations

from cdr_design.rules import DENSE_LIMIT
from cdr_design.spec import Mode
from cdr_design.vocabulary import (Boolean, Integer, Json, ListOf, Mapping, Matrix, Number, Optional, Record, Text,
                                   Vector)

__all__ = ["FORMAT", "LEGACY_FORMAT", "KNOWN_FORMATS", "ROUTE_NAMES", "MAX_DEPTH", "INFORMATIONAL",
           "document_schema", "error_dynamics_written", "ASSUMPTION_KEYS", "json_safe"]

#: The format this release writes.  /2 (docs/maths.md, M12): c may be certified by the
#: spectral or exact route instead of Lemma 3 / Theorem 4, so ``certificates.graph.c_min``
#: is now lemma3's c_min only, ``gains.c`` defaults to 1.1 x the chosen route's c_min,
#: and the new ``coupling``, ``decay`` and ``gain`` sections hold the claims.
FORMAT = "cdr-gains/2"
#: The first release's format: still read and verified, with its own meaning.
LEGACY_FORMAT = "cdr-gains/1"
#: Every format this release reads.
KNOWN_FORMATS = (FORMAT, LEGACY_FORMAT)
#: Deepest nesting of JSON arrays and objects read (a cdr-gains/1 document nests 5 deep).
MAX_DEPTH = 64


# ---------------------------------------------------------------------- schema

_RECIPES = ("paper", "transpose", "qu", "optimal")

_GAINS_FIXED = {"K": Matrix("m", "n"), "F": Matrix("m", "s"), "G_x": Matrix("n", "n"),
                "G_w": Matrix("s", "n"), "c": Number()}
_GAINS_ADAPTIVE = {**{k: v for k, v in _GAINS_FIXED.items() if k != "c"}, "c0": Number()}

_OBSERVER = Record({"Q": Matrix("n+s", "n+s"), "lmi_max_eig": Number(), "Q_min_eig": Number(),
                    "method": Text()})

_TRIED = Record({"recipe": Text(_RECIPES), "r0": Number(nullable=True),
                 "c_min": Number(nullable=True), "valid": Boolean(),
                 "lambda_min": Number(nullable=True)})

_GRAPH = {
    Mode.LEADERLESS: Record({"kind": Text(("connectivity",)), "alpha": Number(), "c_min": Number(),
                             "method": Text()}),
    Mode.LEADER_FOLLOWER: Record({"kind": Text(("lemma3",)), "P": Vector("followers"), "r0": Number(),
                                  "r0_method": Text(), "c_min": Number(), "recipe": Text(_RECIPES),
                                  "followers": ListOf(Text(), "followers"),
                                  "tried": ListOf(_TRIED)}),
    Mode.ADAPTIVE: Record({"kind": Text(("adaptive",)), "c0": Number(), "alpha": Number(nullable=True)}),
}

#: The routes a coupling claim may name (``design.coupling`` less ``auto``).
ROUTE_NAMES = ("lemma3", "spectral", "exact")

_OBSERVER_2 = Record({**_OBSERVER.fields, "decay_target": Number(), "rate": Number()})

_CLAIMS = Record({
    "lemma3": Optional(Record({"c_min": Number()})),
    "spectral": Optional(Record({"lower": Number(), "c_min": Number(), "method": Text(),
                                 "components": Integer(0), "largest": Integer(0)})),
    "exact": Optional(Record({"rate": Number(), "abscissa": Number(), "discs": Integer(0),
                              "method": Text(), "components": Integer(0), "largest": Integer(0)})),
})

_COUPLING = Record({"route": Text(ROUTE_NAMES), "requested": Text(("auto",) + ROUTE_NAMES),
                    "claims": _CLAIMS,
                    "fastest": Optional(Record({"lo": Number(), "hi": Number(), "rate": Number()}))})

_DECAY = Record({"required": Number(nullable=True), "error_rate": Number(), "error_route": Text(ROUTE_NAMES),
                 "feedback_rate": Number(), "rate": Number()})

_GAIN = Record({"bound": Number(), "norm_G": Number()})

_TRANSIENT_CLASS = Record({"gamma": Number()})

_TRANSIENT_CLAIM = Record({"method": Text(("dissipation", "lyapunov")), "rate": Number(), "rho": Number(),
                           "weights": Vector("followers"), "kappa": Optional(Number()),
                           "classes": Optional(ListOf(_TRANSIENT_CLASS))})

_STRING_CLASS = Record({"in_degree": Number(), "k": Number(), "agents": Integer(1), "gamma": Number(nullable=True),
                        "numeric": Number(nullable=True)})

#: Leader-follower, written since issue 18 (docs/maths.md, M21); optional, so that a
#: cdr-gains/2 document written before it still reads (it then has no transient claims).
_TRANSIENT = Record({"tolerance": Number(), "depth": Optional(Integer(1)), "peak": Optional(_TRANSIENT_CLAIM),
                     "settle": Optional(_TRANSIENT_CLAIM), "time": Optional(Number()),
                     "string": Record({"classes": ListOf(_STRING_CLASS), "amplification": Number(nullable=True),
                                       "floor": Boolean()}),
                     "numeric_peak": Number(nullable=True), "numeric_peak_time": Number(nullable=True),
                     "why": Text()})

_ERROR_DYNAMICS = Record({"spectral_abscissa": Number(), "exact": Boolean(),
                          "eigenvalues_used": Integer(0)})

#: The assumptions a document may list (``assumption`` key), see synthesis/assumptions.py.
ASSUMPTION_KEYS = ("1", "2", "lemma1", "3", "5", "6")

_ASSUMPTION = Record(
    {"assumption": Text(ASSUMPTION_KEYS), "title": Text(), "holds": Boolean(),
     "margin": Number(nullable=True), "detail": Text()},
    by="assumption",
    extras={"2": {"max_abs_real_part": Number(), "min_eigenvalue_separation": Number(nullable=True),
                  "pbh_relative_margin": Number(), "eigenvalues": Matrix("s", 2)},
            "3": {"source_groups": Integer(0)},
            "6": {"unreached": Optional(Integer(0))}},
)

_PROVENANCE = Record({
    "package": Optional(Text()),
    "versions": Mapping(Text(nullable=True)),
    "solver": Text(),
    "solver_status": Text(),
    "observer_method": Optional(Text()),
    "sdp_margin_mu": Optional(Number(nullable=True)),
    "spec_sha256": Text(),
    "source": Optional(Text(nullable=True)),
})

#: Parts of a document that are reports, not claims: cdr-verify does not re-check them
#: and lists each as an ``info:<path>`` entry saying so.  Path -> why.
INFORMATIONAL = {
    "margins": "the margin report's numbers, a copy for readers; every certificate they "
               "summarise is re-checked from its own section",
    "notes": "free-text remarks of the design",
    "assumptions[].detail": "prose rendering of each assumption's numbers, which are re-checked",
    "certificates.observer.method": "how Q was found; Q itself is re-checked",
    "certificates.coupling.claims.spectral.method": "how each kind of component was bounded (prose); "
                                                    "the bound is re-derived and its components re-counted",
    "certificates.coupling.claims.exact.method": "how each component was enclosed (prose: Bauer-Fike or "
                                                 "Gershgorin is a numeric choice that may differ between "
                                                 "machines); the rate is proven again on the verifier's own "
                                                 "enclosure",
    "certificates.coupling.claims.exact.discs": "how many rectangles the design's Lyapunov test "
                                                "used; the rate is proven again on the verifier's own "
                                                "enclosure, with its own rectangles",
    "certificates.transient.numeric_peak": "max_t ||exp(M t)|| sampled on a time grid: a numeric estimate "
                                           "beside the certified rho, not a bound",
    "certificates.transient.numeric_peak_time": "when the numeric peak was reached",
    "certificates.transient.string.classes[].numeric": "the numeric H-infinity norm of the class's link (a "
                                                       "Hamiltonian bisection); the certified gamma is re-proven",
    "certificates.transient.why": "why a transient claim is absent (prose)",
    "provenance.package": "who wrote the file",
    "provenance.versions": "the package versions that wrote the file",
    "provenance.solver": "the SDP solver used; its answer (Q) is re-checked, not trusted",
    "provenance.solver_status": "the solver's raw status; a status is a hint, not a proof",
    "provenance.observer_method": "how Q was found; Q itself is re-checked",
    "provenance.sdp_margin_mu": "the SDP's own margin target; lambda_min(Q) is re-checked",
    "provenance.source": "where the spec was read from",
}


def error_dynamics_written(mode: Mode, followers: int) -> bool:
    """Whether a cdr-gains/1 design wrote ``certificates.error_dynamics`` (then it is required).

    Leaderless: always.  Leader-follower: up to ``DENSE_LIMIT`` followers (above, the
    spectrum of Lbar is not computed).  Adaptive: never (no fixed c).
    """
    mode = Mode(mode)
    return mode is Mode.LEADERLESS or (mode is Mode.LEADER_FOLLOWER and followers <= DENSE_LIMIT)


def document_schema(mode: Mode, followers: int | None, fmt: str = FORMAT, gain_bound: bool | None = False) -> Record:
    """The schema of a document of format ``fmt`` and ``mode`` with ``followers`` = N - 1
    (everything below ``format`` and ``spec``, which the reader checks first).
    ``gain_bound``: the embedded spec sets ``design.gain_bound`` (then /2 has ``gain``).

    ``followers`` or ``gain_bound`` None: not known (the published schema, which does not
    read the embedded spec): the sections that depend on them are optional."""
    mode = Mode(mode)
    if fmt == LEGACY_FORMAT:
        certificates = {"observer": _OBSERVER, "graph": _GRAPH[mode]}
        if followers is None and mode is Mode.LEADER_FOLLOWER:
            certificates["error_dynamics"] = Optional(_ERROR_DYNAMICS)
        elif followers is None or error_dynamics_written(mode, followers):
            if mode is not Mode.ADAPTIVE:
                certificates["error_dynamics"] = _ERROR_DYNAMICS
    else:
        certificates = {"observer": _OBSERVER_2, "graph": _GRAPH[mode]}
        if mode is not Mode.ADAPTIVE:
            certificates.update(coupling=_COUPLING, decay=_DECAY)
        if mode is Mode.LEADER_FOLLOWER:
            certificates["transient"] = Optional(_TRANSIENT)
        if gain_bound is None:
            certificates["gain"] = Optional(_GAIN)
        elif gain_bound:
            certificates["gain"] = _GAIN
    return Record({
        "format": Text(KNOWN_FORMATS),
        "mode": Text(tuple(m.value for m in Mode)),
        "spec": Mapping(Json()),
        "gains": Record(_GAINS_ADAPTIVE if mode is Mode.ADAPTIVE else _GAINS_FIXED),
        "certificates": Record(certificates),
        "assumptions": ListOf(_ASSUMPTION),
        "margins": Mapping(Json()),
        "notes": ListOf(Text()),
        "provenance": _PROVENANCE,
    })


def json_safe(value):
    """``value`` with every non-finite float (inf, nan) as ``None``: JSON has no infinity,
    and the format writes "not finite" as ``null`` (e.g. a rejected recipe's c_min, the
    eigenvalue separation of a 1 x 1 S)."""
    if isinstance(value, float):
        return value if value == value and abs(value) != float("inf") else None
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    return value
