"""What the zoo runs: its robots, its controller columns, the gains rule and the plant step rule."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from ...controllers.gains import read_gains
from ...controllers.weighted import WEIGHTED_NN, WEIGHTED_SMNN, inertia_weights
from ...exceptions import ConfigurationError
from ...robot import Robot, load_robot
from ...scenario import PAPER_ROBOT

#: Controller period of every zoo run [s].
ZOO_TS = 1e-3
#: Plant step of the reference runs of the step check [s] (the project's default).
FINE_SUBSTEP = 1e-4
#: Largest h * lambda_max(M^-1 B) the plant step rule allows.
STIFFNESS_MARGIN = 0.5


@dataclass(frozen=True)
class ZooRobot:
    """One robot of the zoo.

    Attributes:
        name: ``load_robot`` name.
        locked_joints: Joints locked out (grippers), so the robot is just its arm.
        note: Shown in the table.
        tip: One chain of a tree (``load_robot``'s ``tip``): the joints from the root to this link.
        base: With ``tip``: the chain starts below this link.
    """

    name: str
    locked_joints: tuple[str, ...] = ()
    note: str = ""
    tip: str | None = None
    base: str | None = None

    @property
    def key(self) -> str:
        """Row label and folder name: the name, with ``@TIP`` (and ``@BASE``) for a chain of a tree."""
        return "@".join(p for p in (self.name, self.tip, self.base) if p is not None)


#: The zoo: example-robot-data arms (grippers locked) and the paper's arm.
ZOO: tuple[ZooRobot, ...] = (
    ZooRobot("ur5"),
    ZooRobot("ur10"),
    ZooRobot("panda", ("panda_finger_joint1", "panda_finger_joint2"), "fingers locked"),
    ZooRobot("z1", ("jointGripper",), "gripper locked"),
    ZooRobot("xarm7"),
    ZooRobot("so101", ("gripper",), "gripper locked"),
    ZooRobot("kinova"),
    ZooRobot(PAPER_ROBOT, note="paper's arm and scenario"),
    ZooRobot("talos_arm", ("gripper_left_joint",), "gripper locked"),
    ZooRobot("bravo7_no_ee", note="3 continuous joints without effort limits"),
    ZooRobot("ur3"),
)


@dataclass(frozen=True)
class ZooController:
    """One controller column of the zoo.

    Attributes:
        key: Row label and folder name, e.g. ``smnn-rule``.
        controller: Registry name.
        gains: ``paper``, ``rule`` or a short description.
        tuned: Gains from a ``gains.toml`` (name, value), set on top of the column's own
            options (:func:`~smnn_pin.controllers.gains.gains_to_options`); empty for the
            zoo's own columns.
        source: The ``gains.toml`` the tuned gains came from.
    """

    key: str
    controller: str
    gains: str
    tuned: tuple[tuple[str, float | int], ...] = ()
    source: str | None = None

    @property
    def label(self) -> str:
        """Column label in the tables: the key, or ``CONTROLLER (gains: FILE)`` for gains from a file."""
        return self.key if self.source is None else f"{self.controller} (gains: {self.source})"

    @property
    def gains_label(self) -> str:
        """The ``gains`` cell of the tables: what the column's gains are."""
        return self.gains if self.source is None else f"{self.gains} + {self.source}"


#: Gains label of the practical SMNN's column: the preset with the URDF's effort limits.
PRESET_URDF_LIMIT = "URDF rule"
#: Gains label of the CT column at the practical SMNN's lam (the fair CT: the same bandwidth).
PRACTICAL_LAM = "lam = the practical SMNN's"
#: Key of that column.
CT_LAM = "ct-lam"

#: Computed torque at the paper's lam and at the practical SMNN's, the field's baselines (sliding
#: mode, Slotine-Li, their defaults); the SMNN and the NN alone with the paper's gains; both with
#: the rule; the practical SMNN.
CONTROLLERS: tuple[ZooController, ...] = (
    ZooController("ct", "ct", "lam = 12"),
    ZooController(CT_LAM, "ct", PRACTICAL_LAM),
    ZooController("smc", "smc", "kappa = 20, phi = 0.5"),
    ZooController("slotine-li", "slotine-li", "gamma = 10 (inertial), normalised (nu = 100, 30)"),
    ZooController("smnn", "smnn", "paper"),
    ZooController("nn", "nn", "paper"),
    ZooController("smnn-rule", WEIGHTED_SMNN, "rule"),
    ZooController("nn-rule", WEIGHTED_NN, "rule"),
    ZooController("practical", "smnn:practical", PRESET_URDF_LIMIT),
)


def zoo_robot(name: str) -> ZooRobot:
    """The zoo entry of a robot name; other names get an entry with nothing locked.

    ``NAME@TIP`` (or ``NAME@TIP@BASE``) is one chain of a tree, e.g. ``baxter@left_gripper``:
    the zoo entry's locks do not apply to it (every joint off the chain is locked).

    Raises:
        ConfigurationError: More than two ``@`` or an empty part.
    """
    parts = name.split("@")
    if len(parts) > 3 or not all(parts):
        raise ConfigurationError(f'Zoo robot "{name}": expected NAME, NAME@TIP or NAME@TIP@BASE')
    if len(parts) > 1:
        return ZooRobot(parts[0], tip=parts[1], base=parts[2] if len(parts) == 3 else None)
    for entry in ZOO:
        if entry.name == name:
            return entry
    return ZooRobot(name)


def zoo_controller(key: str) -> ZooController:
    """A controller column by key.

    Raises:
        ConfigurationError: Unknown key (lists the valid ones).
    """
    for ctrl in CONTROLLERS:
        if ctrl.key == key:
            return ctrl
    raise ConfigurationError(f'Unknown zoo controller "{key}"; valid: {[c.key for c in CONTROLLERS]}')


#: Suffix of the key of a column with gains from a file (``practical+gains``).
GAINS_SUFFIX = "+gains"


def gains_column(path: str | Path) -> ZooController:
    """The column of a ``gains.toml``: its controller with its gains, on top of the zoo column's options.

    The zoo column of the file's controller (e.g. ``practical`` for ``smnn:practical``,
    ``smnn-rule`` for ``smnn:weighted``) gives the key (``practical+gains``) and the usual
    options (the rule's weights for ``smnn:weighted``); a controller without a zoo column
    keeps its own defaults (key: its name with ``-`` for ``:``, then ``+gains``).

    Raises:
        ConfigurationError: An unreadable file, an unknown gain, a value out of range.
    """
    controller, gains = read_gains(path)
    base = next((c for c in CONTROLLERS if c.controller == controller), None)
    key = (base.key if base is not None else controller.replace(":", "-")) + GAINS_SUFFIX
    return ZooController(
        key, controller, base.gains if base is not None else "defaults", tuple(gains.items()), str(path)
    )


@lru_cache(maxsize=None)
def nominal_robot(entry: ZooRobot) -> Robot:
    """The entry's robot as its controllers know it (loaded once per process)."""
    return load_robot(entry.name, locked_joints=entry.locked_joints, tip=entry.tip, base=entry.base)


def robot_summary(entry: ZooRobot) -> dict[str, Any]:
    """What ``zoo.json`` says of a robot: joints, end effector, mass, limits, inertia, rule weights."""
    robot = nominal_robot(entry)
    return {
        "name": entry.key,
        "nv": robot.nv,
        "locked_joints": list(entry.locked_joints) if entry.tip is None else list(robot.locked_joints),
        "note": entry.note,
        "joints": robot.joint_names,
        "end_effector": robot.end_effector,
        "mass": robot.total_mass(),
        "effort_limit": robot.effort_limit.tolist(),
        "inertia_at_home": np.diag(robot.mass_matrix(robot.q_home)).tolist(),
        "rule_weights": inertia_weights(robot).tolist(),
    }


def rule_options(robot: Robot) -> dict[str, Any]:
    """The zoo's scaling rule as controller options of ``smnn:weighted`` / ``nn:weighted``.

    Inertia-weighted sliding coordinates (see :mod:`smnn_pin.controllers.weighted`):
    weights D_j = Mbar_jj(q_home) / max_k Mbar_kk(q_home); everything else
    (lam = 12, eta = 45, 45, 5, 5, 48, 20 neurons, tau = Mbar U) is the paper's.

    Args:
        robot: The nominal robot.

    Returns:
        ``{"weights": [D_1, ..., D_n]}``.
    """
    return {"weights": inertia_weights(robot).tolist()}


def plant_substep(robot: Robot, viscous: np.ndarray | None, ts: float = ZOO_TS) -> float:
    """The zoo's RK4 step: Ts / n, n the least integer with h lambda_max(Mbar(q_home)^-1 B) <= 0.5.

    Args:
        robot: Nominal robot.
        viscous: Viscous friction b (nv,) [N m s/rad], or None (no friction: h = Ts).
        ts: Controller period [s].

    Returns:
        h [s], an integer divisor of ``ts``.
    """
    if viscous is None or not np.any(viscous > 0):
        return ts
    m = robot.mass_matrix(robot.q_home)
    lam = float(np.max(np.linalg.eigvals(np.linalg.solve(m, np.diag(viscous))).real))
    n = max(1, math.ceil(ts * lam / STIFFNESS_MARGIN))
    return ts / n
