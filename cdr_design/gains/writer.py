"""Write ``gains.json`` (and every other output): UTF-8 JSON, written atomically.

The one home of writing, used by both CLIs.  A write goes to a temporary file
``.<name>.XXXXXXXX.tmp`` in the target's folder and is renamed over the target only
when complete, so a failure never leaves a half-written file.

The output-path rule (:func:`check_output_path`): the target must be a new path or
an existing *regular* file, in an existing folder.  A symbolic link, a directory, a
FIFO, a device (``/dev/full``) or a socket is refused (exit 2): the rename would
silently replace it with a regular file.  A user who means a link's target can name
the target.

Stale temporaries: a write killed between creating its temporary file and the
rename leaves ``.<name>.XXXXXXXX.tmp`` beside the target.  The next check of that
target removes every *regular* file matching exactly that pattern (our prefix, the
eight characters ``tempfile`` draws, our suffix) that was last modified more than
:data:`STALE_TEMP_SECONDS` ago, and says so on stderr; a younger one may belong to a
write still in progress, so it is only reported.  Nothing else is touched.
"""

from __future__ import annotations

import json
import os
import re
import stat
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from cdr_design.errors import OutputError
from cdr_design.files import file_kind

__all__ = ["json_text", "write_json_atomic", "write_bytes_atomic", "check_output_path",
           "stale_temporaries", "STALE_TEMP_SECONDS"]

#: A temporary file of ours older than this (seconds since its last write) belongs to a
#: write that was killed: a live write touches its temporary file continuously.
STALE_TEMP_SECONDS = 60.0

_TEMP_SUFFIX = ".tmp"

#: Young temporaries already reported by this process (each is said once, though the
#: path is checked before the work and again at the write).
_REPORTED: set[Path] = set()


def _temp_prefix(path: Path) -> str:
    return f".{path.name}."


def _folder(path: Path) -> Path:
    return path.parent if str(path.parent) else Path(".")


def _say(text: str) -> None:
    print(text, file=sys.stderr)


def _scalars(kinds: set) -> bool:
    return not any(issubclass(k, (dict, list)) for k in kinds)


def _flat(value) -> bool:
    """A list of numbers, strings, booleans or nulls, or of such lists (a matrix, an edge list).
    Judged on the set of each list's types (10^5 entries: no Python step per entry)."""
    kinds = set(map(type, value))
    if _scalars(kinds):
        return True
    if any(issubclass(k, dict) for k in kinds):
        return False
    return all(_scalars(set(map(type, v))) for v in value if isinstance(v, list))


def json_text(value, depth: int = 0) -> str:
    """``value`` as JSON: objects one key per line, flat lists (vectors, matrices, edge lists)
    on one line each.  Those lists go through json's C encoder; ``indent=`` would send the
    whole document through the pure-Python one, which at 10^5 edges takes seconds."""
    pad = " " * (depth + 1)
    if isinstance(value, dict):
        if not value:
            return "{}"
        items = [f"{pad}{json.dumps(str(k), ensure_ascii=False)}: {json_text(v, depth + 1)}" for k, v in value.items()]
        return "{\n" + ",\n".join(items) + "\n" + " " * depth + "}"
    if isinstance(value, list) and value and not _flat(value):
        return "[\n" + ",\n".join(pad + json_text(v, depth + 1) for v in value) + "\n" + " " * depth + "]"
    return json.dumps(value, allow_nan=False, ensure_ascii=False)


def write_json_atomic(path: str | os.PathLike, document: dict, option: str = "-o") -> Path:
    """Write ``document`` as JSON to ``path`` atomically; returns the path.

    Raises
    ------
    OutputError
        Field ``option``: see :func:`check_output_path`, or the write failed.
    """
    text = json_text(document) + "\n"
    data = text.encode("utf-8")
    return write_bytes_atomic(path, lambda fh: fh.write(data), option)


