"""cdr-verify's simulation step as one library call: options checked, outputs prepared,
the network simulated and judged, figures and trajectories written.

``simulate_verified`` is what the CLI calls after the certificates hold; every bad
option or unwritable output is an ``InputError`` / ``OutputError`` (exit 2) naming
the option, raised before the (possibly long) simulation wherever it can be.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from cdr_design.certify.evidence import Check
from cdr_design.errors import InputError, OutputError, SpecError
from cdr_design.gains.writer import check_output_path

if TYPE_CHECKING:
    from cdr_design.certify.verify import Verification
    from cdr_design.simulation.decay import DecayRate
    from cdr_design.simulation.simulator import SimulationResult

__all__ = ["SimulationRun", "check_horizon", "check_simulation_memory", "prepare_outputs", "remove_created", "write_outputs",
           "simulate_verified"]


@dataclass(frozen=True)
class SimulationRun:
    """A judged simulation of a verified document, and what was written.

    ``decay`` is computed only when a decay verdict failed (it explains it);
    ``explanation`` is :func:`cdr_design.simulation.verdicts.explain`'s text or None.
    """

    sim: SimulationResult
    checks: tuple[Check, ...]
    decay: DecayRate | None
    explanation: str | None
    written: tuple[Path, ...]
    withheld: tuple[Path, ...] = ()

    @property
    def failed(self) -> tuple[Check, ...]:
        return tuple(c for c in self.checks if c.failed)


def check_horizon(value: float, option: str = "--horizon") -> float:
    """A horizon given on the command line: finite, > 0 and at most the spec reader's MAX_HORIZON."""
    from cdr_design.spec.fields import MAX_HORIZON

    if not math.isfinite(value) or value <= 0:
        raise InputError(option, f"expected a horizon in seconds > 0 and finite, found {value!r}")
    if value > MAX_HORIZON:
        raise InputError(option, f"expected a horizon in seconds of at most {MAX_HORIZON:g} "
                                 f"(as simulation.horizon), found {value:g}")
    return float(value)


def check_outputs(plots: Path | None, save: Path | None) -> None:
    """Refuse unusable output paths before any work, creating nothing (exit 2)."""
    if save is not None:
        check_output_path(Path(save), "--save")
    if plots is not None and Path(plots).exists() and not Path(plots).is_dir():
        raise OutputError("--plots", f"{str(plots)!r} exists and is not a folder")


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


def write_outputs(spec, sim, plots: Path | None, save: Path | None) -> tuple[Path, ...]:
    """Write the figures into ``plots`` and the trajectories to ``save`` (``.npz``).

    Each file is written atomically (a temporary beside it, renamed into place), and the
    set as a whole or not at all: interrupted (Ctrl-C) or failed part way, the files
    this call already wrote are removed again.
    """
    written: list[Path] = []
    backups = _back_up(plots, save)
    try:
        _write_outputs(spec, sim, plots, save, written)
    except BaseException:
        for path in written:  # the previous run's file comes back where there was one
            if path in backups:
                os.replace(backups.pop(path), path)
            else:
                path.unlink(missing_ok=True)
        raise
    finally:
        for backup in backups.values():
            backup.unlink(missing_ok=True)
    return tuple(written)


#: Name prefix of the hard-link backups :func:`write_outputs` keeps while it writes.
_BACKUP_PREFIX = ".cdr-verify-previous-"


def _back_up(plots: Path | None, save: Path | None) -> dict[Path, Path]:
    """Hard links to the files a run may replace (the folder's PNG figures, the --save file):
    taking back an interrupted set restores them instead of leaving nothing.  A link costs
    no copy; where the file system has none, the file is not backed up (it is then lost
    on an interrupt, as it would be replaced on success)."""
    targets = []
    if plots is not None and plots.is_dir():
        targets += [p for p in plots.glob("*.png") if p.is_file() and not p.is_symlink()]
    if save is not None and save.is_file() and not save.is_symlink():
        targets.append(save)
    backups: dict[Path, Path] = {}
    for path in targets:
        backup = path.with_name(f"{_BACKUP_PREFIX}{os.getpid()}-{path.name}")
        try:
            backup.unlink(missing_ok=True)
            os.link(path, backup)
        except OSError:
            continue
        backups[path] = backup
    return backups


