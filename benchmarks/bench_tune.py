"""Time of a 100-trial tune of the practical SMNN on UR5 against its target (issue 25).

Runs what the issue names, ``smnn-pin tune --robot ur5 --controller smnn:practical
--trials 100 --horizon 4`` (cases 1 and 2, seed 0, every constraint at its default), in a
temporary folder, and prints its wall time next to the target (<= 10 min on 2 cores), the
machine's load average before and after (the wall time counts what other processes took),
the trial counts, and the best trial's objective against the defaults' (the target: the
best beats them). Asserts nothing.

    .venv/bin/python benchmarks/bench_tune.py [--trials 100] [--workers N]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

from smnn_pin.scenario import Scenario
from smnn_pin.studies.tune import tune

TARGET_S = 600.0


def main() -> None:
    """Run the tune once and print its figures."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--trials", type=int, default=100)
    p.add_argument("--workers", type=int, default=None, help="local worker processes (default: the cores)")
    args = p.parse_args()
    base = Scenario(robot="ur5", controller="smnn:practical", horizon=4.0)
    load0 = os.getloadavg()
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        res = tune(base, trials=args.trials, out=os.path.join(tmp, "t"), workers=args.workers, progress=False)
    wall = time.perf_counter() - start
    load1 = os.getloadavg()
    cores = os.cpu_count()
    print(f"tune ur5 smnn:practical, {args.trials} trials, horizon 4 s, cases 1,2, seed 0, {cores} cores")
    print(f"load average (1 min) before {load0[0]:.2f}, after {load1[0]:.2f}")
    k = res.counts
    print(
        f"trials: {res.finished} finished ({k['complete']} complete, {k['feasible']} feasible, "
        f"{k['pruned']} pruned, {k['fail']} failed)"
    )
    print(f"wall time {wall:.1f} s; target <= {TARGET_S:.0f} s: {'met' if wall <= TARGET_S else 'NOT met'}")
    if res.best is None:
        print("best: no feasible trial; target (the best beats the defaults): NOT met")
        return
    best, default = res.best["value"], res.default_value
    verdict = "met" if best < default else "NOT met"
    print(
        f"best trial {res.best['number']}: {best:.4g} rad against the defaults' {default:.4g} "
        f"({default / best:.3g}x); target (the best beats the defaults): {verdict}"
    )


if __name__ == "__main__":
    main()
