"""MuJoCo's model of a robot: its URDF (or an MJCF) compiled by MuJoCo, and MuJoCo's options.

See :mod:`smnn_pin.plants.mujoco` for the plant that runs it. The URDF the controller's
nominal model comes from is compiled with ``fusestatic`` on, visuals discarded,
``inertiafromgeom`` off (a link's inertia is its ``<inertial>``, never its meshes) and
``balanceinertia`` off (a link the robot balanced, :mod:`smnn_pin.robot.balance`, takes the
nominal model's balanced moments and axes; MuJoCo's own would set them to their mean); locked
joints are welded at their lock values, gravity is the nominal model's. Collision meshes MuJoCo
cannot read (``.dae``) are dropped, and with ``contacts=off`` every geometry is (dynamics need
none); the record lists what was dropped. Or, with ``mjcf``,
a MuJoCo model as written, its joints matched to the URDF's by name (a joint missing on either
side is an error). An MJCF's actuators are removed.

Point masses: MuJoCo refuses a moving body whose principal inertia is below ``mjMINVAL``
(1e-15); the paper's arm has point-mass links, so every URDF is compiled with
``boundinertia`` = :data:`BOUND_INERTIA` (1e-12 kg m^2), which raises such inertias to
that bound and leaves every real link alone. It changes M(q) by at most
``nbody * 1e-12`` kg m^2 (the record names the bodies raised).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from ..exceptions import ConfigurationError, OptionalDependencyError, URDFError
from ..motion.files import file_sha256
from ..robot import Robot, locked_values

__all__ = [
    "BOUND_INERTIA",
    "DEFAULT_OPTIONS",
    "OPTIONS",
    "PRISMATIC",
    "import_mujoco",
    "mujoco_model",
    "mujoco_options",
    "parse_mujoco_pairs",
    "quat_mat",
]

#: Option -> its valid values (the first is the default).
OPTIONS: dict[str, tuple[str, ...]] = {
    "integrator": ("implicitfast", "rk4", "implicit", "euler"),
    "contacts": ("on", "off"),
    "limits": ("on", "off"),
    "dynamics": ("on", "off"),
}
#: Keys that name a model file rather than an option.
FILE_KEYS = ("mjcf", "mjcf_sha256")
DEFAULT_OPTIONS: dict[str, str] = {key: values[0] for key, values in OPTIONS.items()}
#: Lower bound [kg m^2] on every principal inertia of a body compiled from a URDF.
BOUND_INERTIA = 1e-12
#: Mesh formats MuJoCo reads.
_MESH_FORMATS = (".stl", ".obj", ".msh")
PRISMATIC = ("JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned")


def import_mujoco() -> Any:
    """The ``mujoco`` module.

    Raises:
        OptionalDependencyError: mujoco is not installed (the message says how to install it).
    """
    try:
        import mujoco
    except ImportError as err:
        raise OptionalDependencyError("mujoco", "The MuJoCo plant (--plant mujoco)", "mujoco") from err
    return mujoco


def mujoco_options(spec: Mapping[str, Any] | None) -> dict[str, Any]:
    """The full MuJoCo options of a (partial) spec, checked; defaults filled in.

    Raises:
        ConfigurationError: An unknown key or a bad value (named).
    """
    out: dict[str, Any] = dict(DEFAULT_OPTIONS)
    for key, value in (spec or {}).items():
        if key in FILE_KEYS:
            if value is not None and not isinstance(value, str):
                raise ConfigurationError(f"mujoco option {key} must be a file path, got {value!r}")
            out[key] = value
            continue
        if key not in OPTIONS:
            raise ConfigurationError(
                f'Unknown mujoco option "{key}"; options: {", ".join([*OPTIONS, "mjcf"])}'
            )
        text = str(value).lower() if not isinstance(value, bool) else ("on" if value else "off")
        if text not in OPTIONS[key]:
            raise ConfigurationError(
                f"mujoco option {key}={value!r} is not valid; {key} is one of {', '.join(OPTIONS[key])}"
            )
        out[key] = text
    return out


def parse_mujoco_pairs(pairs: Sequence[str]) -> dict[str, str]:
    """``["KEY=VALUE", ...]`` (the CLI's repeatable ``--mujoco``) as a checked dict.

    Raises:
        ConfigurationError: A pair without ``=``, an unknown key or a bad value.
    """
    out: dict[str, str] = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key.strip():
            raise ConfigurationError(f'--mujoco takes KEY=VALUE, got "{pair}"')
        out[key.strip()] = value.strip()
    mujoco_options(out)
    return out


# ------------------------------------------------------------------------------------------ model
def _resolve_mesh(uri: str, robot: Robot) -> Path | None:
    """The file of a mesh URI (``package://PKG/...``, ``file://``, relative to the URDF), or None."""
    if uri.startswith("package://"):
        rest = uri[len("package://") :]
        for folder in robot.package_dirs:
            cand = Path(folder) / rest
            if cand.is_file():
                return cand
        return None
    path = Path(uri[len("file://") :] if uri.startswith("file://") else uri)
    if not path.is_absolute() and robot.urdf_path is not None:
        path = Path(robot.urdf_path).parent / path
    return path if path.is_file() else None


def _strip_geometry(mj: Any, spec: Any, robot: Robot, keep_collisions: bool) -> list[str]:
    """Resolve the meshes MuJoCo can read, drop the rest (all with ``keep_collisions`` False)."""
    dropped: list[str] = []
    usable: dict[str, str] = {}
    for mesh in spec.meshes:
        path = _resolve_mesh(mesh.file, robot) if keep_collisions else None
        if path is not None and path.suffix.lower() in _MESH_FORMATS:
            usable[mesh.name] = str(path)
    for geom in list(spec.geoms):
        if geom.type == mj.mjtGeom.mjGEOM_MESH and geom.meshname not in usable or not keep_collisions:
            dropped.append(geom.name or f"geom of {geom.parent.name}")
            spec.delete(geom)
    for mesh in list(spec.meshes):
        if mesh.name in usable:
            mesh.file = usable[mesh.name]
        else:
            spec.delete(mesh)
    return dropped


def _balance(mj: Any, spec: Any, robot: Robot) -> list[str]:
    """Give each link the robot balanced (``balance_inertia``) the same principal moments and axes.

    MuJoCo's own ``balanceinertia`` would set the three moments to their mean (a larger change than
    the nominal model's, :mod:`smnn_pin.robot.balance`), so it stays off and the body takes the
    balanced moments and axes as they are: ``inertia`` and ``iquat`` (the link's inertial frame
    times the principal axes), no ``fullinertia``. Its I1 + I2 == I3 holds in floating point, so
    MuJoCo's exact check passes. Returns the links changed.
    """
    out = []
    for link in robot.balanced_inertia:
        body = spec.body(link.link)
        quat = np.zeros(4)
        mj.mju_mat2Quat(quat, (link.frame @ link.axes).flatten())
        body.fullinertia = np.full(6, np.nan)
        body.inertia = np.array(link.after, dtype=float)
        body.iquat = quat
        out.append(link.link)
    return out


def _weld(mj: Any, spec: Any, joint: Any, value: float) -> None:
    """Weld ``joint`` at ``value``: its body's frame takes the joint's motion, the joint goes."""
    body = joint.parent
    if body.alt.type != mj.mjtOrientation.mjORIENTATION_QUAT:
        raise ConfigurationError(
            f"Cannot lock joint {joint.name}: its body {body.name} is oriented by "
            f"{body.alt.type.name}; give it a quat"
        )
    quat = np.array(body.quat, dtype=float)
    quat /= np.linalg.norm(quat)
    rot = quat_mat(mj, quat)
    axis = np.array(joint.axis, dtype=float)
    axis /= np.linalg.norm(axis)
    if joint.type == mj.mjtJoint.mjJNT_HINGE:
        turn = np.zeros(4)
        mj.mju_axisAngle2Quat(turn, axis, value)
        anchor = np.array(joint.pos, dtype=float)
        shift = anchor - quat_mat(mj, turn) @ anchor
        new_quat = np.zeros(4)
        mj.mju_mulQuat(new_quat, quat, turn)
        body.quat = new_quat
        body.pos = np.array(body.pos) + rot @ shift
    elif joint.type == mj.mjtJoint.mjJNT_SLIDE:
        body.pos = np.array(body.pos) + rot @ (axis * value)
    else:
        raise ConfigurationError(f"Cannot lock joint {joint.name}: it is a {joint.type.name} joint")
    for eq in list(spec.equalities):  # a mimic constraint on a welded joint goes with it
        if joint.name in (eq.name1, eq.name2):
            spec.delete(eq)
    spec.delete(joint)


def quat_mat(mj: Any, quat: np.ndarray) -> np.ndarray:
    """The rotation matrix (3, 3) of a unit quaternion (MuJoCo's ``mju_quat2Mat``)."""
    mat = np.zeros(9)
    mj.mju_quat2Mat(mat, quat)
    return mat.reshape(3, 3)


def _locked(robot: Robot) -> dict[str, float]:
    values = locked_values(robot)
    bad = [name for name, val in values.items() if isinstance(val, list)]
    if bad:
        raise ConfigurationError(f"The MuJoCo plant cannot lock multi-coordinate joints {bad}")
    return {name: float(val) for name, val in values.items()}


def mujoco_model(robot: Robot, options: Mapping[str, Any]) -> tuple[Any, dict[str, Any]]:
    """The ``MjModel`` of the robot (its URDF or ``options["mjcf"]``) and what was done to it.

    Args:
        robot: The true robot (its URDF, package folders, locked joints and gravity).
        options: Full options (:func:`mujoco_options`).

    Returns:
        (model, info): info holds the model's source, the geoms dropped, the bodies whose
        inertia was raised to :data:`BOUND_INERTIA`, and MuJoCo's version.

    Raises:
        ConfigurationError: An MJCF that cannot be read or does not match the URDF's joints.
        URDFError: MuJoCo cannot compile the URDF.
    """
    mj = import_mujoco()
    mjcf = options.get("mjcf")
    locked = _locked(robot)
    info: dict[str, Any] = {"mujoco": mj.__version__}
    if mjcf:
        path = Path(mjcf).expanduser().resolve()
        if not path.is_file():
            raise ConfigurationError(f"MJCF {mjcf}: file does not exist")

        digest = file_sha256(path)
        want = options.get("mjcf_sha256")
        if want and want != digest:
            raise ConfigurationError(f"The MJCF {path} changed since the run (sha256 {digest} != {want})")
        try:
            spec = mj.MjSpec.from_file(str(path))
        except Exception as err:  # MuJoCo's parser raises ValueError with its text
            raise ConfigurationError(f"MJCF {path}: MuJoCo cannot read it: {err}") from None
        info.update(source="mjcf", mjcf=str(path), mjcf_sha256=digest)
        # the controller's torque is the only actuation: the MJCF's actuators go (disabling
        # actuation instead would also silence the control callback that applies TL)
        info["removed_actuators"] = [a.name or f"actuator {i}" for i, a in enumerate(spec.actuators)]
        for actuator in list(spec.actuators):
            spec.delete(actuator)
        names = {j.name for j in spec.joints}
        for name, value in locked.items():
            if name in names:
                _weld(mj, spec, spec.joint(name), value)
        _match_joints([j.name for j in spec.joints], robot, "MJCF")
        info["dropped_geoms"] = []
    else:
        if robot.urdf_path is None:
            raise ConfigurationError(f"Robot {robot.name} has no URDF for MuJoCo to compile")
        try:
            spec = mj.MjSpec.from_file(str(robot.urdf_path))
        except Exception as err:
            raise URDFError(str(robot.urdf_path), f"MuJoCo cannot read it: {err}") from None
        comp = spec.compiler
        comp.fusestatic, comp.discardvisual, comp.balanceinertia = True, True, False
        comp.inertiafromgeom = mj.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
        comp.boundmass, comp.boundinertia = 0.0, BOUND_INERTIA
        spec.strippath = False
        info["balanced_inertia"] = _balance(mj, spec, robot)
        info["dropped_geoms"] = _strip_geometry(mj, spec, robot, options["contacts"] == "on")
        for name, value in locked.items():
            _weld(mj, spec, spec.joint(name), value)
        spec.option.gravity = np.array(robot.model.gravity.linear, dtype=float)
        info.update(source="urdf", urdf=str(robot.urdf_path))
    try:
        model = spec.compile()
    except Exception as err:
        where = mjcf or str(robot.urdf_path)
        raise ConfigurationError(f"MuJoCo cannot compile {where}: {err}".replace("\n", " ")) from None
    if not mjcf:
        raised = [
            model.body(b).name
            for b in range(1, model.nbody)
            if np.any(model.body_inertia[b] == BOUND_INERTIA)
        ]
        info["inertia_raised"] = raised
    _match_joints([model.joint(j).name for j in range(model.njnt)], robot, "MuJoCo model")
    return model, info


def _match_joints(names: Sequence[str], robot: Robot, what: str) -> None:
    """Raise unless the MuJoCo joints are the URDF's controlled joints (by name)."""
    extra = [n for n in names if n not in robot.joint_names]
    if extra:
        raise ConfigurationError(
            f'{what} joint "{extra[0]}" is not a joint of the URDF {robot.name} '
            f"(its joints: {', '.join(robot.joint_names)}; "
            f"locked: {', '.join(robot.locked_joints) or 'none'})"
        )
    missing = [n for n in robot.joint_names if n not in names]
    if missing:
        raise ConfigurationError(
            f'URDF joint "{missing[0]}" of {robot.name} is missing from the {what} '
            f"(its joints: {', '.join(names) or 'none'})"
        )
