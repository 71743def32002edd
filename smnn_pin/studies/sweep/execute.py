"""Running a sweep: executors (local processes or Dask) and :func:`run_sweep`.

An executor runs a list of tasks and reports progress as each finishes:
:class:`LocalExecutor` in this process or in spawned worker processes,
:class:`DaskExecutor` on a ``dask.distributed`` cluster; :func:`make_executor`
picks one from ``"local"``, a scheduler address or a ``Client``.
:func:`run_sweep` expands a sweep, checks its options early, plans the tasks,
runs them on an executor and gathers the rows into a :class:`SweepResult`.
"""

from __future__ import annotations

import json
import os
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from typing import Any, Callable, Sequence

from ...exceptions import ConfigurationError, OptionalDependencyError, SmnnPinError
from .spec import Run, Sweep
from .tasks import MAX_BATCH, Task, _robot_cache, plan, run_task


class SchedulerError(SmnnPinError):
    """The Dask scheduler could not be reached or a task failed on the cluster."""


Progress = Callable[[int], None]


class LocalExecutor:
    """Runs tasks on this machine: in this process, or in worker processes.

    Args:
        workers: Worker processes (default: the cores; 1 runs in this process).
        threads: Threads per batch (default: 1 with several workers, else the cores).
    """

    def __init__(self, workers: int | None = None, threads: int | None = None):
        from ...batch import default_threads

        cores = default_threads()
        self.workers = cores if workers is None else int(workers)
        if self.workers < 1:
            raise ConfigurationError(f"workers must be >= 1, got {workers}")
        self.threads = (1 if self.workers > 1 else cores) if threads is None else int(threads)
        if self.threads < 1:
            raise ConfigurationError(f"threads must be >= 1, got {threads}")

    @property
    def slots(self) -> int:
        """Tasks run at once."""
        return self.workers

    def describe(self) -> str:
        """One line for logs."""
        return f"local: {self.workers} process(es) x {self.threads} thread(s)"

    def map(self, tasks: Sequence[Task], progress: Progress) -> list[list[dict[str, Any]]]:
        """Run every task; call ``progress(n_runs)`` as each finishes; results in task order."""
        if self.workers == 1 or len(tasks) == 1:
            out = []
            for task in tasks:
                out.append(run_task(task))
                progress(len(task.runs))
            return out
        import multiprocessing

        results: dict[int, list[dict[str, Any]]] = {}
        ctx = multiprocessing.get_context("spawn")  # no fork of a process with OpenMP threads
        # libgomp reads OMP_WAIT_POLICY when a worker imports Pinocchio: with threaded batches,
        # passive waiting keeps idle OpenMP threads from spinning against the other workers.
        saved = os.environ.get("OMP_WAIT_POLICY")
        if self.threads > 1 and saved is None:
            os.environ["OMP_WAIT_POLICY"] = "PASSIVE"
        try:
            with ProcessPoolExecutor(max_workers=min(self.workers, len(tasks)), mp_context=ctx) as pool:
                pending = {pool.submit(run_task, task): i for i, task in enumerate(tasks)}
                while pending:
                    done, _ = wait(pending, return_when=FIRST_COMPLETED)
                    for fut in done:
                        i = pending.pop(fut)
                        results[i] = fut.result()
                        progress(len(tasks[i].runs))
        finally:
            if saved is None:
                os.environ.pop("OMP_WAIT_POLICY", None)
        return [results[i] for i in range(len(tasks))]


def _distributed() -> Any:
    try:
        import distributed
    except ImportError as err:
        raise OptionalDependencyError("distributed", "Sweeps on a Dask cluster", "dask") from err
    return distributed


