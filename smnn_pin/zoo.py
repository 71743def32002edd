"""Robot zoo: the same controllers on example-robot-data arms and the paper's arm (issue 6).

For each robot of :data:`ZOO` and each case, the scenario of
:mod:`smnn_pin.scenario` (generic rules on every arm but the paper's, which
keeps the paper's scenario) is run with each controller of
:data:`CONTROLLERS`: computed torque, the SMNN and the NN alone with the
paper's gains, and the same two with the zoo's scaling rule
(:func:`rule_options`, :mod:`smnn_pin.controllers.weighted`). Runs go to
parallel worker processes; the results are a table (``zoo.md``, ``zoo.json``),
every run's ``metrics.json`` + ``trajectory.npz`` and one tracking figure per
robot.

Table numbers (:func:`table_row`), per run:

* RMS error per phase: the RMS over all joints and samples of the phase,
  sqrt(mean_j rms_j^2), in [rad] ([m] for prismatic joints);
* max |e|: over all joints and the whole run;
* RMS torque / limit, peak torque / limit, chattering / limit: the worst joint
  of rms_j / effort_j, peak_j / effort_j and chattering_j / effort_j (effort
  from the URDF; chattering is the mean |tau_k - tau_k-1| per sample);
* versus CT: ct_rms / rms in each phase after the payload change (> 1: better
  than CT); a run "beats CT" when it is better in every such phase.

Plant step (:func:`plant_substep`): h = Ts / n with n the smallest integer that
keeps h * lambda_max(Mbar(q_home)^-1 B) <= 0.5, B the Case 2 viscous friction
(Case 1: h = Ts = 1 ms). Light wrists with the scaled friction are stiff: UR10
needs h = 1/3 ms, at 1 ms RK4 blows up whatever the controller.
"""

from __future__ import annotations

import argparse
import math
import multiprocessing
import time
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np

from .controllers.weighted import WEIGHTED_NN, WEIGHTED_SMNN, inertia_weights
from .exceptions import ConfigurationError
from .metrics import compute_metrics
from .results import save_result, write_json
from .robot import Robot, load_robot
from .scenario import PAPER_ROBOT, Scenario, build, run

#: Controller period of every zoo run [s].
ZOO_TS = 1e-3
#: Plant step of the reference runs of the step check [s] (the project's default).
FINE_SUBSTEP = 1e-4
#: Largest h * lambda_max(M^-1 B) the plant step rule allows.
STIFFNESS_MARGIN = 0.5


@dataclass(frozen=True)
class ZooRobot:
    """One robot of the zoo.

    Attributes:
        name: ``load_robot`` name.
        locked_joints: Joints locked out (grippers), so the robot is just its arm.
        note: Shown in the table.
    """

    name: str
    locked_joints: tuple[str, ...] = ()
    note: str = ""


#: The zoo: example-robot-data arms (grippers locked) and the paper's arm.
ZOO: tuple[ZooRobot, ...] = (
    ZooRobot("ur5"),
    ZooRobot("ur10"),
    ZooRobot("panda", ("panda_finger_joint1", "panda_finger_joint2"), "fingers locked"),
    ZooRobot("z1", ("jointGripper",), "gripper locked"),
    ZooRobot("xarm7"),
    ZooRobot("so101", ("gripper",), "gripper locked"),
    ZooRobot("kinova"),
    ZooRobot(PAPER_ROBOT, note="paper's arm and scenario"),
)


@dataclass(frozen=True)
class ZooController:
    """One controller column of the zoo.

    Attributes:
        key: Row label and folder name, e.g. ``smnn-rule``.
        controller: Registry name.
        gains: ``paper``, ``rule`` or a short description.
    """

    key: str
    controller: str
    gains: str


#: Computed torque; the SMNN and the NN alone with the paper's gains; both with the rule.
CONTROLLERS: tuple[ZooController, ...] = (
    ZooController("ct", "ct", "lam = 12"),
    ZooController("smnn", "smnn", "paper"),
    ZooController("nn", "nn", "paper"),
    ZooController("smnn-rule", WEIGHTED_SMNN, "rule"),
    ZooController("nn-rule", WEIGHTED_NN, "rule"),
)


def zoo_robot(name: str) -> ZooRobot:
    """The zoo entry of a robot name; other names get an entry with nothing locked."""
    for entry in ZOO:
        if entry.name == name:
            return entry
    return ZooRobot(name)


