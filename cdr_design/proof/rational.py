"""Read a gains document as exact rationals: every JSON number is the decimal it denotes.

``json.loads(text, parse_float=...)`` hands each number's own text to :func:`_decimal`,
which turns it into the exact rational it writes (``0.1`` is 1/10, not the binary float
nearest to it), so the proof is about the system that was written down and the gains
that will be deployed, with no float in between (docs/maths.md, M16).

:class:`ExactProblem` holds what the proofs need, all as python-flint ``fmpq`` /
``fmpq_mat``: the embedded system (A, B, S, D and A_H, H), the graph's exact weights
(so the Laplacian's degrees are exact sums), the deployed gains (K, F, G = [G_x; G_w],
c or c0) and the stored witnesses (Q, P, r0, ...), which are left in the exact document.
Only the numbers come from the exact document: the structure of the problem (the agents,
the leader, the mode, which edges exist, whether D is given, every default) is the float
reader's parse of the same embedded spec (:func:`exact_problem` takes that ``Spec``), so
the two readers cannot disagree on what the document is.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from flint import fmpq, fmpq_mat, fmpz

from cdr_design.errors import SpecError
from cdr_design.proof.linalg import qmat
from cdr_design.spec import Spec, parse_spec
from cdr_design.spec.written import written_weights

__all__ = ["exact_json", "ExactProblem", "exact_problem", "zeros", "identity", "block"]


#: Largest decimal exponent read exactly.  A float reaches 10^308 and 10^-324; a number
#: written with an exponent far beyond (1e-100000000) denotes no float that was
#: deployed, and its exact value would need a 10^8-digit denominator.
MAX_EXPONENT = 400

#: An exponent written with more significant digits than this is beyond any bound above
#: (a mantissa has fewer than 10^12 digits in a file the size limit lets through).
_EXPONENT_DIGITS = 12


def _exponent(text: str) -> int | None:
    """The exponent a JSON number writes after its ``e`` (0 when none); None when it has
    more than :data:`_EXPONENT_DIGITS` significant digits (leading zeros do not count)."""
    digits = text.lstrip("+-").lstrip("0")
    if len(digits) > _EXPONENT_DIGITS:
        return None
    value = int(digits or "0")
    return -value if text.startswith("-") else value


def _decimal(text: str) -> fmpq:
    """The rational a JSON number with a fraction or an exponent writes, exactly.

    Read digit by digit with flint's ``fmpz`` (any number of digits: Python's ``int`` and
    ``Fraction`` stop at 4,300, ``sys.get_int_max_str_digits``, where ``float`` does not).
    """
    mantissa, _, written = text.lower().partition("e")
    whole, _, fraction = mantissa.lstrip("-").partition(".")
    fraction = fraction.rstrip("0")  # 40.000...0 is 40: no 10^5000 to divide out
    digits = (whole + fraction).lstrip("0")
    if not digits:
        return fmpq(0)  # 0, 0.000, 0e999: zero whatever the exponent
    exponent = _exponent(written)
    if exponent is None or abs(exponent) > MAX_EXPONENT + len(mantissa):
        raise SpecError("", f"the gains file writes the number {text[:40]}, whose decimal exponent is beyond "
                            f"+-{MAX_EXPONENT}: no float has that value, and its exact value is not read")
    numerator = fmpz(digits) * (-1 if mantissa.startswith("-") else 1)
    shift = exponent - len(fraction)
    return fmpq(numerator * fmpz(10) ** shift) if shift >= 0 else fmpq(numerator, fmpz(10) ** -shift)


def _integer(text: str) -> int:
    """A JSON integer of any number of digits (``int`` of a text refuses more than
    ``sys.get_int_max_str_digits()``, 4,300 by default)."""
    return int(text) if len(text) <= 18 else int(fmpz(text))


def _refuse(text: str):
    raise SpecError("", f"the gains file holds {text}, which is not a number")


def exact_json(text: str):
    """The document with every number exact (ints stay ints; decimals become ``fmpq``)."""
    try:
        return json.loads(text, parse_float=_decimal, parse_int=_integer, parse_constant=_refuse)
    except json.JSONDecodeError as exc:
        raise SpecError("", f"not valid JSON: {exc.msg} at line {exc.lineno}, column {exc.colno}") from None


def zeros(n: int, m: int) -> fmpq_mat:
    return fmpq_mat(n, m)


def identity(n: int) -> fmpq_mat:
    out = fmpq_mat(n, n)
    for i in range(n):
        out[i, i] = 1
    return out


def block(rows: list[list[fmpq_mat]]) -> fmpq_mat:
    """A block matrix from a list of block rows (every block an fmpq_mat)."""
    heights = [r[0].nrows() for r in rows]
    widths = [b.ncols() for b in rows[0]]
    out = fmpq_mat(sum(heights), sum(widths))
    r0 = 0
    for blocks, h in zip(rows, heights):
        c0 = 0
        for b, w in zip(blocks, widths):
            for i in range(h):
                for j in range(w):
                    out[r0 + i, c0 + j] = b[i, j]
            c0 += w
        r0 += h
    return out


@dataclass(frozen=True)
class ExactProblem:
    """The exact problem and deployed gains of one document (see the module docstring).

    Attributes
    ----------
    A, B, S, D : fmpq_mat
        The embedded system; D is the spec's D if given, else ``B F`` for the spec's F (exact).
    A_H, H : fmpq_mat
        ``[[A, D], [0, S]]`` and ``[I, 0]``.
    K, F, G : fmpq_mat
        The deployed gains; ``G = [G_x; G_w]`` ((n+s) x n).
    c, c0 : fmpq or None
    weights : dict
        ``(receiver, sender) -> fmpq``, agent indices: the parsed spec's edges, each
        weight as written (:func:`cdr_design.spec.written.written_weights`).
    N : int
    leader : int or None
        The parsed spec's leader (the first agent when the spec names none); None
        unless leader-follower.
    mode : str
    document : dict
        The whole document, exact (the witnesses: Q, P, r0, the claims).
    names : tuple of str
        The parsed spec's agent names (a count gives ``"1"``..``"N"``).
    """

    A: fmpq_mat
    B: fmpq_mat
    S: fmpq_mat
    D: fmpq_mat
    A_H: fmpq_mat
    H: fmpq_mat
    K: fmpq_mat
    F: fmpq_mat
    G: fmpq_mat
    c: fmpq | None
    c0: fmpq | None
    weights: dict
    N: int
    leader: int | None
    mode: str
    document: dict
    names: tuple[str, ...] = ()

    def name(self, i: int) -> str:
        """Agent i's name as the spec writes it (1-based numbers for a count)."""
        return self.names[i] if i < len(self.names) else str(i + 1)

    @property
    def n(self) -> int:
        return self.A.nrows()

    @property
    def s(self) -> int:
        return self.S.nrows()

    @property
    def beta(self) -> fmpq:
        """``design.decay_rate`` (0 when not set), exact."""
        beta = self.document["spec"]["design"].get("decay_rate")
        return fmpq(0) if beta is None else _q(beta)

    def laplacian_rows(self) -> list[dict[int, fmpq]]:
        """L as one dict per row (column -> entry), degrees the exact sums of the weights."""
        rows: list[dict[int, fmpq]] = [dict() for _ in range(self.N)]
        for (i, j), w in self.weights.items():
            rows[i][j] = rows[i].get(j, fmpq(0)) - w
            rows[i][i] = rows[i].get(i, fmpq(0)) + w
        return rows

    def follower_rows(self) -> tuple[list[dict[int, fmpq]], list[int]]:
        """Lbar (L without the leader's row and column, renumbered) and the follower indices."""
        followers = [i for i in range(self.N) if i != self.leader]
        index = {a: k for k, a in enumerate(followers)}
        full = self.laplacian_rows()
        return [{index[j]: v for j, v in full[i].items() if j in index} for i in followers], followers


