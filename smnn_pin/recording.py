"""A run recorded to its folder as it goes: :class:`RunRecording`.

The controller side of one member hands it each window of samples
(:class:`~smnn_pin.loop.windowed.WindowedSide`); it adds what is computed from them (the
end effector's path for a Cartesian motion), keeps the samples taken, and gives them to a
:class:`~smnn_pin.loop.recorder.Recorder` whose sink computes the metrics on the fly
(:class:`~smnn_pin.stream_metrics.StreamMetrics`, every sample). :meth:`RunRecording.close`
writes the run's ``trajectory.npz`` (built from the recorder's parts, which it then removes)
and ``metrics.json`` — after the whole horizon, or over the part that ran when the run was
interrupted (``"interrupted": {"signal": "SIGINT", "t": ...}``).
"""

from __future__ import annotations

import json
import shutil
import signal
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from .json_files import clean_json, write_json
from .loop.recorder import Recorder
from .loop.result import ARRAY_FIELDS
from .loop.windowed import WindowedSide
from .stream_metrics import StreamMetrics
from .trajectory_file import RECORD_JSON, write_npz

__all__ = ["RunRecording"]

#: Extra logs of a window: ``extra(t (m,), q (m, nq)) -> name -> (m, ...)``.
ExtraLogs = Callable[[np.ndarray, np.ndarray], Mapping[str, np.ndarray]]


class RunRecording:
    """A run's records streamed to ``out`` (see the module docstring).

    Args:
        out: The run's output folder.
        config: The run's configuration (the metrics' phases; the record's ``config``).
        nq: The robot's configuration size.
        nv: The robot's velocity size.
        log_shapes: The controller's logs recorded (name -> shape of one sample).
        rows: Rows per chunk (a window of the side).
        every: Keep one sample in ``every`` in ``trajectory.npz``; the metrics use all.
        extra: Logs computed from each window's t and q (e.g. the end effector's path), with
            ``extra_shapes`` (name -> shape of one sample).
        write_behind: The recorder writes each chunk from a thread of its own (see
            :class:`~smnn_pin.loop.recorder.Recorder`).
    """

    def __init__(
        self,
        out: Path | str,
        config: dict[str, Any],
        nq: int,
        nv: int,
        log_shapes: Mapping[str, tuple[int, ...]],
        *,
        rows: int,
        every: int = 1,
        extra: ExtraLogs | None = None,
        extra_shapes: Mapping[str, tuple[int, ...]] | None = None,
        write_behind: bool = False,
    ):
        self.out = Path(out)
        self.config = config
        self.every = int(every)
        self.extra = extra
        shapes: dict[str, tuple[int, ...]] = {name: (nv,) for name in ARRAY_FIELDS}
        shapes.update(t=(), q=(nq,))
        for name, shape in {**log_shapes, **(extra_shapes or {})}.items():
            shapes[f"log_{name}"] = tuple(shape)
        self.recorder = Recorder(self.out, shapes, chunk=rows, every=self.every, write_behind=write_behind)
        self.metrics = StreamMetrics(config, nv)
        self.recorder.sinks.append(self.metrics)
        self.written: dict[str, Any] | None = None
        # what a reader of the parts needs if the process dies before close() (a SIGKILL)
        stopped = "the run stopped before its record was closed (killed?)"
        record = {
            "config": config,
            "events": [],
            "meta": {"diverged": True, "divergence": stopped, "wall_time_s": 0.0},
        }
        write_json(self.recorder.folder / RECORD_JSON, record)

    def spill(self, side: WindowedSide, k0: int, rows: int, taken: np.ndarray | None = None) -> None:
        """Record the window's first ``rows`` samples of member 0 (those ``taken``, when given).

        The samples after the member's last kept one (it diverged) are dropped.
        """
        rows = max(0, min(rows, int(side.last[0]) - k0 + 1))
        if rows == 0:
            return
        keep: slice | np.ndarray = slice(0, rows)
        if taken is not None and not taken[:rows].all():
            keep = np.flatnonzero(taken[:rows])
        t = side.t_arr[keep]
        block = {"t": t, "q": side.q_log[keep, 0], "v": side.v_log[keep, 0]}
        for name, ref in zip(("qd", "qm", "dqm", "ddqm"), side.refs):
            block[name] = ref[keep, 0]
        block.update(e=side.e_log[keep, 0], tau=side.tau_log[keep, 0], tau_cmd=side.cmd_log[keep, 0])
        for name, arr in side.logs.items():
            block[f"log_{name}"] = arr[keep, 0]
        if self.extra is not None:
            for name, arr in self.extra(t, block["q"]).items():
                block[f"log_{name}"] = arr
        self.recorder.append(block)

    def close(
        self,
        *,
        events: list[tuple[float, str]],
        diverged: bool,
        divergence: str | None,
        wall_time_s: float,
        config: dict[str, Any] | None = None,
        interrupted: tuple[int, float] | None = None,
    ) -> dict[str, Any]:
        """Write ``trajectory.npz`` and ``metrics.json`` (once; again: the same metrics).

        Args:
            events: The events recorded.
            diverged: The run stopped early.
            divergence: Why, or None.
            wall_time_s: The loop's wall-clock time [s].
            config: The run's final configuration (default: the one given at the start).
            interrupted: (signal number, time of the last sample taken [s]) when a signal
                stopped the run.

        Returns:
            The metrics written.
        """
        if self.written is not None:
            return self.written
        self.recorder.close()
        config = self.config if config is None else config
        metrics = self.metrics.metrics(
            events=events, diverged=diverged, divergence=divergence, wall_time_s=wall_time_s, config=config
        )
        metrics["record"] = {
            "every": self.every,
            "samples": self.recorder.rows,
            "kept": self.recorder.kept,
            "metrics_from": "every sample"
            if self.every == 1
            else f"every sample, not only the {self.every}th",
        }
        meta: dict[str, Any] = {"diverged": diverged, "divergence": divergence, "wall_time_s": wall_time_s}
        if interrupted is not None:
            signum, t = interrupted
            metrics["interrupted"] = meta["interrupted"] = {"signal": signal.Signals(signum).name, "t": t}
        extras = {
            "config": np.array(json.dumps(clean_json(config))),
            "events": np.array(json.dumps(events)),
            "meta": np.array(json.dumps(clean_json(meta))),
        }
        write_npz(self.out / "trajectory.npz", self.recorder.folder, extras)
        shutil.rmtree(self.recorder.folder, ignore_errors=True)
        write_json(self.out / "metrics.json", metrics)
        self.written = metrics
        return metrics
