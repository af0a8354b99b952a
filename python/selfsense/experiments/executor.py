"""A pluggable executor for seeded trials: serial, local processes, or a Dask cluster.

Every task carries its own seed (see :class:`Trial` and :func:`trials`), so a trial's
result depends only on the task, never on which worker ran it, in which order, or how
many workers there were: serial, a process pool and a Dask cluster give identical
results (``tests/test_experiments.py`` checks this bit for bit).

``run_trials(fn, tasks)`` returns ``[fn(t) for t in tasks]`` in task order. Executors:

* ``"local"``: serial, in this process (debugging, profiling, reference results);
* ``"process"`` (the default): a :class:`concurrent.futures.ProcessPoolExecutor` with one
  worker per core, started with ``forkserver`` (the Rust core's thread pools do not survive
  ``fork``); ``fn`` and the tasks must be picklable (module-level functions);
* ``"dask"``: a Dask distributed client on ``scheduler`` (an address such as
  ``"tcp://10.0.0.5:8786"``, a ``distributed.Client`` or a cluster object); without a
  scheduler, a ``distributed.LocalCluster`` with ``workers`` processes is started and
  closed again. Needs the optional extra ``selfsense[dask]``;
* any :class:`concurrent.futures.Executor` instance (used as is, not shut down).

A `rich` progress bar shows completed trials (``progress=False`` for quiet runs).
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing as mp
import os
import time
import zlib
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

from selfsense.errors import ParameterError

__all__ = ["Trial", "trials", "trial_seed", "run_trials", "default_workers"]


def trial_seed(base_seed: int, *key: Any) -> int:
    """A 63-bit seed derived from ``base_seed`` and a key, stable across processes and runs.

    Parameters
    ----------
    base_seed : int
        Seed of the whole sweep.
    *key
        Anything with a stable ``repr`` (condition names, numbers, the trial index).

    Returns
    -------
    int
        ``SeedSequence((base_seed, crc32(repr(key))))``'s first 63-bit word: independent
        streams for distinct keys, the same seed for the same key (Python's ``hash`` is
        salted per process and would not do).
    """
    import numpy as np

    h = zlib.crc32(repr(key).encode())
    return int(
        np.random.SeedSequence([int(base_seed) & 0xFFFFFFFF, h]).generate_state(2, np.uint64)[0]
        >> np.uint64(1)
    )


@dataclass(frozen=True)
class Trial:
    """One seeded trial: what to run, with which parameters, under which seed.

    Attributes
    ----------
    key : tuple
        Identifies the trial in the sweep (e.g. ``("peano", "freq", 2.0, 3)``).
    params : dict
        Keyword arguments of the trial function.
    seed : int
        The trial's own noise seed.
    """

    key: tuple
    params: dict = field(default_factory=dict)
    seed: int = 0


def trials(
    conditions: Iterable[tuple[tuple, dict]], n_trials: int, base_seed: int = 0
) -> list[Trial]:
    """Expand conditions into ``n_trials`` seeded trials each.

    Parameters
    ----------
    conditions : iterable of (key, params)
        Each condition's key (a tuple) and trial-function keywords.
    n_trials : int
        Repetitions per condition.
    base_seed : int
        Seed of the sweep; each trial's seed is :func:`trial_seed` of it and the trial's key.

    Returns
    -------
    list of Trial
        Condition-major order; the key is the condition's key plus the trial index.
    """
    out = []
    for key, params in conditions:
        for i in range(int(n_trials)):
            k = tuple(key) + (i,)
            out.append(Trial(k, dict(params), trial_seed(base_seed, *k)))
    return out


def default_workers() -> int:
    """Cores available to this process (``os.sched_getaffinity`` where it exists)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


class _Bar:
    """A rich progress bar, or nothing."""

    def __init__(self, total: int, desc: str, enabled: bool):
        self._p = None
        if enabled and total:
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )

            self._p = Progress(
                TextColumn("{task.description}"),
                BarColumn(),
                MofNCompleteColumn(),
                TimeElapsedColumn(),
                TimeRemainingColumn(),
                transient=False,
            )
            self._p.start()
            self._task = self._p.add_task(desc, total=total)

    def advance(self) -> None:
        if self._p is not None:
            self._p.advance(self._task)

    def close(self) -> None:
        if self._p is not None:
            self._p.stop()


