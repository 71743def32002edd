"""A Franka arm (FR3, Panda) through libfranka's Python binding ``pylibfranka`` (the FCI client).

What the FCI imposes, from libfranka's documentation and headers, as
:class:`~smnn_pin.interfaces.base.InterfaceFacts`:

* a 1 kHz cycle: the robot sends its state every millisecond and expects the command of
  that cycle back within it; ``readOnce`` blocks until the next state;
* gravity: in torque control the robot adds its own model's gravity torque to the torque
  commanded (``tau_J_d`` "without gravity"), so the command is the controller's torque
  minus the nominal gravity;
* limits: torque ``tau_J_max = 87, 87, 87, 87, 12, 12, 12 N m`` and torque rate
  ``kMaxTorqueRate = 1000 N m/s`` per joint (``franka/rate_limiting.h``), judged against
  the command the robot applied (``tau_J_d`` of the state), the reference libfranka's own
  ``limitRate`` and ``franka_hardware`` use;
* aborts: 20 consecutive lost commands end the motion with
  ``communication_constraints_violation``; a reflex (joint limits, velocity, torque
  discontinuity) ends it with its name. ``pylibfranka`` raises ``ControlException``.

``Robot(host)`` has no connect timeout of its own (libfranka's TCP timeout is long), so
:meth:`FrankaInterface.connect` first opens and closes a TCP connection to the command
port (1337) with one: a host where nothing listens fails within it. A listener whose
backlog still holds that probe (franka-sim listens with a backlog of one) can drop
libfranka's connection right after it, which libfranka reports as a timeout: ``connect``
tries again until its timeout is up.
"""

from __future__ import annotations

import math
import socket
import time
from typing import Any

import numpy as np

from .base import InterfaceError, InterfaceFacts

#: libfranka's command port (fixed: research_interface::robot::kCommandPort).
COMMAND_PORT = 1337
#: The FCI's joint torque limits tau_J_max [N m] (FR3 and Panda).
FCI_EFFORT_LIMIT = (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0)
#: The FCI's torque-rate limit per joint, libfranka's kMaxTorqueRate [N m/s].
FCI_TORQUE_RATE_LIMIT = 1000.0
#: Consecutive lost commands after which the FCI aborts the motion.
FCI_ABORT_AFTER_LOST = 20
#: The FCI's period [s].
FCI_PERIOD = 1e-3
#: Cycles between a command and its action (the ``franka-fci`` preset's delay).
FCI_DELAY = 1

FACTS = InterfaceFacts(
    name="franka",
    nv=7,
    period=FCI_PERIOD,
    compensates=("gravity",),
    effort_limit=np.array(FCI_EFFORT_LIMIT),
    torque_rate_limit=FCI_TORQUE_RATE_LIMIT,
    abort_after_lost=FCI_ABORT_AFTER_LOST,
    delay=FCI_DELAY,
)


def import_pylibfranka() -> Any:
    """``pylibfranka``, or a clear error naming the extra that installs it."""
    try:
        import pylibfranka
    except ImportError as err:
        raise InterfaceError(
            f"smnn-pin drive franka needs pylibfranka ({err}): pip install 'smnn-pin[franka]'"
        ) from None
    return pylibfranka


