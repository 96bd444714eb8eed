"""The one vocabulary of field types, for the spec format and for gains.json, and its JSON Schema.

A format is data: each field is a node (:class:`Number`, :class:`Text`, :class:`Matrix`,
:class:`Record`, ...).  The spec's field table (:mod:`cdr_design.spec.table`) and the
gains format (:mod:`cdr_design.gains.format`) are written in it; the strict gains reader
(:mod:`cdr_design.gains.reader`) validates a document against its nodes, and
:func:`json_schema` turns any node into JSON Schema (draft 2020-12), from which
``docs/spec.schema.json`` and ``docs/gains.schema.json`` are generated.

What JSON Schema cannot say (a matrix's rows against the embedded spec's ``n``, rows of
equal length, names against the agents) is checked in code only; the schemas never
refuse what the readers accept.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum
from typing import Any, Callable

__all__ = ["Number", "Integer", "Boolean", "Text", "Choice", "ListOf", "Row", "Union", "Section", "Matrix",
           "Vector", "Mapping", "Json", "Optional", "Record", "Const", "json_schema", "nullable"]


@dataclass(frozen=True)
class Number:
    """A finite real number (int or float; never a boolean or a string), within the given
    bounds; ``null`` too when ``nullable``."""

    minimum: float | None = None
    maximum: float | None = None
    exclusive_minimum: float | None = None
    exclusive_maximum: float | None = None
    nullable: bool = False


@dataclass(frozen=True)
class Integer:
    """An integer (never a boolean) in [minimum, maximum] (None: unbounded)."""

    minimum: int | None = None
    maximum: int | None = None


@dataclass(frozen=True)
class Boolean:
    """``true`` or ``false``."""


@dataclass(frozen=True)
class Text:
    """A string, one of ``choices`` when given; ``min_length`` 1 refuses ''; ``nonblank``
    also refuses all-whitespace; ``null`` too when ``nullable``."""

    choices: tuple[str, ...] | None = None
    min_length: int = 0
    nonblank: bool = False
    nullable: bool = False


@dataclass(frozen=True)
class Const:
    """Exactly this string (a schema's variant: the ``mode`` of one kind of document)."""

    value: str


@dataclass(frozen=True)
class Choice:
    """One of an Enum's values, written as its string."""

    enum: type[Enum]


@dataclass(frozen=True)
class ListOf:
    """A list of ``item``: at least ``min_items`` long, of ``length`` items when given (an
    int, or a dimension's name that a reader resolves); ``unique``: no item twice."""

    item: Any
    length: str | int | None = None
    min_items: int = 0
    unique: bool = False


@dataclass(frozen=True)
class Row:
    """A short list whose k-th entry is of ``items[k]``; the first ``min_items`` are needed."""

    items: tuple[Any, ...]
    min_items: int


@dataclass(frozen=True)
class Union:
    """Any one of ``alternatives``."""

    alternatives: tuple[Any, ...]


@dataclass(frozen=True)
class Section:
    """A mapping whose keys are a field table's fields under ``path`` (and no others)."""

    path: str


@dataclass(frozen=True)
class Matrix:
    """A list of ``rows`` rows of ``cols`` finite numbers (ints, or dimension names such as
    ``n`` or ``n+s`` that a reader resolves from the embedded spec)."""

    rows: str | int
    cols: str | int


@dataclass(frozen=True)
class Vector:
    """A list of ``length`` finite numbers (an int or a dimension's name)."""

    length: str | int


@dataclass(frozen=True)
class Mapping:
    """An object with free string keys whose values all follow ``values``."""

    values: Any


@dataclass(frozen=True)
class Json:
    """Any JSON value (finite numbers only)."""


@dataclass(frozen=True)
class Optional:
    """A record key that may be absent (it may not be ``null`` unless its node says so)."""

    node: Any


@dataclass(frozen=True)
class Record:
    """An object with exactly these keys (those wrapped in :class:`Optional` may be absent).

    ``by`` names a discriminating key whose value adds the keys ``extras[value]``
    (``assumptions`` entries: Assumption 2 carries its eigenvalues)."""

    fields: dict = field(default_factory=dict)
    by: str | None = None
    extras: dict = field(default_factory=dict)


_NULL = {"type": "null"}


def nullable(schema: dict[str, Any]) -> dict[str, Any]:
    """``schema`` or null."""
    if isinstance(schema.get("type"), str) and "anyOf" not in schema:
        return {**schema, "type": [schema["type"], "null"]}
    if set(schema) == {"enum"}:
        return {"enum": [*schema["enum"], None]}
    if set(schema) == {"anyOf"}:
        return {"anyOf": [*schema["anyOf"], _NULL]}
    return {"anyOf": [schema, _NULL]}


def _size(dim) -> dict[str, Any]:
    return {"minItems": dim, "maxItems": dim} if isinstance(dim, int) else {}


def _record(node: Record, section) -> dict[str, Any]:
    def body(fields: dict) -> dict[str, Any]:
        props = {k: json_schema(v.node if isinstance(v, Optional) else v, section) for k, v in fields.items()}
        out: dict[str, Any] = {"type": "object", "properties": props, "additionalProperties": False}
        need = [k for k, v in fields.items() if not isinstance(v, Optional)]
        if need:
            out["required"] = need
        return out

    if node.by is None:
        return body(node.fields)
    choices = node.fields[node.by]
    variants = []
    for value in choices.choices:
        fields = {**node.fields, node.by: Const(value), **node.extras.get(value, {})}
        variants.append(body(fields))
    return {"oneOf": variants}


def json_schema(node: Any, section: Callable[[str], dict] | None = None) -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of one node; ``section(path)`` gives a :class:`Section`'s."""
    if isinstance(node, Number):
        out: dict[str, Any] = {"type": "number"}
        for key, value in (("minimum", node.minimum), ("exclusiveMinimum", node.exclusive_minimum),
                           ("maximum", node.maximum), ("exclusiveMaximum", node.exclusive_maximum)):
            if value is not None:
                out[key] = value
        return nullable(out) if node.nullable else out
    if isinstance(node, Integer):
        out = {"type": "integer"}
        if node.minimum is not None:
            out["minimum"] = node.minimum
        if node.maximum is not None:
            out["maximum"] = node.maximum
        return out
    if isinstance(node, Boolean):
        return {"type": "boolean"}
    if isinstance(node, Text):
        if node.choices is not None:
            out = {"enum": list(node.choices)}
        else:
            out = {"type": "string"}
            if node.min_length:
                out["minLength"] = node.min_length
            if node.nonblank:
                out["pattern"] = "\\S"
        return nullable(out) if node.nullable else out
    if isinstance(node, Const):
        return {"const": node.value}
    if isinstance(node, Choice):
        return {"enum": [o.value for o in node.enum]}
    if isinstance(node, ListOf):
        out = {"type": "array", "items": json_schema(node.item, section), **_size(node.length)}
        if node.min_items:
            out["minItems"] = node.min_items
        if node.unique:
            out["uniqueItems"] = True
        return out
    if isinstance(node, Row):
        return {"type": "array", "prefixItems": [json_schema(i, section) for i in node.items], "items": False,
                "minItems": node.min_items}
    if isinstance(node, Union):
        return {"anyOf": [json_schema(a, section) for a in node.alternatives]}
    if isinstance(node, Section):
        if section is None:
            raise TypeError(f"a Section ({node.path}) needs the table that defines it")
        return section(node.path)
    if isinstance(node, Matrix):
        row = {"type": "array", "items": {"type": "number"}, **_size(node.cols)}
        return {"type": "array", "items": row, **_size(node.rows)}
    if isinstance(node, Vector):
        return {"type": "array", "items": {"type": "number"}, **_size(node.length)}
    if isinstance(node, Mapping):
        return {"type": "object", "additionalProperties": json_schema(node.values, section)}
    if isinstance(node, Json):
        return {}
    if isinstance(node, Record):
        return _record(node, section)
    if isinstance(node, Optional):
        return json_schema(node.node, section)
    raise TypeError(f"not a node of the vocabulary: {node!r}")
