"""Your own motion on UR5: a joint trajectory file, waypoints (ruckig, toppra), a Cartesian circle, rerun.

Run: ``python experiments/tutorial_own_motion.py --out out/own_motion`` (about a minute);
``--quick`` shortens every horizon (the test suite runs it so). The figure of the
Cartesian circle goes to ``--figure`` (default OUT/cartesian_circle_ur5.png).
docs/tutorials/own-motion.md includes its sections.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from smnn_pin import CartesianPath, Scenario, Waypoints, load_robot, run
from smnn_pin.cli import main as smnn_pin
from smnn_pin.results import save_result

#: No payload change and no disturbance: the runs show the motion itself.
QUIET: dict[str, Any] = {"payload_time": None, "disturbance_time": None}


def smooth(t: np.ndarray, t_end: float) -> np.ndarray:
    """Quintic 0 -> 1 over [0, t_end], at rest at both ends."""
    s = np.clip(t / t_end, 0.0, 1.0)
    return 10 * s**3 - 15 * s**4 + 6 * s**5


def joint_file(out: Path, horizon: float) -> dict[str, Any]:
    """A recorded joint trajectory: two of UR5's joints in a CSV, tracked as given by CT."""
    # --8<-- [start:joint]
    t = np.linspace(0.0, horizon, 41)
    lines = ["t,elbow_joint,shoulder_pan_joint"]  # any subset of joints, any order
    for tk in t:
        lines.append(
            f"{tk:.6f},{0.6 * np.sin(np.pi * tk / horizon) ** 2:.6f},{0.4 * smooth(tk, horizon):.6f}"
        )
    path = out / "recorded.csv"
    path.write_text("\n".join(lines) + "\n")
    scenario = Scenario(robot="ur5", controller="ct", reference=str(path), horizon=horizon, **QUIET)
    result = run(scenario)  # q_m = q_d from the spline; the other joints hold home
    metrics = save_result(result, out / "joint")
    print("joint file: max |e| =", f"{np.abs(result.e).max():.2e} rad (the ZOH error of CT)")
    # --8<-- [end:joint]
    return metrics


def waypoints(out: Path) -> dict[str, Any]:
    """Three waypoints, ruckig between them; then re-timed by toppra under a torque limit."""
    # --8<-- [start:waypoints]
    path = out / "waypoints.csv"
    path.write_text(
        "shoulder_pan_joint,shoulder_lift_joint,elbow_joint\n0.0,-1.2,1.5\n1.0,-0.6,0.5\n0.0,-1.2,1.5\n"
    )
    fast = Waypoints.from_csv(path, max_acc=20.0, max_jerk=400.0)
    ur5 = load_robot("ur5")
    duration = fast.bind(ur5).source["duration"]
    limit = [150.0, 80.0, 60.0, 28.0, 28.0, 28.0]  # [N m]
    scenario = Scenario(
        robot="ur5",
        controller="ct",
        reference=fast,
        torque_limit=limit,
        horizon=2.0,
        payload_time=0.0,
        disturbance_time=None,
    )
    result = run(scenario)  # with torque_limit, toppra re-times the path (10 % margin)
    retimed = result.config["reference"]["duration"]
    print(f"waypoints: ruckig {duration:.3f} s, toppra under {limit} N m: {retimed:.3f} s")
    print("  peak |tau| / limit:", np.round(np.abs(result.tau).max(axis=0) / limit, 2))
    # --8<-- [end:waypoints]
    return save_result(result, out / "waypoints")


