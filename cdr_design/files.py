"""Reading input files safely: only regular files, and only up to a size limit.

A spec path of ``/dev/zero`` would otherwise be read until memory runs out, and a
FIFO would block forever; both are refused before any byte is read.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from cdr_design.errors import SpecError

__all__ = ["MAX_INPUT_BYTES", "read_input_file", "file_kind"]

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
        larger than ``limit``, or unreadable; the field is the path.  Nothing is
        read from a file that is not regular, and a FIFO is never waited on.
    """
    p = Path(path)
    where = str(p)
    try:
        # O_NONBLOCK: opening a FIFO must not wait for a writer; the kind of file is
        # judged from the open descriptor, so it cannot change between check and read.
        fd = os.open(p, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        raise SpecError(where, f"{what} not found") from None
    except IsADirectoryError:
        raise SpecError(where, f"the {what} is a directory; expected a regular file") from None
    except OSError as exc:
        raise SpecError(where, f"cannot read the {what}: {exc.strerror or exc}") from None
    info = os.fstat(fd)
    if not stat.S_ISREG(info.st_mode):
        os.close(fd)
        raise SpecError(where, f"the {what} is {file_kind(info.st_mode)}; expected a regular file")
    with os.fdopen(fd, "rb") as fh:
        if info.st_size > limit:
            raise SpecError(where, f"the {what} has {info.st_size:,} bytes, more than the limit of "
                                   f"{limit:,} bytes")
        try:
            data = fh.read(limit + 1)
        except OSError as exc:
            raise SpecError(where, f"cannot read the {what}: {exc.strerror or exc}") from None
    if len(data) > limit:  # grew while we read it
        raise SpecError(where, f"the {what} has more than the limit of {limit:,} bytes")
    return data


def file_kind(mode: int) -> str:
    """What a file of this ``st_mode`` is, for messages ("a FIFO", "a directory", ...)."""
    for test, kind in ((stat.S_ISREG, "a regular file"), (stat.S_ISDIR, "a directory"),
                       (stat.S_ISFIFO, "a FIFO"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"),
                       (stat.S_ISLNK, "a symbolic link")):
        if test(mode):
            return kind
    return "not a regular file"
