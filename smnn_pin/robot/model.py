"""The robot: one fixed-base Pinocchio model and its data, with its dynamics, frames and payload.

A :class:`Robot` wraps one ``pinocchio.Model`` and its ``Data``. The dynamics
methods are thin wrappers over Pinocchio (CRBA, nonLinearEffects, generalized
gravity, ABA). A controller gets a *nominal* robot, the plant a *true* copy
(:meth:`Robot.copy`); a payload is added to the true copy with Pinocchio's
inertia algebra and can be removed again. Frames are found by name by the rule of
:func:`resolve_frame`.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import pinocchio as pin

from ..exceptions import (
    AmbiguousFrameError,
    ConfigurationError,
    FrameNameError,
    ShapeError,
    UnsupportedModelError,
    URDFError,
)
from .validation import check_model

#: End-effector frame names, most preferred first (the guess picks a frame on the last joint).
END_EFFECTOR_PATTERNS = tuple(
    re.compile(p, re.IGNORECASE)
    for p in (
        r"tcp",
        r"tool",
        r"end_?effector|eef|ee_link|(^|_)ee($|_)",
        r"flange",
        r"hand",
        r"gripper",
        r"tip",
    )
)


@dataclass(frozen=True)
class Payload:
    """A point mass rigidly attached to a frame of the robot.

    Attributes:
        mass: Mass in [kg], >= 0.
        frame: Name of the frame it is attached to.
        offset: Position of the mass in the frame, in [m].
    """

    mass: float
    frame: str
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def to_dict(self) -> dict[str, Any]:
        """Plain-data form, for result files."""
        return {"mass": self.mass, "frame": self.frame, "offset": list(self.offset)}


class Robot:
    """A fixed-base kinematic chain with Pinocchio dynamics.

    Do not build one directly from a URDF: use :func:`load_robot`.

    Args:
        model: Pinocchio model (after any joint locking).
        name: Human-readable name.
        source: Where it came from (path or registry name), for records.
        urdf_path: The URDF file, to rebuild visual geometry.
        package_dirs: Folders that ``package://`` URIs resolve against.
        full_model: The model before locking joints (defaults to ``model``).
        locked_joints: Names of the joints locked out of ``full_model``.
        q_lock: Full-model configuration the locked joints are held at.
        q_home: A neutral configuration of ``model`` (nq,), e.g. an SRDF posture.
        end_effector: Name of the end-effector frame (default: guessed).
        tip: The link whose chain this model is (:func:`load_robot`'s ``tip``), for records.
        base: The link the chain starts below (``base``), for records.
        balance_inertia: Whether the loader was asked to balance link inertias (:mod:`.balance`).
        balanced_inertia: The links it changed (:class:`~smnn_pin.robot.balance.BalancedLink`).

    Raises:
        UnsupportedModelError: Floating base, unsupported joint, or no joint.
    """

    def __init__(
        self,
        model: pin.Model,
        *,
        name: str,
        source: str,
        urdf_path: Path | None = None,
        package_dirs: Sequence[Path] = (),
        full_model: pin.Model | None = None,
        locked_joints: Sequence[str] = (),
        q_lock: np.ndarray | None = None,
        q_home: np.ndarray | None = None,
        end_effector: str | None = None,
        tip: str | None = None,
        base: str | None = None,
        balance_inertia: bool = False,
        balanced_inertia: Sequence[Any] = (),
    ):
        check_model(model, name)
        self.model = model
        self.data = model.createData()
        self.name = name
        self.source = source
        self.urdf_path = urdf_path
        self.package_dirs = tuple(Path(p) for p in package_dirs)
        self.full_model = full_model if full_model is not None else model
        self.locked_joints = tuple(locked_joints)
        self.q_lock = None if q_lock is None else np.array(q_lock, dtype=float)
        self.tip = tip
        self.base = base
        #: The robot option ``balance_inertia``, and the links it changed (empty: none needed it).
        self.balance_inertia = bool(balance_inertia)
        self.balanced_inertia: tuple[Any, ...] = tuple(balanced_inertia)
        self.nq: int = model.nq
        self.nv: int = model.nv
        #: True when configuration and velocity spaces coincide (no continuous joint).
        self.is_euclidean: bool = model.nq == model.nv
        self.joint_names: list[str] = [model.names[i] for i in range(1, model.njoints)]
        self.joint_types: list[str] = [model.joints[i].shortname() for i in range(1, model.njoints)]
        self._q_neutral = pin.neutral(model)
        if q_home is None:
            q_home = self._q_neutral.copy()
        self.q_home = self._check_q(np.asarray(q_home, dtype=float), "q_home")
        self.frame_names: list[str] = [f.name for f in model.frames]
        self._frame_ids = _frame_index(model)
        self.end_effector = self._pick_end_effector(end_effector)
        #: The end-effector frame's index, resolved once here (:func:`resolve_frame`).
        self.end_effector_id = self.frame_id(self.end_effector)
        self._original_inertias = [pin.Inertia(inertia) for inertia in model.inertias]
        self.payload: Payload | None = None

    # ----------------------------------------------------------------- basics
    def __repr__(self) -> str:
        return f"Robot({self.name!r}, nq={self.nq}, nv={self.nv}, joints={self.joint_names})"

    def copy(self) -> Robot:
        """An independent copy (own ``pin.Model`` and ``Data``), payload included."""
        other = Robot(
            pin.Model(self.model),
            name=self.name,
            source=self.source,
            urdf_path=self.urdf_path,
            package_dirs=self.package_dirs,
            full_model=self.full_model,
            locked_joints=self.locked_joints,
            q_lock=self.q_lock,
            q_home=self.q_home,
            end_effector=self.end_effector,
            tip=self.tip,
            base=self.base,
            balance_inertia=self.balance_inertia,
            balanced_inertia=self.balanced_inertia,
        )
        # Keep the original (payload-free) inertias of this robot.
        other._original_inertias = [pin.Inertia(i) for i in self._original_inertias]
        other.payload = self.payload
        return other

    @property
    def effort_limit(self) -> np.ndarray:
        """Per-joint effort limits from the URDF (nv,), in [N m] or [N]."""
        return np.array(self.model.effortLimit, dtype=float)

    @property
    def velocity_limit(self) -> np.ndarray:
        """Per-joint velocity limits from the URDF (nv,)."""
        return np.array(self.model.velocityLimit, dtype=float)

    def coordinate_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper limits of each joint coordinate (nv,), +-inf for continuous joints."""
        lower = np.full(self.nv, -np.inf)
        upper = np.full(self.nv, np.inf)
        for i in range(1, self.model.njoints):
            joint = self.model.joints[i]
            if joint.nq == joint.nv:
                lower[joint.idx_v] = self.model.lowerPositionLimit[joint.idx_q]
                upper[joint.idx_v] = self.model.upperPositionLimit[joint.idx_q]
        return lower, upper

    def total_mass(self) -> float:
        """Mass of the whole chain without payload, in [kg].

        With a ``tip`` (one chain of a tree), the mass the chain's joints move: the rest of the
        tree (a torso, the other arm, a mobile base) is fixed to the world and does not count.
        """
        inertias = self._original_inertias[1:] if self.tip is not None else self._original_inertias
        return float(sum(inertia.mass for inertia in inertias))

    # ------------------------------------------------------------ coordinates
    def coords_to_config(self, theta: np.ndarray) -> np.ndarray:
        """Joint coordinates (nv,) (angles, positions) to a configuration (nq,)."""
        if self.is_euclidean:
            return np.array(theta, dtype=float)
        return pin.integrate(self.model, self._q_neutral, np.asarray(theta, dtype=float))

    def config_to_coords(self, q: np.ndarray) -> np.ndarray:
        """Configuration (nq,) to joint coordinates (nv,); continuous angles in (-pi, pi]."""
        if self.is_euclidean:
            return np.array(q, dtype=float)
        return pin.difference(self.model, self._q_neutral, q)

    def integrate(self, q: np.ndarray, dv: np.ndarray) -> np.ndarray:
        """Configuration reached from ``q`` by the tangent displacement ``dv`` (nv,)."""
        if self.is_euclidean:
            return q + dv
        return pin.integrate(self.model, q, dv)

    def difference(self, q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
        """Tangent vector (nv,) from ``q0`` to ``q1``."""
        if self.is_euclidean:
            return q1 - q0
        return pin.difference(self.model, q0, q1)

    # --------------------------------------------------------------- dynamics
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Joint-space inertia M(q) (nv, nv), symmetric, by CRBA."""
        return pin.crba(self.model, self.data, q)

    def nle(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """C(q, q') q' + G(q) (nv,), by RNEA with zero acceleration.

        ``pin.rnea`` rather than ``pin.nonLinearEffects`` (which rounds differently), so
        that a lockstep batch gets the same bits from ``pin.rneaInParallel``.
        """
        return pin.rnea(self.model, self.data, q, v, np.zeros(self.nv))

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """Generalized gravity G(q) (nv,)."""
        return pin.computeGeneralizedGravity(self.model, self.data, q)

    def aba(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Forward dynamics q'' (nv,) by the Articulated Body Algorithm."""
        return pin.aba(self.model, self.data, q, v, tau)

    def kinetic_energy(self, q: np.ndarray, v: np.ndarray) -> float:
        """Kinetic energy 1/2 q'^T M q' in [J]."""
        return float(pin.computeKineticEnergy(self.model, self.data, q, v))

    def potential_energy(self, q: np.ndarray) -> float:
        """Gravitational potential energy in [J]."""
        return float(pin.computePotentialEnergy(self.model, self.data, q))

    def frame_position(self, q: np.ndarray, frame: str | None = None) -> np.ndarray:
        """World position (3,) of a frame (default: the end effector) at ``q``."""
        fid = self.frame_id(frame or self.end_effector)
        pin.framesForwardKinematics(self.model, self.data, q)
        return np.array(self.data.oMf[fid].translation)

    # ---------------------------------------------------------------- payload
    def frame_id(self, frame: str) -> int:
        """Index of a frame by name, by the rule of :func:`resolve_frame` (indices made at load).

        Raises:
            FrameNameError: The model has no such frame.
            AmbiguousFrameError: Several frames carry the name and the rule picks none.
        """
        found = self._frame_ids.get(frame)
        if found is None:
            raise FrameNameError(frame, self.frame_names)
        if isinstance(found, AmbiguousFrameError):
            raise found
        return found

    def set_payload(self, payload: Payload | None) -> None:
        """Attach a point-mass payload (replacing any previous one); ``None`` removes it.

        The inertia of the joint that carries the frame becomes its original
        inertia plus the point mass expressed in the joint frame
        (``frame.placement * offset``, Pinocchio's ``SE3.act(Inertia)``).

        Raises:
            FrameNameError: Unknown frame.
            ConfigurationError: Negative or non-finite mass, bad offset.
        """
        if payload is None:
            self.clear_payload()
            return
        # Check everything before touching the model: a bad call changes nothing.
        if not np.isfinite(payload.mass) or payload.mass < 0:
            raise ConfigurationError(f"Payload mass must be finite and >= 0, got {payload.mass}")
        offset = np.asarray(payload.offset, dtype=float)
        if offset.shape != (3,):
            raise ShapeError("payload offset", (3,), offset.shape)
        if not np.all(np.isfinite(offset)):
            raise ConfigurationError(f"Payload offset must be finite, got {offset.tolist()}")
        frame = self.model.frames[self.frame_id(payload.frame)]
        self.clear_payload()
        joint_id = frame.parentJoint
        placement = frame.placement * pin.SE3(np.eye(3), offset)
        point = pin.Inertia(float(payload.mass), np.zeros(3), np.zeros((3, 3)))
        self.model.inertias[joint_id] = self._original_inertias[joint_id] + placement.act(point)
        self.payload = payload

    def set_link_inertias(self, inertias: Mapping[int, pin.Inertia]) -> None:
        """Replace some joints' payload-free link inertias {joint id: inertia}; a payload stays on top."""
        payload = self.payload
        self.clear_payload()
        for joint, inertia in inertias.items():
            self._original_inertias[joint] = pin.Inertia(inertia)
            self.model.inertias[joint] = pin.Inertia(inertia)
        if payload is not None:
            self.set_payload(payload)

    def set_armature(self, armature: Any) -> None:
        """The rotor inertia at each joint [kg m^2] (a number or one per joint, >= 0): ``model.armature``.

        Pinocchio's CRBA, RNEA and ABA add it to the joint space inertia's diagonal.

        Raises:
            ConfigurationError: A negative or non-finite value, or the wrong number of values.
        """
        values = np.atleast_1d(np.asarray(armature, dtype=float)) if armature is not None else np.zeros(1)
        if values.ndim != 1 or values.size not in (1, self.nv):
            raise ConfigurationError(f"armature takes one number or {self.nv} (per joint), got {armature!r}")
        if not np.all(np.isfinite(values)) or np.any(values < 0):
            raise ConfigurationError(f"armature must be finite and >= 0 [kg m^2], got {values.tolist()}")
        self.model.armature[:] = np.broadcast_to(values, (self.nv,))

    def clear_payload(self) -> None:
        """Restore the original inertias (no payload)."""
        for i, inertia in enumerate(self._original_inertias):
            self.model.inertias[i] = pin.Inertia(inertia)
        self.payload = None

    # ---------------------------------------------------------------- visuals
    def visual_model(self) -> pin.GeometryModel:
        """Visual geometry of the (reduced) model, from the URDF.

        Raises:
            UnsupportedModelError: The robot was not built from a URDF.
            URDFError: A mesh file cannot be found (the message lists the folders searched).
        """
        if self.urdf_path is None:
            raise UnsupportedModelError(f"Robot {self.name} has no URDF to take visuals from")
        try:
            geom = pin.buildGeomFromUrdf(
                self.full_model,
                str(self.urdf_path),
                pin.GeometryType.VISUAL,
                package_dirs=[str(p) for p in self.package_dirs],
            )
        except ValueError as err:  # Pinocchio: "Mesh package://... could not be found."
            raise URDFError(
                str(self.urdf_path),
                f"{err} Searched package folders: {[str(p) for p in self.package_dirs]}; "
                "add the folder that holds the package with package_dirs (CLI: --package-dir)",
            ) from err
        if self.locked_joints:
            ids = [self.full_model.getJointId(n) for n in self.locked_joints]
            _, geom = pin.buildReducedModel(self.full_model, geom, ids, self.q_lock)
        return geom

    # ---------------------------------------------------------------- helpers
    def _check_q(self, q: np.ndarray, name: str) -> np.ndarray:
        if q.shape != (self.nq,):
            raise ShapeError(name, (self.nq,), q.shape)
        return q

    def _pick_end_effector(self, requested: str | None) -> str:
        if requested is not None:
            self.frame_id(requested)  # unknown or ambiguous: refused now, not at the payload event
            return requested
        last_joint = self.model.njoints - 1
        # only names that resolve to a frame on the last joint (a shared name means a body frame)
        on_last = [
            f.name
            for i, f in enumerate(self.model.frames)
            if f.parentJoint == last_joint and self._frame_ids.get(f.name) == i
        ]
        for pattern in END_EFFECTOR_PATTERNS:
            matches = [n for n in on_last if pattern.search(n)]
            if matches:
                return matches[-1]
        return on_last[-1]


def resolve_frame(model: pin.Model, name: str) -> int:
    """Index of the frame called ``name``: the only one, or else the body frame of the link of that name.

    A URDF joint and link may share a name (so100's ``gripper``), and so may a locked joint's
    frame and a link: a shared name then means the link's body frame. With several frames of
    the name and not exactly one body frame among them, the name is ambiguous.

    Raises:
        FrameNameError: No frame has that name.
        AmbiguousFrameError: Lists the candidates with their types.
    """
    found = _frame_index(model).get(name)
    if found is None:
        raise FrameNameError(name, [f.name for f in model.frames])
    if isinstance(found, AmbiguousFrameError):
        raise found
    return found


def _frame_index(model: pin.Model) -> dict[str, int | AmbiguousFrameError]:
    """Each frame name -> its index by :func:`resolve_frame`'s rule, or the error it would raise."""
    by_name: dict[str, list[int]] = {}
    for i, frame in enumerate(model.frames):
        by_name.setdefault(frame.name, []).append(i)
    out: dict[str, int | AmbiguousFrameError] = {}
    for name, ids in by_name.items():
        bodies = [i for i in ids if model.frames[i].type == pin.FrameType.BODY]
        if len(ids) == 1:
            out[name] = ids[0]
        elif len(bodies) == 1:
            out[name] = bodies[0]
        else:
            out[name] = AmbiguousFrameError(name, [(name, str(model.frames[i].type)) for i in ids])
    return out
