"""The controller side of a run, for any plant: :class:`ControlLoop`.

``ControlLoop(scenario)`` builds from a :class:`~smnn_pin.scenario.Scenario` everything
a run needs except the plant: the nominal robot, the controller, the motion (every
reference kind), the sensor model and Ts. Your own loop (a simulator, a robot's
real-time thread) hands it the measured state and applies the torque it returns::

    loop = ControlLoop(scenario)
    while not loop.done:
        tau = loop.step(t, q, v)        # (nq,), (nv,) in, (nv,) out
        ...                             # apply tau, advance your plant, read t, q, v
    result = loop.result()              # the same SimulationResult as run()

:func:`~smnn_pin.control_loop.run` is this same loop with the Pinocchio plant on the other
side (:meth:`ControlLoop.run`), so the controller side exists once; the batch path runs
the same per-sample code (:class:`~smnn_pin.loop.ControlLoopBatch`) for B members.

Sampling (zero-order hold at Ts, samples t_k = k Ts, k = 0..N, N = horizon / Ts):

* a call at t takes the sample k due at t (the last t_k <= t, a call within 1e-6 Ts of
  an instant counting as that instant, since a simulator's clock accumulates rounding):
  the controller runs on the state given, at the sample's time t_k, and its torque is
  held;
* a call between two sample instants, or a repeated t, returns the held torque (the
  state given is not used);
* a late call (one or more sample instants passed without a call) takes the sample it
  is due; the samples skipped are counted (:attr:`ControlLoop.missed`) and are absent
  from the result (its arrays hold the samples taken);
* a call before the first sample (t < 0), back in time (to an earlier sample than the
  last one taken), past the horizon (t >= t_N + Ts) or at a non-finite t raises
  :class:`~smnn_pin.exceptions.SampleTimeError`; nothing is recorded.

The scenario's plant-side events (payload, friction, disturbance) are the plant's
business (:class:`~smnn_pin.plants.SampledPlant`); the loop records their times, from
the scenario's schedule, at the first sample at or after each, for the metrics' phases.
The scenario's torque limit is the loop's: the torque returned is clipped to it.
"""

from __future__ import annotations

import math
import signal
import time
from dataclasses import replace
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from .assembly import Built, build, true_plant
from .controllers.base import Controller
from .exceptions import ConfigurationError, SampleTimeError, ShapeError, SimulationDiverged
from .loop import ControlLoopBatch, SimulationResult, member_result, run_config, run_plant
from .loop.windowed import WindowedSide
from .plants import SampledPlant
from .recording import RunRecording
from .references import SEGMENT_ROWS
from .robot import Robot
from .scenario import Scenario
from .sensors import Sensor

__all__ = ["ControlLoop", "end_effector_logs", "run"]

#: A call within this fraction of Ts before a sample instant counts as that instant.
TIME_SLACK = 1e-6


