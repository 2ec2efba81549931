"""Where the runs of a sweep go: a local process pool (the default), a local Dask cluster, or a Dask scheduler.

Every kind is opened the same way and answers the same two verbs, those of ``concurrent.futures``::

    with open_executor(ExecutorChoice(jobs=2)) as executor:
        futures = {executor.submit(fly_seed, *task): task for task in tasks}
        for future in executor.as_completed(futures):
            metrics = future.result()

or, the same, ``for task, metrics in results_as_completed(executor, fly_seed, tasks)``.

Dask (``pip install 'dask[distributed]'``, the project's ``dask`` extra) is imported only when it is asked for. A run is a plain
function of picklable arguments, so a Dask worker flies it exactly as a pool process does:
the same seed gives the same metrics on either.
"""

from __future__ import annotations

import logging
import os
import socket
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures import as_completed as futures_as_completed
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Iterator, Protocol

__all__ = ["ExecutorChoice", "ExecutorUnavailable", "Executor", "open_executor", "results_as_completed", "DASK_MISSING"]

DASK_MISSING = "Dask is not installed: pip install 'dask[distributed]' (the project's extra: pip install '.[dask]')"
"""The refusal when Dask is asked for but cannot be imported."""


class ExecutorUnavailable(RuntimeError):
    """The executor asked for cannot be had: Dask not installed, or its scheduler not reachable or without workers."""


@dataclass(frozen=True)
class ExecutorChoice:
    """Which executor runs the tasks, and how big it is."""

    jobs: int | None = None
    """Processes of the pool, or workers of the local Dask cluster (default: the CPU count); unused with a scheduler."""
    dask: bool = False
    """Run on Dask distributed: a ``LocalCluster`` of ``jobs`` single-threaded worker processes, or ``scheduler``."""
    scheduler: str | None = None
    """Address of a running Dask scheduler, e.g. ``tcp://10.0.0.1:8786``; implies ``dask``."""
    connect_timeout_s: float = 5.0
    """How long to try to reach the scheduler, and to wait for its first worker, before giving up."""

    def __post_init__(self) -> None:
        if self.jobs is not None and self.jobs < 1:
            raise ValueError(f"ExecutorChoice.jobs = {self.jobs}: must be >= 1")
        if self.scheduler is not None and not self.scheduler.strip():
            raise ValueError(f"ExecutorChoice.scheduler = {self.scheduler!r}: must be an address such as tcp://HOST:8786")
        if not self.connect_timeout_s > 0:
            raise ValueError(f"ExecutorChoice.connect_timeout_s = {self.connect_timeout_s}: must be > 0")

    @property
    def uses_dask(self) -> bool:
        """Whether the tasks go to Dask rather than to the local process pool."""
        return self.dask or self.scheduler is not None

    @property
    def workers(self) -> int:
        """The local pool's or the local cluster's size (``jobs``, else the CPU count)."""
        return self.jobs or os.cpu_count() or 1


class Executor(Protocol):
    """What a sweep needs of an executor: submit a task, take the futures as they finish."""

    description: str
    """Where the tasks run, for the sweep's first line: "on 2 processes", "on the Dask scheduler tcp://..."."""

    def submit(self, fn: Callable[..., Any], *args: Any) -> Any:
        """Start ``fn(*args)``; return a future with ``result()``."""

    def as_completed(self, futures: Iterable[Any]) -> Iterator[Any]:
        """Yield the futures in the order they finish."""


@dataclass
class _Pool:
    """The local process pool: ``concurrent.futures``, no dependency."""

    pool: ProcessPoolExecutor
    description: str

    def submit(self, fn: Callable[..., Any], *args: Any) -> Future:
        """Start ``fn(*args)`` in a pool process."""
        return self.pool.submit(fn, *args)

    def as_completed(self, futures: Iterable[Future]) -> Iterator[Future]:
        """The futures as they finish."""
        return futures_as_completed(list(futures))


