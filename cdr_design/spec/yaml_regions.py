"""The YAML reader's fast path: long numeric flow sequences read by ``json.loads``.

The fast path (:func:`fast_regions`).  PyYAML builds, resolves and constructs one
Python node per scalar: 600,000 of them (a 200,000-edge flow list) take seconds
even on the C parser.  A long flow sequence of numbers on one line -- ``edges:
[[1, 2], [1, 3], ...]``, a matrix row -- is read instead by ``json.loads``, which
gives exactly what the YAML reader would, for this reason: the region must be made
only of ``[ ] ,`` spaces and JSON numbers (it must parse as JSON), and every JSON
number means the same in YAML here: ``-?(0|[1-9][0-9]*)`` is a YAML 1.1 int, one with
a fraction is a YAML 1.1 float, one with an exponent is a float by this module's
resolver, and ``float(text)`` is what both constructors return (``1e400`` is inf in
both, refused later by the spec parser).  Forms where the two differ (``+1``, ``01``,
``0x1f``, ``1_000``, ``.5``, ``1.``, a trailing comma, tabs, a long integer) are not
JSON, so their region is left to PyYAML.  That the region really is a flow sequence
node where it stands (not text inside a quoted or block scalar, a comment or a key)
is left to PyYAML too: the region is replaced by a marker word, the document is
composed, and the fast result is used only if each marker came back as a whole
plain, untagged scalar value; anything else (a marker inside a string, a marker
lost in a comment, a marker as a key) and the document is read again without the
fast path.  Line numbers do not move: a region never spans lines and nothing but
spaces or a comment may follow it on its line.

The same holds for a block sequence of such lists, the whole value of a simple key
(``edges:`` then ``- [1, 2]`` lines, as ``yaml.safe_dump`` writes a list of pairs):
the lines are read as one JSON list, each ``[...]`` checked to be exactly one value
(:func:`_block_value`), and replaced by the marker and as many blank lines; the
marker must then be a value in a block mapping (a ``- [...]`` line inside ``{...}``
is PyYAML's to refuse).
"""

from __future__ import annotations

import json
import re
import secrets

import numpy as np

from cdr_design.spec.fields import may_underflow, underflows

__all__ = ["fast_regions"]

# A candidate region: a flow sequence after "key: " or "- " at the start of a line,
# made only of brackets, commas, spaces and the characters of JSON numbers, then spaces
# and the end of the line (or a comment).  json.loads decides whether it is one
# well-formed value.  Anchored to the line's start, so that each line is tried once
# (a free start after any ": " would make a hostile line cost its length squared).
_REGION = re.compile(r"^(?:[ ]*[A-Za-z_][A-Za-z0-9_]*: |[ ]*- )(?P<region>\[[-+0-9eE.,\[\] ]*\])"
                     r"(?= *(?:\r?\n|$| #))", re.MULTILINE)
# A block sequence of such flow sequences, the whole value of a simple key: "key:" alone
# on its line, then lines "- [...]" all at one indentation (not left of the key), up to a
# line that is not one of them.  Only the gap after the colon and the items are replaced,
# by " marker" and as many newlines, so that every later line keeps its number.
_BLOCK = re.compile(r"^(?P<lead>[ ]*)[A-Za-z_][A-Za-z0-9_]*:(?P<gap>[ ]*\n)"
                    r"(?P<items>(?P<ind>[ ]*)- \[[-+0-9eE.,\[\] ]*\][ ]*\n"
                    r"(?:(?P=ind)- \[[-+0-9eE.,\[\] ]*\][ ]*\n)*)", re.MULTILINE)
_ITEM = re.compile(r"^[ ]*- (\[[-+0-9eE.,\[\] ]*\])[ ]*$", re.MULTILINE)
# JSON would read any length of digits; the YAML reader's int() refuses above 4300.
_LONG_DIGITS = re.compile(r"[0-9]{31}")
# A number with a negative exponent, in a region (which has no long runs of digits): the
# only form of a literal there that may underflow (spec.fields.underflows).
_SMALL_LITERAL = re.compile(r"-?[0-9.]+[eE]-[0-9]+")

