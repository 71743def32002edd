"""``smnn-pin tune --dask ADDRESS`` (issue 25): a tune on a Dask cluster reached by its scheduler's address.

The test owns its cluster: a ``distributed.LocalCluster`` on 127.0.0.1 with a random port, two
worker processes of one thread, no dashboard; it is closed at the end and none of its processes
may remain.
"""

from __future__ import annotations

from pathlib import Path

import distributed
import psutil

from smnn_pin.cli import main
from smnn_pin.controllers.gains import read_gains

# the paper's arm, short: payload at 2 s, a coarse RK4 step (CT runs are smooth)
FLAGS = ["--controller", "ct", "--horizon", "2.6", "--substep", "1e-3"]
TRIALS, BATCH = 4, 1


def _trials(out: Path) -> list[dict]:
    import pyarrow.parquet as pq

    return pq.read_table(out / "trials.parquet").to_pylist()


def test_tune_on_a_dask_scheduler_address(tmp_path, capsys):
    me = psutil.Process()
    before = {p.pid for p in me.children(recursive=True)}
    out = tmp_path / "t"
    with distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        scheduler_port=0,
        dashboard_address=None,
    ) as cluster:
        spawned = [p for p in me.children(recursive=True) if p.pid not in before]
        assert spawned  # the cluster's worker processes
        address = cluster.scheduler_address
        assert address.startswith("tcp://127.0.0.1:")
        with distributed.Client(cluster) as client:
            workers = set(client.scheduler_info()["workers"])
            assert len(workers) == 2
            # the scheduler's record of every task any client's workers ran meanwhile
            with distributed.get_task_stream(client=client) as stream:
                code = main(
                    ["tune", *FLAGS, "--trials", str(TRIALS), "--batch", str(BATCH), "--dask", address]
                    + ["--out", str(out), "--no-progress", "--no-figures"]
                )
            captured = capsys.readouterr()
            assert code == 0, captured.err
            ran = [t for t in stream.data if str(t["key"]).startswith("run_piece")]
    rows = _trials(out)
    assert len(rows) == TRIALS and all(r["state"] in ("complete", "pruned") for r in rows)
    assert read_gains(out / "gains.toml")[0] == "ct"
    assert f"{TRIALS} trials" in captured.out
    # every batch ran on the cluster's workers: the default gains' batch and one per trial (batch 1)
    assert len(ran) >= TRIALS + 1
    assert {t["worker"] for t in ran} <= workers
    # and the report says where they ran
    assert f"trials ran on: dask: {address} (2 worker thread(s))." in (out / "report.md").read_text()
    # the cluster closed: none of its processes remain, nor any other this test started, but for
    # this interpreter's multiprocessing resource tracker (one per process, started by the first
    # spawn and reused by every later one; it ends with this process)
    tracker = _resource_tracker_pid()
    _, live = psutil.wait_procs([p for p in spawned if p.pid != tracker], timeout=10)
    assert not live, f"processes left behind: {[p.cmdline() for p in live]}"
    left = [p for p in me.children(recursive=True) if p.pid not in before and p.pid != tracker]
    assert not left, f"processes left behind: {[p.cmdline() for p in left]}"


def _resource_tracker_pid() -> int | None:
    from multiprocessing import resource_tracker

    return getattr(resource_tracker._resource_tracker, "_pid", None)