def zoo_controller(key: str) -> ZooController:
    """A controller column by key.

    Raises:
        ConfigurationError: Unknown key (lists the valid ones).
    """
    for ctrl in CONTROLLERS:
        if ctrl.key == key:
            return ctrl
    raise ConfigurationError(f'Unknown zoo controller "{key}"; valid: {[c.key for c in CONTROLLERS]}')


def rule_options(robot: Robot) -> dict[str, Any]:
    """The zoo's scaling rule as controller options of ``smnn:weighted`` / ``nn:weighted``.

    Inertia-weighted sliding coordinates (see :mod:`smnn_pin.controllers.weighted`):
    weights D_j = Mbar_jj(q_home) / max_k Mbar_kk(q_home); everything else
    (lam = 12, eta = 45, 45, 5, 5, 48, 20 neurons, tau = Mbar U) is the paper's.

    Args:
        robot: The nominal robot.

    Returns:
        ``{"weights": [D_1, ..., D_n]}``.
    """
    return {"weights": inertia_weights(robot).tolist()}


def plant_substep(robot: Robot, viscous: np.ndarray | None, ts: float = ZOO_TS) -> float:
    """The zoo's RK4 step: Ts / n, n the least integer with h lambda_max(Mbar(q_home)^-1 B) <= 0.5.

    Args:
        robot: Nominal robot.
        viscous: Viscous friction b (nv,) [N m s/rad], or None (no friction: h = Ts).
        ts: Controller period [s].

    Returns:
        h [s], an integer divisor of ``ts``.
    """
    if viscous is None or not np.any(viscous > 0):
        return ts
    m = robot.mass_matrix(robot.q_home)
    lam = float(np.max(np.linalg.eigvals(np.linalg.solve(m, np.diag(viscous))).real))
    n = max(1, math.ceil(ts * lam / STIFFNESS_MARGIN))
    return ts / n


@lru_cache(maxsize=None)
def _robot_facts(name: str, locked: tuple[str, ...], case: int) -> tuple[float, tuple[float, ...], int, str]:
    """(plant step, effort limits, nv, payload description) of a robot and case (cached per process)."""
    built = build(Scenario(robot=name, case=case, locked_joints=locked))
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

    @property
    def label(self) -> str:
        """Short description, for the progress bar."""
        return f"{self.robot.name} case {self.case} {self.controller.key}"

    @property
    def folder(self) -> str:
        """Run folder relative to the output folder."""
        return f"runs/{self.robot.name}/case{self.case}/{self.controller.key}"


def job_scenario(job: ZooJob, substep: float) -> Scenario:
    """The scenario of a job (generic or paper rules by robot; see :mod:`smnn_pin.scenario`)."""
    options: dict[str, Any] = {}
    if job.controller.gains == "rule":
        options = rule_options(_nominal(job.robot.name, job.robot.locked_joints))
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
    )


@lru_cache(maxsize=None)
def _nominal(name: str, locked: tuple[str, ...]) -> Robot:
    return load_robot(name, locked_joints=locked)


def pooled(values: Sequence[float | None]) -> float | None:
    """RMS over joints of per-joint RMS values, sqrt(mean_j x_j^2); None if any is missing."""
    arr = np.array([np.nan if v is None else v for v in values], dtype=float)
    if arr.size == 0 or not np.all(np.isfinite(arr)):
        return None
    return float(np.sqrt(np.mean(arr**2)))


def _worst_ratio(values: Sequence[float], limit: np.ndarray) -> float | None:
    arr = np.asarray(values, dtype=float)
    if arr.size == 0 or not np.all(np.isfinite(arr)):
        return None
    return float(np.max(arr / limit))


def table_row(metrics: dict[str, Any], effort_limit: Sequence[float]) -> dict[str, Any]:
    """The numbers of a run's table row, from its metrics (:func:`~smnn_pin.metrics.compute_metrics`).

    Args:
        metrics: The run's metrics.
        effort_limit: The robot's effort limits (nv,) [N m] or [N].

    Returns:
        ``phases`` ([t0, t1] each), ``rms_error`` (pooled per phase), ``max_abs_error``,
        ``rms_torque_ratio``, ``peak_torque_ratio``, ``chattering_ratio``, ``eps_final``,
        ``diverged``, ``t_end``, ``wall_time_s``.
    """
    limit = np.asarray(effort_limit, dtype=float)
    phases = metrics["phases"]
    maxima = [x for p in phases for x in p["max_abs_error"] if x is not None and np.isfinite(x)]
    return {
        "phases": [[p["t0"], p["t1"]] for p in phases],
        "rms_error": [pooled(p["rms_error"]) for p in phases],
        "max_abs_error": float(max(maxima)) if maxima else None,
        "rms_torque_ratio": _worst_ratio(metrics["rms_torque"], limit),
        "peak_torque_ratio": _worst_ratio(metrics["peak_torque"], limit),
        "chattering_ratio": _worst_ratio(metrics["chattering"], limit),
        "eps_final": metrics.get("eps_final"),
        "diverged": bool(metrics["diverged"]),
        "t_end": metrics["t_end"],
        "wall_time_s": metrics["wall_time_s"],
    }


