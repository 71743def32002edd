"""A zoo run's table numbers (:func:`table_row`) and the comparisons with CT (:func:`compare_to_ct`).

Each row is compared with CT at the paper's lam = 12 (``vs_ct``, ``status``) and, when the zoo
ran that column, with CT at the practical SMNN's lam (``vs_ct_lam``: the same bandwidth as the
practical SMNN, the fair baseline).
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from ...metrics import pooled, worst_share
from .spec import CT_LAM

__all__ = ["compare_to_ct", "pooled", "table_row"]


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
        "rms_torque_ratio": worst_share(metrics["rms_torque"], limit),
        "peak_torque_ratio": worst_share(metrics["peak_torque"], limit),
        "chattering_ratio": worst_share(metrics["chattering"], limit),
        "eps_final": metrics.get("eps_final"),
        "diverged": bool(metrics["diverged"]),
        "t_end": metrics["t_end"],
        "wall_time_s": metrics["wall_time_s"],
    }


def _ratios_to(row: dict[str, Any], ref: dict[str, Any] | None) -> list[float | None]:
    """ref_rms / rms per phase after the payload (None where either is missing or zero)."""
    ratios: list[float | None] = []
    for i in (i for i, (t0, _) in enumerate(row["phases"]) if t0 >= 2.0 - 1e-9):
        mine = row["rms_error"][i]
        base = None if ref is None or i >= len(ref["rms_error"]) else ref["rms_error"][i]
        ratios.append(None if mine is None or base is None or mine == 0 else base / mine)
    return ratios


def compare_to_ct(rows: list[dict[str, Any]]) -> None:
    """Add ``vs_ct`` (ct_rms / rms per phase after the payload) and ``status`` to each zoo row, in place.

    With the CT column at the practical SMNN's lam, every other row also gets ``vs_ct_lam`` (that
    column's rms / rms per phase after the payload).
    """
    ct = {(r["robot"], r["case"], r.get("plant")): r for r in rows if r["controller"] == "ct"}
    fair = {(r["robot"], r["case"], r.get("plant")): r for r in rows if r["controller"] == CT_LAM}
    for row in rows:  # each plant's runs against CT on that plant
        where = (row["robot"], row["case"], row.get("plant"))
        ratios = _ratios_to(row, ct.get(where))
        row["vs_ct"] = ratios
        if where in fair and row["controller"] != CT_LAM:
            row["vs_ct_lam"] = _ratios_to(row, fair[where])
        if row["diverged"]:
            row["status"] = f"diverged at {row['t_end']:.2f} s"
        elif row["controller"] == "ct":
            row["status"] = "baseline"
        elif ratios and all(r is not None and r > 1.0 for r in ratios):
            row["status"] = "beats CT"
        else:
            row["status"] = "loses to CT"


#: The controllers a real arm can run that the practical SMNN is measured against (``vs_best``).
FIELD = ("ct", "smc", "slotine-li")


def compare_to_field(rows: list[dict[str, Any]], key: str = "practical") -> None:
    """Add ``vs_best`` to each ``key`` row, in place: per phase after the payload, best / its RMS error.

    The best is the smallest RMS error of :data:`FIELD` (their defaults: CT at lam = 12) on the
    same robot, case and plant, among
    the runs that did not diverge; > 1: the row beats the best of them.
    """
    field: dict[tuple[Any, ...], list[dict[str, Any]]] = {}
    for r in rows:
        if r["controller"] in FIELD and not r["diverged"]:
            field.setdefault((r["robot"], r["case"], r.get("plant")), []).append(r)
    for row in rows:
        if row["controller"] != key:
            continue
        others = field.get((row["robot"], row["case"], row.get("plant")), [])
        ratios: list[float | None] = []
        for i, (t0, _) in enumerate(row["phases"]):
            if t0 < 2.0 - 1e-9:
                continue
            mine = row["rms_error"][i]
            base = [o["rms_error"][i] for o in others if i < len(o["rms_error"]) and o["rms_error"][i]]
            ratios.append(None if not mine or not base or row["diverged"] else min(base) / mine)
        row["vs_best"] = ratios
