"""What a judged run leaves on disk: cdr-verify's figures (``--plots``) and trajectories (``--save``).

Written whatever the verdict: a failed run's figures carry a red title line naming the
failed verdicts, and its ``.npz`` a ``verdict`` entry saying FAILED, so that neither is
mistaken for the record of a verified run.  The set is written as a whole or not at all
(:class:`cdr_design.files.OutputSet`): interrupted or failed part way, the files already
written are taken back.  The paths are judged by :func:`check_outputs` before any work.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Iterable

from cdr_design.errors import OutputError
from cdr_design.files import OutputSet, check_output_path, same_file, write_bytes_atomic

__all__ = ["check_outputs", "prepare_outputs", "remove_created", "write_outputs", "verdict_line"]


def _same_path(a: Path, b: Path) -> bool:
    """One file, existing (same inode) or to be written (the same resolved path)."""
    return same_file(a, b) or Path(a).resolve() == Path(b).resolve()


def check_outputs(plots: Path | None, save: Path | None, inputs: Iterable[tuple[str, Path]] = ()) -> None:
    """Refuse unusable output paths before any work, creating nothing (exit 2).

    ``save`` by the output-path rule, and never one of ``inputs``; ``plots`` a folder or a new
    path under a folder, each figure it would hold by the same rule (a folder or a link of a
    figure's name is refused, as is a figure that would be an input); and the two never meet
    (``--save`` the ``--plots`` folder, or one of its figures).
    """
    from cdr_design.simulation.plots import FIGURES

    inputs = tuple(inputs)
    if save is not None:
        check_output_path(Path(save), "--save", inputs=inputs)
    if plots is None:
        return
    plots = Path(plots)
    if plots.exists() and not plots.is_dir():
        raise OutputError("--plots", f"{str(plots)!r} exists and is not a folder")
    if not plots.exists():
        ancestor = next(p for p in plots.resolve().parents if p.exists())
        if not ancestor.is_dir():
            raise OutputError("--plots", f"{str(plots)!r} would be made under {str(ancestor)!r}, which is not a folder")
    for figure in (plots / name for name in FIGURES):
        if plots.is_dir():
            check_output_path(figure, "--plots", inputs=inputs)
        for name, source in inputs:
            if source is not None and same_file(figure, source):
                raise OutputError("--plots", f"the figure {str(figure)!r} would replace the input {name} "
                                             f"({str(source)!r}); name another folder")
        if save is not None and _same_path(Path(save), figure):
            raise OutputError("--save", f"{str(save)!r} is the figure {figure.name} of --plots {str(plots)!r}: "
                                        "the trajectories would replace it; name another file")
    if save is not None and _same_path(Path(save), plots):
        raise OutputError("--save", f"{str(save)!r} is the --plots folder too; name two different paths")


def prepare_outputs(plots: Path | None, save: Path | None) -> tuple[Path, ...]:
    """Fail now, not after a long simulation: the folder of ``save`` exists, ``plots`` is made.

    Returns the folders created (innermost last), for :func:`remove_created` to take
    back when the run is interrupted.
    """
    if save is not None:
        check_output_path(Path(save), "--save")
    created: list[Path] = []
    if plots is not None:
        missing = [p for p in (Path(plots), *Path(plots).parents) if not p.exists()]
        try:
            Path(plots).mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError("--plots", f"cannot create the folder {str(plots)!r} "
                                         f"({exc.strerror or exc})") from None
        created = missing[::-1]
    return tuple(created)


def remove_created(folders: tuple[Path, ...]) -> None:
    """Remove the folders :func:`prepare_outputs` created, innermost first, while empty."""
    for folder in reversed(folders):
        try:
            folder.rmdir()
        except OSError:  # not empty, or gone: leave it
            return


def verdict_line(run) -> str:
    """``"VERIFIED: consensus reached"`` or ``"FAILED: sim.consensus, ..."``: what a run's
    outputs are marked with."""
    failed = [c.key for c in run.checks if c.failed]
    return "FAILED: " + ", ".join(failed) if failed else "VERIFIED: consensus reached"


def write_outputs(run, plots: Path | None, save: Path | None) -> tuple[Path, ...]:
    """Write a judged run's figures into ``plots`` and its trajectories to ``save`` (``.npz``).

    Each file is written atomically, and the set as a whole or not at all: interrupted
    (Ctrl-C) or failed part way, the files this call already wrote are removed again (the
    previous run's restored where there was one).
    """
    replaces: list[Path] = []
    if plots is not None and Path(plots).is_dir():
        replaces += [p for p in Path(plots).glob("*.png")]
    if save is not None:
        replaces.append(Path(save))
    with OutputSet(replaces) as out:
        if plots is not None:
            from cdr_design.simulation.plots import write_figures

            try:
                write_figures(run.spec, run, Path(plots), out)
            except OSError as exc:
                raise OutputError("--plots", f"cannot write {exc.filename or plots} ({exc.strerror or exc})") from None
        if save is not None:
            out.add(_save_trajectories(run, Path(save)))
    return tuple(out.written)


def _save_trajectories(run, save: Path) -> Path:
    import numpy as np

    arrays = {k: getattr(run, k) for k in ("t", "x", "w", "chi", "z", "u")}
    if run.gains is not None:
        arrays.update(gains=run.gains, edges=run.edges)
    arrays["verdict"] = np.array(verdict_line(run))
    arrays["checks"] = np.array(json.dumps([c.to_json() for c in run.checks]))
    try:  # a file object keeps the exact path (np.savez appends .npz to a bare name)
        return write_bytes_atomic(save, lambda fh: np.savez(fh, **arrays), "--save")
    except OSError as exc:
        raise OutputError("--save", f"cannot write {exc.filename or save} ({exc.strerror or exc})") from None
