"""Figures of a run: the paper's tracking layout and a diagnostics figure.

* :func:`tracking_figure`: one row per joint, (response q vs q_m and q_d |
  tracking error e = q_m - q), laid out like the paper's Figs 4-11 (for the
  two-link arm: (a) joint 1 response, (b) joint 1 error, (c) joint 2 response,
  (d) joint 2 error).
* :func:`diagnostics_figure`: the sliding surface S per joint, the adaptive
  bound eps, the NN's output, the NN parameter norms (when the controller logs
  them) and the applied torque per joint.
* :func:`torque_figure`: the applied torque per joint with its effort limit,
  and the chattering (mean |tau_k - tau_k-1| per sample, over the limit) in
  each panel's title.

All mark the run's events (payload change, disturbance on) with vertical
lines and a divergence with a red line. They build a bare
:class:`~matplotlib.figure.Figure` (no pyplot, so no global figure state and
no display needed; PNGs are rendered by Agg) and ``save_*`` write a PNG.

A signal longer than two samples per pixel column of a figure is drawn from
its :func:`envelope`, the first minimum and maximum of each column: the same
line as every sample would draw (a spike of one sample, chattering and the
band of a relay's torque stay), at a cost and memory bounded by the figure's
width, not by the run's length.
"""

from __future__ import annotations

import gc
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any, Iterator, Mapping, Sequence

import matplotlib
import numpy as np
from matplotlib.axes import Axes
from matplotlib.axis import Ticker
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator, NullFormatter, NullLocator, ScalarFormatter

from .exceptions import ConfigurationError
from .loop import SimulationResult
from .metrics import chattering, worst_share

#: Display names of the registered controllers (others are shown by registry name).
CONTROLLER_LABELS: dict[str, str] = {
    "ct": "Computed torque (Eq. 34)",
    "pd": "PD + gravity",
    "smnn": "SMNN",
    "nn": "NN alone (Us = 0)",
}

CASE_LABELS = {1: "Case 1 (no friction)", 2: "Case 2 (friction)"}

#: Default PNG resolution [dots per inch]; with the default sizes a figure is 1200 x 800 px.
DPI = 100

#: Pixel columns a line's :func:`envelope` resolves: a figure's default width (12 in) at :data:`DPI`,
#: so a panel of any figure here, saved at up to that resolution, gets one min/max pair or more per
#: pixel column.
ENVELOPE_COLUMNS = 1200

_EVENT_STYLE: dict[str, Any] = {"color": "0.35", "linestyle": "--", "linewidth": 1.0}
_DIVERGED_STYLE: dict[str, Any] = {"color": "tab:red", "linestyle": "-", "linewidth": 1.5}
_LIMIT_STYLE: dict[str, Any] = {"color": "tab:red", "linestyle": "-.", "linewidth": 1.0}
# A panel title at a fixed height: matplotlib then skips its search for overlapping top ticks
# (there are none), a quarter of a figure's drawing time.
_TITLE: dict[str, Any] = {"fontsize": 10, "y": 1.0}

#: Panels of :func:`diagnostics_figure`, in drawing order (each drawn if the controller logs it).
DIAGNOSTIC_PANELS = ("S", "eps", "nn", "norms", "torque")


def _scenario(result: SimulationResult) -> dict[str, Any]:
    scen = result.config.get("scenario")
    return scen if isinstance(scen, dict) else {}


def controller_name(result: SimulationResult) -> str:
    """Registry name of the run's controller (``"?"`` if not recorded)."""
    return recorded_controller(result.config)


def recorded_controller(config: Mapping[str, Any]) -> str:
    """Registry name of the controller of a run's configuration (``"?"`` if not recorded)."""
    ctrl = config.get("controller")
    if isinstance(ctrl, dict) and "name" in ctrl:
        return str(ctrl["name"])
    scen = config.get("scenario")
    return str(scen.get("controller", "?")) if isinstance(scen, dict) else "?"


