"""The exact coupling route: a certified decay rate of the error dynamics at a chosen c.

docs/maths.md, M4: the network error dynamics ``I (x) A_H - c L (x) G H`` (over the
nonzero eigenvalues of L) or ``I (x) A_H - c Lbar (x) G H`` are block triangular in a
Schur basis of L (Lbar), so their spectrum is exactly the union over the eigenvalues
lambda of spec(A_H - c lambda G H); Jordan blocks of L do not matter.  Here lambda is
known only through a certified enclosure (:mod:`cdr_design.synthesis.enclosure`, M6),
and a rate is certified on a whole rectangle of the plane at once (a disc's or a
cluster of discs' bounding box) by one Lyapunov matrix:

    M = A_H - c z G H + beta I (z the middle),   M^* X + X M = -I,   X Hermitian > 0,
    F(w) = M_w^* X + X M_w < 0 beyond rounding at each corner w (rules.robust_lyapunov)

For fixed X, ``F`` is affine in ``(Re mu, Im mu)``, so negative definiteness at the
corners holds on the whole rectangle (convex combinations), and then ``A_H - c mu G H
+ beta I`` is Hurwitz for every mu in it: ``abscissa(A_H - c mu G H) < -beta``.  Each
corner's rounding (forming M, :func:`cdr_design.rules.affine_rounding`, and the
product G H, exact when ``H = [I_n, 0]``, bounded anyway) enters as the perturbation
of :func:`cdr_design.rules.robust_lyapunov`.  The corner form replaces the norm form
``lambda_min(S) > 2 ||X|| c r ||G H||`` (which it implies up to a factor sqrt 2, and
usually beats by far: on 100,000 followers with random weights the norm form could
not certify clusters of discs that the corners do).  The problem is real (A_H, G, H
real), so a region and its mirror image have the same certificate (conjugate every
matrix): discs below the real axis are reflected, and rectangles are clipped to the
upper half plane.

Beside the certificate: :func:`rate_estimate` (numeric).  The grid threshold and the
fastest c, which search c with these tools, are in :mod:`cdr_design.synthesis.fastest`.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from cdr_design.synthesis.enclosure import Enclosure, clusters, merged
from cdr_design.rules import affine_rounding, dot_rounding, robust_lyapunov, robust_lyapunov_many, rounded_up

__all__ = ["RateCertificate", "certified_rate", "rate_estimate", "COARSEN_AT", "RATE_GOAL_LOSS",
           "RATE_TEST_BUDGET", "RATE_BACKOFF_START", "RATE_BACKOFF_FACTOR", "RATE_BACKOFF_STEPS",
           "RATE_REFINE_STEPS", "EIG_CHUNK", "feedback_rate_holds", "certified_feedback_rate"]

#: The enclosure's discs are first grouped into at most this many clusters (the partition
#: of :func:`enclosure.coarsened`), each tested through its bounding rectangle.  A cost
#: knob, not a soundness one: the rectangle contains its members, and a cluster that fails
#: is split.  A test of a 6 x 6 block costs about 0.15 ms, so 256 clusters take tens of ms.
COARSEN_AT = 256
#: Search mode: the goal rate is the numeric rate less this fraction of it.  Clusters that
#: reach it are not refined further; the certified rate is then within this of the
#: numeric one (1e-4: far inside any use of a decay rate, and a few halvings of a cover).
RATE_GOAL_LOSS = 1e-4
#: Rectangle tests allowed in one certified_rate call (about 1.5 s); beyond, not certified.
#: 100,000 followers with random weights (99,999 distinct eigenvalues) take about 3,000.
RATE_TEST_BUDGET = 8192
#: A single disc that misses the goal gets its own rate searched: the first shift tried is
#: ``beta = -abscissa(z) - delta``, ``delta = RATE_BACKOFF_START |abscissa(z)|``.  Quality
#: only: every beta is proven or refused by the rule.
RATE_BACKOFF_START = 1e-9
#: Each failed attempt multiplies delta by this ...
RATE_BACKOFF_FACTOR = 2.0
#: ... up to this many times (``2^64`` from 1e-9 |abscissa| is far past any useful rate).
RATE_BACKOFF_STEPS = 64
#: After the first success, bisections between the last failed and the successful delta
#: (each halves the bracket: the loss of rate is then within 1 + 2^-6 of the least delta found).
RATE_REFINE_STEPS = 6
#: Blocks per batched eigenvalue call (a stack of ``EIG_CHUNK`` k x k matrices).
EIG_CHUNK = 512
#: A rectangle's Lyapunov matrix comes from the Kronecker form up to this block order (a
#: k^2 x k^2 solve, 0.1 ms at k = 6), from the Schur-based solver above it.  Speed only.
KRONECKER_UP_TO = 12


@dataclass(frozen=True)
class RateCertificate:
    """A certified decay rate of the error dynamics over an enclosure.

    Attributes
    ----------
    rate : float
        Proven: for every lambda in the enclosure, every eigenvalue of
        ``A_H - c lambda G H`` has real part ``< -rate``.  May be ``<= 0`` (a proven
        bound, but no stability); ``-inf`` when nothing was proven; ``inf`` for an
        empty enclosure (no eigenvalue to consider).
    abscissa : float
        Numeric max over the enclosure's centres of ``abscissa(A_H - c z G H)``
        (informational; ``nan`` when the enclosure is not certified).
    discs : int
        Regions certified (rectangles around single discs or clusters of discs, after
        reflection to the upper half plane).
    certified : bool
        ``rate > 0`` was proven (and the enclosure was certified).
    worst : complex
        The disc centre that limits the rate (``nan`` when there is none).
    why : str
        Empty when certified.
    """

    rate: float
    abscissa: float
    discs: int
    certified: bool
    worst: complex
    why: str = ""


# ------------------------------------------------------------------- helpers


@dataclass(frozen=True)
class _Problem:
    A_H: np.ndarray
    GH: np.ndarray        # fl(G @ H): exact for H = [I_n, 0]
    real: bool
    k: int
    a_fro: float          # ||A_H||_F
    gh_fro: float         # ||G H||_F
    gh_error: float       # >= ||fl(G H) - G H||_F


def _problem(A_H, G, H) -> _Problem:
    A_H, G, H = np.asarray(A_H), np.asarray(G), np.asarray(H)
    GH = G @ H
    # |fl(G H) - G H| <= dot_rounding(n) |G||H| entrywise (zero in fact for H = [I, 0]).
    gh_error = rounded_up(dot_rounding(H.shape[0]) * float(np.linalg.norm(np.abs(G) @ np.abs(H), "fro")), 3)
    return _Problem(A_H, GH, bool(np.isrealobj(A_H) and np.isrealobj(GH)), A_H.shape[0],
                    float(np.linalg.norm(A_H, "fro")), float(np.linalg.norm(GH, "fro")), gh_error)


def _reflected(centers: np.ndarray, radii: np.ndarray | None = None):
    """Discs below the real axis mirrored above it, and identical centres merged (largest radius).

    Sound for a real problem: ``conj(A_H - c z G H) = A_H - c conj(z) G H``, so the
    spectra at z and conj(z) are mirror images with the same real parts, and a
    certificate X for a region gives ``conj(X)`` for its mirror image.
    """
    z = np.asarray(centers, dtype=complex)
    z = np.where(z.imag < 0, z.conj(), z)
    r = np.zeros(z.size) if radii is None else np.asarray(radii, dtype=float)
    return merged(z, r)


def _abscissae(p: _Problem, c: float, centers: np.ndarray) -> np.ndarray:
    """``abscissa(A_H - c z G H)`` for each centre: batched ``np.linalg.eigvals`` on stacks."""
    out = np.empty(centers.size)
    for start in range(0, centers.size, EIG_CHUNK):
        z = centers[start:start + EIG_CHUNK]
        if p.real and not np.any(z.imag):
            stack = p.A_H[None] - (c * z.real)[:, None, None] * p.GH[None]
        else:
            stack = p.A_H[None] - (c * z)[:, None, None] * p.GH[None]
        out[start:start + EIG_CHUNK] = np.linalg.eigvals(stack).real.max(axis=1)
    return out


@dataclass(frozen=True)
class _Box:
    """A closed rectangle ``[lo_re, hi_re] x [lo_im, hi_im]`` of the complex plane."""

    lo_re: float
    hi_re: float
    lo_im: float
    hi_im: float

    @property
    def corners(self) -> list[complex]:
        res = sorted({self.lo_re, self.hi_re})
        ims = sorted({self.lo_im, self.hi_im})
        return [complex(x, y) for x in res for y in ims]

    @property
    def middle(self) -> complex:
        return complex(self.lo_re + (self.hi_re - self.lo_re) / 2.0, self.lo_im + (self.hi_im - self.lo_im) / 2.0)

    def __str__(self) -> str:
        if self.lo_im == self.hi_im:
            return f"[{self.lo_re:.6g}, {self.hi_re:.6g}]{self.lo_im:+.3g}j"
        return f"[{self.lo_re:.6g}, {self.hi_re:.6g}] x [{self.lo_im:.3g}, {self.hi_im:.3g}]j"


def _box(centers: np.ndarray, radii: np.ndarray, real: bool) -> _Box:
    """The bounding rectangle of the discs, rounded outwards; for a real problem, its upper half only.

    ``fl(x - r)`` is within half an ulp of ``x - r``, so the next float below it is a
    lower bound (and likewise above for ``x + r``).  A real problem's regions are
    mirror-symmetric (:func:`_reflected`), so the part below the real axis needs no
    certificate of its own: ``lo_im`` is clipped at 0 when the rectangle crosses it.
    """
    re, im = centers.real, centers.imag
    box = _Box(float(np.nextafter((re - radii).min(), -np.inf)), float(np.nextafter((re + radii).max(), np.inf)),
               float(np.nextafter((im - radii).min(), -np.inf)), float(np.nextafter((im + radii).max(), np.inf)))
    if real and box.lo_im < 0:
        box = _Box(box.lo_re, box.hi_re, 0.0, max(box.hi_im, 0.0))
    return box


def _shifted(p: _Problem, c: float, w: complex, beta: float) -> tuple[np.ndarray, float]:
    """``M = A_H - c w G H + beta I`` (real when w is, for a real problem) and a bound on
    ``||M - M_exact||_2``: the rounding of forming it (:func:`rules.affine_rounding`) and
    ``c |w| ||fl(G H) - G H||_F``."""
    cw = c * (w.real if (p.real and w.imag == 0) else w)
    M = p.A_H - cw * p.GH + beta * np.eye(p.k)
    error = affine_rounding(p.a_fro, abs(cw), p.gh_fro, beta, p.k) + rounded_up(abs(cw) * p.gh_error, 2)
    return M, rounded_up(error, 1)


def _lyapunov_stack(M: np.ndarray) -> np.ndarray | None:
    """X_i with ``M_i^* X_i + X_i M_i = -I`` for a stack of small M (b, k, k), symmetrised (exactly
    Hermitian), from the Kronecker form ``(I (x) M^* + M^T (x) I) vec X = -vec I`` (column-major
    vec): one batched dense solve of order k^2, far cheaper than a Schur-based solver at k of a
    few.  None when a system is singular (an eigenvalue of M on the imaginary axis).  X need
    solve nothing exactly: the caller proves what it needs of it (:func:`rules.robust_lyapunov`)."""
    b, k, _ = M.shape
    eye = np.eye(k)
    kron = (np.einsum("ij,bkl->bikjl", eye, np.conj(np.swapaxes(M, 1, 2))).reshape(b, k * k, k * k)
            + np.einsum("bji,kl->bikjl", M, eye).reshape(b, k * k, k * k))
    rhs = np.broadcast_to(-eye.reshape(-1, order="F").astype(kron.dtype), (b, k * k))
    try:
        x = np.linalg.solve(kron, rhs[..., None])[..., 0]
    except np.linalg.LinAlgError:
        return None
    X = np.swapaxes(x.reshape(b, k, k), 1, 2)  # column-major vec
    if not np.all(np.isfinite(X)):
        return None
    return (X + np.conj(np.swapaxes(X, 1, 2))) / 2.0


def _lyapunov_small(M: np.ndarray) -> np.ndarray | None:
    """:func:`_lyapunov_stack` for one M; above ``KRONECKER_UP_TO`` (an order-k^2 solve costs k^6),
    the Schur-based solver."""
    k = M.shape[0]
    if k > KRONECKER_UP_TO:
        try:
            with warnings.catch_warnings():  # a singular Lyapunov operator (an axis eigenvalue): None
                warnings.simplefilter("ignore", RuntimeWarning)
                X = sla.solve_continuous_lyapunov(M.conj().T, -np.eye(k))
        except (np.linalg.LinAlgError, ValueError):
            return None
        return (X + X.conj().T) / 2.0 if np.all(np.isfinite(X)) else None
    X = _lyapunov_stack(M[None])
    return None if X is None else X[0]


def _certifies(p: _Problem, c: float, box: _Box, beta: float) -> bool:
    """One Lyapunov matrix proves ``abscissa(A_H - c mu G H) < -beta`` for every mu in the box.

    ``X`` solves ``M^* X + X M = -I`` at the box's middle, symmetrised (exactly
    Hermitian).  For fixed X, ``F(mu) = (A_H - c mu G H + beta I)^* X + X (A_H - c mu G H
    + beta I)`` is affine in ``(Re mu, Im mu)``, so ``F(mu) < 0`` at the corners of the box
    gives ``F < 0`` on all of it (a convex combination of negative definite matrices).
    Each corner is checked by :func:`rules.robust_lyapunov`, with the rounding of that
    corner's M as its perturbation.  Then every eigenvalue of the block at any mu in
    the box has real part ``< -beta`` (``2 Re(lambda) v^* X v = v^* F v - 2 beta v^* X v``).
    """
    M0, _ = _shifted(p, c, box.middle, beta)
    X = _lyapunov_small(M0)
    if X is None:
        return False
    corners = [_shifted(p, c, w, beta) for w in box.corners]
    return robust_lyapunov(X, [M for M, _ in corners], [e for _, e in corners]).holds


def _certifies_many(p: _Problem, c: float, boxes: list[_Box], beta: float) -> np.ndarray:
    """:func:`_certifies` for many boxes at one rate, in batched LAPACK calls: each box's X from
    the Kronecker form at its middle (:func:`_lyapunov_stack`), its corners (repeated to
    four) judged by :func:`rules.robust_lyapunov_many`, the same rule on stacks."""
    if p.k > KRONECKER_UP_TO or len(boxes) < 2:
        return np.array([_certifies(p, c, box, beta) for box in boxes], dtype=bool)
    k = p.k
    eye = np.eye(k)
    mids = np.array([box.middle for box in boxes])
    corners = np.array([(box.corners * 4)[:4] for box in boxes])  # (b, 4)
    if p.real:
        mids = np.where(mids.imag == 0, mids.real, mids)
    cw0 = c * mids
    M0 = p.A_H[None] - cw0[:, None, None] * p.GH[None] + beta * eye[None]
    X = _lyapunov_stack(M0)
    if X is None:  # some rectangle's system is singular: judge them one by one
        return np.array([_certifies(p, c, box, beta) for box in boxes], dtype=bool)
    cw = c * corners
    if p.real:
        cw = np.where(corners.imag == 0, cw.real, cw)
    Ms = p.A_H[None, None] - cw[:, :, None, None] * p.GH[None, None] + beta * eye[None, None]
    error = rounded_up(affine_rounding(p.a_fro, np.abs(cw), p.gh_fro, np.full(cw.shape, beta), k)
                       + rounded_up(np.abs(cw) * p.gh_error, 2), 1)
    return robust_lyapunov_many(X, Ms, error)


def _box_rate(p: _Problem, c: float, box: _Box, absc: float) -> float:
    """The largest beta certified on one box, by geometric back-off from ``-abscissa`` at
    its middle, then bisection; ``-inf`` if no beta within ``RATE_BACKOFF_STEPS`` back-offs."""
    best = -absc
    delta = RATE_BACKOFF_START * abs(absc)
    if not delta > 0:
        delta = RATE_BACKOFF_START * max(1.0, p.a_fro)
    failed = None
    for _ in range(RATE_BACKOFF_STEPS):
        if _certifies(p, c, box, best - delta):
            break
        failed, delta = delta, delta * RATE_BACKOFF_FACTOR
    else:
        return -np.inf
    if failed is not None:
        for _ in range(RATE_REFINE_STEPS):
            mid = (failed + delta) / 2.0
            if _certifies(p, c, box, best - mid):
                delta = mid
            else:
                failed = mid
    return best - delta


def _split(centers: np.ndarray, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two halves of a cluster (by count), cut across the longer side of its centres' bounding box."""
    z = centers[idx]
    coord = z.real if np.ptp(z.real) >= np.ptp(z.imag) else z.imag
    order = idx[np.argsort(coord, kind="stable")]
    half = order.size // 2
    return order[:half], order[half:]


