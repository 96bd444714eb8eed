"""cdr-verify's library: trust nothing in a gains file but the spec it embeds.

``check_gains`` re-parses the embedded spec, checks that it is the problem named by
the provenance hash (and, with ``spec_path``, the same problem as that file), and
runs every certificate check of ``certificate.check_document``.  ``run_simulation``
simulates the closed loop from the spec and the gains, and ``verdicts`` judges it.
No cvxpy on any of these paths.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .certificate import Check, CertificateReport, check_document
from .errors import SpecError
from .gainsfile import read_gains
from .spec import Spec, load_spec, parse_spec, spec_sha256

__all__ = ["Verification", "check_gains", "initial_states", "run_simulation", "verdicts",
           "SETTLE_FRACTION", "GAIN_SETTLE_RTOL", "LEADER_RTOL"]

#: Adaptive gains are "settled" when they change by less than GAIN_SETTLE_RTOL (relative)
#: over the last SETTLE_FRACTION of the horizon.
SETTLE_FRACTION = 0.1
GAIN_SETTLE_RTOL = 1e-3


@dataclass(frozen=True)
class Verification:
    """A gains document, its re-parsed spec, and the checks it passed or failed."""

    document: dict
    spec: Spec
    spec_checks: tuple[Check, ...]
    certificate: CertificateReport

    @property
    def checks(self) -> tuple[Check, ...]:
        return self.spec_checks + self.certificate.checks

    @property
    def ok(self) -> bool:
        return all(c.holds for c in self.checks)


def _embedded_spec(doc: dict, where: str) -> Spec:
    try:
        return parse_spec(doc["spec"], source=f"{where} (embedded spec)")
    except SpecError as exc:
        raise SpecError(f"spec.{exc.field}" if exc.field else "spec",
                        str(exc).split(": ", 1)[-1]) from None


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
    provenance = doc.get("provenance")
    stored = provenance.get("spec_sha256") if isinstance(provenance, dict) else None
    checks = [Check("provenance.spec_sha256 is the embedded spec's", stored == embedded_hash, None, None, None,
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
        checks.append(Check(f"the gains are for {spec_path}", same, None, None, None, detail))
    return checks


def check_gains(gains_path: str | Path, spec_path: str | Path | None = None) -> Verification:
    """Read a gains file and re-check everything in it.

    Raises
    ------
    SpecError
        The file is unreadable or malformed, or its embedded spec (or ``spec_path``)
        is not a valid spec (exit 2).  Failed checks do not raise: see ``ok``.
    """
    doc = read_gains(gains_path)
    spec = _embedded_spec(doc, str(gains_path))
    spec_checks = _spec_checks(doc, spec, Path(spec_path) if spec_path is not None else None)
    return Verification(doc, spec, tuple(spec_checks), check_document(doc, spec))


def initial_states(spec: Spec) -> tuple[np.ndarray, np.ndarray]:
    """``(x0 (N, n), w0 (N, s))``: as given in ``simulation``, else standard normal from its seed.

    The seed draws x0 first, then w0, each from one ``numpy.random.default_rng(seed)``.
    """
    sim, N, sysm = spec.simulation, spec.graph.N, spec.system
    rng = np.random.default_rng(sim.seed)
    x0 = rng.standard_normal((N, sysm.n))
    w0 = rng.standard_normal((N, sysm.s))
    return (np.array(sim.x0) if sim.x0 is not None else x0,
            np.array(sim.w0) if sim.w0 is not None else w0)


def run_simulation(ver: Verification, method: str = "auto"):
    """Simulate the closed loop with the verified gains (see ``simulate.simulate``)."""
    from .simulate import simulate  # lazy: --certificates-only never loads it

    spec, gains = ver.spec, ver.document["gains"]
    x0, w0 = initial_states(spec)
    mode = spec.design.mode.value
    return simulate(
        mode=mode, A=spec.system.A, B=spec.system.B, S=spec.system.S, F=np.array(gains["F"]),
        adjacency=spec.graph.adjacency(), K=np.array(gains["K"]), G_x=np.array(gains["G_x"]),
        G_w=np.array(gains["G_w"]), c=gains.get("c") if mode != "adaptive" else None,
        c0=gains.get("c0") if mode == "adaptive" else None,
        leader=spec.design.leader if mode == "leader-follower" else None,
        x0=x0, w0=w0, horizon=spec.simulation.horizon, samples=spec.simulation.samples, method=method,
        D=spec.system.D,
    )


def _ratio(series: np.ndarray) -> tuple[float, float, float]:
    first, last = float(series[0]), float(series[-1])
    return first, last, (last / first if first > 0 else (0.0 if last == 0 else np.inf))


#: The leader's simulated trajectory must match its open-loop one to this (relative).
LEADER_RTOL = 1e-6


def _leader_open_loop(spec: Spec, sim) -> Check:
    """The leader takes no control: its (x, w) is exactly expm(A_H t) (x0, w0), A_H = [[A, D], [0, S]].

    Judged from the simulated trajectory, not from the reported input (which is
    zero by construction), against an independent matrix exponential.
    """
    import scipy.linalg as sla

    from .observer import augmented

    lead, names = sim.leader, spec.graph.agents
    A_H, _ = augmented(spec.system.A, spec.system.D, spec.system.S)
    v0 = np.concatenate([sim.x[0, lead], sim.w[0, lead]])
    want = np.stack([sla.expm(A_H * t) @ v0 for t in sim.t])
    got = np.concatenate([sim.x[:, lead], sim.w[:, lead]], axis=1)
    dev = float(np.abs(got - want).max() / max(1.0, float(np.abs(want).max())))
    return Check("leader takes no control (open-loop trajectory)", dev <= LEADER_RTOL, dev, LEADER_RTOL,
                 LEADER_RTOL - dev,
                 f"agent {names[lead]}'s (x, w) against expm(A_H t)(x0, w0): max relative deviation "
                 f"{dev:.2e}")


def verdicts(spec: Spec, sim) -> tuple[Check, ...]:
    """Judge a simulation: consensus, observer-error decay, and the mode's own claims."""
    tol = spec.simulation.tolerance
    names = spec.graph.agents
    out = []
    first, last, ratio = _ratio(sim.disagreement())
    ref = f"leader (agent {names[sim.leader]})" if sim.leader is not None else "network mean"
    out.append(Check("consensus reached", ratio <= tol, ratio, tol, tol - ratio,
                     f"max distance to the {ref}: {first:.4g} at t = 0, {last:.4g} at t = "
                     f"{sim.t[-1]:g} s; ratio {ratio:.3e} against tolerance {tol:g}"))
    first, last, ratio = _ratio(sim.observer_error())
    out.append(Check("observer error decayed", ratio <= tol, ratio, tol, tol - ratio,
                     f"max observer-error disagreement {first:.4g} at t = 0, {last:.4g} at the horizon; "
                     f"ratio {ratio:.3e}"))
    if sim.leader is not None:
        out.append(_leader_open_loop(spec, sim))
        lead = sim.leader
        dw = np.abs(sim.w[:, lead] @ spec.system.D.T).max()
        out.append(Check("leader's disturbance not rejected (reported)", True, float(dw), None, None,
                         f"the leader's disturbance D w reaches {dw:.4g}; it stays in the common "
                         "trajectory that the followers track (NOTES item 7)"))
    if sim.gains is not None:
        g = sim.gains
        finite = bool(np.all(np.isfinite(g)))
        k = max(1, int(np.ceil(SETTLE_FRACTION * (g.shape[0] - 1))))
        change = float(np.abs(g[-1] - g[-1 - k]).max() / max(1.0, np.abs(g[-1]).max())) if finite else np.inf
        out.append(Check("adaptive gains bounded and settled", finite and change <= GAIN_SETTLE_RTOL, change,
                         GAIN_SETTLE_RTOL, GAIN_SETTLE_RTOL - change,
                         f"c_ij at the horizon in [{g[-1].min():.6g}, {g[-1].max():.6g}] over "
                         f"{g.shape[1]} edges; relative change over the last {SETTLE_FRACTION:.0%} of "
                         f"the horizon {change:.2e}"))
        decreasing = float(np.diff(g, axis=0).min()) if g.shape[0] > 1 else 0.0
        out.append(Check("adaptive gains nondecreasing", decreasing >= -1e-9 * max(1.0, float(np.abs(g).max())),
                         decreasing, 0.0, decreasing, f"least step-to-step change {decreasing:.3e}"))
    return tuple(out)
