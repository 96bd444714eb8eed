"""The public Python API: ``import cdr_design as cdr``.

>>> import cdr_design as cdr
>>> spec = cdr.load_spec("configs/yf22.yaml")       # or cdr.Spec.from_matrices(A, B, S, F=F, graph=..., mode=...)
>>> d = cdr.design(spec, c=5)                       # a certified Design: d.gains, d.margins, d.report()
>>> d.save("gains.json")                            # the file cdr-design writes
>>> report = cdr.verify("gains.json", exact=True)   # re-checked without cvxpy, proven exactly
>>> run = cdr.simulate(d, horizon=20)               # run.t, run.x, run.disagreement, run.plot()

One door per verb: :func:`design` returns the one :class:`~cdr_design.pipeline.Design`,
:func:`verify` the one :class:`~cdr_design.certify.verify.CertificateReport`, and
:func:`simulate` is the one way into the simulator
(:func:`cdr_design.simulation.run.simulate`).  The console commands are thin callers of
these functions, so a notebook and a shell give the same numbers and the same files.
Every error is one of the toolkit's exceptions (:mod:`cdr_design.errors`), with
``.field`` (the dotted path of what is wrong) and ``.exit_code`` (what the CLI returns
for it); nothing here prints or exits.
"""

from __future__ import annotations

import math
import os
from typing import TYPE_CHECKING, Any

from cdr_design.certify.verify import CertificateReport
from cdr_design.errors import (AssumptionError, CdrError, CertificateError, DesignError, InputError, OutputError,
                               SimulationError, SpecError)
from cdr_design.pipeline import Design
from cdr_design.spec import Spec, load_spec, parse_spec

if TYPE_CHECKING:
    from cdr_design.simulation.result import SimulationResult

__all__ = ["Spec", "load_spec", "design", "Design", "verify", "simulate", "SimulationResult", "CertificateReport",
           "CdrError", "InputError", "SpecError", "OutputError", "AssumptionError", "DesignError",
           "CertificateError", "SimulationError"]


def __getattr__(name: str):
    # the simulator is loaded when asked for: cdr-verify --certificates-only never loads it
    if name == "SimulationResult":
        from cdr_design.simulation.result import SimulationResult

        return SimulationResult
    raise AttributeError(f"module 'cdr_design.api' has no attribute {name!r}")


def _spec(spec: Spec | dict | str | os.PathLike) -> Spec:
    if isinstance(spec, Spec):
        return spec
    if isinstance(spec, dict):
        return parse_spec(spec, source="<document>")
    if isinstance(spec, (str, os.PathLike)):
        return load_spec(spec)
    raise InputError("spec", f"expected a Spec, a spec document (dict) or a path to a YAML spec, found "
                             f"{type(spec).__name__}")


def design(spec: Spec | dict | str | os.PathLike, **design_keys: Any) -> Design:
    """Check the assumptions, find the observer gain and the coupling gain, and certify them.

    Parameters
    ----------
    spec : Spec, dict or path
        A :class:`Spec` (``load_spec``, ``Spec.from_matrices``), a spec document, or a
        path to a YAML spec.
    **design_keys
        Keys of the spec's ``design`` section to override, as the YAML file writes them
        (``c=5``, ``decay_rate=0.3``, ``coupling="exact"``, ``K="lqr"``): read by the spec
        parser, with its messages (field ``design.c``...).  Other sections:
        ``spec.replace(simulation={...})``.

    Returns
    -------
    Design
        Re-checked by the verifier's own code before it is returned.

    Raises
    ------
    SpecError
        A bad spec or override (exit 2).
    AssumptionError
        One of the paper's assumptions fails (``.assumption`` names it; exit 1).
    DesignError
        No certified design (exit 1).
    """
    from cdr_design.pipeline import design as _design

    spec = _spec(spec)
    if design_keys:
        spec = spec.replace(design=design_keys)
    return _design(spec)


