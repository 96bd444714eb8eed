"""Exact proof of ``certificates.decay`` (cdr-gains/2): the rates it states follow from proven claims.

``error_rate`` must be at most the rate of some claim that is proven on its own
(``certificates.observer.rate`` for a lemma3 or spectral claim, the exact claim's rate),
``feedback_rate`` is proven by :mod:`cdr_design.proof.feedback`, ``rate`` must be at most
both, and ``design.decay_rate`` (if set) at most ``rate``: comparisons of exact decimals.
"""

from __future__ import annotations

from cdr_design.proof.linalg import q, show
from cdr_design.proof.outcome import Proof
from cdr_design.proof.rational import ExactProblem

__all__ = ["prove_decay"]


def prove_decay(p: ExactProblem) -> list[Proof]:
    """Keys ``exact.decay.*``; nothing for documents without a decay section."""
    cert = p.document["certificates"]
    decay = cert.get("decay")
    if decay is None:
        return []
    claims = cert["coupling"]["claims"]
    rates = {}
    if "lemma3" in claims or "spectral" in claims:
        rates["the LMI (lemma3 / spectral claims)"] = q(cert["observer"]["rate"])
    if "exact" in claims:
        rates["the exact claim"] = q(claims["exact"]["rate"])
    error, feedback, rate = q(decay["error_rate"]), q(decay["feedback_rate"]), q(decay["rate"])
    best = max(rates.values()) if rates else None
    out = [Proof.decided("exact.decay.error_rate", "decay.error_rate follows from a claim",
                         best is not None and error <= best,
                         f"error_rate {show(error)} against the claims' rates "
                         + (", ".join(f"{k} {show(v)}" for k, v in rates.items()) or "(none)")),
           Proof.decided("exact.decay.rate", "decay.rate <= min(error_rate, feedback_rate)",
                         rate <= error and rate <= feedback,
                         f"rate {show(rate)}, error_rate {show(error)}, feedback_rate {show(feedback)}")]
    required = decay.get("required")
    if required is not None:
        beta = q(required)
        out.append(Proof.decided("exact.decay.required", "decay.rate > design.decay_rate", rate > beta,
                                 f"rate - decay_rate = {show(rate - beta)} (exact sign)"))
    return out
