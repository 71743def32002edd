"""Runs side by side (``smnn-pin compare DIR DIR...``): one table row per run and their errors over time.

The table's numbers are read from each run's ``metrics.json``, never
recomputed: per phase (the intervals between the payload and disturbance
times; every phase after the first, or the only one) the RMS over joints of
each joint's RMS error (:func:`smnn_pin.metrics.pooled`); the largest |e|; the
worst joint's peak torque and chattering over its limit
(:func:`smnn_pin.metrics.worst_share`); the wall time; and the last phase's RMS
over the first run's. Runs of different robots, references or horizons are
refused unless forced, and a forced table says so.
"""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
from matplotlib.figure import Figure

from ..exceptions import ConfigurationError
from ..metrics import pooled, worst_share
from ..plots import drawing, event_lines, fixed_layout, plot_line, save_figure
from .facts import RunFacts, gains_text, run_facts
from .saved import SavedRun, load_run

#: What must agree between compared runs (unless forced).
SAME = ("robot", "reference", "horizon")


@dataclass(frozen=True)
class Comparison:
    """Runs side by side.

    Attributes:
        runs: The runs, in the order named (the first is the ratio's reference).
        columns: The table's columns.
        rows: One per run, column -> value (a number, a string, or None: not known).
        differences: What differs between runs compared anyway (``--force``); empty otherwise.
        facts: Each run's joint names and limits.
    """

    runs: list[SavedRun]
    columns: list[str]
    rows: list[dict[str, Any]]
    differences: list[str]
    facts: list[RunFacts]


def _robot(config: Mapping[str, Any]) -> str:
    model = config.get("model")
    if isinstance(model, dict) and model.get("source"):
        return str(model["source"])
    return str(config.get("robot", (config.get("scenario") or {}).get("robot", "?")))


def _aspect(config: Mapping[str, Any], what: str) -> str:
    """A run's robot, reference or horizon, as comparable text."""
    if what == "robot":
        return _robot(config)
    if what == "horizon":
        return f"{float(config.get('horizon', math.nan)):g} s"
    return json.dumps(config.get("reference"), sort_keys=True)


def differences(runs: Sequence[SavedRun]) -> list[str]:
    """One sentence per aspect of :data:`SAME` in which a run differs from the first."""
    first = runs[0]
    out = []
    for what in SAME:
        base = _aspect(first.metrics["config"], what)
        for run in runs[1:]:
            other = _aspect(run.metrics["config"], what)
            if other != base:
                if what == "reference":
                    out.append(f'reference: "{run.name}" tracks another reference than "{first.name}"')
                else:
                    out.append(f'{what}: "{first.name}" has {base}, "{run.name}" {other}')
                break
    return out


def _phase_columns(metrics: Mapping[str, Any]) -> list[tuple[float, float]]:
    phases = [(float(p["t0"]), float(p["t1"])) for p in metrics["phases"]]
    return phases[1:] if len(phases) > 1 else phases


def _phase_label(t0: float, t1: float, last: bool) -> str:
    return f"rms e [{t0:g}, {t1:g}{']' if last else ')'}"


def _phase_rms(metrics: Mapping[str, Any], t0: float, t1: float) -> float | None:
    for p in metrics["phases"]:
        if abs(float(p["t0"]) - t0) < 1e-9 and abs(float(p["t1"]) - t1) < 1e-9:
            return pooled(p["rms_error"])
    return None


def _max_error(metrics: Mapping[str, Any]) -> float | None:
    vals = [x for p in metrics["phases"] for x in p["max_abs_error"] if x is not None]
    return max(vals) if vals else None


