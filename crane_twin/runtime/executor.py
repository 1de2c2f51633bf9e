"""One interface for running a study's cases: local processes or a Dask cluster.

An executor takes a module-level function and a list of tasks and yields
``(task, result, error)`` as each task finishes, in completion order, so a
failing task never stops the others. ``LocalExecutor`` uses a process pool
on this machine; ``DaskExecutor`` submits to a ``distributed`` scheduler
(the optional ``dask`` extra), for sweeps that outgrow one machine.
"""
import concurrent.futures
import multiprocessing
import os
from abc import ABC, abstractmethod

from crane_twin.errors import ConfigError
from crane_twin.stop import end_started_processes


class Executor(ABC):
    """Runs ``fn(task)`` for every task, concurrently.

    Use as a context manager; ``workers`` is how many tasks run at once.
    """

    workers: int

    @abstractmethod
    def run(self, fn, tasks):
        """Yield ``(task, result, error)`` for each task as it finishes.

        Parameters
        ----------
        fn : callable
            A module-level (picklable) function of one task.
        tasks : sequence
            Picklable task descriptions.

        Yields
        ------
        task, result, error
            ``error`` is the exception ``fn`` raised (``result`` is then
            ``None``), else ``None``.
        """

    def close(self, cancel: bool = False):  # noqa: B027  (a hook: nothing to release by default)
        """Release workers or the cluster connection.

        Parameters
        ----------
        cancel : bool
            The command is stopping (a signal, an error): end the tasks
            under way instead of waiting for them.
        """

    def __enter__(self):
        return self

    def __exit__(self, exc_type, *exc):
        self.close(cancel=exc_type is not None)


class LocalExecutor(Executor):
    """A pool of local worker processes.

    Parameters
    ----------
    workers : int or None
        Processes at once; default ``os.cpu_count()``.
    """

    def __init__(self, workers=None):
        workers = (os.cpu_count() or 1) if workers is None else int(workers)
        if workers < 1:
            raise ConfigError(f"--jobs must be at least 1, got {workers}")
        self.workers = workers
        self._closed = False
        # forkserver: workers do not inherit this process's threads or state.
        self._pool = concurrent.futures.ProcessPoolExecutor(
            max_workers=workers, mp_context=multiprocessing.get_context("forkserver"))

    def run(self, fn, tasks):
        futures = {self._pool.submit(fn, task): task for task in tasks}
        for future in concurrent.futures.as_completed(futures):
            error = future.exception()
            yield futures[future], (None if error else future.result()), error

    def close(self, cancel: bool = False):
        if self._closed:
            return
        self._closed = True
        if not cancel:
            self._pool.shutdown(wait=True, cancel_futures=True)
            return
        # ProcessPoolExecutor (before Python 3.14) cannot end a running task: its workers,
        # their forkserver and what the tasks started are ended as processes of this command.
        self._pool.shutdown(wait=False, cancel_futures=True)
        end_started_processes()

    def __repr__(self):
        return f"LocalExecutor(workers={self.workers})"


class DaskExecutor(Executor):
    """Tasks on a Dask ``distributed`` cluster.

    Parameters
    ----------
    address : str
        Scheduler address (``tcp://host:8786``) or a ``distributed.Client``
        keyword-compatible address.

    Notes
    -----
    Each worker needs crane_twin installed; the study's output directory must
    be on a file system the workers share (results travel back as the
    task's return value, so the study report is complete either way).
    """

    def __init__(self, address):
        try:
            from distributed import Client
        except ImportError:
            raise ConfigError("--dask needs the optional 'dask' extra: pip install 'crane_twin[dask]'") from None
        try:
            self._client = Client(address, timeout="10s")
        except (OSError, TimeoutError) as error:
            raise ConfigError(f"--dask {address}: cannot reach the scheduler ({error})") from None
        self.address = address
        self._futures = []
        self.workers = max(1, sum(self._client.nthreads().values()))

    def run(self, fn, tasks):
        from distributed import as_completed

        tasks = list(tasks)
        # pure=False: two identical tasks are two runs, not one cached result.
        futures = self._client.map(fn, tasks, pure=False)
        self._futures.extend(futures)
        owner = {future.key: task for future, task in zip(futures, tasks)}
        for future in as_completed(futures):
            task = owner[future.key]
            if future.status == "error":
                yield task, None, future.exception()
            else:
                yield task, future.result(), None

    def close(self, cancel: bool = False):
        if cancel:
            self._client.cancel(self._futures)
        self._client.close()

    def __repr__(self):
        return f"DaskExecutor({self.address!r}, workers={self.workers})"


def make_executor(jobs=None, dask_address=None):
    """``DaskExecutor(dask_address)`` if an address is given, else ``LocalExecutor(jobs)``."""
    if dask_address:
        return DaskExecutor(dask_address)
    return LocalExecutor(jobs)
