"""A scenario: plain data describing a run (see :func:`~smnn_pin.assembly.build` for its rules).

A :class:`Scenario` names the robot, controller, reference, plant-side events, times and
seed of one closed loop; it checks its values and reads a motion file once, and builds
nothing. :func:`~smnn_pin.assembly.build` turns it into objects by the rules of its family
(the paper's on ``two_link_wai2003``, the generic one scaled to any other robot), and
:func:`~smnn_pin.control_loop.run` runs it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from .checks import AUTO_TORQUE_LIMIT, check_delay, check_rate_limit
from .exceptions import ConfigurationError
from .motion import JointTrajectory, motion_from_dict
from .plants.error import check_armature, plant_error
from .plants.mujoco_model import mujoco_options
from .sensors import make_sensor

__all__ = ["PAPER_ROBOT", "PLANTS", "SHAPES", "Scenario", "default_locked_joints"]

PAPER_ROBOT = "two_link_wai2003"
#: The plants a scenario can run on.
PLANTS = ("pinocchio", "mujoco")
#: The reference shapes named by a string (anything else is a trajectory file).
SHAPES = ("sinusoid", "triangle", "constant")


@dataclass(frozen=True)
class Scenario:
    """Everything needed to run one closed loop, as plain data.

    Attributes:
        robot: Robot name or URDF path (see :func:`~smnn_pin.robot.load_robot`).
        controller: Controller registry name (``ct``, ``pd``, ``smnn``, ``nn``, ...).
        controller_options: Keyword options of the controller (gains, seed, ...).
        reference: ``sinusoid``, ``triangle`` or ``constant``; or the path of a joint
            trajectory file (``.csv``/``.npz``, see :class:`~smnn_pin.motion.JointTrajectory`);
            or a motion object (:class:`~smnn_pin.motion.JointTrajectory`,
            :class:`~smnn_pin.motion.Waypoints`, :class:`~smnn_pin.motion.CartesianPath`).
        case: 1 (no friction) or 2 (friction).
        horizon: Final time [s].
        ts: Controller period [s].
        substep: RK4 step [s].
        seed: Seed for everything random (NN initialisation, sensor noise).
        payload_time: When the payload is added [s] (None: never).
        payload_mass: Payload [kg]; None: paper 1 kg, generic ``payload_fraction`` of the mass.
        payload_fraction: Generic rule: payload as a fraction of the robot's mass.
        disturbance_time: When TL switches on [s] (None: never).
        disturbance_scale: Multiplies the disturbance amplitude (1 = the rule's).
        friction_scale: Multiplies the Case 2 friction (1 = the rule's).
        amplitude: Generic reference amplitude [rad]; paper: 1 rad.
        torque_limit: ``"auto"`` (the default: the URDF's effort limits where the URDF has
            them, none on the paper's arm, whose paper assumes unlimited torque), None (no
            limit), ``"urdf"`` or number(s) [N m], applied by the plant.
        locked_joints: Joints to lock out of the model.
        package_dirs: Extra folders for ``package://`` URIs.
        wn: Reference-model natural frequency [rad/s].
        sensor: None (exact sensors) or the options of
            :class:`~smnn_pin.sensors.JointSensor` (encoder counts, velocity
            source, noise, low-pass); its seed defaults to ``seed``.
        reference_model: Pass a file motion through the paper's reference model (wn); by
            default a file motion is tracked as given (q_m = q_d).
        end_effector: End-effector frame (payload, Cartesian paths); None: guessed.
        lock_values: Positions of locked joints [rad] or [m]; others: home posture.
        tip: Control one chain of a tree: the joints from the root to this link; every other
            joint locked at home (Pinocchio's reduced model; see :func:`~smnn_pin.robot.load_robot`).
            With a tip, the default gripper locks do not apply.
        base: With ``tip``: the chain starts below this link.
        plant: The true system's simulator: ``pinocchio`` (ABA + RK4, the default) or
            ``mujoco`` (:class:`~smnn_pin.plants.mujoco.MujocoPlant`; the nominal model stays
            the URDF's).
        mujoco: MuJoCo's options when ``plant = "mujoco"`` (``integrator``, ``contacts``,
            ``limits``, ``dynamics``, ``mjcf``: see :data:`~smnn_pin.plants.mujoco.OPTIONS`).
        armature: The rotor inertia at each joint [kg m^2] (a number or one per joint), which a URDF
            cannot carry: the robot's (nominal model and plant); None: none.
        delay: Samples between a command and its action (an integer >= 0; :mod:`smnn_pin.loop.actuation`).
        torque_rate_limit: The actuators' torque rate limit [N m/s] (a number or one per joint), or None.
        plant_error: How the true arm differs from the robot: ``armature``, ``mass``, ``inertia``,
            ``com`` (:mod:`smnn_pin.plants.error`); the nominal model keeps the robot's values.
        plant_seed: The plant error's seed; None: ``seed``.
        record_every: Keep one sample in this many in a run's ``trajectory.npz`` (1: all);
            the metrics are computed from every sample all the same.
        balance_inertia: A robot option: give each moving link whose principal moments break the
            triangle inequality the smallest change that makes it valid, in the nominal model and
            both plants (:mod:`smnn_pin.robot.balance`; the record lists the links); False: such a
            URDF is refused. A record without it ran without it.
    """

    robot: str = PAPER_ROBOT
    controller: str = "ct"
    controller_options: dict[str, Any] = field(default_factory=dict)
    reference: Any = "sinusoid"
    case: int = 1
    horizon: float = 10.0
    ts: float = 1e-3
    substep: float = 1e-4
    seed: int = 0
    payload_time: float | None = 2.0
    payload_mass: float | None = None
    payload_fraction: float = 0.1
    disturbance_time: float | None = 6.0
    disturbance_scale: float = 1.0
    friction_scale: float = 1.0
    amplitude: float | None = None
    torque_limit: Any = AUTO_TORQUE_LIMIT
    locked_joints: tuple[str, ...] = ()
    package_dirs: tuple[str, ...] = ()
    wn: float = 10.0
    sensor: dict[str, Any] | None = None
    reference_model: bool = False
    end_effector: str | None = None
    lock_values: dict[str, float] = field(default_factory=dict)
    plant: str = "pinocchio"
    mujoco: dict[str, Any] = field(default_factory=dict)
    tip: str | None = None
    base: str | None = None
    armature: Any = None
    delay: int = 0
    torque_rate_limit: Any = None
    plant_error: dict[str, Any] = field(default_factory=dict)
    plant_seed: int | None = None
    record_every: int = 1
    balance_inertia: bool = False
    #: The motion of ``reference``, read once by ``__post_init__`` (per instance; not a field).
    _motion: ClassVar[Any] = None

    def __post_init__(self) -> None:
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise ConfigurationError(f"seed must be a non-negative integer, got {self.seed!r}")
        every = self.record_every
        if isinstance(every, bool) or not isinstance(every, (int, np.integer)) or every < 1:
            raise ConfigurationError(f"record_every must be a positive integer, got {every!r}")
        if not isinstance(self.balance_inertia, (bool, np.bool_)):
            raise ConfigurationError(f"balance_inertia must be true or false, got {self.balance_inertia!r}")
        make_sensor(self.sensor, self.seed)  # checks the sensor spec
        object.__setattr__(self, "_motion", self._read_motion())  # (reads a trajectory file once)
        if self.case not in (1, 2):
            raise ConfigurationError(f"case must be 1 (no friction) or 2 (friction), got {self.case}")
        if self._motion is not None and self.amplitude is not None:
            raise ConfigurationError(
                "amplitude applies to the sinusoid, triangle and constant references, not to a file motion"
            )
        for name in ("payload_fraction", "disturbance_scale", "friction_scale"):
            val = getattr(self, name)
            if not (np.isfinite(val) and val >= 0):
                raise ConfigurationError(f"{name} must be finite and >= 0, got {val}")
        if self.plant not in PLANTS:
            raise ConfigurationError(f'Unknown plant "{self.plant}"; plants: {", ".join(PLANTS)}')
        if not isinstance(self.mujoco, dict):
            raise ConfigurationError(f"mujoco must be a dict of options, got {self.mujoco!r}")
        mujoco_options(self.mujoco)  # checks the keys and values (mujoco itself is imported by the plant)
        if self.payload_mass is not None and not (np.isfinite(self.payload_mass) and self.payload_mass >= 0):
            raise ConfigurationError(f"payload_mass must be finite and >= 0, got {self.payload_mass}")
        check_delay(self.delay)
        if self.torque_rate_limit is not None:
            check_rate_limit(self.torque_rate_limit, np.size(self.torque_rate_limit))
        plant_error(self.plant_error)
        if self.armature is not None:
            check_armature(self.armature, None, "armature")
        seed = self.plant_seed
        if seed is not None and (
            isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0
        ):
            raise ConfigurationError(f"plant_seed must be a non-negative integer, got {self.plant_seed!r}")

    @property
    def is_paper(self) -> bool:
        """True on the paper's arm, where the paper's numbers apply."""
        return self.robot == PAPER_ROBOT

    def with_(self, **changes: Any) -> Scenario:
        """A copy with some fields changed."""
        return replace(self, **changes)

    def motion(self) -> Any:
        """The reference as a motion object (a file is read once, when the scenario is made), or None."""
        return self._motion

    def _read_motion(self) -> Any:
        """The motion of ``reference``, or None for the named shapes.

        Raises:
            ConfigurationError: Unknown reference name.
            MotionFileError: A trajectory file that cannot be used.
        """
        ref = self.reference
        if isinstance(ref, str):
            if ref in SHAPES:
                return None
            if ref.lower().endswith((".csv", ".npz")) or Path(ref).is_file():
                return JointTrajectory.from_file(ref)
            raise ConfigurationError(
                f'Unknown reference "{ref}"; valid references: constant, sinusoid, triangle, '
                "or a joint trajectory file (.csv or .npz)"
            )
        if not hasattr(ref, "bind") or not hasattr(ref, "to_dict"):
            raise ConfigurationError(f"reference must be a name, a file path or a motion object, got {ref!r}")
        return ref

    def to_dict(self) -> dict[str, Any]:
        """Plain-data form, for result files (a motion as its kind, file and sha256)."""
        d = asdict(replace(self, reference="sinusoid"))
        motion = self.motion()
        d["reference"] = self.reference if motion is None else motion.to_dict()
        d["locked_joints"] = list(self.locked_joints)
        d["package_dirs"] = list(self.package_dirs)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Scenario:
        """The scenario of a :meth:`to_dict` (a motion's file is read again and its sha256 checked).

        Raises:
            ConfigurationError: An unknown field, or a bad value.
        """
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise ConfigurationError(f"Unknown scenario field(s) {unknown}; fields are {sorted(names)}")
        kw = dict(d)
        kw.setdefault("torque_limit", None)  # a record from before the default: no limit, as it ran
        for name in ("locked_joints", "package_dirs"):
            if name in kw:
                kw[name] = tuple(kw[name])
        if isinstance(kw.get("reference"), dict):
            kw["reference"] = motion_from_dict(kw["reference"])
        return cls(**kw)


#: Gripper joints of example-robot-data arms, locked by default (as in the zoo).
_GRIPPERS: dict[str, tuple[str, ...]] = {
    "panda": ("panda_finger_joint1", "panda_finger_joint2"),
    "panda_collision": ("panda_finger_joint1", "panda_finger_joint2"),
    "z1": ("jointGripper",),
    "so101": ("gripper",),
}


def default_locked_joints(robot: str) -> tuple[str, ...]:
    """Joints we lock by default (grippers), so a named arm is just its arm."""
    return _GRIPPERS.get(robot, ())
