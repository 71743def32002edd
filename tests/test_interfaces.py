"""The arm contract's pieces without a server: the command, the stop rules, the plan, the drive loop.

The drive loop runs here on :class:`CompensatedArm`, a Pinocchio plant of the FR3 behind the
arm contract that adds the gravity torque to what it is sent, as the FCI does (the FCI's
facts, its clock advancing 1 ms a cycle). franka-sim's tests are in test_drive_franka.py.
"""

from __future__ import annotations

import signal
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from smnn_pin import ControlLoop
from smnn_pin.exceptions import ConfigurationError
from smnn_pin.interfaces import (
    ArmInterface,
    ComputeTimes,
    FrankaInterface,
    Guard,
    InterfaceFacts,
    TorqueCommand,
    approach_move,
    check_start,
    drive,
    plan_motion,
)
from smnn_pin.motion import JointTrajectory
from smnn_pin.plants import Plant
from smnn_pin.records import rerun
from smnn_pin.results import load_trajectory
from smnn_pin.robot import Robot, load_robot
from smnn_pin.scenario import Scenario

#: Where franka-sim's FR3 starts (its ARM_INITIAL_Q), inside every limit.
POSTURE = np.array([0.0, 0.0, 0.0, -1.57, 0.0, 1.57, 0.785])


@pytest.fixture(scope="module")
def fr3() -> Robot:
    return load_robot("fr3")


def scenario(**changes: Any) -> Scenario:
    base = Scenario(robot="fr3", controller="ct", horizon=1.0, payload_time=None, disturbance_time=None)
    return base.with_(torque_limit="urdf", **changes)


class CompensatedArm:
    """The FR3 as a Pinocchio plant behind :class:`ArmInterface`, adding G(q) to the command."""

    facts = FrankaInterface.facts

    def __init__(
        self, robot: Robot, q0: np.ndarray, *, signal_at: int | None = None, signals: list[int] | None = None
    ):
        self.robot = robot.copy()
        self.plant = Plant(robot.copy(), substep=1e-4)
        self.plant.reset(q0, np.zeros(robot.nv))
        self.applied = np.zeros(robot.nv)
        self.sent: list[tuple[np.ndarray, bool]] = []
        self.running = False
        self.cycle = 0
        self.signal_at, self.signals = signal_at, signals

    def connect(self) -> None:
        pass

    def read(self) -> tuple[float, np.ndarray, np.ndarray]:
        if self.running and self.sent:
            q, _ = self.plant.state()
            self.plant.step(self.cycle * 1e-3, self.applied + self.robot.gravity(q), 1e-3)
            self.cycle += 1
        if self.signal_at is not None and self.cycle == self.signal_at and self.signals is not None:
            self.signals.append(int(signal.SIGINT))
        q, v = self.plant.state()
        return self.cycle * 1e-3, q, v

    def start(self) -> None:
        self.running, self.cycle = True, 0

    def send(self, tau: np.ndarray, *, finish: bool = False) -> None:
        assert self.running, "a command outside a motion"
        self.applied = np.array(tau, dtype=float)
        self.sent.append((self.applied.copy(), finish))
        self.running = not finish

    def stop(self) -> None:
        self.running = False

    def record(self) -> dict[str, Any]:
        return {**FrankaInterface.facts.to_dict(), "cycles": len(self.sent), "cycles_lost": 0}


def test_the_compensated_arm_meets_the_contract(fr3: Robot) -> None:
    assert isinstance(CompensatedArm(fr3, POSTURE), ArmInterface)


