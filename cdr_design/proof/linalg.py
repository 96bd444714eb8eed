"""Exact rational linear algebra for proofs: definiteness and Hurwitz stability, decided exactly.

Every function takes python-flint ``fmpq_mat`` matrices (exact rationals) and returns a
:class:`Sign`: whether the property holds, the exact number that decides it, and a
sentence saying so.  No floating point is involved in any decision.

* Definiteness: the signs of the exact characteristic polynomial (python-flint's
  ``charpoly``, in C).  A symmetric matrix has real eigenvalues, so they are all positive
  iff every elementary symmetric function ``e_k`` of them is positive (all ``>= 0`` for
  semidefinite).  Chosen over an exact ``L D L'`` in Python rationals by speed, measured
  with python-flint 0.9 on random 96 x 96 matrices: charpoly 0.12 s against 6.4 s
  (6 x 6: 0.25 ms; 24 x 24: 1 ms).  A refutation is explained by the first leading
  principal minor that is not positive (Sylvester), found with exact determinants.
* Hurwitz stability of a real matrix: the Routh array of the exact characteristic
  polynomial ``p(s) = s^n + a_1 s^(n-1) + ... + a_n`` (every ``a_i > 0`` and every entry
  of the first column positive; equivalent to Lienard-Chipart).
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

from flint import fmpq, fmpq_mat

__all__ = ["Sign", "q", "qmat", "symmetric", "positive_definite", "negative_definite",
           "positive_semidefinite", "hurwitz", "shifted", "show"]


@dataclass(frozen=True)
class Sign:
    """An exact verdict: ``holds``, the exact number that decided it, and why."""

    holds: bool
    value: fmpq | None
    detail: str


def q(x) -> fmpq:
    """An exact rational: ints, ``Fraction``, ``fmpq``, decimal strings exactly; a float by its
    exact binary value (never through its decimal repr)."""
    if isinstance(x, fmpq):
        return x
    if isinstance(x, bool):
        raise TypeError("a boolean is not a number")
    if isinstance(x, int):
        return fmpq(x)
    if isinstance(x, float):
        n, d = x.as_integer_ratio()
        return fmpq(n, d)
    if isinstance(x, str):
        x = Fraction(x)
    if isinstance(x, Fraction):
        return fmpq(x.numerator, x.denominator)
    raise TypeError(f"not an exact number: {x!r}")


def qmat(rows) -> fmpq_mat:
    """An ``fmpq_mat`` from a list of rows (each entry through :func:`q`), or from an fmpq_mat."""
    if isinstance(rows, fmpq_mat):
        return rows
    rows = [list(r) for r in rows]
    n = len(rows)
    m = len(rows[0]) if n else 0
    return fmpq_mat(n, m, [q(x) for r in rows for x in r])


def show(x: fmpq | None) -> str:
    """An exact rational for a message: its value to 3 significant digits (the sign is exact)."""
    if x is None:
        return "none"
    if x == 0:
        return "0 exactly"
    num, den = int(x.p), int(x.q)
    try:
        value = float(Fraction(num, den))
    except OverflowError:
        value = None
    if value is None or value == 0.0:  # beyond the float range: its binary order of magnitude
        return f"{'-' if num < 0 else ''}~2^{abs(num).bit_length() - den.bit_length()}"
    return f"{value:.3g}"


def symmetric(M: fmpq_mat) -> bool:
    n = M.nrows()
    return M.ncols() == n and all(M[i, j] == M[j, i] for i in range(n) for j in range(i + 1, n))


def _rows(M: fmpq_mat) -> list[list[fmpq]]:
    n, m = M.nrows(), M.ncols()
    return [[M[i, j] for j in range(m)] for i in range(n)]


def _elementary(M: fmpq_mat) -> list[fmpq]:
    """``e_1 .. e_n``, the elementary symmetric functions of the eigenvalues of M:
    ``det(s I - M) = sum_k (-1)^k e_k s^(n-k)`` (python-flint's charpoly, exact)."""
    n = M.nrows()
    c = [fmpq(x) for x in M.charpoly().coeffs()]  # lowest degree first, c[n] = 1
    c += [fmpq(0)] * (n + 1 - len(c))
    return [c[n - k] * (-1) ** k for k in range(1, n + 1)]


def _leading_minor(M: fmpq_mat) -> tuple[int, fmpq]:
    """The first leading principal minor that is not positive, and its value (explains a refutation)."""
    n = M.nrows()
    for k in range(1, n + 1):
        sub = fmpq_mat(k, k, [M[i, j] for i in range(k) for j in range(k)])
        d = sub.det()
        if d <= 0:
            return k, d
    return n, M.det()


def positive_definite(M: fmpq_mat, what: str = "the matrix") -> Sign:
    """``M > 0`` exactly (M must be exactly symmetric).

    Decided by the signs of the characteristic polynomial: the eigenvalues of a symmetric
    matrix are real, so they are all positive iff every ``e_k > 0``.  A refutation names
    the first leading principal minor that is not positive (Sylvester's criterion)."""
    if not symmetric(M):
        return Sign(False, None, f"{what} is not exactly symmetric")
    e = _elementary(M)
    if all(x > 0 for x in e):
        return Sign(True, e[-1], f"{what} is positive definite (exact: every coefficient of its characteristic "
                                 f"polynomial alternates in sign; det = {show(e[-1])})")
    k, d = _leading_minor(M)
    return Sign(False, d, f"{what} is not positive definite: its leading minor {k} is {show(d)} (exact sign)")


def negative_definite(M: fmpq_mat, what: str = "the matrix") -> Sign:
    """``M < 0`` exactly: ``-M > 0``."""
    s = positive_definite(-M, what=what)
    detail = (s.detail.replace("is positive definite", "is negative definite")
                      .replace("is not positive definite: its leading minor", "is not negative definite: the leading "
                               "minor of its negative"))
    return Sign(s.holds, s.value, detail)


def positive_semidefinite(M: fmpq_mat, what: str = "the matrix") -> Sign:
    """``M >= 0`` exactly: every ``e_k >= 0`` (real eigenvalues, none negative)."""
    if not symmetric(M):
        return Sign(False, None, f"{what} is not exactly symmetric")
    e = _elementary(M)
    bad = next((k for k, x in enumerate(e, start=1) if x < 0), None)
    if bad is None:
        return Sign(True, e[-1], f"{what} is positive semidefinite (exact: no coefficient of its characteristic "
                                 "polynomial has the wrong sign)")
    return Sign(False, e[bad - 1], f"{what} is not positive semidefinite: the elementary symmetric function "
                                   f"e_{bad} of its eigenvalues is {show(e[bad - 1])} (exact sign)")


def shifted(M: fmpq_mat, beta) -> fmpq_mat:
    """``M + beta I`` exactly."""
    n = M.nrows()
    b = q(beta)
    out = fmpq_mat(M)
    for i in range(n):
        out[i, i] = out[i, i] + b
    return out


def hurwitz(M: fmpq_mat, what: str = "the matrix") -> Sign:
    """Every eigenvalue of the real square ``M`` has negative real part, exactly.

    The Routh array of the exact characteristic polynomial ``s^n + a_1 s^(n-1) + ... + a_n``:
    every root is in the open left half-plane iff every entry of the array's first column
    is positive (a zero entry means a root on the imaginary axis or to its right, so it
    refutes too).  Equivalent to Lienard-Chipart (the first-column entries are ratios of
    consecutive Hurwitz determinants) at O(n^2) rational operations instead of n / 2
    determinants: at n = 24 with large denominators, 0.2 s per matrix by determinants.
    """
    n = M.nrows()
    if n == 0:
        return Sign(True, None, f"{what} is empty")
    coeffs = [fmpq(c) for c in M.charpoly().coeffs()]  # lowest degree first
    a = [c / coeffs[n] for c in reversed(coeffs)]      # a[0] = 1, a[i] of s^(n-i)
    for i in range(1, n + 1):
        if a[i] <= 0:
            return Sign(False, a[i], f"{what} is not Hurwitz: the coefficient of s^{n - i} of its "
                                     f"characteristic polynomial is {show(a[i])} (exact sign; all must "
                                     "be positive)")
    upper, lower = a[0::2], a[1::2]
    least = None
    for row in range(1, n + 1):  # the first column of row `row` of the Routh array is lower[0]
        head = lower[0] if lower else fmpq(0)
        if head <= 0:
            return Sign(False, head, f"{what} is not Hurwitz: entry {row + 1} of the first column of the Routh "
                                     f"array of its characteristic polynomial is {show(head)} (exact sign)")
        least = head if least is None or head < least else least
        nxt = [(head * (upper[j + 1] if j + 1 < len(upper) else fmpq(0))
                - upper[0] * (lower[j + 1] if j + 1 < len(lower) else fmpq(0))) / head
               for j in range(max(len(upper) - 1, 0))]
        upper, lower = lower, nxt  # row `row + 1` has ceil((n - row) / 2) >= 1 entries while row < n
    return Sign(True, least, f"{what} is Hurwitz: every entry of the Routh array's first column is positive "
                             "(exact)")
