"""The results table of a study: its columns, their types, and the outcomes of a point.

One row per point.  The columns are ``key``, then the study's varied values (named by
the study: ``graph.family``, ``graph.agents``, ``graph.seed``, a family parameter such as
``graph.p``, ``failures.removed``, ``failures.seed``, or a dotted spec path such as
``design.c``), then :data:`MEASURED`.  An empty cell is a value that does not apply
(no simulation asked, a route with no bound, a point that failed before it).
"""

from __future__ import annotations


from cdr_design.spec.model import Word

__all__ = ["PointOutcome", "MEASURED", "KEY", "FLOAT", "INT", "STR", "column_type", "REUSABLE"]

KEY = "key"

FLOAT, INT, STR = float, int, str

#: The measured columns, in order, with their types.
MEASURED: tuple[tuple[str, type], ...] = (
    ("mode", STR),             # leaderless | adaptive | leader-follower
    ("N", INT),                # agents
    ("edges", INT),            # directed edges after any removal
    ("route", STR),            # the coupling route that certifies c (fixed-gain modes)
    ("c_min", FLOAT),          # the chosen route's certified c_min (empty for the exact route, which has none)
    ("c_min_lemma3", FLOAT),   # Lemma 3 (chosen recipe), or Theorem 4's 1 / alpha (leaderless)
    ("c_min_spectral", FLOAT),
    ("grid_threshold_exact", FLOAT),  # the exact route's grid threshold: a grid result, not a certificate
    ("c", FLOAT),              # the deployed coupling gain (adaptive: c0 is in the spec column)
    ("decay_rate", FLOAT),     # certified: min(error dynamics, A - BK), docs/maths.md M9
    ("error_rate", FLOAT),     # certified rate of the error dynamics (best claim)
    ("error_abscissa", FLOAT), # numeric abscissa of the error dynamics (exact route)
    ("consensus_ratio", FLOAT),  # simulated final / initial disagreement (measure simulate)
    ("depth", INT),            # leader-follower: the longest path from the leader (docs/maths.md M21)
    ("peak_numeric", FLOAT),   # numeric max_t ||exp(M t)|| of the observer error (up to 240 error states)
    ("peak_certified", FLOAT), # the certified bound on sup_t ||e(t)|| / ||e(0)||
    ("string_gain", FLOAT),    # the worst certified per-link gain
    ("amplification", FLOAT),  # the certified amplification bound along the network
    ("proof", STR),            # measure exact: proven | not proven | refuted
    ("outcome", STR),          # an PointOutcome value
    ("assumption", STR),       # the failed assumption's number (outcome assumption): 1, 2, lemma1, 3, 5, 6
    ("message", STR),          # why the point did not succeed (one line)
    ("seconds", FLOAT),        # wall time of the point on its worker
    ("worker", STR),           # the worker that ran it, with its process id
)

_TYPES = dict(MEASURED)


class PointOutcome(Word):
    """What became of a point."""

    OK = "ok"                          # every measure ran and held
    ASSUMPTION = "assumption"          # a paper assumption fails (exit-1 class; ``assumption`` names it)
    INFEASIBLE = "infeasible"          # no certified design (DesignError)
    BAD_INPUT = "bad input"            # the resolved spec is not a valid spec (exit-2 class)
    NOT_VERIFIED = "not verified"      # a certificate failed its re-check (measure certificates)
    NO_CONSENSUS = "no consensus"      # the simulation failed or a verdict did not hold (measure simulate)
    NOT_PROVEN = "not proven"          # an exact proof was refuted or not found (measure exact)
    ERROR = "error"                    # an unexpected exception: a bug (not reused by a rerun)
    LOST = "lost"                      # Dask gave up on the task after losing workers (not reused)


#: Outcomes a rerun takes as done; the others are run again.
REUSABLE = frozenset(o for o in PointOutcome if o not in (PointOutcome.ERROR, PointOutcome.LOST))


def column_type(name: str) -> type:
    """The type of a column (varied columns are text, except the graph's size and seeds)."""
    if name in _TYPES:
        return _TYPES[name]
    if name in ("graph.agents", "graph.seed", "failures.seed"):
        return INT
    return STR