class FrankaInterface:
    """A Franka arm behind :class:`~smnn_pin.interfaces.base.ArmInterface`, on ``pylibfranka``.

    Args:
        host: The robot's (or franka-sim's) address.
        realtime: ``enforce`` (libfranka's default: refuse to run without real-time
            scheduling) or ``ignore`` (a machine without a real-time kernel, franka-sim).
        connect_timeout: Seconds to wait for the command port before giving up.
    """

    facts = FACTS

    def __init__(self, host: str, *, realtime: str = "enforce", connect_timeout: float = 5.0):
        if realtime not in ("enforce", "ignore"):
            raise InterfaceError(f'realtime must be "enforce" or "ignore", got {realtime!r}')
        if not (math.isfinite(connect_timeout) and connect_timeout > 0):
            raise InterfaceError(f"connect_timeout must be > 0 [s], got {connect_timeout}")
        self.host = host
        self.realtime = realtime
        self.connect_timeout = float(connect_timeout)
        self.applied = np.zeros(FACTS.nv)
        self._pf: Any = None  # pylibfranka, once connected
        self._robot: Any = None
        self._control: Any = None
        self._t0: float | None = None
        self._t_last = 0.0
        self.cycles = 0  # states read in the motion
        self.lost = 0  # cycles without our command (gaps in the arm's clock)
        self.worst_gap = 0  # most cycles lost in a row
        self._rate_sum, self._rate_min = 0.0, math.inf  # control_command_success_rate over the motion
        self._wall = (0.0, 0.0)  # wall clock [s] at the first and the last state of the motion
        self._errors = ""

    # ---------------------------------------------------------------- connect
    def connect(self) -> None:
        """Connect to the FCI; :class:`InterfaceError` (one line) if it cannot."""
        pf = self._pf = import_pylibfranka()
        where = f"{self.host}:{COMMAND_PORT}"
        try:
            socket.create_connection((self.host, COMMAND_PORT), timeout=self.connect_timeout).close()
        except OSError as err:
            reason = "timed out" if isinstance(err, TimeoutError) else (err.strerror or str(err))
            raise InterfaceError(
                f"Cannot connect to a Franka FCI at {where}: {reason} "
                f"(connect timeout {self.connect_timeout:g} s)"
            ) from None
        config = pf.RealtimeConfig.kEnforce if self.realtime == "enforce" else pf.RealtimeConfig.kIgnore
        deadline = time.monotonic() + self.connect_timeout
        while True:
            try:
                self._robot = pf.Robot(self.host, config)
                return
            except Exception as err:  # pylibfranka's NetworkException, IncompatibleVersion, ...
                # a timeout while the listener's one-slot backlog still held the probe: try again
                if "timeout" not in str(err).lower() or time.monotonic() > deadline:
                    raise InterfaceError(f"libfranka could not connect to {where}: {err}") from None

    # ------------------------------------------------------------------- read
    def read(self) -> tuple[float, np.ndarray, np.ndarray]:
        """The state of the next cycle: (t [s] on the arm's clock, q, v).

        Raises:
            InterfaceError: The arm aborted the motion (a reflex, lost cycles): its errors.
        """
        if self._robot is None:
            raise InterfaceError("The Franka interface is not connected (call connect() first)")
        if self._control is None:
            state = self._robot.read_once()
        else:
            try:
                state, _ = self._control.readOnce()
            except Exception as err:  # ControlException: the motion was aborted
                self._control = None
                self._errors = str(err)
                raise InterfaceError(f"The arm aborted the motion: {err}") from None
        now = state.time.to_sec()
        if self._t0 is None:
            self._t0 = self._t_last = now
        if self._control is not None:
            gap = int(round((now - self._t_last) / FACTS.period)) - 1
            if self.cycles and gap > 0:
                self.lost += gap
                self.worst_gap = max(self.worst_gap, gap)
            self.cycles += 1
            rate = float(state.control_command_success_rate)
            self._rate_sum += rate
            self._rate_min = min(self._rate_min, rate)
            wall = time.perf_counter()
            self._wall = (wall if self.cycles == 1 else self._wall[0], wall)
        self._t_last = now
        self.applied = np.array(state.tau_J_d, dtype=float)
        return now - self._t0, np.array(state.q, dtype=float), np.array(state.dq, dtype=float)

    # ------------------------------------------------------------------ motion
    def start(self) -> None:
        """Start torque control; the clock of :meth:`read` restarts at 0."""
        if self._robot is None:
            raise InterfaceError("The Franka interface is not connected (call connect() first)")
        try:
            self._control = self._robot.start_torque_control()
        except Exception as err:  # RealtimeException without a real-time kernel, a robot in error
            raise InterfaceError(f"The arm refused torque control: {err}") from None
        self._t0 = None
        self.cycles = self.lost = self.worst_gap = 0
        self._rate_sum, self._rate_min = 0.0, math.inf
        self._wall = (0.0, 0.0)

    def send(self, tau: np.ndarray, *, finish: bool = False) -> None:
        """Send this cycle's torque (7,) [N m] (the FCI adds gravity); ``finish`` ends the motion."""
        if self._control is None:
            raise InterfaceError("No motion is running (call start() first)")
        command = self._pf.Torques(np.asarray(tau, dtype=float).tolist())
        command.motion_finished = bool(finish)
        try:
            self._control.writeOnce(command)
        except Exception as err:
            self._control = None
            self._errors = str(err)
            raise InterfaceError(f"The arm refused the command: {err}") from None
        if finish:
            self._control = None

    def stop(self) -> None:
        """Finish a running motion holding the torque applied last, then close; never raises."""
        if self._control is not None:
            try:
                self.send(self.applied, finish=True)
            except InterfaceError:
                pass
        if self._robot is not None:
            try:
                self._robot.stop()
            except Exception:  # nothing to stop, or the connection is gone
                pass
        self._control = None
        self._robot = None  # pylibfranka closes the connection with the object

    def record(self) -> dict[str, Any]:
        """Facts, cycles read and lost, the FCI's control_command_success_rate (mean, min), its pace.

        ``cycles_per_wall_s``: the arm's cycles (its clock, lost ones included) per second of this
        machine's clock over the motion; a real FCI's is 1000, a simulated one's less when the
        machine cannot keep its pace.
        """
        wall = self._wall[1] - self._wall[0]
        span = self._t_last - (self._t0 or 0.0)
        return {
            **FACTS.to_dict(),
            "host": self.host,
            "realtime": self.realtime,
            "cycles": self.cycles,
            "cycles_lost": self.lost,
            "most_lost_in_a_row": self.worst_gap,
            "control_command_success_rate": self._rate_sum / self.cycles if self.cycles else None,
            "control_command_success_rate_min": self._rate_min if self.cycles else None,
            "cycles_per_wall_s": span / FACTS.period / wall if self.cycles > 1 and wall > 0 else None,
            "errors": self._errors,
        }
