"""Read ``gains.json``: every failure is a SpecError (exit 2) naming the field."""

from __future__ import annotations

import json
import os
from pathlib import Path

from cdr_design.errors import SpecError
from cdr_design.gains.format import FORMAT

__all__ = ["read_gains"]


def read_gains(path: str | os.PathLike) -> dict:
    """Parse a gains file; SpecError (exit 2) when it is not readable JSON of the right format."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SpecError(str(path), "no such gains file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SpecError(str(path), f"cannot read the gains file ({exc})") from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise SpecError(str(path), f"not valid JSON: {exc.msg} at line {exc.lineno}, column {exc.colno}") from None
    if not isinstance(doc, dict):
        raise SpecError(str(path), f"expected a JSON object (a gains file), found {type(doc).__name__}")
    fmt = doc.get("format")
    if fmt != FORMAT:
        raise SpecError(f"{path}: format", f"expected {FORMAT!r}, found {fmt!r}")
    if not isinstance(doc.get("spec"), dict):
        raise SpecError(f"{path}: spec", "the gains file has no embedded spec (an object under 'spec')")
    return doc