def run_title(result: SimulationResult, prefix: str | None = None) -> str:
    """A title naming controller, case, reference, seed and sampling of a run."""
    scen = _scenario(result)
    name = controller_name(result)
    parts = [CONTROLLER_LABELS.get(name, name)]
    if "case" in scen:
        parts.append(CASE_LABELS.get(int(scen["case"]), f"Case {scen['case']}"))
    ref = result.config.get("reference")
    kind = ref.get("command", {}).get("kind") if isinstance(ref, dict) else scen.get("reference")
    if kind:
        parts.append(f"{kind} reference")
    seed = result.config.get("seed", scen.get("seed"))
    if seed is not None:
        parts.append(f"seed {seed}")
    if "ts" in result.config:
        parts.append(f"Ts = {1e3 * float(result.config['ts']):g} ms")
    title = ", ".join(parts)
    if prefix:
        title = f"{prefix}: {title}"
    if result.diverged:
        title += f"\nDIVERGED at t = {result.t[-1]:.3f} s: {result.divergence}"
    return title


def mark_events(ax: Axes, result: SimulationResult, label: bool = False) -> None:
    """Vertical lines at the run's events (and at a divergence, in red).

    Args:
        ax: Axes to draw on.
        result: The run.
        label: Write the event's label next to its line (top of the axes).
    """
    event_lines(ax, result.events, label)
    if result.diverged and len(result.t):
        ax.axvline(result.t[-1], **_DIVERGED_STYLE)
        if label:
            ax.annotate(
                "diverged ",
                xy=(result.t[-1], 0.0),
                xycoords=("data", "axes fraction"),
                va="bottom",
                ha="right",
                fontsize=8,
                color="tab:red",
            )


def event_lines(ax: Axes, events: Sequence[tuple[float, str]], label: bool = False) -> None:
    """Vertical dashed lines at the (time, label) events, with the label at the top if ``label``."""
    for t, text in events:
        ax.axvline(t, **_EVENT_STYLE)
        if label:
            ax.annotate(
                f" {text}",
                xy=(t, 1.0),
                xycoords=("data", "axes fraction"),
                va="top",
                ha="left",
                fontsize=7,
                color="0.3",
            )


def envelope(t: np.ndarray, y: np.ndarray, columns: int = ENVELOPE_COLUMNS) -> tuple[np.ndarray, np.ndarray]:
    """The samples of the line ``y(t)`` that draw it at ``columns`` pixel columns: per column, min and max.

    Splits the time range into ``columns`` equal columns and keeps, in time order, the
    first sample of each column's minimum and of its maximum, the first and the last
    sample, and every NaN (where the line breaks). Drawn, they give the line every
    sample would: a column's vertical extent is its min to max whatever the order of
    the samples inside, so a spike of one sample and chattering stay visible. A line
    of at most two samples per column is returned as given (the same arrays).

    Args:
        t: Sample times, increasing, shape (n,).
        y: Values, shape (n,).
        columns: Pixel columns to resolve.

    Returns:
        ``(t, y)`` of the kept samples (at most ``2 * columns + 2`` plus the NaNs).
    """
    t, y = np.asarray(t), np.asarray(y)
    n = len(t)
    if n <= 2 * columns or not t[-1] > t[0]:
        return t, y
    cuts = np.searchsorted(t, np.linspace(t[0], t[-1], columns + 1)[1:-1])
    starts = np.unique(np.concatenate(([0], cuts)))
    column = np.zeros(n, dtype=np.intp)
    column[starts[1:]] = 1
    np.cumsum(column, out=column)
    keep = np.isnan(y)
    keep[[0, -1]] = True
    for extreme in (np.fmin.reduceat(y, starts), np.fmax.reduceat(y, starts)):
        hits = np.flatnonzero(y == extreme[column])
        keep[hits[np.r_[True, column[hits[1:]] != column[hits[:-1]]]]] = True
    return t[keep], y[keep]


def plot_line(ax: Axes, t: np.ndarray, y: np.ndarray, **style: Any) -> None:
    """Draw ``y(t)`` on ``ax`` from its :func:`envelope` (keyword arguments: the line's style)."""
    ax.plot(*envelope(t, y), **style)


def _joint_labels(nv: int, joint_names: Sequence[str] | None) -> list[str]:
    if joint_names is None:
        return [f"joint {j + 1}" for j in range(nv)]
    if len(joint_names) != nv:
        raise ConfigurationError(f"Expected {nv} joint names, got {len(joint_names)}: {list(joint_names)}")
    return list(joint_names)