def compare_runs(paths: Sequence[str | Path], force: bool = False) -> Comparison:
    """Read the runs and build their table.

    Args:
        paths: Run folders (at least one); the first is the ratio's reference.
        force: Compare runs that differ in robot, reference or horizon (the table says so).

    Raises:
        ConfigurationError: A folder without a run, or runs that differ (without ``force``),
            each as one line naming the folder or the difference.
    """
    if not paths:
        raise ConfigurationError("compare needs at least one run folder")
    runs = [load_run(p) for p in paths]
    diff = differences(runs)
    if diff and not force:
        raise ConfigurationError(
            f"Runs differ in {diff[0]}; compare runs of one robot, reference and horizon, or add --force"
        )
    phases = _phase_columns(runs[0].metrics)
    labels = [_phase_label(t0, t1, i == len(phases) - 1) for i, (t0, t1) in enumerate(phases)]
    ratio = f"{labels[-1]} / {runs[0].name}"
    columns = [
        "run",
        "controller",
        "gains",
        *labels,
        "max |e|",
        "peak torque / limit",
        "chattering / limit",
        "wall time [s]",
        ratio,
        "note",
    ]
    rows = []
    all_facts = [run_facts(run.metrics["config"], run.result.nv) for run in runs]
    for run, facts in zip(runs, all_facts):
        m, cfg = run.metrics, run.metrics["config"]
        row: dict[str, Any] = {"run": run.name, "controller": facts.controller, "gains": gains_text(cfg)}
        for label, (t0, t1) in zip(labels, phases):
            row[label] = _phase_rms(m, t0, t1)
        row["max |e|"] = _max_error(m)
        known = bool(np.all(np.isfinite(facts.limits)))
        row["peak torque / limit"] = worst_share(m["peak_torque"], facts.limits) if known else None
        row["chattering / limit"] = worst_share(m["chattering"], facts.limits) if known else None
        row["wall time [s]"] = m.get("wall_time_s")
        notes = [f"diverged at {m['t_end']:g} s"] if m.get("diverged") else []
        if diff:
            notes.append("compared with --force: " + "; ".join(diff))
        row["note"] = ", ".join(notes)
        rows.append(row)
    base = rows[0][labels[-1]]
    for row in rows:
        value = row[labels[-1]]
        row[ratio] = value / base if value is not None and base else None
    return Comparison(runs, columns, rows, diff, all_facts)


def _text(value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.3g}"
    return str(value)


def table_markdown(comp: Comparison) -> str:
    """The table as Markdown (numbers to 3 digits), with a line saying if it was forced."""
    head = "| " + " | ".join(comp.columns) + " |"
    rule = "|" + "|".join("---" for _ in comp.columns) + "|"
    body = ["| " + " | ".join(_text(row[c]) for c in comp.columns) + " |" for row in comp.rows]
    lines = [head.replace("|e|", "\\|e\\|"), rule, *body]
    if comp.differences:
        lines = [
            "Compared with --force although the runs differ in " + "; ".join(comp.differences),
            "",
            *lines,
        ]
    return "\n".join(lines) + "\n"


def table_csv(comp: Comparison) -> str:
    """The table as CSV (numbers in full, empty: not known)."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=comp.columns, lineterminator="\n")
    writer.writeheader()
    for row in comp.rows:
        writer.writerow(
            {
                c: "" if row[c] is None else (repr(row[c]) if isinstance(row[c], float) else row[c])
                for c in comp.columns
            }
        )
    return buf.getvalue()


def compare_figure(comp: Comparison, width: float = 12.0, panel_height: float = 2.0) -> Figure:
    """|e_j| over time, one panel per joint, one line per run, on a log axis, events marked."""
    first = comp.runs[0]
    nv = first.result.nv
    names = comp.facts[0].joint_names
    fig = Figure(figsize=(width, panel_height * nv + 1.0), layout="constrained")
    axes = fig.subplots(nv, 1, sharex=True, squeeze=False)[:, 0]
    events = sorted({(float(t), str(label)) for run in comp.runs for t, label in run.result.events})
    horizon = max(float(run.result.t[-1]) for run in comp.runs if len(run.result.t))
    for j, ax in enumerate(axes):
        for run in comp.runs:
            res = run.result
            if j < res.nv:
                err = np.abs(res.e[:, j])
                plot_line(ax, res.t, np.where(err > 0, err, np.nan), linewidth=0.9, label=run.name)
        ax.set_yscale("log")
        ax.set_ylabel("|e| [rad]")
        ax.set_title(f"tracking error at {names[j]}", fontsize=10, y=1.0)
        ax.grid(True, which="major", alpha=0.3)
        event_lines(ax, events, label=j == 0)
        ax.set_xlim(0.0, horizon)
    axes[0].legend(loc="lower right", fontsize=8, framealpha=0.85, ncol=min(4, len(comp.runs)))
    axes[-1].set_xlabel("time [s]")
    title = "Compared: " + ", ".join(f"{r['run']} ({r['controller']})" for r in comp.rows)
    if comp.differences:
        title += "\nforced although they differ in " + "; ".join(comp.differences)
    fig.suptitle(title, fontsize=11)
    return fig


def write_comparison(comp: Comparison, out: str | Path) -> list[Path]:
    """Write ``compare.md`` (table and figure), ``compare.csv`` and ``compare.png`` into ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    with drawing():
        png = save_figure(fixed_layout(compare_figure(comp)), out / "compare.png")
    md = out / "compare.md"
    md.write_text("# Runs compared\n\n" + table_markdown(comp) + f"\n![errors over time]({png.name})\n")
    csv_path = out / "compare.csv"
    csv_path.write_text(table_csv(comp))
    return [md, csv_path, png]
