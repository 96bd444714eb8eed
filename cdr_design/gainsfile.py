"""Read and write ``gains.json``: UTF-8 JSON, written atomically.

A write goes to a temporary file in the target's folder and is renamed over the
target only when complete, so a failure never leaves a half-written file.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

from .errors import SpecError

__all__ = ["write_json_atomic", "read_gains"]


def write_json_atomic(path: str | os.PathLike, document: dict) -> Path:
    """Write ``document`` as JSON to ``path`` atomically; returns the path."""
    path = Path(path)
    text = json.dumps(document, indent=1, allow_nan=False, ensure_ascii=False) + "\n"
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise SpecError("-o", f"the output folder {str(folder)!r} does not exist")
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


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
    if fmt != "cdr-gains/1":
        raise SpecError(f"{path}: format", f"expected 'cdr-gains/1', found {fmt!r}")
    if not isinstance(doc.get("spec"), dict):
        raise SpecError(f"{path}: spec", "the gains file has no embedded spec (an object under 'spec')")
    return doc
