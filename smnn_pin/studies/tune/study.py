"""The tuning loop: Optuna asks B trials, the sweep engine runs them as one batch, Optuna is told.

:func:`tune` keeps an Optuna study in its output folder (a journal file, or
SQLite), asks trials in lockstep batches (``batch`` trials per executor slot per
round: one :class:`~smnn_pin.studies.sweep.Task` each, run by the sweep's
executors, locally or on Dask), scores them (:mod:`.objective`) and tells
Optuna. ``resume=True`` continues the study in the folder until it holds
``trials`` finished trials; SIGINT/SIGTERM keep every finished trial, mark the
trials that were running as failed and interrupted (a resume asks again), and
raise :class:`~smnn_pin.exceptions.Interrupted`.
"""

from __future__ import annotations

import contextlib
import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator, Mapping, Sequence

import numpy as np

from ...controllers.gains import Gain, check_gains, default_point, gains_to_options, search_space
from ...exceptions import ConfigurationError, Interrupted
from ...scenario import Scenario
from ..interrupts import as_interrupted, shielded, sigterm_raises
from . import objective as obj

#: Name of the Optuna study in the folder.
STUDY_NAME = "smnn-pin-tune"
#: Storage kinds: file names in the folder.
STORAGES = {"journal": "study.journal", "sqlite": "study.db"}
#: Default robustness bound (issue 24's 5 %).
ROBUSTNESS_BOUND = 0.05
#: Default chattering bound: each joint's mean |tau_k - tau_k-1| at most this share of its limit
#: per sample (1 %: at 1 kHz, 10 limits of torque travel per second; a 0.5 Hz sinusoid over
#: the whole range travels 2 per second).
CHATTERING_BOUND = 0.01
#: Default pruning factor (prune a trial sure to end above factor x the best).
PRUNE_FACTOR = 2.0
#: Decision times of the pruner: every PRUNE_EVERY seconds inside the objective's window.
PRUNE_EVERY = 0.5


@dataclass
class TuneResult:
    """What a tune found.

    Attributes:
        out: Its folder.
        controller: The controller tuned.
        best: The best feasible trial (``number``, ``value``, ``gains``), or None.
        default_value: The default gains' objective on the same runs.
        finished: Finished trials (complete, pruned or failed) in the study.
        counts: Trials per state (``complete``, ``pruned``, ``fail``, ``infeasible``).
        wall_time_s: Wall time of this call [s].
        paths: Files written.
        defaults_won: The default gains are feasible and beat every trial (``gains.toml``
            then keeps the defaults: an empty ``[gains]``).
    """

    out: Path
    controller: str
    best: dict[str, Any] | None
    default_value: float
    finished: int
    counts: dict[str, int] = field(default_factory=dict)
    wall_time_s: float = 0.0
    paths: dict[str, Path] = field(default_factory=dict)
    defaults_won: bool = False


def _optuna() -> Any:
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna


def narrowed_space(controller: str, narrow: Mapping[str, tuple[float, float]] | None) -> dict[str, Gain]:
    """The controller's space with some ranges narrowed (``--space NAME=LO:HI``)."""
    from dataclasses import replace

    space = search_space(controller)
    for name, (lo, hi) in (narrow or {}).items():
        if name not in space:
            raise ConfigurationError(
                f'Unknown gain "{name}" in --space for controller "{controller}"; '
                f"its gains: {', '.join(space)}"
            )
        gain = space[name]
        lo, hi = gain.check(lo, "--space"), gain.check(hi, "--space")
        if not lo < hi:
            raise ConfigurationError(f"--space {name}={lo:g}:{hi:g}: the low end must be below the high end")
        space[name] = replace(gain, low=lo, high=hi)
    return space


def parse_space(items: Sequence[str]) -> dict[str, tuple[float, float]]:
    """``NAME=LO:HI`` items to a dict."""
    out = {}
    for item in items:
        name, _, span = item.partition("=")
        lo, _, hi = span.partition(":")
        try:
            out[name.strip()] = (float(lo), float(hi))
        except ValueError as err:
            raise ConfigurationError(f'--space takes NAME=LO:HI (e.g. lam=5:50), got "{item}"') from err
    return out


