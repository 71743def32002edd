"""Long runs in constant memory (issue 33): peak RSS and wall time of streamed runs and views.

Each figure is one child process, measured by the kernel (``os.wait4``: its peak resident
set and its time), on UR5 with ``smnn:practical`` at Ts = 1 ms:

* ``smnn-pin run`` at a short and a long horizon: peak RSS (target: long <= 1.2 x short);
* the same scenario through the in-memory path (``ControlLoop(scenario).run`` then
  ``save_result``) and through the streaming recorder (``ControlLoop(scenario, out=...)``)
  at one horizon, in pairs run in turn (in memory, streamed, in memory, ...) as the load of
  a shared machine drifts: the wall-time ratio of each pair and their median (target:
  streamed within 5 % of in-memory);
* ``smnn-pin view --html`` of the short and the long record: peak RSS (target: the long
  one <= 1.5 x the short run's; the viewer's own cost, meshcat and the meshes, is already
  over that on the short record, so the ratio of the two views is printed too);
* the recorder's file format: 600 000 rows of 60 doubles (a 600 s UR5 record) written by the
  recorder (``.npy`` parts, appended with ``write()``) and through
  ``numpy.lib.format.open_memmap``: wall and peak RSS (mapped pages count as resident).

Prints the figures, the CPU and the load; asserts nothing.

    .venv/bin/python benchmarks/bench_memory.py [--short 10] [--long 600] [--wall-horizon 60]
        [--pairs 3] [--only runs,views,wall,format]
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

FLAGS = ["--robot", "ur5", "--controller", "smnn:practical"]

IN_MEMORY = """
import sys
from smnn_pin import ControlLoop, Scenario
from smnn_pin.results import save_result
loop = ControlLoop(Scenario(robot="ur5", controller="smnn:practical", horizon=float(sys.argv[1])))
save_result(loop.run(loop.make_plant()), sys.argv[2])
"""

STREAMED = """
import sys
from smnn_pin import ControlLoop, Scenario
scenario = Scenario(robot="ur5", controller="smnn:practical", horizon=float(sys.argv[1]))
loop = ControlLoop(scenario, out=sys.argv[2])
loop.run(loop.make_plant())
"""


WRITE_PARTS = """
import sys, numpy as np
from smnn_pin.loop.recorder import Recorder
block = {"x": np.ones((4096, 60))}
with Recorder(sys.argv[1], {"x": (60,)}, chunk=4096) as rec:
    for _ in range(600_000 // 4096):
        rec.append(block)
"""

WRITE_MEMMAP = """
import sys, numpy as np
from numpy.lib.format import open_memmap
n = (600_000 // 4096) * 4096
out = open_memmap(sys.argv[1] + ".npy", mode="w+", dtype=float, shape=(n, 60))
block = np.ones((4096, 60))
for k in range(0, n, 4096):
    out[k : k + 4096] = block
out.flush()
del out
"""


def measure(argv: list[str]) -> tuple[float, float, float]:
    """Run ``argv``; its (wall [s], CPU [s], peak RSS [MB])."""
    start = time.perf_counter()
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - start
    err = proc.stderr.read().decode() if proc.stderr else ""
    code = os.waitstatus_to_exitcode(status)
    if code not in (0, 1):
        how = f"signal {-code}" if code < 0 else f"exit {code}"
        raise SystemExit(f"{' '.join(argv)} failed ({how}):\n{err}")
    return wall, usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024.0


def cpu_name() -> str:
    """The CPU's model name (Linux), else the platform's."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def main() -> None:
    """Measure and print."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--short", type=float, default=10.0, help="short horizon [s]")
    parser.add_argument("--long", type=float, default=600.0, help="long horizon [s]")
    parser.add_argument(
        "--wall-horizon", type=float, default=60.0, help="horizon of the wall-time comparison [s]"
    )
    parser.add_argument("--pairs", type=int, default=3, help="wall-time pairs (in memory, streamed)")
    parser.add_argument(
        "--only", default="runs,views,wall,format", help="which figures, comma-separated (views need runs)"
    )
    args = parser.parse_args()
    only = set(args.only.split(","))
    py = sys.executable
    cli = [py, "-m", "smnn_pin.cli"]
    print(f"CPU: {cpu_name()} ({os.cpu_count()} logical), load before: {os.getloadavg()}")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        rows = []
        for h in (args.short, args.long) if "runs" in only else ():
            wall, cpu, rss = measure(
                [*cli, "run", *FLAGS, "--horizon", f"{h:g}", "--out", str(out / f"run{h:g}")]
            )
            size = (out / f"run{h:g}" / "trajectory.npz").stat().st_size / 1e6
            rows.append((f"smnn-pin run, {h:g} s", wall, cpu, rss, f"{size:.1f} MB npz"))
        for h in (args.short, args.long) if "views" in only else ():
            html = out / f"view{h:g}.html"
            wall, cpu, rss = measure([*cli, "view", str(out / f"run{h:g}"), "--html", str(html)])
            rows.append(
                (
                    f"smnn-pin view --html, {h:g} s record",
                    wall,
                    cpu,
                    rss,
                    f"{html.stat().st_size / 1e6:.1f} MB html",
                )
            )
        ratios = []
        for i in range(args.pairs if "wall" in only else 0):
            pair = {}
            for name, code in (("in memory", IN_MEMORY), ("streamed", STREAMED)):
                wall, cpu, rss = measure([py, "-c", code, f"{args.wall_horizon:g}", str(out / f"{name}{i}")])
                pair[name] = wall
                rows.append((f"{name}, {args.wall_horizon:g} s (pair {i + 1})", wall, cpu, rss, ""))
            ratios.append(pair["streamed"] / pair["in memory"])
        formats = (("recorder (.npy parts, write())", WRITE_PARTS), ("open_memmap", WRITE_MEMMAP))
        for name, code in formats if "format" in only else ():
            wall, cpu, rss = measure([py, "-c", code, str(out / name.split()[0])])
            rows.append((f"format: {name}, 288 MB", wall, cpu, rss, ""))
    print(f"{'what':44s} {'wall [s]':>9s} {'CPU [s]':>9s} {'peak RSS [MB]':>14s}")
    for what, wall, cpu, rss, note in rows:
        print(f"{what:44s} {wall:9.2f} {cpu:9.2f} {rss:14.1f}  {note}")
    if "runs" in only:
        short_rss, long_rss = rows[0][3], rows[1][3]
        print(f"peak RSS {args.long:g} s / {args.short:g} s run: {long_rss / short_rss:.2f} (target <= 1.2)")
    if {"runs", "views"} <= only:
        view_short, view_long = rows[2][3], rows[3][3]
        print(
            f"peak RSS view --html of {args.long:g} s / {args.short:g} s run: {view_long / short_rss:.2f}"
            " (target <= 1.5)"
        )
        print(f"peak RSS view --html of {args.long:g} s / of {args.short:g} s: {view_long / view_short:.2f}")
    if ratios:
        print(
            f"wall streamed / in memory at {args.wall_horizon:g} s, per pair "
            f"{' '.join(f'{r:.3f}' for r in ratios)}: median {statistics.median(ratios):.3f} (target <= 1.05)"
        )
    print(f"load after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
