"""Write ``gains.json`` (and every other output): UTF-8 JSON, written atomically.

A write goes to a temporary file in the target's folder and is renamed over the
target only when complete, so a failure never leaves a half-written file.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

from cdr_design.errors import SpecError

__all__ = ["write_json_atomic", "write_bytes_atomic", "require_folder"]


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
