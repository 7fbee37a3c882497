"""Where independent tasks run: in this process, in a local process pool, or on a Dask cluster.

Every executor has one method, :meth:`Executor.map_unordered`: run ``fn(task)`` for every task and yield
``(index, result)`` as each finishes, in whatever order they finish. Whoever calls it keeps what it
receives (``grfbench sweep`` has its workers write their case files; ``grfbench robust`` writes each
returned batch of trials to its journal), so an interrupt loses at most the tasks in flight.

* :class:`SerialExecutor`: one after the other, here.
* :class:`ProcessExecutor` (``--jobs N``): a :class:`concurrent.futures.ProcessPoolExecutor` whose workers
  ignore SIGINT and die with the parent (:func:`worker_init`). On Ctrl-C (or any error) the queued tasks
  are cancelled and the workers terminated at once. A worker that dies (killed, out of memory) breaks
  the pool: :class:`WorkerLostError`, after which a rerun redoes what was lost.
* :class:`DaskExecutor` (``--dask local`` or ``--dask tcp://HOST:PORT``): a ``distributed`` client, on a
  :class:`distributed.LocalCluster` it starts here (``n_workers`` processes, one thread each) or on a
  running scheduler. The scheduler reruns the tasks of a worker that dies on the other workers (a task
  that keeps killing workers ends as ``KilledWorker``: :class:`WorkerLostError`). An unreachable scheduler,
  or one without workers, is an :class:`~plant.exceptions.InputError` naming ``--dask``.
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Callable, Iterator, Sequence

from bench.runs.lifeline import die_with_parent
from plant.exceptions import GrfbenchError, InputError

#: How long ``--dask ADDRESS`` waits for the scheduler to answer, and then for a first worker [s].
DASK_CONNECT_TIMEOUT_S = 10.0


class WorkerLostError(GrfbenchError):
    """A worker died with tasks in flight; what finished before is kept, a rerun does the rest."""


# ------------------------------------------------------------------ local worker processes
def worker_init(parent_pid: int) -> None:
    """Every local pool worker: ignore SIGINT (the parent decides: a terminal Ctrl-C reaches the whole process
    group) and die with the parent, even on ``kill -9`` of it (:func:`bench.runs.lifeline.die_with_parent`:
    ``PR_SET_PDEATHSIG`` on Linux, and everywhere a watchdog thread that ends it when the parent pid changes)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # not the parent's handler (it would unwind, not end, a worker)
    die_with_parent(parent_pid, signal.SIGKILL, grace_s=0.0)  # a worker holds nothing to clean up: killed at once


class Executor:
    """Runs independent tasks; a context manager (``close`` on exit).

    Attributes
    ----------
    workers : int
        Tasks that run at once.
    description : str
        What runs them, for metadata and reports (e.g. ``"2 local processes"``).
    shares_cache : bool
        Whether other processes of this machine run the tasks, reading this process's numba cache (a local pool, a
        LocalCluster): the command then warms the cache first (:func:`bench.runs.warm.warm_cache`), so that they
        load the kernels instead of each compiling them.
    """

    workers: int = 1
    description: str = "this process"
    shares_cache: bool = False

    def map_unordered(self, fn: Callable[[Any], Any], tasks: Sequence[Any]) -> Iterator[tuple[int, Any]]:
        """Yield ``(index into tasks, fn(task))`` for every task as it finishes."""
        raise NotImplementedError

    def close(self) -> None:
        """Release the workers (idempotent)."""

    def __enter__(self) -> "Executor":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


class SerialExecutor(Executor):
    """Every task in this process, in order."""

    def map_unordered(self, fn, tasks):
        for index, task in enumerate(tasks):
            yield index, fn(task)


