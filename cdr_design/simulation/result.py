"""What a simulation returns: the sampled trajectories of one run, read-only, with the
disagreement and observer-error series computed from them (block by block, so the
temporaries stay a fraction of one state array)."""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from cdr_design.errors import SimulationError

__all__ = ["SimulationResult", "SAMPLE_BLOCK"]


@dataclass(frozen=True, repr=False)
class SimulationResult:
    """Sampled closed-loop trajectories of one design (arrays are read-only).

    Attributes
    ----------
    mode : str
        ``"leaderless"``, ``"adaptive"`` or ``"leader-follower"``.
    t : ndarray, shape (T,)
        Sample times, ``linspace(0, horizon, samples)``.
    x : ndarray, shape (T, N, n)
        Plant states.  ``x``, ``w``, ``chi`` and ``z`` are read-only views of one
        ``(T, N, 2(n + s))`` array (no copies).
    w : ndarray, shape (T, N, s)
        Disturbance (exosystem) states.
    chi : ndarray, shape (T, N, n)
        State observers; zero for the leader.
    z : ndarray, shape (T, N, s)
        Disturbance observers; zero for the leader.
    gains : ndarray, shape (T, E), or None
        Adaptive gains, one per undirected edge (adaptive design only).
    edges : ndarray of int, shape (E, 2), or None
        The undirected edges ``(i, j)``, ``i < j``, in the order of ``gains``.
    leader : int or None
        Index of the leader (leader-follower design only).
    method : str
        The integrator used, with its tolerances.
    rtol : float
        The route's relative accuracy (:data:`ROUTE_RTOL`): a disagreement smaller than
        ``rtol`` times the largest state is below its noise.
    K, F : ndarray
        The feedback gains, from which :attr:`u` is computed.
    spec : Spec or None
        The spec simulated (set by ``cdr.simulate``; :meth:`plot` needs it).
    checks : tuple of Check
        The verdicts on the run (consensus, observer error, ...; set by ``cdr.simulate``).
    explanation : str or None
        Why a certified design missed the tolerance (a slow decay, docs/maths.md M9), or None.
    decay : DecayRate or None
        The exact decay rate, computed only when a decay verdict failed (it explains it).
    """

    mode: str
    t: np.ndarray
    x: np.ndarray
    w: np.ndarray
    chi: np.ndarray
    z: np.ndarray
    gains: np.ndarray | None
    edges: np.ndarray | None
    leader: int | None
    method: str
    rtol: float = 0.0
    K: np.ndarray | None = None
    F: np.ndarray | None = None
    spec: object = None
    checks: tuple = ()
    explanation: str | None = None
    decay: object = None

    @property
    def ok(self) -> bool:
        """Every verdict holds (an informational entry is not a failure)."""
        return not any(c.failed for c in self.checks)

    @property
    def failed(self) -> tuple:
        """The verdicts that failed."""
        return tuple(c for c in self.checks if c.failed)

    def __repr__(self) -> str:
        verdict = "no verdicts" if not self.checks else ("consensus" if self.ok else
                                                        "FAILED: " + ", ".join(c.key for c in self.failed))
        return (f"<SimulationResult {self.mode}: N = {self.x.shape[1]}, {self.t.size} samples over "
                f"{float(self.t[-1]):g} s ({self.method.split(':')[0]}); {verdict}>")

    def plot(self) -> list:
        """The run's figures (the paper's Figs. 1-3, the disagreement, the adaptive gains)
        as matplotlib ``Figure`` objects: nothing is shown or saved (``fig.savefig``).

        Raises
        ------
        SimulationError
            Field ``spec``: a run made without its spec (``cdr.simulate`` sets it).
        """
        if self.spec is None:
            raise SimulationError("spec", "plot() needs the spec this run simulated (agent names, states, "
                                          "tolerance): simulate with cdr.simulate")
        from cdr_design.simulation.plots import iter_figures

        return [fig for _, fig in iter_figures(self.spec, self)]

    @property
    def u(self) -> np.ndarray:
        """Inputs ``u_i = -K chi_i - F z_i``, shape (T, N, m), computed on each access (not
        stored: at 100,000 agents every stored (T, N, .) array costs as much as a state);
        exactly zero for the leader."""
        u = -(self.chi @ self.K.T) - self.z @ self.F.T
        if self.leader is not None:
            u[:, self.leader] = 0.0
        return u

    @functools.cached_property
    def disagreement(self) -> np.ndarray:
        """Consensus error over time (computed once).

        Returns
        -------
        ndarray, shape (T,)
            Leader-follower: ``max_i ||x_i - x_leader||_2``; otherwise
            ``max_i ||x_i - mean_j x_j||_2``.
        """
        return self._per_block(self._disagreement)

    @functools.cached_property
    def observer_error(self) -> np.ndarray:
        """Observer error over time (computed once).

        Returns
        -------
        ndarray, shape (T,)
            Leaderless / adaptive: ``max_i ||e_i - mean_j e_j||_2`` with
            ``e_i = [x_i - chi_i; w_i - z_i]``.  Leader-follower: the maximum over
            followers of ``||[x_i - x_l - chi_i; w_i - w_l - z_i]||_2``.
        """
        return self._per_block(self._observer_error)

    @functools.cached_property
    def error_transient(self) -> tuple[np.ndarray, np.ndarray]:
        """``(||e(t)||_2, max_t ||e_i(t)||_2)``: the norm of the whole observer error (leader-follower:
        the followers' stacked errors relative to the leader, the state of the certified transient
        bound, docs/maths.md M21; otherwise relative to the network mean) at each sample, and each
        agent's peak (0 for the leader).  One pass over blocks of samples."""
        T, N = self.t.size, self.x.shape[1]
        norm = np.empty(T)
        peak = np.zeros(N)
        for k in range(0, T, SAMPLE_BLOCK):
            e = self._errors(slice(k, min(k + SAMPLE_BLOCK, T)))
            each = np.linalg.norm(e, axis=2)
            norm[k:k + each.shape[0]] = np.sqrt((each ** 2).sum(axis=1))
            if self.leader is not None:
                each = np.insert(each, self.leader, 0.0, axis=1)
            peak = np.maximum(peak, each.max(axis=0, initial=0.0))
        norm.flags.writeable = False
        peak.flags.writeable = False
        return norm, peak

    def _errors(self, block: slice) -> np.ndarray:
        x, w, chi, z = self.x[block], self.w[block], self.chi[block], self.z[block]
        if self.leader is not None:
            l = self.leader
            e = np.concatenate([x - x[:, l : l + 1] - chi, w - w[:, l : l + 1] - z], axis=2)
            return np.delete(e, l, axis=1)
        e = np.concatenate([x - chi, w - z], axis=2)
        return e - e.mean(axis=1, keepdims=True)

    def _per_block(self, series) -> np.ndarray:
        """``series(slice)`` over blocks of samples: the temporaries stay a fraction of one
        state array (:data:`SAMPLE_BLOCK` samples at a time), whatever the run's length.
        Read-only, like every array of the result."""
        T = self.t.size
        out = np.concatenate([series(slice(k, min(k + SAMPLE_BLOCK, T))) for k in range(0, T, SAMPLE_BLOCK)])
        out.flags.writeable = False
        return out

    def _disagreement(self, block: slice) -> np.ndarray:
        x = self.x[block]
        if self.leader is not None:
            ref = x[:, self.leader : self.leader + 1, :]
        else:
            ref = x.mean(axis=1, keepdims=True)
        return np.linalg.norm(x - ref, axis=2).max(axis=1)

    def _observer_error(self, block: slice) -> np.ndarray:
        e = self._errors(block)
        if e.shape[1] == 0:  # a leader alone
            return np.zeros(e.shape[0])
        return np.linalg.norm(e, axis=2).max(axis=1)


#: Samples per block of :meth:`SimulationResult.disagreement` and ``observer_error``.
SAMPLE_BLOCK: int = 16