def _distributions(space: Mapping[str, Gain]) -> dict[str, Any]:
    optuna = _optuna()
    d = optuna.distributions
    return {
        n: d.IntDistribution(int(g.low), int(g.high), log=g.log)
        if g.integer
        else d.FloatDistribution(float(g.low), float(g.high), log=g.log)
        for n, g in space.items()
    }


def _constraints_of(trial: Any) -> Sequence[float]:
    """The trial's constraint values (Optuna's ``Trial.set_constraint``, :data:`CONSTRAINTS` order)."""
    got = trial.constraints
    return [got[name] for name in obj.CONSTRAINTS if name in got]


def _finished(study: Any) -> list[Any]:
    optuna = _optuna()
    done = (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED, optuna.trial.TrialState.FAIL)
    return [
        t for t in study.get_trials(deepcopy=False) if t.state in done and not t.user_attrs.get("interrupted")
    ]


def feasible(trial: Any) -> bool:
    """A complete trial whose constraints are all met."""
    return trial.state.name == "COMPLETE" and all(c <= 0 for c in _constraints_of(trial))


def best_trial(study: Any) -> Any:
    """The best feasible complete trial, or None."""
    ok = [t for t in study.get_trials(deepcopy=False) if feasible(t)]
    return min(ok, key=lambda t: (t.value, t.number)) if ok else None


@dataclass
class _Plan:
    """Everything fixed for the study: base scenario, runs per trial, space, objective, limits."""

    base: Scenario
    cases: tuple[int, ...]
    seeds: tuple[int, ...]
    space: dict[str, Gain]
    objective: str
    robustness_bound: float | None
    prune_factor: float | None
    limits: np.ndarray | None
    chattering_bound: float | None = None

    def scenarios(self, options: Mapping[str, Any]) -> list[Scenario]:
        opts = {**self.base.controller_options, **options}
        return [
            self.base.with_(case=c, seed=s, controller_options=opts) for c in self.cases for s in self.seeds
        ]

    def options(self, params: Mapping[str, Any]) -> dict[str, Any]:
        return gains_to_options(self.base.controller, params, self.base.controller_options)

    def config(self) -> dict[str, Any]:
        return {
            "base": json.loads(json.dumps(self.base.to_dict(), default=str)),
            "cases": list(self.cases),
            "seeds": list(self.seeds),
            "space": {n: [g.low, g.high, "log" if g.log else "linear"] for n, g in self.space.items()},
            "objective": self.objective,
            "robustness_bound": self.robustness_bound,
            "chattering_bound": self.chattering_bound,
            "prune_factor": self.prune_factor,
        }

    def score(
        self, scenarios: Sequence[Scenario], rows: Sequence[Mapping[str, Any]]
    ) -> tuple[float, list[float]]:
        values = [obj.row_value(r, sc, self.objective) for sc, r in zip(scenarios, rows)]
        cons = obj.constraints(rows, self.limits, self.robustness_bound, self.chattering_bound)
        return obj.capped(obj.pool_runs(values)), cons

    def pruner(self, trials: Sequence[int], upper: float) -> obj.PhasePruner | None:
        if self.prune_factor is None or not math.isfinite(upper) or self.objective == "ee":
            return None
        sc, ts = self.base, float(self.base.ts)
        bounds = obj.phase_times(sc)
        phases = obj.window_phases(sc, self.objective)
        t0, t1 = bounds[phases[0]], bounds[phases[-1] + 1]
        k0 = int(round(t0 / ts))
        k1 = int(round(t1 / ts)) + (1 if phases[-1] == len(bounds) - 2 else 0)
        step = max(1, int(round(PRUNE_EVERY / ts)))
        samples = tuple(range(k0 + step, k1 - 1, step))
        per_trial = len(self.cases) * len(self.seeds)
        members = tuple(t for t in trials for _ in range(per_trial))
        return obj.PhasePruner(samples, k0, k1, members, upper, ts)


