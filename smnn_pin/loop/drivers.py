"""The drivers of the closed loop: a controller side against plants.

* :class:`Lockstep` runs B members that share a robot, a horizon, Ts and h: states (B, nq),
  (B, nv), the controllers' batch-first ``compute``, the sensors' batch-first ``measure``,
  :class:`~smnn_pin.plants.PlantBatch` (one call per sample runs every member's RK4 substeps);
* :func:`drive` runs one plant seen only through the contract
  :class:`~smnn_pin.plants.SampledPlant`;
* :func:`run_plant` runs one member on any plant: the only place that tells the Pinocchio
  plant (its batch stepper, :class:`Lockstep` with B = 1) from any other (:func:`drive`).

A batch member is its single run, bit for bit: both are :class:`Lockstep`.
"""

from __future__ import annotations

import time
from typing import Any, Callable, Collection, Sequence

import numpy as np

from ..checks import substeps
from ..controllers.base import Controller
from ..exceptions import ConfigurationError
from ..plants import Plant, PlantBatch, SampledPlant
from ..sensors import Sensor
from .actuation import actuation_of
from .side import ControlLoopBatch

__all__ = ["Lockstep", "drive", "run_plant"]


class Lockstep:
    """The closed loop of B Pinocchio plants sharing robot, horizon, Ts and h (``simulate`` is B = 1).

    The controller side is a :class:`ControlLoopBatch`; the plant side the plants'
    batched stepper (:meth:`~smnn_pin.plants.PlantBatch.stepper`: one call per sample runs
    every member's RK4 substeps).

    Args:
        plants: The members' plants, batched.
        side: The members' controller side.
        n_sub: RK4 substeps per sample.
        h: Their size [s].
        q0: Initial configurations (B, nq).
        v0: Initial velocities (B, nv).
    """

    def __init__(
        self,
        plants: PlantBatch,
        side: ControlLoopBatch,
        n_sub: int,
        h: float,
        q0: np.ndarray,
        v0: np.ndarray,
    ):
        if plants.size != side.B:
            raise ConfigurationError(f"{plants.size} plants for {side.B} controller members")
        self.plants, self.side = plants, side
        self.n_sub, self.h = n_sub, h
        self.q0, self.v0 = np.array(q0, dtype=float), np.array(v0, dtype=float)

    @classmethod
    def of(
        cls,
        plants: PlantBatch,
        groups: Sequence[tuple[Controller, np.ndarray]],
        sensor: Sensor | None,
        refs: tuple[np.ndarray, ...],
        ref_idx: np.ndarray,
        t_arr: np.ndarray,
        n_sub: int,
        h: float,
        q0: np.ndarray,
        v0: np.ndarray,
        *,
        divergence_limit: float = 1e3,
        full: bool = True,
        log_names: Collection[str] | None = None,
        monitor: Any = None,
    ) -> Lockstep:
        """The loop of ``plants`` and a :class:`ControlLoopBatch` made of the other arguments.

        The torque limits and the event schedules come from the plants.
        """
        side = ControlLoopBatch(
            groups,
            sensor,
            refs,
            ref_idx,
            t_arr,
            nq=plants.nq,
            euclidean=plants.euclidean,
            torque_limit=plants.tlim if plants.any_limit else None,
            schedules=[p.scheduled_events() for p in plants.plants],
            divergence_limit=divergence_limit,
            full=full,
            log_names=log_names,
            monitor=monitor,
        )
        return cls(plants, side, n_sub, h, q0, v0)

    def run(self) -> ControlLoopBatch:
        """Run the loop to the horizon (or until every member diverged); the side holds the records."""
        plants, side, n_sub, h = self.plants, self.side, self.n_sub, self.h
        side.reset()
        plants.reset()
        n = side.n
        q, v = self.q0, self.v0
        act = side.active
        next_event = plants.next_event_time()
        step = plants.stepper(n_sub, h)
        sample = side.sampler()
        vdot = np.vdot
        sq = float(vdot(q, q) + vdot(v, v))
        actuators = actuation_of([p.interface for p in plants.plants], n_sub * h, q)

        def window(k0: int, times: list[float]) -> tuple[int, bool]:
            nonlocal q, v, sq, act, next_event, step
            j, tau = -1, None
            for j, t in enumerate(times):
                k = k0 + j
                if t >= next_event - 1e-12:
                    plants.apply_events(t)
                    next_event = plants.next_event_time()
                tau = sample(j, t, q, v, sq)
                if tau is None:
                    return j + 1, True
                side.done = k
                if side.active is not act:  # some members diverged at this sample (a new array)
                    keep = np.isin(act, side.active)
                    act = side.active
                    q, v = q[keep], v[keep]
                    plants.keep(keep)
                    step = plants.stepper(n_sub, h)
                    if actuators is not None:
                        actuators.keep(keep)
                if actuators is not None:  # the interface's delay and rate limit (.actuation)
                    tau = actuators(tau)
                if k < n:
                    q, v, sq = step(t, q, v, tau)
            return j + 1, False

        return run_windows(side, window)


