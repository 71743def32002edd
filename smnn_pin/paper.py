"""The paper's studies (Figs 4-11) and its comparison table, in one call.

Studies (SPEC "Scenario"), each on the paper's two-link arm with the 2 s
payload and the 6 s disturbance:

=========================  =======  ==========  ========  ====
study                      figure   controller  reference case
=========================  =======  ==========  ========  ====
fig4_ct_sinusoid_case1     Fig. 4   ct          sinusoid  1
fig5_ct_sinusoid_case2     Fig. 5   ct          sinusoid  2
fig6_smnn_sinusoid_case1   Fig. 6   smnn        sinusoid  1
fig7_smnn_sinusoid_case2   Fig. 7   smnn        sinusoid  2
fig8_nn_sinusoid_case1     Fig. 8   nn          sinusoid  1
fig9_nn_sinusoid_case2     Fig. 9   nn          sinusoid  2
fig10_smnn_triangle_case1  Fig. 10  smnn        triangle  1
fig11_smnn_triangle_case2  Fig. 11  smnn        triangle  2
ct_triangle_case1          (table)  ct          triangle  1
ct_triangle_case2          (table)  ct          triangle  2
=========================  =======  ==========  ========  ====

The NN-alone studies run over several seeds (default 5; the table reports
mean [min, max]); the others use one seed (0). Every run is a job for a pool of
spawned worker processes, which also draws the study's figures (for its first
seed). Output of :func:`run_paper` in ``DIR``::

    DIR/<study>/figure.png        tracking figure (paper layout)
    DIR/<study>/diagnostics.png   S, eps, NN norms, torque
    DIR/<study>/seed_<k>/         metrics.json + trajectory.npz of each seed
    DIR/results.md, results.json  the comparison table
    DIR/animation_smnn_case2.html animation of Fig. 7's run (if smnn_pin.viz exports HTML)

Table columns, per study and joint: RMS error on [0, 2), [2, 6), [6, T] and
max |e| on [T-2, T] (T the horizon; the paper's T = 10 s, windows are clipped
to shorter horizons), RMS torque, chattering (mean |tau_k - tau_{k-1}|), eps(T)
and a status: ``ok``, ``diverged`` (the simulation stopped: state or torque
beyond its limit) or ``lost`` (it ran to the end but some |e| exceeded
:data:`LOST_ERROR`: the arm went around instead of tracking).
"""

from __future__ import annotations

import argparse
import math
import multiprocessing
import os
import shutil
import time
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

import numpy as np

from .exceptions import ConfigurationError, SmnnPinError
from .metrics import chattering, max_abs_error, rms, rms_error
from .results import save_result, write_json
from .scenario import PAPER_ROBOT, Scenario, run
from .simulate import SimulationResult

#: A run whose |e| exceeds this anywhere [rad] is reported as ``lost`` (the arm went around).
LOST_ERROR = math.pi

#: The study whose run is animated, and the animation's file name.
ANIMATION_STUDY = "fig7_smnn_sinusoid_case2"
ANIMATION_FILE = "animation_smnn_case2.html"

#: The table's nominal windows (start, end; None: the horizon) [s], before clipping to the horizon.
NOMINAL_WINDOWS: dict[str, tuple[float, float | None]] = {
    "rms_e_0": (0.0, 2.0),
    "rms_e_1": (2.0, 6.0),
    "rms_e_2": (6.0, None),
}

#: Metric keys of the table, in column order.
METRICS = ("rms_e_0", "rms_e_1", "rms_e_2", "max_e_end", "rms_tau", "chattering", "eps_final")


@dataclass(frozen=True)
class Study:
    """One study of the paper: a controller on a reference in a case, over seeds.

    Attributes:
        name: Folder name, e.g. ``fig6_smnn_sinusoid_case1``.
        controller: Controller registry name.
        reference: ``sinusoid`` or ``triangle``.
        case: 1 (no friction) or 2 (friction).
        seeds: Seeds to run (the figure shows the first).
        figure: The paper's figure, e.g. ``Fig. 6`` (None: table only).
        controller_options: Controller options (default: the paper's gains).
    """

    name: str
    controller: str
    reference: str
    case: int
    seeds: tuple[int, ...] = (0,)
    figure: str | None = None
    controller_options: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.seeds:
            raise ConfigurationError(f'Study "{self.name}" needs at least one seed, got {self.seeds}')

    def scenario(self, seed: int, horizon: float = 10.0, **changes: Any) -> Scenario:
        """The scenario of one seed of this study (other Scenario fields via ``changes``)."""
        return Scenario(
            robot=PAPER_ROBOT,
            controller=self.controller,
            controller_options=dict(self.controller_options),
            reference=self.reference,
            case=self.case,
            horizon=horizon,
            seed=seed,
            **changes,
        )


