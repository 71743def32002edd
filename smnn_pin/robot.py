"""Robot models: loading a fixed-base URDF chain into Pinocchio, dynamics, payloads.

A :class:`Robot` wraps one ``pinocchio.Model`` and its ``Data``. The dynamics
methods are thin wrappers over Pinocchio (CRBA, nonLinearEffects, generalized
gravity, ABA). A controller gets a *nominal* robot, the plant a *true* copy
(:meth:`Robot.copy`); a payload is added to the true copy with Pinocchio's
inertia algebra and can be removed again.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np
import pinocchio as pin

from .exceptions import (
    AmbiguousFrameError,
    ConfigurationError,
    FrameNameError,
    JointNameError,
    RobotNotFoundError,
    ShapeError,
    UnsupportedModelError,
    URDFError,
)

#: Folder of the URDFs shipped with the project: ``smnn_pin/robots`` in an installed package (the
#: wheel maps the repository's top-level ``robots/`` there), else ``robots/`` beside the package
#: (a source tree, an editable install).
_PACKAGE = Path(__file__).resolve().parent
ROBOTS_DIR = next(
    (d for d in (_PACKAGE / "robots", _PACKAGE.parent / "robots") if (d / "two_link_wai2003.urdf").is_file()),
    _PACKAGE / "robots",
)

#: example-robot-data arms whose loader declares a free flyer but that are
#: table-mounted arms: we load their URDF with a fixed base.
_FIXED_BASE_ARMS = {"so100", "so101"}

# Pinocchio joint models we accept, by short name. "RUB" are continuous
# (unbounded revolute) joints: nq = 2 (cos, sin), nv = 1.
_REVOLUTE = {"JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned"}
_PRISMATIC = {"JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned"}
_CONTINUOUS = {
    "JointModelRUBX",
    "JointModelRUBY",
    "JointModelRUBZ",
    "JointModelRevoluteUnboundedUnaligned",
}
_SUPPORTED = _REVOLUTE | _PRISMATIC | _CONTINUOUS

# End-effector frame names, most preferred first (a frame on the last joint).
_EE_PATTERNS = tuple(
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


def shipped_robots() -> list[str]:
    """Names of the URDFs shipped in ``robots/``."""
    return sorted(p.stem for p in ROBOTS_DIR.glob("*.urdf"))


def example_robot_data_arms() -> list[str]:
    """Names of the example-robot-data robots with a fixed base (arms, pendulums)."""
    from example_robot_data import robots_loader

    return sorted(
        name
        for name, loader in robots_loader.ROBOTS.items()
        if not getattr(loader, "free_flyer", False) or name in _FIXED_BASE_ARMS
    )


def _valid_names() -> list[str]:
    return shipped_robots() + example_robot_data_arms()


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
    ):
        _check_model(model, name)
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
        for pattern in _EE_PATTERNS:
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


def _check_model(model: pin.Model, name: str) -> None:
    if model.nv == 0:
        raise UnsupportedModelError(f"Robot {name} has no actuated joint (nv = 0): nothing to control")
    for i in range(1, model.njoints):
        kind = model.joints[i].shortname()
        if kind == "JointModelFreeFlyer":
            raise UnsupportedModelError(
                f"Robot {name} has a floating base (joint '{model.names[i]}' is a free flyer); "
                "smnn_pin controls fixed-base chains only. Supported joint kinds: "
                "revolute, prismatic, continuous"
            )
        if kind not in _SUPPORTED:
            raise UnsupportedModelError(
                f"Robot {name}: joint '{model.names[i]}' is a {kind}; supported joint kinds are "
                "revolute, prismatic and continuous"
            )


def _links_without_inertia(urdf_path: Path | None) -> dict[str, str]:
    """URDF link name -> what its inertial data lacks (no ``<inertial>``, or zero mass and inertia)."""
    facts = _urdf_facts(urdf_path)
    out = {link: "no <inertial>" for link in facts.no_inertial}
    for link, (mass, inertia) in facts.inertials.items():
        if mass <= 0 and not np.any(np.diag(inertia)):
            out[link] = "mass 0 and no inertia"
    return out


def _check_inertia(model: pin.Model, name: str, q: np.ndarray, urdf_path: Path | None) -> None:
    """Refuse a model whose M(q) is singular because moving links carry no inertial data.

    A joint whose whole subtree (the links it moves) has zero mass and zero
    rotational inertia gives M(q) a zero column, whatever q. Links merged into a
    locked joint's parent (e.g. locked fingers) count with that parent.

    Raises:
        UnsupportedModelError: Names the joints, the links they move and what the links lack.
    """

    def empty(j: int) -> bool:
        inertia = model.inertias[j]
        return bool(inertia.mass <= 0 and not np.any(np.abs(np.asarray(inertia.inertia)) > 0))

    joints = [j for j in range(1, model.njoints) if all(empty(k) for k in model.subtrees[j])]
    if not joints:
        data = model.createData()
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        if not np.all(np.isfinite(M)):
            rows = sorted({int(i) for i in np.flatnonzero(~np.all(np.isfinite(M), axis=1))})
            bad = [model.names[j] for j in range(1, model.njoints) if model.joints[j].idx_v in rows]
            raise UnsupportedModelError(
                f"Robot {name}: M(q) at the home posture is not finite in the rows of joint(s) {bad}; "
                "check the URDF's origins, axes and inertials for inf or nan"
            )
        diag = np.diag(M)
        zero = [
            j
            for j in range(1, model.njoints)
            if diag[model.joints[j].idx_v] <= 1e-12 * max(diag.max(), 1e-300)
        ]
        if not zero:
            return
        raise UnsupportedModelError(
            f"Robot {name}: M(q) is singular: joint(s) {[model.names[j] for j in zero]} move links with no "
            "inertia about their axis; give those links an <inertial> with mass > 0 and a non-zero inertia"
        )
    lacking = _links_without_inertia(urdf_path)
    moved = sorted({k for j in joints for k in model.subtrees[j]})
    links = [
        f.name
        for f in model.frames
        if f.type == pin.FrameType.BODY and f.parentJoint in moved and (not lacking or f.name in lacking)
    ]
    what = ", ".join(f"{link} ({lacking.get(link, 'mass 0 and no inertia')})" for link in links)
    raise UnsupportedModelError(
        f"Robot {name}: links without inertial data: {what}; joint(s) "
        f"{[model.names[j] for j in joints]} move only massless links, so M(q) is singular. "
        "Give each moving link an <inertial> with mass > 0 and a non-zero inertia, "
        "or lock those joints (--lock NAME, locked_joints=...)"
    )


#: Inertia rounding allowance: a violation of positive semi-definiteness or of the triangle
#: inequality up to this fraction of the largest principal moment is accepted. Physical reason:
#: URDFs print the six entries with a few significant digits; 3 digits move each entry, hence
#: each principal moment, by up to 0.5 % of the largest one, and an exact thin rod or flat plate
#: (I1 + I2 = I3, or a zero moment) must still load. The defects found in real URDFs are 9 % and more.
INERTIA_ROUNDING = 1e-2


@dataclass(frozen=True)
class _UrdfFacts:
    """What the dynamics checks read from a URDF's text: link inertials and mimic tags."""

    inertials: dict[str, tuple[float, np.ndarray]]  # link -> (mass, 3x3 rotational inertia)
    unreadable: dict[str, str]  # link -> what could not be read
    mimic: dict[str, str]  # mimic joint -> the joint it mimics
    no_inertial: list[str]  # links without <inertial>, in the file's order


