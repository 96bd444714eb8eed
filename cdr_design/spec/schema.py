"""The spec format as a JSON Schema (draft 2020-12), built from the field table only
(:mod:`cdr_design.spec.table`).

``docs/spec.schema.json`` is :func:`schema_text`; regenerate it with::

    python -m cdr_design.spec.schema > docs/spec.schema.json

The schema never refuses a spec the parser accepts; it refuses the structural errors
the parser refuses (an unknown key, a wrong JSON type, a missing required key, a word
that is not one of a choice's, a key outside its design mode, a bound of
:mod:`cdr_design.spec.fields`).  What it cannot say (a matrix's shape against
another's, rows of equal length, edges naming known agents, ...) only the parser checks.
"""

from __future__ import annotations

import json
from enum import Enum
from typing import Any

from cdr_design.spec.model import Mode
from cdr_design.spec.table import (FIELDS, GIVEN, Choice, Field, Integer, ListOf, Number, Row, Section, Text, Type,
                                   Union)

__all__ = ["SCHEMA_ID", "spec_schema", "schema_text"]

SCHEMA_ID = "https://cdr-design.example/spec.schema.json"
_NULL = {"type": "null"}


def _type(t: Type) -> dict[str, Any]:
    """The JSON Schema of one type of the table's vocabulary."""
    if isinstance(t, Number):
        out: dict[str, Any] = {"type": "number"}
        for key, value in (("minimum", t.minimum), ("exclusiveMinimum", t.exclusive_minimum),
                           ("maximum", t.maximum), ("exclusiveMaximum", t.exclusive_maximum)):
            if value is not None:
                out[key] = value
        return out
    if isinstance(t, Integer):
        out = {"type": "integer"}
        if t.minimum is not None:
            out["minimum"] = t.minimum
        if t.maximum is not None:
            out["maximum"] = t.maximum
        return out
    if isinstance(t, Text):
        out = {"type": "string"}
        if t.min_length:
            out["minLength"] = t.min_length
        if t.nonblank:
            out["pattern"] = "\\S"
        return out
    if isinstance(t, Choice):
        return {"enum": [o.value for o in t.enum]}
    if isinstance(t, ListOf):
        out = {"type": "array", "items": _type(t.item)}
        if t.min_items:
            out["minItems"] = t.min_items
        if t.unique:
            out["uniqueItems"] = True
        return out
    if isinstance(t, Row):
        return {"type": "array", "prefixItems": [_type(i) for i in t.items], "items": False,
                "minItems": t.min_items}
    if isinstance(t, Union):
        return {"anyOf": [_type(a) for a in t.alternatives]}
    if isinstance(t, Section):
        return _section(t.path)
    raise TypeError(f"not a type of the table: {t!r}")  # pragma: no cover


def _nullable(schema: dict[str, Any]) -> dict[str, Any]:
    """``schema`` or null (the parser reads null as an absent optional key)."""
    if isinstance(schema.get("type"), str) and "anyOf" not in schema:
        return {**schema, "type": [schema["type"], "null"]}
    if set(schema) == {"enum"}:
        return {"enum": [*schema["enum"], None]}
    if set(schema) == {"anyOf"}:
        return {"anyOf": [*schema["anyOf"], _NULL]}
    return {"anyOf": [schema, _NULL]}


def _json(value: Any) -> Any:
    return value.value if isinstance(value, Enum) else value


def _property(f: Field) -> dict[str, Any]:
    body = _type(f.type)
    if not f.required:
        body = _nullable(body)
    out: dict[str, Any] = {"description": f.description}
    if f.default is not None:
        out["default"] = _json(f.default)
    return {**out, **body}


def _given(key: str) -> dict[str, Any]:
    return {"required": [key], "properties": {key: {"not": _NULL}}}


def _mode_rules(path: str) -> list[dict[str, Any]]:
    """For each mode, the keys of ``path`` not allowed in it must be absent or null."""
    rules = []
    fields = [f for f in FIELDS if f.section == path]
    for mode in Mode:
        barred = [f.key for f in fields if f.modes is not None and mode not in f.modes]
        if barred:
            rules.append({"if": {"required": ["mode"], "properties": {"mode": {"const": mode.value}}},
                          "then": {"properties": {k: _NULL for k in barred}}})
    return rules


def _section(path: str) -> dict[str, Any]:
    fields = [f for f in FIELDS if f.section == path]
    out: dict[str, Any] = {"type": "object", "properties": {f.key: _property(f) for f in fields},
                           "additionalProperties": False}
    need = [f.key for f in fields if f.required]
    if need:
        out["required"] = need
    rules = [{"oneOf" if g.exactly_one else "anyOf": [_given(k) for k in g.keys], "$comment": g.description}
             for g in GIVEN if g.section == path]
    rules += _mode_rules(path)
    if rules:
        out["allOf"] = rules
    return out


def spec_schema() -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of a cdr-design spec, from :mod:`cdr_design.spec.table`."""
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": SCHEMA_ID,
        "title": "cdr-design spec",
        "description": "A consensus disturbance rejection problem for cdr-design (README, 'The spec'). "
                       "null means the same as leaving an optional key out.",
        **_section(""),
    }


def schema_text() -> str:
    """The exact text of ``docs/spec.schema.json``."""
    return json.dumps(spec_schema(), indent=2) + "\n"


if __name__ == "__main__":  # pragma: no cover
    import sys

    sys.stdout.write(schema_text())