def paper_studies(n_seeds: int = 5, seed: int = 0) -> list[Study]:
    """The paper's studies (module table), NN alone over ``n_seeds`` seeds.

    Args:
        n_seeds: Number of seeds of the NN-alone studies (``seed``, ``seed + 1``, ...).
        seed: Seed of the single-seed studies and first seed of the NN-alone ones.

    Raises:
        ConfigurationError: ``n_seeds`` < 1.
    """
    if isinstance(n_seeds, bool) or not isinstance(n_seeds, (int, np.integer)) or n_seeds < 1:
        raise ConfigurationError(f"n_seeds must be an integer >= 1, got {n_seeds!r}")
    many = tuple(range(seed, seed + int(n_seeds)))
    one = (seed,)
    return [
        Study("fig4_ct_sinusoid_case1", "ct", "sinusoid", 1, one, "Fig. 4"),
        Study("fig5_ct_sinusoid_case2", "ct", "sinusoid", 2, one, "Fig. 5"),
        Study("fig6_smnn_sinusoid_case1", "smnn", "sinusoid", 1, one, "Fig. 6"),
        Study("fig7_smnn_sinusoid_case2", "smnn", "sinusoid", 2, one, "Fig. 7"),
        Study("fig8_nn_sinusoid_case1", "nn", "sinusoid", 1, many, "Fig. 8"),
        Study("fig9_nn_sinusoid_case2", "nn", "sinusoid", 2, many, "Fig. 9"),
        Study("fig10_smnn_triangle_case1", "smnn", "triangle", 1, one, "Fig. 10"),
        Study("fig11_smnn_triangle_case2", "smnn", "triangle", 2, one, "Fig. 11"),
        Study("ct_triangle_case1", "ct", "triangle", 1, one),
        Study("ct_triangle_case2", "ct", "triangle", 2, one),
    ]


# ----------------------------------------------------------------- the table
def _fmt_t(x: float) -> str:
    return f"{x:g}"


def table_windows(horizon: float) -> dict[str, tuple[float, float, bool] | None]:
    """Time windows of the table's error columns, clipped to ``horizon``.

    Returns:
        ``rms_e_0``, ``rms_e_1``, ``rms_e_2``: [0, 2), [2, 6), [6, T] (T = ``horizon``),
        ``max_e_end``: [T - 2, T]; each ``(t0, t1, closed)`` or None when empty.
    """
    out: dict[str, tuple[float, float, bool] | None] = {}
    for key, (t0, t1) in NOMINAL_WINDOWS.items():
        if t0 >= horizon - 1e-12:
            out[key] = None
        else:
            end = horizon if t1 is None else min(t1, horizon)
            out[key] = (t0, end, end >= horizon - 1e-12)
    out["max_e_end"] = (max(0.0, horizon - 2.0), horizon, True)
    return out


def window_label(win: tuple[float, float, bool] | None, key: str | None = None) -> str:
    """``[t0,t1)`` or ``[t0,t1]``; for an empty window, ``[t0,...] (none)`` from its ``key``."""
    if win is None:
        t0 = NOMINAL_WINDOWS[key][0] if key in NOMINAL_WINDOWS else math.nan
        return f"[{_fmt_t(t0)},...] (none)"
    t0, t1, closed = win
    return f"[{_fmt_t(t0)},{_fmt_t(t1)}{']' if closed else ')'}"


