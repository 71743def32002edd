"""The zoo's runs as jobs: :class:`ZooJob`, its scenario, which jobs, :func:`run_job` (one, in a worker).

:func:`run_job` is sent to spawned worker processes, which import it by this
module's path (``smnn_pin.studies.zoo.jobs``); each process caches its robots.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import lru_cache
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from ...assembly import build
from ...batch import simulate_batch
from ...control_loop import run
from ...controllers.gains import gains_to_options
from ...metrics import compute_metrics
from ...plots import save_tracking_figure
from ...results import save_result
from ...scenario import Scenario
from .rows import table_row
from .spec import (
    CONTROLLERS,
    FINE_SUBSTEP,
    PRACTICAL_LAM,
    ZOO,
    ZOO_TS,
    ZooController,
    ZooRobot,
    nominal_robot,
    plant_substep,
    rule_options,
    zoo_controller,
)


@lru_cache(maxsize=None)
def robot_facts(entry: ZooRobot, case: int) -> tuple[float, tuple[float, ...], int, str]:
    """(plant step, effort limits, nv, payload description) of a robot and case (cached per process)."""
    sc = Scenario(
        robot=entry.name, case=case, locked_joints=entry.locked_joints, tip=entry.tip, base=entry.base
    )
    built = build(sc, check_step=False)  # the step is chosen here
    friction = built.plant.friction
    h = plant_substep(built.robot, None if friction is None else friction.viscous)
    loads = [ev.payload for ev in built.plant.payload_events if ev.payload is not None]
    payload = f"{loads[0].mass:.3g} kg at {loads[0].frame}" if loads else "none"
    return h, tuple(float(x) for x in built.robot.effort_limit), built.robot.nv, payload


@dataclass(frozen=True)
class ZooJob:
    """One run of the zoo (plain data, sent to a worker).

    Attributes:
        robot: Zoo entry.
        controller: Controller column.
        case: 1 or 2.
        horizon: Final time [s].
        seed: Seed of the run.
        kind: ``zoo`` (a table row) or ``check`` (the plant-step check).
        substep: RK4 step [s]; None: :func:`plant_substep`.
        exact_model: No payload, no disturbance (the step check's exact-model runs).
        save: Write ``metrics.json`` and ``trajectory.npz``.
        figure: Write the robot's tracking figure.
        plant: ``pinocchio`` or ``mujoco`` (MuJoCo's defaults, implicitfast at h = Ts = 1 ms,
            with the URDF's joint damping and friction; see :mod:`smnn_pin.plants.mujoco`).
        torque_limit: The scenario's torque limit (None, ``"urdf"``: the URDF's effort limits, or ``"auto"``).
        mujoco: MuJoCo options other than the defaults, as (key, value) pairs.
    """

    robot: ZooRobot
    controller: ZooController
    case: int
    horizon: float
    seed: int = 0
    kind: str = "zoo"
    substep: float | None = None
    exact_model: bool = False
    save: bool = True
    figure: bool = False
    plant: str = "pinocchio"
    torque_limit: str | None = None
    mujoco: tuple[tuple[str, str], ...] = ()

    @property
    def label(self) -> str:
        """Short description, for the progress bar."""
        on = "" if self.plant == "pinocchio" else f" on {self.plant}"
        return f"{self.robot.key} case {self.case} {self.controller.key}{on}"

    @property
    def folder(self) -> str:
        """Run folder relative to the output folder."""
        on = "" if self.plant == "pinocchio" else f"@{self.plant}"
        on += "".join(f"-{key}={value}" for key, value in self.mujoco)
        return f"runs/{self.robot.key}/case{self.case}/{self.controller.key}{on}"


def practical_lam(job: ZooJob, substep: float) -> float:
    """The lam of the practical SMNN on the job's robot, case, plant and torque limit (its rule's)."""
    practical = replace(job, controller=zoo_controller("practical"))
    lam = np.asarray(build(job_scenario(practical, substep), check_step=False).controller.config()["lam"])
    return float(lam.max())


def job_scenario(job: ZooJob, substep: float) -> Scenario:
    """The scenario of a job (generic or paper rules by robot; see :mod:`smnn_pin.scenario`).

    The CT column at the practical SMNN's lam (:data:`~.spec.PRACTICAL_LAM`) gets the lam the
    practical SMNN's rule gives on the same job (:func:`practical_lam`).
    """
    options: dict[str, Any] = {}
    if job.controller.gains == "rule":
        options = rule_options(nominal_robot(job.robot))
    if job.controller.gains == PRACTICAL_LAM:
        options = {"lam": practical_lam(job, substep)}
    if job.controller.tuned:  # a gains.toml's gains, on top of the column's own options
        tuned = gains_to_options(job.controller.controller, dict(job.controller.tuned), options)
        options = {**options, **tuned}
    return Scenario(
        robot=job.robot.name,
        controller=job.controller.controller,
        controller_options=options,
        case=job.case,
        horizon=job.horizon,
        ts=ZOO_TS,
        substep=substep,
        seed=job.seed,
        payload_time=None if job.exact_model else 2.0,
        disturbance_time=None if job.exact_model else 6.0,
        locked_joints=job.robot.locked_joints,
        plant=job.plant,
        torque_limit=job.torque_limit,
        tip=job.robot.tip,
        base=job.robot.base,
        mujoco=dict(job.mujoco),
    )


def run_job(job: ZooJob, out: str | None) -> dict[str, Any]:
    """Run one job (in a worker process); save its files and figure; return its row.

    Args:
        job: The job.
        out: Output folder (None: save nothing).

    Returns:
        The row: the job's description, the plant step, :func:`table_row`'s numbers
        and (when saved) the run folder.
    """
    h, effort, nv, payload = robot_facts(job.robot, job.case)
    substep = job.substep if job.substep is not None else h
    if job.plant == "mujoco" and job.substep is None:
        substep = ZOO_TS  # MuJoCo's own step at 1 ms (its implicit damping takes the stiff wrists)
    scenario = job_scenario(job, substep)
    robustness: float | None = None
    if job.plant == "pinocchio" and job.kind == "zoo" and not job.exact_model:
        # the run and its twin (payload mass x (1 + 1e-9)) in one batch: smnn_pin.batch.robustness
        member = simulate_batch([scenario], record="full", robustness=True, threads=1)[0]
        assert member.result is not None  # record="full"
        result, robustness = member.result, member.robustness
    else:
        result = run(scenario)
    row: dict[str, Any] = {
        "robot": job.robot.key,
        "nv": nv,
        "case": job.case,
        "controller": job.controller.key,
        "label": job.controller.label,
        "registry_name": job.controller.controller,
        "gains": job.controller.gains_label
        if job.controller.gains != PRACTICAL_LAM
        else f"lam = {scenario.controller_options['lam']:.3g} (the practical SMNN's)",
        "kind": job.kind,
        "exact_model": job.exact_model,
        "substep": substep,
        "seed": job.seed,
        "payload": "none" if job.exact_model else payload,
        "plant": job.plant,
        "torque_limit": job.torque_limit,
        "mujoco": dict(job.mujoco),
    }
    if job.controller.gains == PRACTICAL_LAM:
        row["lam"] = float(scenario.controller_options["lam"])
    if job.controller.source is not None:
        row["gains_file"] = job.controller.source
        row["controller_options"] = scenario.controller_options
    if out is not None and job.save:
        folder = Path(out) / job.folder
        metrics = save_result(result, folder)
        row["run"] = job.folder
    else:
        metrics = compute_metrics(result)
    row.update(table_row(metrics, effort))
    row["robustness"] = robustness
    if out is not None and job.figure:
        row["figure"] = _save_figure(result, job, Path(out))
    return row


def _save_figure(result: Any, job: ZooJob, out: Path) -> str:
    robot = nominal_robot(job.robot)
    units = ["m" if kind.replace("JointModel", "").startswith("P") else "rad" for kind in robot.joint_types]
    rel = f"figures/{job.robot.key}.png"
    title = f"Robot zoo, {job.controller.label} ({job.controller.gains_label} gains)"
    save_tracking_figure(result, out / rel, joint_names=robot.joint_names, units=units, title=title)
    return rel


def zoo_jobs(
    robots: Iterable[ZooRobot] = ZOO,
    controllers: Iterable[ZooController] = CONTROLLERS,
    cases: Iterable[int] = (1, 2),
    horizon: float = 10.0,
    seed: int = 0,
    figures: bool = True,
    figure_controller: str = "smnn-rule",
    plants: Iterable[str] = ("pinocchio",),
    torque_limit: str | None = None,
) -> list[ZooJob]:
    """Every (robot, case, controller, plant) run; figures for ``figure_controller`` in the first case."""
    robots, controllers, cases, plants = list(robots), list(controllers), list(cases), list(plants)
    keys = [c.key for c in controllers]
    fig_key = figure_controller if figure_controller in keys else keys[-1]
    jobs = []
    for robot in robots:
        for case in cases:
            for ctrl in controllers:
                for plant in plants:
                    fig = figures and ctrl.key == fig_key and case == cases[0] and plant == plants[0]
                    job = ZooJob(robot, ctrl, case, horizon, seed, figure=fig, plant=plant)
                    jobs.append(replace(job, torque_limit=torque_limit))
    return jobs


def check_jobs(robots: Iterable[ZooRobot] = ZOO, horizon: float = 10.0) -> list[ZooJob]:
    """The plant-step check: CT with the exact model (Case 1) and CT on Case 2, at the zoo's h and 0.1 ms."""
    ct = zoo_controller("ct")
    jobs = []
    for robot in robots:
        for substep in (None, FINE_SUBSTEP):
            jobs.append(
                ZooJob(robot, ct, 1, horizon, kind="check", substep=substep, exact_model=True, save=False)
            )
            jobs.append(ZooJob(robot, ct, 2, horizon, kind="check", substep=substep, save=False))
    return jobs
