"""Exact proof of the feedback certificate for the deployed K and F (issue 8, section 2;
docs/maths.md, M1 and M16).

* ``A - B K`` is Hurwitz, decided by the Lienard-Chipart conditions on its exact
  characteristic polynomial (:func:`cdr_design.proof.linalg.hurwitz`).
* With ``design.decay_rate`` beta: ``A - B K + beta I`` Hurwitz (every mode decays faster
  than beta); a cdr-gains/2 document's ``certificates.decay.feedback_rate`` r: ``A - B K + r I``
  Hurwitz.
* The disturbance is cancelled only if ``D = B F`` for the deployed F (M1): proven when
  the exact residual is zero, else ``not proven`` with the exact residual, since the
  theorems need the match exactly.

Adaptive documents carry no decay section; cdr-gains/1 documents none either.
"""

from __future__ import annotations

from cdr_design.proof.linalg import hurwitz, q, shifted, show
from cdr_design.proof.observer import exact_text, max_abs
from cdr_design.proof.outcome import Proof
from cdr_design.proof.rational import ExactProblem

__all__ = ["prove_feedback"]

_P = "exact.feedback."


def prove_feedback(p: ExactProblem) -> list[Proof]:
    """Prove the feedback certificate exactly (module docstring).

    Keys: ``exact.feedback.`` + ``hurwitz``, ``decay_rate`` (with a decay rate),
    ``rate`` (cdr-gains/2 with a decay section), ``disturbance_match``."""
    closed = p.A - p.B * p.K
    proofs = [Proof.of(_P + "hurwitz", "A - B K Hurwitz exactly", hurwitz(closed, "A - B K"))]
    beta = p.beta
    if beta != 0:
        proofs.append(Proof.of(_P + "decay_rate", f"A - B K + beta I Hurwitz exactly, beta = design.decay_rate = "
                                                  f"{show(beta)}",
                               hurwitz(shifted(closed, beta), f"A - B K + {show(beta)} I")))
    decay = p.document.get("certificates", {}).get("decay")
    if decay is not None:
        r = q(decay["feedback_rate"])
        proofs.append(Proof.of(_P + "rate", f"A - B K + r I Hurwitz exactly, r = certificates.decay.feedback_rate "
                                            f"= {show(r)}", hurwitz(shifted(closed, r), f"A - B K + {show(r)} I")))
    residual = max_abs(p.D - p.B * p.F)
    name = "D = B F exactly for the deployed F"
    if residual == 0:
        proofs.append(Proof.decided(_P + "disturbance_match", name, True, "D - B F = 0 exactly"))
    else:
        scale = max_abs(p.D)
        rel = f", {show(residual / scale)} of max |D|" if scale != 0 else ""
        proofs.append(Proof.not_proven(
            _P + "disturbance_match", name,
            f"max |D - B F| = {exact_text(residual)} exactly{rel}: F cancels the disturbance only "
            "approximately, and Theorems 4-6 need D = B F exactly"))
    return proofs
