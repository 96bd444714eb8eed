"""The public Python API: ``import cdr_design as cdr``.

>>> import cdr_design as cdr
>>> spec = cdr.load_spec("configs/yf22.yaml")       # or cdr.Spec.from_matrices(A, B, S, F=F, graph=..., mode=...)
>>> d = cdr.design(spec)                            # a certified Design: d.gains, d.margins, d.report()
>>> d.save("gains.json")                            # the file cdr-design writes
>>> report = cdr.verify("gains.json", exact=True)   # re-checked without cvxpy, proven exactly
>>> run = cdr.simulate(d, horizon=20)               # run.t, run.x, run.disagreement, run.plot()

The console commands are thin callers of these functions, so a notebook and a shell give
the same numbers and the same files.  Every error is one of the toolkit's exceptions
(:mod:`cdr_design.errors`), with ``.field`` (the dotted path of what is wrong) and
``.exit_code`` (what the CLI returns for it); nothing here prints or exits.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

from cdr_design.certify.verify import Verification
from cdr_design.errors import (AssumptionError, CdrError, CertificateError, DesignError, InputError, OutputError,
                               SimulationError, SpecError)
from cdr_design.pipeline import Design as _Result
from cdr_design.spec import Mode, Spec, parse_spec
from cdr_design.spec import load_spec

if TYPE_CHECKING:
    from cdr_design.simulation.simulator import SimulationResult

__all__ = ["Spec", "load_spec", "design", "Design", "verify", "simulate", "SimulationResult", "CertificateReport",
           "Verification", "CdrError", "InputError", "SpecError", "OutputError", "AssumptionError", "DesignError",
           "CertificateError", "SimulationError"]

def __getattr__(name: str):
    # the simulator is loaded when asked for: cdr-verify --certificates-only never loads it
    if name == "SimulationResult":
        from cdr_design.simulation.simulator import SimulationResult

        return SimulationResult
    raise AttributeError(f"module 'cdr_design.api' has no attribute {name!r}")


#: What :func:`verify` returns: a report of every check (``.ok``, ``.failed``, ``.checks``,
#: ``.get(key)``) that also carries the document, its spec and, when asked, the exact proofs.
CertificateReport = Verification


def _spec(spec: Spec | dict | str | os.PathLike) -> Spec:
    if isinstance(spec, Spec):
        return spec
    if isinstance(spec, dict):
        return parse_spec(spec, source="<document>")
    if isinstance(spec, (str, os.PathLike)):
        return load_spec(spec)
    raise InputError("spec", f"expected a Spec, a spec document (dict) or a path to a YAML spec, found "
                             f"{type(spec).__name__}")


@dataclasses.dataclass(frozen=True)
class Design(_Result):
    """A certified design: the gains, their certificates and the evidence behind them.

    Everything :class:`cdr_design.pipeline.Design` holds (``spec``, ``observer``,
    ``feedback``, ``coupling``, ``c``, ``c_min``, ``route``, ``decay``, ``margins``,
    ``certificate``, ...), and what a notebook wants from it.
    """

    @classmethod
    def _of(cls, result: _Result) -> "Design":
        return cls(**{f.name: getattr(result, f.name) for f in dataclasses.fields(result)})

    @functools.cached_property
    def _document(self) -> dict:
        return _Result.document(self)

    def document(self) -> dict:
        """The ``gains.json`` content (a copy of the one built once, which ``save`` writes)."""
        return copy.deepcopy(self._document)

    @property
    def gains(self) -> dict:
        """The deployed gains: ``K``, ``F``, ``G_x``, ``G_w`` (nested lists), ``c`` or ``c0``
        (a copy: changing it changes nothing in the design)."""
        return copy.deepcopy(self._document["gains"])

    def report(self) -> str:
        """The margin report, the same text ``cdr-design`` prints."""
        from cdr_design.report import format_report

        return format_report(self)

    def save(self, path: str | os.PathLike) -> Path:
        """Write the gains file atomically: the same bytes ``cdr-design -o path`` writes.

        Raises
        ------
        OutputError
            Field ``path``: a folder that does not exist, a symbolic link, a directory...
        """
        from cdr_design.gains.writer import write_json_atomic

        if not isinstance(path, (str, os.PathLike)) or isinstance(path, bytes) or str(path) == "":
            raise OutputError("path", f"expected a file path (a str or os.PathLike), found {path!r:.60}")
        return write_json_atomic(path, self._document, "path")

    def prove(self):
        """Prove every claim of the document in exact rational arithmetic, for the numbers
        as written (``cdr-verify --exact``): an ``ExactReport`` (``.proven``, ``.proofs``)."""
        from cdr_design.proof.document import prove_document

        return prove_document(self._document)

    def self_proof(self, output: str | os.PathLike, enabled: bool = True) -> str:
        """cdr-design's proof of its own output, as the sentence its report prints.

        Raises
        ------
        DesignError
            A claim is refuted in exact arithmetic (nothing should be written).
        """
        from cdr_design.proof.document import self_proof

        return self_proof(self._document, self.spec, output, enabled=enabled)

    def to_statespace(self, kind: str = "network"):
        """The closed loop as python-control systems (``pip install -e '.[control]'``).

        Parameters
        ----------
        kind : {"network", "observer_error"}
            ``"network"``: one ``control.StateSpace`` from the stacked disturbance states
            to the disagreement; ``"observer_error"``: a tuple, one system
            ``A_H - c lambda G H`` per eigenvalue lambda of the coupling matrix.

        Raises
        ------
        InputError
            ``kind``: unknown, the adaptive design (nonlinear), or too large; ``control``:
            python-control is not installed.
        """
        from cdr_design.interop.control import to_statespace

        return to_statespace(self, kind)

    def simulate(self, **options) -> SimulationResult:
        """:func:`simulate` of this design."""
        return simulate(self, **options)


def design(spec: Spec | dict | str | os.PathLike) -> Design:
    """Check the assumptions, find the observer gain and the coupling gain, and certify them.

    Parameters
    ----------
    spec : Spec, dict or path
        A :class:`Spec` (``load_spec``, ``Spec.from_matrices``), a spec document, or a
        path to a YAML spec.

    Returns
    -------
    Design
        Re-checked by the verifier's own code before it is returned.

    Raises
    ------
    SpecError
        A bad spec (exit 2).
    AssumptionError
        One of the paper's assumptions fails (``.assumption`` names it; exit 1).
    DesignError
        No certified design (exit 1).
    """
    from cdr_design.pipeline import design as _design

    return Design._of(_design(_spec(spec)))


def verify(source: Design | dict | str | os.PathLike, *, spec: str | os.PathLike | None = None,
           exact: bool = False) -> Verification:
    """Re-check every certificate of a gains document from its embedded spec (no cvxpy).

    Parameters
    ----------
    source : path, dict or Design
        A gains file, a gains document, or a :class:`Design`.
    spec : path, optional
        A YAML spec the document must be for (``cdr-verify --spec``).
    exact : bool
        Also prove every claim in exact arithmetic (``cdr-verify --exact``), when every
        float check holds (a failed check already decides).

    Returns
    -------
    CertificateReport
        ``.ok`` (no check failed, and every claim proven when ``exact``), ``.checks``,
        ``.failed``, ``.get(key)``, ``.document``, ``.spec``, ``.exact``.  A failed
        check does not raise.

    Raises
    ------
    SpecError
        An unreadable file, or a document that breaks the format (exit 2).
    """
    from cdr_design.certify.verify import check_gains, check_gains_text
    from cdr_design.threads import one_blas_thread

    if spec is not None and not isinstance(spec, (str, os.PathLike)):
        raise InputError("spec", f"expected the path of a YAML spec the document must be for, found "
                                 f"{type(spec).__name__}")
    if not isinstance(exact, bool):
        raise InputError("exact", f"expected true or false, found {exact!r:.40}")
    if isinstance(source, _Result):
        source = source._document if isinstance(source, Design) else source.document()
    if isinstance(source, str) and source.lstrip().startswith("{"):  # a document's JSON text
        ver = check_gains_text(source, "<text>", spec)
    elif isinstance(source, dict):
        from cdr_design.gains.writer import json_text

        where = _not_json(source, "")
        if where is not None:
            raise SpecError(where[0], f"expected a JSON value (a number, text, list or mapping; finite), found "
                                      f"{where[1]}: a gains document as cdr-design writes it")
        text = json_text(source)
        ver = check_gains_text(text, "<document>", spec)
    elif isinstance(source, (str, os.PathLike)):
        ver = check_gains(source, spec)
    else:
        raise InputError("source", f"expected a gains file path, a gains document (dict) or a Design, found "
                                   f"{type(source).__name__}")
    if exact and ver.ok:
        from cdr_design.proof.document import prove_text

        with one_blas_thread():
            proofs = prove_text(ver.text)
        ver = Verification(ver.document, ver.spec, ver.spec_checks, ver.certificate, ver.text, exact=proofs)
    return ver


def _not_json(value: Any, path: str) -> tuple[str, str] | None:
    """``(dotted path, what)`` of the first value JSON cannot hold (an array, a set, NaN...)."""
    import math

    if value is None or isinstance(value, (bool, str, int)):
        return None
    if isinstance(value, float):
        return None if math.isfinite(value) else (path or "source", repr(value))
    if isinstance(value, dict):
        for key, item in value.items():
            if not isinstance(key, str):
                return (path or "source", f"the key {key!r} (keys are text)")
            found = _not_json(item, f"{path}.{key}" if path else key)
            if found is not None:
                return found
        return None
    if isinstance(value, (list, tuple)):  # a tuple is written as a list
        for k, item in enumerate(value):
            found = _not_json(item, f"{path}[{k}]")
            if found is not None:
                return found
        return None
    return (path or "source", f"a {type(value).__name__}")


def _initial(value: Any, where: str, spec: Spec):
    from cdr_design.spec.parser import initial_states

    if hasattr(value, "__array__") and not isinstance(value, (list, tuple)):  # an array-like
        import numpy as np

        value = np.asarray(value)
    return initial_states(value, where, spec.system, spec.graph.N)


def simulate(source: Design | Verification | dict | str | os.PathLike, *, horizon: float | None = None,
             x0: Any = None, w0: Any = None, samples: int | None = None, method: str = "auto",
             progress=None) -> SimulationResult:
    """Simulate the closed-loop network of a certified design and judge it.

    Parameters
    ----------
    source : Design, CertificateReport, dict or path
        A design, a verified report, a gains document or a gains file (re-checked first;
        a document whose checks fail is not simulated).
    horizon : float, optional
        Seconds to simulate (default: the spec's ``simulation.horizon``).
    x0, w0 : array_like (N, n) and (N, s), optional
        Initial plant and disturbance states (default: the spec's, or drawn from its
        ``simulation.seed``).  The observers start at zero.
    samples : int, optional
        Output times ``linspace(0, horizon, samples)`` (default: the spec's, 401).
    method : str
        The integrator (``cdr-verify --method``): auto, expm, series, sparse, stiff, bdf.

    Returns
    -------
    SimulationResult
        ``.t`` (T,), ``.x`` (T, N, n), ``.w``, ``.u``, ``.disagreement`` (T,),
        ``.observer_error``, ``.checks`` (the verdicts: consensus, ...), ``.plot()``
        (matplotlib figures; nothing is shown).

    Raises
    ------
    CertificateError
        The document's certificates fail their re-check (exit 1).
    InputError, SpecError
        A bad ``horizon``, ``x0``, ``w0``, ``samples`` or ``method`` (exit 2).
    SimulationError
        The integration failed (exit 1).
    """
    from cdr_design.simulation.outputs import check_horizon, check_simulation_memory
    from cdr_design.simulation.simulator import METHODS
    from cdr_design.simulation.verdicts import simulate_gains, verdicts, with_horizon
    from cdr_design.threads import one_blas_thread

    if isinstance(source, _Result):  # certified when it was designed
        spec = source.spec
        gains = source._document["gains"] if isinstance(source, Design) else source.document()["gains"]
    else:
        ver = source if isinstance(source, Verification) else verify(source)
        if not ver.ok:
            failed = ", ".join(c.key for c in ver.failed) or "exact proofs"
            raise CertificateError("source", f"the document's certificates do not hold ({failed}): not simulated")
        spec, gains = ver.spec, ver.document["gains"]
    if method not in METHODS:
        raise InputError("method", f"expected one of {', '.join(METHODS)}, found {method!r}")
    if progress is not None and not callable(progress):
        raise InputError("progress", f"expected a callable told the fraction done, found {type(progress).__name__}")
    if horizon is not None:
        from cdr_design.spec.fields import real

        horizon = check_horizon(real(horizon, "horizon", "a horizon in seconds > 0"), "horizon")
    spec = with_horizon(spec, horizon)
    sim_spec = spec.simulation
    if x0 is not None:
        sim_spec = dataclasses.replace(sim_spec, x0=_initial(x0, "x0", spec))
    if w0 is not None:
        sim_spec = dataclasses.replace(sim_spec, w0=_initial(w0, "w0", spec))
    if samples is not None:
        from cdr_design.spec.fields import integer

        sim_spec = dataclasses.replace(sim_spec, samples=integer(samples, "samples", 2))
    spec = dataclasses.replace(spec, simulation=sim_spec)
    if spec.design.mode is Mode.ADAPTIVE and method != "auto":
        raise InputError("method", f"the adaptive design is nonlinear and always integrated by solve_ivp; "
                                   f"expected auto, found {method}")
    check_simulation_memory(spec)
    with one_blas_thread():
        sim = simulate_gains(spec, gains, method, progress)
    return dataclasses.replace(sim, spec=spec, checks=verdicts(spec, sim))
