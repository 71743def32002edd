"""Run franka-sim with its physics in step with its states: one 1 ms step per state (a standalone script).

franka-sim (1.1.7, the version ``requirements-franka-sim.lock`` pins) runs two loops in one
Python process: its MuJoCo physics, paced to the wall clock in the main thread, and the state
stream, paced to 1 kHz in a thread of its own, which also waits for the client's answer. The
client's clock is the state stream's: libfranka's ``RobotState.time`` counts the states sent
(``message_id``), 1 ms each. A real FCI's robot and its states share one 1 kHz clock; franka-sim's
two loops fall behind by different amounts when the machine is busy. Measured on a loaded 2-core
machine (load 7-9) with ``smnn-pin drive franka``: 480 states and 640-720 physics steps per wall
second, so between two states 1 ms apart on the client's clock the arm moved 0 to 9 physics
milliseconds (1.3-1.5 on average). A controller sampled at a clock that is not its plant's
(held torques 1 or 2 ms long in turn) loses its phase margin: the practical SMNN tripped the joint
velocity guard within 0.25 s, in franka-sim and in-process with the same step counts.

This script makes franka-sim's physics advance one 1 ms step per state it sends, on the state
thread, after the client's answer to the previous state is in (where franka-sim closes the cycle:
``_account_for_communication_cycle``): the state of cycle k is the physics one step after the
state of cycle k-1 under the command answered to it, the FCI's one-cycle delay. Its physics loop
only idles. Everything else is franka-sim's own: the protocol, the limits and both enforcements,
the cycle accounting (a command later than the next state is a lost cycle), the idle hold, the
reflexes (judged on the previous step's state). When the machine is too busy for 1 kHz the sim runs
slower than the wall clock, the same simulation at a slower pace; the drive records its rate
(``cycles_per_wall_s``).

It imports only franka-sim, MuJoCo and the standard library, so the franka-sim venv runs it by path,
with the options of ``run-franka-sim-server`` (MuJoCo physics only)::

    .venv-franka-sim/bin/python smnn_pin/interfaces/franka_sim_lockstep.py --no-gripper ...
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any

#: How often the idle physics loop looks whether the server stopped [s].
IDLE_POLL = 0.01


def patch() -> None:
    """Step franka-sim's MuJoCo physics once per state sent instead of on the wall clock."""
    import mujoco
    from franka_sim import franka_sim_server, mujoco_franka_sim

    sim_class = mujoco_franka_sim.MujocoFrankaSim
    server_class = franka_sim_server.FrankaSimServer
    close_cycle = server_class._account_for_communication_cycle

    def idle(self: Any) -> None:
        """The physics loop, idle: the state thread steps the physics (below)."""
        self._read_and_publish_state()
        while self.running:
            time.sleep(IDLE_POLL)

    def step_then_close_cycle(self: Any) -> None:
        """One physics step under the command in hand, the state it gives, then franka-sim's cycle."""
        sim = self.physics_sim
        sim._apply_control()
        mujoco.mj_step(sim.model, sim.data)
        sim._read_and_publish_state()
        owned = self._server_owned_state_fields
        self.robot_state.state.update(
            {field: value for field, value in sim.get_robot_state().items() if field not in owned}
        )
        close_cycle(self)

    sim_class.run_simulation = idle
    server_class._account_for_communication_cycle = step_then_close_cycle


def main() -> None:
    """``run-franka-sim-server`` with the physics in step with the states."""
    if "--physics" in sys.argv and "mujoco" not in sys.argv:
        sys.exit("franka_sim_lockstep.py: MuJoCo physics only")
    here = Path(__file__).resolve().parent  # its folder holds franka_sim.py, which is not franka-sim
    sys.path[:] = [entry for entry in sys.path if Path(entry or ".").resolve() != here]
    patch()
    from franka_sim.run_server import main as run_server

    sys.argv[0] = "run-franka-sim-server"
    run_server()


if __name__ == "__main__":
    main()
