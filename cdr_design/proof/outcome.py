"""The outcome of one exact proof: proven, refuted, or not proven (and why)."""

from __future__ import annotations

from dataclasses import dataclass

from cdr_design.spec.model import Word

from cdr_design.proof.linalg import Sign

__all__ = ["ProofOutcome", "Proof"]


class ProofOutcome(Word):
    """``proven``: the claim holds exactly; ``refuted``: it is false exactly (the sign found
    is in the detail); ``not proven``: the method ran out (the detail says which and why)."""

    PROVEN = "proven"
    REFUTED = "refuted"
    NOT_PROVEN = "not proven"


@dataclass(frozen=True)
class Proof:
    """One claim judged exactly, with a stable ``key`` (tests match on it) and the words."""

    key: str
    name: str
    outcome: ProofOutcome
    detail: str

    @classmethod
    def of(cls, key: str, name: str, sign: Sign) -> "Proof":
        """PROVEN when the exact sign holds, else REFUTED."""
        return cls(key, name, ProofOutcome.PROVEN if sign.holds else ProofOutcome.REFUTED, sign.detail)

    @classmethod
    def decided(cls, key: str, name: str, holds: bool, detail: str) -> "Proof":
        return cls(key, name, ProofOutcome.PROVEN if holds else ProofOutcome.REFUTED, detail)

    @classmethod
    def not_proven(cls, key: str, name: str, why: str) -> "Proof":
        return cls(key, name, ProofOutcome.NOT_PROVEN, why)

    @property
    def proven(self) -> bool:
        return self.outcome is ProofOutcome.PROVEN
