"""Complete run records: what a model was built from, the versions, and re-running a run.

``metrics.json``'s config holds, besides the scenario, a ``model`` record (robot
source, URDF path and sha256, locked joints with their values, gravity,
end-effector frame, package folders, home posture) from which
:func:`rebuild_robot` makes the same model again, and ``versions`` of every
package the run used (:func:`smnn_pin.versions.versions`). :func:`rerun` runs a recorded scenario again.
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from .exceptions import ConfigurationError
from .robot import Robot, load_robot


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
    """Everything the model depends on, as plain data (see module docstring)."""
    from .motion.files import file_sha256

    urdf = robot.urdf_path
    return {
        "source": robot.source,
        "name": robot.name,
        "urdf_path": None if urdf is None else str(urdf),
        "urdf_sha256": None if urdf is None or not Path(urdf).is_file() else file_sha256(urdf),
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
    }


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
    if "gravity" in record and not np.allclose(now["gravity"], record["gravity"], rtol=0, atol=1e-12):
        raise ConfigurationError(
            f"The rebuilt model's gravity is {now['gravity']}, the record's {record['gravity']}"
        )


def recorded_scenario(scenario: Any, robot: Robot) -> dict[str, Any]:
    """The scenario's dict with its effective locked joints and their values filled in."""
    values = {k: v for k, v in locked_values(robot).items() if not isinstance(v, list)}
    changes: dict[str, Any] = {"locked_joints": tuple(robot.locked_joints), "lock_values": values}
    if Path(str(scenario.robot)).is_file():  # a URDF path: absolute, so a rerun from elsewhere finds it
        changes["robot"] = str(Path(scenario.robot).resolve())
    changes["package_dirs"] = tuple(str(Path(p).resolve()) for p in scenario.package_dirs)
    mjcf = (getattr(scenario, "mujoco", None) or {}).get("mjcf")
    if mjcf and Path(mjcf).is_file():  # an MJCF: absolute, with its sha256 (a rerun checks it)
        from .motion.files import file_sha256

        path = str(Path(mjcf).resolve())
        changes["mujoco"] = {**scenario.mujoco, "mjcf": path, "mjcf_sha256": file_sha256(path)}
    full = replace(scenario, **changes)
    d: dict[str, Any] = full.to_dict()
    return d


def read_config(path: str | Path) -> dict[str, Any]:
    """The ``config`` of a ``metrics.json`` (or of the one in a folder).

    Raises:
        ConfigurationError: Missing or unreadable file, or no scenario in its config.
    """
    p = Path(path)
    if p.is_dir():
        p = p / "metrics.json"
    if not p.is_file():
        raise ConfigurationError(f"{p}: file does not exist")
    try:
        data = json.loads(p.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise ConfigurationError(f"{p}: not a JSON file ({err})") from None
    config = data.get("config") if isinstance(data, dict) else None
    if not isinstance(config, dict) or "scenario" not in config:
        raise ConfigurationError(f"{p}: not a run's metrics.json (no config.scenario)")
    return config


def rerun(path: str | Path) -> Any:
    """Run the scenario recorded in a ``metrics.json`` again; returns the new result.

    The model is checked against the record first (URDF sha256, joints, gravity),
    and a motion file against its recorded sha256.
    """
    from .scenario import Scenario, run

    config = read_config(path)
    scenario = Scenario.from_dict(config["scenario"])
    if "model" in config:
        check_robot_record(rebuild_robot(config["model"]), config["model"])
    return run(scenario)


def compare_metrics(a: dict[str, Any], b: dict[str, Any]) -> float:
    """Largest absolute difference between two metrics dicts' numbers (phases, torques, ...)."""
    keys = ("phases", "rms_torque", "peak_torque", "chattering", "t_end", "eps_final", "ee_phases")

    def flat(x: Any) -> list[float]:
        if isinstance(x, dict):
            return [v for k in sorted(x) for v in flat(x[k])]
        if isinstance(x, list):
            return [v for item in x for v in flat(item)]
        if isinstance(x, (int, float)) and not isinstance(x, bool):
            return [float(x)]
        return []

    fa = flat({k: a.get(k) for k in keys})
    fb = flat({k: b.get(k) for k in keys})
    if len(fa) != len(fb):
        return float("inf")
    return max((abs(x - y) for x, y in zip(fa, fb)), default=0.0)
