"""What the judge's sections share: the rebuilt problem, a guarded step (a numerical failure
is a FAIL check, never an exception), strict comparisons, c against c_min, and the
cdr-gains/1 error-dynamics checks."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cdr_design.certify.evidence import Check
from cdr_design.synthesis.coupling import DEFAULT_C_FACTOR, c_rtol, default_c, error_abscissa
from cdr_design.synthesis.graph import Spectrum
from cdr_design.errors import DesignError, InputError
from cdr_design.rules import abscissa_rounding, coupling, digits, reproduced, stored_abscissa
from cdr_design.spec import Mode


__all__ = ["Rebuilt", "guarded", "below", "above", "coupling_checks_lemma3", "graph_c_min_check",
           "error_dynamics_checks", "gain_matrix", "same_number", "NUMERICAL"]

#: Exceptions a numerical step may raise on a well-typed but hostile document.
NUMERICAL = (np.linalg.LinAlgError, ValueError, ArithmeticError, RuntimeError, DesignError)


def below(key: str, name: str, value: float, bound: float, detail: str) -> Check:
    """Holds iff value < bound strictly."""
    return Check.of(key, name, bool(value < bound), value, bound, bound - value, detail)


def above(key: str, name: str, value: float, bound: float, detail: str) -> Check:
    """Holds iff value > bound strictly."""
    return Check.of(key, name, bool(value > bound), value, bound, value - bound, detail)


def guarded(key: str, name: str, step) -> list[Check]:
    """Run a step; a numerical failure becomes one FAIL check ``<key>.numerical``."""
    try:
        return list(step())
    except InputError:
        raise  # bad input stays exit 2; it is not a failed claim
    except NUMERICAL as exc:
        reason = getattr(exc, "message", None) or f"{type(exc).__name__}: {exc}"
        return [Check.of(f"{key}.numerical", f"{name}: numerical failure", False, None, None, None,
                         f"the check could not be carried out on the stored numbers: {reason}")]


@dataclass(frozen=True)
class Rebuilt:
    """What the checks rebuild from the embedded spec."""

    spec: object
    A_H: np.ndarray
    H: np.ndarray
    adjacency: object
    lap: object


# ------------------------------------------------------------------ gains and observer


def coupling_checks_lemma3(doc, spec, mode: Mode, c: float, c_min: float, theorem: str) -> list[Check]:
    required = c_rtol(mode)
    v = coupling(c, c_min, required)
    checks = [Check.of("coupling", theorem, v.holds, v.value, required, v.margin,
                       f"c = {digits(c)}, c_min = {digits(c_min)}, c / c_min - 1 = {v.value:.3e} "
                       f"(must exceed {required:.2g})")]
    want = spec.design.c if spec.design.c is not None else default_c(c_min)
    source = "design.c" if spec.design.c is not None else f"{DEFAULT_C_FACTOR} x c_min (design.c omitted)"
    gap = abs(c - want) / want
    tol = 0.0 if spec.design.c is not None else required
    checks.append(Check.of("gains.c", "gains.c is what the spec gives", gap <= tol, gap, tol, tol - gap,
                           f"gains.c = {c:.9g}, {source} = {want:.9g}"))
    checks.append(graph_c_min_check(doc, mode, c_min, "recomputed"))
    return checks


def graph_c_min_check(doc, mode: Mode, c_min: float, what: str) -> Check:
    """``certificates.graph.c_min`` against lemma3's c_min re-derived, to the coupling rule's tolerance."""
    stored = float(doc["certificates"]["graph"]["c_min"])
    gap = abs(stored - c_min) / c_min
    tol = c_rtol(mode)
    return Check.of("graph.c_min", "certificates.graph.c_min reproduced", gap <= tol, stored, c_min, tol - gap,
                    f"stored {stored:.9g}, {what} {c_min:.9g}")

# ------------------------------------------------------------------ error dynamics


def error_dynamics_checks(doc, A_H, G, H, c, spectrum: Spectrum, name: str, scope: str) -> list[Check]:
    ea = error_abscissa(A_H, G, H, c, spectrum.eigenvalues)
    rounding = abscissa_rounding(A_H, G, H, c, spectrum.eigenvalues)
    detail = f"max spectral abscissa of A_H - c lambda G H over {scope} = {ea:.6g}"
    if abs(ea) <= rounding:
        # not resolvable at this scale: this exact check is a cross-check of the Lyapunov
        # certificate above (Theorem 4 or 6 with LMI (4)), which it must never veto
        checks = [Check.skipped("error_dynamics", name,
                                f"{detail}, within its rounding bound {rounding:.2g} (the scale of "
                                "c |lambda| ||G H||): not resolvable in floating point at this scale; "
                                "the Lyapunov certificate above stands on its own")]
    else:
        checks = [below("error_dynamics", name, ea, -rounding, detail)]
    stored = doc["certificates"]["error_dynamics"]
    value = float(stored["spectral_abscissa"])
    v = stored_abscissa(value, ea, A_H, G, H, c, spectrum.eigenvalues)
    checks.append(Check.of("error_dynamics.spectral_abscissa",
                           "certificates.error_dynamics.spectral_abscissa reproduced", v.holds, value, ea,
                           v.margin, f"stored {digits(value)}, recomputed {digits(ea)} (tolerance {v.bound:.2g}: "
                                     "sqrt(eps) of the scale of A_H - c lambda G H)"))
    used, exact = stored["eigenvalues_used"], stored["exact"]
    same = used == spectrum.eigenvalues.size and exact is bool(spectrum.complete)
    checks.append(Check.of("error_dynamics.scope", "certificates.error_dynamics scope reproduced", same, None, None,
                           None, f"stored exact = {exact}, eigenvalues_used = {used}; recomputed exact = "
                                 f"{bool(spectrum.complete)}, {spectrum.eigenvalues.size} eigenvalues"))
    return checks


def gain_matrix(doc) -> np.ndarray:
    return np.vstack([np.array(doc["gains"]["G_x"], dtype=float), np.array(doc["gains"]["G_w"], dtype=float)])




def same_number(stored, expected, scale: float) -> tuple[bool, str]:
    if stored is None or expected is None:
        return stored is expected, f"stored {stored!r}, recomputed {expected!r}"
    if isinstance(expected, bool) or isinstance(stored, bool):
        return stored is expected, f"stored {stored!r}, recomputed {expected!r}"
    if isinstance(expected, int) and isinstance(stored, int):
        return stored == expected, f"stored {stored}, recomputed {expected}"
    v = reproduced(stored, expected, scale)
    return v.holds, f"stored {digits(stored)}, recomputed {digits(expected)} (tolerance {v.bound:.2g})"
