"""The exact coupling route, proven exactly: ``A_H - c lambda G H + rho I`` Hurwitz for every lambda.

docs/maths.md, M4: the error dynamics are block triangular over the eigenvalues lambda
of Lbar (the nonzero ones of L), so the claim "decay rate rho at the deployed c" is that
``M(lambda) = A_H + rho I - c lambda G H`` is Hurwitz for each of them.  The components of
M6 (a) are exact (:mod:`cdr_design.proof.spectral`), so each block is judged alone:

* **singleton**: lambda is the exact diagonal; one exact Lienard-Chipart test
  (:func:`cdr_design.proof.linalg.hurwitz`) per distinct value.  A failure refutes the
  claim (that lambda is an eigenvalue).  Above :data:`SEGMENT_AT` distinct values,
  segments of consecutive values get one Lyapunov certificate each (below), halved on
  failure down to single values.
* **larger block** (a non-source block, or a source's grounded reduction R): python-flint's
  ``acb_mat.eig`` returns rigorous balls containing the eigenvalues (clusters for
  multiple ones).  Each ball lies in a rational rectangle.  A rational Hermitian ``X``
  (a float Lyapunov solve at the centre, rationalised) with ``X > 0`` and ``F(w) = M_w^* X +
  X M_w < 0`` exactly at the 4 corners ``w`` proves ``M_mu`` Hurwitz for every mu in the
  rectangle: F is affine in ``(Re mu, Im mu)``, so it is negative on the convex hull of the
  corners.  Complex Hermitian matrices are judged through the real symmetric embedding
  ``[[Re, -Im], [Im, Re]]`` (same eigenvalues, each twice).
* When a rectangle fails and the block is small (``m k <= KRONECKER_CAP``), the block is
  decided exactly as a whole: ``I (x) (A_H + rho I) - c B (x) G H`` (its spectrum is the union
  of the spectra of ``M(lambda)`` over eig(B)) by Lienard-Chipart; that also refutes.
  Otherwise "not proven".  Blocks above :data:`BLOCK_CAP` agents are not attempted.
"""

from __future__ import annotations

import warnings

import numpy as np
import scipy.linalg as sla
from flint import acb_mat, ctx, fmpq, fmpq_mat

from cdr_design.proof.linalg import (
    hurwitz,
    negative_definite,
    positive_definite,
    q,
    shifted,
    show,
)
from cdr_design.proof.outcome import ProofOutcome
from cdr_design.proof.rational import block
from cdr_design.proof.spectral import (
    Bound,
    Components,
    block_matrix,
    grounded,
    to_float,
)

__all__ = ["prove_rate", "BLOCK_CAP", "KRONECKER_CAP", "PRECISIONS", "SEGMENT_AT"]

#: The largest block (agents) given eigenvalue enclosures and Lyapunov certificates.
BLOCK_CAP = 60
#: The largest order ``m k`` decided as one Kronecker matrix when a rectangle fails.
KRONECKER_CAP = 48
#: More distinct singleton eigenvalues than this are covered by segments (one Lyapunov
#: certificate each) instead of one Lienard-Chipart test each.  Cost only.
SEGMENT_AT = 16
#: Working precisions (bits) of the ball eigenvalue enclosure, tried in turn.
PRECISIONS = (53, 128, 256)


def _exact(x) -> fmpq:
    """An arb midpoint or radius (a dyadic number) as the exact rational it is."""
    m, e = x.man_exp()
    m, e = int(m), int(e)
    return fmpq(m * 2 ** e) if e >= 0 else fmpq(m, 2 ** (-e))


def _boxes(balls) -> list[tuple[fmpq, fmpq, fmpq, fmpq]] | None:
    out = []
    for b in balls:
        re, im = b.real, b.imag
        if not (re.is_finite() and im.is_finite()):
            return None
        xm, xr, ym, yr = _exact(re.mid()), _exact(re.rad()), _exact(im.mid()), _exact(im.rad())
        out.append((xm - xr, xm + xr, ym - yr, ym + yr))
    return out


