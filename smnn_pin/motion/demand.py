"""The torque a reference asks of the nominal arm, against its torque limits (a warning at build).

A run whose reference needs more torque than a joint's limit cannot track it, whatever the
controller: bravo7_no_ee's joint 2 holds 9.7 N m of gravity on the zoo's path against a 9 N m
limit, baxter's s1 more than its limit. :func:`peak_demand` is the nominal inverse dynamics
along the reference, tau = M(q_m) q_m'' + C(q_m, q_m') q_m' + G(q_m) (Pinocchio's RNEA), its
largest magnitude per joint; :func:`demand_warning` the one line that names each joint over
its limit, with the peak and the limit. The payload and the friction of a case come on top.
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Iterable

import numpy as np
import pinocchio as pin

from ..checks import check_times
from ..references import Reference, RefTrajectory
from ..robot import Robot

#: Time between the samples of the reference the check evaluates [s] (the reference's own
#: samples when they are farther apart).
DEMAND_STEP = 0.01


class TorqueDemandWarning(UserWarning):
    """The reference asks more torque of a joint than its limit (nominal inverse dynamics)."""


def peak_demand(robot: Robot, trajectory: RefTrajectory, step: float = DEMAND_STEP) -> np.ndarray:
    """Largest |tau| per joint (nv,) [N m] of the nominal inverse dynamics along the reference.

    Args:
        robot: The nominal robot (its payload as set).
        trajectory: The reference sampled at the controller period.
        step: Evaluate every ``step`` seconds of the trajectory [s], and the last sample whose
            torque acts (the one at the horizon is never applied: the run ends there).
    """
    t = trajectory.t
    ts = float(t[1] - t[0]) if t.size > 1 else step
    return peak_demand_of_segments(robot, [trajectory], t.size, ts, step)


def peak_demand_of_segments(
    robot: Robot, segments: Iterable[RefTrajectory], samples: int, ts: float, step: float = DEMAND_STEP
) -> np.ndarray:
    """:func:`peak_demand` of a reference given a segment at a time (memory bounded by a segment).

    Args:
        robot: The nominal robot.
        segments: The reference's samples in order, joined the ``samples`` samples at t_k = k ts.
        samples: How many samples the segments hold in all.
        ts: The controller period [s].
        step: As :func:`peak_demand`: the same rows are evaluated, so the peak is the same.
    """
    acting = max(samples - 1, 1)  # samples 0 .. N-2 hold their torque over a period
    stride = max(int(round(step / ts)), 1) if samples > 1 else 1
    rows = sorted({*range(0, acting, stride), acting - 1})
    model, data = robot.model, robot.data
    peak = np.zeros(robot.nv)
    at, offset = 0, 0
    for segment in segments:
        end = offset + segment.t.size
        while at < len(rows) and rows[at] < end:
            k = rows[at] - offset
            q = robot.coords_to_config(segment.qm[k])
            tau = pin.rnea(model, data, q, segment.dqm[k], segment.ddqm[k])
            peak = np.maximum(peak, np.abs(tau))
            at += 1
        offset = end
        if at == len(rows):
            break
    return peak


def demand_warning(robot: Robot, peak: np.ndarray, limit: np.ndarray) -> str | None:
    """One line naming every joint whose peak demand exceeds its limit, or None."""
    over = [j for j in range(robot.nv) if np.isfinite(limit[j]) and peak[j] > limit[j]]
    if not over:
        return None
    parts = ", ".join(f"{robot.joint_names[j]} {peak[j]:.3g} N m > {limit[j]:.3g} N m" for j in over)
    return (
        f"{robot.name}: the reference needs more torque than the limit of {parts} (peak of the "
        "nominal gravity and inverse dynamics along it); the run cannot track it there"
    )


def warn_torque_demand(
    robot: Robot,
    reference: Reference,
    horizon: float,
    ts: float,
    substep: float,
    limit: np.ndarray | None,
    trajectory: RefTrajectory | None = None,
) -> str | None:
    """Warn once, in one line (no source line under it), if the reference exceeds a limit.

    The same robot, reference and limit warn once per process (a sweep builds many members of
    one reference) and are evaluated once (:data:`_CHECKED`). ``trajectory``: the reference
    already sampled at (horizon, ts, substep), else it is sampled here a segment at a time.

    Returns:
        The warning's text, or None when the reference stays within every limit (or no limit).
    """
    if limit is None:
        return None
    key = json.dumps(
        [robot.name, robot.joint_names, reference.to_dict(), horizon, ts, np.asarray(limit).tolist()],
        sort_keys=True,
        default=str,
    )
    if key in _CHECKED:
        return _CHECKED[key]
    if trajectory is None:  # sampled a segment at a time: a long horizon in bounded memory
        samples = check_times(horizon, ts, substep)[0] + 1
        peak = peak_demand_of_segments(robot, reference.segments(horizon, ts, substep), samples, ts)
    else:
        peak = peak_demand(robot, trajectory)
    text = demand_warning(robot, peak, np.asarray(limit, dtype=float))
    _CHECKED[key] = text
    if text is not None:
        warnings.warn_explicit(
            text, TorqueDemandWarning, filename="smnn_pin.motion.demand", lineno=0, module="smnn_pin.motion"
        )
    return text


#: What :func:`warn_torque_demand` found per robot, reference and limit in this process.
_CHECKED: dict[str, str | None] = {}