@dataclass
class _Dask:
    """A ``distributed.Client``: tasks as Dask futures, which answer ``result()`` as ``concurrent.futures`` do."""

    client: Any
    description: str

    def submit(self, fn: Callable[..., Any], *args: Any) -> Any:
        """Start ``fn(*args)`` on a worker (never deduplicated: ``pure=False``)."""
        return self.client.submit(fn, *args, pure=False)

    def as_completed(self, futures: Iterable[Any]) -> Iterator[Any]:
        """The futures as they finish."""
        from distributed import as_completed

        return iter(as_completed(list(futures)))


def _import_distributed():
    try:
        import distributed
    except ImportError:
        raise ExecutorUnavailable(DASK_MISSING) from None
    return distributed


def _probe(address: str, timeout_s: float) -> None:
    """Refuse at once a TCP scheduler address that nothing listens on (Dask itself retries until its timeout)."""
    scheme, _, rest = address.rpartition("://")
    if scheme not in ("", "tcp"):
        return  # tls://, ucx://, ...: left to Dask
    host, _, port = rest.rpartition(":")
    if not host or not port.isdigit():
        raise ExecutorUnavailable(f"--scheduler {address}: not an address of the form tcp://HOST:PORT")
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout_s).close()
    except OSError as exc:
        reason = "timed out" if isinstance(exc, TimeoutError) else (exc.strerror or str(exc))
        raise ExecutorUnavailable(f"--scheduler {address}: cannot reach the Dask scheduler: {reason}") from None


@contextmanager
def _dask_client(choice: ExecutorChoice) -> Iterator[_Dask]:
    if choice.scheduler is not None:
        _probe(choice.scheduler, choice.connect_timeout_s)
    distributed = _import_distributed()
    timeout = f"{choice.connect_timeout_s}s"
    if choice.scheduler is None:
        cluster = distributed.LocalCluster(n_workers=choice.workers, threads_per_worker=1, processes=True,
                                           dashboard_address=None, silence_logs=logging.ERROR)
        try:
            with distributed.Client(cluster, timeout=timeout) as client:
                yield _Dask(client, f"on a local Dask cluster of {choice.workers} single-threaded workers")
        finally:
            cluster.close()
        return
    try:
        client = distributed.Client(choice.scheduler, timeout=timeout)
    except (OSError, TimeoutError, ValueError) as exc:
        raise ExecutorUnavailable(f"--scheduler {choice.scheduler}: cannot reach the Dask scheduler: {exc}") from None
    except Exception as exc:  # something listens there, but it does not speak Dask's protocol
        raise ExecutorUnavailable(f"--scheduler {choice.scheduler}: not a Dask scheduler, or not one of this Dask "
                                  f"version ({type(exc).__name__}: {exc})") from None
    with client:
        try:
            client.wait_for_workers(1, timeout=choice.connect_timeout_s)
        except TimeoutError:
            raise ExecutorUnavailable(f"--scheduler {choice.scheduler}: the Dask scheduler has no worker after "
                                      f"{choice.connect_timeout_s:g} s (start one: dask worker {choice.scheduler} "
                                      "--nthreads 1)") from None
        threads = client.nthreads()  # worker address -> threads, of every worker (scheduler_info() lists only some)
        yield _Dask(client, f"on the Dask scheduler {choice.scheduler} ({len(threads)} workers, "
                            f"{sum(threads.values())} threads)")


@contextmanager
def open_executor(choice: ExecutorChoice) -> Iterator[Executor]:
    """The executor of ``choice``, shut down (pool processes ended, local cluster closed) when the block ends.

    Raises ``ExecutorUnavailable`` with one line when Dask is asked for and not installed, or when the
    scheduler cannot be reached within ``choice.connect_timeout_s`` or has no worker by then.
    """
    if choice.uses_dask:
        with _dask_client(choice) as executor:
            yield executor
        return
    with ProcessPoolExecutor(max_workers=choice.workers) as pool:
        yield _Pool(pool, f"on {choice.workers} processes")


def results_as_completed(executor: Executor, fn: Callable[..., Any], tasks: Iterable[tuple]) -> Iterator[tuple[tuple, Any]]:
    """Submit ``fn(*task)`` for every task; yield ``(task, result)`` as each finishes. A task that raises raises here."""
    futures = {executor.submit(fn, *task): task for task in tasks}
    for future in executor.as_completed(futures):
        yield futures[future], future.result()