def _units(nv: int, units: str | Sequence[str]) -> list[str]:
    if isinstance(units, str):
        return [units] * nv
    if len(units) != nv:
        raise ConfigurationError(f"Expected {nv} units, got {len(units)}: {list(units)}")
    return list(units)


def _xlim(ax: Axes, result: SimulationResult, xlim: tuple[float, float] | None) -> None:
    """The time range of ``ax`` and of the axes sharing its time axis (set once: each call sets all)."""
    if xlim is None:
        horizon = float(result.config.get("horizon", result.t[-1] if len(result.t) else 1.0))
        xlim = (0.0, horizon)
    ax.set_xlim(*xlim)


def tracking_figure(
    result: SimulationResult,
    *,
    title: str | None = None,
    joint_names: Sequence[str] | None = None,
    units: str | Sequence[str] = "rad",
    width: float = 12.0,
    row_height: float = 3.6,
    xlim: tuple[float, float] | None = None,
) -> Figure:
    """The paper's tracking figure: per joint, response | error.

    Row j holds (left) q_j with the reference-model output q_m,j and the
    command q_d,j, and (right) the tracking error e_j = q_m,j - q_j; panels are
    lettered (a), (b), (c), ... in reading order as in the paper.

    Args:
        result: The run (a partial, diverged run is drawn up to where it stopped).
        title: Figure title prefix (e.g. ``"Fig. 6"``); the run's description follows.
        joint_names: Row labels (default ``joint 1``, ``joint 2``, ...).
        units: Unit of the joint coordinates, one for all or one per joint.
        width: Figure width in [in].
        row_height: Height per joint row in [in].
        xlim: Time axis range [s] (default: 0 to the horizon).

    Returns:
        The figure (not registered with pyplot: nothing to close).

    Raises:
        ConfigurationError: ``joint_names`` or ``units`` of the wrong length.
    """
    nv = result.nv
    names = _joint_labels(nv, joint_names)
    unit = _units(nv, units)
    fig = Figure(figsize=(width, row_height * nv + 0.8), layout="constrained")
    axes = fig.subplots(nv, 2, sharex=True, squeeze=False)
    t = result.t
    letters = "abcdefghijklmnopqrstuvwxyz"
    for j in range(nv):
        ax_r, ax_e = axes[j]
        plot_line(
            ax_r, t, result.qd[:, j], color="0.6", linestyle=":", linewidth=1.2, label="$q_d$ (command)"
        )
        plot_line(ax_r, t, result.qm[:, j], color="tab:blue", linewidth=1.5, label="$q_m$ (reference model)")
        plot_line(
            ax_r, t, result.q[:, j], color="tab:orange", linestyle="--", linewidth=1.3, label="$q$ (joint)"
        )
        ax_r.set_ylabel(f"{names[j]} position [{unit[j]}]")
        plot_line(ax_e, t, result.e[:, j], color="tab:red", linewidth=1.0, label="$e = q_m - q$")
        ax_e.axhline(0.0, color="0.7", linewidth=0.8)
        ax_e.set_ylabel(f"{names[j]} error [{unit[j]}]")
        for k, (ax, what) in enumerate(((ax_r, "tracking response"), (ax_e, "tracking error"))):
            letter = letters[(2 * j + k) % len(letters)]
            ax.set_title(f"({letter}) {what} at {names[j]}", **_TITLE)
            ax.grid(True, alpha=0.3)
            mark_events(ax, result, label=(j == 0))
        if j == 0:
            ax_r.legend(loc="lower left", fontsize=8, framealpha=0.85)
            ax_e.legend(loc="lower left", fontsize=8, framealpha=0.85)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    _xlim(axes[0, 0], result, xlim)
    fig.suptitle(run_title(result, title), fontsize=11)
    return fig


def moving_average(x: np.ndarray, n: int) -> np.ndarray:
    """Centred moving average over ``n`` samples along axis 0 (same length, edges shrink)."""
    if n <= 1 or len(x) < 2:
        return np.array(x, dtype=float)
    kernel = np.ones(n)
    out = np.empty(x.shape, dtype=float)
    flat = x.reshape(len(x), -1)
    res = out.reshape(len(x), -1)
    count = np.convolve(np.ones(len(x)), kernel, mode="same")
    for i in range(flat.shape[1]):
        res[:, i] = np.convolve(flat[:, i], kernel, mode="same") / count
    return out


