"""Design and spec parsing at scale, each against the same work at a smaller size."""

from __future__ import annotations

from common import Row, best_of
from workloads import ring_doc, spec_for


def rows() -> list[Row]:
    from cdr_design.pipeline import design
    from cdr_design.spec import parse_spec

    out = []
    small, large = ring_doc(1000), ring_doc(10_000)
    base = best_of(lambda: parse_spec(small), 3)
    t = best_of(lambda: parse_spec(large), 3)
    out.append(Row("design", "parse spec, ring of 10,000 (3N edges)", t, "the same at 1,000 (x10 = linear)",
                   base * 10, note="best of 3; speed-up 1 = linear in N"))
    design(spec_for(20, "leader-follower"))  # warm up: imports cvxpy, first Clarabel call
    for mode in ("leader-follower", "adaptive"):
        base = best_of(lambda: design(spec_for(100, mode)), 3)
        for N in (1000, 10_000):
            spec = spec_for(N, mode)
            t = best_of(lambda: design(spec), 1)
            out.append(Row("design", f"design() {mode}, {N:,} agents", t,
                           f"the same at 100 (x{N // 100} = linear)", base * N / 100,
                           note="speed-up above 1: better than linear (the observer SDP is paid once)"))
    base = best_of(lambda: design(spec_for(100, "leader-follower")), 3)
    big = spec_for(100_000, "leader-follower")
    t = best_of(lambda: design(big), 2)
    out.append(Row("design", "design() leader-follower, 100,000 agents", t, "the same at 100 (x1000 = linear)",
                   base * 1000, note="best of 2"))
    return out
