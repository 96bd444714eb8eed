"""Field primitives of the spec reader: each checks one value and names its field.

Every function takes the dotted field path (``where``) and raises
:class:`~cdr_design.errors.SpecError` with a one-paragraph message that says what was
expected and what was found.
"""

from __future__ import annotations

import math
import numbers
import re
from enum import Enum
from typing import Any, Callable

import numpy as np

from cdr_design.errors import SpecError, did_you_mean

__all__ = ["describe", "plural", "agents_phrase", "fmt", "is_real", "real", "positive", "at_most", "horizon", "weight",
           "integer", "string", "did_you_mean", "choice", "section", "column_hint", "row_hint", "matrix", "rows", "cols",
           "square", "labels", "MAX_ENTRY", "WEIGHT_RANGE", "MAX_GAIN", "MAX_HORIZON", "MIN_HORIZON", "MAX_INTEGER", "may_underflow",
           "SMALLEST_FLOAT", "underflows", "underflow_error"]

# --------------------------------------------------------------------- messages


def describe(value: Any) -> str:
    """Short description of a found value, for messages."""
    if value is None:
        return "null"
    if isinstance(value, (bool, np.bool_)):
        return f"the boolean {'true' if value else 'false'}"
    if isinstance(value, str):
        text = value if len(value) <= 40 else value[:37] + "..."
        return f"'{text}' (a string)"
    if isinstance(value, numbers.Number):
        return repr(value)
    if isinstance(value, (list, tuple)):
        if len(value) <= 4 and all(isinstance(x, (str, int, float)) for x in value):
            return "[" + ", ".join(fmt(x) for x in value) + "]"
        return f"a list of {len(value)} item{'s' * (len(value) != 1)}"
    if isinstance(value, dict):
        return "a mapping"
    return f"a value of type {type(value).__name__}"


def plural(count: int, word: str) -> str:
    return f"{count} {word}{'s' * (count != 1)}"


def agents_phrase(agents: tuple[str, ...]) -> str:
    if agents == tuple(str(k) for k in range(1, len(agents) + 1)):
        return f"agents are 1..{len(agents)}"
    if len(agents) <= 12:
        return "agents are " + ", ".join(agents)
    return "agents are " + ", ".join(agents[:10]) + f", ... ({len(agents)} in all)"


def fmt(x: Any) -> str:
    return repr(x) if isinstance(x, (int, float)) and not isinstance(x, bool) else str(x)


# ------------------------------------------------------------------- primitives


def is_real(x: Any) -> bool:
    return isinstance(x, numbers.Real) and not isinstance(x, (bool, np.bool_))


def real(value: Any, where: str, what: str = "a number") -> float:
    """A finite real number (int or float, not bool, not string)."""
    if not is_real(value):
        hint = ""
        if isinstance(value, str):
            try:
                float(value)
                hint = "; write numbers without quotes"
            except ValueError:
                pass
        raise SpecError(where, f"expected {what}, found {describe(value)}{hint}")
    try:
        out = float(value)
    except OverflowError:
        raise SpecError(where, f"expected {what}, found an integer too large for a float") from None
    if not math.isfinite(out):
        raise SpecError(where, f"expected a finite number, found {out!r}")
    return out


def positive(value: Any, where: str, what: str = "a number > 0") -> float:
    out = real(value, where, what)
    if out <= 0:
        raise SpecError(where, f"expected {what}, found {fmt(value)}")
    return out


#: Sane ranges: beyond them the linear algebra overflows or a matrix turns singular
#: in floating point, so a value there is refused as bad input rather than failing
#: later with a numerical error.
MAX_ENTRY = 1e12
WEIGHT_RANGE = (1e-9, 1e9)
MAX_GAIN = 1e12
MAX_HORIZON = 1e6
#: The least horizon (seconds): then every output step ``horizon / (samples - 1)`` of any
#: sample count the format admits (at most MAX_INTEGER, about 9.2e18) is at least 1e-299, a
#: normal float; a subnormal step (or one that rounds to 0) has fewer significant bits, so
#: the sample times ``linspace(0, horizon, samples)`` would not be uniform to a relative eps
#: of the step, and every route that steps by it (expm of the step, the stiff propagator's
#: uniform grid, BDF's t_eval) would break its contract.  The format's bound, not a physical
#: time scale: any unit of time whose steps a float can hold is allowed.
MIN_HORIZON = 1e-280
#: ``design.decay_rate`` (1/s): beyond this the LQR on A + beta I and the LMI on
#: A_H + beta I ask for gains of order beta, far outside any plant's scale.
MAX_DECAY_RATE = 1e6
#: ``design.gain_bound``: between 1 / MAX_GAIN and MAX_GAIN (the LMI's Q >= I / g
#: then stays within floating-point range).
GAIN_BOUND_RANGE = (1.0 / MAX_GAIN, MAX_GAIN)


def at_most(value: float, where: str, what: str, limit: float) -> float:
    if value > limit:
        raise SpecError(where, f"expected {what} of at most {limit:g}, found {value!r}")
    return value