def _urdf_facts(urdf_path: Path | None) -> _UrdfFacts:
    import xml.etree.ElementTree as ET

    facts = _UrdfFacts({}, {}, {}, [])
    if urdf_path is None or not Path(urdf_path).is_file():
        return facts
    try:
        root = ET.parse(urdf_path).getroot()
    except ET.ParseError:
        return facts
    for link in root.iter("link"):
        name, inertial = link.get("name", ""), link.find("inertial")
        if inertial is None:
            facts.no_inertial.append(name)
            continue
        mass, inertia = inertial.find("mass"), inertial.find("inertia")
        try:
            m = float(mass.get("value", "0")) if mass is not None else 0.0
            e = {k: float(inertia.get(k, "0")) if inertia is not None else 0.0 for k in _INERTIA_KEYS}
        except ValueError as err:
            facts.unreadable[name] = f"unreadable inertial ({err})"
            continue
        J = np.array(
            [
                [e["ixx"], e["ixy"], e["ixz"]],
                [e["ixy"], e["iyy"], e["iyz"]],
                [e["ixz"], e["iyz"], e["izz"]],
            ]
        )
        facts.inertials[name] = (m, J)
    for joint in root.iter("joint"):
        mimic = joint.find("mimic")
        if mimic is not None:
            facts.mimic[joint.get("name", "")] = mimic.get("joint", "?")
    return facts


