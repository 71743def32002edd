"""Real arms: the contract they sit behind, the interfaces that implement it, the drive.

* :class:`ArmInterface`, :class:`InterfaceFacts` (:mod:`smnn_pin.interfaces.base`):
  connect, read (t, q, v), start torque control, send a torque, stop safely, record; the
  interface's period, what it compensates, its limits.
* :class:`FrankaInterface` (:mod:`smnn_pin.interfaces.franka`): a Franka FR3 through
  ``pylibfranka`` (extra ``[franka]``, imported when it connects).
* :func:`drive` (:mod:`smnn_pin.interfaces.drive`): a scenario on an arm, from where it
  stands (``smnn-pin drive``), with :class:`TorqueCommand` (what is sent), :class:`Guard`
  and :func:`check_start` (the stop rules), :func:`plan_motion` (the motion) and
  :class:`ComputeTimes` (our compute time per cycle).
* :class:`FrankaSim`, :func:`fr3_mjcf` (:mod:`smnn_pin.interfaces.franka_sim`): franka-sim,
  the simulated FCI, on loopback.
"""

from __future__ import annotations

from .base import ArmInterface, InterfaceError, InterfaceFacts
from .command import TorqueCommand
from .drive import ComputeTimes, DriveOutcome, drive
from .franka import FrankaInterface
from .franka_sim import FrankaSim, fr3_mjcf
from .guard import Guard, check_start
from .reference import Plan, approach_move, plan_motion

__all__ = [
    "ArmInterface",
    "ComputeTimes",
    "DriveOutcome",
    "FrankaInterface",
    "FrankaSim",
    "Guard",
    "InterfaceError",
    "InterfaceFacts",
    "Plan",
    "TorqueCommand",
    "approach_move",
    "check_start",
    "drive",
    "fr3_mjcf",
    "plan_motion",
]
