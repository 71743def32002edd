"""The practical-SMNN study: CT, literal SMNN and practical SMNN under hardware-like conditions.

Every run is the paper's scenario (two-link arm, payload at 2 s, disturbance
at 6 s) with a 250 N m torque limit on both joints, applied by the plant to
every controller (per-joint clipping); the practical SMNN also knows the limit
and scales its whole torque vector (see :mod:`smnn_pin.controllers.practical`).
Conditions (:data:`CONDITIONS`) change the controller period and the sensor.

* :func:`run_record` runs one (controller, condition, case, reference, seed)
  and reduces it to plain numbers;
* :func:`run_records` runs many in a process pool;
* :func:`summarize` / :func:`practical_table` aggregate them per (condition,
  controller) as the worst run and count the lost ones;
* :func:`practical_figure` plots |e| (log) and torque of one run per controller.

A run is *lost* when it diverged (non-finite or runaway state), stopped
early, or its error exceeded :data:`LOST_ERROR` = pi rad anywhere (the arm
went around; the same rule as ``smnn-pin paper``'s table).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np

from ...exceptions import ConfigurationError
from ...metrics import chattering, max_abs_error, rms, rms_error
from ...scenario import Scenario, run
from ..digits import CHAOTIC_DIGITS, CHAOTIC_NOTE, STABLE_DIGITS, digits_for, sig

#: The torque limit of every compared controller [N m].
TORQUE_LIMIT = 250.0
#: |e| above this [rad] anywhere means the arm was lost (went around).
LOST_ERROR = math.pi
#: The issue's hardware-like encoder: 2^16 counts per revolution.
ENCODER_COUNTS = 2**16
#: White noise on the velocity [rad/s].
VELOCITY_NOISE = 0.01

_ENC_FD = {"counts_per_rev": ENCODER_COUNTS, "velocity": "fd"}
_ENC_FD_NOISE = {**_ENC_FD, "velocity_noise": VELOCITY_NOISE}

#: Condition name -> (label, controller period Ts [s], sensor spec or None).
CONDITIONS: dict[str, tuple[str, float, dict[str, Any] | None]] = {
    "exact": ("exact sensors, Ts = 1 ms", 1e-3, None),
    "ts5": ("Ts = 5 ms", 5e-3, None),
    "encoder_fd": ("encoder 2^16 + FD velocity", 1e-3, _ENC_FD),
    "noise": ("velocity noise 0.01 rad/s", 1e-3, {"velocity_noise": VELOCITY_NOISE}),
    "encoder_fd_noise": ("encoder 2^16 + FD + noise 0.01 rad/s", 1e-3, _ENC_FD_NOISE),
    "all": ("all together (Ts = 5 ms, encoder + FD + noise)", 5e-3, _ENC_FD_NOISE),
}
#: The conditions of the table of docs/studies/practical.md (the issue's four).
TABLE_CONDITIONS = ("exact", "ts5", "encoder_fd_noise", "all")

#: Controller label -> (registry name, options, plant torque limit).
CONTROLLERS: dict[str, tuple[str, dict[str, Any], float | None]] = {
    "CT": ("ct", {}, TORQUE_LIMIT),
    "SMC": ("smc", {}, TORQUE_LIMIT),
    "Slotine-Li": ("slotine-li", {}, TORQUE_LIMIT),
    "literal SMNN": ("smnn", {}, TORQUE_LIMIT),
    "literal SMNN, no limit": ("smnn", {}, None),
    "practical SMNN": ("smnn:practical", {}, TORQUE_LIMIT),
}
#: Controllers of the table of docs/studies/practical.md, in order.
TABLE_CONTROLLERS = ("CT", "SMC", "Slotine-Li", "literal SMNN", "literal SMNN, no limit", "practical SMNN")


@dataclass(frozen=True)
class Job:
    """One run of the study.

    Attributes:
        controller: A label of :data:`CONTROLLERS`.
        condition: A name of :data:`CONDITIONS`.
        case: 1 or 2.
        reference: ``sinusoid`` or ``triangle``.
        seed: Seed of the NN and of the sensor noise.
        substep: RK4 step h [s].
        horizon: Final time [s].
    """

    controller: str
    condition: str
    case: int
    reference: str
    seed: int
    substep: float = 1e-4
    horizon: float = 10.0

    def scenario(self) -> Scenario:
        """The scenario of this job."""
        if self.controller not in CONTROLLERS:
            raise ConfigurationError(
                f'Unknown study controller "{self.controller}"; valid: {list(CONTROLLERS)}'
            )
        if self.condition not in CONDITIONS:
            raise ConfigurationError(f'Unknown condition "{self.condition}"; valid: {list(CONDITIONS)}')
        name, options, limit = CONTROLLERS[self.controller]
        _, ts, sensor = CONDITIONS[self.condition]
        return Scenario(
            controller=name,
            controller_options=dict(options),
            reference=self.reference,
            case=self.case,
            horizon=self.horizon,
            ts=ts,
            substep=self.substep,
            seed=self.seed,
            torque_limit=limit,
            sensor=None if sensor is None else dict(sensor),
        )


def jobs(
    controllers: Iterable[str],
    conditions: Iterable[str],
    cases: Iterable[int] = (1, 2),
    references: Iterable[str] = ("sinusoid", "triangle"),
    seeds: Iterable[int] = (0, 1, 2),
    substep: float = 1e-4,
    horizon: float = 10.0,
) -> list[Job]:
    """Every combination, as :class:`Job`s."""
    return [
        Job(ctrl, cond, case, ref, seed, substep, horizon)
        for cond in conditions
        for ctrl in controllers
        for case in cases
        for ref in references
        for seed in seeds
    ]


def _reduce(result: Any) -> dict[str, Any]:
    """The numbers of one result (see :func:`run_record`)."""
    e = result.e
    finite = bool(np.all(np.isfinite(e)) and np.all(np.isfinite(result.tau)))
    horizon = float(result.config["horizon"])
    max_e = float(np.max(np.abs(e))) if finite else float("inf")
    rec: dict[str, Any] = {
        "rms_e_0_2": rms_error(result, 0.0, 2.0).tolist(),
        "rms_e_2_6": rms_error(result, 2.0, 6.0).tolist(),
        "rms_e_6_10": rms_error(result, 6.0, horizon, closed=True).tolist(),
        "max_e_8_10": max_abs_error(result, 8.0, horizon).tolist(),
        "max_e": max_e,
        "rms_tau": rms(result.tau).tolist(),
        "peak_tau": np.abs(result.tau).max(axis=0).tolist(),
        "peak_tau_cmd": np.abs(result.tau_cmd).max(axis=0).tolist(),
        "smoothness": chattering(result.tau).tolist(),
        "diverged": bool(result.diverged),
        "nan": not finite,
        "t_end": float(result.t[-1]),
        "eps_10": None,
        "eps_peak": None,
        "eps_max": result.config["controller"].get("eps_max"),
        "frozen_samples": None,
    }
    rec["lost"] = bool(result.diverged or not finite or max_e > LOST_ERROR or rec["t_end"] < horizon - 1e-9)
    if "eps" in result.logs:
        eps = result.logs["eps"]
        rec["eps_10"] = float(eps[-1])
        rec["eps_peak"] = float(np.max(eps)) if np.all(np.isfinite(eps)) else float("nan")
        rec["nan"] = rec["nan"] or not bool(np.all(np.isfinite(eps)))
    if "scale" in result.logs:
        rec["frozen_samples"] = int(np.sum(result.logs["scale"] < 1.0))
    return rec


def run_record(job: Job) -> dict[str, Any]:
    """Run one job and reduce it to plain numbers.

    Returns:
        The job's fields, ``wall_time_s``, per joint ``rms_e_0_2``, ``rms_e_2_6``,
        ``rms_e_6_10``, ``max_e_8_10`` [rad], ``rms_tau``, ``peak_tau`` (applied),
        ``peak_tau_cmd`` (commanded), ``smoothness`` (mean |tau_k - tau_{k-1}|) [N m];
        ``max_e`` (whole run), ``eps_10``, ``eps_peak``, ``eps_max`` (projection bound),
        ``frozen_samples`` (scaled samples) or None, ``lost``, ``diverged``, ``nan``, ``t_end``.
    """
    return _record(job, run(job.scenario()))


def run_record_batch(chunk: Sequence[Job]) -> list[dict[str, Any]]:
    """:func:`run_record` of jobs sharing robot, horizon, Ts and h, run as one lockstep batch.

    Each member is its single run bit for bit, so each record is :func:`run_record`'s.
    """
    from ...batch import simulate_batch

    members = simulate_batch([job.scenario() for job in chunk], record="full", threads=1)
    return [_record(job, member.result) for job, member in zip(chunk, members)]


def _record(job: Job, result: Any) -> dict[str, Any]:
    return {
        "controller": job.controller,
        "condition": job.condition,
        "case": job.case,
        "reference": job.reference,
        "seed": job.seed,
        "substep": job.substep,
        "wall_time_s": result.wall_time_s,
        **_reduce(result),
    }


def run_records(job_list: Sequence[Job], workers: int = 2) -> list[dict[str, Any]]:
    """Run jobs as lockstep batches in a pool of ``workers`` processes (1: in this process), in order.

    Jobs that share robot, horizon, Ts and h are cut into ``workers`` batches
    (:func:`~smnn_pin.batch.chunks_by_key`); the records are those of :func:`run_record`.
    """
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ConfigurationError(f"workers must be an integer >= 1, got {workers!r}")
    from ...batch import chunks_by_key

    index = chunks_by_key([j.scenario() for j in job_list], workers)
    chunks = [[job_list[i] for i in idx] for idx in index]
    if workers == 1:
        done = [run_record_batch(c) for c in chunks]
    else:
        from ..interrupts import worker_pool

        with worker_pool(workers) as pool:  # workers leave Ctrl-C to us and die with us
            futures = [pool.submit(run_record_batch, c) for c in chunks]
            done = [fut.result() for fut in futures]
    records: list[dict[str, Any]] = [{} for _ in job_list]
    for idx, recs in zip(index, done):
        for i, rec in zip(idx, recs):
            records[i] = rec
    return records


def summarize(records: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per (condition, controller), in first-seen order: the worst run of each metric.

    Returns:
        Rows with ``condition``, ``controller``, ``runs``, ``lost``, and per joint the
        maximum over the runs of ``rms_e_2_6``, ``rms_e_6_10``, ``max_e_8_10``,
        ``rms_tau``, ``peak_tau``, ``smoothness``; ``eps_10`` is the largest
        eps(10) (None for controllers without eps).
    """
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for rec in records:
        groups.setdefault((rec["condition"], rec["controller"]), []).append(rec)
    rows = []
    for (cond, ctrl), recs in groups.items():
        row: dict[str, Any] = {"condition": cond, "controller": ctrl, "runs": len(recs)}
        row["lost"] = sum(r["lost"] for r in recs)
        for key in ("rms_e_2_6", "rms_e_6_10", "max_e_8_10", "rms_tau", "peak_tau", "smoothness"):
            arr = np.array([r[key] for r in recs], dtype=float)
            row[key] = np.where(np.isnan(arr), np.inf, arr).max(axis=0).tolist()
        eps = [r["eps_10"] for r in recs if r["eps_10"] is not None]
        row["eps_10"] = max(eps) if eps else None
        rows.append(row)
    return rows


