"""The figures the README and the docs quote, with the machine and load they were measured on.

``docs/figures.json`` holds every figure (a wall time, a latency, a ratio, an error): its
value, the command that gives it, the machine it ran on (CPU model from /proc/cpuinfo, the
cores, the 1-minute load average before and after) and the sentences of the pages that quote
it. ``docs/figures.md`` is made from that file (``--page``), and ``tests/test_figures.py``
checks both: the page is what the file makes, and every quoting sentence carries the file's
value, so a number edited by hand in a page fails the test.

Measuring a figure runs its command again (``python benchmarks/figures.py demo latency``),
stores the new value with the machine and load of this run, rewrites the sentences that
quote it and the page (``--out DIR`` keeps the commands' outputs, e.g. the tune's report).
Figures of a study (``measure`` null in the file) are recorded from the study's own run:
run the study, then store what it measured with the load it ran at, either by hand
(``--set ID=VALUE --load L --load-after L2``: the suite time of a CI run, a study's wall
time) or from its output folder (``--tune-study DIR``: ``experiments/tune_study.py``'s
``study.json``, its tune times and, tuned on both cases, its ratios over CT).

    .venv/bin/python benchmarks/figures.py [ID ...] [--out DIR] [--list] [--page]
    .venv/bin/python benchmarks/figures.py --set suite=612 --load 3.1 --load-after 4.0
    .venv/bin/python benchmarks/figures.py --tune-study out/tune_study_both --load 3.1 --load-after 4.0
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import subprocess
import sys
import tempfile
import time
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "docs" / "figures.json"
PAGE = ROOT / "docs" / "figures.md"
NO_SPACE_UNITS = ("x", "%")


def machine() -> dict[str, Any]:
    """CPU model, cores and 1-minute load average of this machine now."""
    cpu = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "load": round(os.getloadavg()[0], 1)}


def number(value: float, figure: dict[str, Any] | None = None) -> str:
    """A number as the pages write it: ``digits`` significant digits (default 3), integers whole
    with thousands separators, ``style`` "sci" as 4.7e-5."""
    figure = figure or {}
    digits = figure.get("digits", 3)
    if figure.get("style") == "sci":
        mantissa, exponent = f"{value:.{digits - 1}e}".split("e")
        return f"{mantissa}e{int(exponent)}"
    if abs(value) >= 10**digits:  # whole, with separators, still ``digits`` significant: 1,730
        return f"{float(f'{value:.{digits}g}'):,.0f}"
    if value == int(value):
        return f"{value:,.0f}"
    return f"{value:.{digits}g}"


def display(figure: dict[str, Any]) -> str:
    """The figure's value (or range) with its unit, as the pages write it."""
    value = figure["value"]
    if value is None:
        return "not measured"
    text = number(value, figure)
    if figure.get("value_max") is not None:
        text += figure.get("range_sep", "-") + number(figure["value_max"], figure)
    unit = figure.get("unit", "")
    if not unit:
        return text
    return f"{text}{unit}" if unit in NO_SPACE_UNITS else f"{text} {unit}"


def quote_text(figure: dict[str, Any], quote: dict[str, str]) -> str:
    """A quoting sentence with the figure's value filled in ({number}: without the unit)."""
    bare = dict(figure, unit="")
    return quote["text"].replace("{value}", display(figure)).replace("{number}", display(bare))


def conditions(figure: dict[str, Any]) -> str:
    """Machine and load of a figure, as the page writes them."""
    m = figure.get("machine")
    if not m:
        return "not recorded"
    load = m.get("load")
    load_text = "load not recorded" if load is None else f"load {load:g}"
    if m.get("load_after") is not None:
        load_text += f" (after: {m['load_after']:g})"
    return f"{m.get('cpu') or 'CPU not recorded'}, {m['cores']} cores, {load_text}"


def render_page(data: dict[str, Any]) -> str:
    """docs/figures.md, made from docs/figures.json."""
    lines = [
        "# Figures and their conditions",
        "",
        "Every wall time, latency and ratio the README and these pages quote, with the command that",
        "gives it and the machine it was measured on: the CPU model, the cores and the 1-minute load",
        "average (before the command; after it in brackets). A wall time on a loaded machine counts",
        "the time other processes took the cores, so compare figures only at a similar load.",
        "",
        "This page is made from `docs/figures.json` by `python benchmarks/figures.py --page`;",
        "`python benchmarks/figures.py ID` measures a figure again and rewrites the sentences that",
        "quote it. `tests/test_figures.py` fails when a page's number differs from the file's.",
        "",
    ]
    for section in data["sections"]:
        lines += [f"## {section['title']}", ""]
        if section.get("text"):
            lines += [section["text"], ""]
        lines += ["| figure | value | from | measured on | date |", "|---|---|---|---|---|"]
        for f in data["figures"]:
            if f["section"] != section["id"]:
                continue
            cond = f.get("conditions")
            what = f["what"] + (f" ({cond})" if cond else "")
            lines.append(
                f"| {what} | {display(f)} | `{f['command']}` "
                f"| {conditions(f)} | {f.get('date') or 'not recorded'} |"
            )
        lines.append("")
    return "\n".join(lines)