def table_metrics(result: SimulationResult, horizon: float | None = None) -> dict[str, Any]:
    """The table's numbers of one run, per joint (``eps_final``: a scalar or None).

    Computed with :mod:`smnn_pin.metrics` only, so they can be recomputed from a
    saved trajectory (:func:`~smnn_pin.results.load_trajectory`). Windows after a
    divergence hold no samples and give NaN.

    Args:
        result: The (possibly partial) run.
        horizon: The scenario's horizon [s] (default: ``result.config["horizon"]``).

    Returns:
        ``rms_e_0``, ``rms_e_1``, ``rms_e_2``, ``max_e_end`` [rad], ``rms_tau``,
        ``chattering`` [N m] as (nv,) lists, ``eps_final`` (or None without eps),
        ``max_e_all`` (max |e| over the run, per joint).
    """
    horizon = float(result.config["horizon"] if horizon is None else horizon)
    nv = result.nv
    out: dict[str, Any] = {}
    for key, win in table_windows(horizon).items():
        if win is None:
            out[key] = [math.nan] * nv
        elif key == "max_e_end":
            out[key] = max_abs_error(result, *win).tolist()
        else:
            out[key] = rms_error(result, *win).tolist()
    tau = result.tau
    out["rms_tau"] = rms(tau).tolist() if len(tau) else [math.nan] * nv
    out["chattering"] = chattering(tau).tolist()
    out["eps_final"] = float(np.ravel(result.logs["eps"][-1])[0]) if "eps" in result.logs else None
    out["max_e_all"] = np.abs(result.e).max(axis=0).tolist() if len(result.t) else [math.nan] * nv
    return out


def run_status(record: dict[str, Any]) -> str:
    """``ok``, ``diverged`` or ``lost`` for one run's record (see module docstring)."""
    if record["diverged"]:
        return "diverged"
    if any(not (x <= LOST_ERROR) for x in record["metrics"]["max_e_all"]):
        return "lost"
    return "ok"


def summarize(values: Sequence[Any]) -> dict[str, Any]:
    """Mean, min, max and count of the finite values of one cell over seeds."""
    finite = [float(v) for v in values if v is not None and math.isfinite(float(v))]
    if not finite:
        return {"mean": None, "min": None, "max": None, "n": 0}
    return {"mean": sum(finite) / len(finite), "min": min(finite), "max": max(finite), "n": len(finite)}


def summarize_study(records: Sequence[dict[str, Any]], nv: int) -> dict[str, Any]:
    """Per metric and joint, :func:`summarize` over the study's seeds."""
    out: dict[str, Any] = {}
    for key in METRICS:
        if key == "eps_final":
            out[key] = summarize([r["metrics"][key] for r in records])
        else:
            out[key] = [summarize([r["metrics"][key][j] for r in records]) for j in range(nv)]
    return out


def fmt_number(x: float | None) -> str:
    """A table number: 4 significant digits at most, ``-`` for no value."""
    if x is None or not math.isfinite(x):
        return "-"
    a = abs(x)
    if a == 0:
        return "0"
    if a >= 100:
        return f"{x:.0f}"
    if a >= 1e-3:
        return f"{x:.3g}"
    return f"{x:.2e}"


def fmt_cell(stats: dict[str, Any], n_runs: int) -> str:
    """One value, or ``mean [min, max]`` over seeds, with ``(n=k)`` if some seeds had none."""
    if stats["n"] == 0:
        return "-"
    if n_runs == 1:
        return fmt_number(stats["mean"])
    text = f"{fmt_number(stats['mean'])} [{fmt_number(stats['min'])}, {fmt_number(stats['max'])}]"
    if stats["n"] < n_runs:
        text += f" (n={stats['n']})"
    return text


def status_text(records: Sequence[dict[str, Any]]) -> str:
    """The status column: ``ok``, or what went wrong in how many seeds, and when."""
    n = len(records)
    div = [r for r in records if r["status"] == "diverged"]
    lost = [r for r in records if r["status"] == "lost"]
    parts = []
    if div:
        when = ", ".join(f"{r['t_end']:.2f}" for r in div)
        parts.append(f"diverged {len(div)}/{n} (t = {when} s)" if n > 1 else f"diverged at t = {when} s")
    if lost:
        worst = max(max(r["metrics"]["max_e_all"]) for r in lost)
        parts.append(
            f"lost {len(lost)}/{n} (max abs e {worst:.3g} rad)"
            if n > 1
            else f"lost (max abs e {worst:.3g} rad)"
        )
    return "; ".join(parts) if parts else ("ok" if n == 1 else f"ok {n}/{n}")


def table_header(horizon: float) -> list[str]:
    """Column titles of the markdown table."""
    w = table_windows(horizon)
    return [
        "study",
        "joint",
        f"RMS e {window_label(w['rms_e_0'], 'rms_e_0')}",
        f"RMS e {window_label(w['rms_e_1'], 'rms_e_1')}",
        f"RMS e {window_label(w['rms_e_2'], 'rms_e_2')}",
        f"max abs e {window_label(w['max_e_end'])}",
        "RMS tau",
        "chattering",
        f"eps({_fmt_t(horizon)})",
        "status",
    ]


