"""Running a study's points on Dask (``dask.distributed``): the cluster, and the loop.

:func:`connect` starts an embedded ``LocalCluster`` (one single-threaded worker
process per core by default: the points are small dense problems, and the BLAS runs
on one thread inside each, ``cdr_design.threads``) or connects to a running scheduler.
:func:`run` submits the points that are not done yet, a window at a time, and records
each one as it finishes (:class:`~cdr_design.sweep.store.Store`).  A worker that dies
takes its task with it; the scheduler runs that task again on another worker, and the
progress line counts the workers lost.  A task the scheduler gives up on (it was on
several workers that died: Dask's ``distributed.scheduler.allowed-failures``) is
recorded as ``lost`` and run again by a rerun.  A result that was computed but died with
its worker before it was fetched (the future's status ``lost``) is submitted again.
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import threading
import time
import warnings
from dataclasses import dataclass, field
from typing import Any, Callable

from cdr_design.errors import InputError
from cdr_design.sweep.columns import PointOutcome
from cdr_design.sweep.points import Point, resolve
from cdr_design.sweep.study import Study

__all__ = ["Cluster", "connect", "run", "RunStats", "INSTALL", "require_dask"]

#: What to install when dask.distributed is missing.
INSTALL = "pip install -e '.[sweep]'"
#: Seconds to wait for a scheduler at ``--scheduler``.
CONNECT_TIMEOUT = 15
#: Points in flight per worker: enough to keep every worker busy while results are
#: recorded, few enough that the client holds a bounded number of resolved specs.
WINDOW_PER_WORKER = 4
#: Seconds between two looks at the cluster (its workers) while waiting for results.
POLL = 0.5


def require_dask():
    """Import ``distributed``, or say what to install (InputError, exit 2)."""
    try:
        import distributed
    except ImportError:
        raise InputError("cdr-sweep", f"needs dask.distributed, which is not installed: {INSTALL} "
                                      "(or pip install 'dask[distributed]')") from None
    return distributed


@dataclass
class Cluster:
    """A connected client, and what study.json records of the cluster."""

    client: Any
    cluster: Any  # the LocalCluster, or None for an external scheduler
    kind: str     # local | scheduler
    address: str
    dashboard: str | None

    def workers(self) -> dict[str, Any]:
        return dict(self.client.scheduler_info().get("workers", {}))

    def describe(self) -> dict:
        workers = self.workers()
        return {"kind": self.kind, "address": self.address, "dashboard": self.dashboard,
                "workers": len(workers),
                "threads": sum(int(w.get("nthreads", 0)) for w in workers.values()),
                "worker_names": sorted(str(w.get("name")) for w in workers.values())}

    def close(self) -> None:
        """Close the client, and the local cluster's workers and scheduler (never raises:
        it runs on the way out, after an interrupt too)."""
        for part in (self.client, self.cluster):
            if part is None:
                continue
            try:
                part.close()
            except Exception:  # noqa: BLE001 - a cluster torn down by an interrupt may be half gone
                pass


def check_options(scheduler: str | None, workers: int | None) -> None:
    """Refuse ``--workers`` and ``--scheduler`` values before anything is started or written.

    Raises
    ------
    InputError
        ``--workers``: below 1, or given with ``--scheduler``; ``--scheduler``: not an
        address ``[protocol://]host:port`` with a port in 1..65535.
    """
    if scheduler is not None and workers is not None:
        raise InputError("--workers", "sets the size of the local cluster; with --scheduler the "
                                      "workers are the scheduler's (start them with dask worker)")
    if workers is not None and workers < 1:
        raise InputError("--workers", f"expected at least 1 worker, found {workers}")
    if scheduler is not None:
        rest = scheduler.split("://", 1)[-1]
        host, _, port = rest.rpartition(":")
        if not host or not port.isdigit() or not 0 < int(port) < 65536:
            raise InputError("--scheduler", f"expected an address [protocol://]host:port with a port in "
                                            f"1..65535 (dask scheduler prints it, e.g. tcp://10.0.0.5:8786), "
                                            f"found {scheduler!r}")


def connect(scheduler: str | None, workers: int | None) -> Cluster:
    """A LocalCluster of ``workers`` processes (default: the machine's cores), or a client
    of the scheduler at ``scheduler``.

    Raises
    ------
    InputError
        Field ``--scheduler`` (no scheduler answers there) or ``--workers``.
    """
    check_options(scheduler, workers)
    distributed = require_dask()
    for name in ("distributed", "bokeh", "tornado"):  # the sweep reports; the cluster's logs are noise
        logging.getLogger(name).setLevel(logging.CRITICAL)  # (a closing cluster logs heartbeat errors)
    if scheduler is not None:
        try:
            client = distributed.Client(scheduler, timeout=CONNECT_TIMEOUT)
        except (OSError, TimeoutError, ValueError) as exc:
            raise InputError("--scheduler", f"no Dask scheduler answered at {scheduler!r} within "
                                            f"{CONNECT_TIMEOUT} s ({type(exc).__name__}: {exc}); expected "
                                            "an address such as tcp://host:8786 (dask scheduler prints it)"
                             ) from None
        return Cluster(client, None, "scheduler", str(client.scheduler.address), _dashboard(client))
    count = workers if workers is not None else default_workers()
    with warnings.catch_warnings(), _children_ignore_sigint():
        # "Port 8787 is already in use ... hosting the HTTP server on port N instead": the
        # scheduler's HTTP endpoint (no dashboard is served) moves; nothing for the user to do
        warnings.simplefilter("ignore", UserWarning)
        cluster = distributed.LocalCluster(n_workers=count, threads_per_worker=1, processes=True,
                                           dashboard_address=None, silence_logs=logging.CRITICAL)
    client = distributed.Client(cluster)
    return Cluster(client, cluster, "local", str(cluster.scheduler_address), None)


@contextlib.contextmanager
def _children_ignore_sigint():
    """SIGINT ignored while the local cluster's processes start: they inherit it (Python
    keeps an ignored SIGINT ignored), so a Ctrl-C at the terminal, which reaches the whole
    process group, interrupts only the sweep, which then closes the cluster, instead of
    every worker printing a KeyboardInterrupt traceback."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def default_workers() -> int:
    """The cores this process may run on (a container's share, not the host's count)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def _dashboard(client) -> str | None:
    try:
        link = client.dashboard_link
    except Exception:  # noqa: BLE001 - no dashboard (bokeh not installed on the scheduler)
        return None
    return link or None


@dataclass
class RunStats:
    """What the loop saw: results recorded, failures, workers seen and lost."""

    total: int
    done: int = 0
    failed: int = 0
    seen: set = field(default_factory=set)
    lost: set = field(default_factory=set)
    start: float = field(default_factory=time.monotonic)

    @property
    def rate(self) -> float:
        elapsed = time.monotonic() - self.start
        return self.done / elapsed if elapsed > 0 else 0.0

    def eta(self) -> float | None:
        return (self.total - self.done) / self.rate if self.rate > 0 else None


def _payload(study: Study, point: Point) -> dict:
    return {"key": point.key, "document": resolve(study, point), "measures": [m.value for m in study.measures],
            "source": f"{study.source} point {point.key}"}


def _lost_row(exc: BaseException) -> dict:
    return {"outcome": PointOutcome.LOST.value, "message": " ".join(f"{type(exc).__name__}: {exc}".split())
            + "; a rerun tries it again"}


def run(study: Study, points: tuple[Point, ...], todo: list[str], cluster: Cluster,
        record: Callable[[str, dict], None], stats: RunStats, show: Callable[[RunStats], None]) -> None:
    """Run the points whose keys are in ``todo`` (each key once); ``record(key, measured)``
    is called as each finishes, ``show(stats)`` after each and every :data:`POLL` seconds."""
    from cdr_design.sweep.worker import run_point  # pickled by reference; imported on the workers
    distributed = require_dask()

    first = {}
    for p in points:
        first.setdefault(p.key, p)
    queue = list(todo)
    in_flight: dict[Any, str] = {}
    client = cluster.client

    def submit(key: str) -> None:
        fut = client.submit(run_point, _payload(study, first[key]), key=f"cdr-sweep-{key}-{time.time_ns()}",
                            pure=False)
        in_flight[fut] = key

    def refill() -> None:  # after look(): the workers alive are the ones seen and not lost
        window = WINDOW_PER_WORKER * max(1, len(stats.seen - stats.lost))
        while queue and len(in_flight) < window:
            submit(queue.pop(0))

    def look() -> None:
        now = set(cluster.workers())
        stats.lost |= stats.seen - now
        stats.seen |= now

    look()
    refill()
    while in_flight:
        try:
            finished = distributed.wait(list(in_flight), timeout=POLL, return_when="FIRST_COMPLETED").done
        except TimeoutError:  # nothing finished in POLL seconds: look at the cluster, redraw
            finished = ()
        for fut in finished:
            key = in_flight.pop(fut)
            if fut.status == "lost":  # its result died with a worker before it was fetched: run it again
                fut.release()
                submit(key)
                continue
            if fut.status == "finished":
                measured = fut.result()
            else:  # erred (the scheduler gave up on it: KilledWorker) or cancelled
                try:
                    exc = fut.exception()
                except BaseException as cancelled:  # noqa: BLE001 - a cancelled future raises here
                    exc = cancelled
                measured = _lost_row(exc)
            fut.release()
            record(key, measured)
            stats.done += 1
            stats.failed += measured.get("outcome") != PointOutcome.OK.value
        look()
        refill()
        show(stats)