class ControlLoop:
    """The controller side of one run, driven from any loop (see the module docstring).

    Args:
        scenario: The run to make: robot, controller, reference, sensor, Ts, horizon;
            its plant-side events and torque limit as described above.
        sensor: A measurement model to use instead of the scenario's ``sensor`` spec.
        divergence_limit: A state entry or torque whose magnitude exceeds this (torque:
            1000 times this), or any non-finite value, stops the loop.
        out: Record the run to this folder as it goes, in memory bounded by a window of
            samples whatever the horizon (the scenario's ``record_every`` applies to the file):
            :meth:`close` writes its ``trajectory.npz`` and ``metrics.json``, and
            :meth:`run` returns those metrics. None: keep the run in memory for
            :meth:`result`.
        window: Samples per window when recording to ``out`` (the reference is read, and the
            records are written, a window at a time, at the first sample of the next): a loop
            that must answer within each period (``drive``) takes smaller ones.
        write_behind: When recording to ``out``, each window's records are written from a thread
            of their own (:class:`~smnn_pin.loop.recorder.Recorder`), so the sample that ends a
            window only copies them.

    Attributes:
        scenario: The scenario.
        robot: The nominal robot (the controller's model).
        controller: The controller (one member).
        sensor: The measurement model, or None (exact).
        ts: Controller period Ts [s]; horizon: final time [s]; substep: the scenario's
            RK4 step h [s] (the Pinocchio plant's).
        times: Sample instants t_k (N+1,) [s], read-only.
        q0: The scenario's initial configuration (nq,) (that of q_m(0)); v0: zero (nv,).
        missed: Samples skipped by late calls.
        calls: Calls of :meth:`step` so far.
        config: The result's configuration (as :func:`~smnn_pin.control_loop.run` records it);
            a driver may add entries (its plant's description) before :meth:`result`.
        out: The folder recorded to, or None.
        recording: The :class:`~smnn_pin.recording.RunRecording` of this run, or None.

    Raises:
        ConfigurationError: A bad scenario (as :func:`~smnn_pin.control_loop.run`).
    """

    def __init__(
        self,
        scenario: Scenario,
        *,
        sensor: Sensor | None = None,
        divergence_limit: float = 1e3,
        out: Path | str | None = None,
        window: int = SEGMENT_ROWS,
        write_behind: bool = False,
    ):
        if int(window) < 1:
            raise ConfigurationError(f"window must be at least 1 sample, got {window}")
        self._window, self._write_behind = int(window), bool(write_behind)
        self.out = None if out is None else Path(out)
        # the reference is sampled once (in memory), or read a window at a time as the run goes
        built = build(scenario, run="memory" if self.out is None else "stream")
        samples = built.samples
        assert samples is not None
        self.scenario = scenario
        self._built: Built = built
        self.robot: Robot = built.robot
        self.controller: Controller = built.controller
        self.sensor = built.sensor if sensor is None else sensor
        self.horizon, self.ts = float(scenario.horizon), float(scenario.ts)
        self.substep = float(scenario.substep)
        traj = samples.trajectory
        self._ref = None if traj is None else (traj.qd, traj.qm, traj.dqm, traj.ddqm)
        self.n = samples.n
        self.times = np.array(samples.times)
        self.times.setflags(write=False)
        self.q0 = self.robot.coords_to_config(samples.qm0)
        self.v0 = np.zeros(self.robot.nv)
        self._q_shape, self._v_shape = (self.robot.nq,), (self.robot.nv,)
        for arr in (self.q0, self.v0):
            arr.setflags(write=False)
        self.divergence_limit = float(divergence_limit)
        plant = built.plant  # the scenario's plant side, as data: its limits and event schedule
        self._side: ControlLoopBatch
        if self._ref is None:
            self._side = WindowedSide(
                self.controller, self.sensor, partial(samples.segments, self._window), self.n,
                min(self._window, self.n + 1), self.robot.nv, self._spill, nq=self.robot.nq,
                euclidean=self.robot.is_euclidean, torque_limit=plant.torque_limit,
                schedule=plant.scheduled_events(), divergence_limit=self.divergence_limit,
            )  # fmt: skip
        else:
            self._side = ControlLoopBatch(
                [(self.controller, np.array([0]))],
                self.sensor,
                tuple(np.asarray(a)[:, None, :] for a in self._ref),
                np.zeros(1, dtype=int),
                self.times,
                nq=self.robot.nq,
                euclidean=self.robot.is_euclidean,
                torque_limit=None if plant.torque_limit is None else plant.torque_limit[None],
                schedules=[plant.scheduled_events()],
                divergence_limit=self.divergence_limit,
            )
        self.config: dict[str, Any] = run_config(
            plant, self.controller, built.reference, self.sensor, self.horizon, self.ts, self.substep,
            self.divergence_limit,
        )  # fmt: skip
        self.config.update(built.records, rules=built.rules, case=scenario.case, seed=scenario.seed)
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Back to before the first sample: controller and sensor reset, nothing recorded."""
        self._side.reset()
        self._restart()

    def _restart(self) -> None:
        self._sample: Any = None  # the side's sampler, made at the first sample
        self._k = -1  # last sample taken
        self._held: np.ndarray | None = None
        self._taken = np.zeros(self.n + 1, dtype=bool)
        self._stopped: SimulationDiverged | None = None
        self._driven_by = "step"
        self._start = self._last = 0.0
        self.missed = 0
        self.calls = 0
        # the window of samples the side holds (the whole run, unless recording to ``out``)
        self._windows: Any = None
        self._win_k0, self._win_end, self._win_times = 0, 0, [0.0]
        self.recording: RunRecording | None = None
        if self.out is not None:
            extra, shapes = self._built.ee_logs
            self.recording = RunRecording(
                self.out, self.config, self.robot.nq, self.robot.nv,
                {name: arr.shape[2:] for name, arr in self._side.logs.items()},
                rows=min(self._window, self.n + 1), every=self.scenario.record_every, extra=extra,
                extra_shapes=shapes, write_behind=self._write_behind,
            )  # fmt: skip

    @property
    def done(self) -> bool:
        """True once the last sample (t_N = horizon) is taken, or the loop stopped on divergence."""
        return self._k >= self.n or self._stopped is not None

    @property
    def sample(self) -> int:
        """Index k of the last sample taken (-1 before the first)."""
        return self._k

    @property
    def stopped(self) -> SimulationDiverged | None:
        """Why the loop stopped early (the error, with the partial result), or None."""
        return self._stopped

    def make_plant(self) -> Any:
        """The scenario's plant, the one :func:`~smnn_pin.control_loop.run` drives.

        The Pinocchio :class:`~smnn_pin.plants.Plant` the scenario builds (the same object at
        each call), or, with ``Scenario(plant="mujoco")``, a new
        :class:`~smnn_pin.plants.mujoco.MujocoPlant` realising it.
        """
        return true_plant(self._built)

    # ------------------------------------------------------------------- step
    def _due(self, t: float) -> int:
        if not math.isfinite(t):
            raise SampleTimeError(t, "the time is not a finite number")
        k = math.floor(t / self.ts + TIME_SLACK)
        if k < 0:
            raise SampleTimeError(
                t, "before the first sample (t_0 = 0 s); the loop samples at k Ts from t = 0"
            )
        if k > self.n:
            raise SampleTimeError(
                t, f"past the horizon; the last sample is at t_N = {self.times[-1]:g} s, Ts = {self.ts:g} s"
            )
        if k < self._k:
            raise SampleTimeError(
                t,
                f"back in time; sample {k} is before the last one taken, at t = {self.times[self._k]:g} s",
            )
        return k

    def step(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The torque to apply at time ``t`` given the measured state (zero-order hold at Ts).

        Args:
            t: Time of the call [s] (the plant's clock, from 0).
            q: Measured configuration (nq,).
            v: Measured velocity (nv,).

        Returns:
            The torque (nv,) [N m] (read-only), clipped to the scenario's torque limit:
            the new sample's torque when a sample is due at ``t``, else the held one.

        Raises:
            SampleTimeError: ``t`` before the first sample, past the horizon, back in time,
                or not finite.
            ShapeError: ``q`` or ``v`` of the wrong shape.
            SimulationDiverged: The state or the torque ran away at this sample (or did
                earlier); carries the partial result.
        """
        t = float(t)
        try:
            k = math.floor(t / self.ts + TIME_SLACK)
        except (ValueError, OverflowError):  # NaN, inf
            k = -1
        if k < self._k or k < 0 or k > self.n:
            k = self._due(t)  # raises the error that names the problem
        self.calls += 1
        if k == self._k:
            return self._held  # type: ignore[return-value]
        if self._stopped is not None:
            raise self._stopped
        q = np.array(q, dtype=float)
        v = np.array(v, dtype=float)
        if q.shape != self._q_shape:
            raise ShapeError("q", self._q_shape, q.shape)
        if v.shape != self._v_shape:
            raise ShapeError("v", self._v_shape, v.shape)
        now = time.perf_counter()
        if self._sample is None:
            self._sample = self._side.sampler()
            self._start = now
        self.missed += k - self._k - 1
        if k >= self._win_end:
            self._next_window(k)
        j = k - self._win_k0
        tk = self._win_times[j]
        # (no np.errstate here: 1-3 us a call; the state is checked before the controller runs)
        tau = self._sample(j, tk, q[None], v[None], float(q.dot(q) + v.dot(v)))  # (ndarray.dot: no dispatch)
        self._taken[k] = True
        self._k = k
        self._last = time.perf_counter()
        if tau is None:
            side = self._side
            self._stopped = SimulationDiverged(float(self.times[side.k_fail[0]]), side.divergence[0] or "")
            self._stopped.result = self.result() if self.out is None else None
            raise self._stopped
        held = tau[0]
        held.setflags(write=False)
        self._held = held
        return held

    def _next_window(self, k: int) -> None:
        """Hand on the window done (when recording) and load the one that holds sample ``k``."""
        side = self._side
        if self._windows is None:
            self._windows = side.windows()
        else:
            side.spill(len(self._win_times))
        while True:
            k0, times = next(self._windows)
            if k < k0 + len(times):
                break
            side.spill(len(times))  # a window a late call skipped whole: nothing was taken there
        self._win_k0, self._win_end, self._win_times = k0, k0 + len(times), times

    def _spill(self, side: WindowedSide, k0: int, rows: int) -> None:
        """A window's records to the recording (those taken, when driven by :meth:`step`)."""
        assert self.recording is not None
        taken = None if self._driven_by == "run" else self._taken[k0 : k0 + rows]
        self.recording.spill(side, k0, rows, taken)

    # -------------------------------------------------------------------- run
    def run(self, plant: SampledPlant) -> Any:
        """Drive ``plant`` from the scenario's initial state to the horizon; the result.

        Any :class:`~smnn_pin.plants.SampledPlant` is driven through the contract at each
        sample (events, state, the controller side's sample, one sample of the plant under
        its torque: :func:`~smnn_pin.loop.drive`); a plant with ``to_dict()`` is
        recorded as ``config["plant"]``. The Pinocchio :class:`~smnn_pin.plants.Plant` is
        driven through its batch stepper, the call its ``step`` makes (the loop of
        :func:`~smnn_pin.loop.simulate`, the same numbers as the contract's loop, without its
        per-call checks): :func:`~smnn_pin.loop.run_plant` tells the two apart.

        Returns:
            The result; ``diverged`` is True if the loop stopped early. When recording to
            ``out``: the metrics written (:meth:`close`).

        Raises:
            KeyboardInterrupt: Ctrl-C or SIGTERM (:class:`~smnn_pin.exceptions.Interrupted`);
                when recording, after :meth:`close` kept what ran.
        """
        self._restart()
        if hasattr(plant, "to_dict"):
            self.config["plant"] = plant.to_dict()
        if self.out is None:
            return self._finished(run_plant(plant, self._side, self.ts, self.q0, self.v0))
        self._driven_by = "run"
        start = time.perf_counter()
        try:
            side = run_plant(plant, self._side, self.ts, self.q0, self.v0)
        except KeyboardInterrupt as err:
            self._side.wall = time.perf_counter() - start
            self._k = self._side.done
            self.close(getattr(err, "signum", signal.SIGINT))
            raise
        self._k = self.n
        if side.divergence[0] is not None:
            self._stopped = SimulationDiverged(float(self.times[side.k_fail[0]]), side.divergence[0])
        return self.close()

    def close(self, signum: int | None = None) -> dict[str, Any] | None:
        """Finish a loop recording to ``out``: write what ran; the metrics (None when not recording).

        Writes ``trajectory.npz`` (the samples taken; one in ``record_every``) and
        ``metrics.json`` (from every sample taken). Call it when the loop is done, or from a
        signal handler of your loop (``signum``): the record then covers the part that
        ran and says so (``"interrupted": {"signal": "SIGINT", "t": <last sample> }``). A
        second call returns the same metrics.

        Args:
            signum: The signal that stopped the loop, or None.
        """
        rec = self.recording
        if rec is None:
            return None
        if rec.written is not None:
            return rec.written
        side = self._side
        if isinstance(side, WindowedSide) and side.open:  # the window under way
            last = self._k if self._driven_by == "step" else side.done
            side.spill(max(0, last - side.k0 + 1))
        config = dict(self.config)
        if self._driven_by == "step":
            side.wall = self._last - self._start
            config["control_loop"] = {"samples_taken": int(self._taken.sum()), "missed_samples": self.missed}
        interrupted = None
        if signum is not None:
            interrupted = (int(signum), float(self.times[self._k]) if self._k >= 0 else 0.0)
        return rec.close(
            events=side.events[0], diverged=side.divergence[0] is not None, divergence=side.divergence[0],
            wall_time_s=side.wall, config=config, interrupted=interrupted,
        )  # fmt: skip

    def _finished(self, side: ControlLoopBatch) -> SimulationResult:
        """After a whole run by a driver: what was taken, the held torque, why it stopped; the result."""
        last = int(side.last[0])
        self._taken[: last + 1] = True
        self._k, self._driven_by = self.n, "run"
        if last >= 0:
            self._held = side.tau_log[last, 0].copy()
            self._held.setflags(write=False)
        result = self.result()
        if side.divergence[0] is not None:
            self._stopped = SimulationDiverged(float(self.times[side.k_fail[0]]), side.divergence[0], result)
        return result

    # ----------------------------------------------------------------- result
    def result(self) -> SimulationResult:
        """The run so far as :func:`~smnn_pin.control_loop.run` gives it: the samples taken.

        Metrics per phase (:func:`~smnn_pin.metrics.compute_metrics`),
        :func:`~smnn_pin.results.save_result`, the plots and ``smnn-pin view`` take it
        as they take a result of ``run()``. A loop driven by :meth:`step` records
        ``config["control_loop"]`` (samples taken, samples missed).
        """
        if self._ref is None:
            raise ConfigurationError(
                f"This loop records to {self.out} and keeps no result in memory: read it with "
                "smnn_pin.results.load_trajectory after close()"
            )
        side = self._side
        side.finish()
        if self._driven_by == "step":
            side.wall = self._last - self._start
        config = dict(self.config)
        if self._driven_by == "step":
            config["control_loop"] = {"samples_taken": int(self._taken.sum()), "missed_samples": self.missed}
        taken = None if self._taken.all() else self._taken
        result = member_result(side, 0, self.times, self._ref, config, taken)
        return end_effector_logs(result, self._built)


def run(scenario: Scenario, *, raise_on_divergence: bool = False, sensor: Any = None) -> SimulationResult:
    """Build and simulate a scenario: its :class:`~smnn_pin.control_loop.ControlLoop` on its plant.

    The plant is the scenario's (:func:`true_plant`: the Pinocchio plant, or MuJoCo realising it).

    Args:
        scenario: The scenario.
        raise_on_divergence: Raise :class:`SimulationDiverged`; by default the
            partial result (``diverged = True``) is returned so studies can report it.
        sensor: Optional measurement model; default: the scenario's ``sensor`` spec.

    Returns:
        The result, its ``config`` holding the scenario and the scaling rules.
    """
    loop = ControlLoop(scenario, sensor=sensor)
    result = loop.run(loop.make_plant())
    if raise_on_divergence and loop.stopped is not None:
        raise loop.stopped
    return result


def end_effector_logs(result: SimulationResult, built: Built) -> SimulationResult:
    """For a Cartesian path: add ``ee_position`` (forward kinematics of q) and ``ee_target`` logs [m]."""
    logs, _ = built.ee_logs
    if logs is None:
        return result
    return replace(result, logs={**result.logs, **logs(result.t, result.q)})