def table_rows(report: dict[str, Any]) -> list[list[str]]:
    """Rows of the markdown table (one per study and joint), from a report."""
    rows = []
    for st in report["studies"]:
        n_runs = len(st["runs"])
        summ = st["summary"]
        label = st["name"] + (f" ({st['figure']})" if st["figure"] else "")
        if n_runs > 1:
            label += f", {n_runs} seeds"
        status = status_text(st["runs"])
        for j in range(st["nv"]):
            cells = [label if j == 0 else "", str(j + 1)]
            cells += [fmt_cell(summ[k][j], n_runs) for k in METRICS if k != "eps_final"]
            cells.append(fmt_cell(summ["eps_final"], n_runs))
            cells.append(status if j == 0 else "")
            rows.append(cells)
    return rows


def results_markdown(report: dict[str, Any]) -> str:
    """The comparison table as markdown, with a line on units and conventions."""
    header = table_header(report["horizon"])
    lines = [
        "| " + " | ".join(header) + " |",
        "|" + "|".join("---" for _ in header) + "|",
    ]
    lines += ["| " + " | ".join(row) + " |" for row in table_rows(report)]
    notes = (
        f"Errors e = q_m - q in [rad], torques in [N m], chattering = mean |tau_k - tau_(k-1)| per "
        f"{1e3 * report['ts']:g} ms sample [N m], eps in [rad/s^2]. Several seeds: mean [min, max]"
        f" (n = seeds with samples in the window). Status: diverged = the simulation stopped "
        f"(state or torque past its limit), lost = max |e| > {LOST_ERROR:.3g} rad (the arm went around)."
    )
    return "\n".join(lines) + "\n\n" + notes + "\n"


# -------------------------------------------------------------- the workers
@dataclass(frozen=True)
class Job:
    """One run: a study's scenario for one seed, where to save it, and whether to draw it."""

    study: str
    seed: int
    scenario: Scenario
    run_dir: str
    figure_path: str | None = None
    diagnostics_path: str | None = None
    title: str | None = None


def run_job(job: Job) -> dict[str, Any]:
    """Run one job (in a worker process): simulate, save, draw; return its record.

    Module-level so a spawned worker can unpickle it.
    """
    result = run(job.scenario)
    save_result(result, Path(job.run_dir))
    if job.figure_path is not None or job.diagnostics_path is not None:
        from .plots import save_diagnostics_figure, save_tracking_figure

        if job.figure_path is not None:
            save_tracking_figure(result, job.figure_path, title=job.title)
        if job.diagnostics_path is not None:
            save_diagnostics_figure(result, job.diagnostics_path, title=job.title)
    record: dict[str, Any] = {
        "study": job.study,
        "seed": job.seed,
        "path": job.run_dir,
        "diverged": bool(result.diverged),
        "divergence": result.divergence,
        "t_end": float(result.t[-1]) if len(result.t) else 0.0,
        "wall_time_s": float(result.wall_time_s),
        "nv": result.nv,
        "metrics": table_metrics(result, job.scenario.horizon),
    }
    record["status"] = run_status(record)
    return record


def _init_worker() -> None:
    """Quiet BLAS threading in workers: the runs are small, the processes are the parallelism."""
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")


def run_jobs(jobs: Sequence[Job], workers: int | None = None, progress: bool = True) -> list[dict[str, Any]]:
    """Run jobs in spawned worker processes (in this process if ``workers == 1``).

    Args:
        jobs: The jobs.
        workers: Number of processes (default: all cores, at most one per job).
        progress: Show a tqdm progress bar on stderr.

    Returns:
        The records, in the order of ``jobs``.

    Raises:
        ConfigurationError: ``workers`` < 1.
    """
    from tqdm import tqdm

    if workers is None:
        workers = os.cpu_count() or 1
    if workers < 1:
        raise ConfigurationError(f"workers must be >= 1, got {workers}")
    workers = max(1, min(workers, len(jobs)))
    bar = tqdm(total=len(jobs), desc="paper runs", unit="run", disable=not progress, dynamic_ncols=True)
    records: list[dict[str, Any] | None] = [None] * len(jobs)
    try:
        if workers == 1:
            for i, job in enumerate(jobs):
                records[i] = run_job(job)
                bar.update()
        else:
            ctx = multiprocessing.get_context("spawn")
            with ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_init_worker) as pool:
                futures: dict[Future[dict[str, Any]], int] = {
                    pool.submit(run_job, job): i for i, job in enumerate(jobs)
                }
                try:
                    for fut in as_completed(futures):
                        records[futures[fut]] = fut.result()
                        rec = records[futures[fut]]
                        bar.set_postfix_str(f"{rec['study']} seed {rec['seed']}: {rec['status']}")  # type: ignore[index]
                        bar.update()
                except BaseException:
                    pool.shutdown(wait=True, cancel_futures=True)
                    raise
    finally:
        bar.close()
    return [r for r in records if r is not None]


