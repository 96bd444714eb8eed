"""Rational approximations of ``exp(z)`` in partial fractions, for the stiff propagator
(:mod:`cdr_design.simulation.stiff`, docs/maths.md M18): the uniform (Caratheodory-Fejer)
approximation on the negative real axis, and a Pade approximant, A-stable."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

__all__ = ["Rational", "UNIFORM", "PADE"]


@dataclass(frozen=True)
class Rational:
    """``r(z) = sum_k residues[k] / (z - poles[k])``, an approximation of ``exp(z)``.

    Poles come in conjugate pairs (or are real) and so do the residues, so ``r(hA) y``
    is real for real ``A`` and ``y``; only the poles with ``Im >= 0`` are factorised.

    Attributes
    ----------
    name : str
    poles, residues : ndarray of complex
    real_axis_error : float
        ``max |r(x) - exp(x)|`` over 4,000 points ``x`` in ``[-1e4, 0]``
        (log-spaced, and 0), measured when the function was built.
    amplification : float
        ``sum_k |residues[k] / poles[k]|``: how much a partial-fraction evaluation near
        the origin amplifies the rounding of one solve.
    """

    name: str
    poles: np.ndarray
    residues: np.ndarray
    real_axis_error: float
    amplification: float

    def __call__(self, z) -> np.ndarray:
        z = np.asarray(z, dtype=complex)
        return (self.residues / (z[..., None] - self.poles)).sum(axis=-1)

    @classmethod
    def of(cls, name: str, poles: np.ndarray, residues: np.ndarray) -> "Rational":
        poles, residues = np.asarray(poles, complex), np.asarray(residues, complex)
        x = np.concatenate([[0.0], -np.logspace(-6, 4, 4000)])
        probe = cls(name, poles, residues, 0.0, 0.0)
        err = float(np.abs(probe(x) - np.exp(x)).max())
        return cls(name, poles, residues, err, float(np.abs(residues / poles).sum()))


def _caratheodory_fejer(n: int, K: int = 75, nf: int = 1024, scale: float = 9.0) -> Rational:
    """The type (n, n) Caratheodory-Fejer approximation of ``exp`` on ``(-inf, 0]``, less its constant.

    Trefethen, Weideman and Schmelzer (BIT 46, 2006, Fig. 4.1): ``(-inf, 0]`` is mapped to
    the unit interval by ``x = scale (t - 1) / (t + 1)``, the Chebyshev coefficients of the
    transplanted ``exp`` are computed by FFT, and the CF approximant comes from the
    ``(n + 1)``-th singular vector of their Hankel matrix; its poles and residues are mapped
    back.  The constant term (``r(-inf)``, of the size of the error) is dropped, so
    ``r(-inf) = 0`` exactly.
    """
    w = np.exp(2j * np.pi * np.arange(nf) / nf)
    t = w.real
    with np.errstate(divide="ignore", over="ignore"):
        F = np.exp(scale * (t - 1.0) / (t + 1.0 + 1e-16))
    c = np.fft.fft(F).real / nf
    f = np.polyval(c[K::-1], w)
    U, S, Vh = np.linalg.svd(scipy.linalg.hankel(c[1 : K + 1]))
    s, u, v = S[n], U[::-1, n], Vh[n].conj()
    pad = np.zeros(nf - K)
    b = np.fft.fft(np.concatenate([u, pad])) / np.fft.fft(np.concatenate([v, pad]))
    rt = f - s * w**K * b
    roots = np.roots(v)
    qk = roots[np.abs(roots) > 1.0]
    pt = rt * np.polyval(np.poly(qk), w)
    ptc = (np.fft.fft(pt) / nf).real[n::-1]
    ck = np.array([np.polyval(ptc, q) / np.polyval(np.poly(np.delete(qk, k)), q) for k, q in enumerate(qk)])
    zk = scale * (qk - 1.0) ** 2 / (qk + 1.0) ** 2
    ck = 4.0 * ck * zk / (qk**2 - 1.0)
    return Rational.of(f"Caratheodory-Fejer ({n},{n})", zk, ck)


def _pade(k: int) -> Rational:
    """The (k, k + 1) Pade approximation of ``exp`` (L-stable), in partial fractions.

    ``N(z) = sum_i (2k+1-i)! k! / ((2k+1)! i! (k-i)!) z^i``,
    ``D(z) = sum_i (2k+1-i)! (k+1)! / ((2k+1)! i! (k+1-i)!) (-z)^i``; the residue at a
    root ``p`` of D is ``N(p) / D'(p)``.  The coefficients are exact rationals and the
    roots and residues are computed in 128-bit ball arithmetic (python-flint), then
    rounded once: in double precision (numpy's companion-matrix roots) ``r(0)`` was off
    by 1.5e-12, an error every step repeats.
    """
    from flint import acb, arb, ctx, fmpq, fmpq_poly

    j, f = k + 1, math.factorial
    num = [fmpq(f(k + j - i) * f(k), f(k + j) * f(i) * f(k - i)) for i in range(k + 1)]
    den = [fmpq(f(k + j - i) * f(j) * (-1) ** i, f(k + j) * f(i) * f(j - i)) for i in range(j + 1)]
    dden = [d * i for i, d in enumerate(den)][1:]

    def at(coeffs, z):
        out = acb(0)
        for c in reversed(coeffs):
            out = out * z + acb(arb(c))
        return out

    prec, ctx.prec = ctx.prec, 128
    try:
        roots = [p for p, _ in fmpq_poly(den).complex_roots()]
        poles = np.array([complex(p) for p in roots])
        residues = np.array([complex(at(num, p) / at(dden, p)) for p in roots])
    finally:
        ctx.prec = prec
    return Rational.of(f"Pade ({k},{j})", poles, residues)


#: Resolves every mode near the negative real axis, stiff or not (7 complex solves).
UNIFORM: Rational = _caratheodory_fejer(14)
#: Accurate near the origin, L-stable elsewhere (1 real + 2 complex solves).
PADE: Rational = _pade(4)