def stale_temporaries(path: str | os.PathLike) -> list[Path]:
    """Our temporary files beside ``path`` (``.<name>.XXXXXXXX.tmp``, regular files only)."""
    path = Path(path)
    pattern = re.compile(re.escape(_temp_prefix(path)) + r"[A-Za-z0-9_]{8}" + re.escape(_TEMP_SUFFIX))
    found = []
    try:
        entries = list(os.scandir(_folder(path)))
    except OSError:
        return []
    for entry in entries:
        if pattern.fullmatch(entry.name) and entry.is_file(follow_symlinks=False):
            found.append(Path(entry.path))
    return sorted(found)


def check_output_path(path: str | os.PathLike, option: str,
                      say: Callable[[str], None] = _say) -> Path:
    """Refuse an output path that must not be written; clean up our stale temporaries.

    Parameters
    ----------
    path : path-like
        The target.
    option : str
        The option that named it (``"-o"``, ``"--save"``), the error's field.
    say : callable
        Where the notes on temporaries go (default: stderr).

    Returns
    -------
    Path

    Raises
    ------
    OutputError
        The folder does not exist, or the target exists and is not a regular file
        (a symbolic link, directory, FIFO, device or socket).
    """
    path = Path(path)
    folder = _folder(path)
    if not folder.is_dir():
        raise OutputError(option, f"the output folder {str(folder)!r} does not exist")
    try:
        info = os.lstat(path)
    except FileNotFoundError:
        info = None
    except OSError as exc:
        raise OutputError(option, f"cannot use {str(path)!r} as output: {exc.strerror or exc}") from None
    if info is not None and stat.S_ISLNK(info.st_mode):
        target = os.readlink(path)
        raise OutputError(option, f"{str(path)!r} is a symbolic link (to {target!r}); writing would "
                                  "replace the link by a regular file. Name the link's target "
                                  f"itself, or another path")
    if info is not None and not stat.S_ISREG(info.st_mode):
        raise OutputError(option, f"{str(path)!r} is {file_kind(info.st_mode)}; expected a regular "
                                  "file or a new path")
    now = time.time()
    for tmp in stale_temporaries(path):
        try:
            age = now - tmp.lstat().st_mtime
            if age > STALE_TEMP_SECONDS:
                tmp.unlink()
                say(f"note: removed {tmp}, a temporary file left by an interrupted write of {path}")
            elif tmp not in _REPORTED:
                _REPORTED.add(tmp)
                when = f"{age:.0f} s old" if age >= 0 else "dated in the future"
                say(f"note: {tmp} exists, a temporary file of a write of {path} that may still be "
                    f"in progress ({when}); left alone")
        except OSError:
            continue
    return path


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_bytes_atomic(path: str | os.PathLike, write, option: str | None = None) -> Path:
    """Call ``write(fh)`` on a temporary binary file beside ``path``, then rename it into place.

    Parameters
    ----------
    path : path-like
    write : callable
        Writes the content to the binary file object it is given.
    option : str or None
        The option that named ``path``, the field of errors (default: the path).

    Raises
    ------
    OutputError
        :func:`check_output_path` refuses the path, or the write or the rename
        failed (a full disk, no permission); no temporary file is left.
    """
    path = Path(path)
    field = option if option is not None else str(path)
    check_output_path(path, field)
    try:
        fd, tmp = tempfile.mkstemp(prefix=_temp_prefix(path), suffix=_TEMP_SUFFIX, dir=_folder(path))
    except OSError as exc:
        raise OutputError(field, f"cannot write {str(path)!r}: {exc.strerror or exc}") from None
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
        os.chmod(tmp, 0o666 & ~_umask())
        check_output_path(path, field, say=lambda _text: None)  # still not a link, FIFO, ...
        os.replace(tmp, path)
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        raise OutputError(field, f"cannot write {str(path)!r}: {exc.strerror or exc}") from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path
