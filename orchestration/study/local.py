"""Running a study's tasks on this machine: a pool of worker processes.

Each run goes to a worker process ('spawn' context): pythonfmu FMUs share one interpreter per
process, and threads would only fight over the GIL. The workers ignore SIGINT; on Ctrl-C the
parent stops taking results and terminates the pool, so the table holds the runs that finished.
One worker runs the tasks in this process (no pool).
"""
from __future__ import annotations

import os
import signal
from collections.abc import Callable, Iterable, Iterator
from typing import Any


def default_workers() -> int:
    """The number of cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class LocalExecutor:
    """``workers`` processes (default :func:`default_workers`); 1 runs in this process."""

    #: The number of tasks a worker process runs before it is replaced (bounded memory growth).
    MAX_TASKS_PER_CHILD = 20

    def __init__(self, workers: int | None = None):
        self.workers = max(1, workers or default_workers())
        self._pool: Any = None

    @property
    def description(self) -> str:
        """The number of worker processes, for the messages."""
        return f"{self.workers} local worker process{'es' if self.workers > 1 else ''}" \
            if self.workers > 1 else "this process"

    def _get_pool(self, n: int) -> Any:
        if self._pool is None:
            import multiprocessing  # deferred: 6 ms of --help's start-up; only a pool needs it

            ctx = multiprocessing.get_context("spawn")
            self._pool = ctx.Pool(n, initializer=_ignore_sigint,
                                  maxtasksperchild=self.MAX_TASKS_PER_CHILD)
        return self._pool

    def imap_unordered(self, fn: Callable[[Any], Any], items: Iterable[Any],
                       on_error: Callable[[Any, BaseException], Any] | None = None
                       ) -> Iterator[Any]:
        """``fn(item)`` for every item, results as they finish (``fn`` should not raise)."""
        items = list(items)
        if not items:
            return
        if self.workers == 1 or len(items) == 1:
            for it in items:
                yield fn(it)
            return
        pool = self._get_pool(min(self.workers, len(items)))
        yield from pool.imap_unordered(fn, items, chunksize=1)

    def map(self, fn: Callable[[Any], Any], items: Iterable[Any]) -> list[Any]:
        """``fn(item)`` for every item, in order."""
        items = list(items)
        if self.workers == 1 or len(items) <= 1:
            return [fn(it) for it in items]
        return list(self._get_pool(min(self.workers, len(items))).map(fn, items, chunksize=1))

    def close(self, cancel: bool = False) -> None:
        """Stop the pool (``cancel``: at once, dropping the runs in flight)."""
        if self._pool is not None:
            if cancel:
                self._pool.terminate()
            else:
                self._pool.close()
            self._pool.join()
            self._pool = None

    def __enter__(self) -> LocalExecutor:
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        self.close(cancel=exc_type is not None)
