"""Command line: ``smnn-pin run | ...``.

Subcommands other than ``run`` live in their own modules, each exposing
``add_cli(subparsers)``; they are listed in :data:`COMMAND_MODULES`.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from .exceptions import ConfigurationError, SmnnPinError

#: Modules that add subcommands (each has ``add_cli(subparsers)``).
COMMAND_MODULES: tuple[str, ...] = (
    "smnn_pin.studies.paper",
    "smnn_pin.viz_cli",
    "smnn_pin.studies.sweep",
    "smnn_pin.studies.zoo",
    "smnn_pin.studies.tune",
    "smnn_pin.rerun_cli",
    "smnn_pin.robots_cli",
)


def parse_floats(text: str) -> list[float]:
    """'1,2,3' -> [1.0, 2.0, 3.0] (argparse type)."""
    try:
        return [float(x) for x in text.split(",") if x.strip()]
    except ValueError as err:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from err


def parse_torque_limit(text: str) -> str | float | list[float]:
    """'urdf', '50' or '50,30' -> 'urdf', 50.0 or [50.0, 30.0] (argparse type)."""
    if text == "urdf":
        return text
    try:
        vals = parse_floats(text)
    except argparse.ArgumentTypeError as err:
        raise argparse.ArgumentTypeError(f'expected "urdf" or comma-separated numbers, got {text!r}') from err
    if not vals:
        raise argparse.ArgumentTypeError(f'expected "urdf" or comma-separated numbers, got {text!r}')
    return vals[0] if len(vals) == 1 else vals


def add_scenario_arguments(p: argparse.ArgumentParser) -> None:
    """The flags that describe a scenario (shared by run-like commands)."""
    p.add_argument(
        "--robot",
        default="two_link_wai2003",
        help="URDF path, a robots/ name or an example-robot-data name (default: the paper's arm)",
    )
    p.add_argument(
        "--controller",
        default=None,
        help="controller name: ct, pd, smnn, nn, ... (default: the --gains file's, else ct)",
    )
    p.add_argument(
        "--gains",
        metavar="FILE.toml",
        default=None,
        help="gains of the controller from a gains.toml (smnn-pin tune writes one); flags override them",
    )
    p.add_argument(
        "--preset",
        default=None,
        choices=["practical"],
        help="named SMNN preset (overrides --controller): practical = smnn:practical",
    )
    p.add_argument(
        "--reference",
        default="sinusoid",
        help="sinusoid, triangle, constant, or a joint trajectory FILE.csv (t,<joint>,...) or FILE.npz "
        "(t, q), tracked as given unless --reference-model (default: sinusoid)",
    )
    p.add_argument("--case", type=int, default=1, choices=[1, 2], help="1: no friction, 2: friction")
    p.add_argument("--horizon", type=float, default=10.0, help="final time [s]")
    p.add_argument("--ts", type=float, default=1e-3, help="controller period [s]")
    p.add_argument("--substep", type=float, default=1e-4, help="RK4 step [s]")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--lam", type=parse_floats, default=None, help="lam [1/s], scalar or per joint")
    p.add_argument(
        "--eta", type=parse_floats, default=None, help="SMNN learning rates eta1..eta5 (paper: 45,45,5,5,48)"
    )
    p.add_argument("--hidden", type=int, default=None, help="SMNN hidden neurons (paper: 20)")
    p.add_argument(
        "--torque-map",
        default=None,
        choices=["nominal", "identity"],
        help="SMNN torque map: tau = Mbar(q) U (nominal, the default) or tau = U (identity)",
    )
    p.add_argument(
        "--amplitude",
        type=float,
        default=None,
        help="reference amplitude [rad] (paper: 1; other robots: 0.5, capped by limits)",
    )
    p.add_argument("--payload-mass", type=float, default=None, help="payload at 2 s [kg]")
    p.add_argument("--no-payload", action="store_true", help="no payload change")
    p.add_argument("--no-disturbance", action="store_true", help="no disturbance torque")
    p.add_argument(
        "--torque-limit",
        type=parse_torque_limit,
        default=None,
        help='plant torque limit: "urdf" or number(s) [N m] (default: none)',
    )
    p.add_argument("--lock", action="append", default=[], help="joint to lock (repeatable)")
    p.add_argument(
        "--tip",
        metavar="LINK",
        default=None,
        help="control one chain of a tree: the joints from the root to LINK, the others locked at home "
        "(smnn-pin robots lists the tips)",
    )
    p.add_argument("--base", metavar="LINK", default=None, help="with --tip: the chain starts below LINK")
    p.add_argument(
        "--package-dir",
        action="append",
        default=[],
        help="folder that package:// mesh URIs resolve against (repeatable)",
    )
    add_plant_arguments(p)
    add_motion_arguments(p)


def add_plant_arguments(p: argparse.ArgumentParser) -> None:
    """The flags that choose the true system's simulator (see docs/studies/mujoco.md)."""
    p.add_argument(
        "--plant",
        default="pinocchio",
        choices=["pinocchio", "mujoco"],
        help="simulator of the true system: pinocchio (ABA + RK4, default) or mujoco "
        "(needs smnn_pin[mujoco])",
    )
    p.add_argument(
        "--mujoco",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="MuJoCo option (repeatable): integrator=implicitfast|rk4|implicit|euler, contacts=on|off, "
        "limits=on|off, dynamics=on|off (the model's joint damping/armature/frictionloss)",
    )
    p.add_argument(
        "--mjcf",
        default=None,
        metavar="FILE.xml",
        help="MuJoCo model of the robot for --plant mujoco (joints matched to the URDF's by name; "
        "default: the URDF compiled by MuJoCo)",
    )


