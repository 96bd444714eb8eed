"""Read ``gains.json`` strictly: every failure is a SpecError (exit 2) naming the field.

Two stages.  :func:`read_gains` turns bytes into a document: a regular file within the
size limit, UTF-8, JSON nested at most ``MAX_DEPTH`` deep (checked on the text before
the parser can recurse), no repeated key, no NaN or Infinity, no number outside the
float range (``1e400``, nor ``1e-400``, which is not 0 but reads as 0.0: see
:func:`cdr_design.spec.fields.underflows`), a known ``format`` and an embedded ``spec``
object.  :func:`validate_document` then checks the type and shape of every field
against the schema of :mod:`cdr_design.gains.format`, with shapes taken from the
(parsed) embedded spec.
Field names are dotted JSON paths: ``gains.K[0][1]``, ``certificates.observer.Q``.
"""

from __future__ import annotations

import json
import math
import numbers
import os

import numpy as np

from cdr_design.errors import SpecError
from cdr_design.spec import Mode
from cdr_design.files import read_input_file
from cdr_design.gains.format import FORMAT, KNOWN_FORMATS, LEGACY_FORMAT, MAX_DEPTH, document_schema
from cdr_design.vocabulary import (Boolean, Integer, Json, ListOf, Mapping, Matrix, Number, Optional, Record, Text,
                                   Vector)
from cdr_design.spec.fields import describe, did_you_mean, may_underflow, underflow_error, underflows

__all__ = ["read_gains", "read_gains_text", "parse_gains_text", "validate_document"]


class _Refused:
    """A JSON token the parser must not turn into a value; reported with its path later."""

    def __init__(self, why: str):
        self.why = why

    def error(self, where: str) -> SpecError:
        return SpecError(where, f"expected a finite number, found {self.why}")


class _Underflow(_Refused):
    """A number written nonzero that reads as 0.0 (``1e-400``): spec.fields.underflows."""

    def error(self, where: str) -> SpecError:
        return underflow_error(self.why, where)


class _Duplicated(dict):
    """An object that repeated a key (the first repeated key is in ``duplicate``)."""

    duplicate: str = ""


def _pairs(pairs):
    out = _Duplicated() if len({k for k, _ in pairs}) < len(pairs) else {}
    for key, value in pairs:
        if key in out and isinstance(out, _Duplicated) and not out.duplicate:
            out.duplicate = key
        out[key] = value
    return out


def _parse_int(text: str):
    digits = len(text.lstrip("-"))
    if digits > 309:  # beyond 1.8e308 whatever the digits; also Python's int-digit limit
        return _Refused(f"an integer of {digits} digits, beyond the float range")
    value = int(text)
    try:
        float(value)
    except OverflowError:
        return _Refused(f"an integer of {digits} digits, beyond the float range")
    return value


def _parse_float(text: str):
    """json's float, or the refusal of a literal that underflows (read only when the text
    has a candidate, :func:`~cdr_design.spec.fields.may_underflow`)."""
    value = float(text)
    return _Underflow(text) if underflows(text, value) else value


def _parse_constant(text: str):
    return _Refused(f"{text}, which is not a finite number (JSON has no NaN or Infinity)")


def _depth(text: str) -> int:
    """Deepest nesting of [ and { in ``text``, brackets inside strings ignored.

    Escaped backslashes, then escaped quotes, are dropped (left to right, as a JSON
    reader pairs them); every quote left opens or closes a string, so a bracket is
    outside every string where the quotes before it are even in number.
    """
    bare = text.replace("\\\\", "").replace('\\"', "").encode("utf-8", "replace")
    codes = np.frombuffer(bare, dtype=np.uint8)
    inside = np.logical_xor.accumulate(codes == ord('"'))
    opens = (codes == ord("[")) | (codes == ord("{"))
    brackets = (opens | (codes == ord("]")) | (codes == ord("}"))) & ~inside
    steps = np.where(opens[brackets], 1, -1).astype(np.int32)
    return int(np.cumsum(steps).max()) if steps.size else 0