def _bracket_depth(region: str) -> int:
    """Deepest nesting of ``[`` in a fast-path region (brackets, numbers, commas, spaces)."""
    codes = np.frombuffer(region.encode("ascii"), dtype=np.uint8)
    steps = (codes == ord("[")).astype(np.int64) - (codes == ord("]"))
    return int(np.cumsum(steps).max()) if steps.size else 0


def _block_value(items: list[str], max_depth: int) -> tuple[object, int] | None:
    """The list of the flow sequences ``items`` (one per ``- [...]`` line) and its depth, or
    None unless each item is exactly one JSON value: joined as one JSON list, every character
    of an item but its last is nested at least two deep and its last closes back to one."""
    joined = "[" + ",".join(items) + "]"
    deepest = _bracket_depth(joined)
    if _LONG_DIGITS.search(joined) or deepest > max_depth:
        return None  # PyYAML's to read (past max_depth, json.loads could recurse too far)
    try:
        value = json.loads(joined)
    except ValueError:
        return None
    if _underflow_in(joined):
        return None  # PyYAML's to read, and the loader's check to refuse
    codes = np.frombuffer(joined.encode("ascii"), dtype=np.uint8)
    depth = np.cumsum((codes == ord("[")).astype(np.int64) - (codes == ord("]")))
    lengths = np.fromiter(map(len, items), dtype=np.int64, count=len(items))
    ends = np.cumsum(lengths + 1) - 1  # the index in joined of each item's last character
    starts = ends - lengths + 1
    inside = np.zeros(codes.size + 1, dtype=np.int64)
    np.add.at(inside, starts, 1)
    np.add.at(inside, ends, -1)
    inside = np.cumsum(inside)[:-1].astype(bool)  # an item's characters but its last
    if not (np.all(depth[inside] >= 2) and np.all(depth[ends] == 1)):
        return None
    return value, deepest


def _underflow_in(region: str) -> bool:
    """Whether the JSON text ``region`` (no long runs of digits) writes a number that
    underflows (``1e-400``): the fast path would read it as 0.0 and lose its text."""
    return may_underflow(region) and any(
        underflows(m, float(m)) for m in _SMALL_LITERAL.findall(region))


def fast_regions(text: str, min_chars: int, max_depth: int) -> tuple[str, dict[str, object]] | None:
    """``text`` with each long numeric flow sequence, and each long block sequence of them
    (``key:`` then ``- [...]`` lines), replaced by a marker word, and the marker -> the
    region read by ``json.loads`` and its depth; None when there is no such region.  A region
    nested deeper than ``max_depth`` is PyYAML's to read (``json.loads`` could recurse too far)."""
    stem = "cdrfast" + secrets.token_hex(6)
    if stem in text:  # pragma: no cover - 48 random bits
        return None
    spans: list[tuple[int, int, str, tuple[object, int]]] = []  # start, end, replacement, (value, depth)
    for match in _BLOCK.finditer(text):
        body = match.group("items")
        if len(body) < min_chars or len(match.group("ind")) < len(match.group("lead")):
            continue  # short, or items left of their key: not this key's value
        items = _ITEM.findall(body)
        value = _block_value(items, max_depth)
        if value is None:
            continue
        start = match.start("gap")
        spans.append((start, match.end(), "\n" * text.count("\n", start, match.end()), value))
    taken = [(a, b) for a, b, _, _ in spans]
    for match in _REGION.finditer(text):
        region = match.group("region")
        if (len(region) < min_chars or _LONG_DIGITS.search(region)
                or any(a <= match.start() < b for a, b in taken) or _bracket_depth(region) > max_depth):
            continue  # past max_depth, PyYAML's to read: json.loads could recurse too far
        try:
            value = json.loads(region)
        except ValueError:
            continue
        if _underflow_in(region):
            continue  # PyYAML's to read, and the loader's check to refuse
        spans.append((match.start("region"), match.end("region"), "", (value, _bracket_depth(region))))
    if not spans:
        return None
    parts, found, last = [], {}, 0
    for start, end, newlines, value in sorted(spans, key=lambda span: span[0]):
        marker = f"{stem}x{len(found)}{'b' if newlines else 'f'}"  # b: a block sequence
        found[marker] = value
        parts += [text[last:start], (" " if newlines else "") + marker + newlines]
        last = end
    parts.append(text[last:])
    return "".join(parts), found