# ----------------------------------------------------------------- the command
def test_the_command_is_the_torque_less_gravity_clipped_and_rate_limited(fr3: Robot) -> None:
    command = TorqueCommand(fr3, FrankaInterface.facts)
    gravity = fr3.gravity(POSTURE).copy()
    applied = np.zeros(7)
    # the controller's torque is the gravity torque: the FCI adds it back, nothing to send
    np.testing.assert_allclose(command(gravity, POSTURE, applied), 0.0, rtol=0, atol=1e-12)
    # a step of 5 N m: at most 0.99 x 1000 N m/s x 1 ms (the margin) from the command applied last
    step = 0.99 * FrankaInterface.facts.torque_rate_limit * FrankaInterface.facts.period
    sent = command(gravity + 5.0, POSTURE, applied)
    np.testing.assert_allclose(sent, step, rtol=1e-12)
    assert np.all(
        np.abs(sent - applied) <= FrankaInterface.facts.torque_rate_limit * FrankaInterface.facts.period
    )
    # far beyond the effort limit from next to it: clipped to the limit, then the rate
    limit = np.asarray(FrankaInterface.facts.effort_limit)
    near = limit - 0.5
    np.testing.assert_allclose(command(gravity + 1e4, POSTURE, near), limit, rtol=1e-12)


def test_the_command_refuses_a_robot_of_another_joint_count(fr3: Robot) -> None:
    facts = InterfaceFacts("six", 6, 1e-3, ("gravity",), np.ones(6), 1000.0)
    with pytest.raises(ConfigurationError, match="has 7 joints; the six interface drives 6"):
        TorqueCommand(fr3, facts)


# -------------------------------------------------------------- the stop rules
def test_the_guard_names_the_rule_the_joint_and_the_time(fr3: Robot) -> None:
    guard = Guard(fr3, 1e-3)
    v = np.zeros(7)
    assert guard.state(0.0, POSTURE, v) is None
    lower, upper = fr3.coordinate_limits()
    q = POSTURE.copy()
    q[3] = upper[3] - 0.005  # inside the URDF's limit, outside the 0.01 rad margin
    assert "joint position outside the limits at t = 0.001 s: joint4" in guard.state(0.001, q, v)
    fast = v.copy()
    fast[1] = -0.96 * fr3.velocity_limit[1]
    assert "joint velocity outside the limits at t = 0.002 s: joint2" in guard.state(0.002, POSTURE, fast)
    # 11 cycles lost since the last read: a missed deadline (10 are allowed)
    assert "missed deadline at t = 0.014 s: 11 cycles" in guard.state(0.014, POSTURE, v)
    assert guard.state(0.015, POSTURE, v) is None
    tau = np.zeros(7)
    tau[6] = np.nan
    assert guard.torque(0.5, tau, "command") == "non-finite command at t = 0.500 s: joint7 = nan"


def test_check_start_refuses_the_wrong_arm_or_a_posture_outside_the_limits(fr3: Robot) -> None:
    check_start(fr3, FrankaInterface.facts, POSTURE)
    with pytest.raises(ConfigurationError, match=r"has 7 joints .* the six arm reports 6"):
        check_start(fr3, InterfaceFacts("six", 6, 1e-3, ("gravity",), np.ones(6), 1000.0), POSTURE[:6])
    q = POSTURE.copy()
    q[3] = 0.0  # joint4's upper limit is -0.1458 rad
    with pytest.raises(ConfigurationError, match="stands outside the URDF fr3's limits: joint4 = 0.0000 rad"):
        check_start(fr3, FrankaInterface.facts, q)


# -------------------------------------------------------------------- the plan
def test_the_sinusoid_is_centred_on_the_posture_found(fr3: Robot) -> None:
    plan = plan_motion(scenario(horizon=2.0), fr3, POSTURE)
    assert plan.approach == 0.0 and plan.horizon == pytest.approx(2.0)
    q = plan.trajectory.q
    assert q.shape == (2001, 7)
    np.testing.assert_array_equal(q[0], POSTURE)  # q_m(0) = the centre
    # every joint moves, around the posture, within the URDF's limits
    lower, upper = fr3.coordinate_limits()
    assert np.all(q.max(axis=0) - q.min(axis=0) > 0.1)
    assert np.all((q >= lower) & (q <= upper))


