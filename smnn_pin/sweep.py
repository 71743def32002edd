"""Sweeps: a base scenario and axes to vary, expanded to runs, run in batches, tabulated.

A :class:`Sweep` is a base :class:`~smnn_pin.scenario.Scenario` plus named
axes (``seed``, ``payload``, ``friction_scale``, ``controller``, ...; see
:data:`AXES`); its runs are the Cartesian product of the axes, in axis order.
:func:`run_sweep` groups the runs into lockstep batches (:mod:`smnn_pin.batch`;
runs the batch engine does not vectorise are run alone, and the table says so
in its ``mode`` column), sends them to an executor, and gathers one table with
a row per run:

* the run's number, its axis values, its controller and seed, ``mode``;
* per phase i (the intervals between the scenario's payload and disturbance
  times, whether or not the event changes anything; for the paper [0, 2),
  [2, 6), [6, 10]): ``rms_e_p{i}`` (RMS over joints of the per-joint RMS error)
  and ``max_e_p{i}`` (largest |e| over joints), and the per-joint values
  ``..._j{j}``; the same over the whole run: ``rms_e``, ``max_e``;
* ``rms_tau``, ``peak_tau``, ``chattering`` (RMS over joints, max over joints,
  mean over joints of the per-joint values) and per joint;
* ``eps_end``: the SMNN bound eps at the end of the run (eps(10) for a 10 s
  horizon; empty for controllers without one);
* ``diverged``, ``divergence``, ``t_end``, ``wall_time_s`` (a batch member's is
  its share of the batch's loop time).

Executors: :class:`LocalExecutor` (default; worker processes on this machine,
no server) and :class:`DaskExecutor` (a ``dask.distributed`` cluster:
``--scheduler tcp://HOST:PORT`` or a ``Client``). Every row depends only on its
run, never on which batch, process or machine ran it, so the table is the same
whichever executor produced it (except ``wall_time_s``). On machines of
different CPU types the BLAS kernels may round differently, and the chaotic
SMNN runs then differ (their statistics do not).

Outputs of :func:`write_outputs`: ``runs.csv`` (pandas reads it), ``summary.md``
and ``summary.json`` (per controller, and per controller and axis value: run
count, failures, median and 5th/95th percentiles over the runs that did not
diverge), ``sweep.json`` (the sweep), and plots: ``rms_error_by_controller.png``
and ``rms_error_vs_<axis>.png`` for each numeric axis (e.g. payload).
"""

from __future__ import annotations

import argparse
import csv
import itertools
import json
import math
import os
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence

import numpy as np

from .exceptions import ConfigurationError, OptionalDependencyError, SimulationDiverged, SmnnPinError
from .scenario import Scenario

#: Largest batch (members advanced in lockstep).
MAX_BATCH = 256


class SchedulerError(SmnnPinError):
    """The Dask scheduler could not be reached or a task failed on the cluster."""


@dataclass(frozen=True)
class AxisSpec:
    """What an axis name means.

    Attributes:
        target: Scenario field it sets, or ``option:NAME`` for a controller option.
        kind: ``int``, ``float`` or ``str`` (the type of each value).
        doc: One line for help texts.
        label: Plot axis label (with the unit).
    """

    target: str
    kind: str
    doc: str
    label: str = ""


