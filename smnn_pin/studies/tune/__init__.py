"""Tuning a controller's gains for an arm: ``smnn-pin tune`` and :func:`tune`, with Optuna.

Each controller class declares its tunable gains (``search_space``: range, log or
linear scale; :mod:`smnn_pin.controllers.gains`). :func:`tune` samples that space
with Optuna's TPE sampler, B trials at a time run as one lockstep batch through
the sweep engine (:mod:`smnn_pin.studies.sweep`; locally or on Dask, a batch per
worker), scores them (:mod:`~smnn_pin.studies.tune.objective`: the pooled RMS error
after the payload, constraints on divergence, torque and robustness, pruning),
keeps the study in its folder (resumable) and writes ``gains.toml``,
``trials.parquet``, ``report.md`` with figures and the best and default runs
(:mod:`~smnn_pin.studies.tune.report`).
"""

from __future__ import annotations

from .cli import add_cli, cmd_tune
from .objective import CONSTRAINTS, OBJECTIVES, PhasePruner
from .study import TuneResult, best_trial, tune

__all__ = [
    "CONSTRAINTS",
    "OBJECTIVES",
    "PhasePruner",
    "TuneResult",
    "add_cli",
    "best_trial",
    "cmd_tune",
    "tune",
]