def _disc(z: complex, r: float) -> str:
    return f"|mu - ({z.real:.6g}{z.imag:+.6g}j)| <= {r:.3g}"


# --------------------------------------------------------------- public API


def certified_rate(A_H, G, H, c: float, enc: Enclosure, target: float | None = None) -> RateCertificate:
    """Certify a decay rate of every block ``A_H - c lambda G H``, lambda in the enclosure.

    The discs (reflected to the upper half plane and merged, for a real problem) are
    grouped into at most ``COARSEN_AT`` clusters (:func:`enclosure.clusters`, the
    partition :func:`enclosure.coarsened` uses).  Each cluster's bounding rectangle
    (a superset of its discs) is tested at a goal rate, every rectangle of a level in one
    batch (:func:`_certifies_many`); a cluster that fails is split in two and its halves
    tested at the next level, down to single discs of the enclosure (branch and bound:
    only the clusters near the limiting eigenvalues are refined).  The certified rate is
    the least over the leaves.

    * ``target=None``: the goal is ``rho* - RATE_GOAL_LOSS |rho*|`` with ``rho*`` the
      numeric ``min_z -abscissa(A_H - c z G H)`` over the centres; a single disc that
      misses it gets its own rate searched (:func:`_box_rate`), so the result is
      within ``RATE_GOAL_LOSS`` (relative) of the numeric rate, or below it where an
      enclosure disc is too wide.
    * ``target`` given: the goal is ``target`` and nothing is searched; a deterministic
      pass (``rate = target``) or fail (``rate = -inf``, ``why`` names the disc), which is
      how a stored rate is re-checked.

    More than ``RATE_TEST_BUDGET`` tests: not certified, and ``why`` says so.
    """
    c = float(c)
    if not enc.certified:
        return RateCertificate(-np.inf, np.nan, enc.discs, False, complex(np.nan),
                               f"the eigenvalue enclosure is not certified: {enc.why}")
    p = _problem(A_H, G, H)
    if p.real:
        centers, radii = _reflected(enc.centers, enc.radii)
    else:
        centers, radii = np.asarray(enc.centers, dtype=complex), np.asarray(enc.radii, dtype=float)
    if centers.size == 0:
        return RateCertificate(np.inf, -np.inf, 0, True, complex(np.nan))
    absc = _abscissae(p, c, centers)
    abscissa = float(absc.max())
    # A disc reaching a point where the block is not Hurwitz (its leftmost point is the usual
    # one) cannot be certified at any positive rate: refuse at once rather than search.
    edge = _abscissae(p, c, centers - radii)
    if np.any(edge >= 0):
        i = int(np.argmax(edge))
        return RateCertificate(-np.inf, abscissa, 0, False, complex(centers[i]),
                               f"the disc {_disc(complex(centers[i]), float(radii[i]))} reaches a point where the "
                               f"error dynamics are not Hurwitz (numeric abscissa {edge[i]:.6g} at its leftmost "
                               "point): no rate is certified on it")
    goal = float(target) if target is not None else -abscissa - RATE_GOAL_LOSS * abs(abscissa)
    labels = clusters(centers, COARSEN_AT)
    order = np.argsort(labels, kind="stable")
    pending = list(reversed(np.split(order, np.flatnonzero(np.diff(labels[order])) + 1)))
    leaves: list[tuple[float, complex]] = []
    tests = 0
    while pending:  # level by level: each level's rectangles in one batch (_certifies_many)
        batch, pending = pending, []
        boxes = [_box(centers[idx], radii[idx], p.real) for idx in batch]
        tests += len(batch)
        for idx, box, good in zip(batch, boxes, _certifies_many(p, c, boxes, goal)):
            if good:
                leaves.append((goal, complex(centers[idx[int(np.argmax(absc[idx]))]])))
            elif idx.size > 1:
                low, high = _split(centers, idx)
                pending += [low, high]
            else:
                i = int(idx[0])
                beta = _box_rate(p, c, box, float(absc[i])) if target is None else -np.inf
                if beta == -np.inf:
                    what = (f"the rate {goal:.6g} is not certified" if target is not None
                            else "no Lyapunov certificate at any rate")
                    return RateCertificate(-np.inf, abscissa, len(leaves) + 1, False, complex(centers[i]),
                                           f"{what} on the disc {_disc(complex(centers[i]), float(radii[i]))} "
                                           f"(numeric abscissa at its centre {absc[i]:.6g})")
                leaves.append((beta, complex(centers[i])))
        if tests > RATE_TEST_BUDGET:
            return RateCertificate(-np.inf, abscissa, len(leaves), False, boxes[-1].middle,
                                   f"gave up after {tests:,} Lyapunov tests (more than {RATE_TEST_BUDGET:,}): too "
                                   f"many of the {centers.size:,} enclosure discs lie where the rate is decided, "
                                   "or they are too wide for the goal rate")
    rate, worst = min(leaves, key=lambda leaf: leaf[0])
    why = ""
    if not rate > 0 and abscissa >= 0:
        why = (f"the certified rate {rate:.6g} is not positive: the error dynamics are not Hurwitz at "
               f"c = {c:g} (numeric max abscissa {abscissa:.6g})")
    elif not rate > 0:
        why = (f"the certified rate {rate:.6g} is not positive although every disc centre is Hurwitz "
               f"(numeric max abscissa {abscissa:.6g}): the disc around {worst:.6g} is too wide, it reaches "
               "eigenvalues where the block is not Hurwitz")
    return RateCertificate(float(rate), abscissa, len(leaves), bool(rate > 0), worst, why)