def horizon(value: Any, where: str) -> float:
    """A simulated time in seconds: in [:data:`MIN_HORIZON`, :data:`MAX_HORIZON`]
    (``simulation.horizon``, ``cdr-verify --horizon``, ``cdr.simulate(horizon=)``: one rule)."""
    out = at_most(positive(value, where, "a horizon in seconds > 0"), where, "a horizon in seconds", MAX_HORIZON)
    if out < MIN_HORIZON:
        raise SpecError(where, f"expected a horizon in seconds of at least {MIN_HORIZON:g} (below it the output "
                               f"steps are not normal floats and the sample times not uniform), found {out!r}")
    return out


def weight(value: Any, where: str) -> float:
    lo, hi = WEIGHT_RANGE
    out = positive(value, where, "a weight > 0")
    if not lo <= out <= hi:
        raise SpecError(where, f"expected a weight between {lo:g} and {hi:g}, found {out:g}")
    return out


# ------------------------------------------------------- literals that underflow
# A number written with nonzero digits that is too small for a float (1e-400) reads as 0.0,
# or -0.0 from a negative literal: like 1e400, which reads as inf, it is beyond the float
# range. It is refused wherever it is written, while its text is still seen (the YAML
# loader, the gains reader), because the float reader would take it for 0 -- no edge, a
# weight >= 0 -- where the exact reader (cdr-verify --exact) reads the nonzero number
# written: two different documents. Any other nonzero number is nonzero to both.

#: A negative exponent of three digits or more, each case apart: a literal prefix lets the
#: regex engine skip ahead (one pattern with [eE] costs more than json.loads of the text).
_SMALL_EXPONENTS = (re.compile(r"e-0*[1-9][0-9]{2}"), re.compile(r"E-0*[1-9][0-9]{2}"))


def may_underflow(text: str) -> bool:
    """Whether the JSON text ``text`` may hold a literal that underflows: a negative exponent
    of three digits or more, or 223 zeros in a row (0.000...1 below 1e-323 with an exponent
    above -100). A superset: a text without either has none (:func:`underflows` decides)."""
    return "0" * 223 in text or any(pattern.search(text) for pattern in _SMALL_EXPONENTS)


#: The smallest positive float (a subnormal); a literal below half of it reads as 0.
SMALLEST_FLOAT = 5e-324


def underflows(text: str, value: float) -> bool:
    """Whether the number literal ``text``, read as the float ``value``, is nonzero as
    written but zero as read (any digit 1-9 before its exponent, and ``value`` is +-0.0)."""
    return value == 0 and any(c in "123456789" for c in text.lower().partition("e")[0])


def underflow_error(text: str, where: str) -> SpecError:
    """The refusal of an underflowing literal ``text`` (:func:`underflows`) at ``where``,
    saying what the field expects (a weight in ``graph.edges``, 0 or a weight in
    ``graph.adjacency``, else 0 or a number a float can hold)."""
    lo, hi = WEIGHT_RANGE
    shown = text if len(text) <= 40 else text[:37] + "..."
    expected = f"0 or a number no smaller in magnitude than the smallest float (about {SMALLEST_FLOAT!r})"
    if "graph.adjacency" in where:
        expected = f"0 (no edge) or a weight between {lo:g} and {hi:g}"
    elif "graph.edges" in where:
        expected = f"a weight between {lo:g} and {hi:g}"
    sign = "-" if text.lstrip().startswith("-") else ""
    return SpecError(where, f"expected {expected}, found {shown}, which is not 0 but too small for a float: "
                            f"it would read as {sign}0.0 (it underflows)")


#: Largest integer a count or a seed may be: int64, which numpy's generators and the
#: memory estimate take without overflow (and far beyond any memory limit).
MAX_INTEGER = 2**63 - 1


def integer(value: Any, where: str, minimum: int, maximum: int = MAX_INTEGER) -> int:
    if not isinstance(value, numbers.Integral) or isinstance(value, (bool, np.bool_)):
        raise SpecError(where, f"expected an integer >= {minimum}, found {describe(value)}")
    if value < minimum:
        raise SpecError(where, f"expected an integer >= {minimum}, found {value}")
    if value > maximum:
        raise SpecError(where, f"expected an integer of at most {maximum:,}, found one of "
                               f"{len(str(int(value)))} digits")
    return int(value)


def string(value: Any, where: str) -> str:
    if not isinstance(value, str):
        raise SpecError(where, f"expected a string, found {describe(value)}")
    return value


def choice(value: Any, where: str, options: type[Enum], what: str = "") -> Enum:
    """One of an Enum's values, written as its string (``what``: what the choice decides,
    shown in parentheses in the message)."""
    if not isinstance(value, str) or value not in {o.value for o in options}:
        about = f" ({what})" if what else ""
        raise SpecError(where, f"expected one of {', '.join(o.value for o in options)}{about}, "
                               f"found {describe(value)}{did_you_mean(value, [o.value for o in options])}")
    return options(value)


