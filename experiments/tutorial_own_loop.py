"""Tutorial: your own loop. A controller of smnn_pin drives MuJoCo, or your own integrator, from your loop.

``ControlLoop(scenario)`` is the controller side of a run: the nominal robot, the
controller, the motion, the sensor model and Ts. Your loop hands it the measured state
at every step of your simulator and applies the torque it returns (held between two
controller samples); ``loop.result()`` is then measured, saved and animated like a run of
``smnn-pin run``. This script drives UR5's computed torque (by default) on MuJoCo, with
the URDF compiled by MuJoCo itself, and on a plain semi-implicit Euler loop over
Pinocchio's ABA; it compares both with ``run()`` (the Pinocchio plant, RK4), writes each
run's ``metrics.json`` and ``trajectory.npz`` and the MuJoCo run's HTML animation.

    python experiments/tutorial_own_loop.py --out out/own_loop
    smnn-pin view out/own_loop/mujoco          # the MuJoCo run live in meshcat

``--horizon`` shortens the runs (the tests run it for 0.5 s).
"""

import argparse
from pathlib import Path

import numpy as np
import pinocchio as pin

from smnn_pin import ControlLoop, Scenario, run
from smnn_pin.results import save_result


# --8<-- [start:mujoco]
def mujoco_loop(scenario: Scenario):
    """The scenario's controller on MuJoCo (the URDF compiled by MuJoCo), from a loop of ours."""
    import mujoco

    loop = ControlLoop(scenario)  # the nominal robot, controller, motion, sensor and Ts
    spec = mujoco.MjSpec.from_file(str(loop.robot.urdf_path))  # the same URDF, compiled by MuJoCo
    for geom in list(spec.geoms):  # dynamics only: no meshes to find, no contacts
        spec.delete(geom)
    for mesh in list(spec.meshes):
        spec.delete(mesh)
    model = spec.compile()
    model.opt.timestep = scenario.substep  # MuJoCo's step; the controller samples at Ts
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4  # (implicitfast: MuJoCo's default for realism)
    data = mujoco.MjData(model)
    data.qpos[:] = loop.q0  # the scenario's initial state (at rest on q_m(0))
    while not loop.done:  # until the sample at the horizon is taken
        data.qfrc_applied[:] = loop.step(data.time, data.qpos, data.qvel)  # held between samples
        mujoco.mj_step(model, data)
    return loop.result()
    # --8<-- [end:mujoco]


# --8<-- [start:euler]
def euler_loop(scenario: Scenario, h: float = 1e-4):
    """The same on a semi-implicit Euler loop over Pinocchio's ABA at step h [s]."""
    loop = ControlLoop(scenario)
    model = loop.robot.model  # Pinocchio's model of the URDF (a simulator of your own)
    data = model.createData()
    q, v, k = loop.q0.copy(), loop.v0.copy(), 0
    while not loop.done:
        tau = loop.step(k * h, q, v)  # a clock of your own: k h, not a running sum
        v = v + h * pin.aba(model, data, q, v, tau)  # semi-implicit Euler
        q = pin.integrate(model, q, h * v)
        k += 1
    return loop.result()
    # --8<-- [end:euler]


def main(
    out: Path, robot: str = "ur5", controller: str = "ct", horizon: float = 10.0, html: bool = True
) -> dict:
    """Run the three loops, save them, print how they compare; the figures, by loop."""
    # The scenario's plant-side events (payload, disturbance, friction) are the plant's
    # business: these loops model none, so the scenario has none (Case 1, no events).
    scenario = Scenario(
        robot=robot, controller=controller, horizon=horizon, payload_time=None, disturbance_time=None
    )
    results = {"mujoco": mujoco_loop(scenario), "euler": euler_loop(scenario), "run": run(scenario)}
    figures = {}
    for name, result in results.items():
        metrics = save_result(result, out / name)
        figures[name] = {
            "rms_error": max(metrics["phases"][0]["rms_error"]),
            "from_run": float(np.abs(result.q - results["run"].q).max()),
            "missed": result.config.get("control_loop", {}).get("missed_samples", 0),
        }
        print(
            f"{name:<7} max RMS error {figures[name]['rms_error']:.3e} rad, "
            f"max |q - q_run| {figures[name]['from_run']:.1e} rad, {figures[name]['missed']} samples missed"
        )
    if html:
        from smnn_pin.viz import export_html

        page = export_html(results["mujoco"], out / "mujoco" / "animation.html")
        print(f"animation: {page}  (or live: smnn-pin view {out / 'mujoco'})")
    return figures


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out/own_loop"), help="output folder")
    parser.add_argument("--robot", default="ur5", help="robot name or URDF path")
    parser.add_argument("--controller", default="ct", help="controller (ct, smc, smnn, slotine-li, ...)")
    parser.add_argument("--horizon", type=float, default=10.0, help="simulated time [s]")
    parser.add_argument("--no-html", action="store_true", help="skip the HTML animation")
    args = parser.parse_args()
    main(args.out, args.robot, args.controller, args.horizon, html=not args.no_html)