def defaults_won(study: Any) -> bool:
    """True when the default gains are feasible and beat every feasible trial."""
    from .report import defaults_won as won

    return won(study)


def tune(
    base: Scenario,
    *,
    trials: int,
    out: str | Path,
    cases: Sequence[int] = (1, 2),
    seeds: Sequence[int] = (0,),
    space: Mapping[str, tuple[float, float]] | None = None,
    objective: str = "after",
    robustness_bound: float | None = ROBUSTNESS_BOUND,
    chattering_bound: float | None = CHATTERING_BOUND,
    prune_factor: float | None = PRUNE_FACTOR,
    batch: int = 8,
    executor: Any = None,
    workers: int | None = None,
    threads: int | None = None,
    seed: int = 0,
    start: Mapping[str, float] | None = None,
    storage: str = "journal",
    resume: bool = False,
    progress: bool = True,
    figures: bool = True,
    resume_hint: str | None = None,
) -> TuneResult:
    """Tune ``base.controller``'s gains on ``base`` over ``cases`` x ``seeds``; outputs into ``out``.

    Args:
        base: The scenario every run starts from (robot, horizon, torque limit, motion, sensor,
            plant...); its ``controller_options`` stay fixed under the tuned gains.
        trials: Finished trials the study must hold at the end.
        out: Folder: new or empty, or the study to continue with ``resume``.
        cases: The cases of a trial's runs.
        seeds: The seeds of a trial's runs (each case with each seed).
        space: Narrowed ranges ``name -> (low, high)`` (the class's scales are kept).
        objective: One of :data:`~smnn_pin.studies.tune.objective.OBJECTIVES`.
        robustness_bound: Constraint on the robustness (a twin run per run); None: no twin runs.
        chattering_bound: Constraint on each joint's chattering as a share of its limit per
            sample (:data:`CHATTERING_BOUND`); None: none.
        prune_factor: Prune a trial sure to end above this x the best (None: no pruning).
        batch: Trials per lockstep batch (one batch per executor slot per round).
        executor: None/"local", a Dask scheduler address, a ``distributed.Client``.
        workers: Local worker processes (default: the cores).
        threads: Threads per batch.
        seed: Seed of the sampler (TPE).
        start: Gains of a first trial (e.g. your current ones), enqueued before sampling. The
            controller's defaults are enqueued next when every gain of the space has its
            default within its range.
        storage: ``journal`` (``out/study.journal``) or ``sqlite`` (``out/study.db``).
        resume: Continue the study in ``out`` (same settings).
        progress: A progress bar over trials on stderr.
        figures: Write report.md's figures.
        resume_hint: How to resume, for the interrupt message.

    Returns:
        The result (``best`` None when no trial met the constraints).

    Raises:
        ConfigurationError: Bad settings, ``out`` not empty without ``resume`` or holding
            another study.
        Interrupted: SIGINT or SIGTERM; finished trials are kept in the study.
    """
    from ...batch import RobotCache
    from ...results import check_writable

    optuna = _optuna()
    start_time = time.perf_counter()
    if isinstance(trials, bool) or not isinstance(trials, int) or trials < 1:
        raise ConfigurationError(f"trials must be an integer >= 1, got {trials!r}")
    if isinstance(batch, bool) or not isinstance(batch, int) or batch < 1:
        raise ConfigurationError(f"batch must be an integer >= 1, got {batch!r}")
    if storage not in STORAGES:
        raise ConfigurationError(f'Unknown storage "{storage}"; valid storages: {list(STORAGES)}')
    if robustness_bound is not None and not (robustness_bound >= 0):
        raise ConfigurationError(f"robustness_bound must be >= 0, got {robustness_bound}")
    if chattering_bound is not None and not (chattering_bound > 0 and math.isfinite(chattering_bound)):
        raise ConfigurationError(f"chattering_bound must be finite and > 0, got {chattering_bound}")
    if prune_factor is not None and not (prune_factor >= 1):
        raise ConfigurationError(f"prune_factor must be >= 1, got {prune_factor}")
    cases, seeds = tuple(int(c) for c in cases), tuple(int(s) for s in seeds)
    if not cases or not seeds:
        raise ConfigurationError("A tune needs at least one case and one seed")
    for c, s in ((c, s) for c in cases for s in seeds):
        base.with_(case=c, seed=s)  # checks them
    gains_space = narrowed_space(base.controller, space)
    obj.window_phases(base, objective)
    robots = RobotCache()
    robot = robots.robot(base)
    plan = _Plan(
        base,
        cases,
        seeds,
        gains_space,
        objective,
        robustness_bound,
        prune_factor,
        obj.torque_limits(base, robot),
        chattering_bound,
    )
    if chattering_bound is not None and plan.limits is None:
        raise ConfigurationError(
            f"The chattering bound is a share of the torque limits, and {robot.name} has none "
            "(no URDF effort limits, no --torque-limit): give --torque-limit, or --chattering-bound none"
        )
    _validate_options(plan, {}, robots)  # the base options themselves
    dists = _distributions(gains_space)
    if start:
        start = check_gains(base.controller, start, "--start")
        missing = sorted(set(start) - set(gains_space))
        if missing:
            raise ConfigurationError(f"--start names gains outside the space: {missing}")
        for name, value in start.items():
            if not gains_space[name].low <= value <= gains_space[name].high:
                raise ConfigurationError(f'--start {name}={value:g} is outside the search range of "{name}"')

    out = Path(out)
    study = _open_study(out, storage, plan, resume, check_writable)
    sampler = optuna.samplers.TPESampler(
        seed=seed,
        n_startup_trials=max(4, min(10, trials // 4)),
        multivariate=True,
        constant_liar=True,
    )
    study.sampler = sampler
    _fail_stale(study)
    if not study.get_trials(deepcopy=False):
        if start:
            study.enqueue_trial(dict(start))
        point = default_point(gains_space)
        if point is not None and point != start:
            study.enqueue_trial(point)  # the defaults, when the space holds them: the sampler knows them

    from tqdm import tqdm

    from ..sweep import make_executor

    done_before = len(_finished(study))
    bar = tqdm(
        total=trials, initial=min(done_before, trials), unit="trial", desc="tune", disable=not progress
    )
    asked: list[Any] = []
    ex: Any = None
    try:
        with sigterm_raises():
            try:
                ex = make_executor(executor, workers=workers, threads=threads)
                with ex.session():
                    with _storage_write():  # where each call (a resume is another) ran its trials
                        runs = [*study.user_attrs.get("executors", []), ex.describe()]
                        study.set_user_attr("executors", runs)
                    if "default" not in study.user_attrs:
                        default = _run_default(plan, ex)
                        with _storage_write():
                            study.set_user_attr("default", default)
                    while len(_finished(study)) < trials:
                        n_ask = min(trials - len(_finished(study)), ex.slots * batch)
                        with _storage_write():
                            asked = [study.ask(fixed_distributions=dists) for _ in range(n_ask)]
                        _round(study, plan, asked, ex, batch, robots)
                        bar.update(len(asked))
                        asked = []
            except KeyboardInterrupt as err:
                with shielded():
                    bar.close()
                    interrupted = as_interrupted(err)
                    for trial in asked:
                        _tell_interrupted(study, trial)
                    paths = _write(out, study, plan, start_time, figures=False, runs=False)
                    n = len(_finished(study))
                    name = "SIGINT" if interrupted.signum == 2 else "SIGTERM"
                    hint = resume_hint or f"tune(..., out={str(out)!r}, resume=True)"
                    where = f"; trials.parquet{' and gains.toml' if 'gains' in paths else ''} in {out}"
                    interrupted.message = (
                        f"tune interrupted by {name}: {n} of {trials} trials finished and kept{where}; "
                        f"resume with: {hint}"
                    )
                    interrupted.args = (interrupted.message,)
                raise interrupted from None
            finally:
                close = getattr(ex, "close", None)
                if close is not None:
                    close()
    finally:
        bar.close()
    paths = _write(out, study, plan, start_time, figures=figures, runs=True)
    best = best_trial(study)
    return TuneResult(
        out,
        base.controller,
        None if best is None else {"number": best.number, "value": best.value, "gains": dict(best.params)},
        float(study.user_attrs["default"]["value"]),
        len(_finished(study)),
        _counts(study),
        time.perf_counter() - start_time,
        paths,
        defaults_won(study),
    )


def _open_study(out: Path, storage: str, plan: _Plan, resume: bool, check_writable: Any) -> Any:
    optuna = _optuna()
    nonempty = out.is_dir() and any(out.iterdir())
    if out.exists() and not out.is_dir():
        raise ConfigurationError(f"The output folder {out} is a file")
    if nonempty and not resume:
        raise ConfigurationError(
            f"The output folder {out} is not empty; pass --resume (resume=True) to continue the study "
            "in it, or choose another --out (nothing is overwritten)"
        )
    check_writable(out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / STORAGES[storage]
    if resume and nonempty and not path.exists():
        other = [k for k, f in STORAGES.items() if (out / f).exists()]
        raise ConfigurationError(
            f"No {storage} study in {out}"
            + (f" (it holds a {other[0]} study: pass --storage {other[0]})" if other else "")
        )
    if storage == "journal":
        from optuna.storages import JournalStorage
        from optuna.storages.journal import JournalFileBackend

        backend: Any = JournalStorage(JournalFileBackend(str(path)))
    else:
        backend = f"sqlite:///{path}"
    study = optuna.create_study(
        study_name=STUDY_NAME, storage=backend, direction="minimize", load_if_exists=True
    )
    config = json.loads(json.dumps(plan.config()))
    old = study.user_attrs.get("config")
    if old is None:
        study.set_user_attr("config", config)
    elif old != config:
        diff = sorted(k for k in set(old) | set(config) if old.get(k) != config.get(k))
        raise ConfigurationError(
            f"The study in {out} was run with other settings ({', '.join(diff)} differ); "
            "resume it with the same command, or choose another --out"
        )
    return study


@contextlib.contextmanager
def _storage_write() -> Iterator[None]:
    """A signal during the block waits for its end: the study's storage is never cut mid-write."""
    with shielded() as seen:
        yield
    if seen:
        raise Interrupted(seen[0])


def _fail_stale(study: Any) -> None:
    """Trials left running by a process that died (kill -9): failed and interrupted (asked again)."""
    for trial in study.get_trials(deepcopy=False, states=(_optuna().trial.TrialState.RUNNING,)):
        _tell_interrupted(study, trial)


def _tell_interrupted(study: Any, trial: Any) -> None:
    optuna = _optuna()
    if study._storage.get_trial(trial._trial_id).state != optuna.trial.TrialState.RUNNING:
        return  # told already (a trial whose options failed)
    study._storage.set_trial_user_attr(trial._trial_id, "interrupted", True)
    study.tell(trial.number, state=optuna.trial.TrialState.FAIL)


def _validate_options(plan: _Plan, options: Mapping[str, Any], robots: Any) -> str | None:
    """None if the trial's options build, else the error (raised for the base options)."""
    from ...scenario import build

    sc = plan.scenarios(options)[0]
    try:
        build(sc, robot=robots.robot(sc))
    except ConfigurationError as err:
        if not options:
            raise
        return str(err)
    return None


def _tasks_of(
    plan: _Plan, groups: Sequence[Sequence[tuple[int, dict[str, Any]]]], ex: Any, upper: float
) -> Any:
    """One sweep task per group of trials: its runs (trial x case x seed), twins and pruner."""
    from ..sweep import Run, Task

    tasks, scen = [], {}
    n = 0
    for group in groups:
        runs = []
        for number, options in group:
            scen[number] = plan.scenarios(options)
            for sc in scen[number]:
                runs.append(Run(n, {"trial": number, "case": sc.case, "seed": sc.seed}, sc))
                n += 1
        monitor = plan.pruner([num for num, _ in group], upper)
        tasks.append(Task(tuple(runs), True, ex.threads, plan.robustness_bound is not None, monitor))
    return tasks, scen


def _run_default(plan: _Plan, ex: Any) -> dict[str, Any]:
    """The default gains' objective and constraints on the tune's runs."""
    tasks, scen = _tasks_of(plan, [[(-1, {})]], ex, math.inf)
    rows = ex.map(tasks, lambda n: None)[0]
    value, cons = plan.score(scen[-1], rows)
    return {"value": value, "constraints": cons, "feasible": all(c <= 0 for c in cons)}


def _round(study: Any, plan: _Plan, asked: Sequence[Any], ex: Any, batch: int, robots: Any) -> None:
    """Run the asked trials (batches of ``batch``) and tell Optuna."""
    best = best_trial(study)
    upper = math.inf if best is None or plan.prune_factor is None else plan.prune_factor * best.value
    valid: list[Any] = []
    with _storage_write():
        _check_all(study, plan, asked, robots, valid)
    groups = [valid[i : i + batch] for i in range(0, len(valid), batch)]
    if not groups:
        return
    by_number = {t.number: t for t, _ in valid}
    tasks, scen = _tasks_of(plan, [[(t.number, o) for t, o in g] for g in groups], ex, upper)
    results = ex.map(tasks, lambda n: None)
    with _storage_write():
        _tell_all(study, plan, results, by_number, scen)


def _check_all(study: Any, plan: _Plan, asked: Sequence[Any], robots: Any, valid: list[Any]) -> None:
    """Fail the trials whose options do not build; the others go to ``valid`` with their options."""
    optuna = _optuna()
    for trial in asked:
        options = plan.options(trial.params)
        error = _validate_options(plan, options, robots)
        if error is not None:
            trial.set_user_attr("error", error)
            study.tell(trial, state=optuna.trial.TrialState.FAIL)
        else:
            valid.append((trial, options))


def _tell_all(study: Any, plan: _Plan, results: Any, by_number: dict[int, Any], scen: Any) -> None:
    """Score each trial from its rows and tell Optuna."""
    optuna = _optuna()
    rows_of: dict[int, list[dict[str, Any]]] = {}
    for rows in results:
        for row in rows:
            rows_of.setdefault(int(row["trial"]), []).append(row)
    for number, rows in rows_of.items():
        trial = by_number[number]
        rows.sort(key=lambda r: r["run"])
        errors = [r["error"] for r in rows if r.get("error")]
        if errors:
            trial.set_user_attr("error", errors[0])
            study.tell(trial, state=optuna.trial.TrialState.FAIL)
            continue
        value, cons = plan.score(scen[number], rows)
        for name, c in zip(obj.CONSTRAINTS, cons):
            trial.set_constraint(name, c)
        trial.set_user_attr(
            "runs",
            [
                {
                    "case": int(r["case"]),
                    "seed": int(r["seed"]),
                    "diverged": bool(r["diverged"]),
                    "divergence": str(r.get("divergence") or ""),
                    "robustness": float(r.get("robustness", math.nan)),
                }
                for r in rows
            ],
        )
        stops = [b for b in (obj.pruned_bound(r) for r in rows) if b is not None]
        if stops:
            at, bound = stops[0]
            trial.report(bound, step=int(round(at / float(plan.base.ts))))
            study.tell(trial, state=optuna.trial.TrialState.PRUNED)
        else:
            study.tell(trial, value)


def _counts(study: Any) -> dict[str, int]:
    trials = _finished(study)
    return {
        "complete": sum(t.state.name == "COMPLETE" for t in trials),
        "feasible": sum(feasible(t) for t in trials),
        "pruned": sum(t.state.name == "PRUNED" for t in trials),
        "fail": sum(t.state.name == "FAIL" for t in trials),
    }


def _write(out: Path, study: Any, plan: _Plan, start: float, *, figures: bool, runs: bool) -> dict[str, Path]:
    from .report import write_outputs

    try:
        return write_outputs(out, study, plan, time.perf_counter() - start, figures=figures, runs=runs)
    except Interrupted:  # pragma: no cover - shielded by the caller
        raise
    except OSError as err:
        print(f"smnn-pin tune: could not write the outputs: {err}", file=sys.stderr)
        return {}