def _rectangles(L: fmpq_mat) -> tuple[list[tuple[fmpq, fmpq, fmpq, fmpq]] | None, str]:
    """Rational rectangles ``(x_lo, x_hi, y_lo, y_hi)`` whose union contains every eigenvalue of L,
    and how they were found.

    First ``acb_mat.eig`` (rigorous balls; it fails to isolate a multiple eigenvalue); then the
    roots of the exact characteristic polynomial (``fmpq_poly.complex_roots``: rigorous
    isolation, multiple roots included, since the squarefree factorisation is exact)."""
    old = ctx.prec
    try:
        for prec in PRECISIONS:
            ctx.prec = prec
            try:
                boxes = _boxes(acb_mat(L).eig(multiple=True))
            except (ValueError, ZeroDivisionError):
                continue
            if boxes is not None:
                return boxes, "acb_mat.eig"
        ctx.prec = PRECISIONS[0]
        try:
            roots = [r for f, _ in L.charpoly().factor_squarefree()[1] for r, _ in f.complex_roots()]
        except (ValueError, ZeroDivisionError):
            return None, ""
        boxes = _boxes(roots)
        return (boxes, "roots of the exact charpoly") if boxes is not None else (None, "")
    finally:
        ctx.prec = old


def _embed(re: fmpq_mat, im: fmpq_mat) -> fmpq_mat:
    return block([[re, -im], [im, re]])


def _hermitian_rational(X: np.ndarray) -> tuple[fmpq_mat, fmpq_mat]:
    k = X.shape[0]
    Xr, Xi = fmpq_mat(k, k), fmpq_mat(k, k)
    for i in range(k):
        Xr[i, i] = q(float(X[i, i].real))
        for j in range(i + 1, k):
            z = (X[i, j] + np.conj(X[j, i])) / 2.0
            Xr[i, j] = Xr[j, i] = q(float(z.real))
            Xi[i, j] = q(float(z.imag))
            Xi[j, i] = -Xi[i, j]
    return Xr, Xi


class _Rate:
    """``M(mu) = base - c mu G H`` with ``base = A_H + rho I``, exact, and its float copies."""

    def __init__(self, A_H: fmpq_mat, GH: fmpq_mat, c: fmpq, rho: fmpq):
        self.base = shifted(A_H, rho)
        self.cGH = GH * c
        self.k = A_H.nrows()
        self.base_f, self.cGH_f = to_float(self.base), to_float(self.cGH)

    def at(self, lam: fmpq) -> fmpq_mat:
        return self.base - self.cGH * lam

    def rectangle(self, x_lo, x_hi, y_lo, y_hi) -> bool:
        """A Lyapunov certificate of ``M(mu)`` Hurwitz on the whole rectangle, exactly."""
        centre = complex(float((x_lo + x_hi) / 2), float((y_lo + y_hi) / 2))
        Mf = self.base_f.astype(complex) - centre * self.cGH_f
        try:
            with warnings.catch_warnings():  # a witness only: a near-singular solve just fails the exact test
                warnings.simplefilter("ignore", RuntimeWarning)
                X = sla.solve_continuous_lyapunov(Mf.conj().T, -np.eye(self.k))
        except (np.linalg.LinAlgError, ValueError):
            return False
        if not np.all(np.isfinite(X)):
            return False
        Xr, Xi = _hermitian_rational(X)
        EX = _embed(Xr, Xi)
        if not positive_definite(EX).holds:
            return False
        corners = dict.fromkeys((x, y) for x in (x_lo, x_hi) for y in (y_lo, y_hi))  # 2 on a segment
        for x, y in corners:
            EM = _embed(self.base - self.cGH * x, self.cGH * (-y))
            F = EM.transpose() * EX + EX * EM
            if not negative_definite(F).holds:
                return False
        return True

    def kronecker(self, B: fmpq_mat) -> fmpq_mat:
        m, k = B.nrows(), self.k
        out = fmpq_mat(m * k, m * k)
        for a in range(m):
            for b in range(m):
                lab = B[a, b]
                for i in range(k):
                    for j in range(k):
                        v = -lab * self.cGH[i, j]
                        if a == b:
                            v += self.base[i, j]
                        if v != 0:
                            out[a * k + i, b * k + j] = v
        return out