def _path(parent: str, key) -> str:
    if isinstance(key, int):
        return f"{parent}[{key}]"
    return f"{parent}.{key}" if parent else str(key)


def _scan(doc) -> None:
    """Report the first refused token, repeated key, lone surrogate or number beyond the
    float range (``1e400``, which json reads as inf, or an integer of 400 digits: a
    callback per number would cost more than the parse at 10^5 numbers), with its path."""
    stack = [(doc, "")]
    while stack:
        node, where = stack.pop()
        if isinstance(node, _Refused):
            raise node.error(where)
        if isinstance(node, dict):
            if isinstance(node, _Duplicated):
                raise SpecError(_path(where, node.duplicate),
                                f"duplicate key '{node.duplicate}': each key may appear only once in an object")
            for key in node:
                _text_ok(key, _path(where, key))
            # pushed in reverse, so the first refused number in document order is the one named
            stack.extend((node[key], _path(where, key)) for key in reversed(node))
        elif isinstance(node, list):
            kinds = set(map(type, node))
            if kinds <= {float, int} and _finite_sum(node):
                continue  # a row of finite numbers (any inf or nan would make the sum so)
            if kinds == {str} and _texts_ok(node):
                continue  # names (10^5 of them in a large graph): one look at all of them
            stack.extend((node[i], _path(where, i)) for i in reversed(range(len(node))))
        elif isinstance(node, str):
            _text_ok(node, where)
        elif isinstance(node, float) and not math.isfinite(node):
            raise SpecError(where, f"expected a finite number, found a number beyond the float range "
                                   f"(it reads as {node})")
        elif isinstance(node, int) and not isinstance(node, bool) and not _finite_sum([node]):
            digits = len(str(abs(node)))
            raise SpecError(where, f"expected a finite number, found an integer of {digits} digits, "
                                   "beyond the float range")


def _finite_sum(numbers: list) -> bool:
    """Whether every one of ``numbers`` (ints and floats) is a finite float: ``math.fsum``
    converts each int to a float on its own (an integer beyond the float range raises,
    where an exact integer sum would let ``10**400`` and ``-10**400`` cancel) and is
    inf or nan when any entry is; when finite ones overflow together it raises too, and
    the caller then looks at each."""
    try:
        return math.isfinite(math.fsum(numbers))
    except OverflowError:  # an integer beyond the float range, or an intermediate overflow
        return False


def _texts_ok(texts: list[str]) -> bool:
    """Whether every string of ``texts`` is valid Unicode (no lone surrogate)."""
    try:
        "".join(texts).encode("utf-8")
    except UnicodeEncodeError:
        return False
    return True


def _text_ok(text: str, where: str) -> None:
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        raise SpecError(where, "a string holds an unpaired UTF-16 surrogate (\\ud800-\\udfff); "
                               "expected valid Unicode text") from None


def parse_gains_text(text: str, source: str) -> dict:
    """A gains document from its text; SpecError (field ``source`` or a JSON path) when not."""
    depth = _depth(text)
    if depth > MAX_DEPTH:
        raise SpecError(source, f"JSON nested {depth} deep, more than the limit of {MAX_DEPTH} "
                                "(a gains file nests about 5 deep)")
    hooks = {"object_pairs_hook": _pairs, "parse_constant": _parse_constant}
    if may_underflow(text):  # a number may be too small for a float: see each one
        hooks["parse_float"] = _parse_float
    try:
        try:  # json's own int and float readers; the scan judges their range
            doc = json.loads(text, **hooks)
        except json.JSONDecodeError:
            raise
        except ValueError:  # an integer past Python's digit limit: read again to name it
            doc = json.loads(text, parse_int=_parse_int, **hooks)
    except json.JSONDecodeError as exc:
        raise SpecError(source, f"not valid JSON: {exc.msg} at line {exc.lineno}, column {exc.colno}") from None
    except RecursionError:  # the depth scan should have caught it; be safe anyway
        raise SpecError(source, f"JSON nested more deeply than the limit of {MAX_DEPTH}") from None
    _scan(doc)
    if not isinstance(doc, dict):
        raise SpecError(source, f"expected a JSON object (a gains file), found {describe(doc)}")
    fmt = doc.get("format")
    if fmt not in KNOWN_FORMATS:
        raise SpecError("format", f"expected one of the known formats {', '.join(map(repr, KNOWN_FORMATS))}, "
                                  f"found {describe(fmt) if 'format' in doc else 'no format key'}")
    if not isinstance(doc.get("spec"), dict):
        raise SpecError("spec", "the gains file has no embedded spec (an object under 'spec'), found "
                                f"{describe(doc['spec']) if 'spec' in doc else 'no spec key'}")
    return doc


