"""Where the studies' parallel work runs: the local process pool, or a Dask cluster.

``flexlink robustness`` and ``flexlink compare`` hand out their closed loops through
:class:`WorkPool`::

    with WorkPool(cluster, workers=None, initializer=_init, initargs=(c, p)) as pool:
        results = pool.map(_run_one, jobs, chunksize=8, progress=progress)

* ``cluster`` None: a :class:`concurrent.futures.ProcessPoolExecutor` on the local cores (the
  default, as before);
* ``"local:N"``: a Dask ``LocalCluster`` of N single-threaded worker processes on this machine
  (to try a cluster without one);
* ``"tcp://HOST:PORT"``: the Dask scheduler there, with the workers it has (started with
  ``dask scheduler`` and ``dask worker tcp://HOST:PORT`` on machines that have this package
  installed: the tasks name the package's functions, and cloudpickle sends them by reference;
  the parameters travel with the tasks, so the configs need not be on the workers).

The results come back in the order of the jobs whichever runs them, and a job's result depends
only on the job (every Monte Carlo sample carries its own seed), so the pool, a LocalCluster and
a remote cluster give identical studies. On a cluster the jobs go as chunks (tasks); a worker's
process runs the ``initializer`` once per set of ``initargs`` before its first chunk (a restarted
worker again); Dask re-runs the chunks of a worker that is lost; Ctrl-C cancels what is left.
"""

from __future__ import annotations

import hashlib
import multiprocessing
import os
import pickle
import threading
from concurrent.futures import ProcessPoolExecutor
from typing import Callable, Iterable, Sequence

from flexlink_control.core.errors import ConfigError, FlexlinkError

__all__ = ["WorkPool", "parse_cluster"]

#: initializer keys this worker process has run (the Dask path's once-per-process rule)
_DONE: set = set()


def _safe_context():
    """The pool's start method: fork (fast) from a single-threaded process; forkserver from one
    with threads (a process with ROS nodes: the middleware's threads hold locks and state a forked
    child inherits half-made; a worker forked beside them crashed in its garbage collector).
    """
    if threading.active_count() > 1:
        return multiprocessing.get_context("forkserver")
    return None


def parse_cluster(text: str | None) -> tuple[str, object]:
    """``("pool", None)``, ``("local", N)`` or ``("address", "tcp://...")`` from ``--cluster``.

    Parameters
    ----------
    text : str, optional
        The --cluster option.
    """
    if text is None or text == "":
        return "pool", None
    if text.startswith("local:"):
        n = text[len("local:") :]
        if not n.isdigit() or int(n) < 1:
            raise ConfigError(f"--cluster local:N needs a worker count N >= 1; got {text!r}")
        return "local", int(n)
    if text.startswith(("tcp://", "tls://", "ucx://", "inproc://")):
        return "address", text
    raise ConfigError(
        f"--cluster must be local:N or a scheduler address such as tcp://HOST:8786; got {text!r}"
    )


def _run_chunk(fn: Callable, init: Callable | None, initargs: tuple, key: str, chunk: list):
    """One task on a Dask worker: the initializer once per process and initargs, then the jobs."""
    if init is not None and key not in _DONE:
        init(*initargs)
        _DONE.add(key)
    return [fn(j) for j in chunk]