def test_a_motion_elsewhere_starts_with_a_move_within_the_limits(fr3: Robot) -> None:
    goal = POSTURE + np.array([0.4, -0.3, 0.2, -0.3, 0.5, 0.4, -0.6])
    file_motion = JointTrajectory(np.array([0.0, 1.0]), np.stack([goal, goal]))
    plan = plan_motion(scenario(reference=file_motion, horizon=1.0), fr3, POSTURE)
    assert plan.approach > 0.0
    q = plan.trajectory.q
    np.testing.assert_array_equal(q[0], POSTURE)
    n = round(plan.approach / 1e-3)
    np.testing.assert_allclose(q[n], goal, rtol=0, atol=1e-12)
    move = approach_move(fr3, POSTURE, goal, 1e-3)
    speed = np.abs(np.diff(move, axis=0)).max(axis=0) / 1e-3
    acc = np.abs(np.diff(move, 2, axis=0)).max(axis=0) / 1e-6
    # the quintic's peaks, sampled at 1 ms: within half the limits (1 % for the sampling)
    assert np.all(speed <= 1.01 * 0.5 * fr3.velocity_limit)
    assert np.all(acc <= 1.01 * 0.5 * 2.0 * fr3.velocity_limit)


# ---------------------------------------------------------------- the drive loop
def test_drive_tracks_on_a_gravity_compensated_arm_and_records_it(fr3: Robot, tmp_path: Path) -> None:
    arm = CompensatedArm(fr3, POSTURE)
    outcome = drive(scenario(), arm, tmp_path, echo=lambda line: None)
    assert outcome.stop is None and outcome.signal is None
    assert outcome.metrics is not None and not outcome.metrics["diverged"]
    rms = np.array(outcome.metrics["phases"][0]["rms_error"])
    # computed torque on the exact model: sampled at 1 ms it tracks to about 1e-4 rad (as simulated),
    # G(q) held over each cycle adds little
    assert np.all(rms < 1e-3), rms
    assert arm.sent[-1][1] and not any(finish for _, finish in arm.sent[:-1])  # finished once, last
    result = load_trajectory(tmp_path)
    assert result.t[-1] == pytest.approx(1.0) and len(result.t) == 1001
    config = result.config
    assert config["interface"]["name"] == "franka" and config["drive"]["stop"] is None
    assert config["drive"]["compute_us"]["cycles"] == 1001
    np.testing.assert_array_equal(config["drive"]["start_posture"], POSTURE)
    # rerun: the same scenario from the record (its reference.npz), simulated
    again = rerun(tmp_path / "metrics.json")
    np.testing.assert_array_equal(again.qm, result.qm)


def test_a_signal_finishes_the_motion_on_the_next_cycle(fr3: Robot, tmp_path: Path) -> None:
    signals: list[int] = []
    arm = CompensatedArm(fr3, POSTURE, signal_at=100, signals=signals)
    outcome = drive(scenario(), arm, tmp_path, echo=lambda line: None, signals=signals)
    assert outcome.signal == signal.SIGINT
    assert outcome.stop == "SIGINT (Ctrl-C) at t = 0.100 s"
    tau, finish = arm.sent[-1]
    assert finish and len(arm.sent) == 101  # 100 commands, then the finishing one
    np.testing.assert_array_equal(tau, arm.sent[-2][0])  # holding the torque applied last
    result = load_trajectory(tmp_path)
    assert result.t[-1] == pytest.approx(0.099) and result.config["drive"]["signal"] == signal.SIGINT
    # the streamed record, closed over what ran
    assert outcome.metrics is not None and outcome.metrics["interrupted"] == {"signal": "SIGINT", "t": 0.099}


def test_a_ts_other_than_the_arms_period_is_refused(fr3: Robot, tmp_path: Path) -> None:
    with pytest.raises(ConfigurationError, match="--ts 0.002 s is not the franka interface's period 0.001 s"):
        drive(scenario(ts=2e-3), CompensatedArm(fr3, POSTURE), tmp_path, echo=lambda line: None)