def plant_from_args(args: argparse.Namespace) -> tuple[str, dict[str, Any]]:
    """(plant, mujoco options) from the parsed flags.

    Raises:
        ConfigurationError: --mujoco or --mjcf without --plant mujoco, or a bad option.
        OptionalDependencyError: --plant mujoco without mujoco installed.
    """
    from .plants.mujoco import import_mujoco, parse_mujoco_pairs

    plant = getattr(args, "plant", "pinocchio")
    options: dict[str, Any] = parse_mujoco_pairs(getattr(args, "mujoco", None) or [])
    if getattr(args, "mjcf", None):
        options["mjcf"] = str(Path(args.mjcf).expanduser().resolve())
    if options and plant != "mujoco":
        raise ConfigurationError("--mujoco and --mjcf apply to the MuJoCo plant: add --plant mujoco")
    if plant == "mujoco":
        import_mujoco()
    return plant, options


def add_motion_arguments(p: argparse.ArgumentParser) -> None:
    """The flags of the user's own motion (waypoints, Cartesian paths), see docs/tutorials/own-motion.md."""
    p.add_argument(
        "--waypoints",
        metavar="FILE.csv",
        default=None,
        help="joint waypoints (header: joint names, optional t): ruckig, stopping at each one",
    )
    p.add_argument(
        "--max-acc",
        type=parse_floats,
        default=None,
        help="waypoints: acceleration limit(s) [rad/s^2] (default: 2 x the URDF velocity limit)",
    )
    p.add_argument(
        "--max-jerk",
        type=parse_floats,
        default=None,
        help="waypoints: jerk limit(s) [rad/s^3] (default: 10 x the acceleration limit)",
    )
    p.add_argument(
        "--cartesian",
        metavar="FILE.csv",
        default=None,
        help="end-effector path t,x,y,z[,qw,qx,qy,qz] [s, m] in the world frame, solved by IK",
    )
    p.add_argument("--ee-frame", default=None, help="end-effector frame (default: guessed from the URDF)")
    p.add_argument(
        "--reference-model",
        action="store_true",
        help="pass a file motion through the paper's reference model (default: tracked as given)",
    )


def motion_from_args(args: argparse.Namespace) -> Any:
    """The scenario's reference from the flags: a name, a trajectory file or a motion object."""
    from .exceptions import ConfigurationError
    from .motion import CartesianPath, Waypoints

    waypoints = getattr(args, "waypoints", None)
    cartesian = getattr(args, "cartesian", None)
    if waypoints and cartesian:
        raise ConfigurationError("Give one of --waypoints and --cartesian, not both")
    if (waypoints or cartesian) and args.reference != "sinusoid":
        raise ConfigurationError("Give one of --reference, --waypoints and --cartesian")
    if not waypoints and (args.max_acc is not None or args.max_jerk is not None):
        raise ConfigurationError("--max-acc and --max-jerk apply to --waypoints only")
    if waypoints:
        return Waypoints.from_csv(waypoints, max_acc=args.max_acc, max_jerk=args.max_jerk)
    if cartesian:
        return CartesianPath.from_csv(cartesian, frame=args.ee_frame)
    return args.reference


def controller_options(args: argparse.Namespace) -> dict[str, Any]:
    """Controller keyword options from the parsed flags."""
    options: dict[str, Any] = {}
    if args.lam is not None:
        options["lam"] = args.lam[0] if len(args.lam) == 1 else np.array(args.lam)
    if args.eta is not None:
        options["eta"] = args.eta
    if args.hidden is not None:
        options["hidden"] = args.hidden
    if args.torque_map is not None:
        options["torque_map"] = args.torque_map
    return options


def gains_from_args(args: argparse.Namespace) -> tuple[str, dict[str, Any]] | None:
    """(controller, options) of the ``--gains`` file, or None without one."""
    if getattr(args, "gains", None) is None:
        return None
    from .controllers.gains import gains_to_options, read_gains

    controller, gains = read_gains(args.gains)
    return controller, gains_to_options(controller, gains)


