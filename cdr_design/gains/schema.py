"""The gains.json format as a JSON Schema (draft 2020-12), built from the format's own nodes
(:func:`cdr_design.gains.format.document_schema`) by the vocabulary's generator
(:func:`cdr_design.vocabulary.json_schema`), as ``docs/spec.schema.json`` is from the spec's
field table.  ``docs/gains.schema.json`` is :func:`schema_text`; regenerate it with::

    python -m cdr_design.gains.schema > docs/gains.schema.json

One variant per format and mode (``format`` and ``mode`` pin it, by ``if``/``then``).  What the schema cannot
say, the strict reader (:mod:`cdr_design.gains.reader`) checks: matrix shapes against the
embedded spec (Q is (n+s) x (n+s)), ``certificates.gain`` present exactly when the spec
sets ``design.gain_bound``, a cdr-gains/1 leader-follower document's ``error_dynamics``
present exactly up to the dense limit; the embedded ``spec`` is a spec document
(``docs/spec.schema.json``); and a count written ``3.0``, which JSON Schema's ``integer``
takes for the number 3 and the reader refuses (an integer is written without a fraction,
as cdr-design writes it; JSON Schema has no way to say so).  The schema never refuses a
document the reader accepts.
"""

from __future__ import annotations

import json
from typing import Any

from cdr_design.gains.format import KNOWN_FORMATS, document_schema
from cdr_design.spec import Mode
from cdr_design.vocabulary import Const, json_schema

__all__ = ["SCHEMA_ID", "gains_schema", "schema_text"]

SCHEMA_ID = "https://cdr-design.example/gains.schema.json"


def _variant(fmt: str, mode: Mode) -> dict[str, Any]:
    record = document_schema(mode, None, fmt, gain_bound=None)
    record.fields.update(format=Const(fmt), mode=Const(mode.value))
    out = json_schema(record)
    out["title"] = f"{fmt}, {mode.value}"
    return out


def gains_schema() -> dict[str, Any]:
    """The JSON Schema of a gains document, from :mod:`cdr_design.gains.format`: ``format``
    and ``mode`` first, then (``if``/``then``, so that an error is reported where it is) the
    variant they name."""
    pinned = [{"if": {"required": ["format", "mode"],
                      "properties": {"format": {"const": fmt}, "mode": {"const": mode.value}}},
               "then": _variant(fmt, mode)} for fmt in KNOWN_FORMATS for mode in Mode]
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": SCHEMA_ID,
        "title": "cdr-design gains file",
        "description": "gains.json as cdr-design writes it and cdr-verify reads it (README, 'The outputs'; "
                       "docs/gains-format.md). The embedded spec follows spec.schema.json.",
        "type": "object",
        "required": ["format", "mode"],
        "properties": {"format": {"enum": list(KNOWN_FORMATS)}, "mode": {"enum": [m.value for m in Mode]}},
        "allOf": pinned,
    }


def schema_text() -> str:
    """The exact text of ``docs/gains.schema.json``."""
    return json.dumps(gains_schema(), indent=2) + "\n"


if __name__ == "__main__":  # pragma: no cover
    import sys

    sys.stdout.write(schema_text())
