"""Where the cells are computed: a local process pool, or a Dask distributed cluster.

Both run the same plain task function (`pmp_shoot.atlas.cell.compute_cell`) on JSON-able tasks
and have one small interface for the atlas's scheduler (`pmp_shoot.atlas.runner`):

- ``submit(task) -> handle``; ``wait(handles, timeout) -> (done, pending)`` (returns when at least
  one task is done or the timeout passed); ``outcome(handle) -> (record | None, error | None,
  lost)`` -- ``lost`` tells that the worker computing the task died (the task is retried, not
  failed); ``close()``; ``abort()`` (an interrupt: stop the workers now); ``workers`` (how many
  tasks run at once) and ``kind``.

`LocalExecutor` is `concurrent.futures.ProcessPoolExecutor` in a ``forkserver`` (or ``spawn``)
context -- numba and ``fork`` do not mix -- with single-threaded BLAS in the workers (the
workers are the parallelism).  A worker that dies breaks such a pool: every task in flight then
reports ``lost`` and the pool is replaced (``restart``).  `DaskExecutor` submits to a running
Dask scheduler (``distributed.Client(address)``; dask is an optional extra, ``pip install
".[dask]"``, imported only here and only when a scheduler is given); distributed itself reruns
the tasks of a lost worker, and a task whose workers kept dying (``KilledWorker``) or whose
connection was lost reports ``lost``.
"""

from __future__ import annotations

import concurrent.futures as cf
import math
import multiprocessing
import os
import time
from collections.abc import Callable, Iterable, Mapping
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from ..errors import InputError, PmpError

#: environment of the local workers: one BLAS thread each (the pool is the parallelism)
WORKER_ENVIRONMENT = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
                      "NUMBA_NUM_THREADS": "1"}

Task = Mapping[str, Any]
TaskFunction = Callable[[Task], dict]


def _context():
    methods = multiprocessing.get_all_start_methods()
    return multiprocessing.get_context("forkserver" if "forkserver" in methods else "spawn")


class LocalExecutor:
    """A local process pool of ``workers`` processes (module docstring)."""

    kind = "local"

    def __init__(self, function: TaskFunction, workers: int | None = None) -> None:
        n = int(workers) if workers is not None else (os.cpu_count() or 1)
        if n < 1:
            raise InputError(f"--workers must be >= 1, got {n}")
        self.function = function
        self.workers = n
        self.restarts = 0
        for k, v in WORKER_ENVIRONMENT.items():      # inherited by the workers when they start
            os.environ.setdefault(k, v)
        self._pool = self._new_pool()
        self._started: dict[int, Any] = {}

    def _new_pool(self) -> cf.ProcessPoolExecutor:
        return cf.ProcessPoolExecutor(max_workers=self.workers, mp_context=_context())

    def submit(self, task: Task) -> cf.Future:
        try:
            future = self._pool.submit(self.function, dict(task))
        except BrokenProcessPool:
            self.restart()
            future = self._pool.submit(self.function, dict(task))
        # the pool starts its workers on submit: kept, so that `abort` can stop them even after a shutdown
        self._started.update(getattr(self._pool, "_processes", None) or {})
        return future

    def wait(self, handles: Iterable[cf.Future], timeout: float | None) -> tuple[set, set]:
        done, pending = cf.wait(list(handles), timeout=timeout, return_when=cf.FIRST_COMPLETED)
        return set(done), set(pending)

    def outcome(self, handle: cf.Future) -> tuple[dict | None, BaseException | None, bool]:
        exc = handle.exception()
        if exc is None:
            return handle.result(), None, False
        return None, exc, isinstance(exc, BrokenProcessPool)

    def restart(self) -> None:
        """Replace a broken pool (its tasks in flight are resubmitted by the caller)."""
        self.restarts += 1
        self._pool.shutdown(wait=False, cancel_futures=True)
        self._pool = self._new_pool()

    def close(self, wait: bool = True) -> None:
        self._pool.shutdown(wait=wait, cancel_futures=True)

    def abort(self) -> None:
        """Stop now (an interrupt): the workers terminated in the middle of their cells (those
        cells are not written: a resume computes them), then the pool shut down."""
        self._started.update(getattr(self._pool, "_processes", None) or {})
        for proc in self._started.values():          # the worker processes this executor started
            try:
                if proc.is_alive():
                    proc.terminate()
            except (OSError, AttributeError, ValueError):
                pass
        for proc in self._started.values():
            try:
                proc.join(5.0)
            except (OSError, AttributeError, ValueError, AssertionError):
                pass
        self._pool.shutdown(wait=True, cancel_futures=True)

    def describe(self) -> str:
        return f"{self.workers} local worker process{'es' if self.workers != 1 else ''}"


class DaskExecutor:
    """Tasks on a running Dask distributed scheduler at ``address`` (module docstring)."""

    kind = "dask"

    def __init__(self, function: TaskFunction, address: str, timeout: float = 30.0) -> None:
        try:
            import distributed  # dask: an optional extra, imported only when --scheduler is given
        except ImportError:
            raise InputError('--scheduler needs dask and distributed: pip install "pmp_shoot[dask]" '
                             '(or pip install dask distributed)') from None
        self._distributed = distributed
        self.function = function
        self.address = address
        try:
            self.client = distributed.Client(address, timeout=timeout, set_as_default=False)
        except (OSError, TimeoutError) as exc:
            raise PmpError(f"cannot connect to the Dask scheduler at {address}: {exc}") from None
        self.restarts = 0

    @property
    def workers(self) -> int:
        info = self.client.scheduler_info()
        return max(1, sum(int(w.get("nthreads", 1)) for w in info.get("workers", {}).values()))

    def submit(self, task: Task):
        key = f"pmp-shoot-atlas-{task['run']}-{task['key']}-{task.get('attempt', 1)}"
        return self.client.submit(self.function, dict(task), key=key, pure=False)

    def wait(self, handles: Iterable[Any], timeout: float | None) -> tuple[set, set]:
        """Poll the futures (their ``done()`` needs no default client) until one is done."""
        futures = list(handles)
        end = time.monotonic() + (timeout if timeout is not None else math.inf)
        while True:
            done = {f for f in futures if f.done()}
            if done or time.monotonic() >= end:
                return done, set(futures) - done
            time.sleep(0.05)

    def outcome(self, handle: Any) -> tuple[dict | None, BaseException | None, bool]:
        if handle.status == "finished":
            return handle.result(), None, False
        try:
            exc = handle.exception()
        except Exception as err:  # noqa: BLE001 - a lost connection to the scheduler: the task is retried
            return None, err, True
        lost = type(exc).__name__ in ("KilledWorker", "CommClosedError", "FutureCancelledError", "CancelledError")
        return None, exc, lost

    def restart(self) -> None:
        self.restarts += 1

    def close(self, wait: bool = True) -> None:
        self.client.close()

    def abort(self) -> None:
        """Stop now (an interrupt): the client closed (the scheduler drops its tasks)."""
        self.client.close()

    def describe(self) -> str:
        return f"the Dask scheduler at {self.address} ({self.workers} worker thread(s))"
