"""Drive a real arm: :class:`~smnn_pin.control_loop.ControlLoop` at the arm's own clock.

:func:`drive` runs one scenario on an :class:`~smnn_pin.interfaces.base.ArmInterface`:

1. the motion is planned from the posture the arm is found in
   (:func:`~smnn_pin.interfaces.reference.plan_motion`) and written to ``OUT/reference.npz``;
   the scenario run is the given one with that file as its reference;
2. torque control starts; at every cycle the state is read (the arm sets the clock), the
   :class:`~smnn_pin.interfaces.guard.Guard` checks it, ``ControlLoop.step`` gives the
   controller's torque and :class:`~smnn_pin.interfaces.command.TorqueCommand` makes the
   command sent (minus gravity, clipped, rate-limited);
3. after the last sample, or when a stop rule fires, or on SIGINT/SIGTERM (noted by the
   caller's handler in ``signals``, acted on at the next cycle, never in the middle of one),
   the motion is finished
   on the next cycle (``motion_finished``) with the torque the arm applied last, and the arm
   holds;
4. the record is the one ``smnn-pin run`` writes, streamed to ``OUT`` as the motion runs (the
   loop's recorder: memory bounded by a window of samples, not by the session's length), plus
   the config entries ``interface`` (the interface's record: cycles lost,
   ``control_command_success_rate``, its pace) and ``drive`` (why it stopped, the start
   posture, the approach, our compute time per cycle). It is closed after the arm holds: after
   a signal, over the part that ran (``"interrupted"``, as ``run``'s).

The compute time per cycle is ours alone: from the return of the state read to the command
handed to the interface (the guard, the controller, the command), kept as a histogram of
microseconds (:class:`ComputeTimes`: fixed memory, nothing allocated per cycle). The motion runs
with the setup's objects frozen out of the garbage collector (``gc.freeze``), so no collection
of them lands in a cycle.
"""

from __future__ import annotations

import contextlib
import gc
import math
import signal
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator

import numpy as np

from ..assembly import build
from ..control_loop import ControlLoop
from ..exceptions import ConfigurationError, SimulationDiverged
from ..scenario import Scenario
from .base import ArmInterface, InterfaceError, InterfaceFacts
from .command import RATE_MARGIN, TorqueCommand
from .guard import Guard, check_start
from .reference import Plan, plan_motion, write_plan

#: Samples per window of the streamed record: its reference is read, and its records written, at the
#: first sample of each window, inside that cycle; a small window keeps that cycle's work short.
WINDOW = 250
#: The interpreter's thread switch interval during a motion [s] (Python's default: 5 ms): the longest
#: the recorder's writer thread (``write_behind``) can keep the cycle waiting for the GIL.
SWITCH_INTERVAL = 1e-4


@dataclass
class DriveOutcome:
    """How a drive ended.

    Attributes:
        out: The folder the record was written to (``load_trajectory(out)`` reads it), or None
            for a dry run.
        stop: Why the motion stopped before its end (one line), or None.
        signal: The signal that stopped it (SIGINT, SIGTERM), or None.
        plan: The motion planned from the arm's posture.
        record: The interface's record.
        metrics: The run's metrics (as ``metrics.json``), or None for a dry run.
    """

    out: Path | None
    stop: str | None
    signal: int | None
    plan: Plan
    record: dict[str, Any] = field(default_factory=dict)
    metrics: dict[str, Any] | None = None


def describe(plan: Plan, scenario: Scenario, q_found: np.ndarray) -> str:
    """What a drive of ``scenario`` from ``q_found`` would run (a few lines)."""
    robot = plan.robot
    posture = " ".join(f"{x:.4f}" for x in robot.config_to_coords(q_found))
    ref = scenario.reference if isinstance(scenario.reference, str) else type(scenario.reference).__name__
    return "\n".join(
        [
            f"robot {robot.name} ({robot.nv} joints)  controller {scenario.controller}  reference {ref}",
            f"  found at q = {posture} rad",
            f"  approach {plan.approach:g} s, then {scenario.horizon:g} s of motion: "
            f"{plan.horizon:g} s at Ts = {scenario.ts:g} s ({len(plan.trajectory.t)} samples)",
        ]
    )