_INERTIA_KEYS = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")


def inertia_defect(mass: float, inertia: np.ndarray) -> str | None:
    """What makes a link's mass and rotational inertia non-physical, or None.

    Negative or non-finite mass; non-finite entries; a negative principal moment (not positive
    semi-definite) or principal moments that violate the triangle inequality I1 + I2 >= I3,
    both beyond :data:`INERTIA_ROUNDING` of the largest moment.
    """
    if not np.isfinite(mass):
        return f"mass {mass} is not finite"
    if mass < 0:
        return f"negative mass {mass:g} kg"
    if not np.all(np.isfinite(inertia)):
        return "inertia entries not finite"
    moments = np.linalg.eigvalsh(inertia)
    allowance = INERTIA_ROUNDING * max(abs(moments).max(), 0.0)
    shown = ", ".join(f"{x:.3g}" for x in moments)
    if moments[0] < -allowance:
        return f"inertia not positive semi-definite (principal moments {shown} kg m^2)"
    if moments[0] + moments[1] < moments[2] - allowance:
        return f"principal moments {shown} kg m^2 violate the triangle inequality I1 + I2 >= I3"
    return None


def _moved_links(model: pin.Model) -> set[str]:
    """Names of the links whose body frame a joint of ``model`` moves (not fixed to the world)."""
    return {f.name for f in model.frames if f.type == pin.FrameType.BODY and f.parentJoint > 0}


def _check_links_and_mimic(model: pin.Model, name: str, urdf_path: Path | None) -> None:
    """Refuse non-physical inertials on moving links, and mimic joints among the controlled ones.

    Links fixed to the world (after locking) do not enter the dynamics and are not checked.
    Pinocchio parses ``<mimic>`` (``mimic=True``) but its forward dynamics (ABA) does not
    support mimic joints: a mimic joint must be locked (then it no longer follows its primary).

    Raises:
        UnsupportedModelError: One line naming every link and joint at fault, and why.
    """
    facts = _urdf_facts(urdf_path)
    moved = _moved_links(model)
    problems = [f"link {link}: {why}" for link, why in facts.unreadable.items() if link in moved]
    for link, (mass, inertia) in facts.inertials.items():
        why = inertia_defect(mass, inertia) if link in moved else None
        if why:
            problems.append(f"link {link}: {why}")
    controlled = {model.names[i] for i in range(1, model.njoints)}
    mimics = [(j, p) for j, p in facts.mimic.items() if j in controlled]
    if mimics:
        listed = ", ".join(f"{j} (mimics {p})" for j, p in mimics)
        problems.append(
            f"URDF mimic joints {listed}: Pinocchio's forward dynamics (ABA) does not simulate mimic "
            "joints; lock them (--lock NAME, with the joint they mimic if it must not move alone) or "
            "control a chain without them (--tip LINK)"
        )
    if problems:
        raise UnsupportedModelError(f"Robot {name} cannot be simulated: {'; '.join(problems)}")


