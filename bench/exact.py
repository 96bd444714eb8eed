"""cdr-verify --exact's work (the proof only, the float checks apart)."""

from __future__ import annotations

from common import Row, best_of
from workloads import order_doc, paper_doc, spec_for


def rows() -> list[Row]:
    from cdr_design.pipeline import design
    from cdr_design.proof.document import prove_document
    from cdr_design.spec import parse_spec

    base_doc = design(parse_spec(paper_doc())).document()
    base = best_of(lambda: prove_document(base_doc), 3)
    out = []
    doc24 = design(parse_spec(order_doc(100, 24))).document()
    out.append(Row("exact", "exact proof, k = 24, 100 agents", best_of(lambda: prove_document(doc24), 1),
                   "the paper's example (k = 6, 5 agents)", base))
    big = design(spec_for(20_000, "leader-follower")).document()
    report = prove_document(big)
    out.append(Row("exact", "exact proof, formation of 20,000", report.seconds,
                   "the paper's example (k = 6, 5 agents)", base))
    return out