# --------------------------------------------------------------- animation
def find_html_exporter() -> Callable[..., Any] | None:
    """``smnn_pin.viz.export_html`` if that module provides it, else None (the hook stays idle)."""
    try:
        from . import viz  # type: ignore[attr-defined]
    except ImportError:
        return None
    exporter = getattr(viz, "export_html", None)
    return exporter if callable(exporter) else None


def export_animation(run_dir: Path, path: Path, fps: float = 30.0) -> Path | None:
    """Animate a saved run as standalone HTML, if the exporter exists.

    Args:
        run_dir: Folder of a saved run (``trajectory.npz``).
        path: HTML file to write.
        fps: Frames per second of the animation.

    Returns:
        ``path`` if written, None if no exporter is available.
    """
    exporter = find_html_exporter()
    if exporter is None:
        return None
    from .results import load_trajectory

    result = load_trajectory(run_dir)
    exporter(result, Path(path), fps=fps)  # viz rebuilds the robot from result.config
    return Path(path)


# ------------------------------------------------------------------ driver
def _select(
    studies: Iterable[Study], references: Sequence[str] | None, names: Sequence[str] | None
) -> list[Study]:
    out = list(studies)
    if references is not None:
        valid = {"sinusoid", "triangle"}
        bad = sorted(set(references) - valid)
        if bad:
            raise ConfigurationError(f"Unknown reference(s) {bad}; valid references: {sorted(valid)}")
        out = [s for s in out if s.reference in references]
    if names is not None:
        known = [s.name for s in out]
        bad = [n for n in names if n not in known]
        if bad:
            raise ConfigurationError(f"Unknown study name(s) {bad}; valid studies: {known}")
        out = [s for s in out if s.name in names]
    return out


