"""Choosing a controller: CT, SMC, Slotine-Li, SMNN and practical SMNN on one robot, one table.

Runs the paper's scenario (payload at 2 s, disturbance at 6 s) for each controller and
prints RMS tracking error after the payload, RMS and peak torque, and chattering
(mean |tau_k+1 - tau_k|). See docs/tutorials/choosing-a-controller.md.

    python experiments/tutorial_controllers.py --case 2 --horizon 3
    python experiments/tutorial_controllers.py --robot ur5 --horizon 4
    python experiments/tutorial_controllers.py --torque-limit 250 --payload-mass 3
"""

import argparse

import numpy as np

from smnn_pin import Scenario, run
from smnn_pin.metrics import chattering, rms, rms_error

CONTROLLERS = ("ct", "smc", "slotine-li", "smnn", "smnn:practical")


def compare(robot: str, case: int, horizon: float, torque_limit: float | None, payload_mass: float | None):
    """One row per controller: (name, RMS e after 2 s, RMS tau, peak tau, chattering), pooled over joints."""
    rows = []
    for name in CONTROLLERS:
        limit = {} if torque_limit is None else {"torque_limit": torque_limit}  # default: the URDF's
        scenario = Scenario(
            robot=robot, controller=name, case=case, horizon=horizon, payload_mass=payload_mass, **limit
        )  # fmt: skip
        result = run(scenario)
        err = rms_error(result, 2.0, horizon, closed=True)
        rows.append(
            (
                name + (" (diverged)" if result.diverged else ""),
                float(np.sqrt(np.mean(err**2))),
                float(rms(result.tau).max()),
                float(np.abs(result.tau).max()),
                float(chattering(result.tau).max()),
            )
        )
    return rows


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--robot", default="two_link_wai2003", help="robot name or URDF path")
    p.add_argument("--case", type=int, default=2, choices=[1, 2], help="1: no friction, 2: friction")
    p.add_argument("--horizon", type=float, default=10.0, help="final time [s] (> 2)")
    p.add_argument(
        "--torque-limit", type=float, default=None,
        help="plant torque limit [N m] (default: the URDF's effort limits; the paper's arm: none)",
    )  # fmt: skip
    p.add_argument("--payload-mass", type=float, default=None, help="payload at 2 s [kg]")
    args = p.parse_args()
    if not args.horizon > 2.0:
        p.error(f"--horizon must be > 2 s (the error is measured after the payload), got {args.horizon}")
    print(f"{args.robot}, Case {args.case}, {args.horizon:g} s")
    print("| controller | RMS e after 2 s [rad] | RMS tau [N m] | peak tau [N m] | chattering [N m] |")
    print("|---|---|---|---|---|")
    for name, err, tau_rms, tau_peak, chat in compare(
        args.robot, args.case, args.horizon, args.torque_limit, args.payload_mass
    ):
        print(f"| {name} | {err:.3g} | {tau_rms:.3g} | {tau_peak:.3g} | {chat:.3g} |")
