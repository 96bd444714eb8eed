"""cdr-verify's library: trust nothing in a gains file but the spec it embeds.

``check_gains`` re-parses the embedded spec, checks that it is the problem named by
the provenance hash (and, with ``spec_path``, the same problem as that file), and
runs every certificate check of :func:`cdr_design.certify.checks.check_document`.
No cvxpy on this path; the simulation lives in :mod:`cdr_design.simulation`.
"""

from __future__ import annotations

import html
from dataclasses import dataclass
from pathlib import Path


from cdr_design.certify.checks import check_document
from cdr_design.certify.evidence import CheckReport, Check, tally
from cdr_design.errors import SpecError
from cdr_design.gains.reader import parse_gains_text, read_gains_text
from cdr_design.spec import Spec, load_spec, parse_spec, spec_sha256
from cdr_design.threads import one_blas_thread

__all__ = ["CertificateReport", "check_gains", "check_gains_text"]



@dataclass(frozen=True, init=False, repr=False)
class CertificateReport(CheckReport):
    """A gains document, its re-parsed spec, and every check it passed or failed.

    A :class:`CheckReport` whose ``checks`` are the spec checks (the provenance
    hash, and the ``--spec`` file when given) followed by the certificate's; ``exact`` is
    the exact-arithmetic report when one was asked for (``cdr.verify(..., exact=True)``),
    and then ``ok`` also needs every claim proven.
    """

    document: dict
    spec: Spec
    spec_checks: tuple[Check, ...]
    certificate: CheckReport
    text: str | None  # the file's text, for the exact proof (numbers as written)
    exact: object | None  # cdr_design.proof.document.ExactReport

    def __init__(self, document: dict, spec: Spec, spec_checks: tuple[Check, ...],
                 certificate: CheckReport, text: str | None = None, exact=None):
        for name, value in (("checks", tuple(spec_checks) + certificate.checks), ("document", document),
                            ("spec", spec), ("spec_checks", tuple(spec_checks)), ("certificate", certificate),
                            ("text", text), ("exact", exact)):
            object.__setattr__(self, name, value)

    @property
    def ok(self) -> bool:
        """No check failed (a skipped check or an informational entry is not a failure),
        and, when ``exact`` is there, every claim is proven."""
        return super().ok and (self.exact is None or self.exact.proven)

    def summary(self) -> str:
        """One line: the problem, the verdict and the counts."""
        verdict = "VERIFIED" if self.ok else ("FAILED: " + ", ".join(c.key for c in self.failed) if self.failed
                                              else "NOT PROVEN")
        proofs = f"; {self.exact.summary()}" if self.exact is not None else ""
        return (f"{self.spec.name} ({self.spec.design.mode.value}, N = {self.spec.graph.N}): {verdict}; "
                f"{tally(self.checks, 'certificate')}{proofs}")

    def __repr__(self) -> str:
        return f"<CertificateReport {self.summary()}>"

    def _repr_html_(self) -> str:
        """The checks as an HTML table (a notebook's rich display)."""
        esc = html.escape

        def num(x) -> str:
            return "" if x is None else f"{x:.4g}"

        rows = "".join(f"<tr><td>{esc(c.status.value)}</td><td style='text-align:left'>{esc(c.name)}</td>"
                       f"<td>{num(c.value)}</td><td>{num(c.margin)}</td>"
                       f"<td style='text-align:left'>{esc(c.detail)}</td></tr>" for c in self.checks)
        head = "<tr><th>status</th><th>check</th><th>value</th><th>margin</th><th>why</th></tr>"
        return (f"<table><caption style='text-align:left'><b>CertificateReport</b> {esc(self.summary())}"
                f"</caption>{head}{rows}</table>")


def _embedded_spec(doc: dict, where: str) -> Spec:
    try:
        # the certificate needs the design's memory only; the simulation's is judged
        # before anything simulates it (cdr_design.simulation.run.check_simulation_memory)
        return parse_spec(doc["spec"], source=f"{where} (embedded spec)", simulation_memory=False)
    except SpecError as exc:
        raise exc.under("spec") from None


def _differing_sections(a: dict, b: dict) -> list[str]:
    out = []
    for key in sorted(set(a) | set(b)):
        if a.get(key) != b.get(key):
            if isinstance(a.get(key), dict) and isinstance(b.get(key), dict):
                out += [f"{key}.{sub}" for sub in _differing_sections(a[key], b[key])]
            else:
                out.append(key)
    return out


def _spec_checks(doc: dict, spec: Spec, spec_path: Path | None) -> list[Check]:
    embedded_hash = spec_sha256(spec)
    stored = doc["provenance"]["spec_sha256"]
    checks = [Check.of("provenance.spec_sha256", "provenance.spec_sha256 is the embedded spec's", stored == embedded_hash, None, None, None,
                    f"stored {stored}, embedded spec hashes to {embedded_hash}")]
    if spec_path is not None:
        given = load_spec(spec_path)
        given_hash = spec_sha256(given)
        given_norm, embedded_norm = given.normalised(), spec.normalised()
        same = given_hash == embedded_hash and given_norm == embedded_norm
        diff = _differing_sections(given_norm, embedded_norm)
        detail = (f"{spec_path} hashes to {given_hash}, the same problem" if same else
                  f"{spec_path} is a different problem: it hashes to {given_hash} against the "
                  f"embedded {embedded_hash}; differing fields: {', '.join(diff) or '(none by value)'}")
        checks.append(Check.of("spec_file", f"the gains are for {spec_path}", same, None, None, None, detail))
    return checks


def check_gains(gains_path: str | Path, spec_path: str | Path | None = None) -> CertificateReport:
    """Read a gains file and re-check everything in it.

    Raises
    ------
    SpecError
        The file is unreadable, not strict JSON, breaks the schema of
        :mod:`cdr_design.gains.format` (a missing required key included), or its
        embedded spec (or ``spec_path``) is not a valid spec (exit 2).  Failed
        checks do not raise: see ``ok``.
    """
    return check_gains_text(read_gains_text(gains_path), str(gains_path), spec_path)


def check_gains_text(text: str, source: str, spec_path: str | Path | None = None) -> CertificateReport:
    """:func:`check_gains` of a gains document's JSON text; ``source`` names it in errors."""
    doc = parse_gains_text(text, source)
    spec = _embedded_spec(doc, source)
    with one_blas_thread():  # small dense re-checks (cdr_design/threads.py)
        report = check_document(doc, spec)  # validates the schema first (exit 2), then judges
    spec_checks = _spec_checks(doc, spec, Path(spec_path) if spec_path is not None else None)
    return CertificateReport(doc, spec, tuple(spec_checks), report, text)