def _timed(argv: list[str], cwd: Path) -> float:
    """Wall time of one command [s]; a failing command is an error."""
    start = time.perf_counter()
    proc = subprocess.run(argv, cwd=cwd, capture_output=True, text=True)
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(argv)} failed ({proc.returncode}):\n{proc.stderr[-2000:]}")
    return wall


def _cli() -> list[str]:
    exe = Path(sys.executable).parent / "smnn-pin"
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "smnn_pin.cli"]


def measure_demo(tmp: Path) -> dict[str, float]:
    """``make demo``'s command without the install: ``smnn-pin paper``."""
    return {"demo": _timed([*_cli(), "paper", "--out", str(tmp / "paper"), "--no-progress"], tmp)}


def measure_suite(tmp: Path) -> dict[str, float]:
    """The test suite as ``make test`` runs it (pytest, two processes), without lint and docs."""
    argv = [sys.executable, "-m", "pytest", "-q", "-n", "2", "--dist", "loadscope", "-p", "no:cacheprovider"]
    return {"suite": _timed(argv, ROOT)}


def measure_kernels(tmp: Path) -> dict[str, float]:
    """Compiling ``smnn_pin/_kernels.cpp`` as an install does (``setup.py build_ext``), into ``tmp``."""
    argv = [sys.executable, "setup.py", "-q", "build_ext", "--build-lib", str(tmp / "lib")]
    argv += ["--build-temp", str(tmp / "tmp")]
    return {"kernel_build": _timed(argv, ROOT) / 60.0}


def measure_tune(tmp: Path) -> dict[str, float]:
    """The README's tune command (100 trials, UR5, horizon 4 s): its wall time, and the best
    trial's and the defaults' objective from its ``gains.toml``."""
    argv = [*_cli(), "tune", "--robot", "ur5", "--controller", "smnn:practical", "--trials", "100"]
    wall = _timed([*argv, "--horizon", "4", "--out", str(tmp / "tune"), "--no-progress"], tmp)
    info = tomllib.loads((tmp / "tune" / "gains.toml").read_text(encoding="utf-8"))["tune"]
    return {
        "tune_ur5": wall,
        "tune_ur5_best": info["objective"],
        "tune_ur5_default": info["default_objective"],
    }


def measure_sweep(tmp: Path) -> dict[str, float]:
    """``bench_batch.py``'s last figure: the 100-seed sweep of the paper's SMNN scenario (Case 2,
    h = 0.1 ms, 10 s) on the local executor, and 100 times one of its runs' single-run loop."""
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # as bench_batch.py sets it
    from smnn_pin.batch import RobotCache
    from smnn_pin.loop import simulate
    from smnn_pin.scenario import Scenario
    from smnn_pin.studies.sweep import Sweep, run_sweep

    paper = Scenario(controller="smnn", case=2, horizon=10.0, substep=1e-4)
    built = RobotCache().build(paper)
    parts, timing = (
        (built.plant, built.controller, built.reference),
        {"horizon": paper.horizon, "ts": paper.ts},
    )
    start = time.perf_counter()
    simulate(*parts, substep=paper.substep, **timing)
    loops = 100 * (time.perf_counter() - start)
    start = time.perf_counter()
    run_sweep(Sweep(paper, {"seed": tuple(range(100))}), progress=False)
    return {"sweep_100": time.perf_counter() - start, "sweep_100_loops": loops}


TUTORIALS = {
    "own_urdf": "tutorial_own_urdf",
    "own_motion": "tutorial_own_motion",
    "own_loop": "tutorial_own_loop",
}


def measure_tutorials(tmp: Path) -> dict[str, float]:
    """Wall time of each tutorial script as its page runs it (``--out`` into ``tmp``)."""
    out = {}
    for key, name in TUTORIALS.items():
        script = ROOT / "experiments" / f"{name}.py"
        out[f"tutorial_{key}"] = _timed([sys.executable, str(script), "--out", str(tmp / name)], tmp)
    return out


