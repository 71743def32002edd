"""Assembly: a scenario's rules first, then every object of the run in one pass (:func:`build`).

Two families of rules:

* The paper's (SPEC "Scenario") on ``two_link_wai2003``: 1 rad sinusoid or
  triangle of period 2 s on each joint; 1 kg added at the tip of link 2 at 2 s;
  TL = 5 sin(5 t) N m on each joint from 6 s; Case 2 adds F = 12 q' + 0.5 sgn(q').
* The generic one, for any other robot, with every rule scaled to the robot:

  - reference: per-joint command ``center + A shape(t)`` (period 2 s) around the
    home posture (SRDF reference posture, else neutral), with
    ``A_j = min(amplitude, 0.8 * distance from center to the nearer joint limit)``
    (amplitude default 0.5 rad or m; continuous joints take ``amplitude``);
  - payload: ``payload_fraction`` (default 0.1) of the robot's total mass (with a
    ``tip``: the mass its chain moves), a point mass at the end-effector frame, from 2 s;
  - gravity scale ``g_j``: max over the reference's path of |G_j(q)| on the
    nominal model, floored at 10 % of the largest joint's of its kind, revolute or
    prismatic (so joints that gravity never loads still get a disturbance and friction);
  - disturbance from 6 s: ``0.1 g_j sin(5 t)`` (the paper's 5 N m is about 10 %
    of its shoulder's gravity load);
  - Case 2 friction: viscous ``0.23 g_j`` N m s/rad and Coulomb ``0.01 g_j`` N m
    (the paper's 12 and 0.5 relative to its 53 N m shoulder gravity load).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .checks import AUTO_TORQUE_LIMIT as AUTO
from .checks import resolve_torque_limit
from .controllers import REGISTRY, make_controller, takes_option
from .controllers.base import Controller
from .motion import Waypoints
from .motion.demand import warn_torque_demand
from .motion.files import file_sha256
from .plants import Disturbance, Friction, PayloadEvent, Plant, PlantSpec
from .plants.error import check_armature, true_robot
from .plants.interface import Interface
from .plants.mujoco import MujocoPlant
from .plants.mujoco_model import mujoco_options
from .plants.spec import check_plant_step
from .references import Command, Reference, Sampled
from .robot import Payload, Robot, load_robot, locked_values, robot_record
from .scenario import PAPER_ROBOT, Scenario, default_locked_joints
from .sensors import Sensor, make_sensor

__all__ = [
    "Built",
    "build",
    "ee_logs",
    "gravity_scale",
    "recorded_scenario",
    "scenario_locked_joints",
    "true_plant",
]


#: ``logs(t, q) -> name -> (m, ...)`` of a window of samples (or None), and the logs' shapes of one sample.
EELogs = tuple[Callable[[np.ndarray, np.ndarray], dict[str, np.ndarray]] | None, dict[str, tuple[int, ...]]]


@dataclass
class Built:
    """A scenario turned into objects: the nominal robot, plant, reference, controller.

    Attributes:
        scenario: The scenario.
        robot: The nominal robot (the controller's model).
        plant: The Pinocchio plant (the true robot and its :attr:`plant_spec`).
        reference: The reference on the nominal robot.
        controller: The controller (one member).
        rules: What the scenario's rules made of it (family, gravity scale, torque limits).
        plant_spec: The true arm as data, which every plant realises.
        records: The run's records of the scenario (:func:`recorded_scenario`) and of the
            nominal model (:func:`~smnn_pin.robot.robot_record`) (for a run of its own).
        sensor: The scenario's measurement model, or None (exact).
        samples: The reference on the run's sample grid (:class:`~smnn_pin.references.Sampled`)
            (for a run of its own).
        ee_logs: For a Cartesian path, its end effector's logs (:func:`ee_logs`).
    """

    scenario: Scenario
    robot: Robot
    plant: Plant
    reference: Reference
    controller: Controller
    rules: dict[str, Any]
    plant_spec: PlantSpec
    records: dict[str, Any] = field(default_factory=dict)
    sensor: Sensor | None = None
    samples: Sampled | None = None
    ee_logs: EELogs = (None, {})


def scenario_locked_joints(scenario: Scenario) -> tuple[str, ...]:
    """The joints a scenario locks by name: its own, else (without a tip) the default gripper locks."""
    if scenario.locked_joints or scenario.tip is not None:
        return tuple(scenario.locked_joints)
    return default_locked_joints(scenario.robot)


#: Lever arm [m] of the stand-in gravity load of joints that gravity never loads (see gravity_scale).
STAND_IN_LEVER = 0.1
#: Largest floor of g_j per unit of the joint's own inertia M_jj(q_home) [1/s^2] (see gravity_scale).
FLOOR_PER_INERTIA = 1e5


def gravity_scale(
    path_gravity: np.ndarray, inertia: np.ndarray, prismatic: np.ndarray, g0: float
) -> np.ndarray:
    """g_j: max |G_j| along the reference's command path, floored at 10 % of the max of its kind.

    Args:
        path_gravity: |G(q)| of the nominal model at the points of the command path (P, nv).
        inertia: The diagonal M_jj(q_home) (nv,).
        prismatic: Which joints are prismatic (nv,) bool.
        g0: |gravity| [m/s^2] (9.81 when the model has none).

    The floor is taken among joints of one kind, revolute (N m) or prismatic (N): a torque
    floor made from a force would give a light wrist the load of a torso lift (tiago's
    306 N torso made every arm joint's floor 30 N m, ten times its own gravity load).
    When gravity loads no joint of a kind (a horizontal arm, a rotor about the vertical),
    the max is a stand-in: the load of the heaviest joint's inertia M_jj(q_home) if its mass sat
    :data:`STAND_IN_LEVER` from the axis (M_jj |g| / 0.1 m), not a fixed 1 N m that a 1e-7 kg m^2
    rotor could not take. The floor (not a joint's own gravity load) is at most
    :data:`FLOOR_PER_INERTIA` M_jj: a light last link under 10 % of a heavy shoulder's load
    would be spun at 1e5 rad/s^2 by the disturbance alone. The cap keeps the floor's Case 2
    friction 0.23 g_j / M_jj <= 2.3e4 1/s, inside RK4's stability at h = 0.1 ms, and leaves
    every zoo arm as it was (their largest g_j / M_jj is 2.3e4, UR10's wrist).
    """
    g = np.zeros(inertia.shape)
    for row in path_gravity:
        g = np.maximum(g, row)
    floor = np.zeros(inertia.shape)
    for kind in (prismatic, ~prismatic):
        if kind.any():
            top = g[kind].max()
            if not top > 0:
                top = inertia[kind].max() * g0 / STAND_IN_LEVER
            floor[kind] = 0.1 * top
    return np.maximum(g, np.minimum(floor, FLOOR_PER_INERTIA * inertia))


def build(
    scenario: Scenario, robot: Robot | None = None, *, check_step: bool = True, run: str | None = None
) -> Built:
    """Load the robot, then make the plant, reference and controller of a scenario, in one pass.

    The rules that need only the scenario come first (the controller's options), then the
    robot is loaded and asked once for what the rules need (home, limits, mass, M(q_home), G
    along the command path); every object is then made once from those values, the plant's
    parts first, then the checks of the scenario's limits, then the reference on the run's
    sample grid. Nothing here calls back into the scenario.

    Args:
        scenario: The scenario.
        robot: The scenario's robot already loaded (as :func:`load_robot` gives it for
            ``scenario.robot``, its locked joints and package folders); a copy is used.
            Sweeps pass it to load a robot once for many scenarios.
        check_step: Refuse a Case 2 friction too stiff for the scenario's RK4 step
            (:func:`~smnn_pin.plants.spec.check_plant_step`); off for callers that choose the step afterwards.
        run: For a run of its own (:class:`~smnn_pin.control_loop.ControlLoop`), its records
            and the reference on its sample grid (:attr:`Built.samples`): ``"memory"`` the whole
            trajectory, sampled once (the torque-demand check reads it too), ``"stream"`` its first
            sample (the run reads its segments as it goes). None: neither (a batch samples and
            records its members itself).
    """
    s = scenario
    paper = s.robot == PAPER_ROBOT
    motion = s.motion()
    options, takes_limit = controller_options(
        s.controller, s.controller_options, s.ts, s.seed, s.delay, s.torque_rate_limit
    )
    # a preloaded robot is the scenario's if its end effector, chain and lock values are (caches
    # key robots on the rest)
    preloaded = (
        robot is not None
        and s.end_effector in (None, robot.end_effector)
        and (robot.tip, robot.base) == (s.tip, s.base)
        and all(locked_values(robot).get(name) == float(v) for name, v in s.lock_values.items())
        and robot.balance_inertia == bool(s.balance_inertia)
    )
    if preloaded:
        nominal = robot.copy()  # type: ignore[union-attr]
    else:
        nominal = load_robot(
            s.robot,
            locked_joints=s.locked_joints if s.locked_joints or s.tip else default_locked_joints(s.robot),
            lock_values=s.lock_values,
            package_dirs=s.package_dirs,
            end_effector=s.end_effector,
            tip=s.tip,
            base=s.base,
            balance_inertia=bool(s.balance_inertia),
        )
    recorded = None if run is None else recorded_scenario(s, nominal)
    nv = nominal.nv
    mass = nominal.total_mass()
    payload_mass = (1.0 if paper else s.payload_fraction * mass) if s.payload_mass is None else s.payload_mass
    # the reference
    reference: Reference
    if motion is not None:
        wn = s.wn if s.reference_model else None
        given = s.torque_limit is not None and not (
            isinstance(s.torque_limit, str) and s.torque_limit == AUTO
        )
        if isinstance(motion, Waypoints) and given:  # re-timed under a limit given (the default only clips)
            limit = nominal.effort_limit if isinstance(s.torque_limit, str) else s.torque_limit
            limit = np.broadcast_to(np.asarray(limit, dtype=float), (nv,))
            payload = payload_mass if s.payload_time is not None else 0.0
            reference = motion.bind(nominal, wn=wn, torque_limit=limit, payload_mass=payload)
        else:
            reference = motion.bind(nominal, wn=wn)
    elif paper:
        amp = 1.0 if s.amplitude is None else s.amplitude
        reference = Reference(Command(s.reference, np.full(nv, amp), np.zeros(nv)), wn=s.wn)
    else:
        amp = 0.5 if s.amplitude is None else s.amplitude
        home, (lower, upper) = nominal.config_to_coords(nominal.q_home), nominal.coordinate_limits()
        center = np.where(np.isfinite(lower) & np.isfinite(upper), np.clip(home, lower, upper), home)
        room = np.minimum(center - lower, upper - center)  # the amplitude stays inside the limits
        amps = np.where(np.isfinite(room), np.minimum(amp, 0.8 * room), amp)
        reference = Reference(Command(s.reference, amps, center, period=2.0), wn=s.wn)
    ee = ee_logs(reference, nominal)
    # the true arm
    inertia = nominal.mass_matrix(nominal.q_home)
    rules: dict[str, Any] = {"family": "paper"}
    if not paper:
        path = reference.command(np.linspace(0.0, reference.command.period, 41))
        path_gravity = np.array([np.abs(nominal.gravity(nominal.coords_to_config(p))) for p in path])
        prismatic = np.array(["JointModelP" in kind for kind in nominal.joint_types])
        g0 = float(np.linalg.norm(nominal.model.gravity.linear)) or 9.81
        g = gravity_scale(path_gravity, np.diag(inertia), prismatic, g0)
        rules.update(family="generic", gravity_scale=g.tolist(), robot_mass=mass)
    # the paper's Case 2 friction F = 12 q' + 0.5 sgn(q') and TL = 5 sin(5 t); else the generic rule's
    viscous, coulomb, dist_amp = (12.0, 0.5, np.full(nv, 5.0)) if paper else (0.23 * g, 0.01 * g, 0.1 * g)
    viscous = np.broadcast_to(np.multiply(viscous, s.friction_scale), (nv,)).copy()
    coulomb = np.broadcast_to(np.multiply(coulomb, s.friction_scale), (nv,)).copy()
    # the true arm's parts (the plant's rules), then the checks of the scenario's limits
    rk4 = s.plant == "pinocchio" or mujoco_options(s.mujoco)["integrator"] == "rk4"
    if s.armature is not None:  # the rotor inertia the user states (after the rules: the URDF arm's)
        nominal.set_armature(check_armature(s.armature, nv, "armature"))
    arm, record = true_robot(nominal, s.plant_error, s.seed if s.plant_seed is None else s.plant_seed)
    if record:
        rules["plant_error"] = record
    if check_step and s.case == 2 and rk4:  # (MuJoCo's implicit integrators take stiff damping)
        true_inertia = arm.mass_matrix(arm.q_home)  # the arm the plant integrates (its rotor inertia)
        check_plant_step(true_inertia, viscous, s.substep, s.ts, nominal.joint_names, nominal.name)
    friction = Friction(viscous, coulomb)
    events = []
    if s.payload_time is not None and payload_mass > 0:
        events.append(PayloadEvent(s.payload_time, Payload(payload_mass, nominal.end_effector)))
    interface = Interface(s.delay, s.torque_rate_limit, nv=nv, hold_model=nominal)
    disturbance = None
    if s.disturbance_time is not None and s.disturbance_scale > 0:
        disturbance = Disturbance.create(nv, dist_amp * s.disturbance_scale, 5.0, s.disturbance_time)
    # the default torque limit: the URDF's where it has them, none on the paper's arm
    torque_limit, limit_rule = resolve_torque_limit(s.torque_limit, nominal.effort_limit, paper)
    # what the plant clips is what the controller knows, unless its options set their own limit
    if not takes_limit:
        source = "none (the controller takes no torque limit)"
    elif "torque_limit" in options:
        source = "controller options"
    elif torque_limit is None:
        source = "controller default"  # (the practical SMNN's: the nominal model's effort limits)
    else:
        options["torque_limit"], source = torque_limit, "scenario (the plant's)"
    spec = PlantSpec(
        friction if s.case == 2 else None,
        disturbance,
        tuple(events),
        torque_limit,
        s.substep,
        None if interface.ideal else interface,
    )
    plant = Plant.of(arm, spec)
    controller = make_controller(s.controller, nominal, **options)
    rules["torque_limits"] = {
        "plant": None if plant.torque_limit is None else plant.torque_limit.tolist(),
        "controller": controller.config().get("torque_limit"),
        "controller_source": source,
    }
    if limit_rule is not None:
        rules["torque_limit_default"] = limit_rule
    # the reference on the run's sample grid, and the torque it asks of the nominal arm
    grid = (s.horizon, s.ts, s.substep)
    sampled = None if run is None else Sampled(reference, *grid, keep=run == "memory")
    trajectory = None if sampled is None else sampled.trajectory  # (a stream's is not kept: sampled there)
    warn_torque_demand(nominal, reference, *grid, plant.torque_limit, trajectory)
    sensor = make_sensor(s.sensor, s.seed, robot=nominal) if s.sensor is not None else None
    records = {} if recorded is None else {"scenario": recorded, "model": robot_record(nominal)}
    return Built(s, nominal, plant, reference, controller, rules, spec, records, sensor, sampled, ee)


def controller_options(
    name: str,
    given: dict[str, Any],
    ts: float,
    seed: int,
    delay: int = 0,
    torque_rate_limit: Any = None,
) -> tuple[dict[str, Any], bool]:
    """A controller's options with what the scenario gives it; whether it takes a torque limit.

    A controller that takes ``ts`` (the practical preset's rule) gets the scenario's controller
    period unless its options give one; one that takes a seed (``uses_seed = True``) the
    scenario's, and one that takes them the loop's delay and torque rate limit. Its torque
    limit is the scenario's unless its options give one (:func:`build`).
    """
    options = dict(given)
    factory = REGISTRY.get(name)
    if getattr(factory, "uses_seed", False):
        options.setdefault("seed", seed)
    if factory is None or not takes_option(factory, "torque_limit"):
        return options, False
    if takes_option(factory, "ts"):
        options.setdefault("ts", ts)  # a rule that designs for the period it runs at
    if delay and takes_option(factory, "delay"):
        options.setdefault("delay", delay)  # ... and for the loop's delay and rate limit
    if torque_rate_limit is not None and takes_option(factory, "torque_rate_limit"):
        options.setdefault("torque_rate_limit", torque_rate_limit)
    return options, True


def true_plant(built: Built) -> Any:
    """The plant a scenario runs on: the built Pinocchio plant, or a new MuJoCo plant realising its spec."""
    if built.scenario.plant == "mujoco":
        return MujocoPlant(built.plant.robot, built.plant_spec, built.scenario.mujoco)
    return built.plant


def recorded_scenario(scenario: Scenario, robot: Robot) -> dict[str, Any]:
    """The scenario's dict with its effective locked joints and their values filled in."""
    values = {k: v for k, v in locked_values(robot).items() if not isinstance(v, list)}
    changes: dict[str, Any] = {"locked_joints": tuple(robot.locked_joints), "lock_values": values}
    if Path(str(scenario.robot)).is_file():  # a URDF path: absolute, so a rerun from elsewhere finds it
        changes["robot"] = str(Path(scenario.robot).resolve())
    changes["package_dirs"] = tuple(str(Path(p).resolve()) for p in scenario.package_dirs)
    mjcf = (scenario.mujoco or {}).get("mjcf")
    if mjcf and Path(mjcf).is_file():  # an MJCF: absolute, with its sha256 (a rerun checks it)
        path = str(Path(mjcf).resolve())
        changes["mujoco"] = {**scenario.mujoco, "mjcf": path, "mjcf_sha256": file_sha256(path)}
    d: dict[str, Any] = replace(scenario, **changes).to_dict()
    return d


def ee_logs(reference: Reference, robot: Robot) -> EELogs:
    """For a Cartesian path: ``logs(t, q)`` of the end effector's path, and their shapes.

    The logs are ``ee_position`` (forward kinematics of q) and ``ee_target`` [m]; for any
    other motion: (None, {}).
    """
    target = getattr(reference, "ee_target", None)
    if target is None:
        return None, {}
    frame = getattr(reference, "ee_frame", None) or robot.end_effector

    def logs(t: np.ndarray, qs: np.ndarray) -> dict[str, np.ndarray]:
        pos = np.full((t.size, 3), np.nan)
        for k, q in enumerate(qs):
            if np.all(np.isfinite(q)):
                pos[k] = robot.frame_position(q, frame)
        return {"ee_position": pos, "ee_target": np.asarray(target(t), dtype=float)}

    return logs, {"ee_position": (3,), "ee_target": (3,)}