#: The axes a sweep can vary.
AXES: dict[str, AxisSpec] = {
    "controller": AxisSpec(
        "controller", "str", "controller registry names (ct, smnn, nn, smnn:practical, ...)"
    ),
    "seed": AxisSpec("seed", "int", "seeds (NN initialisation); a:b is range(a, b)"),
    "payload": AxisSpec("payload_mass", "float", "payload added at payload time [kg]", "payload [kg]"),
    "payload_fraction": AxisSpec(
        "payload_fraction", "float", "generic rule: payload / robot mass", "payload / robot mass"
    ),
    "payload_time": AxisSpec("payload_time", "float", "when the payload is added [s]", "payload time [s]"),
    "friction_scale": AxisSpec(
        "friction_scale", "float", "factor on the Case 2 friction", "friction / Case 2 friction"
    ),
    "disturbance_scale": AxisSpec(
        "disturbance_scale",
        "float",
        "factor on the disturbance amplitude",
        "disturbance / rule's disturbance",
    ),
    "disturbance_time": AxisSpec(
        "disturbance_time", "float", "when the disturbance starts [s]", "disturbance time [s]"
    ),
    "case": AxisSpec("case", "int", "1 (no friction) or 2 (friction)", "case"),
    "reference": AxisSpec("reference", "str", "sinusoid, triangle or constant"),
    "robot": AxisSpec("robot", "str", "robot names or URDF paths"),
    "amplitude": AxisSpec("amplitude", "float", "reference amplitude [rad]", "reference amplitude [rad]"),
    "ts": AxisSpec("ts", "float", "controller period [s]", "Ts [s]"),
    "substep": AxisSpec("substep", "float", "RK4 step [s]", "RK4 step h [s]"),
    "torque_limit": AxisSpec("torque_limit", "float", "plant torque limit [N m]", "torque limit [N m]"),
    "lam": AxisSpec("option:lam", "float", "controller bandwidth lam [1/s]", "lam [1/s]"),
    "hidden": AxisSpec("option:hidden", "int", "SMNN hidden neurons", "hidden neurons"),
    "torque_map": AxisSpec("option:torque_map", "str", "SMNN torque map: nominal or identity"),
}

#: Metrics summarised (median, 5th/95th percentiles) besides the per-phase RMS errors.
SUMMARY_METRICS = ("rms_e", "max_e", "rms_tau", "peak_tau", "chattering", "eps_end")


# --------------------------------------------------------------------- model
@dataclass(frozen=True)
class Run:
    """One run of a sweep: its number, axis values and scenario."""

    run: int
    values: dict[str, Any]
    scenario: Scenario


def _check_value(axis: str, spec: AxisSpec, value: Any) -> Any:
    if spec.kind == "int":
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
            if isinstance(value, (float, np.floating)) and float(value).is_integer():
                return int(value)
            raise ConfigurationError(f'Axis "{axis}" takes integers, got {value!r}')
        return int(value)
    if spec.kind == "float":
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
            raise ConfigurationError(f'Axis "{axis}" takes numbers, got {value!r}')
        if not math.isfinite(float(value)):
            raise ConfigurationError(f'Axis "{axis}" takes finite numbers, got {value!r}')
        return float(value)
    if not isinstance(value, str) or not value:
        raise ConfigurationError(f'Axis "{axis}" takes names, got {value!r}')
    return value