def drive(
    plant: SampledPlant, side: ControlLoopBatch, ts: float, q0: np.ndarray, v0: np.ndarray
) -> ControlLoopBatch:
    """The closed loop of one plant seen only through the plant contract, and a side of one member.

    At each sample: the plant's events due, its state, the side's torque, one sample of the
    plant under it (:class:`~smnn_pin.plants.SampledPlant`). The loop of any plant that is not
    the Pinocchio :class:`~smnn_pin.plants.Plant` (which :class:`Lockstep` steps in batches).

    Returns:
        The side, holding the records.
    """
    if side.B != 1:
        raise ConfigurationError(f"drive runs one member; the controller side holds {side.B}")
    side.reset()
    plant.reset(q0, v0)
    sample, n = side.sampler(), side.n
    actuators = actuation_of([getattr(plant, "interface", None)], ts, q0)

    def window(k0: int, times: list[float]) -> tuple[int, bool]:
        j = -1
        for j, t in enumerate(times):
            k = k0 + j
            plant.apply_events(t)
            q, v = plant.state()
            tau = sample(j, t, q[None], v[None], float(q.dot(q) + v.dot(v)))
            if tau is None:
                return j + 1, True
            side.done = k
            if actuators is not None:  # the interface's delay and rate limit (.actuation)
                tau = actuators(tau)
            if k < n:
                plant.step(t, tau[0], ts)
        return j + 1, False

    return run_windows(side, window)


def run_windows(
    side: ControlLoopBatch, window: Callable[[int, list[float]], tuple[int, bool]]
) -> ControlLoopBatch:
    """Run a driver's ``window(k0, times)`` on each of the side's windows, timed; the side.

    ``window`` runs the samples k0 + j of a window and returns (the rows it took, whether the
    loop stopped there: every member diverged); each window's rows are then spilled
    (:meth:`ControlLoopBatch.spill`), and after the last the records are finished.
    """
    start = time.perf_counter()
    with np.errstate(all="ignore"):
        for k0, times in side.windows():
            rows, stopped = window(k0, times)
            side.spill(rows)
            if stopped:
                break
    side.finish()
    side.wall = time.perf_counter() - start
    return side


def run_plant(
    plant: Any,
    side: ControlLoopBatch,
    ts: float,
    q0: np.ndarray,
    v0: np.ndarray,
    substep: float | None = None,
) -> ControlLoopBatch:
    """The closed loop of one plant and a controller side of one member, from (q0, v0).

    The Pinocchio :class:`~smnn_pin.plants.Plant` runs through its batch stepper
    (:class:`Lockstep` with B = 1, at ``substep``, default the plant's); any other
    :class:`~smnn_pin.plants.SampledPlant` through the contract (:func:`drive`, at its own step).

    Returns:
        The side, holding the records.
    """
    if isinstance(plant, Plant):
        h = plant.substep if substep is None else substep
        plant.reset()
        return Lockstep(plant.batch_of_one(), side, substeps(ts, h), h, q0[None], v0[None]).run()
    return drive(plant, side, ts, q0, v0)