def measure_latency(tmp: Path) -> dict[str, float]:
    """bench_latency's median CPU time of ``ControlLoop.step`` on UR5 [us], every registered controller."""
    import numpy as np

    from smnn_pin.controllers import REGISTRY

    sys.path.insert(0, str(ROOT / "benchmarks"))
    import bench_latency

    out = {}
    for controller in REGISTRY:
        bench_latency.latencies("ur5", controller, 0.2)  # warm-up, as the benchmark does
        _, cpu, _ = bench_latency.latencies("ur5", controller, 10.0)
        out[f"latency_{controller}"] = float(np.percentile(cpu, 50))
    return out


def _pooled_rms(result: Any, start: float, stop: float) -> float:
    """RMS error over every joint and sample of [start, stop) [rad] (the zoo's pooled metric)."""
    import numpy as np

    window = (result.t >= start) & (result.t < stop)
    return float(np.sqrt(np.mean(result.e[window] ** 2)))


def measure_ratios(tmp: Path) -> dict[str, float]:
    """UR5 Case 1 at the URDF's limits: CT at lam = 12 and 40 against the practical SMNN, on [2, 6)."""
    from smnn_pin import Scenario, run

    def rms(controller: str, **options: Any) -> float:
        options_ = {"controller_options": options, "torque_limit": "urdf"}
        return _pooled_rms(run(Scenario(robot="ur5", controller=controller, **options_)), 2.0, 6.0)

    ct12, ct40, practical = rms("ct"), rms("ct", lam=40.0), rms("smnn:practical")
    return {
        "ur5_ct12": ct12,
        "ur5_ct40": ct40,
        "ur5_practical": practical,
        "ur5_ratio_ct12": ct12 / practical,
        "ur5_ratio_ct40": ct40 / practical,
    }


def measure_mujoco(tmp: Path) -> dict[str, float]:
    """Largest |q_Pinocchio - q_MuJoCo| of the README's UR5 line over 2 s [rad], defaults and rk4."""
    import numpy as np

    from smnn_pin import Scenario, run

    reference = run(Scenario(robot="ur5", horizon=2.0))
    out = {}
    for key, options in (
        ("mujoco_defaults", {}),
        ("mujoco_rk4", {"integrator": "rk4", "contacts": "off", "limits": "off", "dynamics": "off"}),
    ):
        other = run(Scenario(robot="ur5", horizon=2.0, plant="mujoco", mujoco=options))
        out[key] = float(np.abs(reference.q - other.q).max())
    return out


MEASURES: dict[str, Callable[[Path], dict[str, float]]] = {
    "demo": measure_demo,
    "suite": measure_suite,
    "kernels": measure_kernels,
    "tune": measure_tune,
    "sweep": measure_sweep,
    "tutorials": measure_tutorials,
    "latency": measure_latency,
    "ratios": measure_ratios,
    "mujoco": measure_mujoco,
}


def tune_study(folder: Path) -> dict[str, float]:
    """The figures of ``experiments/tune_study.py``'s ``study.json`` in ``folder``.

    Once the six tunes are in, their wall time (the sum of their ``tune_wall_s``) as
    ``tune_study_case2`` or ``tune_study_both`` (by the cases the tunes saw). Tuned on both
    cases, also for UR10 and xarm7 as soon as the arm's practical SMNN is in: its worst ratio
    over CT on the seeds the tune did not see, per case, and CT's error on UR10 Case 1.
    """
    study = json.loads((folder / "study.json").read_text(encoding="utf-8"))
    tunes = [e for entry in study.values() for k, e in entry.items() if k != "ct"]
    cases = {tuple(e["tune_cases"]) for e in tunes}
    if len(cases) != 1:
        raise SystemExit(f"{folder}/study.json: expected tunes on the same cases, found {cases or 'none'}")
    seen = cases.pop()
    out = {}
    if len(tunes) == 6:
        out["tune_study_both" if seen == (1, 2) else "tune_study_case2"] = sum(
            e["tune_wall_s"] for e in tunes
        )
    if seen != (1, 2):
        return out
    for robot in ("ur10", "xarm7"):
        if "smnn:practical" not in study.get(robot, {}):
            continue
        ct, tuned = study[robot]["ct"]["eval"], study[robot]["smnn:practical"]["tuned"]
        for case in (1, 2):
            held_out = [k for k in ct if k.startswith(f"case{case}-") and not k.endswith("seed0")]
            out[f"tuned_{robot}_c{case}"] = min(ct[k]["after"] / tuned[k]["after"] for k in held_out)
        if robot == "ur10":
            out["ur10_ct_lost"] = ct["case1-seed0"]["after"]
    return out


