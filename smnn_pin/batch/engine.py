"""The batch engine: :func:`simulate_batch` runs scenarios through the one loop.

That loop is :class:`~smnn_pin.loop.Lockstep`.

It builds the members, stacks their controllers (one object per
:meth:`~smnn_pin.controllers.Controller.stack_key`), their sensors and plants,
runs the loop that :func:`~smnn_pin.loop.simulate` runs with B = 1, and
gives back each member's metrics (and, with ``record="full"``, its whole run).
Members that diverge are stopped and flagged; the others go on.
"""

from __future__ import annotations

import json
import os
from typing import Any, Sequence, cast

import numpy as np

from ..assembly import Built
from ..checks import check_times
from ..controllers.base import Controller
from ..exceptions import ConfigurationError
from ..loop import Lockstep, SimulationResult, member_result
from ..metrics import compute_metrics
from ..plants import PlantBatch
from ..scenario import Scenario
from ..sensors import JointSensor, make_sensor
from ..versions import versions
from .members import MemberResult, MetricsView, RobotCache, unbatchable_reason
from .pools import model_key
from .robustness import payload_event, payload_twin
from .robustness import robustness as robustness_of

#: What a batch records: ``metrics`` (e, tau and eps, enough for
#: :func:`~smnn_pin.metrics.compute_metrics`) or ``full`` (a whole
#: :class:`~smnn_pin.loop.SimulationResult` per member).
RECORD_MODES = ("metrics", "full")
#: Fewest members per thread in a batched Pinocchio call (read at each :func:`simulate_batch`).
MIN_COLUMNS = 32