def check_urdf(path: Path) -> None:
    """Check that a URDF file exists and is well formed and valid (yourdfpy).

    Raises:
        URDFError: Missing file, unparsable XML, or invalid URDF (errors listed).
    """
    import xml.etree.ElementTree as ET

    import yourdfpy

    if not path.is_file():
        raise URDFError(str(path), "file does not exist")
    # yourdfpy silently recovers from broken XML, so parse strictly first.
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as err:
        raise URDFError(str(path), f"malformed XML: {err}") from err
    if root.tag != "robot":
        raise URDFError(str(path), f"the root element is <{root.tag}>, a URDF's is <robot>")
    try:
        urdf = yourdfpy.URDF.load(
            str(path), build_scene_graph=False, load_meshes=False, load_collision_meshes=False
        )
    except Exception as err:  # yourdfpy raises lxml and its own errors
        raise URDFError(str(path), f"cannot be parsed: {err}") from err
    if not urdf.validate():
        errors = "; ".join(str(e) for e in urdf._errors)
        raise URDFError(str(path), f"invalid URDF: {errors}")


def _read_sidecar(path: Path) -> dict[str, Any]:
    sidecar = path.with_suffix(".json")
    if sidecar.is_file():
        data: dict[str, Any] = json.loads(sidecar.read_text())
        return data
    return {}


def _lock(
    model: pin.Model, q_full: np.ndarray, locked: Iterable[str], lock_values: Mapping[str, float]
) -> tuple[pin.Model, np.ndarray, np.ndarray]:
    """Reduce ``model`` by locking joints; returns (reduced, q_lock_full, q_home_reduced)."""
    locked = list(locked)
    names = [model.names[i] for i in range(1, model.njoints)]
    q_lock = np.array(q_full, dtype=float)
    for joint_name in list(locked) + list(lock_values):
        if joint_name not in names:
            raise JointNameError(joint_name, names)
    for joint_name, value in lock_values.items():
        joint = model.joints[model.getJointId(joint_name)]
        if joint.nq != 1:
            raise ConfigurationError(f"Cannot set a scalar lock value on joint '{joint_name}'")
        q_lock[joint.idx_q] = float(value)
    if not locked:
        return model, q_lock, q_lock
    ids = [model.getJointId(n) for n in locked]
    reduced = pin.buildReducedModel(model, ids, q_lock)
    pieces = []
    for i in range(1, reduced.njoints):
        joint = model.joints[model.getJointId(reduced.names[i])]
        pieces.append(q_lock[joint.idx_q : joint.idx_q + joint.nq])
    q_home = np.concatenate(pieces) if pieces else np.zeros(0)
    return reduced, q_lock, q_home


def chain_joints(model: pin.Model, tip: str, base: str | None = None) -> list[str]:
    """The joints on the path from the root (or from below the link ``base``) to the link ``tip``.

    Args:
        model: The full model.
        tip: A link (URDF ``<link>``) name.
        base: A link on the path from the root to ``tip``; the chain starts with the first
            joint below it. None: the root.

    Returns:
        Joint names, root first.

    Raises:
        FrameNameError: ``tip`` or ``base`` is not a link (lists the links).
        ConfigurationError: ``base`` is not on the root-to-tip path, or no joint lies between them.
    """
    links = {f.name: f for f in model.frames if f.type == pin.FrameType.BODY}

    def link(name: str, what: str) -> Any:
        if name not in links:
            others = sorted({str(f.type) for f in model.frames if f.name == name})
            if others:
                raise ConfigurationError(f'{what} "{name}" is a {"/".join(others)} frame, not a link')
            err = FrameNameError(name, sorted(links))
            err.args = (f'{what} "{name}" is not a link of the model; links are {sorted(links)}',)
            raise err
        return links[name]

    path = list(model.supports[link(tip, "tip").parentJoint])[1:]  # joint ids, root first
    if base is not None:
        above = link(base, "base").parentJoint
        if above != 0 and above not in path:
            raise ConfigurationError(f'Link "{base}" is not on the path from the root to the tip "{tip}"')
        path = path[path.index(above) + 1 :] if above in path else path
    if not path:
        start = f'link "{base}"' if base is not None else "the root"
        raise ConfigurationError(f'No joint moves the link "{tip}" relative to {start}: nothing to control')
    return [model.names[j] for j in path]