def _fmt(x: float, digits: int = STABLE_DIGITS) -> str:
    if not np.isfinite(x):
        return "inf"
    if x == 0:
        return "0"
    if digits == STABLE_DIGITS and (abs(x) >= 1e4 or abs(x) < 1e-3):
        return f"{x:.1e}"
    return sig(x, digits)


def _pair(v: Sequence[float], digits: int = STABLE_DIGITS) -> str:
    return " / ".join(_fmt(x, digits) for x in v)


def format_table(rows: Sequence[dict[str, Any]]) -> str:
    """A markdown table of :func:`summarize`'s rows (joint 1 / joint 2 in each cell)."""
    head = (
        "| condition | controller | RMS e [2,6) [rad] | RMS e [6,10] [rad] | max abs e [8,10] [rad] | "
        "RMS tau [N m] | peak tau [N m] | smoothness [N m] | eps(10) | lost |"
    )
    lines = [head, "|" + "---|" * 10]
    chaotic = False
    for r in rows:
        label = CONDITIONS[r["condition"]][0] if r["condition"] in CONDITIONS else r["condition"]
        name = CONTROLLERS[r["controller"]][0] if r["controller"] in CONTROLLERS else r["controller"]
        d = digits_for(name)
        chaotic |= d == CHAOTIC_DIGITS
        eps = "-" if r["eps_10"] is None else _fmt(r["eps_10"], d)
        lines.append(
            f"| {label} | {r['controller']} | {_pair(r['rms_e_2_6'], d)} | {_pair(r['rms_e_6_10'], d)} | "
            f"{_pair(r['max_e_8_10'], d)} | {_pair(r['rms_tau'], d)} | {_pair(r['peak_tau'], d)} | "
            f"{_pair(r['smoothness'], d)} | {eps} | {r['lost']}/{r['runs']} |"
        )
    if chaotic:
        lines += ["", CHAOTIC_NOTE]
    return "\n".join(lines)