def _write_outputs(spec, sim, plots: Path | None, save: Path | None, written: list[Path]) -> None:
    if plots is not None:
        from cdr_design.simulation.plots import write_figures

        try:
            write_figures(spec, sim, plots, written)
        except OSError as exc:
            raise OutputError("--plots", f"cannot write {exc.filename or plots} ({exc.strerror or exc})") from None
    if save is not None:
        import numpy as np

        from cdr_design.gains.writer import write_bytes_atomic

        arrays = {k: getattr(sim, k) for k in ("t", "x", "w", "chi", "z", "u")}
        if sim.gains is not None:
            arrays.update(gains=sim.gains, edges=sim.edges)
        try:  # a file object keeps the exact path (np.savez appends .npz to a bare name)
            written.append(write_bytes_atomic(save, lambda fh: np.savez(fh, **arrays), "--save"))
        except OSError as exc:
            raise OutputError("--save", f"cannot write {exc.filename or save} ({exc.strerror or exc})") from None


def check_simulation_memory(spec) -> None:
    """The memory check the embedded spec skipped: refused before simulating (exit 2)."""
    from cdr_design.spec.limits import check_memory
    from cdr_design.spec.model import DEFAULT_SAMPLES

    g, sy, sim = spec.graph, spec.system, spec.simulation
    try:
        check_memory(g.N, g.E, sy.n, sy.s, sim.samples, samples_given=True,
                     default_samples=DEFAULT_SAMPLES)
    except SpecError as exc:
        raise exc.under("spec") from None


def simulate_verified(ver: Verification, method: str = "auto", horizon: float | None = None,
                      plots: Path | None = None, save: Path | None = None, progress=None) -> SimulationRun:
    """Simulate a verified document, judge it, explain a slow verdict, write the outputs.

    ``horizon`` (validated by :func:`check_horizon`) overrides ``simulation.horizon``;
    ``progress`` (a callable told the fraction done) is passed to the simulator.  A
    KeyboardInterrupt (Ctrl-C) passes through, after removing the ``plots`` folder this
    call created (when still empty) and any output it wrote.

    Raises
    ------
    InputError, OutputError
        A bad option or an unwritable output (exit 2), before simulating when possible.
    SimulationError
        The integrator failed (exit 1).
    """
    from cdr_design.simulation.verdicts import check_method, with_horizon

    spec = with_horizon(ver.spec, None if horizon is None else check_horizon(horizon))
    check_simulation_memory(spec)
    check_method(spec, method)
    created = prepare_outputs(plots, save)
    try:
        return _simulate_and_write(ver, spec, method, plots, save, progress)
    except BaseException:
        remove_created(created)
        raise


def _simulate_and_write(ver, spec, method, plots, save, progress) -> SimulationRun:
    from cdr_design.simulation.decay import decay_rate
    from cdr_design.simulation.verdicts import DECAY_KEYS, explain, run_simulation, verdicts

    sim = run_simulation(ver, method, spec, progress)
    judged = verdicts(spec, sim)
    slow = any(c.failed and c.key in DECAY_KEYS for c in judged)
    decay = decay_rate(spec, ver.document["gains"]) if slow else None
    explanation = explain(spec, ver.checks, judged, decay)
    if any(c.failed for c in judged):
        # outputs are written only when every verdict holds (exit 0): a figure of a failed
        # run must not be mistaken for the record of a verified one
        asked = tuple(p for p in (plots, save) if p is not None)
        return SimulationRun(sim, judged, decay, explanation, (), asked)
    return SimulationRun(sim, judged, decay, explanation, write_outputs(spec, sim, plots, save))
