"""The figures of one run: ``tracking``, ``torque`` and (SMNN family) ``diagnostics``.

``smnn-pin run`` writes them next to ``metrics.json`` (``--no-plots`` skips
them), and ``smnn-pin plot DIR`` draws them again from a saved run:

* ``tracking``: the paper's layout (:func:`smnn_pin.plots.tracking_figure`), one
  row per joint, the response against q_m and q_d, and the error;
* ``torque``: the torque per joint with its effort limit and its chattering in
  each panel's title (:func:`smnn_pin.plots.torque_figure`);
* ``diagnostics``, for the SMNN family: S, the adaptive bound eps, the NN's output
  and its weight norms (:func:`smnn_pin.plots.diagnostics_figure`).

Every panel marks the payload and disturbance times, and the joints carry
their URDF names. The figures are bare :class:`~matplotlib.figure.Figure`
objects (no pyplot: no display, nothing global to close), rendered by Agg.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

from matplotlib.figure import Figure

from ..exceptions import ConfigurationError
from ..loop import SimulationResult
from ..metrics import window
from ..plots import (
    DPI,
    diagnostics_figure,
    drawing,
    fixed_layout,
    save_figure,
    torque_figure,
    tracking_figure,
)
from ..robot import Robot
from .facts import RunFacts, run_facts

#: The figures of a run, in drawing order (file ``<name>.<format>``).
FIGURES = ("tracking", "torque", "diagnostics")

#: The file formats ``plot --format`` writes.
FORMATS = ("png", "svg", "pdf")

#: The diagnostics panels of a run's figure (its torque is in ``torque``).
DIAGNOSTICS = ("S", "eps", "nn", "norms")


def parse_window(text: str) -> tuple[float, float]:
    """``"T0:T1"`` (either side may be empty: ``":4"``, ``"2:"``) -> (t0, t1) in [s].

    Raises:
        ConfigurationError: Not two numbers around a colon, or t0 >= t1.
    """
    left, sep, right = text.partition(":")
    try:
        if not sep:
            raise ValueError
        t0 = float(left) if left.strip() else 0.0
        t1 = float(right) if right.strip() else math.inf
    except ValueError:
        raise ConfigurationError(f'--window must be T0:T1 in seconds (e.g. "2:6"), got "{text}"') from None
    if math.isnan(t0) or math.isnan(t1) or not t0 < t1:
        raise ConfigurationError(f"--window T0:T1 needs T0 < T1, got {text}")
    return t0, t1


def window_result(result: SimulationResult, t0: float, t1: float) -> SimulationResult:
    """The samples of ``result`` in [t0, t1] (events there; a divergence only if inside).

    Raises:
        ConfigurationError: No sample of the run lies in the window.
    """
    mask = window(result.t, t0, t1, closed=True)
    if not mask.any():
        end = float(result.t[-1]) if len(result.t) else 0.0
        raise ConfigurationError(f"--window {t0:g}:{t1:g} holds no sample of the run (0 to {end:g} s)")
    arrays = {name: getattr(result, name)[mask] for name in result.arrays}
    logs = {k: v[mask] for k, v in result.logs.items()}
    events = [(t, label) for t, label in result.events if t0 <= t <= t1]
    inside = result.diverged and t1 >= float(result.t[-1])
    return replace(
        result,
        **arrays,
        logs=logs,
        events=events,
        diverged=inside,
        divergence=result.divergence if inside else None,
    )


def run_figures(
    result: SimulationResult,
    facts: RunFacts | None = None,
    *,
    time_window: tuple[float, float] | None = None,
    robot: Robot | None = None,
) -> dict[str, Figure]:
    """The run's figures, name -> figure (``diagnostics`` only for the SMNN family).

    Args:
        result: The run (a partial, diverged run is drawn up to where it stopped).
        facts: Joint names, units and limits (default: from the run's record, see
            :func:`~smnn_pin.figures.facts.run_facts`).
        time_window: Draw only the samples from t0 to t1 in [s] (t1 may be inf: to the end).
        robot: The run's nominal robot, if at hand (saves rebuilding it for ``facts``).

    Returns:
        ``tracking``, ``torque`` and maybe ``diagnostics``, in :data:`FIGURES` order.
    """
    facts = facts or run_facts(result.config, result.nv, robot)
    xlim = None
    if time_window is not None:
        result = window_result(result, *time_window)
        xlim = (max(time_window[0], 0.0), min(time_window[1], float(result.t[-1])))
        if xlim[0] >= xlim[1]:  # a window of one sample
            xlim = None
    names = list(facts.joint_names)
    figs = {
        "tracking": tracking_figure(result, joint_names=names, units=list(facts.units), xlim=xlim),
        "torque": torque_figure(result, limits=facts.limits, joint_names=names, xlim=xlim),
    }
    if facts.smnn_family and any(k in result.logs for k in ("S", "eps", "nn")):
        figs["diagnostics"] = diagnostics_figure(result, joint_names=names, panels=DIAGNOSTICS, xlim=xlim)
    return figs


def write_run_figures(
    result: SimulationResult,
    out: str | Path,
    *,
    fmt: str = "png",
    time_window: tuple[float, float] | None = None,
    facts: RunFacts | None = None,
    robot: Robot | None = None,
    dpi: int = DPI,
) -> list[Path]:
    """Draw :func:`run_figures` into ``out/<name>.<fmt>``; return the files written.

    Raises:
        ConfigurationError: An unknown format, or a window without samples.
    """
    if fmt not in FORMATS:
        raise ConfigurationError(f'Unknown figure format "{fmt}": valid are {", ".join(FORMATS)}')
    paths = []
    with drawing():
        figs = run_figures(result, facts, time_window=time_window, robot=robot)
        for name, fig in figs.items():
            fixed_layout(fig)  # one drawing pass: the run's figures cost < 1 s
            paths.append(save_figure(fig, Path(out) / f"{name}.{fmt}", dpi=dpi, fmt=fmt))
    return paths