def diagnostics_figure(
    result: SimulationResult,
    *,
    title: str | None = None,
    joint_names: Sequence[str] | None = None,
    smooth: float = 0.02,
    width: float = 12.0,
    panel_height: float = 2.2,
    panels: Sequence[str] = ("S", "eps", "norms", "torque"),
    xlim: tuple[float, float] | None = None,
) -> Figure:
    """Controller diagnostics: S per joint, eps, the NN's output, NN norms, torque per joint.

    Of the ``panels`` asked for, the signals appear only if the controller logs
    them (``S``, ``eps``, ``nn``, ``norm_W``/``norm_V``/``norm_m``/``norm_s``);
    ``"torque"`` (one panel per joint) always does. A sampled relay's torque is
    a dense bang-bang signal, so each torque panel shows the raw applied torque
    (light) and its moving average over ``smooth`` seconds (dark).

    Args:
        result: The run.
        title: Figure title prefix (e.g. ``"Fig. 6"``).
        joint_names: Joint labels (default ``joint 1``, ...).
        smooth: Moving-average window of the torque's dark line in [s] (0: none).
        width: Figure width in [in].
        panel_height: Height per panel in [in].
        panels: Which of :data:`DIAGNOSTIC_PANELS` to draw (drawn in that order).
        xlim: Time axis range [s] (default: 0 to the horizon).

    Returns:
        The figure.

    Raises:
        ConfigurationError: ``joint_names`` of the wrong length, ``smooth`` < 0, an
            unknown panel, or no panel to draw.
    """
    nv = result.nv
    names = _joint_labels(nv, joint_names)
    if not (np.isfinite(smooth) and smooth >= 0):
        raise ConfigurationError(f"smooth must be a finite window >= 0 [s], got {smooth}")
    unknown = [p for p in panels if p not in DIAGNOSTIC_PANELS]
    if unknown:
        valid = list(DIAGNOSTIC_PANELS)
        raise ConfigurationError(f"Unknown diagnostics panel(s) {unknown}: valid are {valid}")
    logs = result.logs
    norms = [k for k in ("norm_W", "norm_V", "norm_m", "norm_s") if k in logs]
    drawn = [p for p in DIAGNOSTIC_PANELS if p in panels and (p in logs or (p == "norms" and norms))]
    if "torque" in panels:
        drawn += [f"tau{j}" for j in range(nv)]
    if not drawn:
        raise ConfigurationError(f"The run logs none of the diagnostics panels {list(panels)}")
    fig = Figure(figsize=(width, panel_height * len(drawn) + 0.9), layout="constrained")
    axes = fig.subplots(len(drawn), 1, sharex=True, squeeze=False)
    t = result.t
    colors = matplotlib.rcParams["axes.prop_cycle"].by_key()["color"]
    n_avg = _samples(result, smooth)
    for ax, panel in zip(axes[:, 0], drawn):
        if panel in ("S", "nn"):
            s = np.asarray(logs[panel]).reshape(len(t), -1)
            sym = "S" if panel == "S" else "y"
            for j in range(s.shape[1]):
                color = colors[j % len(colors)]
                plot_line(ax, t, s[:, j], linewidth=0.9, color=color, label=f"${sym}$ {names[j]}")
            ax.axhline(0.0, color="0.7", linewidth=0.8)
            if panel == "S":
                ax.set_ylabel("S [rad/s]")
                ax.set_title("sliding surface S = e' + 2 lam e + lam^2 int e  (Eq. 3)", **_TITLE)
            else:
                ax.set_ylabel("y [rad/s^2]")
                same = ", colours as S" if "S" in drawn else ""
                ax.set_title(f"NN output y = W Q(V e) per joint{same} (Eq. 10)", **_TITLE)
        elif panel == "eps":
            plot_line(ax, t, np.ravel(logs["eps"]), color="tab:purple", linewidth=1.3, label="eps")
            ax.set_ylabel("eps [rad/s^2]")
            ax.set_title("adaptive bound of the robust term, eps' = eta5 ||S||_1  (Eq. 22)", **_TITLE)
        elif panel == "norms":
            for i, k in enumerate(norms):
                color = colors[i % len(colors)]
                plot_line(ax, t, np.ravel(logs[k]), linewidth=1.1, color=color, label=f"||{k[5:]}||")
            ax.set_ylabel("norm [-]")
            ax.set_title("NN parameter norms (Eqs. 17-20)", **_TITLE)
        else:
            j = int(panel[3:])
            torque_panel(ax, result, j, names[j], colors[j % len(colors)], n_avg, smooth)
            ax.set_title(f"applied torque at {names[j]}", **_TITLE)
        # eps is one line its title names; the NN output has the colours of S per joint
        legend = panel not in ("eps", "nn") or "S" not in drawn and panel == "nn"
        _finish(ax, result, label=ax is axes[0, 0], legend=legend)
    axes[-1, 0].set_xlabel("time [s]")
    _xlim(axes[0, 0], result, xlim)
    fig.suptitle("Diagnostics: " + run_title(result, title), fontsize=11)
    return fig


