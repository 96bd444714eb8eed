"""The gains.json format: its version string and the keys every document must carry.

One home for the format: :mod:`cdr_design.gains.reader` reads it, :mod:`cdr_design.gains.writer` writes it,
:mod:`cdr_design.pipeline` builds documents, :mod:`cdr_design.certify.checks` judges them.
"""

from __future__ import annotations

__all__ = ["FORMAT", "REQUIRED_KEYS", "MODE_KEYS"]

#: The format this release writes.
FORMAT = "cdr-gains/1"

#: Keys of the cdr-gains/1 format that every document must carry.
REQUIRED_KEYS = ("format", "mode", "spec", "gains", "certificates.observer.Q",
                 "certificates.observer.lmi_max_eig", "certificates.observer.Q_min_eig",
                 "certificates.graph", "assumptions", "margins", "notes", "provenance.versions",
                 "provenance.solver", "provenance.solver_status", "provenance.spec_sha256")
MODE_KEYS = {
    "leaderless": ("gains.c", "certificates.graph.alpha", "certificates.graph.c_min"),
    "leader-follower": ("gains.c", "certificates.graph.P", "certificates.graph.r0",
                        "certificates.graph.c_min", "certificates.graph.recipe"),
    "adaptive": ("gains.c0",),
}
