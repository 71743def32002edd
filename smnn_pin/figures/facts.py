"""What the figures of a run need beyond its signals: joint names, units, torque limits, gains.

Everything comes from the run's recorded configuration (``metrics.json``'s
``config``, the same as ``SimulationResult.config``) and the robot it names:

* joint names and units from the URDF (the record's ``model``, rebuilt by
  :func:`smnn_pin.robot.rebuild_robot`; records without one name the robot in
  their ``scenario``);
* the torque limit of each joint: the plant's (``--torque-limit``, what the run
  was clipped to), else the URDF's effort limit;
* the controller's gains: those of its search space
  (:func:`smnn_pin.controllers.gains.search_space`), read from its recorded options.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from ..controllers.gains import search_space
from ..exceptions import SmnnPinError
from ..plots import recorded_controller
from ..robot import Robot, load_robot, rebuild_robot

#: Controller families whose diagnostics figure is drawn (``smnn``, ``smnn:practical``, ``nn``, ...).
SMNN_FAMILY = ("smnn", "nn")


@dataclass(frozen=True)
class RunFacts:
    """The labels and limits of a run's figures and tables.

    Attributes:
        robot: The robot's name (``ur5``, ``two_link_wai2003``, ...).
        joint_names: One per joint, from the URDF.
        units: ``rad`` (revolute) or ``m`` (prismatic) per joint.
        limits: Torque limit per joint (nv,) in [N m] (inf: none known).
        controller: The controller's registry name.
        note: Why a fact is missing (the robot could not be rebuilt), else empty.
    """

    robot: str
    joint_names: tuple[str, ...]
    units: tuple[str, ...]
    limits: np.ndarray
    controller: str
    note: str = ""

    @property
    def smnn_family(self) -> bool:
        """The controller is an SMNN or an NN (it logs S, eps and the network)."""
        return self.controller.split(":", 1)[0] in SMNN_FAMILY


def robot_of(config: Mapping[str, Any]) -> Robot:
    """The run's robot, rebuilt from its record (checked against it), or from its scenario.

    Raises:
        SmnnPinError: The robot cannot be found or differs from the record.
    """
    if isinstance(config.get("model"), dict):
        return rebuild_robot(config["model"])
    scen = config.get("scenario") or {}
    return load_robot(
        scen.get("robot", config.get("robot", "two_link_wai2003")),
        locked_joints=scen.get("locked_joints") or (),
        lock_values=scen.get("lock_values") or None,
        package_dirs=scen.get("package_dirs") or (),
        end_effector=scen.get("end_effector"),
        tip=scen.get("tip"),
        base=scen.get("base"),
        balance_inertia=bool(scen.get("balance_inertia", False)),
    )


def plant_limits(config: Mapping[str, Any], nv: int) -> np.ndarray | None:
    """The plant's torque limit per joint (nv,) [N m] as recorded (inf: none), None if it had none."""
    plant = config.get("plant")
    lim = plant.get("torque_limit") if isinstance(plant, dict) else None
    if lim is None:
        return None
    arr = np.array([np.inf if x is None else float(x) for x in np.ravel(lim)], dtype=float)
    return np.broadcast_to(arr, (nv,)).copy() if arr.size in (1, nv) else None


def run_facts(config: Mapping[str, Any], nv: int, robot: Robot | None = None) -> RunFacts:
    """The facts of a run from its configuration (module docstring).

    Args:
        config: The run's configuration (``SimulationResult.config``, ``metrics.json``'s ``config``).
        nv: Number of joints of the run.
        robot: The run's nominal robot, if at hand (else rebuilt from the record).

    Returns:
        The facts; if the robot cannot be rebuilt (its URDF moved or changed), joint
        names from the record, the plant's limits only, and a ``note`` saying why.
    """
    note = ""
    if robot is None:
        try:
            robot = robot_of(config)
        except SmnnPinError as err:
            note = f"the robot could not be rebuilt from the record ({err}): no URDF names or limits"
    if robot is not None and robot.nv != nv:
        note, robot = f"the rebuilt robot has {robot.nv} joints, the run {nv}", None
    model: Mapping[str, Any] = config["model"] if isinstance(config.get("model"), dict) else {}
    if robot is not None:
        names = tuple(robot.joint_names)
        units = tuple(
            "m" if k.replace("JointModel", "").startswith("P") else "rad" for k in robot.joint_types
        )
        urdf = robot.effort_limit
        urdf = np.where(np.isfinite(urdf) & (urdf > 0), urdf, np.inf)
    else:
        recorded = model.get("joint_names") or [f"joint {j + 1}" for j in range(nv)]
        names, units, urdf = tuple(recorded), ("rad",) * nv, np.full(nv, np.inf)
    plant = plant_limits(config, nv)
    limits = urdf if plant is None else np.where(np.isfinite(plant), plant, urdf)
    name = robot.name if robot is not None else str(model.get("name", config.get("robot", "?")))
    return RunFacts(name, names, units, limits, recorded_controller(config), note)


def gains_text(config: Mapping[str, Any]) -> str:
    """The controller's tunable gains as recorded, e.g. ``lam=40`` (``defaults``: none declared).

    Per-joint gains with one value are shown as that value; factors of a rule only
    when set to another value than their default (then the rule's ``lam`` leads).
    """
    name = recorded_controller(config)
    recorded: Mapping[str, Any] = config["controller"] if isinstance(config.get("controller"), dict) else {}
    try:
        space = search_space(name)
    except SmnnPinError:
        options = (config.get("scenario") or {}).get("controller_options") or {}
        return " ".join(f"{k}={_short(v)}" for k, v in options.items()) or "defaults"
    parts = []
    for gain in space.values():
        value = recorded.get(gain.option or gain.name)
        if gain.key is not None:  # a factor on what a rule makes: shown only when set
            value = value.get(gain.key) if isinstance(value, dict) else None
            value = None if value == gain.default else value
        elif gain.index is not None and isinstance(value, list) and gain.index < len(value):
            value = value[gain.index]
        if value is not None:
            parts.append(f"{gain.name}={_short(value)}")
    if "lam" not in space and recorded.get("lam") is not None:  # the rule's lam, the gain users know
        parts.insert(0, f"lam={_short(recorded['lam'])}")
    return " ".join(parts) or "defaults"


def _short(value: Any) -> str:
    """A number as ``%g``; a list of one repeated value as that value; other lists as ``a/b/c``."""
    if isinstance(value, (list, tuple)):
        if value and all(v == value[0] for v in value):
            return _short(value[0])
        return "/".join(_short(v) for v in value)
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)