def _samples(result: SimulationResult, smooth: float) -> int:
    """Samples in ``smooth`` seconds at the run's period (0 for no smoothing)."""
    t = result.t
    ts = float(result.config.get("ts", t[1] - t[0] if len(t) > 1 else 1.0))
    return int(round(smooth / ts)) if smooth > 0 else 0


def _finish(ax: Axes, result: SimulationResult, label: bool, legend: bool = True) -> None:
    """Grid, legend and the events of one panel."""
    ax.grid(True, alpha=0.3)
    if legend:
        ax.legend(loc="upper right", fontsize=8, framealpha=0.85, ncol=4)
    mark_events(ax, result, label=label)


def torque_panel(
    ax: Axes,
    result: SimulationResult,
    j: int,
    name: str,
    color: str,
    n_avg: int,
    smooth: float,
    ylabel: str | None = None,
) -> None:
    """Joint ``j``'s applied torque (light) and its moving average over ``n_avg`` samples (dark)."""
    tau = result.tau[:, j]
    plot_line(ax, result.t, tau, linewidth=0.5, color=color, alpha=0.45, label=f"tau {name}")
    if n_avg > 1:
        mean = moving_average(tau, n_avg)
        plot_line(ax, result.t, mean, linewidth=1.3, color="black", label=f"mean over {1e3 * smooth:g} ms")
    ax.set_ylabel(ylabel or f"torque {name} [N m]")


def torque_figure(
    result: SimulationResult,
    *,
    limits: Sequence[float] | np.ndarray | None = None,
    title: str | None = None,
    joint_names: Sequence[str] | None = None,
    smooth: float = 0.02,
    width: float = 12.0,
    panel_height: float = 2.2,
    xlim: tuple[float, float] | None = None,
) -> Figure:
    """The applied torque per joint, its effort limit (+-L, dash-dotted) and its chattering.

    Each panel's title gives the joint's chattering, the mean |tau_k - tau_k-1| per
    sample (:func:`smnn_pin.metrics.chattering`) in [N m] and as a share of its
    limit; the figure's title the worst joint's share
    (:func:`smnn_pin.metrics.worst_share`, the zoo's "chattering / limit").

    Args:
        result: The run.
        limits: Effort limit per joint in [N m] (inf or None: none).
        title: Figure title prefix.
        joint_names: Joint labels (default ``joint 1``, ...).
        smooth: Moving-average window of the dark line in [s] (0: none).
        width: Figure width in [in].
        panel_height: Height per panel in [in].
        xlim: Time axis range [s] (default: 0 to the horizon).

    Returns:
        The figure, one panel per joint.

    Raises:
        ConfigurationError: ``joint_names`` or ``limits`` of the wrong length, ``smooth`` < 0.
    """
    nv = result.nv
    names = _joint_labels(nv, joint_names)
    if not (np.isfinite(smooth) and smooth >= 0):
        raise ConfigurationError(f"smooth must be a finite window >= 0 [s], got {smooth}")
    lim = np.full(nv, np.inf) if limits is None else np.array(limits, dtype=float).ravel()
    if lim.shape != (nv,):
        raise ConfigurationError(f"Expected {nv} torque limits, got {lim.size}: {lim.tolist()}")
    chat = chattering(result.tau)
    fig = Figure(figsize=(width, panel_height * nv + 0.9), layout="constrained")
    axes = fig.subplots(nv, 1, sharex=True, squeeze=False)[:, 0]
    colors = matplotlib.rcParams["axes.prop_cycle"].by_key()["color"]
    n_avg = _samples(result, smooth)
    for j, ax in enumerate(axes):
        torque_panel(ax, result, j, names[j], colors[j % len(colors)], n_avg, smooth, ylabel="torque [N m]")
        text = f"applied torque at {names[j]}: chattering {chat[j]:.3g} N m"
        if np.isfinite(lim[j]) and lim[j] > 0:
            ax.axhline(lim[j], label=f"effort limit +-{lim[j]:g} N m", **_LIMIT_STYLE)
            ax.axhline(-lim[j], **_LIMIT_STYLE)
            text += f" = {chat[j] / lim[j]:.3g} of the limit"
        ax.set_title(text, **_TITLE)
        _finish(ax, result, label=j == 0, legend=j == 0)
    axes[-1].set_xlabel("time [s]")
    _xlim(axes[0], result, xlim)
    worst = worst_share(chat, lim) if np.all(np.isfinite(lim)) else None
    head = "Torque: " + run_title(result, title)
    if worst is not None:
        head += f"\nchattering of the worst joint: {worst:.3g} of its limit per sample"
    fig.suptitle(head, fontsize=11)
    return fig