def run_job(job: ZooJob, out: str | None) -> dict[str, Any]:
    """Run one job (in a worker process); save its files and figure; return its row.

    Args:
        job: The job.
        out: Output folder (None: save nothing).

    Returns:
        The row: the job's description, the plant step, :func:`table_row`'s numbers
        and (when saved) the run folder.
    """
    locked = job.robot.locked_joints
    h, effort, nv, payload = _robot_facts(job.robot.name, locked, job.case)
    substep = job.substep if job.substep is not None else h
    scenario = job_scenario(job, substep)
    result = run(scenario)
    row: dict[str, Any] = {
        "robot": job.robot.name,
        "nv": nv,
        "case": job.case,
        "controller": job.controller.key,
        "registry_name": job.controller.controller,
        "gains": job.controller.gains,
        "kind": job.kind,
        "exact_model": job.exact_model,
        "substep": substep,
        "seed": job.seed,
        "payload": "none" if job.exact_model else payload,
    }
    if out is not None and job.save:
        folder = Path(out) / job.folder
        metrics = save_result(result, folder)
        row["run"] = job.folder
    else:
        metrics = compute_metrics(result)
    row.update(table_row(metrics, effort))
    if out is not None and job.figure:
        row["figure"] = _save_figure(result, job, Path(out))
    return row


def _save_figure(result: Any, job: ZooJob, out: Path) -> str:
    robot = _nominal(job.robot.name, job.robot.locked_joints)
    from .plots import save_tracking_figure

    units = ["m" if kind.replace("JointModel", "").startswith("P") else "rad" for kind in robot.joint_types]
    rel = f"figures/{job.robot.name}.png"
    title = f"Robot zoo, {job.controller.key} ({job.controller.gains} gains)"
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
) -> list[ZooJob]:
    """Every (robot, case, controller) run; figures for ``figure_controller`` in the first case."""
    robots, controllers, cases = list(robots), list(controllers), list(cases)
    keys = [c.key for c in controllers]
    fig_key = figure_controller if figure_controller in keys else keys[-1]
    jobs = []
    for robot in robots:
        for case in cases:
            for ctrl in controllers:
                fig = figures and ctrl.key == fig_key and case == cases[0]
                jobs.append(ZooJob(robot, ctrl, case, horizon, seed, figure=fig))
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


def execute(
    jobs: Sequence[ZooJob], out: str | None, workers: int = 2, progress: bool = True
) -> list[dict[str, Any]]:
    """Run jobs in ``workers`` processes (1: in this process) with a progress bar; rows in job order."""
    from tqdm import tqdm

    rows: list[dict[str, Any] | None] = [None] * len(jobs)
    bar = tqdm(total=len(jobs), desc="robot zoo", unit="run", disable=not progress)
    try:
        if workers <= 1:
            for i, job in enumerate(jobs):
                bar.set_postfix_str(job.label)
                rows[i] = run_job(job, out)
                bar.update()
        else:
            ctx = multiprocessing.get_context("spawn")
            with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
                pending: dict[Future[dict[str, Any]], int] = {
                    pool.submit(run_job, job, out): i for i, job in enumerate(jobs)
                }
                while pending:
                    done, _ = wait(pending, return_when=FIRST_COMPLETED)
                    for fut in done:
                        i = pending.pop(fut)
                        rows[i] = fut.result()
                        bar.set_postfix_str(jobs[i].label)
                        bar.update()
    finally:
        bar.close()
    return [r for r in rows if r is not None]