def _block(rate: _Rate, L: fmpq_mat, label: str) -> Bound:
    m = L.nrows()
    if m > BLOCK_CAP:
        return Bound(ProofOutcome.NOT_PROVEN, f"{label}: {m} agents is above the cap {BLOCK_CAP} of the enclosure "
                                         "and Lyapunov route")
    rects, how = _rectangles(L)
    if rects is not None and all(rate.rectangle(*r) for r in rects):
        return Bound(ProofOutcome.PROVEN, f"{label}: {len(rects)} eigenvalue enclosures ({how}), an exact Lyapunov "
                                     "certificate on each")
    if m * rate.k <= KRONECKER_CAP:
        s = hurwitz(rate.kronecker(L), what=f"the error dynamics of {label}")
        return Bound(ProofOutcome.PROVEN if s.holds else ProofOutcome.REFUTED, s.detail)
    why = "no ball enclosure" if rects is None else "a rectangle without a Lyapunov certificate"
    return Bound(ProofOutcome.NOT_PROVEN, f"{label} ({m} agents): {why}, and too large ({m * rate.k}) for the "
                                     f"exact Kronecker test (cap {KRONECKER_CAP})")


def _singletons(rate: _Rate, values: list[fmpq]) -> tuple[Bound | None, str]:
    """Every singleton eigenvalue (exact, real, sorted) proven, or the first refutation.

    Up to :data:`SEGMENT_AT` values: one exact Lienard-Chipart test each.  More (random
    weights give one per follower): a segment ``[lo, hi]`` of consecutive values gets one
    Lyapunov certificate (the rectangle test with ``Im = 0``: F is affine in lambda, so
    negative at both ends means negative between); a segment that fails is halved, and a
    single value left is decided by Lienard-Chipart (which refutes)."""
    def single(lam: fmpq) -> Bound | None:
        s = hurwitz(rate.at(lam), what=f"A_H - c lambda G H + rho I at the eigenvalue lambda = {show(lam)}")
        return None if s.holds else Bound(ProofOutcome.REFUTED, s.detail)

    if len(values) <= SEGMENT_AT:
        return next((b for b in map(single, values) if b is not None), None), "Lienard-Chipart each"
    stack, segments, tests = [(0, len(values))], 0, 0
    while stack:
        i, j = stack.pop()
        if j - i == 1:
            b = single(values[i])
            if b is not None:
                return b, ""
            tests += 1
        elif rate.rectangle(values[i], values[j - 1], fmpq(0), fmpq(0)):
            segments += 1
        else:
            mid = (i + j) // 2
            stack += [(mid, j), (i, mid)]
    return None, f"{segments:,} segments with a Lyapunov certificate each, {tests:,} by Lienard-Chipart"


def prove_rate(comps: Components, A_H: fmpq_mat, GH: fmpq_mat, c: fmpq, rho: fmpq) -> Bound:
    """``A_H - c lambda G H + rho I`` Hurwitz for every eigenvalue lambda considered, exactly."""
    rate = _Rate(A_H, GH, c, rho)
    rows = comps.rows
    values = sorted({rows[comps.members[k][0]].get(comps.members[k][0], fmpq(0))
                     for k in comps.singletons if not comps.source[k]})
    if comps.leaderless and sum(comps.source) != 1:
        values = [fmpq(0)] + values  # each source beyond one adds a zero eigenvalue to the disagreement
    refuted, how = _singletons(rate, values)
    if refuted is not None:
        return refuted
    notes = [f"{len(values):,} distinct singleton eigenvalues ({how})"] if values else []
    blocks = 0
    for k, idx in enumerate(comps.members):
        if comps.source[k]:
            if len(idx) == 1:
                continue
            L = grounded(block_matrix(rows, idx))
            label = "the source component's grounded reduction"
        elif len(idx) > 1:
            L = block_matrix(rows, idx)
            label = f"a component of {len(idx)} agents"
        else:
            continue
        b = _block(rate, L, label)
        if b.outcome is not ProofOutcome.PROVEN:
            return b
        blocks += 1
        notes.append(b.detail)
    return Bound(ProofOutcome.PROVEN, f"A_H - c lambda G H + rho I (rho = {show(rho)}) is Hurwitz for every eigenvalue, exactly: "
                                 + "; ".join(notes[:4]) + (f"; ... ({blocks} blocks)" if blocks > 3 else ""))
