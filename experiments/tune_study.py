"""Tuning study: tuned against default gains on UR10, xarm7 and Panda, with CT for reference.

Each controller (``smnn:practical``, ``slotine-li``) is tuned on Case 2, seed 0, 10 s, at
the URDF's effort limits (the plant clips, the controller knows them), then run with its
tuned and its default gains on seeds 1 and 2 of Case 2 (seeds the tune did not see) and
on Case 1, seeds 0-2 (a case it did not see), next to CT. Writes ``OUT/study.json`` and
``OUT/study.md`` (the tables of ``docs/studies/tuning.md``).

    python experiments/tune_study.py --out out/tune_study --trials 30
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

from smnn_pin.batch import RobotCache
from smnn_pin.controllers.gains import gains_to_options, read_gains
from smnn_pin.scenario import Scenario
from smnn_pin.studies.sweep import Sweep, run_sweep
from smnn_pin.studies.tune import tune
from smnn_pin.studies.tune.objective import row_value, torque_limits

ROBOTS = ("ur10", "xarm7", "panda")
CONTROLLERS = ("smnn:practical", "slotine-li")
EVAL = {"case": (1, 2), "seed": (0, 1, 2)}


def base(robot: str, controller: str) -> Scenario:
    """The study's scenario: Case 2, 10 s, the URDF's effort limits."""
    return Scenario(robot=robot, controller=controller, case=2, torque_limit="urdf", horizon=10.0)


def evaluate(sc: Scenario, workers: int) -> dict[str, dict[str, float]]:
    """After-payload RMS (and robustness) per case/seed of a scenario's controller and options."""
    result = run_sweep(Sweep(sc, dict(EVAL), robustness=True), workers=workers, progress=False)
    limits = torque_limits(sc, RobotCache().robot(sc))
    out = {}
    for row in result.rows:
        run_sc = sc.with_(case=row["case"], seed=row["seed"])
        key = f"case{row['case']}-seed{row['seed']}"
        out[key] = {
            "after": row_value(row, run_sc, "after") if not row["diverged"] else math.inf,
            "p1": row["rms_e_p1"],
            "p2": row["rms_e_p2"],
            "robustness": row["robustness"],
            # the worst joint's mean |tau_k - tau_k-1| and peak torque over its limit
            "chattering": max(row[f"chattering_j{j}"] / lim for j, lim in enumerate(limits)),
            "peak": max(row[f"peak_tau_j{j}"] / lim for j, lim in enumerate(limits)),
            "diverged": bool(row["diverged"]),
        }
    return out