def test_the_drive_tells_the_controller_the_fcis_delay_and_rate_and_slews_once(
    fr3: Robot, tmp_path: Path
) -> None:
    arm = CompensatedArm(fr3, POSTURE)
    outcome = drive(scenario(controller="smnn:practical"), arm, tmp_path, echo=lambda line: None)
    assert outcome.stop is None and outcome.metrics is not None and not outcome.metrics["diverged"]
    # the practical rule on a 1 kHz loop of one cycle's delay, slewing at 0.99 x 1000 N m/s, tracks
    # to about 1e-4 rad on the exact model (as simulated with the franka-fci preset)
    assert np.all(np.array(outcome.metrics["phases"][0]["rms_error"]) < 1e-3)
    result = load_trajectory(tmp_path)
    recorded = result.config["scenario"]
    assert recorded["delay"] == 1 and recorded["torque_rate_limit"] == pytest.approx(990.0)
    step = 0.99 * 1000.0 * 1e-3
    sent = np.array([command for command, _ in arm.sent])[: len(result.t)]
    assert np.all(np.abs(np.diff(sent, axis=0)) <= step + 1e-9)  # the FCI's limit, kept
    # what is sent is the controller's (already slewed) torque minus gravity; the drive's own limiter
    # only takes off what the change of G(q) over a cycle adds, so the controller knows what the arm gets
    gravity = np.array([fr3.gravity(q) for q in result.q])
    gap = np.abs(sent - np.clip(result.tau - gravity, -arm.facts.effort_limit, arm.facts.effort_limit))
    d_gravity = np.abs(np.diff(gravity, axis=0))
    assert np.all(gap[1:] <= d_gravity + gap[:-1] + 1e-9)  # (1e-9 N m: rounding of ~100 N m sums)
    assert np.mean(gap.max(axis=1) > 1e-9) < 0.01


# ------------------------------------------------------------- the streamed record
def test_the_drives_streamed_record_is_the_in_memory_one(fr3: Robot, tmp_path: Path) -> None:
    # what drive runs: a motion file (its reference.npz), the FCI's delay and rate, windows of 250
    # samples written from a thread of their own (write_behind)
    plan = plan_motion(scenario(horizon=1.1), fr3, POSTURE)
    np.savez(tmp_path / "motion.npz", t=plan.trajectory.t, q=plan.trajectory.q)
    motion = JointTrajectory.from_npz(tmp_path / "motion.npz")
    sc = scenario(controller="smnn:practical", reference=motion, delay=1, torque_rate_limit=990.0)
    out = tmp_path / "out"

    def by_hand(loop: ControlLoop) -> None:
        plant = loop.make_plant()
        plant.reset(loop.q0, loop.v0)
        for k, t in enumerate(loop.times.tolist()):
            tau = loop.step(t, *plant.state())
            if k < loop.n:
                plant.step(t, tau, 1e-3)

    memory = ControlLoop(sc)
    by_hand(memory)
    reference = memory.result()
    streamed = ControlLoop(sc, out=out, window=250, write_behind=True)
    by_hand(streamed)
    metrics = streamed.close()
    assert metrics is not None and metrics["record"]["samples"] == 1001
    back = load_trajectory(out)
    for name in reference.arrays:
        assert getattr(back, name).tobytes() == getattr(reference, name).tobytes(), name
    for name in reference.logs:
        assert back.logs[name].tobytes() == reference.logs[name].tobytes(), name
    assert not (out / "trajectory.parts").exists()


def test_a_window_of_no_samples_is_refused() -> None:
    with pytest.raises(ConfigurationError, match="window must be at least 1 sample, got 0"):
        ControlLoop(scenario(), out="unused", window=0)


def test_the_compute_times_give_the_percentiles_to_the_microsecond() -> None:
    rng = np.random.default_rng(1)
    seconds = rng.lognormal(np.log(200e-6), 0.5, 20_000)
    times = ComputeTimes()
    for s in seconds:
        times.add(float(s))
    stats = times.stats()
    us = seconds * 1e6
    assert stats["cycles"] == us.size and stats["max"] == pytest.approx(us.max(), rel=1e-12)
    # the histogram's bins are whole microseconds: its percentiles are within one of numpy's
    for key, q in (("p50", 50), ("p99", 99)):
        assert abs(stats[key] - np.percentile(us, q)) <= 1.0, key
    assert ComputeTimes().stats() == {"cycles": 0, "p50": None, "p99": None, "max": None}