def rate_estimate(A_H, G, H, c: float, centers) -> float:
    """Numeric: ``min over z of -abscissa(A_H - c z G H)`` (``inf`` with no centres).

    Batched ``np.linalg.eigvals`` on stacks; for a real problem the centres are
    reflected to the upper half plane first (same spectra up to conjugation).
    """
    p = _problem(A_H, G, H)
    z = _reflected(centers)[0] if p.real else np.asarray(centers, dtype=complex)
    if z.size == 0:
        return np.inf
    return float(-_abscissae(p, float(c), z).max())


# --------------------------------------------------------------- one matrix (A - BK)


def _closed_loop(A, B, K) -> tuple[np.ndarray, float]:
    """``fl(A - B K)`` and a bound on its distance to the exact ``A - B K`` of the stored numbers:
    each entry of ``B K`` is a sum of m products (``dot_rounding(m) (|B||K|)_ij``), and the
    subtraction rounds once more (``eps |A - BK|_ij``); the Frobenius norm of the entrywise
    bound bounds the 2-norm of the error."""
    A, B, K = (np.asarray(x, dtype=float) for x in (A, B, K))
    M = A - B @ K
    m = B.shape[1]
    err = dot_rounding(m) * (np.abs(B) @ np.abs(K)) + np.finfo(float).eps * np.abs(M)
    return M, float(rounded_up(np.linalg.norm(err, "fro"), 2))