class ProcessExecutor(Executor):
    """A pool of ``jobs`` local worker processes (:func:`worker_init`)."""

    def __init__(self, jobs: int) -> None:
        if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
            raise InputError("--jobs", jobs, "an integer >= 1")
        self.workers = jobs
        self.description = f"{jobs} local process{'es' if jobs > 1 else ''}"
        self.shares_cache = True
        self._pool: ProcessPoolExecutor | None = None

    def map_unordered(self, fn, tasks):
        if self._pool is None:
            self._pool = ProcessPoolExecutor(max_workers=self.workers, initializer=worker_init, initargs=(os.getpid(),))
        pool = self._pool
        try:
            futures = {pool.submit(fn, task): index for index, task in enumerate(tasks)}
            for future in as_completed(futures):
                yield futures[future], future.result()
        except BrokenProcessPool as exc:
            self._terminate()
            raise WorkerLostError(f"a worker process died ({exc}); the tasks finished before were kept: "
                                  "rerun the command to finish the rest") from None
        except BaseException:  # Ctrl-C, SIGTERM, an error: cancel the queue and stop the workers now
            self._terminate()
            raise

    def _terminate(self) -> None:
        pool, self._pool = self._pool, None
        if pool is None:
            return
        processes = list(getattr(pool, "_processes", {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for proc in processes:
            with contextlib.suppress(Exception):
                proc.terminate()
        for proc in processes:
            with contextlib.suppress(Exception):
                proc.join(timeout=5)

    def close(self) -> None:
        pool, self._pool = self._pool, None
        if pool is not None:
            pool.shutdown(wait=True)


def dask_setup(worker: Any) -> None:
    """Dask preload of the LocalCluster's workers (this module is their ``preload``): ignore SIGINT. A
    terminal's Ctrl-C reaches the whole process group; the command alone decides (it cancels the tasks and
    closes the cluster), as in the local pool (:func:`worker_init`)."""
    with contextlib.suppress(ValueError):  # not the main thread: nothing to do
        signal.signal(signal.SIGINT, signal.SIG_IGN)


class DaskExecutor(Executor):
    """Tasks on a Dask cluster: a :class:`distributed.LocalCluster` started here, or a running scheduler.

    Parameters
    ----------
    address : str or None
        ``None`` (or ``"local"``): start a LocalCluster of ``n_workers`` worker processes with one thread
        each (its scheduler's HTTP server on any free port, so that another cluster on 8787 is no conflict).
        Otherwise the address of a running scheduler (``tcp://HOST:PORT``, as printed
        by ``dask scheduler``); its workers (``dask worker ADDRESS``) must import the same grfbench.
    n_workers : int, optional
        Workers of the LocalCluster (default: the CPU count). Not allowed with an address.
    """

    def __init__(self, address: str | None = None, n_workers: int | None = None) -> None:
        try:
            import distributed
        except ImportError as exc:  # pragma: no cover - a declared dependency
            raise InputError("--dask", address or "local", f"the dask[distributed] package installed ({exc})") from None
        self._distributed = distributed
        self._cluster = None
        local = address is None or address == "local"
        if local:
            n = (os.cpu_count() or 1) if n_workers is None else n_workers
            if isinstance(n, bool) or not isinstance(n, int) or n < 1:
                raise InputError("--jobs", n_workers, "an integer >= 1 (the LocalCluster's workers)")
            self._cluster = distributed.LocalCluster(
                n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0",  # any free port
                silence_logs=logging.ERROR, preload=[__name__],  # each (re)started worker runs dask_setup
            )
            self._client = distributed.Client(self._cluster)
            self.shares_cache = True
            self.description = f"Dask LocalCluster, {n} worker process{'es' if n > 1 else ''}"
        else:
            if n_workers is not None:
                raise InputError("--jobs", n_workers,
                                 "no --jobs with --dask ADDRESS (the cluster's workers run the trials)")
            text = str(address)
            if "://" not in text:
                text = "tcp://" + text
            try:
                self._client = distributed.Client(text, timeout=DASK_CONNECT_TIMEOUT_S)
            except (OSError, TimeoutError, ValueError, TypeError) as exc:
                reason = " ".join(str(exc).split())[:200] or type(exc).__name__
                raise InputError("--dask", address, f"the address of a running Dask scheduler, tcp://HOST:PORT "
                                 f"(`dask scheduler` prints it): could not connect ({reason})") from None
            try:
                self._client.wait_for_workers(1, timeout=DASK_CONNECT_TIMEOUT_S)
            except (TimeoutError, OSError) as exc:
                self.close()
                raise InputError("--dask", address, f"a scheduler with at least one worker (`dask worker {text}`): "
                                 f"none joined within {DASK_CONNECT_TIMEOUT_S:g} s ({type(exc).__name__})") from None
            self.description = f"Dask scheduler {text}"
        self.workers = max(1, len(self._client.scheduler_info().get("workers", {})))
        if not local:
            self.description += f", {self.workers} worker{'s' if self.workers > 1 else ''} at the start"

    @property
    def client(self):
        """The ``distributed.Client``."""
        return self._client

    def map_unordered(self, fn, tasks):
        distributed = self._distributed
        futures = [self._client.submit(fn, task, pure=False) for task in tasks]
        index = {future.key: i for i, future in enumerate(futures)}
        try:
            for future in distributed.as_completed(futures):
                try:
                    result = future.result()
                except distributed.KilledWorker as exc:
                    raise WorkerLostError(f"Dask gave up on a task that killed its workers ({exc}); the tasks "
                                          "finished before were kept: rerun the command to finish the rest") from None
                yield index[future.key], result
                future.release()
        except BaseException:  # Ctrl-C, SIGTERM, an error: cancel the queue, stop the local workers now
            with contextlib.suppress(Exception):
                self._client.cancel(futures)
            self._kill_local_workers()
            raise

    def _kill_local_workers(self) -> None:
        """End the LocalCluster's worker processes at once (a graceful close waits seconds for a running
        trial), with their nannies told not to restart them. Nothing to do on a remote scheduler."""
        if self._cluster is None:
            return
        for nanny in list(getattr(self._cluster, "workers", {}).values()):
            with contextlib.suppress(Exception):
                nanny.auto_restart = False
                process = nanny.process.process if nanny.process is not None else None
                if process is not None and process.pid:
                    os.kill(process.pid, signal.SIGKILL)

    def close(self) -> None:
        client, self._client = getattr(self, "_client", None), None
        cluster, self._cluster = self._cluster, None
        if client is not None:
            with contextlib.suppress(Exception):
                client.close()
        if cluster is not None:
            with contextlib.suppress(Exception):
                cluster.close()


def make_executor(jobs: int = 1, dask: str | None = None, *, jobs_given: bool = False) -> Executor:
    """The executor of ``--jobs`` / ``--dask``.

    ``dask=None``: serial for ``jobs == 1``, else a local pool. ``dask="local"``: a LocalCluster of ``jobs``
    workers when ``jobs_given``, else one per CPU. ``dask=ADDRESS``: that scheduler (``--jobs`` refused).
    """
    if dask is None:
        return SerialExecutor() if jobs == 1 else ProcessExecutor(jobs)
    if dask == "local":
        return DaskExecutor(None, jobs if jobs_given else None)
    return DaskExecutor(dask, jobs if jobs_given else None)
