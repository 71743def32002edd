"""A run's table row from its metrics.

:func:`phase_bounds` cuts a run into the table's phases (at the payload and
disturbance times inside the horizon) and :func:`make_row` turns the run's
per-phase and whole-run metrics into its row: axis values, controller, seed,
mode, the per-phase and whole-run errors, torque, chattering, eps at the end,
divergence and wall time, over joints and per joint, and for a Cartesian path
the end-effector position errors (the columns are listed in
:mod:`smnn_pin.studies.sweep`).
"""

from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np

from ...scenario import Scenario
from .spec import Run


def phase_bounds(scenario: Scenario) -> list[float]:
    """The table's phases: 0, the payload and disturbance times inside the horizon, the horizon."""
    times = {float(t) for t in (scenario.payload_time, scenario.disturbance_time) if t is not None}
    inner = sorted(t for t in times if 0.0 < t < scenario.horizon)
    return [0.0, *inner, float(scenario.horizon)]


def _num(x: Any) -> float:
    return float("nan") if x is None else float(x)


def _rms_over(values: Sequence[float]) -> float:
    arr = np.array([_num(v) for v in values])
    return float(np.sqrt(np.mean(arr**2))) if arr.size else float("nan")


def _max_over(values: Sequence[float]) -> float:
    arr = np.array([_num(v) for v in values])
    return float(np.max(arr)) if arr.size and not np.all(np.isnan(arr)) else float("nan")


def make_row(run: Run, metrics: Mapping[str, Any], whole: Mapping[str, Any], mode: str) -> dict[str, Any]:
    """The table row of a run from its metrics.

    Args:
        run: The run.
        metrics: :func:`~smnn_pin.metrics.compute_metrics` with the run's
            :func:`phase_bounds`.
        whole: The same with the whole run as one phase (``[0, horizon]``).
        mode: ``batch`` or ``single`` (how it was run).

    Returns:
        Column name -> value (see :mod:`smnn_pin.studies.sweep`).
    """
    sc = run.scenario
    row: dict[str, Any] = {"run": run.run}
    row.update(run.values)
    row.setdefault("controller", sc.controller)
    row.setdefault("seed", sc.seed)
    row["mode"] = mode
    row["phases"] = "|".join(f"{p['t0']:g}-{p['t1']:g}" for p in metrics["phases"])
    for i, ph in enumerate(metrics["phases"]):
        row[f"rms_e_p{i}"] = _rms_over(ph["rms_error"])
        row[f"max_e_p{i}"] = _max_over(ph["max_abs_error"])
    whole_phase = whole["phases"][0]
    row["rms_e"] = _rms_over(whole_phase["rms_error"])
    row["max_e"] = _max_over(whole_phase["max_abs_error"])
    if "ee_rms_error" in whole_phase:  # a Cartesian path: the end effector's position error [m]
        for i, ph in enumerate(metrics["phases"]):
            row[f"ee_rms_p{i}"], row[f"ee_max_p{i}"] = _num(ph["ee_rms_error"]), _num(ph["ee_max_error"])
        row["ee_rms"], row["ee_max"] = _num(whole_phase["ee_rms_error"]), _num(whole_phase["ee_max_error"])
    row["rms_tau"] = _rms_over(metrics["rms_torque"])
    row["peak_tau"] = _max_over(metrics["peak_torque"])
    chat = [_num(c) for c in metrics["chattering"]]
    row["chattering"] = float(np.mean(chat)) if chat else float("nan")
    row["eps_end"] = float(metrics["eps_final"]) if "eps_final" in metrics else float("nan")
    row["diverged"] = bool(metrics["diverged"])
    row["divergence"] = metrics["divergence"] or ""
    row["t_end"] = float(metrics["t_end"])
    for i, ph in enumerate(metrics["phases"]):
        for j, (r, m) in enumerate(zip(ph["rms_error"], ph["max_abs_error"])):
            row[f"rms_e_p{i}_j{j}"] = _num(r)
            row[f"max_e_p{i}_j{j}"] = _num(m)
    for name, key in (("rms_tau", "rms_torque"), ("peak_tau", "peak_torque"), ("chattering", "chattering")):
        for j, val in enumerate(metrics[key]):
            row[f"{name}_j{j}"] = _num(val)
    row["wall_time_s"] = float(metrics["wall_time_s"])
    return row
