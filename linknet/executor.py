"""Where per-image jobs run: in this process, in a local process pool, or on a Dask cluster.

Both batch entry points (``linknet recognize`` of many images, ``evaluate.py`` over a dataset or
a held-out subset) are many independent per-image jobs: ``job(shared, item) -> result``, where
``shared`` is what every image needs (a model, a subset's detectors) and ``item`` one image's
input. :func:`make_executor` picks where they run:

- ``workers=1`` (the default): one after another in this process;
- ``workers=N``: a :class:`concurrent.futures.ProcessPoolExecutor` of N processes, each given
  ``shared`` once at its start (inherited by fork where there is one);
- ``scheduler="tcp://HOST:PORT"`` (or ``LINKNET_SCHEDULER``): an existing Dask distributed
  cluster; ``shared`` is scattered to every worker once, ``"local"`` starts a ``LocalCluster``
  of ``workers`` single-threaded processes. Needs the ``cluster`` extra.

Every executor yields ``(index, result)`` as jobs finish (any order), with at most ``window``
jobs in flight so that a 100 000-image batch never holds every input in memory. A job that
raises is tried again up to ``retries`` more times; a worker that dies mid-job (killed, out of
memory) costs that job a try, not the run. A job that fails every try yields
:class:`JobFailed` with the last one-line reason, and the others finish. A user's mistake (a
:class:`~linknet.errors.LinknetError`, raised or returned) is the job's result at once: it
would fail the same way on every try.
"""

from __future__ import annotations

import multiprocessing
import os
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Iterator

from linknet.errors import LinknetError

#: Environment variable naming the default Dask scheduler address.
SCHEDULER_ENV = "LINKNET_SCHEDULER"
#: Tries after the first for a job that raises or whose worker dies.
RETRIES = 2
#: How long to wait for a Dask scheduler to answer.
CONNECT_TIMEOUT = "20s"


@dataclass(frozen=True)
class JobFailed:
    """A job that failed every try: ``reason`` is one line, ``tries`` how often it ran."""

    reason: str
    tries: int

    def __str__(self) -> str:
        return f"{self.reason} (failed {self.tries} tries)"


