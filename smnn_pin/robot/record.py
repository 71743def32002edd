"""What a run record says about its robot, and the same robot rebuilt from that record.

``metrics.json``'s config holds a ``model`` record (:func:`robot_record`: robot source, URDF
path and sha256, locked joints with their values, gravity, end-effector frame, package
folders, home posture, whether link inertias were balanced and which: ``balance_inertia``,
``balanced_inertia``, a list, empty when no link needed it) from which :func:`rebuild_robot`
makes the same model again;
:func:`check_robot_record` refuses a model that is not the recorded one.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import ConfigurationError
from .loading import load_robot
from .model import Robot


def locked_values(robot: Robot) -> dict[str, Any]:
    """Each locked joint -> its position (a float, or a list for multi-coordinate joints)."""
    out: dict[str, Any] = {}
    if robot.q_lock is None:
        return out
    full = robot.full_model
    for name in robot.locked_joints:
        joint = full.joints[full.getJointId(name)]
        vals = robot.q_lock[joint.idx_q : joint.idx_q + joint.nq].tolist()
        out[name] = vals[0] if len(vals) == 1 else vals
    return out


def robot_record(robot: Robot) -> dict[str, Any]:
    """Everything the model depends on, as plain data (see the module docstring)."""
    urdf = robot.urdf_path
    return {
        "source": robot.source,
        "name": robot.name,
        "urdf_path": None if urdf is None else str(urdf),
        "urdf_sha256": _sha256(urdf),
        "locked_joints": locked_values(robot),
        "gravity": np.array(robot.model.gravity.linear).tolist(),
        "end_effector": robot.end_effector,
        "tip": robot.tip,
        "base": robot.base,
        "package_dirs": [str(p) for p in robot.package_dirs],
        "joint_names": list(robot.joint_names),
        "q_home": robot.q_home.tolist(),
        "nq": robot.nq,
        "nv": robot.nv,
        "balance_inertia": robot.balance_inertia,
        "balanced_inertia": [b.to_dict() for b in robot.balanced_inertia],
    }


def _sha256(path: Path | None) -> str | None:
    """Hex SHA-256 of the file's bytes, or None without a file."""
    if path is None or not Path(path).is_file():
        return None
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def rebuild_robot(record: dict[str, Any]) -> Robot:
    """The model of a :func:`robot_record`, from the record alone.

    Raises:
        ConfigurationError: The URDF changed (sha256), or the rebuilt model differs
            from the record (joints, gravity).
    """
    source = str(record["source"])
    spec = source.split(":", 1)[1] if source.startswith("example-robot-data:") else source
    locked = record.get("locked_joints") or {}
    scalar = {k: float(v) for k, v in locked.items() if not isinstance(v, list)}
    robot = load_robot(
        spec,
        locked_joints=list(locked),
        lock_values=scalar,
        package_dirs=record.get("package_dirs") or (),
        end_effector=record.get("end_effector"),
        tip=record.get("tip"),
        base=record.get("base"),
        balance_inertia=bool(record.get("balance_inertia", False)),  # a record from before it: False
    )
    check_robot_record(robot, record)
    return robot


def check_robot_record(robot: Robot, record: dict[str, Any]) -> None:
    """Raise if ``robot`` is not the model the record describes."""
    now = robot_record(robot)
    if record.get("urdf_sha256") and now["urdf_sha256"] != record["urdf_sha256"]:
        raise ConfigurationError(
            f"The URDF {now['urdf_path']} changed since the run (sha256 {now['urdf_sha256']} != "
            f"recorded {record['urdf_sha256']})"
        )
    for key in ("joint_names", "end_effector", "nq", "nv"):
        if key in record and now[key] != record[key]:
            raise ConfigurationError(f"The rebuilt model's {key} is {now[key]}, the record's {record[key]}")
    if "balanced_inertia" in record:
        links, recorded = (
            [b["link"] for b in now["balanced_inertia"]],
            [b["link"] for b in record["balanced_inertia"]],
        )
        if links != recorded:
            raise ConfigurationError(
                f"The rebuilt model balances the inertia of links {links}, the record's {recorded}"
            )
    if "gravity" in record and not np.allclose(now["gravity"], record["gravity"], rtol=0, atol=1e-12):
        raise ConfigurationError(
            f"The rebuilt model's gravity is {now['gravity']}, the record's {record['gravity']}"
        )
