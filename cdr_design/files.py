"""Every byte in and out: input files read safely, outputs written atomically.

The one room for files; every command and the Python API read and write through it.

Reading (:func:`read_input_file`): only regular files, and only up to a size limit.  A
spec path of ``/dev/zero`` would otherwise be read until memory runs out, and a FIFO
would block forever; both are refused before any byte is read.

Writing (:func:`write_bytes_atomic`, :func:`write_text_atomic`, :func:`write_json_atomic`):
a write goes to a temporary file ``.<name>.XXXXXXXX.tmp`` in the target's folder and is
renamed over the target only when complete, so a failure never leaves a half-written
file.  The output-path rule (:func:`check_output_path`): the target must be a new path
or an existing *regular* file, in an existing folder, and never one of the run's inputs
(the same file under any spelling: another path, a hard link, a symbolic link to it).
A symbolic link, a directory, a FIFO, a device (``/dev/full``) or a socket is refused
(exit 2): the rename would silently replace it with a regular file.

Stale temporaries: a write killed between creating its temporary file and the rename
leaves ``.<name>.XXXXXXXX.tmp`` beside the target.  The next check of that target
removes every *regular* file matching exactly that pattern (our prefix, the eight
characters ``tempfile`` draws, our suffix) that was last modified more than
:data:`STALE_TEMP_SECONDS` ago, and says so (on a command's stderr, :func:`notes_to`; a
library call prints nothing); a younger one may belong to a write still in progress, so it
is only reported.  Nothing else is touched.

A set of outputs (cdr-verify's figures and trajectories) is written as a whole or not at
all by :class:`OutputSet`; :func:`recording` tells a command which files a run has
written, so that an interrupted run can say what it leaves.
"""

from __future__ import annotations

import json
import os
import re
import stat
import tempfile
import time
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path

from cdr_design.errors import OutputError, SpecError

__all__ = ["MAX_INPUT_BYTES", "STALE_TEMP_SECONDS", "read_input_file", "file_kind", "check_output_path",
           "same_file", "stale_temporaries", "write_bytes_atomic", "write_text_atomic", "write_json_atomic",
           "json_text", "OutputSet", "recording", "notes_to", "append_durably", "cut_torn_line", "exclusive_lock",
           "read_system_text"]

#: Largest input file read (spec or gains document).  A 100,000-agent formation spec
#: is about 4 MB of YAML and its gains document about 12 MB; 256 MiB leaves room for
#: ten times that.
MAX_INPUT_BYTES = 256 * 1024 * 1024

#: A temporary file of ours older than this (seconds since its last write) belongs to a
#: write that was killed: a live write touches its temporary file continuously.
STALE_TEMP_SECONDS = 60.0

_TEMP_SUFFIX = ".tmp"

#: Young temporaries already reported by this process (each is said once, though the
#: path is checked before the work and again at the write).
_REPORTED: set[Path] = set()

#: The lists of :func:`recording` blocks now open; every completed write is added to each.
_RECORDERS: list[list[Path]] = []


# ---------------------------------------------------------------------- reading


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


# ----------------------------------------------------------------- output paths


def _temp_prefix(path: Path) -> str:
    return f".{path.name}."


def _folder(path: Path) -> Path:
    return path.parent if str(path.parent) else Path(".")


#: Where the notes on temporaries go: nowhere unless a command says so (:func:`notes_to`); a
#: library call never prints.
_NOTES: list[Callable[[str], None]] = []


def _say(text: str) -> None:
    for sink in _NOTES[-1:]:
        sink(text)


@contextmanager
def notes_to(sink: Callable[[str], None]) -> Iterator[None]:
    """Within the block, the notes of :func:`check_output_path` (a stale temporary removed, a
    young one left alone) go to ``sink``: a console command's stderr.  Outside, they go nowhere."""
    _NOTES.append(sink)
    try:
        yield
    finally:
        _NOTES.remove(sink)


def same_file(a: str | os.PathLike, b: str | os.PathLike) -> bool:
    """Whether two paths name one existing file (any spelling, a hard link, a symbolic
    link to it): the same device and inode.  False when either does not exist."""
    try:
        return os.path.samefile(a, b)
    except (OSError, ValueError):
        return False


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