class DaskExecutor:
    """Sends tasks to a Dask distributed cluster and gathers their rows.

    The workers need smnn_pin installed (the same version as here).

    Args:
        client: A ``distributed.Client``, or the scheduler's address (``tcp://HOST:PORT``).
        threads: Threads per batch on a worker (default 1: one task per worker thread).
        timeout: How long to try to reach the scheduler at an address [s].

    Raises:
        OptionalDependencyError: dask.distributed is not installed.
        SchedulerError: The scheduler cannot be reached.
    """

    def __init__(self, client: Any, threads: int = 1, timeout: float = 20.0):
        distributed = _distributed()
        self._own = isinstance(client, str)
        if self._own:
            try:
                client = distributed.Client(client, timeout=f"{timeout}s")
            except (OSError, TimeoutError, ValueError) as err:
                raise SchedulerError(f"Cannot reach the Dask scheduler at {client}: {err}") from err
        self.client = client
        self.threads = int(threads)

    @property
    def slots(self) -> int:
        """Worker threads of the cluster."""
        return max(1, sum(self.client.nthreads().values()))

    def describe(self) -> str:
        """One line for logs."""
        return f"dask: {self.client.scheduler_info()['address']} ({self.slots} worker thread(s))"

    def map(self, tasks: Sequence[Task], progress: Progress) -> list[list[dict[str, Any]]]:
        """Submit every task; call ``progress(n_runs)`` as each finishes; results in task order."""
        distributed = _distributed()
        futures = [self.client.submit(run_task, task, pure=False) for task in tasks]
        index = {fut.key: i for i, fut in enumerate(futures)}
        results: dict[int, list[dict[str, Any]]] = {}
        try:
            for fut in distributed.as_completed(futures):
                i = index[fut.key]
                results[i] = fut.result()
                progress(len(tasks[i].runs))
        except SmnnPinError:
            raise
        except Exception as err:  # a worker died or the task raised something unexpected
            raise SchedulerError(f"A sweep task failed on the Dask cluster: {err!r}") from err
        finally:
            for fut in futures:
                fut.release()
        return [results[i] for i in range(len(tasks))]

    def close(self) -> None:
        """Close the client if this executor opened it."""
        if self._own:
            self.client.close()


def make_executor(executor: Any = None, *, workers: int | None = None, threads: int | None = None) -> Any:
    """An executor from None/"local" (local), a ``tcp://`` address or a ``distributed.Client``."""
    if executor is None or executor == "local":
        return LocalExecutor(workers, threads)
    if isinstance(executor, (LocalExecutor, DaskExecutor)):
        return executor
    if isinstance(executor, str):
        if "://" not in executor:
            raise ConfigurationError(
                f'Unknown executor "{executor}"; use "local", a scheduler address tcp://HOST:PORT or a Client'
            )
        return DaskExecutor(executor, threads or 1)
    if type(executor).__name__ == "Client":
        return DaskExecutor(executor, threads or 1)
    raise ConfigurationError(f"Unknown executor {executor!r}; use 'local', 'tcp://HOST:PORT' or a Client")


@dataclass
class SweepResult:
    """The table of a sweep (a row per run, in run order) and what produced it."""

    sweep: Sweep
    rows: list[dict[str, Any]]
    executor: str = ""
    wall_time_s: float = 0.0

    @property
    def columns(self) -> list[str]:
        """Columns in a stable order: the first row's, then new ones as they appear."""
        cols: dict[str, None] = {}
        for row in self.rows:
            cols.update(dict.fromkeys(row))
        return list(cols)

    def column(self, name: str) -> list[Any]:
        """One column (missing entries as None)."""
        return [row.get(name) for row in self.rows]


def run_sweep(
    sweep: Sweep,
    executor: Any = None,
    *,
    workers: int | None = None,
    threads: int | None = None,
    batch_size: int = MAX_BATCH,
    progress: bool = True,
) -> SweepResult:
    """Run every run of a sweep and gather the table.

    Args:
        sweep: The sweep.
        executor: None or ``"local"`` (this machine), ``"tcp://HOST:PORT"``
            (a Dask scheduler), a ``distributed.Client``, or an executor object.
        workers: Local worker processes (default: the cores).
        threads: Threads per batch (default: see :class:`LocalExecutor`, 1 on Dask).
        batch_size: Largest lockstep batch.
        progress: Show a progress bar over runs (tqdm, on stderr).

    Returns:
        The table.
    """
    from tqdm import tqdm

    runs = sweep.runs()
    _validate(runs)
    ex = make_executor(executor, workers=workers, threads=threads)
    try:
        described = ex.describe()
        tasks = plan(runs, slots=ex.slots, batch_size=batch_size, threads=ex.threads)
        start = time.perf_counter()
        with tqdm(total=len(runs), unit="run", disable=not progress, desc="sweep", smoothing=0) as bar:
            parts = ex.map(tasks, bar.update)
        wall = time.perf_counter() - start
    finally:
        if isinstance(ex, DaskExecutor):
            ex.close()
    rows = sorted((row for part in parts for row in part), key=lambda r: r["run"])
    return SweepResult(sweep, rows, described, wall)


def _validate(runs: Sequence[Run]) -> None:
    """Build one scenario per distinct (robot, controller, options) here, so bad options fail early."""
    seen = set()
    robots = _robot_cache()
    from ...scenario import build

    for run in runs:
        sc = run.scenario
        key = (sc.robot, sc.controller, json.dumps(sc.controller_options, sort_keys=True, default=str))
        if key in seen:
            continue
        seen.add(key)
        try:
            build(sc, robot=robots.robot(sc))
        except ConfigurationError as err:
            raise ConfigurationError(f"Sweep run {run.run} ({run.values}): {err}") from err