class WorkPool:
    """The local process pool, or a Dask cluster (:func:`parse_cluster`), behind one ``map``.

    Parameters
    ----------
    cluster : str, optional
        Where to run: None for the local pool, local:N or a scheduler's address
        (:func:`parse_cluster`).
    workers : int, optional
        The local pool's processes (default: the cores).
    initializer : callable, optional
        Run once in every worker before its first job.
    initargs : tuple
        The initializer's arguments.
    """

    def __init__(
        self,
        cluster: str | None = None,
        *,
        workers: int | None = None,
        initializer: Callable | None = None,
        initargs: tuple = (),
    ) -> None:
        self.kind, self.arg = parse_cluster(cluster)
        if workers is not None and workers < 1:
            raise ConfigError(f"--workers must be >= 1; got {workers}")
        self._workers = workers
        self.initializer, self.initargs = initializer, tuple(initargs)
        self._ex = self._client = self._cluster = None

    # ------------------------------------------------------------------ lifecycle
    def __enter__(self) -> "WorkPool":
        """Start the pool (or connect to the cluster)."""
        if self.kind == "pool":
            self._ex = ProcessPoolExecutor(
                max_workers=self.workers,
                mp_context=_safe_context(),
                initializer=self.initializer,
                initargs=self.initargs,
            )
            return self
        try:
            from distributed import Client, LocalCluster
        except ImportError:  # pragma: no cover - pinned in requirements.txt
            raise FlexlinkError(
                "--cluster needs dask's distributed: pip install distributed"
            ) from None
        if self.kind == "local":
            import dask

            # the workers' statistical profiler samples every thread's stack every 10 ms, and
            # their event loops wake every 20-500 ms for monitors: with pure-Python tasks each
            # wake takes the interpreter lock from the task (bench/bench_cluster.py measures it)
            dask.config.set(
                {
                    "distributed.worker.profile.enabled": False,
                    "distributed.admin.tick.interval": "1s",
                    "distributed.admin.system-monitor.interval": "5s",
                    "distributed.worker.memory.monitor-interval": "1s",
                }
            )
            self._cluster = LocalCluster(
                n_workers=int(self.arg),
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                silence_logs=40,  # logging.ERROR: a re-run after a lost worker is not news
            )
            self._client = Client(self._cluster)
        else:
            try:
                self._client = Client(str(self.arg), timeout=10)
            except OSError as exc:
                raise FlexlinkError(
                    f"cannot reach the Dask scheduler at {self.arg}: {exc}"
                ) from None
        return self

    def __exit__(self, *exc) -> None:
        """Stop the pool's workers (a cluster's are left running)."""
        if self._ex is not None:
            self._ex.shutdown(wait=True, cancel_futures=True)
        if self._client is not None:
            self._client.close()
        if self._cluster is not None:
            self._cluster.close()

    @property
    def workers(self) -> int:
        """The number of workers the work is spread over."""
        if self._client is not None:
            return max(len(self._client.scheduler_info().get("workers", {})), 1)
        if self.kind == "local":
            return int(self.arg)
        return self._workers or os.cpu_count() or 1

    @property
    def where(self) -> str:
        """Where it runs, in words (for the reports)."""
        if self.kind == "pool":
            return f"local process pool of {self.workers}"
        if self.kind == "local":
            return f"Dask LocalCluster of {self.arg} workers"
        return f"Dask cluster at {self.arg} ({self.workers} workers)"

    # ------------------------------------------------------------------ work
    def map(
        self,
        fn: Callable,
        jobs: Iterable,
        *,
        chunksize: int = 1,
        progress: Callable[[int, int], None] | None = None,
    ) -> list:
        """``[fn(j) for j in jobs]``, in parallel, in the jobs' order; ``progress(done, total)``
        after every finished job (pool) or chunk (cluster).

        Parameters
        ----------
        fn : callable
            The job's function (picklable).
        jobs : iterable
            Its arguments, one per job.
        chunksize : int
            Jobs sent together to a worker.
        progress : callable, optional
            Called with (done, total).
        """
        jobs = list(jobs)
        n = len(jobs)
        chunksize = max(int(chunksize), 1)
        if self._ex is not None:
            out = []
            for r in self._ex.map(fn, jobs, chunksize=chunksize):
                out.append(r)
                if progress is not None:
                    progress(len(out), n)
            return out
        return self._map_dask(fn, jobs, chunksize, progress)

    def _map_dask(self, fn, jobs: Sequence, chunksize: int, progress) -> list:
        from distributed import as_completed

        key = hashlib.sha1(
            pickle.dumps((getattr(self.initializer, "__qualname__", None), self.initargs))
        ).hexdigest()
        chunks = [list(jobs[i : i + chunksize]) for i in range(0, len(jobs), chunksize)]
        futures = [
            self._client.submit(
                _run_chunk, fn, self.initializer, self.initargs, key, c, pure=False
            )
            for c in chunks
        ]
        index = {f.key: i for i, f in enumerate(futures)}
        parts: list = [None] * len(chunks)
        done = 0
        try:
            for fut in as_completed(futures):
                i = index[fut.key]
                parts[i] = fut.result()
                done += len(chunks[i])
                if progress is not None:
                    progress(done, len(jobs))
        except BaseException:
            self._client.cancel(futures)  # Ctrl-C or a failed task: leave no worker busy
            raise
        return [r for p in parts for r in p]
