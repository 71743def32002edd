"""The flags shared by the run-like subcommands and what they build.

The scenario flags (:func:`add_scenario_arguments`, with the plant's and the motion's),
their ``argparse`` types (:func:`parse_floats`, :func:`parse_torque_limit`), the
:class:`~smnn_pin.scenario.Scenario` they describe (:func:`scenario_from_args`), and
``smnn-pin run --scenario FILE.toml``: the run flags from a TOML file.

Keys of a scenario file are the flag names (``torque-limit`` or ``torque_limit``), values of
the flag's type: ``robot = "ur5"``, ``horizon = 3.0``, ``lock = ["j1"]``, ``lam = [12, 12]`` or
``lam = 12``, ``no-payload = true``. The file's values become the parser's defaults, so flags
given on the command line override them. Relative file paths in the file (``waypoints``,
``cartesian``, a ``reference`` file, a ``robot`` URDF, ``package-dir``) are relative to the
TOML file's folder.
"""

from __future__ import annotations

import argparse
import sys
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from ..controllers import REGISTRY
from ..controllers.gains import gains_to_options, read_gains
from ..exceptions import ConfigurationError
from ..motion import CartesianPath, Waypoints
from ..plants.mujoco import import_mujoco, parse_mujoco_pairs
from ..scenario import Scenario
from .interface import add_interface_arguments, interface_from_args


def parse_floats(text: str) -> list[float]:
    """'1,2,3' -> [1.0, 2.0, 3.0] (argparse type)."""
    try:
        return [float(x) for x in text.split(",") if x.strip()]
    except ValueError as err:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from err