def feedback_rate_holds(A, B, K, rate: float) -> bool:
    """``abscissa(A - BK) < -rate``, proven by one Lyapunov matrix of ``A - BK + rate I``
    (:func:`rules.robust_lyapunov`, with the rounding of forming the matrix as its
    perturbation): not by computed eigenvalues, which an ill-conditioned closed loop
    moves far beyond any rounding margin."""
    M, err = _closed_loop(A, B, K)
    n = M.shape[0]
    shifted = M + rate * np.eye(n)
    err = rounded_up(err + np.finfo(float).eps * abs(rate) * math.sqrt(n), 1)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            X = sla.solve_continuous_lyapunov(shifted.T, -np.eye(n))
    except (np.linalg.LinAlgError, ValueError):
        return False
    X = (X + X.T) / 2.0
    return bool(robust_lyapunov(X, shifted, err).holds)


def certified_feedback_rate(A, B, K) -> float:
    """The largest rate r found with :func:`feedback_rate_holds`, less one more back-off step
    (so that the proof at r has room on another machine), or ``-inf``.

    Back-off from the numeric ``-abscissa(A - BK)`` geometrically (``RATE_BACKOFF_*``)."""
    M, _ = _closed_loop(A, B, K)
    numeric = -float(np.linalg.eigvals(M).real.max())
    delta = RATE_BACKOFF_START * max(1.0, abs(numeric))
    for _ in range(RATE_BACKOFF_STEPS):
        if feedback_rate_holds(A, B, K, numeric - delta):
            r = numeric - 2.0 * delta
            return r if feedback_rate_holds(A, B, K, r) else numeric - delta
        delta *= RATE_BACKOFF_FACTOR
    return -np.inf