def compare_to_ct(rows: list[dict[str, Any]]) -> None:
    """Add ``vs_ct`` (ct_rms / rms per phase after the payload) and ``status`` to each zoo row, in place."""
    ct = {(r["robot"], r["case"]): r for r in rows if r["controller"] == "ct"}
    for row in rows:
        ref = ct.get((row["robot"], row["case"]))
        after = [i for i, (t0, _) in enumerate(row["phases"]) if t0 >= 2.0 - 1e-9]
        ratios: list[float | None] = []
        for i in after:
            mine = row["rms_error"][i]
            base = None if ref is None or i >= len(ref["rms_error"]) else ref["rms_error"][i]
            ratios.append(None if mine is None or base is None or mine == 0 else base / mine)
        row["vs_ct"] = ratios
        if row["diverged"]:
            row["status"] = f"diverged at {row['t_end']:.2f} s"
        elif row["controller"] == "ct":
            row["status"] = "baseline"
        elif ratios and all(r is not None and r > 1.0 for r in ratios):
            row["status"] = "beats CT"
        else:
            row["status"] = "loses to CT"


def run_zoo(
    out: str | Path,
    *,
    robots: Iterable[ZooRobot] = ZOO,
    controllers: Iterable[ZooController] = CONTROLLERS,
    cases: Iterable[int] = (1, 2),
    horizon: float = 10.0,
    seed: int = 0,
    workers: int = 2,
    figures: bool = True,
    check: bool = True,
    progress: bool = True,
) -> dict[str, Any]:
    """Run the zoo and write ``out/zoo.md``, ``out/zoo.json``, the runs and the figures.

    Args:
        out: Output folder.
        robots: Zoo entries.
        controllers: Controller columns (computed torque must be one of them for ``vs CT``).
        cases: 1 (no friction) and/or 2 (friction).
        horizon: Final time [s] (10 in the paper; the tests use 4).
        seed: Seed of every run.
        workers: Worker processes (1: run here).
        figures: Draw one tracking figure per robot.
        check: Also run the plant-step check (:func:`check_jobs`).
        progress: Show a tqdm progress bar.

    Returns:
        What ``zoo.json`` holds: ``rows``, ``check``, ``robots``, ``settings``.

    Raises:
        RobotNotFoundError: An unknown robot name.
        ConfigurationError: A case other than 1 or 2.
    """
    robots, controllers, cases = list(robots), list(controllers), list(cases)
    bad = [c for c in cases if c not in (1, 2)]
    if bad or not cases:
        raise ConfigurationError(f"cases must be 1 (no friction) and/or 2 (friction), got {cases}")
    robot_summaries = [_robot_summary(r) for r in robots]  # loads each robot here: bad names fail early
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    jobs = zoo_jobs(robots, controllers, cases, horizon, seed, figures)
    if check:
        jobs += check_jobs(robots, horizon)
    # Long runs first (more joints, finer steps), for a balanced pool.
    order = sorted(
        range(len(jobs)), key=lambda i: (jobs[i].substep == FINE_SUBSTEP, jobs[i].case), reverse=True
    )
    start = time.perf_counter()
    rows_sorted = execute([jobs[i] for i in order], str(out), workers, progress)
    rows: list[dict[str, Any]] = [{}] * len(jobs)
    for i, row in zip(order, rows_sorted):
        rows[i] = row
    zoo_rows = [r for r in rows if r["kind"] == "zoo"]
    compare_to_ct(zoo_rows)
    summary = {
        "settings": {
            "horizon": horizon,
            "cases": cases,
            "seed": seed,
            "ts": ZOO_TS,
            "workers": workers,
            "wall_time_s": time.perf_counter() - start,
            "controllers": [asdict(c) for c in controllers],
        },
        "robots": robot_summaries,
        "rows": zoo_rows,
        "check": [r for r in rows if r["kind"] == "check"],
    }
    write_json(out / "zoo.json", summary)
    (out / "zoo.md").write_text(format_markdown(summary))
    return summary


def _robot_summary(entry: ZooRobot) -> dict[str, Any]:
    robot = _nominal(entry.name, entry.locked_joints)
    return {
        "name": entry.name,
        "nv": robot.nv,
        "locked_joints": list(entry.locked_joints),
        "note": entry.note,
        "joints": robot.joint_names,
        "end_effector": robot.end_effector,
        "mass": robot.total_mass(),
        "effort_limit": robot.effort_limit.tolist(),
        "inertia_at_home": np.diag(robot.mass_matrix(robot.q_home)).tolist(),
        "rule_weights": inertia_weights(robot).tolist(),
    }


# ---------------------------------------------------------------- formatting
def _num(x: float | None, fmt: str = ".2e") -> str:
    return "-" if x is None else format(x, fmt)


