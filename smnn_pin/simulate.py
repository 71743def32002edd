"""The sampled-data closed loop (SPEC "Initial state and sampling").

At each sample t_k = k Ts the controller reads the (measured) state and the
reference, and its torque is held over [t_k, t_k + Ts) (zero-order hold) while
the plant is integrated by RK4 with n = Ts/h substeps. All signals are stored
at the samples, k = 0..N with N = horizon / Ts (the torque at t_N is computed
and logged but not applied).
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from .controllers.base import Controller
from .exceptions import ConfigurationError, ShapeError, SimulationDiverged
from .plant import Plant
from .references import Reference, RefSample, RefTrajectory


class Sensor(Protocol):
    """What the controller measures of the plant state (encoder, filters, noise)."""

    def reset(self) -> None:
        """Forget internal state (filters, previous samples); reseed noise."""

    def measure(self, t: float, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Measured (q, v) at sample time ``t`` from the true state."""

    def config(self) -> dict[str, Any]:
        """Plain-data description, for result files."""


#: The per-sample arrays of a :class:`SimulationResult`, in file order.
ARRAY_FIELDS: tuple[str, ...] = ("t", "q", "v", "qd", "qm", "dqm", "ddqm", "e", "tau", "tau_cmd")


@dataclass(frozen=True)
class SimulationResult:
    """Everything a run produced; arrays are read-only copies.

    Attributes:
        t: Sample times (N+1,) in [s].
        q: Configuration (N+1, nq).
        v: Joint velocity (N+1, nv).
        qd, qm, dqm, ddqm: Command and reference-model outputs (N+1, nv).
        e: Tracking error q_m - q (N+1, nv) (on the manifold for continuous joints).
        tau: Applied torque (N+1, nv) (after the plant's limits).
        tau_cmd: Commanded torque (N+1, nv) (before the plant's limits).
        logs: Controller signals, name -> (N+1, ...).
        events: (time, label) of what happened (payload changes, disturbance on).
        config: Full configuration that produced the run.
        diverged: True if the run was stopped early.
        divergence: Reason when diverged.
        wall_time_s: Wall-clock duration of the loop in [s].
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    qd: np.ndarray
    qm: np.ndarray
    dqm: np.ndarray
    ddqm: np.ndarray
    e: np.ndarray
    tau: np.ndarray
    tau_cmd: np.ndarray
    logs: dict[str, np.ndarray]
    events: list[tuple[float, str]]
    config: dict[str, Any]
    diverged: bool = False
    divergence: str | None = None
    wall_time_s: float = 0.0
    arrays: tuple[str, ...] = field(default=ARRAY_FIELDS, repr=False)

    def __post_init__(self) -> None:
        for name in self.arrays:
            getattr(self, name).setflags(write=False)
        for arr in self.logs.values():
            arr.setflags(write=False)

    @property
    def nv(self) -> int:
        """Number of joints."""
        return int(self.v.shape[1])


def _versions() -> dict[str, str]:
    import matplotlib
    import pinocchio

    from . import __version__

    return {
        "smnn_pin": __version__,
        "pinocchio": pinocchio.__version__,
        "numpy": np.__version__,
        "matplotlib": matplotlib.__version__,
        "python": sys.version.split()[0],
    }


def check_times(horizon: float, ts: float, substep: float) -> tuple[int, int]:
    """Check the time grid; return (N samples after t = 0, RK4 substeps per sample).

    Raises:
        ConfigurationError: A time not > 0, Ts not a multiple of h, or the horizon not of Ts.
    """
    for name, val in (("horizon", horizon), ("ts", ts), ("substep", substep)):
        if not (np.isfinite(val) and val > 0):
            raise ConfigurationError(f"{name} must be > 0 [s], got {val}")
    n_sub = int(round(ts / substep))
    if n_sub < 1 or abs(n_sub * substep - ts) > 1e-9 * ts:
        raise ConfigurationError(f"ts = {ts} s must be an integer multiple of substep = {substep} s")
    n = int(round(horizon / ts))
    if abs(n * ts - horizon) > 1e-9 * horizon:
        raise ConfigurationError(f"horizon = {horizon} s must be an integer multiple of ts = {ts} s")
    return n, n_sub


def simulate(
    plant: Plant,
    controller: Controller,
    reference: Reference | RefTrajectory,
    *,
    horizon: float = 10.0,
    ts: float = 1e-3,
    substep: float = 1e-4,
    q0: np.ndarray | None = None,
    v0: np.ndarray | None = None,
    sensor: Sensor | None = None,
    divergence_limit: float = 1e3,
    extra_config: dict[str, Any] | None = None,
) -> SimulationResult:
    """Run the sampled-data closed loop.

    Args:
        plant: The true system (its robot must match the controller's in size).
        controller: The controller; it is reset first.
        reference: Reference (sampled here) or an already sampled trajectory.
        horizon: Final time in [s].
        ts: Controller period Ts in [s].
        substep: RK4 step h in [s]; Ts must be an integer multiple of h.
        q0: Initial configuration (nq,); default: the configuration of q_m(0).
        v0: Initial velocity (nv,); default zero.
        sensor: Measurement model between plant and controller (default: exact).
        divergence_limit: A state entry or torque whose magnitude exceeds this,
            or any non-finite value, stops the run.
        extra_config: Added to the result's ``config`` (scenario description).

    Returns:
        The result.

    Raises:
        ConfigurationError: Bad times or sizes.
        SimulationDiverged: Non-finite or runaway state; carries the partial result.
    """
    robot = plant.robot
    nv, nq = robot.nv, robot.nq
    if controller.nv != nv:
        raise ConfigurationError(f"Controller has {controller.nv} joints, plant has {nv}")
    n, n_sub = check_times(horizon, ts, substep)

    ref = reference.trajectory(horizon, ts, substep) if isinstance(reference, Reference) else reference
    if ref.qm.shape != (n + 1, nv):
        raise ShapeError("reference", (n + 1, nv), ref.qm.shape)

    q = robot.coords_to_config(ref.qm[0]) if q0 is None else np.array(q0, dtype=float)
    v = np.zeros(nv) if v0 is None else np.array(v0, dtype=float)
    if q.shape != (nq,):
        raise ShapeError("q0", (nq,), q.shape)
    if v.shape != (nv,):
        raise ShapeError("v0", (nv,), v.shape)

    t_arr = ref.t
    q_log = np.full((n + 1, nq), np.nan)
    v_log = np.full((n + 1, nv), np.nan)
    tau_log = np.full((n + 1, nv), np.nan)
    cmd_log = np.full((n + 1, nv), np.nan)
    logs = {name: np.full((n + 1, *shape), np.nan) for name, shape in controller.log_shapes().items()}
    events: list[tuple[float, str]] = []
    dist = plant.disturbance
    dist_pending = dist is not None

    plant.reset()
    controller.reset()
    if sensor is not None:
        sensor.reset()

    config: dict[str, Any] = {
        "robot": robot.source,
        "nv": nv,
        "controller": controller.config(),
        "plant": plant.to_dict(),
        "reference": reference.to_dict() if isinstance(reference, Reference) else "sampled",
        "sensor": None if sensor is None else sensor.config(),
        "events": [[t_event, label] for t_event, label in plant.scheduled_events()],
        "horizon": horizon,
        "ts": ts,
        "substep": substep,
        "divergence_limit": divergence_limit,
        "versions": _versions(),
    }
    if extra_config:
        config.update(extra_config)

    measure = sensor.measure if sensor is not None else None
    compute = controller.compute
    write_log = controller.write_log
    limit = plant.limit
    advance = plant.advance
    # Per-sample work stays free of Python-object churn: times as floats, one
    # RefSample of row views per sample, and cheap norm bounds that only fall
    # back to the exact max-abs test when they could fail (max |x_i| <= ||x||).
    samples = zip(t_arr.tolist(), map(RefSample, ref.qd, ref.qm, ref.dqm, ref.ddqm))
    event_times = [event.t for event in plant.payload_events]
    next_event = 0
    state_limit2 = divergence_limit**2
    torque_limit = divergence_limit * 1e3
    torque_limit2 = torque_limit**2
    divergence: str | None = None
    last = n  # last sample kept in the result
    k_fail = n  # sample at which a divergence was detected
    start = time.perf_counter()
    for k, (t, ref_k) in enumerate(samples):
        if next_event < len(event_times) and t >= event_times[next_event] - 1e-12:
            for label in plant.apply_events(t):
                events.append((t, label))
                next_event += 1
        if dist_pending and t >= dist.t_on - 1e-12:  # type: ignore[union-attr]
            events.append((t, "disturbance on"))
            dist_pending = False
        if not q @ q + v @ v < state_limit2:
            peak = max(np.abs(q).max(), np.abs(v).max())
            if not peak < divergence_limit:
                what = "is not finite" if not np.isfinite(peak) else f"reached {peak:.3g}"
                divergence = f"state {what} (limit {divergence_limit:g})"
                last, k_fail = k - 1, k
                break
        q_log[k] = q
        v_log[k] = v
        if measure is not None:
            qs, vs = measure(t, q, v)
            tau_c = compute(t, qs, vs, ref_k)
        else:
            tau_c = compute(t, q, v, ref_k)
        write_log(k, logs)
        cmd_log[k] = tau_c
        tau = limit(tau_c)
        tau_log[k] = tau
        if not tau @ tau < torque_limit2:
            peak = np.abs(tau).max()
            if not peak < torque_limit:
                what = "is not finite" if not np.isfinite(peak) else f"reached {peak:.3g} N m"
                divergence = f"controller torque {what}"
                last, k_fail = k, k
                break
        if k < n:
            q, v = advance(t, q, v, tau, n_sub, substep)
    wall = time.perf_counter() - start

    keep = slice(0, last + 1)
    e = np.full((n + 1, nv), np.nan)
    if robot.is_euclidean:
        e[keep] = ref.qm[keep] - q_log[keep]
    else:
        for k in range(last + 1):
            e[k] = robot.difference(q_log[k], robot.coords_to_config(ref.qm[k]))
    diverged = divergence is not None
    cut = slice(0, last + 1) if diverged else slice(None)
    result = SimulationResult(
        t=np.array(t_arr[cut]),
        q=q_log[cut].copy(),
        v=v_log[cut].copy(),
        qd=np.array(ref.qd[cut]),
        qm=np.array(ref.qm[cut]),
        dqm=np.array(ref.dqm[cut]),
        ddqm=np.array(ref.ddqm[cut]),
        e=e[cut].copy(),
        tau=tau_log[cut].copy(),
        tau_cmd=cmd_log[cut].copy(),
        logs={name: arr[cut].copy() for name, arr in logs.items()},
        events=events,
        config=config,
        diverged=diverged,
        divergence=divergence,
        wall_time_s=wall,
    )
    if diverged:
        raise SimulationDiverged(float(t_arr[k_fail]), divergence or "", result)
    return result
