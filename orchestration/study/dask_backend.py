"""Running a study's tasks on an existing Dask cluster (``--scheduler tcp://HOST:PORT``).

Needs ``dask.distributed`` (the ``[cluster]`` extra) on this machine and on the workers, and the
project installed on every worker (the tasks import ``orchestration``). Each worker must run one
thread (``dask worker tcp://HOST:PORT --nthreads 1``; as many workers per machine as cores):
pythonfmu FMUs share one interpreter per process and threads fight over the GIL, so a worker with
more threads is refused (``allow_threads=True`` only warns).

Every run is one task (``pure=False``, its own key). A worker that dies mid-run (killed, out of
memory) loses its task; the scheduler hands it to another worker (up to Dask's
``distributed.scheduler.allowed-failures``, default 3, then the run is recorded as failed with
Dask's ``KilledWorker`` message). Ctrl-C cancels the tasks not finished.
"""
from __future__ import annotations

import sys
import uuid
from collections.abc import Callable, Iterable, Iterator
from typing import Any

from .local import LocalExecutor
from .spec import StudyError


class DaskExecutor:
    """Tasks on the Dask scheduler at ``address``."""

    def __init__(self, address: str, allow_threads: bool = False, timeout: float = 30.0,
                 warn: Callable[[str], None] | None = None):
        try:
            # deferred: dask.distributed (0.7 s) is optional: only for --scheduler
            from distributed import Client
        except ImportError:
            raise StudyError("--scheduler needs dask.distributed: pip install "
                             "'biplane-cosim[cluster]'") from None
        say = warn or (lambda s: print(f"warning: {s}", file=sys.stderr))
        try:
            self.client = Client(address, timeout=timeout, set_as_default=False)
        except (OSError, TimeoutError) as e:
            raise StudyError(f"--scheduler {address}: cannot connect to the Dask scheduler: "
                             f"{e}") from None
        try:
            self.client.wait_for_workers(1, timeout=timeout)
        except (TimeoutError, OSError):
            self.client.close()
            raise StudyError(f"--scheduler {address}: no Dask worker joined within "
                             f"{timeout:g} s (start some: dask worker {address} --nthreads 1)"
                             ) from None
        threads = self.client.nthreads()
        multi = {a: n for a, n in threads.items() if n > 1}
        if multi:
            text = ("Dask worker(s) with more than one thread: "
                    + ", ".join(f"{a} ({n} threads)" for a, n in sorted(multi.items()))
                    + "; FMU runs need one thread per worker process (start the workers with "
                      "'dask worker ADDRESS --nthreads 1', one per core)")
            if not allow_threads:
                self.client.close()
                raise StudyError(text)
            say(text + "; going on anyway (--allow-threads)")
        self.address = address
        self.workers = len(threads)
        self._futures: list[Any] = []

    @property
    def description(self) -> str:
        """The workers and the scheduler's address, for the messages."""
        return f"{self.workers} Dask worker(s) at {self.address}"

    def imap_unordered(self, fn: Callable[[Any], Any], items: Iterable[Any],
                       on_error: Callable[[Any, BaseException], Any] | None = None
                       ) -> Iterator[Any]:
        """``fn(item)`` on the cluster, results as they finish.

        A task Dask gives up on (its workers kept dying) yields ``on_error(item, exception)`` (or
        raises without it).
        """
        # deferred: dask.distributed (0.7 s) is optional: only for --scheduler
        from distributed import as_completed

        items = list(items)
        tag = uuid.uuid4().hex[:8]
        futs = [self.client.submit(fn, it, key=f"biplane-study-{tag}-{i}", pure=False)
                for i, it in enumerate(items)]
        self._futures = futs
        item_of = {f.key: it for f, it in zip(futs, items)}
        for f in as_completed(futs, loop=self.client.loop):
            try:
                yield f.result()
            except Exception as e:  # noqa: BLE001 - KilledWorker, a lost scheduler, ...
                if on_error is None:
                    raise
                yield on_error(item_of[f.key], e)
            finally:
                f.release()
        self._futures = []

    def map(self, fn: Callable[[Any], Any], items: Iterable[Any]) -> list[Any]:
        """``fn(item)`` on the cluster, in order."""
        items = list(items)
        futs = self.client.map(fn, items, pure=False)
        return list(self.client.gather(futs))

    def close(self, cancel: bool = False) -> None:
        """Close the client; with ``cancel``, cancel the tasks not done first."""
        if cancel and self._futures:
            self.client.cancel(self._futures)
        self._futures = []
        self.client.close()

    def __enter__(self) -> DaskExecutor:
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        self.close(cancel=exc_type is not None)


def make_executor(workers: int | None = None, scheduler: str | None = None,
                  allow_threads: bool = False, warn: Callable[[str], None] | None = None
                  ) -> Any:
    """A :class:`DaskExecutor` for ``scheduler``, else a local pool of ``workers``."""
    if scheduler:
        if workers:
            raise StudyError("give --workers or --scheduler, not both (the Dask cluster's "
                             "workers run the tasks)")
        return DaskExecutor(scheduler, allow_threads=allow_threads, warn=warn)
    return LocalExecutor(workers)
