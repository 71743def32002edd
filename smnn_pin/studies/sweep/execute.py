"""Running a sweep: executors (local processes or Dask), streamed parts, resume, interrupts.

An executor runs tasks and hands each task's rows back as it finishes:
:class:`LocalExecutor` in this process or in spawned worker processes,
:class:`DaskExecutor` on a ``dask.distributed`` cluster; :func:`make_executor`
picks one from ``"local"``, a scheduler address or a ``Client``.

:func:`run_sweep` expands a sweep, checks its options early, plans the tasks
(:func:`~smnn_pin.studies.sweep.tasks.plan`) and feeds them to the executor in
pieces sized to finish in about :data:`PIECE_SECONDS` (measured as the sweep
goes), so that an interrupt loses little running work. With ``out``, every
finished piece is written at once as a Parquet part
(:mod:`~smnn_pin.studies.sweep.store`), ``resume=True`` runs only the runs
whose ids have no row yet or only a row with an error (a run that raised is
tried again; one that diverged is a result and is kept), and the table, summary
and plots are built from the parts. On SIGINT or SIGTERM it kills its workers, writes the table and summary
of what finished and raises :class:`~smnn_pin.exceptions.Interrupted` with the
count kept and the way to resume.

A run that raises gets a row with its error (``diverged`` true, ``error`` the
exception) and the sweep goes on; every row has a ``run_id`` (a hash of its
scenario) and an ``error`` column (empty when the run ran).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import sys
import time
from collections import deque
from concurrent.futures import FIRST_COMPLETED, Future, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable, Iterator, Sequence

from ...exceptions import ConfigurationError, OptionalDependencyError, SmnnPinError
from ..interrupts import as_interrupted, shielded, sigterm_raises, worker_pool
from .spec import Run, Sweep
from .tasks import MAX_BATCH, Task, _robot_cache, plan, run_task


class SchedulerError(SmnnPinError):
    """The Dask scheduler could not be reached, a task failed on the cluster, or a local worker died."""


Progress = Callable[[int], None]
#: Called with a finished task and its rows (in this process, as each finishes).
OnDone = Callable[[Task, list[dict[str, Any]]], None]

#: Target wall time of one piece of work [s]: what an interrupt may throw away per worker.
PIECE_SECONDS = 5.0
#: Runs per piece before the sweep has measured how long a run takes.
FIRST_PIECE = 2


def _error_row(run: Run, err: BaseException, mode: str) -> dict[str, Any]:
    row: dict[str, Any] = {"run": run.run, **run.values}
    row.setdefault("controller", run.scenario.controller)
    row.setdefault("seed", run.scenario.seed)
    row.update(mode=mode, diverged=True, divergence="error", t_end=float("nan"))
    row["error"] = f"{type(err).__name__}: {err}".splitlines()[0]
    return row


def run_piece(task: Task) -> tuple[list[dict[str, Any]], float]:
    """Run a task (what executors call, here or on a worker); its rows and its wall time [s].

    If the task raises, its runs are run one by one, and each run that raises
    gets a row with its error instead of metrics.
    """
    start = time.perf_counter()
    try:
        rows = run_task(task)
    except Exception:
        rows = []
        for run in task.runs:
            try:
                rows.extend(run_task(replace(task, runs=(run,), batch=False)))
            except Exception as err:
                rows.append(_error_row(run, err, "batch" if task.batch else "single"))
    for row in rows:
        row.setdefault("error", "")
    return rows, time.perf_counter() - start


class _Feeder:
    """Cuts the planned tasks into pieces that take about ``seconds`` each.

    The time per run is measured per planned task (its runs share a robot,
    horizon, Ts and h): the first pieces have :data:`FIRST_PIECE` runs, later
    ones as many as fit in ``seconds`` (growing at most fourfold a step). Pieces
    of a planned task run the same way (batched or not) as the task; a run's
    row does not depend on the batch it ran in.
    """

    def __init__(self, tasks: Sequence[Task], seconds: float, batch_size: int):
        self.queue = deque((i, t, list(t.runs)) for i, t in enumerate(tasks))
        self.seconds = seconds
        self.batch_size = batch_size
        self.size: dict[int, int] = {}  # planned task -> runs per piece
        self.group: dict[int, int] = {}  # id(piece) -> planned task

    def __bool__(self) -> bool:
        return bool(self.queue)

    def next(self) -> Task:
        i, task, runs = self.queue[0]
        n = self.size.get(i, FIRST_PIECE) if math.isfinite(self.seconds) else len(runs)
        piece, rest = runs[:n], runs[n:]
        if rest:
            self.queue[0] = (i, task, rest)
        else:
            self.queue.popleft()
        out = replace(task, runs=tuple(piece))
        self.group[id(out)] = i
        return out

    def done(self, task: Task, seconds: float) -> None:
        i = self.group.pop(id(task), -1)
        if not math.isfinite(self.seconds):  # whole tasks: nothing to size
            return
        per_run = max(seconds, 1e-6) / len(task.runs)
        old = self.size.get(i, FIRST_PIECE)
        self.size[i] = max(1, min(self.batch_size, int(self.seconds / per_run), 4 * old))


class LocalExecutor:
    """Runs tasks on this machine: in this process, or in worker processes.

    The workers ignore SIGINT and die with this process: on Ctrl-C or SIGTERM
    this process kills them and keeps what finished.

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
        self._pool: Any = None

    @contextlib.contextmanager
    def session(self) -> Iterator[None]:
        """Keep one worker pool for every :meth:`run` and :meth:`map` inside the block.

        For callers that run many small rounds (a tuner): the workers start once (and
        keep their robot caches), and a signal never falls in a worker start-up.
        """
        if self.workers == 1 or self._pool is not None:
            yield
            return
        with self._omp_passive(), worker_pool(self.workers) as pool:
            self._pool = pool
            try:
                yield
            finally:
                self._pool = None

    @contextlib.contextmanager
    def _omp_passive(self) -> Iterator[None]:
        # libgomp reads OMP_WAIT_POLICY when a worker imports Pinocchio: with threaded batches,
        # passive waiting keeps idle OpenMP threads from spinning against the other workers.
        saved = os.environ.get("OMP_WAIT_POLICY")
        if self.threads > 1 and saved is None:
            os.environ["OMP_WAIT_POLICY"] = "PASSIVE"
        try:
            yield
        finally:
            if saved is None:
                os.environ.pop("OMP_WAIT_POLICY", None)

    @property
    def slots(self) -> int:
        """Tasks run at once."""
        return self.workers

    def describe(self) -> str:
        """One line for logs."""
        return f"local: {self.workers} process(es) x {self.threads} thread(s)"

    def run(self, feeder: _Feeder, on_done: OnDone) -> None:
        """Run every piece the feeder gives; ``on_done(task, rows)`` as each finishes."""
        if self.workers == 1:
            while feeder:
                task = feeder.next()
                rows, seconds = run_piece(task)
                feeder.done(task, seconds)
                on_done(task, rows)
            return
        if self._pool is not None:
            self._drive(self._pool, feeder, on_done)
            return
        with self._omp_passive(), worker_pool(self.workers) as pool:
            self._drive(pool, feeder, on_done)

    def _drive(self, pool: Any, feeder: _Feeder, on_done: OnDone) -> None:
        pending: dict[Future[Any], Task] = {}
        try:
            while feeder or pending:
                while feeder and len(pending) < self.workers + 1:
                    task = feeder.next()
                    pending[pool.submit(run_piece, task)] = task
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    task = pending.pop(fut)
                    rows, seconds = fut.result()
                    feeder.done(task, seconds)
                    on_done(task, rows)
        except BrokenProcessPool as err:  # a worker killed (OOM killer, kill -9) or crashed:
            # seen by a result, or by the next submit if the pool broke in between
            raise SchedulerError(f"A local worker process died ({err})") from err

    def map(self, tasks: Sequence[Task], progress: Progress) -> list[list[dict[str, Any]]]:
        """Run every task whole; call ``progress(n_runs)`` as each finishes; results in task order."""
        return _map(self, tasks, progress)


