"""The run's report as an HTML fragment: its figures (embedded PNGs) and its metrics table.

``smnn-pin view DIR --html`` puts it under the animation
(:func:`smnn_pin.viz.export_html`'s ``report``), so the page stays one
self-contained file: the figures are ``data:`` URIs, nothing is fetched.
"""

from __future__ import annotations

import base64
import html
import io
from typing import Any, Mapping

import numpy as np

from ..loop import SimulationResult
from ..plots import DPI, drawing, fixed_layout, write_figure
from .facts import RunFacts, gains_text, run_facts
from .run_figures import run_figures

#: The fragment's outer element's id (tests and styles find it by it).
REPORT_ID = "smnn-report"

_STYLE = f"""
<style>
#{REPORT_ID} {{font: 14px sans-serif; color: #222; padding: 12px 20px; background: #fff}}
#{REPORT_ID} img {{display: block; max-width: 100%; margin: 8px 0 18px}}
#{REPORT_ID} table {{border-collapse: collapse; margin: 8px 0 18px}}
#{REPORT_ID} th, #{REPORT_ID} td {{border: 1px solid #bbb; padding: 3px 8px; text-align: right}}
#{REPORT_ID} th:first-child, #{REPORT_ID} td:first-child {{text-align: left}}
</style>
"""


def _num(x: Any) -> str:
    return "-" if x is None or (isinstance(x, float) and not np.isfinite(x)) else f"{float(x):.3g}"


def metrics_table(metrics: Mapping[str, Any], facts: RunFacts) -> str:
    """The run's ``metrics.json`` as an HTML table: one row per joint.

    Columns: the RMS error of each phase, the largest |e|, the RMS and peak torque,
    the chattering (mean |tau_k - tau_k-1|) and the torque limit, as recorded.
    """
    phases = metrics["phases"]
    heads = [
        f"rms e [{p['t0']:g}, {p['t1']:g}{']' if i == len(phases) - 1 else ')'}" for i, p in enumerate(phases)
    ]
    heads += ["max |e|", "rms torque [N m]", "peak torque [N m]", "chattering [N m]", "torque limit [N m]"]
    rows = []
    for j, name in enumerate(facts.joint_names):
        cells = [p["rms_error"][j] for p in phases]
        cells.append(
            max((p["max_abs_error"][j] for p in phases if p["max_abs_error"][j] is not None), default=None)
        )
        cells += [
            metrics[k][j] if j < len(metrics[k]) else None
            for k in ("rms_torque", "peak_torque", "chattering")
        ]
        cells.append(facts.limits[j])
        unit = facts.units[j]
        rows.append(
            f"<tr><td>{html.escape(name)} [{unit}]</td>"
            + "".join(f"<td>{_num(c)}</td>" for c in cells)
            + "</tr>"
        )
    head = "<tr><th>joint</th>" + "".join(f"<th>{html.escape(h)}</th>" for h in heads) + "</tr>"
    return f'<table class="smnn-metrics">{head}{"".join(rows)}</table>'


def _png(fig: Any) -> str:
    buf = io.BytesIO()
    write_figure(fixed_layout(fig), buf, dpi=DPI)
    return base64.b64encode(buf.getvalue()).decode("ascii")


def report_html(result: SimulationResult, metrics: Mapping[str, Any], facts: RunFacts | None = None) -> str:
    """The report fragment: a summary line, the metrics table and the run's figures.

    Args:
        result: The run.
        metrics: Its metrics (its ``metrics.json``, or :func:`smnn_pin.metrics.compute_metrics`).
        facts: Joint names and limits (default: from the record).

    Returns:
        HTML (a ``<section id="smnn-report">`` and its style) to put before ``</body>``.
    """
    facts = facts or run_facts(result.config, result.nv)
    summary = (
        f"{facts.robot} · {facts.controller} ({gains_text(result.config)}) · "
        f"wall time {_num(metrics.get('wall_time_s'))} s"
    )
    if metrics.get("diverged"):
        summary += f" · DIVERGED at {_num(metrics.get('t_end'))} s: {metrics.get('divergence')}"
    events = ", ".join(f"{label} at {t:g} s" for t, label in result.events) or "none"
    parts = [
        _STYLE,
        f'<section id="{REPORT_ID}">',
        "<h2>What the run did</h2>",
        f"<p>{html.escape(summary)}<br>events: {html.escape(events)}</p>",
        "<h3>Metrics (metrics.json)</h3>",
        metrics_table(metrics, facts),
    ]
    if facts.note:
        parts.append(f"<p>note: {html.escape(facts.note)}</p>")
    with drawing():
        for name, fig in run_figures(result, facts).items():
            parts.append(f"<h3>{name}</h3>")
            parts.append(f'<img class="smnn-figure" alt="{name}" src="data:image/png;base64,{_png(fig)}">')
    parts.append("</section>")
    return "\n".join(parts) + "\n"