def update(data: dict[str, Any], values: dict[str, float], before: dict[str, Any], load_after: float) -> None:
    """Store new values with their machine and rewrite the sentences that quote them."""
    date = datetime.date.today().isoformat()
    by_id = {f["id"]: f for f in data["figures"]}
    unknown = sorted(set(values) - set(by_id))
    if unknown:
        raise SystemExit(f"no figure {unknown} in {DATA.name}; its figures: {', '.join(by_id)}")
    for key, value in values.items():
        f = by_id[key]
        old = [(q["file"], quote_text(f, q)) for q in f.get("quotes", [])]
        f["value"] = float(f"{value:.6g}")  # the pages round it once, to the figure's digits
        f.pop("value_max", None)  # a measurement is one value, never the range of earlier ones
        f.pop("range_sep", None)
        f["machine"] = {**before, "load_after": round(load_after, 1)}
        f["date"] = date
        for (file, old_text), q in zip(old, f.get("quotes", []), strict=True):
            path = ROOT / file
            text = path.read_text(encoding="utf-8")
            if old_text not in text:
                raise SystemExit(f"{file} no longer says {old_text!r}: fix it by hand, then measure again")
            path.write_text(text.replace(old_text, quote_text(f, q)), encoding="utf-8")


def main() -> None:
    """Measure the figures named, then write the data file and the page."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("ids", nargs="*", help=f"measurements to run again: {', '.join(MEASURES)}")
    p.add_argument("--list", action="store_true", help="print the figures and exit")
    p.add_argument("--page", action="store_true", help="only rewrite docs/figures.md from docs/figures.json")
    p.add_argument(
        "--out",
        type=Path,
        help="keep the measured commands' outputs in this folder (default: a temporary one)",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="ID=VALUE",
        help="store a value measured elsewhere, in the figure's unit (--list shows it); needs --load",
    )
    p.add_argument(
        "--tune-study",
        type=Path,
        metavar="DIR",
        help="store the figures of tune_study.py's DIR/study.json (with --load)",
    )
    p.add_argument(
        "--load", type=float, help="1-minute load average when the --set or --tune-study run started"
    )
    p.add_argument("--load-after", type=float, help="... and when it ended")
    args = p.parse_args()
    data = json.loads(DATA.read_text(encoding="utf-8"))
    if args.list:
        for f in data["figures"]:
            print(f"{f['id']:<28} {f['measure'] or '(study)':<10} {display(f):>12}  {conditions(f)}")
        return
    unknown = [i for i in args.ids if i not in MEASURES]
    if unknown:
        p.error(f"unknown measurement {unknown}; choose from {', '.join(MEASURES)}")
    given = recorded(p, args)
    if given:
        update(data, given, {**machine(), "load": args.load}, args.load_after)
        DATA.write_text(json.dumps(data, indent=1, ensure_ascii=False) + "\n", encoding="utf-8")
    for name in args.ids:
        before = machine()
        with tempfile.TemporaryDirectory() as tmp:
            folder = args.out or Path(tmp)
            folder.mkdir(parents=True, exist_ok=True)
            values = MEASURES[name](folder.resolve())
        update(data, values, before, os.getloadavg()[0])
        for key, value in values.items():
            print(f"{key}: {value:.4g} (load {before['load']:g} -> {os.getloadavg()[0]:.1f})")
        DATA.write_text(json.dumps(data, indent=1, ensure_ascii=False) + "\n", encoding="utf-8")
    PAGE.write_text(render_page(data), encoding="utf-8")


def recorded(p: argparse.ArgumentParser, args: argparse.Namespace) -> dict[str, float]:
    """The values given by --set and --tune-study (each needs --load and --load-after)."""
    values: dict[str, float] = {}
    for item in args.set:
        key, _, text = item.partition("=")
        try:
            values[key] = float(text)
        except ValueError:
            p.error(f"--set {item!r}: expected ID=NUMBER")
    if args.tune_study is not None:
        values.update(tune_study(args.tune_study))
    if values and (args.load is None or args.load_after is None):
        p.error(
            "--set and --tune-study need --load and --load-after "
            "(the load average the run started and ended at)"
        )
    return values


if __name__ == "__main__":
    main()