def section(
    value: Any, where: str, allowed: tuple[str, ...], required: tuple[str, ...] = ()
) -> dict:
    """Check a mapping's keys; return it.  ``null`` for an optional key = absent."""
    if not isinstance(value, dict):
        raise SpecError(
            where, f"expected a mapping with keys {', '.join(allowed)}, found {describe(value)}"
        )
    for key in value:
        if key not in allowed:
            name = str(key)
            hint = did_you_mean(name, allowed)
            raise SpecError(
                f"{where}.{name}" if where else name,
                f"unknown key '{name}'{hint}; allowed keys are {', '.join(allowed)}",
            )
    for key in required:
        if value.get(key) is None:
            problem = "is required, found null" if key in value else "required key missing"
            raise SpecError(f"{where}.{key}" if where else key, problem)
    return value


_Hint = Callable[[list], str]


def column_hint(what: str, shape: str) -> _Hint:
    def hint(flat: list) -> str:
        shown = ", ".join(f"[{fmt(x)}]" for x in flat[:2])
        return f"expected a list of rows ({shape} matrix); {what} write [{shown}, ...]"

    return hint


def row_hint(what: str, shape: str) -> _Hint:
    def hint(flat: list) -> str:
        row = ", ".join(map(fmt, flat))
        return f"expected a list of rows ({shape} matrix); {what} write [[{row}]]"

    return hint


def matrix(value: Any, where: str, shape: str, one_d: _Hint | None = None) -> np.ndarray:
    """A rectangular, non-empty list of rows of finite reals, as float64 (read-only)."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if not isinstance(value, (list, tuple)):
        raise SpecError(
            where, f"expected a list of rows ({shape} matrix), found {describe(value)}"
        )
    if len(value) == 0:
        raise SpecError(where, f"expected a non-empty list of rows ({shape} matrix), found []")
    if not any(isinstance(row, (list, tuple)) for row in value):
        if all(is_real(x) for x in value) and one_d is not None:
            raise SpecError(where, one_d(list(value)))
        raise SpecError(
            where,
            f"expected a list of rows ({shape} matrix), found a flat list; "
            "write each row as its own list, e.g. [[1, 0], [0, 1]]",
        )
    width = -1
    for i, row in enumerate(value):
        if not isinstance(row, (list, tuple)):
            raise SpecError(
                f"{where}[{i}]", f"expected a row (a list of numbers), found {describe(row)}"
            )
        if width < 0:
            width = len(row)
            if width == 0:
                raise SpecError(
                    f"{where}[0]", f"expected a non-empty row ({shape} matrix), found []"
                )
        elif len(row) != width:
            raise SpecError(
                f"{where}[{i}]",
                f"rows must all have the same length: row 0 has {width} "
                f"entr{'y' if width == 1 else 'ies'}, row {i} has {len(row)}",
            )
        if not set(map(type, row)) <= {float, int}:
            for j, x in enumerate(row):
                real(x, f"{where}[{i}][{j}]")
    try:
        arr = np.array(value, dtype=np.float64)
    except OverflowError:
        raise SpecError(where, "an entry is an integer too large for a float") from None
    bad = ~np.isfinite(arr)
    if bad.any():
        i, j = (int(k) for k in np.argwhere(bad)[0])
        found = float(arr[i, j])
        raise SpecError(f"{where}[{i}][{j}]", f"expected a finite number, found {found!r}")
    big = np.abs(arr) > MAX_ENTRY
    if big.any():
        i, j = (int(k) for k in np.argwhere(big)[0])
        raise SpecError(f"{where}[{i}][{j}]",
                        f"expected an entry of magnitude at most {MAX_ENTRY:g}, found {float(arr[i, j]):g}")
    arr.setflags(write=False)
    return arr


def rows(arr: np.ndarray, where: str, rows: int, because: str) -> None:
    if arr.shape[0] != rows:
        raise SpecError(where, f"expected {plural(rows, 'row')} {because}, found {arr.shape[0]}")


def cols(arr: np.ndarray, where: str, cols: int, because: str) -> None:
    if arr.shape[1] != cols:
        expected = plural(cols, "column")
        raise SpecError(where, f"expected {expected} {because}, found {arr.shape[1]}")


def square(arr: np.ndarray, where: str, what: str) -> None:
    r, c = arr.shape
    if r != c:
        raise SpecError(where, f"expected a square matrix ({what}), found {r} x {c}")


def labels(value: Any, where: str, count: int, what: str) -> tuple[str, ...] | None:
    if value is None:
        return None
    if not isinstance(value, (list, tuple)):
        expected = f"a list of {plural(count, 'name')} (one per {what})"
        raise SpecError(where, f"expected {expected}, found {describe(value)}")
    if len(value) != count:
        expected = f"{plural(count, 'name')} (one per {what})"
        raise SpecError(where, f"expected {expected}, found {len(value)}")
    seen: dict[str, int] = {}
    for k, label in enumerate(value):
        if not isinstance(label, str) or not label:
            raise SpecError(
                f"{where}[{k}]", f"expected a non-empty string, found {describe(label)}"
            )
        if label in seen:
            raise SpecError(
                f"{where}[{k}]", f"duplicate name '{label}' (also {where}[{seen[label]}])"
            )
        seen[label] = k
    return tuple(value)