def scenario_from_args(args: argparse.Namespace) -> Any:
    """A :class:`~smnn_pin.scenario.Scenario` from the parsed flags."""
    from .scenario import Scenario

    plant, mujoco = plant_from_args(args)
    controller = args.controller if getattr(args, "preset", None) is None else f"smnn:{args.preset}"
    options = controller_options(args)
    from_file = gains_from_args(args)
    if from_file is not None:
        controller = controller or from_file[0]
        if controller != from_file[0]:
            raise ConfigurationError(
                f'The gains file {args.gains} is for controller "{from_file[0]}", not "{controller}"'
            )
        options = {**from_file[1], **options}
    return Scenario(
        robot=args.robot,
        controller=controller or "ct",
        controller_options=options,
        reference=motion_from_args(args),
        case=args.case,
        horizon=args.horizon,
        ts=args.ts,
        substep=args.substep,
        seed=args.seed,
        payload_time=None if args.no_payload else 2.0,
        payload_mass=args.payload_mass,
        disturbance_time=None if args.no_disturbance else 6.0,
        amplitude=args.amplitude,
        torque_limit=args.torque_limit,
        locked_joints=tuple(args.lock),
        package_dirs=tuple(args.package_dir),
        reference_model=getattr(args, "reference_model", False),
        end_effector=getattr(args, "ee_frame", None),
        plant=plant,
        mujoco=mujoco,
        tip=getattr(args, "tip", None),
        base=getattr(args, "base", None),
    )


def format_summary(metrics: dict[str, Any]) -> str:
    """A short human summary of a run's metrics."""
    cfg = metrics["config"]
    lines = [
        f"robot {cfg['robot']}  controller {cfg['controller']['name']}  "
        f"Ts {cfg['ts']:g} s  h {cfg['substep']:g} s  wall {metrics['wall_time_s']:.2f} s"
        + ("  DIVERGED: " + str(metrics["divergence"]) if metrics["diverged"] else "")
    ]
    for ph in metrics["phases"]:
        rms = " ".join(f"{x:.3e}" for x in ph["rms_error"])
        mx = " ".join(f"{x:.3e}" for x in ph["max_abs_error"])
        lines.append(f"  [{ph['t0']:g}, {ph['t1']:g}]  rms e: {rms}   max |e|: {mx}")
        if ph.get("ee_rms_error") is not None:
            ee_rms, ee_max = ph["ee_rms_error"] * 1e3, ph["ee_max_error"] * 1e3
            lines.append(f"      end effector: rms {ee_rms:.4g} mm   max {ee_max:.4g} mm")
    lines.append("  rms torque: " + " ".join(f"{x:.3g}" for x in metrics["rms_torque"]))
    lines.append("  chattering: " + " ".join(f"{x:.3g}" for x in metrics["chattering"]))
    if "eps_final" in metrics:
        lines.append(f"  eps(end): {metrics['eps_final']:.4g}")
    return "\n".join(lines)


def cmd_run(args: argparse.Namespace) -> int:
    """``smnn-pin run``: one scenario, files to --out, a summary to stdout."""
    from .results import check_writable, save_result
    from .scenario import run

    scenario = scenario_from_args(args)
    out = Path(args.out)
    check_writable(out)  # before the run, not after it
    result = run(scenario)
    metrics = save_result(result, out)
    print(format_summary(metrics))
    print(f"wrote {out / 'metrics.json'} and {out / 'trajectory.npz'}")
    for hook in RUN_HOOKS:
        hook(args, result, out)
    return 1 if result.diverged else 0


#: Callables (args, result, out_dir) run after ``smnn-pin run`` (e.g. animation export).
RUN_HOOKS: list[Any] = []


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand."""
    parser = argparse.ArgumentParser(prog="smnn-pin", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("run", help="simulate one scenario and write metrics.json, trajectory.npz")
    add_scenario_arguments(p)
    p.add_argument("--out", default="out/run", help="output folder")
    p.add_argument(
        "--animate",
        choices=["none", "live", "html"],
        default="none",
        help="after the run: play it in meshcat on 127.0.0.1, or write OUT/animation.html",
    )
    p.add_argument(
        "--scenario",
        metavar="FILE.toml",
        default=None,
        help="take the run flags from a TOML file (keys: flag names); flags given here override it",
    )
    p.set_defaults(func=cmd_run, run_parser=p)
    for name in COMMAND_MODULES:
        importlib.import_module(name).add_cli(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``smnn-pin``."""
    from .studies.interrupts import as_interrupted, sigterm_raises

    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(argv)
    args.argv = argv  # the command line, e.g. for the resume hint of an interrupted sweep
    try:
        if getattr(args, "scenario", None):
            from .scenario_file import apply_scenario_file

            apply_scenario_file(args.run_parser, args.scenario)
            args = parser.parse_args(argv)
            args.argv = argv
        with sigterm_raises():
            return int(args.func(args))
    except SmnnPinError as err:
        print(f"smnn-pin: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as err:  # Ctrl-C or SIGTERM: one line, no traceback
        stop = as_interrupted(err)
        print(f"smnn-pin: {stop.message}", file=sys.stderr)
        return stop.exit_code


if __name__ == "__main__":
    # Run the package's module, not this __main__ copy, so hooks registered on
    # smnn_pin.cli.RUN_HOOKS by other modules are the ones cmd_run reads.
    from smnn_pin.cli import main as package_main

    sys.exit(package_main())