def _ratios(values: Sequence[float | None]) -> str:
    return ", ".join("-" if v is None else (f"x{v:.3g}") for v in values)


def _phase_label(phase: Sequence[float], last: bool) -> str:
    return f"[{phase[0]:g}, {phase[1]:g}{']' if last else ')'}"


def format_table(rows: Sequence[dict[str, Any]]) -> str:
    """The full zoo table (one row per run) as GitHub markdown."""
    if not rows:
        return "(no runs)\n"
    phases = max((r["phases"] for r in rows), key=len)
    head = (
        ["robot", "case", "controller", "gains", "h [ms]"]
        + [f"RMS e {_phase_label(p, i == len(phases) - 1)}" for i, p in enumerate(phases)]
        + ["max abs e", "RMS tau/limit", "peak tau/limit", "chatter/limit", "eps(T)", "wall [s]", "diverged"]
        + ["CT rms / rms after 2 s", "status"]
    )
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        rms = list(r["rms_error"]) + [None] * (len(phases) - len(r["rms_error"]))
        cells = (
            [r["robot"], str(r["case"]), r["controller"], r["gains"], f"{1e3 * r['substep']:.3g}"]
            + [_num(x) for x in rms]
            + [
                _num(r["max_abs_error"]),
                _num(r["rms_torque_ratio"], ".3g"),
                _num(r["peak_torque_ratio"], ".3g"),
                _num(r["chattering_ratio"], ".3g"),
                _num(r["eps_final"], ".4g"),
                f"{r['wall_time_s']:.2f}",
                f"yes ({r['t_end']:.2f} s)" if r["diverged"] else "no",
                "" if r["controller"] == "ct" else _ratios(r.get("vs_ct", [])),
                r.get("status", ""),
            ]
        )
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def format_summary_table(
    rows: Sequence[dict[str, Any]], keys: Sequence[str] = ("ct", "smnn", "smnn-rule")
) -> str:
    """The compact table (README): per robot and case, RMS error after 2 s and torque, per controller."""
    by = {(r["robot"], r["case"], r["controller"]): r for r in rows}
    pairs = list(dict.fromkeys((r["robot"], r["case"]) for r in rows))
    head = ["robot", "case"]
    for key in keys:
        head += [f"{key}: RMS e after 2 s", f"{key}: RMS tau/limit"] + (
            [] if key == "ct" else [f"{key}: vs CT"]
        )
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for robot, case in pairs:
        cells = [robot, str(case)]
        for key in keys:
            r = by.get((robot, case, key))
            if r is None:
                cells += ["-", "-"] + ([] if key == "ct" else ["-"])
                continue
            after = [x for (t0, _), x in zip(r["phases"], r["rms_error"]) if t0 >= 2.0 - 1e-9]
            cells += [" / ".join(_num(x) for x in after), _num(r["rms_torque_ratio"], ".2g")]
            if key != "ct":
                verdict = r.get("status", "")
                if verdict in ("beats CT", "loses to CT"):
                    verdict += f" ({_ratios(r.get('vs_ct', []))})"
                cells.append(verdict)
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def format_check(rows: Sequence[dict[str, Any]]) -> str:
    """The plant-step check as markdown: CT at the zoo's h against h = 0.1 ms."""
    if not rows:
        return ""
    by: dict[tuple[str, int, bool], dict[float, dict[str, Any]]] = {}
    for r in rows:
        by.setdefault((r["robot"], r["case"], r["exact_model"]), {})[r["substep"]] = r
    lines = [
        "| robot | run | h [ms] | RMS e per phase at h | RMS e per phase at 0.1 ms | max rel. difference |",
        "|---|---|---|---|---|---|",
    ]
    for (robot, case, exact), runs in by.items():
        fine = runs.get(FINE_SUBSTEP)
        coarse = [r for h, r in runs.items() if h != FINE_SUBSTEP]
        if fine is None or not coarse:
            continue
        c = coarse[0]
        diffs = [
            abs(a - b) / abs(b)
            for a, b in zip(c["rms_error"], fine["rms_error"])
            if a is not None and b is not None and b != 0
        ]
        what = (
            "CT, exact model (no payload/disturbance), Case 1" if exact else f"CT, full scenario, Case {case}"
        )
        coarse_rms = " / ".join(_num(x) for x in c["rms_error"])
        fine_rms = " / ".join(_num(x) for x in fine["rms_error"])
        lines.append(
            f"| {robot} | {what} | {1e3 * c['substep']:.3g} | {coarse_rms} | {fine_rms} | "
            f"{_num(max(diffs) if diffs else None, '.1e')} |"
        )
    return "\n".join(lines) + "\n"


