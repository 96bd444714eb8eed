"""Rigorous Bauer-Fike and Gershgorin discs for stacks of small dense blocks (docs/maths.md, M13).

:func:`bauer_fike` encloses the eigenvalues of many blocks of one size in one batched
LAPACK call each; :func:`_gershgorin` is its fallback, always sound.  The components'
enclosure (:mod:`cdr_design.synthesis.enclosure`) uses them for components of up to
``spectrum.SMALL_BLOCK`` agents, and the Gershgorin discs for any block whose
eigenvectors cannot be certified.
"""

from __future__ import annotations

import numpy as np

from cdr_design.rules import dot_rounding, rounded_up

__all__ = ["bauer_fike"]


def _inf_norm_up(nonneg: np.ndarray) -> np.ndarray:
    """Upper bound on ``max_i sum_j x_ij`` of a stack of nonnegative matrices (..., m, m).

    ``m - 1`` additions of nonnegative numbers (and one rounding where the entries
    were absolute values of complex numbers): :func:`rules.rounded_up` with ``m + 1``
    operations.  Relative to the norm itself.
    """
    m = nonneg.shape[-1]
    return rounded_up(np.asarray(nonneg.sum(axis=-1).max(axis=-1)), m + 1)


def _gershgorin(blocks: np.ndarray, perturbation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Gershgorin discs of each block ``B + E``, ``||E||_inf <= perturbation``: (centers, radii) (k, m).

    Every eigenvalue of ``B + E`` lies in some disc ``|z - b_ii| <= sum_{j != i} |b_ij| +
    ||E||_inf``: Gershgorin's disc of ``B + E`` is centred at ``b_ii + e_ii`` with radius
    ``sum_{j != i} |b_ij + e_ij|``, inside the disc above by the triangle inequality.
    The off-diagonal sums are rounded up (:func:`_inf_norm_up`'s argument, row by row).
    """
    k, m, _ = blocks.shape
    centers = np.diagonal(blocks, axis1=1, axis2=2).astype(complex)
    mask = ~np.eye(m, dtype=bool)
    off = (np.abs(blocks) * mask[None]).sum(axis=2)
    radii = rounded_up(off, m + 1) + perturbation[:, None]
    return centers, rounded_up(radii, 1)


def _decompose(blocks: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(lam, V, Y, usable)``: eigen-decomposition and numerical inverse of V, block by block
    when the batched LAPACK call fails (no convergence, an exactly singular V)."""
    k, m, _ = blocks.shape
    try:
        lam, V = np.linalg.eig(blocks)
        Y = np.linalg.inv(V)
        return lam, V, Y, np.all(np.isfinite(Y), axis=(1, 2))
    except np.linalg.LinAlgError:
        pass
    lam = np.zeros((k, m), dtype=complex)
    V = np.zeros((k, m, m), dtype=complex)
    Y = np.zeros((k, m, m), dtype=complex)
    usable = np.zeros(k, dtype=bool)
    for i in range(k):
        try:
            lam[i], V[i] = np.linalg.eig(blocks[i])
            Y[i] = np.linalg.inv(V[i])
            usable[i] = bool(np.all(np.isfinite(Y[i])))
        except np.linalg.LinAlgError:
            usable[i] = False
    return lam, V, Y, usable


def bauer_fike(blocks, perturbation) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Certified discs around the eigenvalues of each ``B + E``, ``||E||_inf <= perturbation``.

    Parameters
    ----------
    blocks : array (k, m, m) or (m, m), real or complex
        The stored matrices.
    perturbation : array (k,) or float
        An upper bound on the row-infinity norm of ``E``, the difference between the
        exact matrix and the stored one.

    Returns
    -------
    centers : ndarray (k, m) complex
    radii : ndarray (k, m) float
        Every eigenvalue of block i's exact matrix lies in the union over j of the
        closed discs ``|z - centers[i, j]| <= radii[i, j]``.
    bauer_fike : ndarray (k,) bool
        True where the Bauer-Fike radius was certified; False where the block fell
        back to its Gershgorin discs.

    The argument (all norms the row-infinity norm, for which ``||diag(d)|| = max |d_i|``,
    so Bauer-Fike's theorem holds).  With computed eigenvalues ``Lambda`` and
    eigenvectors ``V``, let ``R = B V - V Lambda`` exactly.  If V is nonsingular,
    ``V^-1 (B + E) V = Lambda + F`` with ``F = V^-1 (R + E V)``, and every eigenvalue mu
    of ``Lambda + F`` has ``min_j |mu - lambda_j| <= ||F||`` (if mu is no lambda_j,
    ``Lambda - mu I + F`` is singular, so ``1 <= ||(Lambda - mu I)^-1|| ||F||``).  So
    ``rho = ||V^-1|| (||R|| + ||E|| ||V||)`` is a common radius.  The computed ``R``
    and ``I - Y V`` (``Y`` a numerical inverse) differ from the exact ones by at most
    ``dot_rounding(m + 1)`` times ``|B||V| + |V||Lambda|`` and ``|Y||V|`` entrywise,
    which is added to their absolute values before the norm is taken.  With
    ``delta = ||I - Y V|| < 1``, V is nonsingular and ``||V^-1|| = ||(Y V)^-1 Y|| <=
    ||Y|| / (1 - delta)``.  Every norm and the final products are rounded up
    (:func:`rules.rounded_up`).  Nothing assumes the eigenvalues simple: for a Jordan
    block of size m the computed V is ill-conditioned and rho comes out about
    ``eps^(1/m)``, as large as the true error.  If ``delta >= 1``, the
    decomposition failed, or rho exceeds the largest Gershgorin radius of the
    block (an exactly defective block: V numerically singular), the block's
    Gershgorin discs (:func:`_gershgorin`), also sound, are returned instead.
    The radius is relative to the block's own ``V``, ``Y``, ``B`` and ``Lambda``.
    """
    B = np.asarray(blocks)
    if B.ndim == 2:
        B = B[None]
    k, m, _ = B.shape
    pert = np.broadcast_to(np.asarray(perturbation, dtype=float), (k,)).copy()
    if m == 0:
        return np.zeros((k, 0), complex), np.zeros((k, 0)), np.ones(k, dtype=bool)
    lam, V, Y, usable = _decompose(B)
    absV = np.abs(V)
    R = B @ V - V * lam[:, None, :]
    R_err = dot_rounding(m + 1) * (np.abs(B) @ absV + absV * np.abs(lam)[:, None, :])
    r_norm = _inf_norm_up(np.abs(R) + R_err)
    C = np.eye(m)[None] - Y @ V
    C_err = dot_rounding(m + 1) * (np.abs(Y) @ absV)
    delta = _inf_norm_up(np.abs(C) + C_err)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        v_inv = rounded_up(_inf_norm_up(np.abs(Y)) / (1.0 - delta), 2)
        rho = rounded_up(v_inv * (r_norm + rounded_up(pert * _inf_norm_up(absV), 1)), 2)
    g_centers, g_radii = _gershgorin(B, pert)
    ok = usable & (delta < 1.0) & np.isfinite(rho) & (rho <= g_radii.max(axis=1))
    centers = np.where(ok[:, None], lam.astype(complex), g_centers)
    radii = np.where(ok[:, None], np.repeat(np.where(ok, rho, 0.0)[:, None], m, axis=1), g_radii)
    return centers, radii, ok