def cartesian_circle(out: Path, horizon: float, figure: Path | None) -> dict[str, Any]:
    """A circle of radius 5 cm near UR5's home end-effector position, solved by IK, tracked by CT."""
    # --8<-- [start:cartesian]
    ur5 = load_robot("ur5")
    center = ur5.frame_position(ur5.q_home)  # tool0 at home [m]
    t_circle = horizon - 0.5
    t = np.linspace(0.0, t_circle, 101)
    phi = 2 * np.pi * smooth(t, t_circle)
    xyz = center + 0.05 * np.column_stack([np.cos(phi) - 1.0, np.sin(phi), np.zeros_like(t)])
    path = out / "circle.csv"
    np.savetxt(path, np.column_stack([t, xyz]), delimiter=",", header="t,x,y,z", comments="")
    scenario = Scenario(
        robot="ur5", controller="ct", reference=CartesianPath.from_csv(path), horizon=horizon, **QUIET
    )
    result = run(scenario)
    metrics = save_result(result, out / "cartesian")
    phase = metrics["phases"][0]
    rms_mm, max_mm = phase["ee_rms_error"] * 1e3, phase["ee_max_error"] * 1e3
    print(f"circle: end-effector RMS {rms_mm:.3f} mm, max {max_mm:.3f} mm")
    # --8<-- [end:cartesian]
    if figure is not None:
        circle_figure(result, figure)
        print(f"wrote {figure}")
    return metrics


def circle_figure(result: Any, path: Path) -> None:
    """Top view of target and actual end-effector paths, and the position error over time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    target, actual = result.logs["ee_target"], result.logs["ee_position"]
    err = np.linalg.norm(actual - target, axis=1) * 1e3
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4.2), constrained_layout=True)
    ax1.plot(target[:, 0], target[:, 1], "--", color="tab:blue", lw=2, label="target (CSV, IK)")
    ax1.plot(actual[:, 0], actual[:, 1], color="tab:red", lw=1, label="actual (forward kinematics)")
    ax1.set(
        xlabel="x [m]", ylabel="y [m]", title="UR5 tool0, circle of radius 5 cm, top view", aspect="equal"
    )
    ax1.legend(loc="lower left", fontsize=8)
    ax2.plot(result.t, err, color="tab:red")
    rms = np.sqrt(np.mean(err**2))
    ax2.set(xlabel="t [s]", ylabel="|p - p_target| [mm]", title=f"position error under CT (RMS {rms:.3f} mm)")
    ax2.grid(alpha=0.3)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def rerun_and_toml(out: Path) -> dict[str, Any]:
    """Rerun the Cartesian run from its metrics.json, and a run from a TOML scenario."""
    # --8<-- [start:rerun]
    code = smnn_pin(["rerun", str(out / "cartesian" / "metrics.json"), "--out", str(out / "cartesian_rerun")])
    again = json.loads((out / "cartesian_rerun" / "metrics.json").read_text())
    # --8<-- [end:rerun]
    # --8<-- [start:toml]
    toml = out / "scenario.toml"
    toml.write_text(
        'robot = "ur5"\n'
        'controller = "ct"\n'
        'waypoints = "waypoints.csv"\n'  # relative to the TOML file's folder
        "max-acc = 3.0\n"
        "horizon = 1.0\n"
        "no-disturbance = true\n"
    )
    smnn_pin(["run", "--scenario", str(toml), "--horizon", "0.5", "--out", str(out / "toml")])
    # --8<-- [end:toml]
    return {"rerun_exit": code, "rerun": again}


def main(out: Path, quick: bool = False, figure: Path | None = None) -> dict[str, Any]:
    """All of the tutorial; ``quick`` shortens the horizons."""
    out.mkdir(parents=True, exist_ok=True)
    return {
        "joint": joint_file(out, 1.0 if quick else 3.0),
        "waypoints": waypoints(out),
        "cartesian": cartesian_circle(out, 1.5 if quick else 3.0, figure),
        **rerun_and_toml(out),
    }


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="out/own_motion", help="output folder")
    p.add_argument("--quick", action="store_true", help="short horizons")
    p.add_argument("--figure", default=None, help="figure path (default: OUT/cartesian_circle_ur5.png)")
    args = p.parse_args()
    out_dir = Path(args.out)
    main(out_dir, args.quick, Path(args.figure) if args.figure else out_dir / "cartesian_circle_ur5.png")
