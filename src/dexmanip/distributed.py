"""Running studies and big sweeps on Dask distributed: tasks from plain data, results written as they arrive.

This module sits above :mod:`dexmanip.studies` and :mod:`dexmanip.io`: a task builds its problem in its
worker from plain data (file paths and values: no Pinocchio object crosses the wire; ``load_hand`` caches
per process), solves it with the solvers of :mod:`dexmanip.studies`, and returns plain data.

Where the work runs (:class:`DaskCluster`): a new local cluster of worker processes on this machine
(127.0.0.1 only, one thread each), or an existing cluster given by its scheduler's address (started with
``dask scheduler`` and ``dask worker ADDRESS``, or dask-jobqueue / Kubernetes). Files are read by path on
the workers: an existing cluster needs the project's files at the same paths (a shared file system).

Studies (:func:`run_study`): whole designs are tasks (:func:`~dexmanip.studies.study_run.evaluate_design`,
run by :func:`~dexmanip.studies.study_run.run_study_on`). ``workers=0`` runs them one after another in this
process, without Dask: the reference the cluster's results equal exactly (tests/test_study_cluster.py). Rows
are written as Parquet partitions as they arrive, a rerun resumes, a failing design gets a row, Ctrl-C leaves
a consistent table (see :mod:`dexmanip.studies.study`).

Sweeps (:func:`solve_sweep_on`, :class:`SweepRecipe`): the sweep's two stages run as tasks, the IK of point
tuples of each contact group (each worker rebuilds the sweep from its file, checked against the client's
by a digest of its candidates) and the metric of chunks of candidates (pure arrays); the client ranks.
The table is the serial run's, bit for bit (tests/test_study_cluster.py).

:class:`DaskCluster` implements the one executor protocol (:class:`~dexmanip.run.executor.Executor`): the
studies and sweeps run on it exactly as on :class:`~dexmanip.run.executor.InProcess`.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import importlib.util
import json
import logging
import math
import os
import signal
import sys
import threading
import uuid
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np

from .errors import ConfigurationError
from .formatting import one_line
from .run.executor import Executor, InProcess, worker_address
from .studies.study import StudyProblem, StudyResult
from .studies.study_run import evaluate_design, run_study_on
from .studies.sweep import (
    GroupRows,
    GroupTable,
    GroupTask,
    SweepProblem,
    SweepResult,
    contact_groups,
    plan_groups,
    solve_group_rows,
    solve_sweep,
)

__all__ = [
    "CONNECT_TIMEOUT",
    "MAX_LOCAL_WORKERS_PER_CPU",
    "DaskCluster",
    "SweepRecipe",
    "evaluate_design",
    "run_study",
    "solve_sweep_on",
    "sweep_digest",
    "sweep_recipe",
    "task_sizes",
]

#: Seconds to wait for an existing scheduler to answer, and for its first worker.
CONNECT_TIMEOUT = 30.0
#: Local worker processes allowed per CPU (each holds its own hands and numpy: about 200 MB).
MAX_LOCAL_WORKERS_PER_CPU = 4


def _check_address(address: str) -> None:
    """A scheduler address ``[tcp://]host:port``, checked before Dask tries it (a bad one hangs its client).

    Then the peer is asked who it is (Dask's ``identity`` call) within ``CONNECT_TIMEOUT``: a port where no
    Dask scheduler answers (an HTTP server, say) is one clear error instead of a client waiting for ever.
    """
    from distributed.comm.addressing import parse_address, parse_host_port

    try:
        protocol, location = parse_address(address, strict=False)
        if protocol != "tcp":
            raise ValueError(f"protocol {protocol!r}: dexmanip connects over tcp:// only")
        _, port = parse_host_port(location)
        if not port or not 0 < int(port) < 65536:
            raise ValueError(f"port {port}")
    except (ValueError, TypeError) as exc:
        raise ConfigurationError(
            f"not a Dask scheduler address: {address!r} ({exc}); expected tcp://HOST:PORT, e.g. tcp://127.0.0.1:8786"
        ) from None
    _probe(address)


def _probe(address: str) -> None:
    """Ask the peer at ``address`` for its identity; a ConfigurationError unless a Dask scheduler answers in time."""
    import asyncio
    import concurrent.futures

    from distributed.core import rpc

    async def ask() -> Any:
        async with rpc(address, timeout=CONNECT_TIMEOUT) as peer:
            return await peer.identity()

    try:  # in a thread of its own: the caller may be inside a running event loop (a Jupyter notebook)
        with concurrent.futures.ThreadPoolExecutor(1) as pool:
            who = pool.submit(asyncio.run, asyncio.wait_for(ask(), CONNECT_TIMEOUT)).result()
    except (TimeoutError, asyncio.TimeoutError):
        why = f"no Dask scheduler answered within {CONNECT_TIMEOUT:.0f} s"
    except (OSError, MemoryError, ValueError, TypeError, EOFError) as exc:
        why = f"{type(exc).__name__}: {one_line(str(exc))}" if str(exc) else type(exc).__name__
    except Exception as exc:  # whatever a peer that does not speak Dask's protocol makes it raise
        why = f"it does not speak Dask's protocol ({type(exc).__name__})"
    else:
        if isinstance(who, dict) and who.get("type") == "Scheduler":
            return
        why = f"the peer there is not a Dask scheduler ({who.get('type') if isinstance(who, dict) else who!r})"
    raise _cannot_connect(address, why)


def _cannot_connect(address: str, why: object) -> ConfigurationError:
    return ConfigurationError(
        f"cannot connect to the Dask scheduler at {address}: {why}; start one (`dask scheduler`, `dask worker "
        "ADDRESS`) or run on this machine with --workers N"
    )


# ---------------------------------------------------------------------- where the work runs
@contextlib.contextmanager
def _workers_ignore_ctrl_c() -> Iterator[None]:
    """Start local worker processes with SIGINT ignored (they inherit it), so Ctrl-C reaches this process alone.

    A terminal's Ctrl-C goes to every process of the foreground group: each worker printed its own
    KeyboardInterrupt traceback. This process handles it and closes the cluster, which stops the workers.
    The cost: a Ctrl-C while the cluster starts (about 2 s) is not seen; the next one is. (Blocking SIGINT
    instead would keep it pending, but the workers are spawned from Dask's event-loop thread, whose signal
    mask this thread does not set; an ignored signal is ignored process-wide and across exec.) Only the main
    thread can change signal handling; elsewhere (a notebook's worker thread) nothing changes.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:  # None: a handler installed outside Python (an embedding host); the default stands in for it
        signal.signal(signal.SIGINT, signal.SIG_DFL if previous is None else previous)


class DaskCluster:
    """A Dask client on a new local cluster of worker processes, or on an existing cluster.

    ``scheduler``: an existing scheduler's address (``tcp://host:port``); None: a new local cluster of
    ``workers`` processes (one thread each; None: one per CPU).

    The local cluster listens on 127.0.0.1 only (its comms and its HTTP server, at a free port); its
    dashboard link is printed when bokeh is installed (without it the HTTP server has no dashboard pages).
    """

    def __init__(self, scheduler: str | None, workers: int | None) -> None:
        self.scheduler = scheduler
        self.workers = workers
        self.client: Any = None
        self.cluster: Any = None
        self.address = ""
        self._futures: dict[str, Any] = {}

    def __enter__(self) -> DaskCluster:
        from dask.distributed import Client, LocalCluster

        try:
            if self.scheduler is not None:
                _check_address(self.scheduler)
                try:
                    self.client = Client(self.scheduler, timeout=CONNECT_TIMEOUT, set_as_default=False)
                except (OSError, TimeoutError, ValueError) as exc:
                    raise _cannot_connect(self.scheduler, exc) from None
                try:
                    self.client.wait_for_workers(1, timeout=CONNECT_TIMEOUT)
                except TimeoutError:
                    raise ConfigurationError(
                        f"the Dask scheduler at {self.scheduler} has no worker after {CONNECT_TIMEOUT:.0f} s; "
                        "start some with `dask worker ADDRESS`"
                    ) from None
            else:
                n = self.workers if self.workers is not None else (os.cpu_count() or 1)
                most = MAX_LOCAL_WORKERS_PER_CPU * (os.cpu_count() or 1)
                if n > most:  # each worker process holds its own hands and numpy (~200 MB)
                    raise ConfigurationError(
                        f"{n} local workers on {os.cpu_count()} CPUs: at most {most} here; for more, start a "
                        "cluster (`dask scheduler`, `dask worker`) and pass --scheduler ADDRESS"
                    )
                try:
                    with _workers_ignore_ctrl_c():
                        self.cluster = LocalCluster(
                            n_workers=n,
                            threads_per_worker=1,
                            processes=True,
                            host="127.0.0.1",
                            dashboard_address="127.0.0.1:0",  # a free port: never 0.0.0.0, never a clash on 8787
                            worker_dashboard_address=None,
                            silence_logs=logging.CRITICAL,  # a worker that loses its scheduler at close logs tracebacks
                        )
                except RuntimeError as exc:
                    if "failed to start" not in str(exc):
                        raise
                    raise ConfigurationError(
                        f"the local Dask workers did not start ({exc}); in a Python script, call dexmanip under "
                        "`if __name__ == '__main__':` (each worker process imports the script again)"
                    ) from None
                self.client = Client(self.cluster, set_as_default=False)
            self.address = str(self.client.scheduler.address)
        except BaseException:
            self._close()
            raise
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self._close()

    def _cancel(self) -> None:
        """Cancel the tasks still running."""
        if self.client is not None and self._futures:
            with contextlib.suppress(Exception):
                self.client.cancel(list(self._futures.values()), force=True)
        self._futures = {}

    def _close(self) -> None:
        self._cancel()
        for thing in (self.client, self.cluster):
            if thing is not None:
                with contextlib.suppress(Exception):
                    thing.close()
        self.client = self.cluster = None

    @property
    def n_workers(self) -> int:
        """How many workers the scheduler knows now."""
        try:
            return len(self.client.scheduler_info()["workers"])
        except Exception:
            return 0

    def dashboard_link(self) -> str | None:
        """The dashboard's address, when there is one (a local cluster needs bokeh for it)."""
        try:
            services = self.client.scheduler_info().get("services", {})
        except Exception:
            return None
        if "dashboard" not in services or (self.cluster is not None and importlib.util.find_spec("bokeh") is None):
            return None
        return str(self.client.dashboard_link)

    def describe(self) -> str:
        """Where the work runs, and the dashboard's address when there is one."""
        where = (
            f"on a local cluster of {self.n_workers} worker processes at {self.address}"
            if self.cluster is not None
            else f"on the Dask cluster at {self.address} ({self.n_workers} workers)"
        )
        link = self.dashboard_link()
        return where + (f"; dashboard: {link}" if link else "")

    def map_unordered(
        self, fn: Callable[..., Any], shared: Any, tasks: Sequence[Any], *, name: str
    ) -> Iterator[tuple[int, Any | BaseException]]:
        """Run ``fn(shared, task)`` for every task on the cluster; yield ``(task number, result)`` as they finish.

        ``shared`` is scattered to every worker once. A task that raises (or whose worker dies) yields
        its exception instead of a result. Tasks still running when the caller stops are cancelled.
        """
        from dask.distributed import as_completed

        [shared_future] = self.client.scatter([shared], broadcast=True, hash=False)
        tag = uuid.uuid4().hex[:8]
        number: dict[str, int] = {}
        for i, task in enumerate(tasks):
            fut = self.client.submit(fn, shared_future, task, key=f"dexmanip-{name}-{i}-{tag}", pure=False, retries=0)
            self._futures[fut.key] = fut
            number[fut.key] = i
        try:
            for fut in as_completed(list(self._futures.values()), loop=self.client.loop):
                i = number.pop(fut.key)
                try:
                    result: Any = fut.result()
                except Exception as exc:
                    result = exc
                self._futures.pop(fut.key, None)
                fut.release()
                yield i, result
        finally:
            self._cancel()


def _check_where(scheduler: str | None, workers: int | None, least: int, what: str) -> None:
    """A scheduler address or a number of local workers (at least ``least``), not both."""
    if workers is not None and workers < least:
        raise ConfigurationError(f"workers must be >= {least} {what}, got {workers}")
    if scheduler is not None and workers is not None:
        raise ConfigurationError("give a scheduler address or a number of local workers, not both")


# ---------------------------------------------------------------------- running a study
def run_study(
    problem: StudyProblem,
    out_dir: str | Path,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    progress: bool | None = True,
    force: bool = False,
    partition_rows: int | None = None,
    flush_seconds: float = 15.0,
    on_design: Callable[[Mapping[str, Any]], None] | None = None,
) -> StudyResult:
    """Evaluate every design of a study on Dask or in this process: :func:`~dexmanip.studies.study_run.run_study_on`.

    The other parameters, the result and the errors are :func:`~dexmanip.studies.study_run.run_study_on`'s;
    also a ConfigurationError when the scheduler cannot be reached or has no worker.

    Parameters
    ----------
    scheduler
        Address of an existing Dask scheduler (``tcp://host:port``); None: a new local cluster.
    workers
        Worker processes of the local cluster (one thread each); None: one per CPU; 0: no Dask, the
        designs run one after another in this process.
    """
    _check_where(scheduler, workers, 0, "(0: in this process)")
    in_process = scheduler is None and workers == 0
    executor: Executor = InProcess() if in_process else DaskCluster(scheduler, workers)
    return run_study_on(
        problem,
        out_dir,
        executor,
        progress=progress,
        force=force,
        partition_rows=partition_rows,
        flush_seconds=flush_seconds,
        on_design=on_design,
    )


# ---------------------------------------------------------------------- big sweeps
def sweep_recipe(path: str | Path, **load: Any) -> str:
    """What a worker needs to rebuild a sweep, as JSON text.

    The sweep file by absolute path, with its SHA-256, and the loader's arguments
    (:func:`dexmanip.io.sweeps.load_sweep`: overrides and budgets).
    """
    file = Path(path).resolve()
    return json.dumps(
        {"path": str(file), "sha256": hashlib.sha256(file.read_bytes()).hexdigest(), "load": load},
        sort_keys=True,
        default=str,
    )


def sweep_digest(problem: SweepProblem) -> str:
    """SHA-256 of everything a sweep's numbers depend on that a worker rebuilds: candidates, start, settings."""
    h = hashlib.sha256()
    for a in (*problem.candidates, np.asarray(problem.q_start, dtype=float)):
        h.update(np.ascontiguousarray(a, dtype=float).tobytes())
    dirs = None if problem.task_directions is None else problem.task_directions.tolist()
    h.update(
        json.dumps(
            [str(problem.metric), str(problem.coupling), dirs, problem.seed, problem.ik_restarts,
             problem.penetration_tolerance, str(problem.base.model), problem.base.ik_tolerance,
             problem.hand.nq, [c.link for c in problem.contacts]],
            default=str,
        ).encode()
    )  # fmt: skip
    return h.hexdigest()


@functools.lru_cache(maxsize=4)
def _worker_sweep(recipe: str) -> tuple[SweepProblem, list[GroupTable], str]:
    """The sweep of a recipe, built once per worker process: (problem, its groups, its digest)."""
    from .io.sweeps import load_sweep

    data = json.loads(recipe)
    file = Path(data["path"])
    if not file.is_file():
        raise ConfigurationError(
            f"the sweep file {file} is not on worker {worker_address()}: workers read files by path"
        )
    if hashlib.sha256(file.read_bytes()).hexdigest() != data["sha256"]:
        raise ConfigurationError(f"the sweep file {file} on worker {worker_address()} differs from the client's")
    load = dict(data["load"])
    load["package_dirs"] = tuple(load.get("package_dirs") or ())
    problem = load_sweep(file, **load)
    tables, _ = plan_groups(problem)
    return problem, tables, sweep_digest(problem)


def _group_task(shared: tuple[str, str], task: tuple[int, int, int]) -> GroupRows:
    """First-stage task on a worker: the IK rows ``(group, start, stop)`` of the sweep ``shared = (recipe, digest)``."""
    recipe, digest = shared
    problem, tables, mine = _worker_sweep(recipe)
    if mine != digest:
        raise ConfigurationError(
            f"worker {worker_address()} built a different sweep from the same files (another dexmanip, numpy or "
            "hand file there?)"
        )
    g, start, stop = task
    return solve_group_rows(problem, tables[g], g, start, stop)


@dataclass(frozen=True)
class SweepRecipe:
    """A :class:`~dexmanip.studies.sweep.SweepSource` for workers: each rebuilds the sweep from its file, checked.

    ``recipe`` is :func:`sweep_recipe` of the sweep's file; ``digest`` is :func:`sweep_digest` of the client's
    problem: a worker whose rebuilt sweep differs refuses to work.
    """

    recipe: str
    digest: str

    def group_task(self) -> tuple[GroupTask, Any]:
        """:func:`_group_task`, shared ``(recipe, digest)``: plain text, scattered without importing dexmanip."""
        return _group_task, (self.recipe, self.digest)


def solve_sweep_on(
    problem: SweepProblem,
    recipe: str,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    progress: bool | None = False,
) -> SweepResult:
    """:func:`~dexmanip.studies.sweep.solve_sweep` with both stages on Dask: the serial run's result.

    Parameters
    ----------
    problem
        The sweep, built on the client from the file of ``recipe``.
    recipe
        :func:`sweep_recipe` of that file (the workers rebuild the sweep from it).
    scheduler, workers
        An existing scheduler's address, or the number of local worker processes (None: one per CPU).
    progress
        tqdm bars on stderr (True, False, or None: only on a terminal); the cluster's address is printed.
    """
    _check_where(scheduler, workers, 1, "on Dask")
    with DaskCluster(scheduler, workers) as cluster:
        if progress or (progress is None and sys.stderr.isatty()):
            print(f"sweep {problem.name!r} {cluster.describe()}", file=sys.stderr, flush=True)
        group_task_size, chunk_size = task_sizes(problem, cluster.n_workers)
        return solve_sweep(
            problem,
            progress=progress,
            executor=cluster,
            source=SweepRecipe(recipe, sweep_digest(problem)),
            group_task_size=group_task_size,
            chunk_size=chunk_size,
        )


def task_sizes(problem: SweepProblem, n_workers: int) -> tuple[int, int]:
    """Point tuples per IK task and candidates per metric chunk: about four tasks per worker and stage."""
    n = max(n_workers, 1)
    groups = contact_groups(problem.hand, problem.contacts)
    tuples = sum(math.prod(len(problem.candidates[c]) for c in members) for members in groups)
    return max(1, min(256, math.ceil(tuples / (4 * n)))), max(
        1024, min(65536, math.ceil(problem.n_candidates / (4 * n)))
    )