def read_gains_text(path: str | os.PathLike) -> str:
    """A gains file's text (regular file, size limit, UTF-8)."""
    data = read_input_file(path, "gains file")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SpecError(str(path), f"the gains file is not UTF-8 text (byte {exc.start})") from None


def read_gains(path: str | os.PathLike) -> dict:
    """Parse a gains file (JSON-level checks only; see :func:`validate_document`).

    Raises
    ------
    SpecError
        Unreadable, not UTF-8, not strict JSON, an unknown format, no embedded spec (exit 2).
    """
    return parse_gains_text(read_gains_text(path), str(path))


# ------------------------------------------------------------------ validation


def _dims(spec) -> dict:
    sysm = spec.system
    return {"m": sysm.m, "n": sysm.n, "s": sysm.s, "n+s": sysm.n + sysm.s, "followers": spec.graph.N - 1}


def _size(dim, dims: dict) -> int:
    return dim if isinstance(dim, int) else dims[dim]


def _is_real(x) -> bool:
    return isinstance(x, numbers.Real) and not isinstance(x, bool)


def _number(value, where: str, nullable: bool = False) -> None:
    if value is None and nullable:
        return
    if not _is_real(value):
        hint = "; write numbers without quotes" if isinstance(value, str) else ""
        raise SpecError(where, f"expected a number{' or null' if nullable else ''}, found {describe(value)}{hint}")


def _numbers(row: list, where: str) -> None:
    if set(map(type, row)) <= {float, int}:  # the fast path for large documents
        return
    for j, x in enumerate(row):
        _number(x, _path(where, j))


def _list(value, where: str, length: int | None, what: str) -> list:
    if not isinstance(value, list):
        raise SpecError(where, f"expected {what}, found {describe(value)}")
    if length is not None and len(value) != length:
        raise SpecError(where, f"expected {what} with {length} entries, found {len(value)}")
    return value


def _bounded(node: Number, value, where: str) -> None:
    """A number within its node's bounds (the vocabulary's meaning, as the spec's table has it)."""
    for bound, ok, word in ((node.minimum, lambda b: value >= b, ">="), (node.maximum, lambda b: value <= b, "<="),
                            (node.exclusive_minimum, lambda b: value > b, ">"),
                            (node.exclusive_maximum, lambda b: value < b, "<")):
        if bound is not None and not ok(bound):
            raise SpecError(where, f"expected a number {word} {bound:g}, found {describe(value)}")