def drive(
    scenario: Scenario,
    arm: ArmInterface,
    out: Path,
    *,
    dry_run: bool = False,
    guard_options: dict[str, Any] | None = None,
    echo: Callable[[str], None] = print,
    signals: list[int] | None = None,
) -> DriveOutcome:
    """Run ``scenario`` on ``arm`` from where it stands; write the record to ``out``.

    Args:
        scenario: The run (robot = the arm's URDF, controller, reference, horizon, Ts).
        arm: A connected interface.
        out: The output folder (``metrics.json``, ``trajectory.npz``, ``reference.npz``).
        dry_run: Read the state, check the URDF against it, print the plan, send nothing.
        guard_options: Options of the :class:`~smnn_pin.interfaces.guard.Guard`.
        echo: Where the plan is printed.
        signals: The signals received so far, appended to by the caller's handler (e.g.
            :func:`~smnn_pin.studies.interrupts.shielded`); one stops the motion at the next cycle.

    Raises:
        ConfigurationError: The URDF does not fit the arm (joint count, limits), a bad
            scenario or Ts other than the arm's period.
        InterfaceError: The arm refused torque control.
    """
    facts = arm.facts
    if not math.isclose(scenario.ts, facts.period, rel_tol=1e-9):
        raise ConfigurationError(
            f"--ts {scenario.ts:g} s is not the {facts.name} interface's period {facts.period:g} s"
        )
    _, q_found, _ = arm.read()
    robot = build(scenario, check_step=False).robot
    check_start(robot, facts, q_found, **_margin(guard_options))
    plan = plan_motion(scenario, robot, q_found)
    echo(describe(plan, scenario, q_found))
    if dry_run:
        return DriveOutcome(None, None, None, plan, arm.record())
    out.mkdir(parents=True, exist_ok=True)
    motion = write_plan(plan, str(out / "reference.npz"))
    run_scenario = loop_scenario(scenario, facts).with_(
        reference=motion, horizon=plan.horizon, amplitude=None
    )
    loop = ControlLoop(run_scenario, out=out, window=WINDOW, write_behind=True)
    command = TorqueCommand(loop.robot.copy(), facts)
    guard = Guard(loop.robot, facts.period, **(guard_options or {}))
    seen = [] if signals is None else signals
    compute = ComputeTimes()
    try:
        stop = _run(arm, loop, command, guard, seen, compute)
    except BaseException:
        arm.stop()
        loop.close()  # keep what ran
        raise
    arm.stop()
    record = arm.record()
    loop.config["interface"] = record
    loop.config["drive"] = {
        "stop": stop,
        "signal": seen[0] if seen else None,
        "start_posture": plan.robot.config_to_coords(q_found).tolist(),
        "approach_s": plan.approach,
        "motion_s": float(scenario.horizon),
        "guard": {
            "position_margin": guard.position_margin,
            "velocity_fraction": guard.velocity_fraction,
            "max_lost": guard.max_lost,
        },
        "compute_us": compute.stats(),
    }
    metrics = loop.close(seen[0] if seen else None)
    return DriveOutcome(out, stop, seen[0] if seen else None, plan, record, metrics)


