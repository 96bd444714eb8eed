"""Read a gains document as exact rationals: every JSON number is the decimal it denotes.

``json.loads(text, parse_float=...)`` hands each number's own text to :func:`_decimal`,
which turns it into the exact rational it writes (``0.1`` is 1/10, not the binary float
nearest to it), so the proof is about the system that was written down and the gains
that will be deployed, with no float in between (docs/maths.md, M16).

:class:`ExactProblem` holds what the proofs need, all as python-flint ``fmpq`` /
``fmpq_mat``: the embedded system (A, B, S, D and A_H, H), the graph's exact weights
(so the Laplacian's degrees are exact sums), the deployed gains (K, F, G = [G_x; G_w],
c or c0) and the stored witnesses (Q, P, r0, ...), which are left in the exact document.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from flint import fmpq, fmpq_mat, fmpz

from cdr_design.errors import SpecError
from cdr_design.proof.linalg import qmat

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
        ``(receiver, sender) -> fmpq``, agent indices.
    N : int
    leader : int or None
    mode : str
    document : dict
        The whole document, exact (the witnesses: Q, P, r0, the claims).
    names : tuple of str
        The agents' names, from every graph form (a count gives ``"1"``..``"N"``).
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
    return fmpq(int(x))


def _mat(rows) -> fmpq_mat:
    return qmat([[_q(x) for x in row] for row in rows])


def _graph(graph: dict) -> tuple[list[str], dict]:
    """Agent names and exact weights ``(receiver, sender) -> fmpq``, from every graph form the
    spec parser accepts: agents as a count or a list of names (or left out with an
    adjacency), edges ``[from, to]`` / ``[from, to, weight]`` or as parallel lists
    ``from``, ``to``, ``weight``, or an N x N adjacency."""
    agents, edges, adjacency = graph.get("agents"), graph.get("edges"), graph.get("adjacency")
    if isinstance(agents, int) and not isinstance(agents, bool):
        names = [str(k) for k in range(1, agents + 1)]
    elif agents is None:
        names = [str(k) for k in range(1, len(adjacency) + 1)]
    else:
        names = [str(a) for a in agents]
    index = {a: k for k, a in enumerate(names)}
    weights: dict = {}
    if isinstance(edges, dict):  # the compact form: parallel lists from, to, weight
        ws = edges.get("weight") or [None] * len(edges["from"])
        edges = [(a, b) if w is None else (a, b, w) for a, b, w in zip(edges["from"], edges["to"], ws)]
    if edges is not None:
        for edge in edges:
            sender, receiver = index[str(edge[0])], index[str(edge[1])]
            weights[(receiver, sender)] = _q(edge[2]) if len(edge) > 2 else fmpq(1)
    else:
        for i, row in enumerate(adjacency):
            for j, value in enumerate(row):
                w = _q(value)
                if w != 0:
                    weights[(i, j)] = w  # a_ij > 0: agent i receives agent j
    return names, weights


def exact_problem(doc: dict) -> ExactProblem:
    """The :class:`ExactProblem` of an exact document (:func:`exact_json`); the document must
    already have passed the float reader's schema check (``gains.reader.validate_document``)."""
    spec = doc["spec"]
    system, graph, design = spec["system"], spec["graph"], spec["design"]
    A, B, S = _mat(system["A"]), _mat(system["B"]), _mat(system["S"])
    n, s = A.nrows(), S.nrows()
    if system.get("D") is not None:
        D = _mat(system["D"])
    else:
        D = B * _mat(system["F"])
    A_H = block([[A, D], [zeros(s, n), S]])
    H = block([[identity(n), zeros(n, s)]])
    gains = doc["gains"]
    G = block([[_mat(gains["G_x"])], [_mat(gains["G_w"])]])
    names, weights = _graph(graph)
    index = {a: k for k, a in enumerate(names)}
    leader = design.get("leader")
    return ExactProblem(
        A=A, B=B, S=S, D=D, A_H=A_H, H=H, K=_mat(gains["K"]), F=_mat(gains["F"]), G=G,
        c=_q(gains["c"]) if "c" in gains else None, c0=_q(gains["c0"]) if "c0" in gains else None,
        weights=weights, N=len(names), leader=index[str(leader)] if leader is not None else None,
        mode=doc["mode"], document=doc, names=tuple(names))
