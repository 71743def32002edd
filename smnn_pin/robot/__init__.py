"""Robot models: a fixed-base URDF chain loaded into Pinocchio, its dynamics, payloads and records.

- :mod:`.model`: :class:`Robot` (the model-and-data object), :class:`Payload`, frames
  (:func:`resolve_frame`).
- :mod:`.loading`: :func:`load_robot` from a URDF path, a URDF shipped in ``robots/``
  (:func:`shipped_robots`, :data:`ROBOTS_DIR`) or example-robot-data
  (:func:`example_robot_data_arms`); locking joints; one chain of a tree (:func:`chain_joints`).
- :mod:`.validation`: what makes a model simulable (:func:`check_urdf`, :func:`inertia_defect`).
- :mod:`.balance`: the option ``balance_inertia``: the smallest change that makes a link's inertia
  satisfy the triangle inequality (:class:`BalancedLink`, :class:`InertiaBalancedWarning`).
- :mod:`.record`: the robot's facts in a run record, and the robot rebuilt from them
  (:func:`robot_record`, :func:`rebuild_robot`).
"""

from __future__ import annotations

from .balance import BalancedLink, InertiaBalancedWarning, balance_moments
from .loading import (
    ROBOTS_DIR,
    chain_joints,
    example_robot_data_arms,
    example_robot_data_model,
    load_robot,
    shipped_robots,
)
from .model import END_EFFECTOR_PATTERNS, Payload, Robot, resolve_frame
from .record import check_robot_record, locked_values, rebuild_robot, robot_record
from .validation import INERTIA_ROUNDING, check_urdf, inertia_defect

__all__ = [
    "END_EFFECTOR_PATTERNS",
    "INERTIA_ROUNDING",
    "BalancedLink",
    "InertiaBalancedWarning",
    "Payload",
    "ROBOTS_DIR",
    "Robot",
    "balance_moments",
    "chain_joints",
    "check_robot_record",
    "check_urdf",
    "example_robot_data_arms",
    "example_robot_data_model",
    "inertia_defect",
    "load_robot",
    "locked_values",
    "rebuild_robot",
    "resolve_frame",
    "robot_record",
    "shipped_robots",
]
