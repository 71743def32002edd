"""``smnn-pin drive franka --host HOST``: run a scenario on a real arm (or franka-sim) over its interface."""

from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path
from typing import Any

from ..interfaces import FrankaInterface, drive
from ..results import check_writable
from ..studies.interrupts import shielded
from .args import add_scenario_arguments, scenario_from_args
from .run import draw_figures, format_summary
from .view import load_for_scene

#: The arms ``drive`` knows, each an interface of :mod:`smnn_pin.interfaces`.
ARMS = ("franka",)


def add_cli(subparsers: Any) -> None:
    """Add ``drive`` to the ``smnn-pin`` subcommands."""
    p = subparsers.add_parser(
        "drive",
        help="run a scenario on a real arm (Franka FR3/Panda through libfranka) from where it stands",
        description="Run the controller at the arm's own 1 kHz clock on the motion given, around the "
        "posture the arm is found in (a smooth move first if the motion starts elsewhere). The command "
        "is the controller's torque minus the nominal gravity (the FCI adds its own), clipped to the "
        "effort limits and rate-limited to 1000 N m/s. Ctrl-C or SIGTERM finishes the motion on the "
        "next cycle and saves what ran (exit 130 or 143); a joint outside the URDF's limits, a "
        "non-finite torque or a missed deadline stops it the same way (exit 1). Writes metrics.json, "
        "trajectory.npz and the figures (as run) and reference.npz (the motion run, for rerun). The "
        "scenario's simulated events (payload, disturbance) do not apply to a real arm. See docs: "
        "On a real arm.",
    )
    p.add_argument("arm", choices=ARMS, help="the arm's interface")
    p.add_argument("--host", required=True, help="the robot's address (franka-sim: 127.0.0.1)")
    add_scenario_arguments(p)
    p.set_defaults(robot="fr3", torque_limit="urdf", horizon=10.0)
    p.add_argument("--out", default="out/drive", help="output folder")
    p.add_argument(
        "--dry-run",
        action="store_true",
        help="connect, read the state, check the URDF against it, print what would run; send nothing",
    )
    p.add_argument(
        "--no-plots",
        action="store_true",
        help="do not draw the run's figures (default: OUT/tracking.png, torque.png, diagnostics.png)",
    )
    p.add_argument(
        "--realtime",
        choices=["enforce", "ignore"],
        default="enforce",
        help="libfranka's real-time check: enforce (a real arm; needs a real-time kernel) or ignore",
    )
    p.add_argument(
        "--connect-timeout", type=float, default=5.0, help="seconds to wait for the arm [s] (default 5)"
    )
    p.set_defaults(func=cmd_drive)


def cmd_drive(args: argparse.Namespace) -> int:
    """Connect, drive (or dry-run), save, summarise; the exit code."""
    scenario = scenario_from_args(args).with_(payload_time=None, disturbance_time=None)
    out = Path(args.out)
    if not args.dry_run:
        check_writable(out)  # before the arm moves, not after
    arm = FrankaInterface(args.host, realtime=args.realtime, connect_timeout=args.connect_timeout)
    arm.connect()
    try:
        with shielded() as signals:  # Ctrl-C, SIGTERM: noted, the drive finishes the motion
            outcome = drive(scenario, arm, out, dry_run=args.dry_run, signals=signals)
    finally:
        arm.stop()
    if args.dry_run:
        print("dry run: the URDF fits the arm; nothing was sent")
        if signals:
            print(f"smnn-pin: interrupted ({signal.Signals(signals[0]).name})", file=sys.stderr)
            return 128 + signals[0]
        return 0
    assert outcome.metrics is not None
    print(format_summary(outcome.metrics))
    rec, compute = outcome.record, outcome.metrics["config"]["drive"]["compute_us"]
    rate = (
        "n/a" if rec["control_command_success_rate"] is None else f"{rec['control_command_success_rate']:.4f}"
    )
    p99 = "n/a" if compute["p99"] is None else f"{compute['p99']:.0f}"
    pace = "n/a" if rec.get("cycles_per_wall_s") is None else f"{rec['cycles_per_wall_s']:.0f}"
    print(
        f"  {rec['name']} at {rec['host']}: {rec['cycles']} cycles, {rec['cycles_lost']} lost "
        f"(at most {rec['most_lost_in_a_row']} in a row), control_command_success_rate {rate}, "
        f"{pace} cycles per wall second; our compute per cycle p99 {p99} us"
    )
    print(f"wrote {out / 'metrics.json'}, {out / 'trajectory.npz'} and {out / 'reference.npz'}")
    if not args.no_plots:  # after the arm holds, from the record (as rerun draws them)
        draw_figures(args, load_for_scene(out, 0.0), out)
    if outcome.signal is not None:
        print(f"smnn-pin: {outcome.stop}: motion finished, record saved", file=sys.stderr)
        return 128 + int(outcome.signal)
    if outcome.stop is not None:
        print(f"smnn-pin: stopped: {outcome.stop}", file=sys.stderr)
        return 1
    return 0
