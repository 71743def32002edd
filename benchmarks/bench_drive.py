"""``smnn-pin drive franka`` on franka-sim with both enforcements, against issue 31's targets.

Starts franka-sim (``--enforce-comm-constraints --enforce-motion-limits``, the FR3's MJCF
compiled from robots/fr3.urdf, its physics in step with its states:
:mod:`smnn_pin.interfaces.franka_sim_lockstep`) on 127.0.0.1, drives ``--horizon`` seconds (default 60) of
``--controller`` (default smnn:practical) on the paper's sinusoid around the posture the sim
starts in, then runs the same scenario (the same reference.npz, the FCI's delay and rate limit the drive
recorded) with ``smnn-pin run --plant mujoco`` on the same MJCF. Prints, next to the targets:

* no abort (the drive's stop rule did not fire, the sim did not abort the motion);
* ``control_command_success_rate`` (the FCI's own figure, mean over the motion) >= 0.99;
* the p99 of our compute per cycle (state read to command written) <= 300 us;
* the tracking error (rms over joints and time) within 2x of the MuJoCo plant's;
* and, as information, the sim's pace (cycles per wall second: 1000 when the machine keeps up),
  the machine's load average and CPU.

Asserts nothing; run it on a quiet machine (``make bench``)::

    .venv/bin/python benchmarks/bench_drive.py [--horizon 60] [--controller smnn:practical]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from smnn_pin.interfaces.franka_sim import FrankaSim, fr3_mjcf

TARGET_SUCCESS = 0.99
TARGET_P99_US = 300.0
TARGET_TRACKING_RATIO = 2.0


def smnn_pin(*args: str) -> subprocess.CompletedProcess[str]:
    """``smnn-pin ARGS`` in a fresh interpreter."""
    return subprocess.run([sys.executable, "-m", "smnn_pin.cli", *args], capture_output=True, text=True)


def rms(metrics: dict) -> float:
    """The rms tracking error over every joint and the whole run [rad]."""
    phases = metrics["phases"]
    weights = np.array([ph["t1"] - ph["t0"] for ph in phases])
    squares = np.array([np.mean(np.square(ph["rms_error"])) for ph in phases])
    return float(np.sqrt(np.sum(weights * squares) / np.sum(weights)))


def row(name: str, value: str, target: str, ok: bool | None) -> str:
    verdict = "" if ok is None else ("met" if ok else "MISSED")
    return f"  {name:<36} {value:>14}   target {target:<10} {verdict}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--horizon", type=float, default=60.0, help="motion [s]")
    parser.add_argument("--controller", default="smnn:practical")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        mjcf = fr3_mjcf(tmp / "fr3.xml")
        drive_out, mujoco_out = tmp / "drive", tmp / "mujoco"
        print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
        with FrankaSim(mjcf, log=tmp / "sim.log") as sim:
            run = smnn_pin(
                "drive", "franka", "--host", "127.0.0.1", "--realtime", "ignore",
                "--controller", args.controller, "--horizon", f"{args.horizon:g}", "--out", str(drive_out),
            )  # fmt: skip
            aborted = "aborted" in sim.log.read_text(errors="replace").lower()
        print(f"drive franka on franka-sim, {args.controller}, {args.horizon:g} s (exit {run.returncode}):")
        print(run.stdout + run.stderr)
        metrics = json.loads((drive_out / "metrics.json").read_text())
        drive, interface = metrics["config"]["drive"], metrics["config"]["interface"]
        recorded = metrics["config"]["scenario"]
        timing = ["--delay", str(recorded["delay"])]
        if recorded.get("torque_rate_limit") is not None:
            timing += ["--torque-rate-limit", str(recorded["torque_rate_limit"])]
        sim_run = smnn_pin(
            "run", "--robot", "fr3", "--controller", args.controller, *timing, "--no-plots",
            "--reference", str(drive_out / "reference.npz"),
            "--horizon", f"{drive['approach_s'] + args.horizon:g}", "--no-payload", "--no-disturbance",
            "--torque-limit", "urdf", "--plant", "mujoco", "--mjcf", str(mjcf), "--out", str(mujoco_out),
        )  # fmt: skip
        if sim_run.returncode not in (0, 1):
            raise SystemExit(sim_run.stderr)
        mujoco = json.loads((mujoco_out / "metrics.json").read_text())
    stop = drive["stop"] is None and not aborted
    rate = interface["control_command_success_rate"]
    p99 = drive["compute_us"]["p99"]
    ratio = rms(metrics) / rms(mujoco)
    print(f"bench_drive: {args.controller} on franka-sim (both enforcements) against issue 31's targets")
    print(row("no abort", "yes" if stop else f"NO: {drive['stop'] or 'the sim aborted'}", "yes", stop))
    shown = f"{rate:.4f}" if rate is not None else "n/a"
    print(
        row(
            "control_command_success_rate",
            shown,
            f">= {TARGET_SUCCESS}",
            rate is not None and rate >= TARGET_SUCCESS,
        )
    )
    print(row("our compute per cycle, p99 [us]", f"{p99:.0f}" if p99 is not None else "n/a",
              f"<= {TARGET_P99_US:g}", p99 is not None and p99 <= TARGET_P99_US))  # fmt: skip
    print(row("rms error drive / run --plant mujoco", f"{ratio:.2f}", f"<= {TARGET_TRACKING_RATIO:g}",
              ratio <= TARGET_TRACKING_RATIO))  # fmt: skip
    print(row("rms error drive, mujoco [rad]", f"{rms(metrics):.2e}, {rms(mujoco):.2e}", "", None))
    pace = interface.get("cycles_per_wall_s")
    print(row("sim's pace [cycles per wall s]", f"{pace:.0f}" if pace else "n/a", "(1000)", None))
    lost = f"{interface['cycles_lost']} ({interface['most_lost_in_a_row']})"
    print(row("cycles lost (most in a row)", lost, "", None))
    load = " ".join(f"{x:.2f}" for x in os.getloadavg())
    print(f"  load average {load} on {os.cpu_count()} CPUs ({platform.processor() or platform.machine()})")


if __name__ == "__main__":
    main()
