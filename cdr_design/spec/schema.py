"""The spec format as a JSON Schema (draft 2020-12), built from the field table only
(:mod:`cdr_design.spec.table`) by the vocabulary's generator (:func:`cdr_design.vocabulary.json_schema`).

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
from cdr_design.spec.table import FIELDS, GIVEN, Field
from cdr_design.vocabulary import json_schema, nullable

__all__ = ["SCHEMA_ID", "spec_schema", "schema_text"]

SCHEMA_ID = "https://cdr-design.example/spec.schema.json"
_NULL = {"type": "null"}


def _json(value: Any) -> Any:
    return value.value if isinstance(value, Enum) else value


def _property(f: Field) -> dict[str, Any]:
    body = json_schema(f.type, _section)
    if not f.required:
        body = nullable(body)  # the parser reads null as an absent optional key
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