def _dask_client(scheduler: Any, workers: int | None):
    """(client, close_client, cluster_to_close) for a scheduler address, client or cluster."""
    try:
        import distributed
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError(
            "executor='dask' needs dask.distributed: pip install 'selfsense[dask]' "
            "(or pip install dask distributed)"
        ) from e
    if scheduler is None:
        cluster = distributed.LocalCluster(
            n_workers=workers or default_workers(),
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
        )
        return distributed.Client(cluster), True, cluster
    if isinstance(scheduler, distributed.Client):
        return scheduler, False, None
    return (
        distributed.Client(
            scheduler if hasattr(scheduler, "scheduler_address") else str(scheduler)
        ),
        True,
        None,
    )


def run_trials(
    fn: Callable[[Any], Any],
    tasks: Sequence[Any],
    executor: str | cf.Executor | None = None,
    workers: int | None = None,
    progress: bool = True,
    scheduler: Any = None,
    desc: str = "trials",
) -> list[Any]:
    """Run ``fn`` on every task and return the results in task order.

    Parameters
    ----------
    fn : callable
        ``fn(task) -> result``; a module-level function for the process and Dask executors.
        It must draw all randomness from the task's own seed.
    tasks : sequence
        Picklable tasks (e.g. :class:`Trial`).
    executor : {"local", "process", "dask"} or concurrent.futures.Executor, optional
        Where to run (see the module docstring). Default: ``"dask"`` when ``scheduler`` is
        given, else ``"process"``.
    workers : int, optional
        Processes for ``"process"`` (default: every available core) or for the local
        Dask cluster started when ``executor="dask"`` has no scheduler.
    progress : bool
        Show a rich progress bar.
    scheduler : str or distributed.Client or cluster, optional
        Dask scheduler address, client or cluster.
    desc : str
        Label of the progress bar.

    Returns
    -------
    list
        ``[fn(t) for t in tasks]``, whichever executor ran them.

    Raises
    ------
    ValueError
        Unknown executor name.
    ImportError
        ``"dask"`` without dask.distributed installed.
    """
    tasks = list(tasks)
    if executor is None:
        executor = "dask" if scheduler is not None else "process"
    bar = _Bar(len(tasks), desc, progress)
    out: list[Any] = [None] * len(tasks)
    try:
        if executor == "local" or (executor == "process" and (workers == 1 or len(tasks) <= 1)):
            for i, t in enumerate(tasks):
                out[i] = fn(t)
                bar.advance()
        elif executor == "process":
            n = min(workers or default_workers(), len(tasks))
            with cf.ProcessPoolExecutor(
                max_workers=n, mp_context=mp.get_context("forkserver")
            ) as pool:
                _drain(pool, fn, tasks, out, bar)
        elif executor == "dask":
            client, close_client, cluster = _dask_client(scheduler, workers)
            try:
                import distributed

                futs = client.map(fn, tasks, pure=False)
                index = {f.key: i for i, f in enumerate(futs)}
                for f in distributed.as_completed(futs):
                    out[index[f.key]] = f.result()
                    bar.advance()
            finally:
                if close_client:
                    client.close()
                if cluster is not None:
                    cluster.close()
        elif isinstance(executor, cf.Executor):
            _drain(executor, fn, tasks, out, bar)
        else:
            raise ParameterError(
                f"executor must be 'local', 'process', 'dask' or an Executor, got {executor!r}",
                parameter="executor",
                value=executor,
            )
    finally:
        bar.close()
    return out


def timed_trials(
    fn: Callable[[Any], Any],
    tasks: Sequence[Any],
    executor: str | cf.Executor | None,
    workers: int | None,
    progress: bool,
    scheduler: Any,
    desc: str,
) -> tuple[list[Any], float]:
    """:func:`run_trials` and its wall time, s (for the experiments' ``wall_s``)."""
    t0 = time.perf_counter()
    res = run_trials(
        fn,
        tasks,
        executor=executor,
        workers=workers,
        progress=progress,
        scheduler=scheduler,
        desc=desc,
    )
    return res, time.perf_counter() - t0


def _drain(pool: cf.Executor, fn: Callable, tasks: list, out: list, bar: _Bar) -> None:
    futs = {pool.submit(fn, t): i for i, t in enumerate(tasks)}
    for f in cf.as_completed(futs):
        out[futs[f]] = f.result()
        bar.advance()