def default_threads() -> int:
    """Cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def _reference_key(built: Built) -> str:
    ref = built.reference
    if ref.command.kind == "callable":
        return f"callable:{id(ref.command.func)}"
    return json.dumps(ref.to_dict(), sort_keys=True)


def simulate_batch(
    members: Sequence[Scenario | Built],
    *,
    threads: int | None = None,
    record: str = "metrics",
    divergence_limit: float = 1e3,
    robots: RobotCache | None = None,
    robustness: bool = False,
    monitor: Any = None,
) -> list[MemberResult]:
    """Run scenarios in lockstep; each member gives the numbers of its single run.

    Args:
        members: Scenarios (or already built scenarios) sharing a robot, horizon,
            Ts and h, each :func:`unbatchable_reason`-free.
        threads: Threads of Pinocchio's batched ABA and RNEA calls (default: the cores of
            this process; a call uses one thread per :data:`MIN_COLUMNS` members at most).
            On a busy machine set ``OMP_WAIT_POLICY=PASSIVE`` before Pinocchio is imported.
        record: ``metrics`` (default; what :func:`~smnn_pin.metrics.compute_metrics`
            needs: e, tau, eps) or ``full`` (every array and controller log, as
            :class:`~smnn_pin.loop.SimulationResult`).
        divergence_limit: As in :func:`~smnn_pin.loop.simulate`.
        robots: Robot cache used to build scenarios (default: a fresh one).
        robustness: Also run each member's twin (its payload mass times 1 + 1e-9) in this
            batch and set each result's ``robustness``
            (:mod:`~smnn_pin.batch.robustness`); the twins' own results are not returned.
        monitor: Early stopping (``record="metrics"`` only): see
            :class:`~smnn_pin.loop.ControlLoopBatch`; it sees the members (not the twins), and a
            member it stops takes its twin with it.

    Returns:
        One :class:`MemberResult` per member, in order.

    Raises:
        ConfigurationError: Empty batch, members that do not share robot and
            times, an unbatchable member, a bad ``record`` or ``threads``.
    """
    if not members:
        raise ConfigurationError("A batch needs at least one member")
    if record not in RECORD_MODES:
        raise ConfigurationError(f'Unknown record mode "{record}"; valid modes: {list(RECORD_MODES)}')
    threads = default_threads() if threads is None else threads
    if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads < 1:
        raise ConfigurationError(f"threads must be an integer >= 1, got {threads!r}")
    robots = robots or RobotCache()
    builts = [m if isinstance(m, Built) else robots.build(m) for m in members]
    for built in builts:
        reason = unbatchable_reason(built.scenario, built)
        if reason is not None:
            raise ConfigurationError(f"Scenario cannot be batched: {reason}")
    if monitor is not None and record != "metrics":
        raise ConfigurationError('A monitor needs record="metrics"')
    if not robustness:
        return _run(builts, int(threads), float(divergence_limit), record, monitor)
    twins = [payload_twin(b) for b in builts]
    extra = [robots.build(tw) for tw in twins if tw is not None]
    twin_of = [b for b, tw in enumerate(twins) if tw is not None]
    watch = None if monitor is None else _WithTwins(monitor, len(builts), twin_of)
    results = _run([*builts, *extra], int(threads), float(divergence_limit), record, watch)
    own, rest = results[: len(builts)], iter(results[len(builts) :])
    for res, built, twin in zip(own, builts, twins):
        found = payload_event(built)
        if twin is None or found is None:
            res.robustness = float("nan")
        else:
            res.robustness = robustness_of(res.record, next(rest).record, found[0])
    return own


class _WithTwins:
    """A monitor of the members only: the twins (after them in the batch) stop with their member."""

    def __init__(self, monitor: Any, n: int, twin_of: Sequence[int]):
        self.monitor, self.n = monitor, n
        self.samples = monitor.samples
        self.twin = {b: n + i for i, b in enumerate(twin_of)}

    def __call__(self, k: int, e_log: np.ndarray, active: np.ndarray) -> dict[int, str]:
        stops = dict(self.monitor(k, e_log[:, : self.n], active[active < self.n]))
        stops.update({self.twin[b]: why for b, why in stops.items() if b in self.twin})
        return stops


def _run(
    builts: Sequence[Built], threads: int, limit: float, record: str, monitor: Any = None
) -> list[MemberResult]:
    sc0 = builts[0].scenario
    times = {(float(b.scenario.horizon), float(b.scenario.ts), float(b.scenario.substep)) for b in builts}
    if len(times) > 1:
        raise ConfigurationError(f"Batch members must share horizon, ts and substep; got {sorted(times)}")
    horizon, ts, h = float(sc0.horizon), float(sc0.ts), float(sc0.substep)
    n, n_sub = check_times(horizon, ts, h)
    nominal = builts[0].robot
    key0 = model_key(nominal.model)
    for other in builts:
        if other.robot.nv != nominal.nv or model_key(other.robot.model) != key0:
            raise ConfigurationError(
                f"Batch members must share a robot; {other.robot.name} differs from {nominal.name}"
            )
    B = len(builts)

    # references: one trajectory per distinct reference
    ref_index: dict[str, int] = {}
    trajs: list[Any] = []
    ref_idx = np.empty(B, dtype=int)
    for b, built in enumerate(builts):
        key = _reference_key(built)
        if key not in ref_index:
            ref_index[key] = len(trajs)
            trajs.append(built.reference.trajectory(horizon, ts, h))
        ref_idx[b] = ref_index[key]
    t_arr = trajs[0].t
    refs = tuple(np.stack([getattr(tr, f) for tr in trajs], axis=1) for f in ("qd", "qm", "dqm", "ddqm"))

    # controllers: one stacked object per structure
    by_key: dict[tuple[Any, ...], list[int]] = {}
    for b, built in enumerate(builts):
        by_key.setdefault(built.controller.stack_key(), []).append(b)
    groups: list[tuple[Controller, np.ndarray]] = []
    for members in by_key.values():
        ctrls = [builts[b].controller for b in members]
        stacked = type(ctrls[0]).stack(ctrls)
        stacked.set_threads(threads, MIN_COLUMNS)
        groups.append((stacked, np.array(members)))

    sensors = [make_sensor(b.scenario.sensor, b.scenario.seed, robot=b.robot) for b in builts]
    sensor = JointSensor.stack(sensors) if any(s is not None for s in sensors) else None
    plants = PlantBatch([b.plant for b in builts], threads, MIN_COLUMNS)
    q0 = np.stack([nominal.coords_to_config(refs[1][0, r]) for r in ref_idx])
    loop = Lockstep.of(
        plants,
        groups,
        sensor,
        refs,
        ref_idx,
        t_arr,
        n_sub,
        h,
        q0,
        np.zeros((B, nominal.nv)),
        divergence_limit=limit,
        full=record == "full",
        log_names=None if record == "full" else ("eps",),
        monitor=monitor,
    ).run()
    out = []
    for b, built in enumerate(builts):
        sc = built.scenario
        diverged = loop.divergence[b] is not None
        cut = slice(0, loop.last[b] + 1) if diverged else slice(None)
        plant = built.plant
        logs = {name: arr[cut, b].copy() for name, arr in loop.logs.items() if b in loop.log_members[name]}
        view = MetricsView(
            t=np.array(t_arr[cut]),
            e=loop.e_log[cut, b].copy(),
            tau=loop.tau_log[cut, b].copy(),
            logs=logs,
            events=loop.events[b],
            config={"horizon": horizon, "plant": plant.to_dict()},
            diverged=diverged,
            divergence=loop.divergence[b],
            wall_time_s=loop.wall / B,
        )
        metrics_record = cast(SimulationResult, view)
        result = None
        if record == "full":
            config: dict[str, Any] = {
                "robot": plant.robot.source,
                "nv": nominal.nv,
                "controller": built.controller.config(),
                "plant": plant.to_dict(),
                "reference": built.reference.to_dict(),
                "sensor": None if sensors[b] is None else sensors[b].config(),  # type: ignore[union-attr]
                "events": [[t_event, label] for t_event, label in plant.scheduled_events()],
                "horizon": horizon,
                "ts": ts,
                "substep": h,
                "divergence_limit": limit,
                "versions": versions(),
                "kernel": plants.kernel,
                "scenario": sc.to_dict(),
                "rules": built.rules,
                "case": sc.case,
                "seed": sc.seed,
                "batch": {"size": B, "threads": threads},
            }
            r = ref_idx[b]
            result = member_result(loop, b, t_arr, tuple(arr[:, r] for arr in refs), config)
        out.append(MemberResult(sc, compute_metrics(metrics_record), metrics_record, result))
    return out