def load_robot(
    spec: str | Path,
    *,
    locked_joints: Sequence[str] = (),
    lock_values: Mapping[str, float] | None = None,
    package_dirs: Sequence[str | Path] = (),
    end_effector: str | None = None,
    tip: str | None = None,
    base: str | None = None,
) -> Robot:
    """Load a fixed-base robot.

    Args:
        spec: A path to a URDF file; the name of a URDF shipped in ``robots/``
            (e.g. ``two_link_wai2003``); or an example-robot-data name
            (``ur5``, ``panda``, ``z1``, ``xarm7``, ``so101``, ...).
        locked_joints: Joints to lock (Pinocchio reduced model), e.g. Panda's fingers.
        lock_values: Positions for locked joints; others are held at the
            robot's home posture (SRDF reference posture, else neutral).
        package_dirs: Extra folders for ``package://`` mesh URIs (a URDF's own
            folder and its parent are always searched).
        end_effector: End-effector frame name (default: the tip, else guessed from the last joint).
        tip: Control one chain of a tree: the joints on the path from the root to this link;
            every other joint is locked at its home value (Pinocchio's reduced model).
        base: With ``tip``: the chain starts below this link (its joints above are locked too).

    Returns:
        The robot.

    Raises:
        RobotNotFoundError: Unknown name (the message lists the valid ones).
        URDFError: Missing or malformed URDF.
        UnsupportedModelError: Floating base, unsupported joint, no joint, or
            moving links without inertial data (M(q) singular).
        JointNameError: A joint to lock does not exist.
        FrameNameError: ``tip`` or ``base`` is not a link.
    """
    if base is not None and tip is None:
        raise ConfigurationError("base needs tip (the chain runs from below the base to the tip link)")
    lock_values = dict(lock_values or {})
    text = str(spec)
    path = Path(text).expanduser()
    sidecar: dict[str, Any] = {}
    if isinstance(spec, Path) or text.endswith(".urdf") or path.is_file():
        urdf_path = path.resolve()
        check_urdf(urdf_path)
        dirs = [Path(p).resolve() for p in package_dirs] + [urdf_path.parent, urdf_path.parent.parent]
        dirs += _package_roots(urdf_path)
        name, source = urdf_path.stem, str(urdf_path)
        sidecar = _read_sidecar(urdf_path)
        model = _build_from_urdf(urdf_path, dirs)
        q_full = pin.neutral(model)
    elif text in shipped_robots():
        urdf_path = ROBOTS_DIR / f"{text}.urdf"
        check_urdf(urdf_path)
        dirs = [Path(p).resolve() for p in package_dirs] + [ROBOTS_DIR, ROBOTS_DIR.parent]
        name, source = text, text
        sidecar = _read_sidecar(urdf_path)
        model = _build_from_urdf(urdf_path, dirs)
        q_full = pin.neutral(model)
    elif text in example_robot_data_arms():
        from example_robot_data import robots_loader

        model, q_full, urdf_path, share = _example_robot_data_model(robots_loader.ROBOTS[text])
        dirs = [Path(p).resolve() for p in package_dirs] + [share]
        name, source = text, f"example-robot-data:{text}"
    else:
        raise RobotNotFoundError(text, _valid_names())

    if "gravity" in sidecar:
        model.gravity.linear = np.asarray(sidecar["gravity"], dtype=float)
    full_model = pin.Model(model)
    if tip is not None:
        chain = set(chain_joints(model, tip, base))
        user = set(locked_joints)
        names = [model.names[i] for i in range(1, model.njoints)]
        for joint_name in user - set(names):
            raise JointNameError(joint_name, names)
        locked_joints = [n for n in names if n not in chain or n in user]
    reduced, q_lock, q_home = _lock(model, q_full, locked_joints, lock_values)
    _check_model(reduced, name)
    _check_links_and_mimic(reduced, name, urdf_path)
    _check_inertia(reduced, name, q_home, urdf_path)
    return Robot(
        reduced,
        name=name,
        source=source,
        urdf_path=urdf_path,
        package_dirs=dirs,
        full_model=full_model,
        locked_joints=locked_joints,
        q_lock=q_lock,
        q_home=q_home,
        end_effector=end_effector or tip or sidecar.get("end_effector"),
        tip=tip,
        base=base,
    )