def practical_table(
    conditions: Sequence[str] = TABLE_CONDITIONS,
    controllers: Sequence[str] = TABLE_CONTROLLERS,
    cases: Sequence[int] = (1, 2),
    references: Sequence[str] = ("sinusoid", "triangle"),
    seeds: Sequence[int] = (0, 1, 2),
    substep: float = 1e-4,
    workers: int = 2,
    horizon: float = 10.0,
) -> tuple[str, list[dict[str, Any]], list[dict[str, Any]]]:
    """Run the study and make its table (the table of docs/studies/practical.md).

    Each cell is the worst run over ``cases`` x ``references`` x ``seeds``
    (joint 1 / joint 2); "lost" counts the runs that lost the arm.

    Args:
        conditions: Names of :data:`CONDITIONS`.
        controllers: Labels of :data:`CONTROLLERS`.
        cases: Paper cases.
        references: ``sinusoid`` and/or ``triangle``.
        seeds: Seeds of the NN and of the noise.
        substep: RK4 step h [s] (the paper's scenario: 1e-4).
        workers: Processes.
        horizon: Final time of every run [s].

    Returns:
        (markdown table, summary rows, per-run records).
    """
    records = run_records(jobs(controllers, conditions, cases, references, seeds, substep, horizon), workers)
    rows = summarize(records)
    return format_table(rows), rows, records