def parse_torque_limit(text: str) -> str | float | list[float] | None:
    """'urdf', 'auto', 'none', '50' or '50,30' -> 'urdf', 'auto', None, 50.0 or [50.0, 30.0] (argparse)."""
    if text in ("urdf", "auto"):
        return text
    if text == "none":
        return None
    try:
        vals = parse_floats(text)
    except argparse.ArgumentTypeError as err:
        raise argparse.ArgumentTypeError(
            f'expected "urdf" or comma-separated numbers, got {text!r} ("none": no limit, "auto": default)'
        ) from err
    if not vals:
        raise argparse.ArgumentTypeError(
            f'expected "urdf" or comma-separated numbers, got {text!r} ("none": no limit, "auto": default)'
        )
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
        help=f"controller name: {', '.join(REGISTRY)} (default: the --gains file's, else ct)",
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
    p.add_argument("--seed", type=int, default=0, help="seed of the NN initialisation and the sensor noise")
    p.add_argument(
        "--lam",
        type=parse_floats,
        default=None,
        help="lam [1/s], scalar or per joint (default: the controller's, 12 or its rule's)",
    )
    p.add_argument(
        "--eta",
        type=parse_floats,
        default=None,
        help="SMNN learning rates eta1..eta5 (default: the controller's; the paper's 45,45,5,5,48)",
    )
    p.add_argument("--hidden", type=int, default=None, help="SMNN hidden neurons (default: the paper's 20)")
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
        help="reference amplitude [rad] (default: 1 on the paper's arm; 0.5 elsewhere, capped by limits)",
    )
    p.add_argument(
        "--payload-mass",
        type=float,
        default=None,
        help="payload at 2 s [kg] (default: 1 on the paper's arm, 10 %% of the arm's mass elsewhere)",
    )
    p.add_argument("--no-payload", action="store_true", help="no payload change")
    p.add_argument("--no-disturbance", action="store_true", help="no disturbance torque")
    p.add_argument(
        "--torque-limit",
        type=parse_torque_limit,
        default="auto",
        help='plant torque limit: "urdf" (the URDF\'s effort limits), number(s) [N m], or "none" (no '
        "limit) (default: auto, the URDF's limits where it has them, none on the paper's arm)",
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
    p.add_argument(
        "--balance-inertia",
        action="store_true",
        help="give each link whose principal moments break the triangle inequality I1 + I2 >= I3 the "
        "smallest change that makes it valid (in the nominal model and both plants; listed on stderr and "
        "in the record); without it such a URDF is refused",
    )
    add_plant_arguments(p)
    add_interface_arguments(p)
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
    # Imported here to keep `smnn-pin --help` fast: motion/ is 12 ms of modules no parser needs.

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
    controller, gains = read_gains(args.gains)
    return controller, gains_to_options(controller, gains)


def scenario_from_args(args: argparse.Namespace) -> Scenario:
    """A :class:`~smnn_pin.scenario.Scenario` from the parsed flags."""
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
    real = interface_from_args(args)  # (ts, delay, rate limit, armature, plant error)
    return Scenario(
        robot=args.robot,
        controller=controller or "ct",
        controller_options=options,
        reference=motion_from_args(args),
        case=args.case,
        horizon=args.horizon,
        ts=real.pop("ts"),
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
        balance_inertia=bool(getattr(args, "balance_inertia", False)),
        **real,
        record_every=getattr(args, "record_every", 1),
    )


#: Keys whose relative paths are taken from the TOML file's folder (robot: only ``*.urdf``,
#: reference: only ``*.csv``/``*.npz``).
_PATH_KEYS = {"waypoints", "cartesian", "package_dir", "robot", "reference"}

#: Flags a scenario file cannot set (they name the file itself, or are not run settings).
_NOT_IN_FILE = {"help", "scenario", "func", "run_parser"}


def read_scenario_file(parser: argparse.ArgumentParser, path: str | Path) -> dict[str, Any]:
    """The file's values by flag destination, checked and converted to what the flags give.

    Raises:
        ConfigurationError: Missing file, TOML syntax, an unknown key (lists the valid
            ones), a value of the wrong type or not among the flag's choices.
    """
    p = Path(path)
    if not p.is_file():
        raise ConfigurationError(f"{p}: scenario file does not exist")
    try:
        data = tomllib.loads(p.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        raise ConfigurationError(f"{p}: not a TOML file ({err})") from None
    actions = {a.dest: a for a in parser._actions if a.dest not in _NOT_IN_FILE}
    out: dict[str, Any] = {}
    for key, value in data.items():
        dest = key.replace("-", "_")
        if dest not in actions:
            valid = ", ".join(sorted(d.replace("_", "-") for d in actions))
            raise ConfigurationError(f"{p}: unknown key {key!r}; valid keys: {valid}")
        out[dest] = _relative_to(p.parent, dest, _convert(p, key, actions[dest], value))
    return out


def _relative_to(folder: Path, dest: str, value: Any) -> Any:
    """A relative path-valued setting, as a path from the TOML file's folder."""
    if dest not in _PATH_KEYS:
        return value
    if isinstance(value, list):
        return [_relative_to(folder, dest, v) for v in value]
    if not isinstance(value, str):
        return value
    if dest == "robot" and not value.endswith(".urdf"):
        return value
    if dest == "reference" and not value.lower().endswith((".csv", ".npz")):
        return value
    path = Path(value).expanduser()
    return value if path.is_absolute() else str(folder / path)


def _convert(path: Path, key: str, action: argparse.Action, value: Any) -> Any:
    def bad(expected: str) -> ConfigurationError:
        return ConfigurationError(f"{path}: {key} = {value!r}: expected {expected}")

    if isinstance(action, (argparse._StoreTrueAction, argparse._StoreFalseAction)):
        if not isinstance(value, bool):
            raise bad("true or false")
        return value
    if isinstance(action, argparse._AppendAction):
        if isinstance(value, str):
            value = [value]
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise bad("a list of names")
        return list(value)
    kind = action.type
    converted: Any
    if isinstance(value, str):
        converted = value
        if callable(kind):
            try:
                converted = kind(value)
            except (argparse.ArgumentTypeError, ValueError) as err:
                raise bad(str(err) or getattr(kind, "__name__", "a value")) from None
    elif isinstance(value, bool):
        raise bad("a value of the flag's type")
    elif isinstance(value, (int, float)):
        if kind is int:
            if not isinstance(value, int):
                raise bad("an integer")
            converted = value
        elif getattr(kind, "__name__", "") == "parse_floats":
            converted = [float(value)]
        else:
            converted = float(value)
    elif isinstance(value, list) and all(
        isinstance(v, (int, float)) and not isinstance(v, bool) for v in value
    ):
        converted = [float(v) for v in value]
    else:
        raise bad("a number, a string or a list of numbers")
    if action.choices is not None and converted not in action.choices:
        raise bad(f"one of {list(action.choices)}")
    return converted


def apply_scenario_file(parser: argparse.ArgumentParser, path: str | Path) -> None:
    """Make the file's values the parser's defaults (command-line flags then override)."""
    parser.set_defaults(**read_scenario_file(parser, path))


#: ``--threads``' help, as the local executor chooses (``LocalExecutor``) and a Dask worker runs.
THREADS_HELP = (
    "threads per batch (default: 1 per worker process when there are several, the cores with "
    "--workers 1; 1 on a Dask worker)"
)


def add_scheduler_arguments(p: argparse.ArgumentParser) -> None:
    """``--scheduler ADDRESS`` (a Dask cluster) and ``--dask``, its older name, which warns."""
    p.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="Dask scheduler address tcp://HOST:PORT (default: none, local worker processes)",
    )
    p.add_argument(
        "--dask",
        dest="dask_alias",
        default=None,
        metavar="ADDRESS",
        help="the older name of --scheduler (warns; default: none)",
    )


def scheduler_from_args(args: argparse.Namespace) -> str | None:
    """The Dask scheduler address of ``--scheduler`` (or of ``--dask``, with a one-line warning)."""
    if getattr(args, "dask_alias", None) is not None:
        print(
            "smnn-pin: warning: --dask is the older name of --scheduler; use --scheduler ADDRESS",
            file=sys.stderr,
        )
        if args.scheduler is None:
            return str(args.dask_alias)
    scheduler = args.scheduler
    return None if scheduler is None else str(scheduler)