def _example_robot_data_model(loader_cls: Any) -> tuple[pin.Model, np.ndarray, Path, Path]:
    """(model, reference posture, URDF path, share folder) of an example-robot-data loader, fixed base.

    The loader's own ``__init__`` also builds the collision and visual geometry (meshes, every
    collision pair: most of a second, seconds for tiago_dual); we need the model and the SRDF
    posture only, which it computes as below (``RobotLoader.__init__``). A loader with its own
    ``__init__`` (one that changes the model) is run as it is.
    """
    from example_robot_data.utils import RobotLoader, getModelPath, readParamsFromSrdf

    own_init = any("__init__" in c.__dict__ for c in loader_cls.__mro__ if c not in (RobotLoader, object))
    if own_init or not loader_cls.urdf_filename or loader_cls.sdf_filename:
        fixed = type(f"Fixed{loader_cls.__name__}", (loader_cls,), {"free_flyer": False})
        loader = fixed()
        model = pin.Model(loader.robot.model)
        q0 = np.array(loader.robot.q0, dtype=float)
        return model, q0, Path(loader.df_path).resolve(), Path(loader.model_path).resolve().parent.parent
    rel = str(Path(loader_cls.path) / loader_cls.urdf_subpath / loader_cls.urdf_filename)
    model_path = loader_cls.model_path or getModelPath(rel, False)
    df_path = Path(model_path) / rel
    model = pin.buildModelFromUrdf(str(df_path))
    q0 = pin.neutral(model)
    if loader_cls.srdf_filename:
        srdf = Path(model_path) / loader_cls.path / loader_cls.srdf_subpath / loader_cls.srdf_filename
        q0 = readParamsFromSrdf(
            model, str(srdf), False, loader_cls.has_rotor_parameters, loader_cls.ref_posture
        )
    return model, np.array(q0, dtype=float), df_path.resolve(), Path(model_path).resolve().parent.parent


def _package_roots(path: Path) -> list[Path]:
    """Folders holding the packages of the URDF's ``package://NAME/...`` URIs.

    For each NAME, the parent of every ancestor folder of the URDF called NAME
    (the usual ``NAME/urdf/robot.urdf`` layout).
    """
    names = set(re.findall(r"package://([^/\"']+)/", path.read_text(errors="replace")))
    roots = []
    for ancestor in path.parents:
        if ancestor.name in names and ancestor.parent not in roots:
            roots.append(ancestor.parent)
    return roots


def _build_from_urdf(path: Path, package_dirs: Sequence[Path]) -> pin.Model:
    try:
        return pin.buildModelFromUrdf(str(path))
    except Exception as err:  # Pinocchio raises ValueError/RuntimeError with parser text
        raise URDFError(str(path), f"Pinocchio cannot build a model: {err}") from err
