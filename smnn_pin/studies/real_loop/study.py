"""The real-loop study's run: the tunes, then every setting; ``real_loop.md`` and ``real_loop.json``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any, Sequence

from ...exceptions import ConfigurationError, SmnnPinError
from ...plants.interface import INTERFACES, interface_fields
from ...results import check_writable, write_json
from ..pool import run_pool
from ..tune import CHATTERING_BOUND, ROBUSTNESS_BOUND
from .setting import CASES, NOMINAL_ARMATURE, PLANT_ERROR, ROBOTS, SEEDS, SENSOR, run_setting
from .table import format_markdown
from .tunes import (
    OBJECTIVE,
    SAMPLER_SEED,
    TUNE_BATCH,
    TUNE_CASE,
    TUNE_SEED,
    TUNE_TRIALS,
    TUNED,
    run_tune,
    tuned_options,
)


def _setting(job: tuple[tuple[str, str, int, int, float], dict[str, Any]]) -> dict[str, Any]:
    return run_setting(*job)


def run_tunes(
    tunes: Path,
    robots: Sequence[str],
    interfaces: Sequence[str],
    horizon: float,
    trials: int = TUNE_TRIALS,
    workers: int = 1,
) -> list[dict[str, Any]]:
    """Every baseline's tune on every arm and interface (interface by interface), or their saved records."""
    jobs = [
        (r, i, c, float(horizon), int(trials), str(tunes)) for i in interfaces for r in robots for c in TUNED
    ]
    return run_pool(run_tune, jobs, workers=workers)


def run_study(
    out: Path,
    robots: Sequence[str] = ROBOTS,
    interfaces: Sequence[str] = tuple(INTERFACES),
    cases: Sequence[int] = CASES,
    seeds: Sequence[int] = SEEDS,
    horizon: float = 10.0,
    workers: int = 1,
    tunes: Path | None = None,
    trials: int = TUNE_TRIALS,
    tunes_only: bool = False,
) -> dict[str, Any]:
    """Run the tunes (``tunes``: their folder; None: no tuned columns), then every setting.

    Writes ``real_loop.md`` and ``real_loop.json`` into ``out`` (with ``tunes_only``: the tunes only).
    """
    for name in interfaces:
        interface_fields(name)
    if not horizon > 2.0:
        raise ConfigurationError(f"horizon must be > 2 s (the payload comes at 2 s), got {horizon}")
    if isinstance(trials, bool) or not isinstance(trials, int) or trials < 1:
        raise ConfigurationError(f"trials must be an integer >= 1, got {trials!r}")
    check_writable(out)
    records = [] if tunes is None else run_tunes(tunes, robots, interfaces, horizon, trials, workers)
    settings: dict[str, Any] = {
        "interfaces": list(interfaces),
        "cases": list(cases),
        "robots": list(robots),
        "seeds": list(seeds),
        "horizon": horizon,
        "plant_error": PLANT_ERROR,
        "nominal_armature": NOMINAL_ARMATURE,
        "sensor": SENSOR,
    }
    if tunes is not None:
        settings["tune"] = {
            "trials": trials,
            "case": TUNE_CASE,
            "seed": TUNE_SEED,
            "batch": TUNE_BATCH,
            "sampler_seed": SAMPLER_SEED,
            "objective": OBJECTIVE,
            "robustness_bound": ROBUSTNESS_BOUND,
            "chattering_bound": CHATTERING_BOUND,
            "folder": str(tunes),
        }
    if tunes_only:
        return {"settings": settings, "rows": [], "tunes": records}
    options = tuned_options(records)
    jobs = [
        ((r, i, c, s, float(horizon)), options.get((r, i), {}))
        for i in interfaces
        for c in cases
        for r in robots
        for s in seeds
    ]
    rows = run_pool(_setting, jobs, workers=workers)
    summary = {"settings": settings, "rows": rows, "tunes": records}
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "real_loop.json", summary)
    (out / "real_loop.md").write_text(format_markdown(rows, settings, records) + "\n")
    return summary


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m smnn_pin.studies.real_loop``: bad input exits 2 with one line."""
    p = argparse.ArgumentParser(
        prog="python -m smnn_pin.studies.real_loop",
        description="On a real loop: the practical SMNN where a real arm's interface runs it.",
    )
    p.add_argument("--out", type=Path, default=Path("out/real_loop"))
    p.add_argument("--robots", nargs="+", default=list(ROBOTS))
    p.add_argument("--interfaces", nargs="+", default=list(INTERFACES))
    p.add_argument("--cases", nargs="+", type=int, default=list(CASES))
    p.add_argument("--seeds", nargs="+", type=int, default=list(SEEDS))
    p.add_argument("--horizon", type=float, default=10.0)
    p.add_argument("--workers", type=int, default=1)
    p.add_argument(
        "--tunes", type=Path, default=None, help="the tunes' folder (default: OUT/tunes); read when saved"
    )
    p.add_argument("--no-tunes", action="store_true", help="no tuned columns (no tunes run)")
    p.add_argument(
        "--tune-trials", type=int, default=TUNE_TRIALS, help=f"trials per tune (default {TUNE_TRIALS})"
    )
    p.add_argument("--tunes-only", action="store_true", help="run (or read) the tunes, no study runs")
    a = p.parse_args(argv)
    tunes = None if a.no_tunes else (a.tunes or a.out / "tunes")
    try:
        summary = run_study(
            a.out,
            a.robots,
            a.interfaces,
            a.cases,
            a.seeds,
            a.horizon,
            a.workers,
            tunes,
            a.tune_trials,
            a.tunes_only,
        )
    except SmnnPinError as err:
        print(f"real_loop: error: {err}", file=sys.stderr)
        return 2
    if a.tunes_only:
        for rec in summary["tunes"]:
            cfg = rec["config"]
            print(cfg["interface"], cfg["robot"], cfg["controller"], rec["options"], rec["counts"])
    else:
        print(format_markdown(summary["rows"], summary["settings"], summary["tunes"]))
    return 0
