"""Read and write ``gains.json``: UTF-8 JSON, written atomically.

A write goes to a temporary file in the target's folder and is renamed over the
target only when complete, so a failure never leaves a half-written file.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

from cdr_design.errors import SpecError
from cdr_design.gains.format import FORMAT

__all__ = ["write_json_atomic", "write_bytes_atomic", "require_folder", "read_gains"]


def write_json_atomic(path: str | os.PathLike, document: dict) -> Path:
    """Write ``document`` as JSON to ``path`` atomically; returns the path."""
    text = json.dumps(document, indent=1, allow_nan=False, ensure_ascii=False) + "\n"
    require_folder(path, "-o")
    return write_bytes_atomic(path, lambda fh: fh.write(text.encode("utf-8")))


def require_folder(path: str | os.PathLike, option: str) -> None:
    """SpecError naming ``option`` unless the folder that would hold ``path`` exists."""
    folder = Path(path).parent if str(Path(path).parent) else Path(".")
    if not folder.is_dir():
        raise SpecError(option, f"the output folder {str(folder)!r} does not exist")


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_bytes_atomic(path: str | os.PathLike, write) -> Path:
    """Call ``write(fh)`` on a temporary binary file beside ``path``, then rename it into place."""
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
        os.chmod(tmp, 0o666 & ~_umask())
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
    if fmt != FORMAT:
        raise SpecError(f"{path}: format", f"expected {FORMAT!r}, found {fmt!r}")
    if not isinstance(doc.get("spec"), dict):
        raise SpecError(f"{path}: spec", "the gains file has no embedded spec (an object under 'spec')")
    return doc
