"""Cost of a run's figures (issue 34): what ``smnn-pin run`` adds for tracking, torque, diagnostics PNGs.

A 10 s UR5 run of ``smnn:practical`` (three figures) and of CT (two) is simulated once;
then its figures are drawn and written as PNG, as ``run`` does (the joint names and limits
looked up from the record included), ``--repeat`` times. Prints the median and the best wall
and CPU time [s] per controller next to the target of 1 s (on a loaded machine the wall
clock also counts the time the scheduler gave to others: the process's CPU time is what it
cost itself), the CPU and the load before and after; asserts nothing.

    .venv/bin/python benchmarks/bench_plots.py [--horizon 10] [--repeat 5]
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path

from smnn_pin import Scenario, run
from smnn_pin.figures import write_run_figures

TARGET_S = 1.0
CONTROLLERS = ("smnn:practical", "ct")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--horizon", type=float, default=10.0, help="simulated time of the run [s]")
    parser.add_argument("--robot", default="ur5")
    parser.add_argument("--repeat", type=int, default=5, help="draws per controller")
    args = parser.parse_args()
    print(
        f"figures of a {args.horizon:g} s {args.robot} run (PNG, Agg), {args.repeat} draws, "
        f"{platform.processor() or platform.machine()} ({os.cpu_count()} logical), "
        f"load average {' '.join(f'{x:.1f}' for x in os.getloadavg())}"
    )
    print(
        f"{'controller':<16} {'figures':>7} {'wall median':>12} {'best':>6} {'cpu median':>11} {'best':>6}"
        f"  target <= {TARGET_S:g} s"
    )
    with tempfile.TemporaryDirectory() as tmp:
        for controller in CONTROLLERS:
            result = run(Scenario(robot=args.robot, controller=controller, horizon=args.horizon))
            write_run_figures(result, Path(tmp) / "warm-up", dpi=20)  # imports, fonts, the robot's files
            walls, cpus = [], []
            n = 0
            for _ in range(args.repeat):
                w0, c0 = time.perf_counter(), time.process_time()
                n = len(write_run_figures(result, Path(tmp) / controller.replace(":", "_")))
                walls.append(time.perf_counter() - w0)
                cpus.append(time.process_time() - c0)
            wall, cpu = statistics.median(walls), statistics.median(cpus)
            verdict = "ok" if wall <= TARGET_S else ("ok (cpu)" if cpu <= TARGET_S else "OVER")
            print(
                f"{controller:<16} {n:>7} {wall:>12.3f} {min(walls):>6.3f} {cpu:>11.3f} {min(cpus):>6.3f}"
                f"  {verdict}"
            )
    print(f"load average after: {' '.join(f'{x:.1f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