def _validate(node, value, where: str, dims: dict) -> None:
    if isinstance(node, Number):
        _number(value, where, node.nullable)
        if value is not None:
            _bounded(node, value, where)
    elif isinstance(node, Integer):
        low = node.minimum if node.minimum is not None else -math.inf
        high = node.maximum if node.maximum is not None else math.inf
        if not isinstance(value, int) or isinstance(value, bool) or not low <= value <= high:
            bounds = " and ".join(b for b in (f">= {node.minimum}" if node.minimum is not None else "",
                                              f"<= {node.maximum}" if node.maximum is not None else "") if b)
            raise SpecError(where, f"expected an integer{' ' + bounds if bounds else ''}, found {describe(value)}")
    elif isinstance(node, Boolean):
        if not isinstance(value, bool):
            raise SpecError(where, f"expected true or false, found {describe(value)}")
    elif isinstance(node, Text):
        if value is None and node.nullable:
            return
        if not isinstance(value, str):
            raise SpecError(where, f"expected a string, found {describe(value)}")
        if node.choices is not None and value not in node.choices:
            raise SpecError(where, f"expected one of {', '.join(node.choices)}, found {describe(value)}"
                                   f"{did_you_mean(value, node.choices)}")
    elif isinstance(node, Matrix):
        rows, cols = _size(node.rows, dims), _size(node.cols, dims)
        shape = f"a {rows} x {cols} matrix (a list of {rows} rows)"
        for i, row in enumerate(_list(value, where, rows, shape)):
            _numbers(_list(row, _path(where, i), cols, f"a row of {cols} numbers ({shape})"), _path(where, i))
    elif isinstance(node, Vector):
        length = _size(node.length, dims)
        _numbers(_list(value, where, length, f"a list of {length} numbers"), where)
    elif isinstance(node, ListOf):
        length = None if node.length is None else _size(node.length, dims)
        items = _list(value, where, length, "a list")
        item = node.item
        if isinstance(item, Text) and set(map(type, items)) <= {str} and (
                item.choices is None or set(items) <= set(item.choices)):
            return  # the fast path for large documents (10^5 follower names)
        for i, entry in enumerate(items):
            _validate(item, entry, _path(where, i), dims)
    elif isinstance(node, Mapping):
        if not isinstance(value, dict):
            raise SpecError(where, f"expected an object, found {describe(value)}")
        for key, item in value.items():
            _validate(node.values, item, _path(where, key), dims)
    elif isinstance(node, Record):
        _record(node, value, where, dims)
    elif isinstance(node, Json):
        pass  # _scan has already refused non-finite numbers everywhere
    else:  # pragma: no cover - a schema bug
        raise TypeError(f"unknown schema node {node!r}")


def _record(node: Record, value, where: str, dims: dict) -> None:
    fields = dict(node.fields)
    if not isinstance(value, dict):
        raise SpecError(where, f"expected an object with keys {', '.join(fields)}, found {describe(value)}")
    if node.by is not None and node.by in value:  # the discriminator first: it decides the extras
        _validate(fields[node.by], value[node.by], _path(where, node.by), dims)
        fields.update(node.extras.get(value[node.by], {}))
    for key in value:
        if key not in fields:
            raise SpecError(_path(where, key), f"unknown key '{key}'; allowed keys are {', '.join(fields)}")
    for key, child in fields.items():
        optional = isinstance(child, Optional)
        child = child.node if optional else child
        if key not in value:
            if not optional:
                raise SpecError(_path(where, key), "required key missing")
            continue
        _validate(child, value[key], _path(where, key), dims)


def validate_document(doc: dict, spec) -> None:
    """Check every field of ``doc`` against the schema for the document's own ``mode``,
    with shapes from ``spec`` (the parsed embedded spec).

    Raises
    ------
    SpecError
        The first field of the wrong type or shape, a missing required key or an
        unknown one (exit 2).
    """
    if not isinstance(doc, dict):
        raise SpecError("", f"expected a JSON object (a gains file), found {describe(doc)}")
    mode = doc.get("mode")
    modes = tuple(m.value for m in Mode)
    if not isinstance(mode, str) or mode not in modes:
        raise SpecError("mode", f"expected one of {', '.join(modes)}, found "
                                f"{describe(mode) if 'mode' in doc else 'no mode key'}")
    dims = _dims(spec)
    fmt = doc.get("format")
    if fmt == LEGACY_FORMAT and spec.design.uses_release2:
        raise SpecError("spec.design", f"a {LEGACY_FORMAT} document's spec uses one of "
                                       f"{', '.join(spec.design.RELEASE2_KEYS)}, which "
                                       f"{LEGACY_FORMAT} did not have; expected {FORMAT}")
    _record(document_schema(mode, dims["followers"], fmt, spec.design.gain_bound is not None), doc, "", dims)