def main() -> None:
    """Tune, evaluate, write study.json and study.md (resumes what is in --out)."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="out/tune_study")
    p.add_argument("--trials", type=int, default=30)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--robots", default=",".join(ROBOTS))
    p.add_argument("--controllers", default=",".join(CONTROLLERS))
    p.add_argument("--tune-cases", default="2", help="cases the tune sees (default 2; seed 0 always)")
    args = p.parse_args()
    tune_cases = tuple(int(c) for c in args.tune_cases.split(","))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "study.json"
    study = json.loads(path.read_text()) if path.exists() else {}
    for robot in args.robots.split(","):
        entry = study.setdefault(robot, {})
        if "ct" not in entry:
            entry["ct"] = {"eval": evaluate(base(robot, "ct"), args.workers)}
            path.write_text(json.dumps(study, indent=1))
        for controller in args.controllers.split(","):
            if controller in entry:
                continue
            start = time.perf_counter()
            res = tune(
                base(robot, controller),
                trials=args.trials,
                out=out / f"{robot}-{controller.replace(':', '_')}",
                cases=tune_cases,
                seeds=(0,),
                workers=args.workers,
                progress=False,
                resume=True,
            )
            wall = time.perf_counter() - start
            # what the user gets: gains.toml (the defaults' empty [gains] when no trial beat them)
            gains = read_gains(res.paths["gains"])[1] if "gains" in res.paths else {}
            tuned = base(robot, controller).with_(controller_options=gains_to_options(controller, gains))
            entry[controller] = {
                "trials": res.finished,
                "tune_cases": list(tune_cases),
                "counts": res.counts,
                "tune_wall_s": wall,
                "objective": res.best["value"] if res.best else None,
                "defaults_won": res.defaults_won,
                "default_objective": res.default_value,
                "gains": gains,
                "default": evaluate(base(robot, controller), args.workers),
                "tuned": evaluate(tuned, args.workers) if res.best else None,
            }
            path.write_text(json.dumps(study, indent=1))
            print(f"{robot} {controller}: {res.finished} trials in {wall:.0f} s", flush=True)
    (out / "study.md").write_text(markdown(study))
    print(markdown(study))


def _f(x: float | None) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    if math.isinf(x):
        return "lost"
    return f"{x:.3g}"


def seen(study: dict) -> str:
    """The runs the tunes saw (seed 0 of their cases)."""
    cases = sorted({c for e in study.values() for k, v in e.items() if k != "ct" for c in v["tune_cases"]})
    return " and ".join(f"Case {c} seed 0" for c in cases)


def markdown(study: dict) -> str:
    """The study's two tables."""
    lines = [
        "| robot | controller | trials (pruned, failed) | tune time | objective: default -> tuned |",
        "|---|---|---|---|---|",
    ]
    for robot, entry in study.items():
        for c in CONTROLLERS:
            if c not in entry:
                continue
            e = entry[c]
            k = e["counts"]
            lines.append(
                f"| {robot} | `{c}` | {e['trials']} ({k['pruned']}, {k['fail']}) | "
                f"{e['tune_wall_s']:.0f} s | "
                f"{_f(e['default_objective'])} -> {_f(e['objective'])} |"
            )
    lines += [
        "",
        f"RMS error after the payload [rad] per run ({seen(study)}: tuned on; the others: not seen);",
        "in brackets, CT's error divided by the controller's (> 1: better than CT).",
        "",
    ]
    keys = [f"case{c}-seed{s}" for c in EVAL["case"] for s in EVAL["seed"]]
    header = "| robot | controller | " + " | ".join(k.replace("-", " ") for k in keys) + " |"
    lines += [header, "|---|---|" + "---|" * len(keys)]
    for robot, entry in study.items():
        ct = entry["ct"]["eval"]
        lines.append(f"| {robot} | `ct` | " + " | ".join(_f(ct[k]["after"]) for k in keys) + " |")
        for c in CONTROLLERS:
            if c not in entry:
                continue
            for label in ("default", "tuned"):
                ev = entry[c][label]
                if ev is None:
                    continue
                cells = []
                for k in keys:
                    v = ev[k]["after"]
                    ratio = ct[k]["after"] / v if v and math.isfinite(v) else float("nan")
                    cells.append(f"{_f(v)} ({_f(ratio)}x)")
                lines.append(f"| {robot} | `{c}` {label} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "The worst run's chattering (the worst joint's mean |tau_k - tau_k-1| per sample) and peak "
        "torque, as shares of the joint's limit, over the six runs:",
        "",
        "| robot | controller | chattering / limit: default | tuned | peak / limit: default | tuned |",
        "|---|---|---|---|---|---|",
    ]
    for robot, entry in study.items():
        ct = entry["ct"]["eval"]
        worst = {m: max(v[m] for v in ct.values()) for m in ("chattering", "peak")}
        lines.append(f"| {robot} | `ct` | {_f(worst['chattering'])} | | {_f(worst['peak'])} | |")
        for c in CONTROLLERS:
            if c not in entry or entry[c]["tuned"] is None:
                continue
            cells = [
                _f(max(v[m] for v in entry[c][label].values()))
                for m in ("chattering", "peak")
                for label in ("default", "tuned")
            ]
            lines.append(f"| {robot} | `{c}` | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