def _map(ex: Any, tasks: Sequence[Task], progress: Progress) -> list[list[dict[str, Any]]]:
    results: dict[int, list[dict[str, Any]]] = {}

    def done(task: Task, rows: list[dict[str, Any]]) -> None:
        results[task.runs[0].run] = rows
        progress(len(task.runs))

    ex.run(_Feeder(tasks, math.inf, MAX_BATCH), done)
    return [results[t.runs[0].run] for t in tasks]


def _distributed() -> Any:
    try:
        import distributed
    except ImportError as err:
        raise OptionalDependencyError("distributed", "Sweeps on a Dask cluster", "dask") from err
    return distributed


class DaskExecutor:
    """Sends tasks to a Dask distributed cluster and gathers their rows.

    The workers need smnn_pin installed (the same version as here). A task on a
    worker that dies is rerun on another by Dask (the scheduler's own
    resilience, up to its ``allowed-failures``); a task that raises is retried
    ``retries`` times.

    Args:
        client: A ``distributed.Client``, or the scheduler's address (``tcp://HOST:PORT``).
        threads: Threads per batch on a worker (default 1: one task per worker thread).
        timeout: How long to try to reach the scheduler at an address [s].
        retries: Retries of a task that raised (Dask's ``submit(retries=...)``).

    Raises:
        OptionalDependencyError: dask.distributed is not installed.
        SchedulerError: The scheduler cannot be reached.
    """

    def __init__(self, client: Any, threads: int = 1, timeout: float = 20.0, retries: int = 2):
        distributed = _distributed()
        self._own = isinstance(client, str)
        if self._own:
            try:
                client = distributed.Client(client, timeout=f"{timeout}s")
            except (OSError, TimeoutError, ValueError) as err:
                raise SchedulerError(f"Cannot reach the Dask scheduler at {client}: {err}") from err
        self.client = client
        self.threads = int(threads)
        self.retries = int(retries)

    @property
    def slots(self) -> int:
        """Worker threads of the cluster."""
        return max(1, sum(self.client.nthreads().values()))

    def describe(self) -> str:
        """One line for logs."""
        return f"dask: {self.client.scheduler_info()['address']} ({self.slots} worker thread(s))"

    def run(self, feeder: _Feeder, on_done: OnDone) -> None:
        """Submit pieces (two per worker thread in flight); ``on_done(task, rows)`` as each finishes."""
        distributed = _distributed()
        pending: dict[str, tuple[Any, Task]] = {}
        queue = distributed.as_completed()

        def submit() -> None:
            while feeder and len(pending) < 2 * self.slots:
                task = feeder.next()
                fut = self.client.submit(run_piece, task, pure=False, retries=self.retries)
                pending[fut.key] = (fut, task)
                queue.add(fut)

        try:
            submit()
            while pending:
                fut = next(queue)
                _, task = pending.pop(fut.key)
                rows, seconds = fut.result()
                fut.release()
                feeder.done(task, seconds)
                on_done(task, rows)
                submit()
        except SmnnPinError:
            raise
        except Exception as err:  # a task failed on every retry, or the cluster went away
            raise SchedulerError(f"A sweep task failed on the Dask cluster: {err!r}") from err
        finally:
            if pending:
                futures = [f for f, _ in pending.values()]
                try:
                    self.client.cancel(futures)
                except Exception:  # the cluster may be gone; nothing more to stop
                    pass

    def map(self, tasks: Sequence[Task], progress: Progress) -> list[list[dict[str, Any]]]:
        """Submit every task whole; call ``progress(n_runs)`` as each finishes; results in task order."""
        return _map(self, tasks, progress)

    @contextlib.contextmanager
    def session(self) -> Iterator[None]:
        """Nothing to keep: the cluster's workers live on (:meth:`LocalExecutor.session`)."""
        yield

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
    """The table of a sweep (a row per run, in run order) and what produced it.

    Attributes:
        sweep: The sweep.
        rows: The rows of the runs that finished, in run order.
        executor: What ran them.
        wall_time_s: Wall time of this call [s].
        resumed: Rows found on disk at the start (``resume=True``).
        paths: Files written (with ``out``).
        complete: Every run of the sweep has a row.
    """

    sweep: Sweep
    rows: list[dict[str, Any]]
    executor: str = ""
    wall_time_s: float = 0.0
    resumed: int = 0
    paths: dict[str, Path] = field(default_factory=dict)
    complete: bool = True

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
    out: str | Path | None = None,
    resume: bool = False,
    plots: bool = True,
    piece_seconds: float = PIECE_SECONDS,
    resume_hint: str | None = None,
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
        out: Folder to stream the finished rows to (Parquet parts, see
            :mod:`~smnn_pin.studies.sweep.store`) and to write the outputs in
            (:func:`~smnn_pin.studies.sweep.outputs.write_outputs`). It must be
            new or empty unless ``resume``.
        resume: Reuse the rows already in ``out`` (same sweep only) and run the rest,
            the runs whose row is an error included.
        plots: Write the PNG plots into ``out``.
        piece_seconds: Target wall time of one piece of work [s] (with ``out``;
            without it, nothing is streamed and the planned tasks run whole).
        resume_hint: How to resume, for the interrupt message (default: this call).

    Returns:
        The table.

    Raises:
        ConfigurationError: Bad options; ``out`` not writable, not empty without
            ``resume``, or holding another sweep.
        Interrupted: SIGINT or SIGTERM; with ``out``, the table and summary of
            the finished runs were written first.
    """
    from tqdm import tqdm

    from . import store

    runs = sweep.runs()
    ids = [store.run_id(r) for r in runs]
    if resume and out is None:
        raise ConfigurationError("resume=True needs the sweep's output folder (out=...)")
    if batch_size < 1:
        raise ConfigurationError(f"batch_size must be >= 1, got {batch_size}")
    _validate(runs)  # before the folder is touched: a bad option leaves nothing behind
    out = None if out is None else Path(out)
    parts = store.PartStore(out) if out is not None else None
    sid = store.prepare(out, sweep, resume) if out is not None else ""
    done: dict[int, dict[str, Any]] = {}
    if parts is not None and resume:
        stored, notes = parts.read(sid)
        for note in notes:
            print(f"smnn-pin sweep: {note}", file=sys.stderr)
        done = store.select(stored, runs, ids)
        retry = sorted(n for n, row in done.items() if row.get("error"))
        if retry:
            print(
                f"smnn-pin sweep: {len(retry)} run(s) with an error row run again (run {retry[0]}: "
                f"{done[retry[0]]['error']})",
                file=sys.stderr,
            )
            for n in retry:
                del done[n]
    resumed = len(done)
    todo = [r for r in runs if r.run not in done]
    start = time.perf_counter()
    described = ""
    bar = tqdm(total=len(runs), initial=resumed, unit="run", disable=not progress, desc="sweep", smoothing=0)

    def on_done(task: Task, rows: list[dict[str, Any]]) -> None:
        rows = [{"run": r["run"], "run_id": ids[r["run"]], **r} for r in rows]
        if parts is not None:
            parts.write(rows, sid)
        for row in rows:
            done[row["run"]] = row
        bar.update(len(task.runs))

    try:
        with sigterm_raises():
            try:
                if todo:
                    ex = make_executor(executor, workers=workers, threads=threads)
                    try:
                        described = ex.describe()
                        tasks = plan(
                            todo,
                            slots=ex.slots,
                            batch_size=batch_size,
                            threads=ex.threads,
                            robustness=sweep.robustness,
                        )
                        seconds = piece_seconds if out is not None else math.inf  # nothing to stream
                        ex.run(_Feeder(tasks, seconds, batch_size), on_done)
                    finally:
                        if isinstance(ex, DaskExecutor):
                            ex.close()
                bar.close()
                return _finish(sweep, runs, ids, done, parts, out, described, start, resumed, plots, sid)
            except SchedulerError as err:  # the executor is lost: keep what finished, say how to go on
                if out is None:
                    raise
                with shielded():
                    bar.close()
                    kept = _finish(sweep, runs, ids, done, parts, out, described, start, resumed, False, sid)
                    hint = resume_hint or f"run_sweep(..., out={str(out)!r}, resume=True)"
                    raise SchedulerError(
                        f"{err}; {len(kept.rows)} of {len(runs)} runs kept in {out}; resume with: {hint}"
                    ) from err
            except KeyboardInterrupt as err:
                with shielded():
                    bar.close()
                    interrupted = as_interrupted(err)
                    kept = _finish(sweep, runs, ids, done, parts, out, described, start, resumed, False, sid)
                    hint = resume_hint or f"run_sweep(..., out={str(out)!r}, resume=True)"
                    name = "SIGINT" if interrupted.signum == 2 else "SIGTERM"
                    where = (
                        f"; table and summary in {out}; resume with: {hint}"
                        if out is not None
                        else " (no out folder: nothing written)"
                    )
                    interrupted.message = (
                        f"sweep interrupted by {name}: {len(kept.rows)} of {len(runs)} runs kept{where}"
                    )
                    interrupted.args = (interrupted.message,)
                raise interrupted from None
    finally:
        bar.close()


def _finish(
    sweep: Sweep,
    runs: Sequence[Run],
    ids: Sequence[str],
    done: dict[int, dict[str, Any]],
    parts: Any,
    out: Path | None,
    described: str,
    start: float,
    resumed: int,
    plots: bool,
    sid: str,
) -> SweepResult:
    """The result from the rows (read back from the parts when there are parts), files written."""
    from .outputs import write_outputs

    rows = [done[n] for n in sorted(done)]
    if parts is not None:
        from . import store

        stored, notes = parts.read(sid)
        for note in notes:
            print(f"smnn-pin sweep: {note}", file=sys.stderr)
        by_run = store.select(stored, runs, ids)
        rows = [by_run[n] for n in sorted(by_run)]
    result = SweepResult(
        sweep,
        rows,
        described or "nothing to run",
        time.perf_counter() - start,
        resumed=resumed,
        complete=len(rows) == sweep.size,
    )
    if out is not None:
        result.paths = write_outputs(result, out, plots=plots and bool(rows), sweep_id=sid)
    return result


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