class _InView(MaxNLocator):
    """:class:`~matplotlib.ticker.MaxNLocator`'s ticks inside the view only.

    Matplotlib builds a tick (two lines, a grid line, two labels) for every location
    its locator gives, drawn or not; the plain locator gives one beyond each end.
    """

    def __call__(self) -> Any:
        lo, hi = sorted(self.axis.get_view_interval()) if self.axis else (-np.inf, np.inf)
        pad = 1e-9 * (hi - lo)
        return [x for x in super().__call__() if lo - pad <= x <= hi + pad]


def _grid_without_ticks(ax: Axes) -> None:
    """An inner row of a shared time axis (no tick labels): its x grid as one collection, no ticks."""
    lo, hi = sorted(ax.get_xlim())
    locs = [x for x in ax.xaxis.get_majorticklocs() if lo <= x <= hi]
    grid = ax.xaxis.majorTicks[0].gridline
    ax.xaxis.major = Ticker()  # its own: the shared one locates the bottom row's ticks
    ax.xaxis.set_major_locator(NullLocator())
    ax.xaxis.set_major_formatter(NullFormatter())
    if grid.get_visible():
        lines = LineCollection(
            [[(x, 0.0), (x, 1.0)] for x in locs],
            transform=ax.get_xaxis_transform(),
            colors=[grid.get_color()],
            linewidths=grid.get_linewidth(),
            linestyles=grid.get_linestyle(),
            alpha=grid.get_alpha(),
            zorder=ax.xaxis.get_zorder(),
        )
        ax.add_collection(lines, autolim=False)