def check_output_path(path: str | os.PathLike, option: str, say: Callable[[str], None] = _say, *,
                      inputs: Iterable[tuple[str, str | os.PathLike]] = ()) -> Path:
    """Refuse an output path that must not be written; clean up our stale temporaries.

    Parameters
    ----------
    path : path-like
        The target.
    option : str
        The option that named it (``"-o"``, ``"--save"``), the error's field.
    say : callable
        Where the notes on temporaries go (default: the sink of :func:`notes_to`, else nowhere).
    inputs : iterable of (str, path-like)
        The run's inputs, each with the name it was given by (``"spec"``, ``"--spec"``):
        the output may not be any of them.

    Returns
    -------
    Path

    Raises
    ------
    OutputError
        The folder does not exist; the target exists and is not a regular file (a
        symbolic link, directory, FIFO, device or socket); or it is one of ``inputs``.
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
    for name, source in inputs:
        if source is not None and same_file(path, source):
            raise OutputError(option, f"{str(path)!r} is the input {name} ({str(source)!r}); writing "
                                      "would replace it. Name another output path")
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


# ---------------------------------------------------------------------- writing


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
    for written in _RECORDERS:
        written.append(path)
    return path


def write_text_atomic(path: str | os.PathLike, text: str, option: str | None = None) -> Path:
    """:func:`write_bytes_atomic` of ``text`` as UTF-8."""
    data = text.encode("utf-8")
    return write_bytes_atomic(path, lambda fh: fh.write(data), option)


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
    """Write ``document`` as :func:`json_text` (and a final newline) to ``path`` atomically.

    Raises
    ------
    OutputError
        Field ``option``: see :func:`check_output_path`, or the write failed.
    """
    return write_text_atomic(path, json_text(document) + "\n", option)


# ------------------------------------------------------------ a growing table


def append_durably(path: str | os.PathLike, data: bytes) -> None:
    """Append ``data`` to an existing regular file with one ``write`` (a short write is
    finished), then ``fsync``: a process killed at any moment leaves whole lines or none
    (cdr-sweep's ``points.csv``).

    Raises
    ------
    OSError
        The file cannot be opened or written (the caller names its option).
    """
    fd = os.open(path, os.O_WRONLY | os.O_APPEND | getattr(os, "O_CLOEXEC", 0))
    try:
        view = memoryview(data)
        while view:  # a regular file takes it in one write
            view = view[os.write(fd, view):]
        os.fsync(fd)
    finally:
        os.close(fd)
    for written in _RECORDERS:
        if Path(path) not in written:
            written.append(Path(path))


def cut_torn_line(path: str | os.PathLike, data: bytes) -> None:
    """Truncate ``path`` (whose content is ``data``) after its last newline: a line torn by a
    killed append is not a line, and the next append starts a new one."""
    if data and not data.endswith(b"\n"):
        with open(path, "r+b") as fh:
            fh.truncate(data.rfind(b"\n") + 1)


def exclusive_lock(path: str | os.PathLike):
    """An exclusive ``flock`` on ``path`` (created if needed), held until the returned file is
    closed or the process ends, however it ends.

    Raises
    ------
    BlockingIOError
        Another process holds it.
    """
    import fcntl

    fh = open(path, "a+")
    try:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BaseException:
        fh.close()
        raise
    return fh


def read_system_text(path: str) -> str | None:
    """A small system file's text (``/proc/meminfo``), or None when it cannot be read."""
    try:
        return read_input_file(path, "system file", 1 << 20).decode("ascii", errors="replace")
    except SpecError:
        return None


# ------------------------------------------------------------- sets of outputs

#: Name prefix of the hard-link backups :class:`OutputSet` keeps while it writes.
_BACKUP_PREFIX = ".cdr-previous-"


class OutputSet:
    """Write a set of outputs as a whole or not at all (a context manager).

    ``replaces`` are the files the set may replace (a folder's PNG figures, a ``--save``
    file).  Each gets a hard-link backup first (a link costs no copy; where the file
    system has none, the file is not backed up, and is then lost on a failure as it
    would be replaced on success).  Inside the block, :meth:`add` records each file
    written; when the block raises (an error, Ctrl-C), every recorded file is taken
    back (the previous one restored where there was one) and the exception passes on.
    """

    def __init__(self, replaces: Iterable[Path] = ()):
        self.written: list[Path] = []
        self._targets = [Path(p) for p in replaces]
        self._backups: dict[Path, Path] = {}

    def add(self, path: Path) -> Path:
        self.written.append(Path(path))
        return path

    def __enter__(self) -> "OutputSet":
        for path in self._targets:
            if not path.is_file() or path.is_symlink():
                continue
            backup = path.with_name(f"{_BACKUP_PREFIX}{os.getpid()}-{path.name}")
            try:
                backup.unlink(missing_ok=True)
                os.link(path, backup)
            except OSError:
                continue
            self._backups[path] = backup
        return self

    def __exit__(self, kind, exc, tb) -> bool:
        try:
            if kind is not None:
                for path in self.written:  # the previous run's file comes back where there was one
                    if path in self._backups:
                        os.replace(self._backups.pop(path), path)
                    else:
                        path.unlink(missing_ok=True)
                    for recorded in _RECORDERS:  # taken back: not this run's any more
                        while path in recorded:
                            recorded.remove(path)
                self.written.clear()
        finally:
            for backup in self._backups.values():
                backup.unlink(missing_ok=True)
        return False


@contextmanager
def recording() -> Iterator[list[Path]]:
    """The paths every atomic write completes while the block runs, in order (a list that
    fills as they are written): what a command tells the user it leaves when interrupted."""
    written: list[Path] = []
    _RECORDERS.append(written)
    try:
        yield written
    finally:
        _RECORDERS.remove(written)