def run_paper(
    out: Path | str,
    *,
    horizon: float = 10.0,
    n_seeds: int = 5,
    workers: int | None = None,
    references: Sequence[str] | None = None,
    studies: Sequence[str] | None = None,
    progress: bool = True,
    animation: bool = True,
    fps: float = 30.0,
    practical: bool = True,
    practical_seeds: Sequence[int] = (0,),
    practical_conditions: Sequence[str] | None = None,
) -> dict[str, Any]:
    """Run the paper's studies, write their figures, runs and the comparison table.

    Args:
        out: Output folder ``DIR`` (see module docstring).
        horizon: Final time of every run [s] (the paper: 10).
        n_seeds: Seeds of the NN-alone studies.
        workers: Worker processes (default: all cores).
        references: Keep only the studies on these references (default: all).
        studies: Keep only these study names (default: all).
        progress: Show a progress bar.
        animation: Export the HTML animation of :data:`ANIMATION_STUDY` (if it ran).
        fps: Frames per second of the animation.
        practical: Also run the practical-SMNN comparison (CT, literal and practical
            SMNN at 250 N m under hardware-like conditions; :mod:`smnn_pin.practical_study`)
            and add its table to ``results.md`` (files under ``DIR/practical/``).
        practical_seeds: Seeds of that comparison (the README's table: 0, 1, 2).
        practical_conditions: Its conditions (default: the README table's four).

    Returns:
        The report written to ``DIR/results.json``.

    Raises:
        ConfigurationError: Bad horizon, seeds, workers, references or study names,
            or a study's controller is not registered.
    """
    from .controllers import REGISTRY

    if not (np.isfinite(horizon) and horizon > 0):
        raise ConfigurationError(f"horizon must be > 0 [s], got {horizon}")
    chosen = _select(paper_studies(n_seeds), references, studies)
    missing = sorted({s.controller for s in chosen} - set(REGISTRY))
    if missing:
        raise ConfigurationError(
            f"Controller(s) {missing} are not registered; registered: {sorted(REGISTRY)}"
        )
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    jobs = []
    for st in chosen:
        sdir = out / st.name
        if sdir.exists():
            shutil.rmtree(sdir)  # stale seeds of an earlier run would mislead
        for i, seed in enumerate(st.seeds):
            first = i == 0
            jobs.append(
                Job(
                    study=st.name,
                    seed=seed,
                    scenario=st.scenario(seed, horizon),
                    run_dir=str(sdir / f"seed_{seed}"),
                    figure_path=str(sdir / "figure.png") if first else None,
                    diagnostics_path=str(sdir / "diagnostics.png") if first else None,
                    title=st.figure or st.name,
                )
            )
    start = time.perf_counter()
    records = run_jobs(jobs, workers=workers, progress=progress)
    by_study: dict[str, list[dict[str, Any]]] = {}
    for rec in records:
        rec["path"] = os.path.relpath(rec["path"], out)
        by_study.setdefault(rec["study"], []).append(rec)
    report: dict[str, Any] = {
        "robot": PAPER_ROBOT,
        "horizon": horizon,
        "ts": jobs[0].scenario.ts if jobs else 1e-3,
        "substep": jobs[0].scenario.substep if jobs else 1e-4,
        "n_seeds": n_seeds,
        "windows": {k: list(v) if v else None for k, v in table_windows(horizon).items()},
        "lost_error": LOST_ERROR,
        "studies": [],
    }
    for st in chosen:
        recs = by_study.get(st.name, [])
        nv = recs[0]["nv"] if recs else 0
        report["studies"].append(
            {
                "name": st.name,
                "figure": st.figure,
                "controller": st.controller,
                "reference": st.reference,
                "case": st.case,
                "seeds": list(st.seeds),
                "nv": nv,
                "figure_png": f"{st.name}/figure.png",
                "diagnostics_png": f"{st.name}/diagnostics.png",
                "runs": recs,
                "summary": summarize_study(recs, nv),
            }
        )
    report["animation"] = None
    if animation and ANIMATION_STUDY in by_study:
        rec = by_study[ANIMATION_STUDY][0]
        try:
            path = export_animation(out / rec["path"], out / ANIMATION_FILE, fps=fps)
        except SmnnPinError as err:  # e.g. meshcat missing: the studies and the table still stand
            path = None
            report["animation_note"] = f"animation not written: {err}"
        else:
            if path is None:
                report["animation_note"] = "smnn_pin.viz.export_html is not available: no animation written"
        report["animation"] = ANIMATION_FILE if path is not None else None
    report["practical"] = (
        _run_practical(out, horizon, practical_seeds, practical_conditions, workers) if practical else None
    )
    report["wall_time_s"] = time.perf_counter() - start
    report["workers"] = max(1, min(workers or os.cpu_count() or 1, len(jobs)))
    write_json(out / "results.json", report)
    (out / "results.md").write_text(full_markdown(report))
    return report


def full_markdown(report: dict[str, Any]) -> str:
    """``results.md``: the paper's table, then the practical-SMNN table when it ran."""
    text = results_markdown(report)
    if report.get("practical"):
        text += "\n" + _practical_markdown(report["practical"])
    return text


def _run_practical(
    out: Path, horizon: float, seeds: Sequence[int], conditions: Sequence[str] | None, workers: int | None
) -> dict[str, Any]:
    """The practical-SMNN section: its table, records and (for a full horizon) its figure."""
    from . import practical_study as ps

    pdir = out / "practical"
    pdir.mkdir(parents=True, exist_ok=True)
    conds = tuple(conditions or ps.TABLE_CONDITIONS)
    table, rows, records = ps.practical_table(
        conditions=conds,
        seeds=tuple(seeds),
        workers=max(1, workers or os.cpu_count() or 1),
        horizon=horizon,
    )
    (pdir / "table.md").write_text(table + "\n")
    figure = None
    if horizon >= 7.1:  # the figure zooms on the torque over [7, 7.1] s
        figure = os.path.relpath(ps.practical_figure(pdir / "practical_smnn.png"), out)
    return {
        "conditions": list(conds),
        "seeds": list(seeds),
        "table": table,
        "rows": rows,
        "records": records,
        "figure": figure,
    }