def practical_figure(
    path: str | Path,
    *,
    condition: str = "exact",
    case: int = 2,
    reference: str = "sinusoid",
    seed: int = 0,
    controllers: Sequence[str] = ("CT", "literal SMNN, no limit", "practical SMNN"),
    zoom: tuple[float, float] = (7.0, 7.1),
    substep: float = 1e-4,
    dpi: int = 90,
) -> Path:
    """|e| (log scale) and torque of one run per controller, with a zoom on the torque.

    Args:
        path: Output image file (PNG).
        condition: A name of :data:`CONDITIONS`.
        case: Paper case.
        reference: Reference shape.
        seed: Seed.
        controllers: Labels of :data:`CONTROLLERS`.
        zoom: Time window [s] of the torque zoom (the issue's 0.1 s).
        substep: RK4 step h [s].
        dpi: Resolution.

    Returns:
        The path written.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    results = {c: run(Job(c, condition, case, reference, seed, substep).scenario()) for c in controllers}
    colors = {"CT": "tab:blue", "practical SMNN": "tab:green"}
    fig, axes = plt.subplots(4, 2, figsize=(11, 10.5))
    for j in range(2):
        small = []  # torque range of the controllers that are not the literal law, in the zoom
        for label, res in results.items():
            color = colors.get(label, "tab:red")
            literal = "literal" in label
            lw, z = (0.6, 1) if literal else (1.2, 2)
            mask = (res.t >= zoom[0]) & (res.t <= zoom[1])
            axes[0, j].semilogy(
                res.t, np.maximum(np.abs(res.e[:, j]), 1e-7), color=color, lw=lw, label=label, zorder=z
            )
            axes[1, j].plot(res.t, res.tau[:, j], color=color, lw=lw, label=label, zorder=z)
            axes[2, j].step(
                res.t[mask], res.tau[mask, j], where="post", color=color, lw=lw, label=label, zorder=z
            )
            if not literal:
                axes[3, j].step(res.t[mask], res.tau[mask, j], where="post", color=color, lw=lw, label=label)
                small.append(res.tau[mask, j])
        if small:
            lo, hi = float(np.min(np.concatenate(small))), float(np.max(np.concatenate(small)))
            pad = max(2.0, 0.15 * (hi - lo))
            axes[3, j].set_ylim(lo - pad, hi + pad)
        axes[0, j].set_title(f"joint {j + 1}")
        axes[0, j].set_ylabel("|e| [rad]")
        axes[1, j].set_ylabel("applied torque [N m]")
        axes[2, j].set_ylabel(f"zoom {zoom[0]:g}-{zoom[1]:g} s [N m]")
        axes[3, j].set_ylabel("same zoom, without\nthe literal law [N m]")
        axes[3, j].set_xlabel("t [s]")
        for ax in axes[:, j]:
            ax.grid(True, alpha=0.3)
        for t_event in (2.0, 6.0):
            axes[0, j].axvline(t_event, color="k", lw=0.5, ls=":")
            axes[1, j].axvline(t_event, color="k", lw=0.5, ls=":")
    axes[0, 0].legend(loc="lower right", fontsize=8)
    label = CONDITIONS[condition][0]
    limits = ", ".join(
        f"{c}: {'none' if CONTROLLERS[c][2] is None else f'{CONTROLLERS[c][2]:g} N m'}" for c in results
    )
    fig.suptitle(f"Paper's arm, Case {case}, {reference}, seed {seed}, {label}\ntorque limits: {limits}")
    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi)
    plt.close(fig)
    return out
