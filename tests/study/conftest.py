"""A real Dask cluster on the loopback interface for the study tests: ``dask scheduler`` and
``dask worker --nthreads 1`` started as subprocesses of the test (no nanny, so that killing a
worker's process loses it for good), never a mock."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

BIN = Path(sys.executable).parent


class LoopbackCluster:
    """A scheduler on 127.0.0.1 (random port) and its workers, each a subprocess with its log
    in ``folder``."""

    def __init__(self, folder: Path):
        self.folder = folder
        self.sched_file = folder / "scheduler.json"
        self.procs: list[subprocess.Popen] = []
        self.workers: list[subprocess.Popen] = []
        self.logs: list[Path] = []
        self.scheduler = self._start(
            [str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", "0",
             "--no-dashboard", "--scheduler-file", str(self.sched_file)], "scheduler")
        deadline = time.time() + 90
        while not self.sched_file.is_file() and time.time() < deadline:
            if self.scheduler.poll() is not None:
                raise RuntimeError((folder / "scheduler.log").read_text())
            time.sleep(0.1)
        time.sleep(0.2)
        self.address = json.loads(self.sched_file.read_text())["address"]

    def _start(self, cmd: list[str], name: str) -> subprocess.Popen:
        log = self.folder / f"{name}.log"
        p = subprocess.Popen(cmd, stdout=open(log, "w"), stderr=subprocess.STDOUT,
                             cwd=self.folder, start_new_session=True)
        self.procs.append(p)
        self.logs.append(log)
        return p

    def add_worker(self, nthreads: int = 1) -> subprocess.Popen:
        i = len(self.workers)
        w = self._start([str(BIN / "dask"), "worker", self.address, "--nthreads", str(nthreads),
                         "--no-nanny", "--no-dashboard", "--host", "127.0.0.1",
                         "--local-directory", str(self.folder / f"w{i}"),
                         "--memory-limit", "0"], f"worker{i}")
        self.workers.append(w)
        return w

    def wait_for_workers(self, n: int, timeout: float = 120) -> None:
        from distributed import Client

        with Client(self.address, timeout=60, set_as_default=False) as c:
            c.wait_for_workers(n, timeout=timeout)

    def worker_log(self, w: subprocess.Popen) -> str:
        return (self.folder / f"worker{self.workers.index(w)}.log").read_text()

    def close(self) -> None:
        for p in reversed(self.procs):
            if p.poll() is None:
                try:
                    os.killpg(p.pid, signal.SIGTERM)
                except ProcessLookupError:
                    pass
        for p in self.procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()


@pytest.fixture
def loopback_cluster(tmp_path):
    """``make(n_workers, nthreads)`` -> a started :class:`LoopbackCluster`; all stopped after."""
    made: list[LoopbackCluster] = []

    def make(n_workers: int = 2, nthreads: int = 1) -> LoopbackCluster:
        folder = tmp_path / f"cluster{len(made)}"
        folder.mkdir()
        c = LoopbackCluster(folder)
        made.append(c)
        for _ in range(n_workers):
            c.add_worker(nthreads)
        c.wait_for_workers(n_workers)
        return c

    yield make
    for c in made:
        c.close()