def _practical_markdown(section: dict[str, Any]) -> str:
    listed = ", ".join(str(s) for s in section["seeds"])
    seeds = f"seed {listed}" if len(section["seeds"]) == 1 else f"seeds {listed}"
    lines = [
        "## Practical SMNN at 250 N m: CT, literal SMNN, practical SMNN",
        "",
        f"Worst run over Cases 1-2, sinusoid and triangle, {seeds}; joint 1 / joint 2.",
        "",
        section["table"],
    ]
    if section["figure"]:
        lines += ["", f"![practical SMNN]({section['figure']})"]
    return "\n".join(lines) + "\n"


def docs_figures(report: dict[str, Any], out: Path | str, docs: Path | str, colors: int = 128) -> list[Path]:
    """Compact copies (palette PNG) of the paper figures' PNGs, for the README.

    Writes ``docs/<study>.png`` for the studies with a paper figure and
    ``docs/<study>_diagnostics.png`` for the animated SMNN study.

    Args:
        report: The report of :func:`run_paper`.
        out: Its output folder.
        docs: Folder to write the copies to.
        colors: Palette size of the copies.

    Returns:
        The paths written.
    """
    from PIL import Image

    out, docs = Path(out), Path(docs)
    docs.mkdir(parents=True, exist_ok=True)
    written = []
    for st in report["studies"]:
        sources = []
        if st["figure"]:
            sources.append((out / st["figure_png"], docs / f"{st['name']}.png"))
        if st["name"] == ANIMATION_STUDY:
            sources.append((out / st["diagnostics_png"], docs / f"{st['name']}_diagnostics.png"))
        for src, dst in sources:
            with Image.open(src) as im:
                im.convert("RGB").quantize(colors=colors, method=Image.Quantize.MEDIANCUT).save(
                    dst, optimize=True
                )
            written.append(dst)
    return written


# --------------------------------------------------------------------- CLI
def add_cli(subparsers: Any) -> None:
    """Add ``smnn-pin paper``."""
    p = subparsers.add_parser(
        "paper",
        help="reproduce the paper's Figs 4-11 and its comparison table",
        description="Run the paper's studies in parallel; write figures, runs and results.md/json to --out.",
    )
    add_arguments(p)
    p.set_defaults(func=cmd_paper)


def add_arguments(p: argparse.ArgumentParser, out: str = "out/paper") -> None:
    """The flags of ``smnn-pin paper`` (shared with the experiments/ scripts)."""
    p.add_argument("--out", default=out, help=f"output folder (default: {out})")
    p.add_argument("--horizon", type=float, default=10.0, help="final time [s] (default: 10, the paper's)")
    p.add_argument("--seeds", type=int, default=5, help="seeds of the NN-alone studies (default: 5)")
    p.add_argument("--workers", type=int, default=None, help="worker processes (default: all cores)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-animation", action="store_true", help="skip the HTML animation")
    p.add_argument(
        "--no-practical", action="store_true", help="skip the practical-SMNN comparison (64 runs)"
    )
    p.add_argument(
        "--docs", default=None, help="also write compact copies of the figures here (e.g. docs/paper)"
    )


def cmd_paper(args: argparse.Namespace, references: Sequence[str] | None = None) -> int:
    """``smnn-pin paper``: run, write, print the table."""
    out = Path(args.out)
    report = run_paper(
        out,
        horizon=args.horizon,
        n_seeds=args.seeds,
        workers=args.workers,
        references=references,
        progress=not args.no_progress,
        animation=not args.no_animation,
        practical=not args.no_practical,
    )
    print(full_markdown(report))
    n_fig = sum(1 for st in report["studies"] if (out / st["figure_png"]).exists())
    print(
        f"wrote {n_fig} study figures and diagnostics under {out}/<study>/, {out / 'results.md'}, "
        f"{out / 'results.json'}"
    )
    if report["animation"]:
        print(f"wrote {out / report['animation']}")
    elif "animation_note" in report:
        print(report["animation_note"])
    if args.docs:
        paths = docs_figures(report, out, args.docs)
        print(f"wrote {len(paths)} compact figures to {args.docs}")
    practical = report.get("practical")
    extra = f" + {len(practical['records'])} practical-SMNN runs" if practical else ""
    n_runs = sum(len(s["runs"]) for s in report["studies"])
    workers = f"{report['workers']} worker{'s' if report['workers'] != 1 else ''}"
    wall = report["wall_time_s"]
    print(f"{len(report['studies'])} studies, {n_runs} runs{extra} on {workers} in {wall:.1f} s")
    return 0