@dataclass(frozen=True)
class Sweep:
    """A base scenario and the axes to vary.

    Args:
        base: The scenario every run starts from.
        axes: Axis name -> values, in the order the product is taken
            (the last axis varies fastest). Names: :data:`AXES`.

    Raises:
        ConfigurationError: Unknown axis (lists the valid ones), no values,
            a value of the wrong type, duplicates, or an unknown controller.
    """

    base: Scenario
    axes: dict[str, tuple[Any, ...]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        from .controllers import REGISTRY

        checked: dict[str, tuple[Any, ...]] = {}
        for axis, values in dict(self.axes).items():
            if axis not in AXES:
                raise ConfigurationError(f'Unknown sweep axis "{axis}"; valid axes: {sorted(AXES)}')
            if isinstance(values, (str, bytes)) or not isinstance(values, Iterable):
                raise ConfigurationError(f'Axis "{axis}" needs a sequence of values, got {values!r}')
            vals = tuple(_check_value(axis, AXES[axis], v) for v in values)
            if not vals:
                raise ConfigurationError(f'Axis "{axis}" has no values')
            dup = sorted({repr(v) for v in vals if vals.count(v) > 1})
            if dup:
                raise ConfigurationError(f'Axis "{axis}" repeats values: {", ".join(dup)}')
            if axis == "controller":
                unknown = [v for v in vals if v not in REGISTRY]
                if unknown:
                    raise ConfigurationError(
                        f"Unknown controller(s) {unknown} on the controller axis; "
                        f"valid controllers: {sorted(REGISTRY)}"
                    )
            checked[axis] = vals
        object.__setattr__(self, "axes", checked)
        if self.base.controller not in REGISTRY and "controller" not in checked:
            raise ConfigurationError(
                f'Unknown controller "{self.base.controller}"; valid controllers: {sorted(REGISTRY)}'
            )

    @property
    def size(self) -> int:
        """Number of runs."""
        return math.prod(len(v) for v in self.axes.values())

    def runs(self) -> list[Run]:
        """The runs, numbered from 0 in product order.

        Raises:
            ConfigurationError: A combination the scenario refuses (e.g. case 3).
        """
        names = list(self.axes)
        out = []
        for i, combo in enumerate(itertools.product(*self.axes.values())):
            values = dict(zip(names, combo))
            fields: dict[str, Any] = {}
            options = dict(self.base.controller_options)
            for axis, val in values.items():
                target = AXES[axis].target
                if target.startswith("option:"):
                    options[target[7:]] = val
                else:
                    fields[target] = val
            fields["controller_options"] = options
            try:
                scenario = self.base.with_(**fields)
            except ConfigurationError as err:
                raise ConfigurationError(f"Sweep run {i} ({values}): {err}") from err
            out.append(Run(i, values, scenario))
        return out

    def to_dict(self) -> dict[str, Any]:
        """Plain-data form, for ``sweep.json``."""
        return {
            "base": self.base.to_dict(),
            "axes": {k: list(v) for k, v in self.axes.items()},
            "runs": self.size,
        }


def parse_values(axis: str, text: str) -> list[Any]:
    """Parse a CLI axis value list: ``a,b,c``; integer axes also take ``a:b[:step]`` (range).

    Raises:
        ConfigurationError: Unknown axis or values that do not parse.
    """
    if axis not in AXES:
        raise ConfigurationError(f'Unknown sweep axis "{axis}"; valid axes: {sorted(AXES)}')
    kind = AXES[axis].kind
    out: list[Any] = []
    for item in (x.strip() for x in text.split(",")):
        if not item:
            continue
        if kind == "int" and ":" in item:
            parts = item.split(":")
            try:
                nums = [int(p) for p in parts]
            except ValueError as err:
                raise ConfigurationError(
                    f'Axis "{axis}": bad range "{item}" (expected a:b or a:b:step)'
                ) from err
            if len(nums) not in (2, 3) or (len(nums) == 3 and nums[2] <= 0) or nums[1] <= nums[0]:
                raise ConfigurationError(
                    f'Axis "{axis}": bad range "{item}" (expected a:b or a:b:step with a < b, step > 0)'
                )
            out.extend(range(*nums))
            continue
        try:
            out.append(int(item) if kind == "int" else float(item) if kind == "float" else item)
        except ValueError as err:
            raise ConfigurationError(
                f'Axis "{axis}": "{item}" is not {"an integer" if kind == "int" else "a number"}'
            ) from err
    if not out:
        raise ConfigurationError(f'Axis "{axis}" has no values in "{text}"')
    return out


# ---------------------------------------------------------------------- rows
def phase_bounds(scenario: Scenario) -> list[float]:
    """The table's phases: 0, the payload and disturbance times inside the horizon, the horizon."""
    times = {float(t) for t in (scenario.payload_time, scenario.disturbance_time) if t is not None}
    inner = sorted(t for t in times if 0.0 < t < scenario.horizon)
    return [0.0, *inner, float(scenario.horizon)]


def _num(x: Any) -> float:
    return float("nan") if x is None else float(x)


def _rms_over(values: Sequence[float]) -> float:
    arr = np.array([_num(v) for v in values])
    return float(np.sqrt(np.mean(arr**2))) if arr.size else float("nan")


def _max_over(values: Sequence[float]) -> float:
    arr = np.array([_num(v) for v in values])
    return float(np.max(arr)) if arr.size and not np.all(np.isnan(arr)) else float("nan")


def make_row(run: Run, metrics: Mapping[str, Any], whole: Mapping[str, Any], mode: str) -> dict[str, Any]:
    """The table row of a run from its metrics.

    Args:
        run: The run.
        metrics: :func:`~smnn_pin.metrics.compute_metrics` with the run's
            :func:`phase_bounds`.
        whole: The same with the whole run as one phase (``[0, horizon]``).
        mode: ``batch`` or ``single`` (how it was run).

    Returns:
        Column name -> value (see the module docstring).
    """
    sc = run.scenario
    row: dict[str, Any] = {"run": run.run}
    row.update(run.values)
    row.setdefault("controller", sc.controller)
    row.setdefault("seed", sc.seed)
    row["mode"] = mode
    row["phases"] = "|".join(f"{p['t0']:g}-{p['t1']:g}" for p in metrics["phases"])
    for i, ph in enumerate(metrics["phases"]):
        row[f"rms_e_p{i}"] = _rms_over(ph["rms_error"])
        row[f"max_e_p{i}"] = _max_over(ph["max_abs_error"])
    whole_phase = whole["phases"][0]
    row["rms_e"] = _rms_over(whole_phase["rms_error"])
    row["max_e"] = _max_over(whole_phase["max_abs_error"])
    row["rms_tau"] = _rms_over(metrics["rms_torque"])
    row["peak_tau"] = _max_over(metrics["peak_torque"])
    chat = [_num(c) for c in metrics["chattering"]]
    row["chattering"] = float(np.mean(chat)) if chat else float("nan")
    row["eps_end"] = float(metrics["eps_final"]) if "eps_final" in metrics else float("nan")
    row["diverged"] = bool(metrics["diverged"])
    row["divergence"] = metrics["divergence"] or ""
    row["t_end"] = float(metrics["t_end"])
    for i, ph in enumerate(metrics["phases"]):
        for j, (r, m) in enumerate(zip(ph["rms_error"], ph["max_abs_error"])):
            row[f"rms_e_p{i}_j{j}"] = _num(r)
            row[f"max_e_p{i}_j{j}"] = _num(m)
    for name, key in (("rms_tau", "rms_torque"), ("peak_tau", "peak_torque"), ("chattering", "chattering")):
        for j, val in enumerate(metrics[key]):
            row[f"{name}_j{j}"] = _num(val)
    row["wall_time_s"] = float(metrics["wall_time_s"])
    return row


# --------------------------------------------------------------------- tasks
@dataclass(frozen=True)
class Task:
    """A unit of work for an executor: runs to do as one batch (or one by one).

    Attributes:
        runs: The runs.
        batch: Run them in lockstep (members the engine cannot vectorise still run alone).
        threads: Threads of the batched ABA calls.
    """

    runs: tuple[Run, ...]
    batch: bool = True
    threads: int = 1


_ROBOTS: Any = None  # one robot cache per process (worker processes keep theirs between tasks)


def _robot_cache() -> Any:
    global _ROBOTS
    if _ROBOTS is None:
        from .batch import RobotCache

        _ROBOTS = RobotCache()
    return _ROBOTS


def _rows_of(run: Run, result: Any, mode: str) -> dict[str, Any]:
    from .metrics import compute_metrics

    metrics = compute_metrics(result, phase_bounds(run.scenario))
    whole = compute_metrics(result, [0.0, float(run.scenario.horizon)])
    return make_row(run, metrics, whole, mode)


def _single_row(run: Run, robots: Any, built: Any = None) -> dict[str, Any]:
    """A run done alone (``scenario.run`` with the cached robot)."""
    from .scenario import run as run_scenario
    from .simulate import simulate

    sc = run.scenario
    if getattr(sc, "sensor", None) is not None:  # the sensor set-up lives in scenario.run
        return _rows_of(run, run_scenario(sc), "single")
    built = built or robots.build(sc)
    try:
        result = simulate(
            built.plant, built.controller, built.reference, horizon=sc.horizon, ts=sc.ts, substep=sc.substep
        )
    except SimulationDiverged as err:
        if err.result is None:
            raise
        result = err.result
    return _rows_of(run, result, "single")


def run_task(task: Task) -> list[dict[str, Any]]:
    """Run a task and return its table rows (what executors call, here or on a worker)."""
    from .batch import simulate_batch, unbatchable_reason

    robots = _robot_cache()
    rows = []
    members = []
    for run in task.runs:
        built = robots.build(run.scenario) if task.batch else None
        if built is not None and unbatchable_reason(run.scenario, built) is None:
            members.append((run, built))
        else:
            rows.append(_single_row(run, robots, built))
    if members:
        results = simulate_batch([b for _, b in members], threads=task.threads, robots=robots)
        rows.extend(_rows_of(run, res.record, "batch") for (run, _), res in zip(members, results))
    return sorted(rows, key=lambda r: r["run"])


def plan(runs: Sequence[Run], *, slots: int = 1, batch_size: int = MAX_BATCH, threads: int = 1) -> list[Task]:
    """Cut the runs into tasks: lockstep batches of compatible runs, the rest alone.

    Runs that may share a batch (same robot, horizon, Ts, h, and a controller the
    batch engine vectorises) are cut into batches of at most ``batch_size``, and
    into at least ``slots`` batches when there are enough runs, so that every
    executor slot gets work. The others are grouped by robot into small tasks
    of single runs.

    Args:
        runs: The runs.
        slots: How many tasks the executor runs at once.
        batch_size: Largest batch.
        threads: Threads per batch (for its batched ABA calls).

    Returns:
        The tasks, in run order of their first run.
    """
    from .batch import batch_key, unbatchable_reason

    if batch_size < 1:
        raise ConfigurationError(f"batch_size must be >= 1, got {batch_size}")
    groups: dict[tuple[Any, ...], list[Run]] = {}
    singles: dict[tuple[Any, ...], list[Run]] = {}
    for run in runs:
        key = batch_key(run.scenario)
        if unbatchable_reason(run.scenario) is None:
            groups.setdefault(key, []).append(run)
        else:
            singles.setdefault(key[:3], []).append(run)
    tasks = []
    for members in groups.values():
        n_tasks = max(math.ceil(len(members) / batch_size), min(slots, len(members) // 8 or 1))
        size = math.ceil(len(members) / n_tasks)
        for i in range(0, len(members), size):
            tasks.append(Task(tuple(members[i : i + size]), True, threads))
    for members in singles.values():
        size = max(1, min(8, math.ceil(len(members) / (2 * slots))))
        for i in range(0, len(members), size):
            tasks.append(Task(tuple(members[i : i + size]), False, threads))
    return sorted(tasks, key=lambda t: t.runs[0].run)


# ----------------------------------------------------------------- executors
Progress = Callable[[int], None]


class LocalExecutor:
    """Runs tasks on this machine: in this process, or in worker processes.

    Args:
        workers: Worker processes (default: the cores; 1 runs in this process).
        threads: Threads per batch (default: 1 with several workers, else the cores).
    """

    def __init__(self, workers: int | None = None, threads: int | None = None):
        from .batch import default_threads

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


# -------------------------------------------------------------------- result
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
    from .scenario import build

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


# ------------------------------------------------------------------- summary
def _stats(values: Sequence[float]) -> dict[str, float | None]:
    arr = np.array([v for v in values if v is not None and math.isfinite(v)], dtype=float)
    if not arr.size:
        return {"median": None, "p5": None, "p95": None}
    p5, med, p95 = np.percentile(arr, [5, 50, 95])
    return {"median": float(med), "p5": float(p5), "p95": float(p95)}


def _metric_names(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    phases = sorted({k for row in rows for k in row if k.startswith("rms_e_p") and "_j" not in k})
    return [SUMMARY_METRICS[0], *phases, *SUMMARY_METRICS[1:]]


def summarize_rows(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Summary statistics of a run group: counts, failures, median and 5/95 % of each metric."""
    ok = [r for r in rows if not r["diverged"]]
    out: dict[str, Any] = {"runs": len(rows), "failed": len(rows) - len(ok)}
    for name in _metric_names(rows):
        out[name] = _stats([r.get(name) for r in ok])  # type: ignore[misc]
    return out


def summarize(result: SweepResult) -> dict[str, Any]:
    """Per controller, and per controller and value of each other axis (stats over non-diverged runs)."""
    rows = result.rows
    controllers = list(dict.fromkeys(r["controller"] for r in rows))
    summary: dict[str, Any] = {
        "sweep": result.sweep.to_dict(),
        "statistics": "median and 5th/95th percentiles over the runs that did not diverge",
        "by_controller": {c: summarize_rows([r for r in rows if r["controller"] == c]) for c in controllers},
        "by_axis": {},
    }
    for axis, values in result.sweep.axes.items():
        if axis == "controller":
            continue
        summary["by_axis"][axis] = [
            {"value": val, "controller": c, **summarize_rows(sel)}
            for val in values
            for c in controllers
            if (sel := [r for r in rows if r["controller"] == c and r.get(axis) == val])
        ]
    return summary


def _fmt(x: float | None) -> str:
    if x is None:
        return "-"
    return f"{x:.3g}"


def _cell(stats: Mapping[str, Any]) -> str:
    if stats["median"] is None:
        return "-"
    return f"{_fmt(stats['median'])} [{_fmt(stats['p5'])}, {_fmt(stats['p95'])}]"


def summary_markdown(summary: Mapping[str, Any]) -> str:
    """The summary as markdown tables (one per axis, and one per controller)."""
    first = next(iter(summary["by_controller"].values()), None)
    metrics = [k for k in (first or {}) if k not in ("runs", "failed")]
    head = ["runs", "failed", *metrics]
    sw = summary["sweep"]
    lines = [
        "# Sweep summary",
        "",
        f"{sw['runs']} runs; axes: "
        + ", ".join(f"{k} ({len(v)})" for k, v in sw["axes"].items())
        + ". Cells: median [5th, 95th percentile] over the runs that did not diverge; "
        "e in rad (or m), torques in N m.",
        "",
        "## Per controller",
        "",
        "| controller | " + " | ".join(head) + " |",
        "|" + "---|" * (len(head) + 1),
    ]
    for ctrl, st in summary["by_controller"].items():
        cells = [str(st["runs"]), str(st["failed"]), *(_cell(st[m]) for m in metrics)]
        lines.append(f"| {ctrl} | " + " | ".join(cells) + " |")
    for axis, entries in summary["by_axis"].items():
        if axis == "seed":  # one run per seed and controller (or few): the table would be the runs
            lines += ["", "Per seed: see `summary.json` (`by_axis.seed`) and `runs.csv`."]
            continue
        lines += ["", f"## Per {axis}", "", f"| {axis} | controller | " + " | ".join(head) + " |"]
        lines.append("|" + "---|" * (len(head) + 2))
        for st in entries:
            cells = [str(st["runs"]), str(st["failed"]), *(_cell(st[m]) for m in metrics)]
            lines.append(f"| {st['value']} | {st['controller']} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------- outputs
def _csv_value(x: Any) -> Any:
    if isinstance(x, float):
        return "" if math.isnan(x) else repr(x)
    return x


def write_table(result: SweepResult, path: Path) -> Path:
    """Write the table as CSV (``pandas.read_csv`` reads it; NaN as empty)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=result.columns, restval="")
        writer.writeheader()
        for row in result.rows:
            writer.writerow({k: _csv_value(v) for k, v in row.items()})
    return path


def read_table(path: Path) -> list[dict[str, Any]]:
    """Read a table written by :func:`write_table` back (numbers as float/int, flags as bool)."""
    rows = []
    with Path(path).open(newline="") as fh:
        for raw in csv.DictReader(fh):
            row: dict[str, Any] = {}
            for k, v in raw.items():
                row[k] = _parse_cell(k, v)
            rows.append(row)
    return rows


def _parse_cell(key: str, text: str) -> Any:
    if key == "diverged":
        return text == "True"
    if key in ("run", "seed", "case", "hidden"):
        return int(text)
    if text == "":
        return float("nan") if key not in ("divergence", "mode", "phases") else ""
    try:
        return float(text)
    except ValueError:
        return text


def write_outputs(result: SweepResult, out: Path, plots: bool = True) -> dict[str, Path]:
    """Write ``runs.csv``, ``summary.md``, ``summary.json``, ``sweep.json`` and the plots into ``out``."""
    from .results import write_json

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"table": write_table(result, out / "runs.csv")}
    summary = summarize(result)
    paths["summary_md"] = out / "summary.md"
    paths["summary_md"].write_text(summary_markdown(summary))
    paths["summary_json"] = out / "summary.json"
    write_json(paths["summary_json"], summary)
    paths["sweep"] = out / "sweep.json"
    write_json(
        paths["sweep"],
        {**result.sweep.to_dict(), "executor": result.executor, "wall_time_s": result.wall_time_s},
    )
    if plots:
        for name, fig in figures(result).items():
            paths[name] = out / f"{name}.png"
            fig.savefig(paths[name], dpi=100)
    return paths


# --------------------------------------------------------------------- plots
def _numeric_axes(sweep: Sweep) -> list[str]:
    return [
        a for a, v in sweep.axes.items() if AXES[a].kind in ("int", "float") and a != "seed" and len(v) > 1
    ]


def figures(result: SweepResult) -> dict[str, Any]:
    """The sweep's figures (bare matplotlib Figures, Agg): name -> Figure.

    ``rms_error_by_controller``: the distribution of the whole-run RMS error per
    controller (box and points, log scale); ``rms_error_vs_<axis>``: median and
    5-95 % band of the RMS error per controller against each numeric axis.
    """
    from matplotlib.figure import Figure

    rows = result.rows
    controllers = list(dict.fromkeys(r["controller"] for r in rows))
    figs: dict[str, Any] = {}
    fig = Figure(figsize=(6.4, 4.0), layout="constrained")
    ax = fig.add_subplot()
    data, labels = [], []
    rng = np.random.default_rng(0)
    for i, c in enumerate(controllers):
        sel = [r for r in rows if r["controller"] == c]
        vals = np.array([r["rms_e"] for r in sel if not r["diverged"] and math.isfinite(r["rms_e"])])
        failed = sum(r["diverged"] for r in sel)
        data.append(vals if vals.size else np.array([np.nan]))
        labels.append(f"{c}\n{len(sel)} runs" + (f", {failed} diverged" if failed else ""))
        if vals.size:
            ax.plot(i + 1 + rng.uniform(-0.12, 0.12, vals.size), vals, ".", color="0.3", alpha=0.5, ms=3)
    ax.boxplot(data, showfliers=False, widths=0.5)
    ax.set_xticks(range(1, len(labels) + 1), labels)
    ax.set_yscale("log")
    ax.set_ylabel("RMS tracking error over the run [rad]")
    ax.set_title(_title(result, "RMS error per controller"), fontsize=10)
    ax.grid(True, axis="y", which="both", alpha=0.3)
    figs["rms_error_by_controller"] = fig
    for axis in _numeric_axes(result.sweep):
        fig = Figure(figsize=(6.4, 4.0), layout="constrained")
        ax = fig.add_subplot()
        xs = list(result.sweep.axes[axis])
        for c in controllers:
            med, lo, hi = [], [], []
            for x in xs:
                st = _stats(
                    [
                        r["rms_e"]
                        for r in rows
                        if r["controller"] == c and r.get(axis) == x and not r["diverged"]
                    ]
                )
                med.append(np.nan if st["median"] is None else st["median"])
                lo.append(np.nan if st["p5"] is None else st["p5"])
                hi.append(np.nan if st["p95"] is None else st["p95"])
            (line,) = ax.plot(xs, med, "o-", label=c)
            ax.fill_between(xs, lo, hi, color=line.get_color(), alpha=0.2)
        ax.set_yscale("log")
        ax.set_xlabel(AXES[axis].label or axis)
        ax.set_ylabel("RMS tracking error over the run [rad]")
        ax.set_title(_title(result, f"RMS error against {axis}: median, 5-95 %"), fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
        figs[f"rms_error_vs_{axis}"] = fig
    return figs


def _title(result: SweepResult, what: str) -> str:
    base = result.sweep.base
    axes = ", ".join(f"{k} x {len(v)}" for k, v in result.sweep.axes.items() if k != "controller")
    return f"{what}\n{base.robot}, case {base.case}, {base.reference}; {len(result.rows)} runs ({axes})"


# ----------------------------------------------------------------------- CLI
#: CLI flags of the axes: flag -> axis name.
AXIS_FLAGS = {
    "--controller": "controller",
    "--seeds": "seed",
    "--payload": "payload",
    "--payload-fraction": "payload_fraction",
    "--friction-scale": "friction_scale",
    "--disturbance-scale": "disturbance_scale",
    "--case": "case",
    "--reference": "reference",
    "--ts": "ts",
    "--lam-axis": "lam",
    "--hidden-axis": "hidden",
}


def sweep_from_args(args: argparse.Namespace) -> Sweep:
    """The sweep described by parsed ``smnn-pin sweep`` flags."""
    from .cli import scenario_from_args

    axes: dict[str, list[Any]] = {}
    for flag, axis in AXIS_FLAGS.items():
        text = getattr(args, flag.lstrip("-").replace("-", "_"))
        if text is not None:
            axes[axis] = parse_values(axis, text)
    values = axes.get("controller", ["ct"])
    base_args = argparse.Namespace(**vars(args))
    base_args.controller = values[0]
    base_args.case = axes.get("case", [1])[0]
    base_args.reference = axes.get("reference", ["sinusoid"])[0]
    base_args.ts = axes.get("ts", [1e-3])[0]
    for axis in ("case", "reference", "ts"):  # a single value is part of the base, not an axis
        if len(axes.get(axis, ())) == 1:
            del axes[axis]
    return Sweep(scenario_from_args(base_args), {k: tuple(v) for k, v in axes.items()})


def cmd_sweep(args: argparse.Namespace) -> int:
    """``smnn-pin sweep``: run the sweep, write the table, summary and plots to --out."""
    sweep = sweep_from_args(args)
    executor = args.scheduler or "local"
    result = run_sweep(
        sweep,
        executor,
        workers=args.workers,
        threads=args.threads,
        batch_size=args.batch_size,
        progress=not args.no_progress,
    )
    paths = write_outputs(result, Path(args.out), plots=not args.no_plots)
    failed = sum(r["diverged"] for r in result.rows)
    print(f"{len(result.rows)} runs ({failed} diverged) in {result.wall_time_s:.1f} s on {result.executor}")
    per_controller = summary_markdown(summarize(result)).split("## Per controller", 1)[1]
    print(per_controller.split("\n## ", 1)[0].strip())
    print("wrote " + ", ".join(str(p) for p in paths.values()))
    return 0


def add_cli(subparsers: Any) -> None:
    """Add ``smnn-pin sweep`` to the CLI."""
    from .cli import add_scenario_arguments

    p = subparsers.add_parser(
        "sweep",
        help="run a base scenario over axes (seeds, payloads, controllers...) in batches; table + summary",
        conflict_handler="resolve",
        description="Expand a base scenario over axes, run in lockstep batches (locally or on a Dask "
        "cluster), write runs.csv, summary.md/json and plots. Comma lists; integer axes take a:b ranges.",
    )
    add_scenario_arguments(p)
    p.add_argument("--controller", default=None, help="axis: controllers, e.g. ct,smnn,smnn:practical")
    p.add_argument("--seeds", default=None, help="axis: seeds, e.g. 0:100 or 0,1,2")
    p.add_argument("--payload", default=None, help="axis: payload masses [kg], e.g. 0,0.5,1,2")
    p.add_argument("--payload-fraction", default=None, help="axis: payload as a fraction of the robot mass")
    p.add_argument("--friction-scale", default=None, help="axis: factors on the Case 2 friction")
    p.add_argument("--disturbance-scale", default=None, help="axis: factors on the disturbance")
    p.add_argument("--case", default=None, help="axis: cases, e.g. 1,2 (default 1)")
    p.add_argument("--reference", default=None, help="axis: references, e.g. sinusoid,triangle")
    p.add_argument("--ts", default=None, help="axis: controller periods [s] (default 0.001)")
    p.add_argument("--lam-axis", default=None, help="axis: lam values [1/s] (scalar per run)")
    p.add_argument("--hidden-axis", default=None, help="axis: SMNN hidden neuron counts")
    p.add_argument(
        "--scheduler", default=None, help="Dask scheduler address tcp://HOST:PORT (default: local)"
    )
    p.add_argument("--workers", type=int, default=None, help="local worker processes (default: the cores)")
    p.add_argument("--threads", type=int, default=None, help="threads per batch (default: 1 per worker)")
    p.add_argument("--batch-size", type=int, default=MAX_BATCH, help=f"largest batch (default {MAX_BATCH})")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-plots", action="store_true", help="no PNG plots")
    p.add_argument("--out", default="out/sweep", help="output folder")
    p.set_defaults(func=cmd_sweep)


__all__ = [
    "AXES",
    "DaskExecutor",
    "LocalExecutor",
    "Run",
    "SchedulerError",
    "Sweep",
    "SweepResult",
    "plan",
    "run_sweep",
    "run_task",
    "summarize",
    "write_outputs",
]
