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

The fast path: a long flow sequence of numbers (``edges: [[1, 2], ...]``, a matrix row), or
a block sequence of them, is read by ``json.loads`` instead of one Python node per scalar
(:mod:`cdr_design.spec.yaml_regions`, which says why the two readings agree).
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import yaml

from cdr_design.errors import SpecError
from cdr_design.files import read_input_file
from cdr_design.spec.fields import underflow_error, underflows
from cdr_design.spec.yaml_regions import fast_regions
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

_FAST_TAG = "tag:cdr-design,2026:fast-path"

#: Deepest nesting of collections (mappings and sequences, the top level's included) a
#: document may have: a spec nests 4 deep (system.A and its rows), a study a few more.
#: Checked on the composed nodes (a fast-path region counts its own brackets), before
#: anything recurses; libyaml stops at 1000 on its own and the pure-Python composer
#: recurses, and both are reported as this limit too.
MAX_DEPTH = 64
#: Longest integer literal read: Python's int-digit limit (``sys.get_int_max_str_digits``);
#: a longer one is refused naming its field, not with Python's message about the limit.
_INT_DIGITS = 4300
_INT_TAG = "tag:yaml.org,2002:int"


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
                if node.tag == _INT_TAG and len(node.value) > _INT_DIGITS:
                    digits = sum(ch.isdigit() for ch in node.value)
                    raise SpecError(path or "", f"expected a number, found an integer of {digits:,} digits (Python "
                                                f"reads at most {_INT_DIGITS:,}; no field of the format takes one "
                                                "beyond the float range)")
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
    fast = fast_regions(text, fast_min, MAX_DEPTH) if fast_min is not None else None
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
