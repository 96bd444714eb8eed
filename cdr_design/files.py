"""Reading input files safely: only regular files, and only up to a size limit.

A spec path of ``/dev/zero`` would otherwise be read until memory runs out, and a
FIFO would block forever; both are refused before any byte is read.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from cdr_design.errors import SpecError

__all__ = ["MAX_INPUT_BYTES", "read_input_file"]

#: Largest input file read (spec or gains document).  A 100,000-agent formation spec
#: is about 4 MB of YAML and its gains document about 12 MB; 256 MiB leaves room for
#: ten times that.
MAX_INPUT_BYTES = 256 * 1024 * 1024


def read_input_file(path: str | os.PathLike, what: str, limit: int = MAX_INPUT_BYTES) -> bytes:
    """The bytes of a regular file of at most ``limit`` bytes.

    Parameters
    ----------
    path : path-like
    what : str
        What the file is, for messages ("spec file", "gains file").
    limit : int

    Raises
    ------
    SpecError
        Missing, a directory, not a regular file (a device, FIFO or socket),
        larger than ``limit``, or unreadable; the field is the path.
    """
    p = Path(path)
    try:
        info = os.stat(p)  # follows symlinks: a link to a regular file is read
    except FileNotFoundError:
        raise SpecError(str(p), f"{what} not found") from None
    except OSError as exc:
        raise SpecError(str(p), f"cannot read the {what}: {exc.strerror or exc}") from None
    if stat.S_ISDIR(info.st_mode):
        raise SpecError(str(p), f"the {what} is a directory, expected a regular file")
    if not stat.S_ISREG(info.st_mode):
        kind = ("a FIFO" if stat.S_ISFIFO(info.st_mode) else "a character device"
                if stat.S_ISCHR(info.st_mode) else "a block device" if stat.S_ISBLK(info.st_mode)
                else "a socket" if stat.S_ISSOCK(info.st_mode) else "not a regular file")
        raise SpecError(str(p), f"the {what} is {kind}; expected a regular file")
    if info.st_size > limit:
        raise SpecError(str(p), f"the {what} has {info.st_size:,} bytes, more than the limit of "
                                f"{limit:,} bytes")
    try:
        with open(p, "rb") as fh:
            data = fh.read(limit + 1)
    except OSError as exc:
        raise SpecError(str(p), f"cannot read the {what}: {exc.strerror or exc}") from None
    if len(data) > limit:  # grew while we read it
        raise SpecError(str(p), f"the {what} has more than the limit of {limit:,} bytes")
    return data
