"""Read YAML safely, the way the spec format needs it.

Only PyYAML's *safe* machinery is used: :class:`SpecLoader` subclasses
``yaml.SafeLoader`` (when libyaml is installed the same rules run on
``yaml.CSafeLoader``, which is the same safe constructor on a C parser and about
four times faster on large graphs).  Compared with plain ``yaml.safe_load``:

* ``1e-3``, ``1E5``, ``-2e+3`` load as floats (YAML 1.1 wants a dot in a float);
  ints stay ints and booleans stay booleans;
* a mapping that repeats a key is refused, naming the dotted path of the key and
  the line;
* every failure -- unreadable file, not UTF-8, YAML syntax, empty document, a
  top level that is not a mapping -- is a :class:`~cdr_design.errors.SpecError`
  whose field is the source (the path) and whose message is one paragraph;
* YAML 1.1 booleans (``yes``, ``no``, ``on``, ``off``, ``true``, ``false``) load as
  booleans, and the spec parser refuses a boolean wherever a number belongs;
* a float written nonzero that reads as 0.0 or -0.0 (``1e-400``) is refused, naming its
  path (:func:`cdr_design.spec.fields.underflows`): past the loader its text is gone, and
  the float 0 would pass where the number written does not (an adjacency entry);
* mappings and lists nested more than :data:`MAX_DEPTH` deep are refused, naming the
  file and the limit, in flow or block style and on every path (the fast path's
  ``json.loads``, libyaml, the pure-Python composer), before anything can recurse.

The fast path (:func:`_fast_regions`).  PyYAML builds, resolves and constructs one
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
import os
import re
import secrets
from pathlib import Path

import numpy as np
import yaml

from cdr_design.errors import SpecError
from cdr_design.files import read_input_file
from cdr_design.spec.fields import may_underflow, underflow_error, underflows
from cdr_design.spec.table import required

__all__ = ["SpecLoader", "load_yaml", "load_yaml_file"]

#: What a spec's top level holds, as the messages say it: the table's required keys.
_TOP_KEYS = ", ".join(required(""))

# Floats that YAML 1.1 misses because they have an exponent but no dot.
_EXP_FLOAT = re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$")

_MERGE_TAG = "tag:yaml.org,2002:merge"
_FLOAT_TAG = "tag:yaml.org,2002:float"

#: Shortest region (characters) read by the fast path; shorter lists are cheap for PyYAML.
FAST_PATH_MIN_CHARS = 2048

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
_FAST_TAG = "tag:cdr-design,2026:fast-path"

#: Deepest nesting of collections (mappings and sequences, the top level's included) a
#: document may have: a spec nests 4 deep (system.A and its rows), a study a few more.
#: Checked on the composed nodes (a fast-path region counts its own brackets), before
#: anything recurses; libyaml stops at 1000 on its own and the pure-Python composer
#: recurses, and both are reported as this limit too.
MAX_DEPTH = 64


class _TooDeep(Exception):
    """Nesting beyond :data:`MAX_DEPTH`; ``where`` says where (a path, a line)."""

    def __init__(self, where: str):
        super().__init__(where)
        self.where = where

    @classmethod
    def at(cls, path: str, node: yaml.Node) -> "_TooDeep":
        shown = path if len(path) <= 60 else path[:60] + "..."
        return cls(f"at {shown}, line {node.start_mark.line + 1}")


def _too_deep(source: str, where: str) -> SpecError:
    at = f" ({where})" if where else ""
    return SpecError(source, f"YAML nested more than {MAX_DEPTH} deep{at}: more than the limit of {MAX_DEPTH} "
                             "mappings and lists inside one another (a spec nests about 4 deep)")


def _bracket_depth(region: str) -> int:
    """Deepest nesting of ``[`` in a fast-path region (brackets, numbers, commas, spaces)."""
    codes = np.frombuffer(region.encode("ascii"), dtype=np.uint8)
    steps = (codes == ord("[")).astype(np.int64) - (codes == ord("]"))
    return int(np.cumsum(steps).max()) if steps.size else 0


class _SpecRules:
    """The checks of a composed document shared by the pure-Python and the libyaml loader."""

    def check_duplicates(self, root: yaml.Node) -> None:
        """Refuse any mapping in the node tree under ``root`` that repeats a key, any
        float written nonzero that reads as 0.0 (``1e-400``, :func:`~cdr_design.spec.fields.underflows`:
        its text is seen here only), and nesting deeper than :data:`MAX_DEPTH`.

        Parameters
        ----------
        root : yaml.Node
            The composed document.

        Raises
        ------
        SpecError
            Field: the dotted path of the repeated key, or of the number.
        _TooDeep
            Where the nesting passes the limit (the caller names the file).
        """
        seen: set[int] = set()
        stack: list[tuple[yaml.Node, str, int]] = [(root, "", 1)]  # depth: collections around, self included
        while stack:
            node, path, depth = stack.pop()
            if id(node) in seen:  # aliases may share or even cycle
                continue
            seen.add(id(node))
            if isinstance(node, yaml.ScalarNode):
                if node.tag == _FAST_TAG and depth - 1 + node.depth > MAX_DEPTH:  # a region in place of a list
                    raise _TooDeep.at(path, node)
                if node.tag == _FLOAT_TAG and _may_underflow(node.value) and underflows(
                        node.value, self.construct_yaml_float(node)):  # type: ignore[attr-defined]
                    raise underflow_error(node.value, path)
                continue
            if depth > MAX_DEPTH:
                raise _TooDeep.at(path, node)
            if isinstance(node, yaml.SequenceNode):
                stack.extend((item, f"{path}[{i}]", depth + 1) for i, item in enumerate(node.value))
            elif isinstance(node, yaml.MappingNode):
                first_line: dict[object, int] = {}
                for key_node, value_node in node.value:
                    if isinstance(key_node, yaml.ScalarNode) and key_node.tag != _MERGE_TAG:
                        key = self.construct_object(key_node)  # type: ignore[attr-defined]
                        key_path = f"{path}.{key}" if path else str(key)
                        line = key_node.start_mark.line + 1
                        if key in first_line:  # scalar keys are always hashable
                            raise SpecError(
                                key_path,
                                f"duplicate key '{key}' (line {line}); it was first given on "
                                f"line {first_line[key]}: each key may appear only once in a "
                                "mapping",
                            )
                        first_line[key] = line
                        stack.append((value_node, key_path, depth + 1))
                    else:  # a merge key, or a collection as a key: its nesting counts too
                        stack.extend(((key_node, path, depth + 1), (value_node, path, depth + 1)))


def _may_underflow(text: str) -> bool:
    """Whether a YAML float's text may be too small for a float: only with a negative
    exponent, or 200 characters and more (0.000...1 with 323 zeros, underscores between)."""
    return "-" in text[1:] or len(text) >= 200


def _add_float_resolver(cls: type) -> None:
    cls.add_implicit_resolver("tag:yaml.org,2002:float", _EXP_FLOAT, list("-+0123456789."))


class SpecLoader(_SpecRules, yaml.SafeLoader):
    """``yaml.SafeLoader`` plus exponent-only floats and the duplicate-key check."""


def _construct_fast(loader: yaml.BaseLoader, node: yaml.Node) -> object:
    return node.value  # a region already read by json.loads (see _use_fast_regions)


def _add_rules(cls: type) -> None:
    _add_float_resolver(cls)
    cls.add_constructor(_FAST_TAG, _construct_fast)


_add_rules(SpecLoader)

if getattr(yaml, "__with_libyaml__", False):

    class _FastSpecLoader(_SpecRules, yaml.CSafeLoader):  # same safe constructor, C parser
        pass

    _add_rules(_FastSpecLoader)
    _LOADER: type = _FastSpecLoader
else:  # pragma: no cover - depends on how PyYAML was built
    _LOADER = SpecLoader


def _yaml_problem(exc: yaml.YAMLError, source: str) -> SpecError:
    """One-paragraph SpecError for a YAML syntax or construction error."""
    mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
    where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
    problem = getattr(exc, "problem", None)
    context = getattr(exc, "context", None)
    context_mark = getattr(exc, "context_mark", None)
    if problem:
        what = problem
        if context and context.startswith("while "):
            started = f" that started on line {context_mark.line + 1}" if context_mark else ""
            what = f"{problem} ({context.removeprefix('while ')}{started})"
        elif context:
            what = f"{context}, {problem}"
    else:
        what = " ".join(str(exc).split())
    what = " ".join(str(what).split())
    return SpecError(source, f"not valid YAML{where}: {what}")


def _block_value(items: list[str]) -> tuple[object, int] | None:
    """The list of the flow sequences ``items`` (one per ``- [...]`` line) and its depth, or
    None unless each item is exactly one JSON value: joined as one JSON list, every character
    of an item but its last is nested at least two deep and its last closes back to one."""
    joined = "[" + ",".join(items) + "]"
    deepest = _bracket_depth(joined)
    if _LONG_DIGITS.search(joined) or deepest > MAX_DEPTH:
        return None  # PyYAML's to read (past MAX_DEPTH, json.loads could recurse too far)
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


def _fast_regions(text: str, min_chars: int) -> tuple[str, dict[str, object]] | None:
    """``text`` with each long numeric flow sequence, and each long block sequence of them
    (``key:`` then ``- [...]`` lines), replaced by a marker word, and the marker -> the
    region read by ``json.loads`` and its depth; None when there is no such region."""
    stem = "cdrfast" + secrets.token_hex(6)
    if stem in text:  # pragma: no cover - 48 random bits
        return None
    spans: list[tuple[int, int, str, tuple[object, int]]] = []  # start, end, replacement, (value, depth)
    for match in _BLOCK.finditer(text):
        body = match.group("items")
        if len(body) < min_chars or len(match.group("ind")) < len(match.group("lead")):
            continue  # short, or items left of their key: not this key's value
        items = _ITEM.findall(body)
        value = _block_value(items)
        if value is None:
            continue
        start = match.start("gap")
        spans.append((start, match.end(), "\n" * text.count("\n", start, match.end()), value))
    taken = [(a, b) for a, b, _, _ in spans]
    for match in _REGION.finditer(text):
        region = match.group("region")
        if (len(region) < min_chars or _LONG_DIGITS.search(region)
                or any(a <= match.start() < b for a, b in taken) or _bracket_depth(region) > MAX_DEPTH):
            continue  # past MAX_DEPTH, PyYAML's to read: json.loads could recurse too far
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


def _use_fast_regions(root: yaml.Node, found: dict[str, object], stem: str) -> bool:
    """Swap each marker's scalar node for one carrying its region's value; False (and
    nothing swapped) unless every marker is a whole plain untagged scalar value, once."""
    places: list[tuple[list, int, str]] = []
    seen: set[int] = set()
    stack = [root]
    while stack:
        node = stack.pop()
        if id(node) in seen:
            continue
        seen.add(id(node))
        if isinstance(node, yaml.ScalarNode):
            if stem in node.value:
                return False  # a marker in a key, a string, a longer scalar
        elif isinstance(node, yaml.SequenceNode):
            for i, item in enumerate(node.value):
                if isinstance(item, yaml.ScalarNode) and item.value in found and not item.style:
                    if item.value.endswith("b"):
                        return False  # a block sequence is a key's value, never an item
                    places.append((node.value, i, item.value))
                else:
                    stack.append(item)
        elif isinstance(node, yaml.MappingNode):
            for k, (key, value) in enumerate(node.value):
                stack.append(key)
                if isinstance(value, yaml.ScalarNode) and value.value in found and not value.style:
                    if value.value.endswith("b") and node.flow_style:
                        return False  # "- [...]" lines inside {...}: PyYAML refuses them
                    places.append((node.value, k, value.value))
                else:
                    stack.append(value)
    markers = [m for _, _, m in places]
    if sorted(markers) != sorted(found):  # a marker lost (in a comment) or aliased twice
        return False
    for container, k, marker in places:
        old = container[k][1] if isinstance(container[k], tuple) else container[k]
        if old.tag != "tag:yaml.org,2002:str":  # an explicit tag: PyYAML's business
            return False
    for container, k, marker in places:
        if isinstance(container[k], tuple):
            key, old = container[k]
            container[k] = (key, _fast_node(found[marker], old))
        else:
            container[k] = _fast_node(found[marker], container[k])
    return True


def _fast_node(region: tuple[object, int], old: yaml.Node) -> yaml.ScalarNode:
    """The node of a fast-path region (its value, and its depth for the nesting check)."""
    node = yaml.ScalarNode(_FAST_TAG, region[0], old.start_mark, old.end_mark)
    node.depth = region[1]
    return node


class _FastMiss(Exception):
    """The fast path does not apply to this document: read it again without it."""


def _compose(text: str, source: str, fast_min: int | None, keys: str = _TOP_KEYS) -> object:
    """Compose, check and construct ``text``; through the fast path first when it applies."""
    fast = _fast_regions(text, fast_min) if fast_min is not None else None
    if fast is not None:
        try:
            return _compose_once(fast[0], source, fast[1], keys)
        except (_FastMiss, SpecError):
            pass  # say what the document as written says, not the marked one
    return _compose_once(text, source, None, keys)


def _compose_once(text: str, source: str, found: dict[str, object] | None, keys: str = _TOP_KEYS) -> object:
    loader = _LOADER(text)
    try:
        node = loader.get_single_node()
        if node is None:
            raise SpecError(source, f"the document is empty: expected a YAML mapping with keys {keys}")
        if found is not None and not _use_fast_regions(node, found, next(iter(found)).rsplit("x", 1)[0]):
            raise _FastMiss()
        loader.check_duplicates(node)
        return loader.construct_document(node)
    except _TooDeep as exc:
        raise _too_deep(source, exc.where) from None
    except RecursionError:  # the pure-Python composer, past a few hundred levels
        raise _too_deep(source, "") from None
    except yaml.YAMLError as exc:
        if found is not None:
            raise _FastMiss() from None
        mark = getattr(exc, "problem_mark", None)
        if "nesting depth" in str(getattr(exc, "problem", "")):  # libyaml's own limit (1000)
            raise _too_deep(source, f"at line {mark.line + 1}, column {mark.column + 1}" if mark else "") from None
        raise _yaml_problem(exc, source) from None
    except (ValueError, TypeError, OverflowError) as exc:
        if isinstance(exc, SpecError):
            raise
        if found is not None:
            raise _FastMiss() from None
        # e.g. a date-like scalar such as 2020-13-45 that the safe constructor rejects
        raise SpecError(source, f"not valid YAML: {' '.join(str(exc).split())}") from None
    finally:
        loader.dispose()


def load_yaml(text: str, source: str, *, fast_min: int | None = FAST_PATH_MIN_CHARS, keys: str = _TOP_KEYS) -> object:
    """Parse one YAML document whose top level must be a mapping.

    Parameters
    ----------
    text : str
        The YAML text.
    source : str
        Where the text came from (a path or ``"<string>"``), used in messages.

    Returns
    -------
    dict
        The document, made of dicts, lists, str, int, float, bool and None.

    Raises
    ------
    SpecError
        On a syntax error (with line and column), a repeated key, an empty
        document, or a top level that is not a mapping.

    ``fast_min``: the shortest numeric flow sequence read by ``json.loads`` (module
    docstring); None reads everything through PyYAML (the tests compare the two).
    ``keys`` is what the messages say the top level holds (a spec's by default).
    """
    data = _compose(text, source, fast_min, keys)
    if not isinstance(data, dict):
        kinds = {list: "a list", str: "a string", int: "a number", float: "a number",
                 bool: "a boolean"}
        found = kinds.get(type(data), f"a value of type {type(data).__name__}")
        if not isinstance(data, list):
            found += f" ({data!r:.40})"
        raise SpecError(
            source, f"expected a YAML mapping at the top level with keys {keys}, found {found}"
        )
    return data


def load_yaml_file(path: str | os.PathLike[str], *, what: str = "spec file", keys: str = _TOP_KEYS) -> object:
    """Read a UTF-8 YAML file and parse it with :func:`load_yaml`.

    Parameters
    ----------
    path : str or os.PathLike
        The file.

    Returns
    -------
    dict
        The document.

    Raises
    ------
    SpecError
        If :func:`cdr_design.files.read_input_file` refuses the file (missing, not
        a regular file -- a directory, FIFO or device --, larger than
        :data:`cdr_design.files.MAX_INPUT_BYTES`, unreadable), if it is not UTF-8,
        or if :func:`load_yaml` refuses its text.  The field is the path.
    """
    p = Path(path)
    raw = read_input_file(p, what)
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise SpecError(
            str(p), f"the {what} is not UTF-8 text (invalid byte at offset {exc.start})"
        ) from None
    return load_yaml(text, str(p), keys=keys)