def _q(x) -> fmpq:
    if isinstance(x, fmpq):
        return x
    if isinstance(x, bool):
        raise SpecError("", "a boolean where a number belongs")
    if isinstance(x, float):  # a parsed default (an edge written without a weight: 1.0)
        return fmpq(*x.as_integer_ratio())
    return fmpq(int(x))


def _mat(rows) -> fmpq_mat:
    return qmat([[_q(x) for x in row] for row in rows])


def _floats(node):
    """``node`` with every exact number as the float nearest to it: what the float reader
    reads from the same text (both round correctly), so :func:`parse_spec` of it is the
    float reader's spec."""
    if isinstance(node, dict):
        return {key: _floats(value) for key, value in node.items()}
    if isinstance(node, list):
        return [_floats(value) for value in node]
    if isinstance(node, fmpq):
        try:
            return int(node.p) / int(node.q)  # int / int rounds correctly
        except OverflowError:  # the float reader's inf, which the parser refuses
            return math.inf if node > 0 else -math.inf
    return node


def exact_problem(doc: dict, spec: Spec | None = None) -> ExactProblem:
    """The :class:`ExactProblem` of an exact document (:func:`exact_json`).

    Parameters
    ----------
    doc : dict
        The document, exact; it must already have passed the float reader's schema
        check (``gains.reader.validate_document``).
    spec : Spec, optional
        The float reader's parse of the same document's embedded spec
        (``CertificateReport.spec``); when not given, the spec parser's reading of
        ``doc["spec"]`` with each number as the float nearest to it (the same spec).
        Its structure is the problem's: the agents, the leader, the mode, which edges
        exist, whether D is given, every default; only the numbers are read from ``doc``,
        as written.

    Returns
    -------
    ExactProblem

    Raises
    ------
    SpecError
        The embedded spec is not a valid spec, or is for another mode than the document
        (a document the float reader refuses, or whose checks fail).
    """
    if spec is None:
        try:
            spec = parse_spec(_floats(doc["spec"]), source="(embedded spec, exact)", simulation_memory=False)
        except SpecError as exc:
            raise exc.under("spec") from None
    if doc["mode"] != spec.design.mode.value:  # the float checks fail it first ("mode")
        raise SpecError("mode", f"expected the embedded spec's design.mode {spec.design.mode.value!r}, found "
                                f"{doc['mode']!r}: the gains and claims are for another problem")
    system = doc["spec"]["system"]
    A, B, S = _mat(system["A"]), _mat(system["B"]), _mat(system["S"])
    n, s = A.nrows(), S.nrows()
    D = _mat(system["D"]) if spec.system.d_given else B * _mat(system["F"])
    A_H = block([[A, D], [zeros(s, n), S]])
    H = block([[identity(n), zeros(n, s)]])
    gains = doc["gains"]
    G = block([[_mat(gains["G_x"])], [_mat(gains["G_w"])]])
    graph = spec.graph
    weights = dict(zip(zip(graph.receivers.tolist(), graph.senders.tolist()),
                       map(_q, written_weights(doc["spec"]["graph"], graph))))
    return ExactProblem(
        A=A, B=B, S=S, D=D, A_H=A_H, H=H, K=_mat(gains["K"]), F=_mat(gains["F"]), G=G,
        c=_q(gains["c"]) if "c" in gains else None, c0=_q(gains["c0"]) if "c0" in gains else None,
        weights=weights, N=graph.N, leader=spec.design.leader, mode=spec.design.mode.value, document=doc,
        names=graph.agents)
