"""Prove a whole gains document exactly (``cdr-verify --exact``; docs/maths.md, M16).

The document's text is read again with every number exact (:mod:`cdr_design.proof.rational`),
and each claim is proven for the deployed gains of the embedded system: the observer
(:mod:`cdr_design.proof.observer`), the feedback (:mod:`cdr_design.proof.feedback`), the
graph and every coupling claim (:mod:`cdr_design.proof.graph`).  The float checks of
:mod:`cdr_design.certify` still judge the document's internal consistency; this judges
whether what it claims is true.
"""

from __future__ import annotations

import shlex
import time
from dataclasses import dataclass

from cdr_design.proof.outcome import ProofOutcome, Proof
from cdr_design.proof.rational import exact_json, exact_problem

__all__ = ["ExactReport", "prove_text", "prove_document", "self_proof", "cheap_enough", "EXACT_DEFAULT_AGENTS",
           "EXACT_DEFAULT_ORDER"]

#: cdr-design proves its own output by default up to this many agents and this order
#: k = n + s of A_H: measured, such networks take well under a second of exact work
#: (the cost is a few k x k charpolys per distinct eigenvalue of Lbar, plus O(nnz) for
#: Lemma 3's dominance test; README, make bench).  Above, the report prints the command.
EXACT_DEFAULT_AGENTS = 200
EXACT_DEFAULT_ORDER = 24


@dataclass(frozen=True)
class ExactReport:
    """Every exact proof of a document, and the seconds they took."""

    proofs: tuple[Proof, ...]
    seconds: float

    @property
    def proven(self) -> bool:
        return bool(self.proofs) and all(p.proven for p in self.proofs)

    def count(self, outcome: ProofOutcome) -> int:
        return sum(1 for p in self.proofs if p.outcome is outcome)

    @property
    def refuted(self) -> tuple[Proof, ...]:
        return tuple(p for p in self.proofs if p.outcome is ProofOutcome.REFUTED)

    @property
    def unproven(self) -> tuple[Proof, ...]:
        return tuple(p for p in self.proofs if p.outcome is ProofOutcome.NOT_PROVEN)

    def summary(self) -> str:
        parts = [f"{self.count(o)} {o.value}" for o in ProofOutcome if self.count(o)]
        return f"{len(self.proofs)} exact proofs: {', '.join(parts)} in {self.seconds:.3g} s"


def prove_text(text: str, spec=None) -> ExactReport:
    """Prove the document whose JSON text is ``text`` (already accepted by the float reader).

    Parameters
    ----------
    text : str
        The document's JSON text: its numbers are read exactly, as written.
    spec : Spec, optional
        The float reader's parse of the text's embedded spec (``CertificateReport.spec``): the
        problem's structure (:func:`cdr_design.proof.rational.exact_problem`, which
        parses it when not given).
    """
    from cdr_design.proof.decay import prove_decay
    from cdr_design.proof.feedback import prove_feedback
    from cdr_design.proof.graph import prove_graph
    from cdr_design.proof.observer import prove_observer
    from cdr_design.proof.transient import prove_transient

    start = time.perf_counter()
    problem = exact_problem(exact_json(text), spec)
    proofs: list[Proof] = []
    for name, step in (("observer", prove_observer), ("feedback", prove_feedback), ("graph", prove_graph),
                       ("decay", prove_decay), ("transient", prove_transient)):
        try:
            proofs.extend(step(problem))
        except (OverflowError, FloatingPointError, ZeroDivisionError) as exc:
            # a float witness (X, w, an eigenvalue box) could not be formed from numbers this
            # large or small: the method ran out, nothing is decided
            proofs.append(Proof.not_proven(f"exact.{name}.witness", f"{name} proofs",
                                           f"a floating-point witness could not be formed ({type(exc).__name__}: "
                                           f"{exc}); the numbers are beyond the float range"))
    return ExactReport(tuple(proofs), time.perf_counter() - start)


def prove_document(document: dict, spec=None) -> ExactReport:
    """Prove a document as it will be written (its JSON text, numbers as written); ``spec``
    as in :func:`prove_text`."""
    from cdr_design.files import json_text

    return prove_text(json_text(document), spec)


def self_proof(document: dict, spec, output, enabled: bool = True) -> str:
    """cdr-design's proof of its own output: a sentence for the report.

    Run when ``enabled`` and :func:`cheap_enough`; a refuted claim raises DesignError (the
    float certificate passed, so this is a design too close to its limits to be exact, or
    a bug: nothing is written).  Not proven is reported, and the file is still written.
    """
    from cdr_design.errors import DesignError

    N, order = spec.graph.N, spec.system.n + spec.system.s
    command = f"cdr-verify --exact --certificates-only {shlex.quote(str(output))}"
    if not enabled:
        return f"skipped (--no-exact); prove it with {command}"
    if not cheap_enough(N, order):
        return (f"not run by default above {EXACT_DEFAULT_AGENTS} agents or order {EXACT_DEFAULT_ORDER} "
                f"(N = {N}, n + s = {order}); prove it with {command}")
    report = prove_document(document, spec)
    if report.refuted:
        raise DesignError("", "the design's own exact proof refuted: " + "; ".join(
            f"{p.name}: {p.detail}" for p in report.refuted) + "; no gains written.")
    if report.unproven:
        return f"{report.summary()}; not proven: " + "; ".join(f"{p.name} ({p.detail})" for p in report.unproven)
    return f"{report.summary()} (every claim holds exactly for the gains as written)"


def cheap_enough(N: int, order: int) -> bool:
    """Whether cdr-design proves its own output by default (:data:`EXACT_DEFAULT_AGENTS`)."""
    return N <= EXACT_DEFAULT_AGENTS and order <= EXACT_DEFAULT_ORDER
