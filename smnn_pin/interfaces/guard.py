"""When a drive stops the motion by itself: the state outside the limits, a bad torque, a late cycle.

:class:`Guard` checks every cycle, before the command is sent, and names the first rule
broken (one line, with the joint, the value, the bound and the time):

* a joint position outside the URDF's limits narrowed by ``position_margin`` [rad];
* a joint speed above ``velocity_fraction`` of the URDF's velocity limit;
* a torque that is not finite (the controller's or the command's);
* a missed deadline: more than ``max_lost`` cycles of the arm's clock passed since the last
  state read (the FCI itself aborts after 20 in a row; stopping earlier lets the drive
  finish the motion itself and keep the record).

The same checks, on the state found before a motion, are :func:`check_start` (with the joint
count): what ``smnn-pin drive --dry-run`` verifies.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..exceptions import ConfigurationError
from ..robot import Robot
from .base import InterfaceFacts

#: How far inside the URDF's position limits the joints must stay [rad].
POSITION_MARGIN = 0.01
#: The fraction of the URDF's velocity limit the joints may reach.
VELOCITY_FRACTION = 0.95
#: Cycles lost since the last state read that count as a missed deadline.
MAX_LOST = 10


@dataclass
class Guard:
    """The stop rules of a drive (see the module docstring).

    Args:
        robot: The nominal robot (its joint names and URDF limits).
        period: The interface's period [s].
        position_margin: [rad] inside the position limits.
        velocity_fraction: Of the velocity limits.
        max_lost: Cycles lost in a row that stop the motion.
    """

    robot: Robot
    period: float
    position_margin: float = POSITION_MARGIN
    velocity_fraction: float = VELOCITY_FRACTION
    max_lost: int = MAX_LOST

    def __post_init__(self) -> None:
        lower, upper = self.robot.coordinate_limits()
        self.lower = lower + self.position_margin
        self.upper = upper - self.position_margin
        self.speed = self.velocity_fraction * self.robot.velocity_limit
        self._t_last: float | None = None

    def state(self, t: float, q: np.ndarray, v: np.ndarray) -> str | None:
        """The rule the state at ``t`` [s] breaks (one line), or None."""
        names = self.robot.joint_names
        last, self._t_last = self._t_last, t
        lost = 0 if last is None else int(round((t - last) / self.period)) - 1
        if lost > self.max_lost:
            return (
                f"missed deadline at t = {t:.3f} s: {lost} cycles of {self.period * 1e3:g} ms "
                f"passed without a command (more than {self.max_lost})"
            )
        theta = q if self.robot.is_euclidean else self.robot.config_to_coords(q)
        # the cycle's fast path: one pass over each bound (NaN fails every comparison)
        if (theta >= self.lower).all() and (theta <= self.upper).all() and (np.abs(v) <= self.speed).all():
            return None
        for j in np.flatnonzero(~np.isfinite(theta) | ~np.isfinite(v)):
            return f"non-finite state at t = {t:.3f} s: {names[j]} q = {theta[j]:g}, v = {v[j]:g}"
        for j in np.flatnonzero((theta < self.lower) | (theta > self.upper)):
            return (
                f"joint position outside the limits at t = {t:.3f} s: {names[j]} = {theta[j]:.4f} rad, "
                f"allowed [{self.lower[j]:.4f}, {self.upper[j]:.4f}] "
                f"(URDF limits less {self.position_margin:g})"
            )
        for j in np.flatnonzero(np.abs(v) > self.speed):
            return (
                f"joint velocity outside the limits at t = {t:.3f} s: {names[j]} = {v[j]:.3f} rad/s, "
                f"allowed {self.speed[j]:.3f} ({self.velocity_fraction:g} of the URDF's)"
            )
        return None

    def torque(self, t: float, tau: np.ndarray, what: str) -> str | None:
        """One line if ``tau`` (``what``: the controller's torque, the command) is not finite."""
        if np.isfinite(tau).all():
            return None
        bad = np.flatnonzero(~np.isfinite(tau))
        if bad.size:
            j = int(bad[0])
            return f"non-finite {what} at t = {t:.3f} s: {self.robot.joint_names[j]} = {tau[j]:g}"
        return None


def check_start(robot: Robot, facts: InterfaceFacts, q: np.ndarray, margin: float = POSITION_MARGIN) -> None:
    """Refuse a robot that is not the arm's (joint count) or an arm found outside its limits.

    Raises:
        ConfigurationError: One line naming the robot, the joint and the bound.
    """
    if robot.nv != facts.nv or q.shape != (robot.nq,):
        raise ConfigurationError(
            f"The URDF {robot.name} has {robot.nv} joints {robot.joint_names}; the {facts.name} arm "
            f"reports {q.size}: give the arm's own URDF (--robot)"
        )
    lower, upper = robot.coordinate_limits()
    theta = robot.config_to_coords(q)
    outside = np.flatnonzero((theta < lower + margin) | (theta > upper - margin))
    if outside.size:
        j = int(outside[0])
        raise ConfigurationError(
            f"The arm stands outside the URDF {robot.name}'s limits: "
            f"{robot.joint_names[j]} = {theta[j]:.4f} rad, "
            f"limits [{lower[j]:.4f}, {upper[j]:.4f}] less {margin:g}: move it inside (or check the URDF)"
        )
