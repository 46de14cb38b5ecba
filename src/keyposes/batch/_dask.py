"""Batch tasks on a Dask cluster: a ``LocalCluster`` of single-threaded worker processes, or
an existing scheduler's address; results stream back with ``as_completed``.

Tasks are submitted in a window (a few per worker) and topped up as each finishes, so the
scheduler never holds millions of futures. A task's own failures come back as records (the
task function catches them on the worker); a worker that dies under a task (a signal, the
OOM killer) makes that future fail, and its clip is recorded as ``worker-lost``. On the local
cluster the scheduler gives up on such a task at once (``allowed-failures = 0``) rather than
retrying it on the next worker, and gives each worker one task at a time, so that a dying
worker takes no other clip with it. An external scheduler uses its own settings (Dask's
defaults retry a task that killed its worker three times, and queue a second task on a
worker, which is then lost with it and retried): give it the same two settings.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from typing import Any

from keyposes.batch.pool import failure
from keyposes.errors import MissingExtraError

__all__ = ["DaskRunner"]


class DaskRunner:
    """Run ``fn(*args)`` for each task on Dask; yield ``(index, result)`` as each finishes.

    Parameters
    ----------
    fn : callable
        A module-level function, importable on the workers (keyposes installed there).
    scheduler : str
        ``"local"`` or a scheduler address such as ``tcp://10.0.0.1:8786``.
    n : int
        Workers of the local cluster (ignored for an address: the cluster has its own).
    retries : int
        Times a task whose worker was lost is submitted again before it is recorded as
        ``worker-lost``: Dask can lose a task that was only assigned to a worker which another
        task killed, so one retry keeps an innocent clip from being recorded as lost.
    """

    def __init__(self, fn: Callable[..., Any], scheduler: str, n: int, *, retries: int = 1):
        try:
            import dask
            from dask.distributed import Client, LocalCluster
        except ImportError as exc:  # pragma: no cover - depends on the environment
            raise MissingExtraError("running on Dask needs its distributed scheduler", extra="dask") from exc
        self.fn, self.retries = fn, retries
        self._cluster = None
        if scheduler == "local":
            # one task per worker at a time (saturation 1.0; Dask's default queues a second one), so a
            # worker that dies takes only its own task with it; and that task is not retried elsewhere
            # and no statistical profiler on the workers: it samples every thread's stack every
            # 10 ms, under the GIL, which doubled the time of each clip (benchmarks/batch.py)
            with dask.config.set(
                {
                    "distributed.scheduler.allowed-failures": 0,
                    "distributed.scheduler.worker-saturation": 1.0,
                    "distributed.worker.profile.enabled": False,
                }
            ):
                self._cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None)
            self.client = Client(self._cluster)
        else:
            self.client = Client(scheduler)
        self._flight: dict[Any, tuple[int, str]] = {}

    def running(self) -> list[int]:
        """Indices of the tasks submitted and not yet returned."""
        return [i for i, _ in self._flight.values()]

    def results(self, tasks: Sequence[tuple[int, tuple[Any, ...]]]) -> Iterator[tuple[int, Any]]:
        from dask.distributed import as_completed

        n_workers = max(1, len(self.client.scheduler_info().get("workers", {})))
        window = max(8, 4 * n_workers)
        queue = list(reversed(tasks))
        ac = as_completed()

        tries: dict[int, int] = {}
        arguments = dict(tasks)

        def submit(index: int) -> None:
            args = arguments[index]
            fut = self.client.submit(self.fn, *args, pure=False)
            self._flight[fut.key] = (index, str(args[0]) if args else "?")
            tries[index] = tries.get(index, 0) + 1
            ac.add(fut)

        while queue and len(self._flight) < window:
            submit(queue.pop()[0])
        for fut in ac:
            index, source = self._flight.pop(fut.key)
            try:
                outcome = fut.result()
            except Exception as exc:  # the worker died under the task, or lost contact
                if tries[index] <= self.retries:
                    # a dying worker can take a clip that was only waiting on it: run that again
                    fut.release()
                    submit(index)
                    continue
                outcome = failure(
                    source,
                    "worker-lost",
                    f"Dask worker lost the task (tried {tries[index]} times): "
                    f"{type(exc).__name__}: {' '.join(str(exc).split())[:300]}",
                )
            fut.release()
            if queue:
                submit(queue.pop()[0])
            yield index, outcome

    def close(self) -> None:
        """Cancel what is in flight, close the client (and the local cluster)."""
        try:
            self.client.close()
        finally:
            if self._cluster is not None:
                self._cluster.close()
