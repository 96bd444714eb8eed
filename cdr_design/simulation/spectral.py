"""The spectral route: the closed loop split by the Laplacian's modes, block by block.

With ``L V = V D`` (:mod:`cdr_design.simulation.modes`, D block diagonal) and
``Z = V^-1 X``, a block ``b`` of ``m`` rows of Z evolves on its own:
``vec(Z_b)' = (I_m (x) M + D_b (x) C) vec(Z_b)`` (rows stacked, ``C = P R``).  Over one
output step ``h`` that is one ``m d x m d`` matrix exponential ``E_b``, computed once
(the grid is uniform) and exact whatever ``c lambda`` is: no stiffness at any coupling
gain.  The run is one small product per block and output step; the trajectories are
``X = V Z`` at every sample at the end (an inverse FFT, or matrix products in chunks of
samples).  docs/maths.md, M19.

Its accuracy is measured on the run (:func:`cdr_design.rules.spectral_rtol`): the
rounding of the steps and of the transforms, carried back to X through ``|V|`` and the
largest modes.  An orthonormal basis (fft, eigh) amplifies nothing; the Schur route's
basis is accepted only when well conditioned, and its claim grows with how much its
modes cancel.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg

from cdr_design.rules import spectral_rtol, uniform_grid
from cdr_design.simulation.modes import Group, Modes
from cdr_design.simulation.operator import ClosedLoop
from cdr_design.threads import all_blas_threads

__all__ = ["block_generators", "integrate_spectral"]

#: Bytes of block exponentials built at once (a batch of ``scipy.linalg.expm``).
_BATCH_BYTES = 64 * 2 ** 20
#: Samples back-transformed at once (a chunk of ``X = V Z``).
_CHUNK_SAMPLES = 32


def block_generators(op: ClosedLoop, group: Group, start: int = 0, stop: int | None = None) -> np.ndarray:
    """``I_m (x) M + D_b (x) C`` for the blocks ``start:stop`` of ``group``: (count, m d, m d)."""
    M, C = op.M, op.coupling_block()
    m = group.size
    D = group.D[start:stop]
    eye = np.kron(np.eye(m), M)
    return eye[None] + np.einsum("gij,kl->gikjl", D, C).reshape(D.shape[0], m * M.shape[0], m * M.shape[0])


def _exponentials(op: ClosedLoop, group: Group, h: float) -> tuple[np.ndarray, np.ndarray]:
    """The blocks' ``expm(h A_b)`` and each block's ``||h A_b||_1`` (what its error scales with)."""
    n = group.size * op.d
    dtype = complex if np.iscomplexobj(group.D) else float
    out = np.empty((group.count, n, n), dtype=dtype)
    norms = np.empty(group.count)
    batch = max(1, _BATCH_BYTES // (16 * n * n))
    for start in range(0, group.count, batch):
        stop = min(group.count, start + batch)
        generators = h * block_generators(op, group, start, stop)
        norms[start:stop] = np.abs(generators).sum(axis=1).max(axis=1)
        out[start:stop] = scipy.linalg.expm(generators)
    return out, norms


def _forward(modes: Modes, X0: np.ndarray) -> np.ndarray:
    if modes.kind == "fft":
        return np.fft.fft(X0, axis=0, norm="ortho")
    if modes.kind == "eigh":
        return modes.basis.T @ X0
    return modes.inverse @ X0


def _back(modes: Modes, traj: np.ndarray, out: np.ndarray) -> None:
    """``out[k] = Re(V traj[k])`` for every sample, in chunks (no full-size temporary)."""
    T, N, d = traj.shape
    for k0 in range(0, T, _CHUNK_SAMPLES):
        k1 = min(T, k0 + _CHUNK_SAMPLES)
        if modes.kind == "fft":
            out[k0:k1] = np.fft.ifft(traj[k0:k1], axis=1, norm="ortho").real
        else:
            flat = traj[k0:k1].transpose(1, 0, 2).reshape(N, (k1 - k0) * d)
            out[k0:k1] = np.real(modes.basis @ flat).reshape(N, k1 - k0, d).transpose(1, 0, 2)


def _carried_back(modes: Modes, zhat: np.ndarray, out: np.ndarray) -> float:
    """``max_i (|V| zhat)_i / max |x|`` for errors of size ``zhat`` (N, d) in the modes: how
    large they can be on the way back to X, relative to the largest state."""
    if modes.kind == "fft":  # |V| is the matrix of 1/sqrt(N)
        back = zhat.sum(axis=0) / math.sqrt(zhat.shape[0])
        worst = float(back.max())
    else:
        worst = float((np.abs(modes.basis) @ zhat).max())
    largest = float(np.abs(out).max())
    return worst / largest if largest > 0 else 1.0


def integrate_spectral(op: ClosedLoop, modes: Modes, out: np.ndarray, t: np.ndarray, progress=None
                       ) -> tuple[str, float]:
    """Fill ``out`` (T, N, d; ``out[0]`` the initial state) block by block; return the label
    and the claimed relative accuracy.

    Raises
    ------
    ValueError
        The time grid is not uniform (every caller passes ``linspace``).
    """
    if not uniform_grid(t).holds:  # pragma: no cover - every caller's grid is a linspace
        raise ValueError("the spectral route needs a uniform time grid")
    T, N, d = out.shape
    h = float(t[1] - t[0])
    with all_blas_threads():  # large dense work (the back transform): every core
        found = [_exponentials(op, g, h) for g in modes.groups]
        E = [e for e, _ in found]
        # each mode row's ||h A_b||: its block's, repeated over the block's rows
        g_rows = np.concatenate([np.repeat(norms, g.size) for g, (_, norms) in zip(modes.groups, found)])
        dtype = complex if modes.complex or modes.kind == "fft" else float
        traj = np.empty((T, N, d), dtype=dtype)
        traj[0] = _forward(modes, out[0])
        for k in range(1, T):
            for g, Eg in zip(modes.groups, E):
                rows = slice(g.start, g.stop)
                z = traj[k - 1, rows].reshape(g.count, g.size * d)
                traj[k, rows] = np.einsum("gij,gj->gi", Eg, z).reshape(g.count * g.size, d)
            if progress is not None:
                progress(k / (T - 1))
        _back(modes, traj, out)
        zhat = np.abs(traj).max(axis=0)  # (N, d): each mode's largest size over the run
        cancellation = _carried_back(modes, zhat, out)
        generator = _carried_back(modes, g_rows[:, None] * zhat, out)
    transform = math.log2(max(N, 2)) + 1 if modes.kind == "fft" else N
    rtol = spectral_rtol(T - 1, modes.largest_block * d, transform, modes.cond, cancellation, generator)
    basis = {"fft": "the unitary DFT (a circulant Laplacian)", "eigh": "an orthonormal eigenbasis (symmetric L)",
             "schur": (f"a real Schur form block-diagonalised (blocks of up to {modes.largest_block} agents, "
                       f"basis condition number {modes.cond:.3g})")}[modes.kind]
    return (f"spectral: {N} modes in {basis}, exact expm(h (I (x) M + D (x) C)) per block, h={h:.6g} "
            f"(accurate to about {rtol:.1e})"), rtol