def fixed_layout(
    fig: Figure, left: float = 1.0, right: float = 0.2, bottom: float = 0.55, gap: float = 0.5
) -> Figure:
    """Replace a figure's constrained layout by fixed margins in [in] (one drawing pass instead of two).

    Fits the figures of this module: the top margin makes room for the suptitle's
    lines, the column gap for a y label and its ticks, which are kept short and few
    (linear y axes show small and large numbers as a mantissa and a power of ten on
    top, with at most 5 intervals). It also spares matplotlib the tick objects no one
    sees, a third of a figure's drawing: a y axis gets ticks inside its view only, and
    the inner rows of a shared time axis (their tick labels hidden) draw their grid
    lines without ticks, at the time axis's locations when this is called (so call it
    last, before saving). The axis labels sit at fixed distances from their axes.

    Args:
        fig: A figure of this module.
        left: Left margin in [in], also the gap between columns.
        right: Right margin in [in].
        bottom: Bottom margin in [in].
        gap: Height between rows in [in] (a panel title and its pad).

    Returns:
        The same figure.
    """
    width, height = fig.get_size_inches()
    lines = fig.get_suptitle().count("\n") + 1 if fig.get_suptitle() else 0
    top = 0.25 + 0.22 * lines + 0.3
    axes = fig.axes
    rows = max(1, len({round(ax.get_position().y0, 6) for ax in axes}))
    cols = max(1, len({round(ax.get_position().x0, 6) for ax in axes}))
    axes_h = (height - top - bottom - gap * (rows - 1)) / rows
    axes_w = (width - left - right - left * (cols - 1)) / cols
    fig.set_layout_engine(None)
    fig.subplots_adjust(
        left=left / width,
        right=1 - right / width,
        bottom=bottom / height,
        top=1 - top / height,
        hspace=gap / axes_h,
        wspace=left / axes_w,
    )
    for ax in axes:
        if isinstance(ax.yaxis.get_major_formatter(), ScalarFormatter):
            ax.ticklabel_format(axis="y", style="sci", scilimits=(-2, 4))
            ax.yaxis.set_major_locator(_InView(nbins=5))  # fewer ticks to lay out and draw
        # the axis labels at fixed offsets [in]: else matplotlib measures, for each axes, the tick
        # labels of every axes its labels align with
        ax.yaxis.set_label_coords(-0.55 / axes_w, 0.5)  # right of the label: room for 5-digit ticks
        ax.xaxis.set_label_coords(0.5, -0.28 / axes_h)  # top of the label, under the tick labels
        shown = ax.xaxis.get_tick_params()
        if not (shown.get("labelbottom", True) or shown.get("labeltop", False)):
            _grid_without_ticks(ax)
    if lines:
        fig.suptitle(fig.get_suptitle(), y=1 - 0.15 / height, va="top", fontsize=11)
    return fig


@contextmanager
def drawing() -> Iterator[None]:
    """Build and draw figures without the cyclic garbage collector (a tenth of their cost).

    A figure is thousands of small objects (artists, transforms, callbacks) linked in
    cycles; while they are made, Python's collector runs again and again over them and
    over everything the process holds (a run's arrays, the robot's model). Inside this
    block it is off (as it was, after), and the figures' garbage goes at its next run.
    """
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


def write_figure(fig: Figure, target: str | Path | IO[bytes], dpi: int = DPI, fmt: str = "png") -> None:
    """Render a figure into a file or a binary stream as ``fmt`` (PNG by Agg, ``svg``, ``pdf``).

    Glyphs are rendered unhinted (the fonts' hinting programs are a tenth of a figure's
    drawing; at 100 dpi the text looks the same), a PNG at zlib level 1 (a quarter of
    the time of the default 6, for ~5 % more bytes: the figures are flat colour).
    """
    options: dict[str, Any] = {"pil_kwargs": {"compress_level": 1}} if fmt == "png" else {}
    with matplotlib.rc_context({"text.hinting": "no_hinting"}):
        fig.savefig(target, dpi=dpi, format=fmt, **options)


def save_figure(fig: Figure, path: Path | str, dpi: int = DPI, fmt: str = "png") -> Path:
    """Write a figure as PNG (Agg), or ``fmt`` (``svg``, ``pdf``), creating folders; return the path.

    The file appears whole or not at all (written beside it, then renamed), so an
    interrupted run leaves no half-written figure. Drawn by :func:`write_figure`.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    part = path.with_name(path.name + ".part")
    try:
        with drawing():
            write_figure(fig, part, dpi=dpi, fmt=fmt)
        part.replace(path)
    finally:
        part.unlink(missing_ok=True)
    return path


def save_tracking_figure(result: SimulationResult, path: Path | str, dpi: int = DPI, **kwargs: Any) -> Path:
    """:func:`tracking_figure` written to ``path`` (PNG); keyword arguments pass through."""
    return save_figure(tracking_figure(result, **kwargs), path, dpi=dpi)


def save_diagnostics_figure(
    result: SimulationResult, path: Path | str, dpi: int = DPI, **kwargs: Any
) -> Path:
    """:func:`diagnostics_figure` written to ``path`` (PNG); keyword arguments pass through."""
    return save_figure(diagnostics_figure(result, **kwargs), path, dpi=dpi)