def default_workers(count: int | None = None) -> int:
    """One worker per core this process may use (at most one per job where ``count`` is given)."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    return max(1, cores if count is None else min(cores, count))


def _reason(e: BaseException) -> str:
    text = " ".join(str(e).split())
    return f"{type(e).__name__}: {text}"[:300] if text else type(e).__name__


def _call(job, shared, item):
    try:
        return job(shared, item)
    except LinknetError as e:
        return e


def _one_thread() -> None:
    # the images, not the convolutions, share a worker's cores; one thread also keeps every
    # float reduction in one order, so a result does not depend on where it ran
    import torch

    torch.set_num_threads(1)


class SerialExecutor:
    """Jobs one after another in this process (no retries: a raise here fails the same again)."""

    workers = 1
    where = "in this process"

    def map(self, job: Callable, shared: Any, items: Iterable) -> Iterator[tuple[int, Any]]:
        for index, item in enumerate(items):
            try:
                yield index, _call(job, shared, item)
            except (KeyboardInterrupt, SystemExit, MemoryError):
                raise
            except Exception as e:  # a bug on one image is reported with it; the others go on
                yield index, JobFailed(_reason(e), 1)

    def close(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


_SHARED = None


def _pool_start(shared) -> None:
    global _SHARED
    _one_thread()
    _SHARED = shared


def _pool_call(job, item):
    return _call(job, _SHARED, item)


class PoolExecutor(SerialExecutor):
    """Jobs in ``workers`` local processes; a pool broken by a dead worker is started again."""

    def __init__(self, workers: int, retries: int = RETRIES, window: int | None = None):
        self.workers = int(workers)
        self.retries = int(retries)
        self.window = window or 2 * self.workers
        self.where = f"in {self.workers} local processes"
        methods = multiprocessing.get_all_start_methods()
        # fork where there is one: the workers inherit ``shared`` and the imports instead of
        # unpickling and importing torch again
        self._context = multiprocessing.get_context("fork" if "fork" in methods else "spawn")

    def map(self, job: Callable, shared: Any, items: Iterable) -> Iterator[tuple[int, Any]]:
        pending = iter(enumerate(items))
        tries: dict[int, int] = {}
        retry: list[tuple[int, Any]] = []
        pool = self._pool(shared)
        running: dict = {}
        try:
            while True:
                while len(running) < self.window:
                    nxt = retry.pop() if retry else next(pending, None)
                    if nxt is None:
                        break
                    running[pool.submit(_pool_call, job, nxt[1])] = nxt
                if not running:
                    return
                done, _ = wait(running, return_when=FIRST_COMPLETED)
                broken = False
                for future in done:
                    index, item = running.pop(future)
                    failed = None
                    try:
                        result = future.result()
                    except BrokenProcessPool:
                        broken, failed = True, "a worker process died while it ran"
                    except Exception as e:
                        failed = _reason(e)
                    if failed is not None:
                        tries[index] = tries.get(index, 0) + 1
                        if tries[index] <= self.retries:
                            retry.append((index, item))
                            continue
                        result = JobFailed(failed, tries[index])
                    yield index, result
                if broken:
                    # every job still in the broken pool is lost with it: each costs a try
                    for future, (index, item) in running.items():
                        tries[index] = tries.get(index, 0) + 1
                        if tries[index] <= self.retries:
                            retry.append((index, item))
                        else:
                            yield index, JobFailed("a worker process died while it ran", tries[index])
                    running.clear()
                    pool.shutdown(wait=False, cancel_futures=True)
                    pool = self._pool(shared)
        finally:
            pool.shutdown(wait=False, cancel_futures=True)
            _terminate(pool)

    def _pool(self, shared) -> ProcessPoolExecutor:
        return ProcessPoolExecutor(self.workers, mp_context=self._context, initializer=_pool_start,
                                   initargs=(shared,))


def _terminate(pool: ProcessPoolExecutor) -> None:
    """Stop the workers of an abandoned pool now (a generator closed early, an interrupt)."""
    for process in list((getattr(pool, "_processes", None) or {}).values()):
        if process.is_alive():
            process.terminate()
    for process in list((getattr(pool, "_processes", None) or {}).values()):
        process.join(5)


def _dask_call(job, shared, item):
    _one_thread()
    return _call(job, shared, item)


class DaskExecutor(SerialExecutor):
    """Jobs on a Dask distributed cluster (an address, or ``"local"`` for a LocalCluster)."""

    def __init__(self, scheduler: str, workers: int | None = None, retries: int = RETRIES,
                 window: int | None = None):
        try:
            from distributed import Client, LocalCluster
        except ImportError:
            raise LinknetError("a Dask scheduler needs the 'cluster' extra: pip install -e '.[cluster]'") from None
        self.retries = int(retries)
        self._cluster = None
        try:
            if scheduler == "local":
                import dask

                # Dask's nanny fixes glibc's trim threshold (MALLOC_TRIM_THRESHOLD_), which also
                # stops its adaptive mmap threshold: every large array is then mapped and unmapped
                # afresh, and recognition ran 1.7 times slower in a worker than in this process
                with dask.config.set({"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None}):
                    self._cluster = LocalCluster(n_workers=workers or default_workers(), threads_per_worker=1,
                                                 processes=True, dashboard_address=None)
                self.client = Client(self._cluster)
            else:
                self.client = Client(scheduler, timeout=CONNECT_TIMEOUT)
        except OSError as e:
            raise LinknetError(f"cannot reach the Dask scheduler {scheduler} ({_reason(e)})") from None
        self.workers = max(1, len(self.client.scheduler_info().get("workers", {})))
        self.window = window or 4 * self.workers
        self.where = f"on the Dask cluster at {self.client.scheduler.address} ({self.workers} workers)"

    def map(self, job: Callable, shared: Any, items: Iterable) -> Iterator[tuple[int, Any]]:
        from distributed import as_completed

        # scattered once: each worker holds the model, and a new worker fetches it from another
        shared_future = self.client.scatter([shared], broadcast=True, hash=False)[0]  # one object
        pending = iter(enumerate(items))
        futures = {}

        def submit(nxt):
            index, item = nxt
            future = self.client.submit(_dask_call, job, shared_future, item, retries=self.retries, pure=False)
            futures[future] = index
            return future

        queue = as_completed([submit(nxt) for nxt in _take(pending, self.window)])
        try:
            for future in queue:
                index = futures.pop(future)
                try:
                    result = future.result()
                except Exception as e:  # the job raised every try, or killed its workers
                    result = JobFailed(_reason(e), self.retries + 1)
                future.release()
                yield index, result
                nxt = next(pending, None)
                if nxt is not None:
                    queue.add(submit(nxt))
        finally:
            for future in futures:
                future.cancel()
            shared_future.release()

    def close(self) -> None:
        self.client.close()
        if self._cluster is not None:
            self._cluster.close()


def _take(iterator, n):
    for _ in range(n):
        nxt = next(iterator, None)
        if nxt is None:
            return
        yield nxt


def make_executor(workers: int | None = 1, scheduler: str | None = None, retries: int = RETRIES):
    """The executor for ``workers`` local processes or a Dask ``scheduler`` address.

    ``scheduler`` None takes ``LINKNET_SCHEDULER`` from the environment where set; ``"local"``
    starts a LocalCluster of ``workers`` processes. ``workers`` None or 0 means one per core.
    """
    scheduler = scheduler or os.environ.get(SCHEDULER_ENV) or None
    if workers is not None and workers < 0:
        raise LinknetError(f"--workers must be at least 1, got {workers}")
    if scheduler:
        return DaskExecutor(scheduler, workers or None, retries)
    workers = workers or default_workers()
    return SerialExecutor() if workers == 1 else PoolExecutor(workers, retries)