def verify(source: Design | dict | str | os.PathLike, *, spec: str | os.PathLike | None = None,
           exact: bool = False) -> CertificateReport:
    """Re-check every certificate of a gains document from its embedded spec (no cvxpy).

    Parameters
    ----------
    source : path, dict, JSON text or Design
        A gains file, a gains document (or its JSON text), or a :class:`Design`.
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
    from cdr_design.files import json_text
    from cdr_design.threads import one_blas_thread

    if spec is not None and not isinstance(spec, (str, os.PathLike)):
        raise InputError("spec", f"expected the path of a YAML spec the document must be for, found "
                                 f"{type(spec).__name__}")
    if not isinstance(exact, bool):
        raise InputError("exact", f"expected true or false, found {exact!r:.40}")
    if isinstance(source, Design):
        source = source._document
    if isinstance(source, str) and source.lstrip("\ufeff \t\r\n").startswith(("{", "[")):  # JSON text, not a path
        ver = check_gains_text(source, "<text>", spec)
    elif isinstance(source, dict):
        where = _not_json(source, "")
        if where is not None:
            raise SpecError(where[0], f"expected a JSON value (a number, text, list or mapping; finite), found "
                                      f"{where[1]}: a gains document as cdr-design writes it")
        ver = check_gains_text(json_text(source), "<document>", spec)
    elif isinstance(source, (str, os.PathLike)):
        ver = check_gains(source, spec)
    else:
        raise InputError("source", f"expected a gains file path, a gains document (dict) or a Design, found "
                                   f"{type(source).__name__}")
    if exact and ver.ok:
        from cdr_design.proof.document import prove_text

        with one_blas_thread():
            proofs = prove_text(ver.text, ver.spec)  # the float reader's parse: one reader of the structure
        ver = CertificateReport(ver.document, ver.spec, ver.spec_checks, ver.certificate, ver.text, exact=proofs)
    return ver


def _not_json(value: Any, path: str) -> tuple[str, str] | None:
    """``(dotted path, what)`` of the first value JSON cannot hold (an array, a set, NaN...)."""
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


def simulate(source: Design | CertificateReport | dict | str | os.PathLike, *, horizon: float | None = None,
             x0: Any = None, w0: Any = None, samples: int | None = None, method: str = "auto",
             progress=None, max_seconds: float | None = None) -> SimulationResult:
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
        The integrator (``cdr-verify --method``): auto, expm, series, sparse, stiff, bdf,
        spectral.
    progress : callable, optional
        Told the fraction of the run done, in [0, 1].
    max_seconds : float, optional
        Refuse a fixed-gain run expected to take longer (``cdr-verify --max-seconds``;
        default one hour, ``inf`` for no limit): the estimate comes before any work.  The
        adaptive design's run (solve_ivp) has no estimate and no limit.

    Returns
    -------
    SimulationResult
        ``.t`` (T,), ``.x`` (T, N, n), ``.w``, ``.u``, ``.disagreement`` (T,),
        ``.observer_error``, ``.checks`` (the verdicts: consensus, ...), ``.ok``,
        ``.explanation`` (why a certified design missed the tolerance), ``.plot()``
        (matplotlib figures; nothing is shown).

    Raises
    ------
    CertificateError
        The document's certificates fail their re-check (exit 1).
    InputError, SpecError
        A bad ``horizon``, ``x0``, ``w0``, ``samples``, ``method``, ``progress`` or
        ``max_seconds``, or a run expected to take longer than ``max_seconds`` (exit 2).
    SimulationError
        The integration failed (exit 1).
    """
    from cdr_design.simulation.run import simulate as run

    if isinstance(source, Design):  # certified when it was designed
        return source.simulate(horizon=horizon, x0=x0, w0=w0, samples=samples, method=method, progress=progress,
                               max_seconds=max_seconds)
    ver = source if isinstance(source, CertificateReport) else verify(source)
    if not ver.ok:
        failed = ", ".join(c.key for c in ver.failed) or "exact proofs"
        raise CertificateError("source", f"the document's certificates do not hold ({failed}): not simulated")
    return run(ver.spec, ver.document["gains"], certificates=ver.checks, horizon=horizon, x0=x0, w0=w0,
               samples=samples, method=method, progress=progress, max_seconds=max_seconds)
