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
  booleans, and the spec parser refuses a boolean wherever a number belongs.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import yaml

from cdr_design.errors import SpecError
from cdr_design.files import read_input_file

__all__ = ["SpecLoader", "load_yaml", "load_yaml_file"]

_TOP_KEYS = "name, system, graph, design"

# Floats that YAML 1.1 misses because they have an exponent but no dot.
_EXP_FLOAT = re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$")

_MERGE_TAG = "tag:yaml.org,2002:merge"


class _SpecRules:
    """Duplicate-key check shared by the pure-Python and the libyaml loader."""

    def check_duplicates(self, root: yaml.Node) -> None:
        """Refuse any mapping in the node tree under ``root`` that repeats a key.

        Parameters
        ----------
        root : yaml.Node
            The composed document.

        Raises
        ------
        SpecError
            Field: the dotted path of the repeated key.
        """
        seen: set[int] = set()
        stack: list[tuple[yaml.Node, str]] = [(root, "")]
        while stack:
            node, path = stack.pop()
            if id(node) in seen:  # aliases may share or even cycle
                continue
            seen.add(id(node))
            if isinstance(node, yaml.SequenceNode):
                stack.extend((item, f"{path}[{i}]") for i, item in enumerate(node.value))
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
                        stack.append((value_node, key_path))
                    else:
                        stack.append((value_node, path))


def _add_float_resolver(cls: type) -> None:
    cls.add_implicit_resolver("tag:yaml.org,2002:float", _EXP_FLOAT, list("-+0123456789."))


class SpecLoader(_SpecRules, yaml.SafeLoader):
    """``yaml.SafeLoader`` plus exponent-only floats and the duplicate-key check."""


_add_float_resolver(SpecLoader)

if getattr(yaml, "__with_libyaml__", False):

    class _FastSpecLoader(_SpecRules, yaml.CSafeLoader):  # same safe constructor, C parser
        pass

    _add_float_resolver(_FastSpecLoader)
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


def load_yaml(text: str, source: str) -> object:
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
    """
    loader = _LOADER(text)
    try:
        node = loader.get_single_node()
        if node is None:
            raise SpecError(source, f"the document is empty: expected a YAML mapping with keys "
                                    f"{_TOP_KEYS}")
        loader.check_duplicates(node)
        data = loader.construct_document(node)
    except yaml.YAMLError as exc:
        raise _yaml_problem(exc, source) from None
    except (ValueError, TypeError, OverflowError) as exc:
        if isinstance(exc, SpecError):
            raise
        # e.g. a date-like scalar such as 2020-13-45 that the safe constructor rejects
        raise SpecError(source, f"not valid YAML: {' '.join(str(exc).split())}") from None
    finally:
        loader.dispose()
    if not isinstance(data, dict):
        kinds = {list: "a list", str: "a string", int: "a number", float: "a number",
                 bool: "a boolean"}
        found = kinds.get(type(data), f"a value of type {type(data).__name__}")
        if not isinstance(data, list):
            found += f" ({data!r:.40})"
        raise SpecError(
            source, f"expected a YAML mapping at the top level with keys {_TOP_KEYS}, found {found}"
        )
    return data


def load_yaml_file(path: str | os.PathLike[str]) -> object:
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
    raw = read_input_file(p, "spec file")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise SpecError(
            str(p), f"the spec file is not UTF-8 text (invalid byte at offset {exc.start})"
        ) from None
    return load_yaml(text, str(p))