def loop_scenario(scenario: Scenario, facts: InterfaceFacts) -> Scenario:
    """``scenario`` with the interface's delay and torque rate limit, which the controller's rule reads.

    What the scenario leaves at its defaults (no delay, no rate limit) comes from the arm's facts:
    its ``delay`` and the rate the command may use (``RATE_MARGIN`` times its torque rate limit,
    the step :class:`~smnn_pin.interfaces.command.TorqueCommand` allows). A scenario's own values
    are kept (e.g. a stricter rate limit). ``rerun`` then simulates the same delay and rate limit.
    """
    changes: dict[str, Any] = {}
    if scenario.delay == 0 and facts.delay:
        changes["delay"] = facts.delay
    if scenario.torque_rate_limit is None:
        changes["torque_rate_limit"] = RATE_MARGIN * facts.torque_rate_limit
    return scenario.with_(**changes) if changes else scenario


def _margin(options: dict[str, Any] | None) -> dict[str, Any]:
    margin = (options or {}).get("position_margin")
    return {} if margin is None else {"margin": margin}


class ComputeTimes:
    """Our compute time per cycle as a histogram of whole microseconds (fixed memory).

    Args:
        top: The largest time binned [us]; longer ones count in the last bin (their maximum is kept).
    """

    def __init__(self, top: int = 100_000):
        self.counts = np.zeros(top + 1, dtype=np.int64)
        self.top = top
        self.longest = 0.0

    def add(self, seconds: float) -> None:
        """Count one cycle's compute time [s]."""
        us = seconds * 1e6
        self.counts[min(int(us), self.top)] += 1
        if us > self.longest:
            self.longest = us

    def stats(self) -> dict[str, Any]:
        """p50, p99 (to the microsecond), max [us] and the count of cycles."""
        cycles = int(self.counts.sum())
        if not cycles:
            return {"cycles": 0, "p50": None, "p99": None, "max": None}
        cumulative = np.cumsum(self.counts)
        p50, p99 = (float(np.searchsorted(cumulative, q * cycles)) for q in (0.5, 0.99))
        return {"cycles": cycles, "p50": p50, "p99": p99, "max": self.longest}


@contextlib.contextmanager
def quiet_interpreter() -> Iterator[None]:
    """While active: the objects made so far frozen out of the collector, a short switch interval.

    ``gc.freeze`` after a collection: what the setup made is never traversed again, so no long
    collection lands in a cycle. The switch interval (:data:`SWITCH_INTERVAL`) bounds how long the
    recorder's writer thread can keep the cycle waiting for the GIL.
    """
    gc.collect()
    gc.freeze()
    switch = sys.getswitchinterval()
    sys.setswitchinterval(SWITCH_INTERVAL)
    try:
        yield
    finally:
        sys.setswitchinterval(switch)
        gc.unfreeze()


def _run(
    arm: ArmInterface,
    loop: ControlLoop,
    command: TorqueCommand,
    guard: Guard,
    seen: list[int],
    compute: ComputeTimes,
) -> str | None:
    """The cycles of one motion (compute times into ``compute``); why it stopped early, or None."""
    names: dict[int, str] = {int(signal.SIGINT): "SIGINT (Ctrl-C)", int(signal.SIGTERM): "SIGTERM"}
    with quiet_interpreter():
        arm.start()
        t = 0.0
        try:
            while True:
                t, q, v = arm.read()
                began = time.perf_counter()
                stop = guard.state(t, q, v)
                if stop is None and seen:
                    stop = f"{names.get(seen[0], f'signal {seen[0]}')} at t = {t:.3f} s"
                if stop is not None:
                    arm.send(arm.applied, finish=True)
                    return stop
                try:
                    tau = loop.step(min(t, loop.horizon), q, v)
                except SimulationDiverged as err:
                    arm.send(arm.applied, finish=True)
                    return f"the controller stopped at t = {t:.3f} s: {err}"
                sent = command(tau, q, arm.applied)
                stop = guard.torque(t, tau, "controller torque") or guard.torque(t, sent, "command")
                if stop is not None:
                    arm.send(arm.applied, finish=True)
                    return stop
                arm.send(sent, finish=loop.done)
                compute.add(time.perf_counter() - began)
                if loop.done:
                    return None
        except InterfaceError as err:
            return f"at t = {t:.3f} s: {err}"