def format_markdown(summary: dict[str, Any]) -> str:
    """``zoo.md``: settings, robots, the compact table, the full table, the plant-step check."""
    s = summary["settings"]
    parts = [
        "# Robot zoo\n",
        f"Horizon {s['horizon']:g} s, Ts = {1e3 * s['ts']:g} ms, seed {s['seed']}, cases {s['cases']}; "
        f"{len(summary['rows'])} runs in {s['wall_time_s']:.0f} s on {s['workers']} workers. "
        "Rules: `smnn_pin/scenario.py` (generic scenario), `smnn_pin/zoo.py` (table, plant step), "
        "`smnn_pin/controllers/weighted.py` (gains rule).\n",
        "## Robots\n",
        "| robot | joints | locked | mass [kg] | effort limits | rule weights D |",
        "|---|---|---|---|---|---|",
    ]
    for r in summary["robots"]:
        effort = ", ".join(f"{x:g}" for x in r["effort_limit"])
        weights = ", ".join(f"{x:.2g}" for x in r["rule_weights"])
        locked = ", ".join(r["locked_joints"]) or "-"
        parts.append(f"| {r['name']} | {r['nv']} | {locked} | {r['mass']:.3g} | {effort} | {weights} |")
    parts += [
        "",
        "## Summary (RMS error over all joints, phases after the payload change)\n",
        format_summary_table(summary["rows"]),
        "## Every run\n",
        format_table(summary["rows"]),
    ]
    if summary.get("check"):
        parts += ["## Plant step check (computed torque)\n", format_check(summary["check"])]
    return "\n".join(parts)


# ---------------------------------------------------------------------- CLI
def add_cli(subparsers: Any) -> None:
    """Add ``smnn-pin zoo``."""
    p = subparsers.add_parser("zoo", help="the robot zoo: CT, SMNN, NN alone on example-robot-data arms")
    add_zoo_arguments(p)
    p.set_defaults(func=cmd_zoo)


def add_zoo_arguments(p: argparse.ArgumentParser) -> None:
    """The zoo's flags (shared by the CLI and ``experiments/robot_zoo.py``)."""
    p.add_argument("--out", default="out/zoo", help="output folder (default: out/zoo)")
    p.add_argument(
        "--robots",
        default=",".join(r.name for r in ZOO),
        help="comma-separated robot names (default: the zoo)",
    )
    p.add_argument(
        "--controllers",
        default=",".join(c.key for c in CONTROLLERS),
        help="comma-separated controller keys (default: all)",
    )
    p.add_argument("--cases", default="1,2", help="comma-separated cases (default: 1,2)")
    p.add_argument("--horizon", type=float, default=10.0, help="final time [s]")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--jobs", type=int, default=2, help="worker processes (default: 2)")
    p.add_argument("--no-figures", action="store_true", help="no tracking figures")
    p.add_argument("--no-check", action="store_true", help="skip the plant-step check")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def cmd_zoo(args: argparse.Namespace) -> int:
    """``smnn-pin zoo``: run the zoo, print the compact table."""
    try:
        cases = [int(c) for c in args.cases.split(",") if c.strip()]
    except ValueError as err:
        raise ConfigurationError(f"--cases must be comma-separated 1 and/or 2, got {args.cases!r}") from err
    robots = [zoo_robot(n.strip()) for n in args.robots.split(",") if n.strip()]
    controllers = [zoo_controller(k.strip()) for k in args.controllers.split(",") if k.strip()]
    summary = run_zoo(
        args.out,
        robots=robots,
        controllers=controllers,
        cases=cases,
        horizon=args.horizon,
        seed=args.seed,
        workers=args.jobs,
        figures=not args.no_figures,
        check=not args.no_check,
        progress=not args.quiet,
    )
    print(format_summary_table(summary["rows"]))
    print(f"wrote {Path(args.out) / 'zoo.md'} and {Path(args.out) / 'zoo.json'}")
    return 0


__all__ = [
    "CONTROLLERS",
    "ZOO",
    "ZooController",
    "ZooJob",
    "ZooRobot",
    "add_cli",
    "format_markdown",
    "plant_substep",
    "rule_options",
    "run_zoo",
    "table_row",
    "zoo_controller",
    "zoo_robot",
]
