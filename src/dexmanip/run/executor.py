"""One executor protocol for every batch of tasks (a sweep's two stages, a study's designs), run in this process.

An :class:`Executor` runs ``fn(shared, task)`` for every task and yields ``(task number, result)`` as the tasks
finish, in any order; the caller puts each result in its place, so every executor gives the table of the serial
run. ``shared`` is what every task needs (a cluster sends it to each worker once); ``fn`` and ``shared`` are
plain data or module-level functions, so that they cross process boundaries.

:class:`InProcess` runs the tasks one after another in this process, in order: the reference the cluster's
results equal exactly (tests/test_study_cluster.py). :class:`dexmanip.distributed.DaskCluster` implements the
same protocol on Dask. A task that raises: in this process its exception propagates as raised (the run stops
with the task's own traceback); on a cluster, whose workers may die, the exception is yielded in place of the
result, and the caller decides (a study writes a ``failed`` row, a sweep stops).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from types import TracebackType
from typing import Any, Protocol


class Executor(Protocol):
    """Where tasks run: entered (``with executor:``) before :meth:`map_unordered`, which yields as tasks finish."""

    address: str

    def __enter__(self) -> Executor:
        """Start the workers (nothing to start in this process)."""
        ...

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        """Stop the workers and cancel what still runs."""
        ...

    @property
    def n_workers(self) -> int:
        """How many workers run tasks."""
        ...

    def describe(self) -> str:
        """Where the work runs, for the terminal."""
        ...

    def map_unordered(
        self, fn: Callable[[Any, Any], Any], shared: Any, tasks: Sequence[Any], *, name: str
    ) -> Iterator[tuple[int, Any]]:
        """Run ``fn(shared, task)`` for every task; yield ``(task number, result)`` as they finish."""
        ...


class InProcess:
    """Tasks one after another in this process, in order (``workers=0``): the reference run."""

    address = "in-process"

    def __enter__(self) -> InProcess:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        return None

    @property
    def n_workers(self) -> int:
        """One: this process."""
        return 1

    def describe(self) -> str:
        """Where the work runs."""
        return "in this process (no Dask)"

    def map_unordered(
        self, fn: Callable[[Any, Any], Any], shared: Any, tasks: Sequence[Any], *, name: str = ""
    ) -> Iterator[tuple[int, Any]]:
        """``fn(shared, task)`` for each task here, in order; a task's exception propagates as raised."""
        for i, task in enumerate(tasks):
            yield i, fn(shared, task)


def worker_address() -> str:
    """The address of the Dask worker running this task, or ``local`` outside a Dask worker."""
    try:
        from distributed import get_worker

        return str(get_worker().address)
    except (ImportError, ValueError):
        return "local"
