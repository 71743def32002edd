"""franka-sim on loopback: a simulated FCI to try (and test) ``smnn-pin drive franka`` with no robot.

franka-sim (PyPI ``franka-sim``) speaks libfranka's wire protocol on port 1337 with a
MuJoCo FR3 behind it. It pins ``numpy==1.26.4`` and ``mujoco<3.3``, so it lives in a venv of
its own (``make franka-sim``, from ``requirements-franka-sim.lock``); this module only
starts it as a process of that venv:

* :func:`fr3_mjcf` compiles the arm's MJCF offline from ``robots/fr3.urdf`` (the URDF
  franka-sim ships) with the sim venv's MuJoCo (:mod:`smnn_pin.interfaces.fr3_mjcf`), for
  ``$FR3_MJCF``: the server then needs no download;
* :class:`FrankaSim` runs ``run-franka-sim-server`` (no gripper, headless, the options
  given, e.g. ``--enforce-comm-constraints --enforce-motion-limits``) in a process group of
  its own, waits until its command port accepts, and ends it by its pid (SIGINT, then
  SIGKILL after a grace period): nothing is left behind. By default (``lockstep``) the server
  runs through :mod:`smnn_pin.interfaces.franka_sim_lockstep`: its physics advances one 1 ms
  step per state it sends, as a real FCI's does, instead of on a wall clock of its own, which a
  busy machine puts out of step with the states the client counts its time by.

libfranka's command port is fixed, so one server per machine at a time: tests that use it run
in one worker (one test module under ``pytest --dist loadscope``).
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import time
from pathlib import Path

from ..exceptions import ConfigurationError
from ..robot import ROBOTS_DIR
from .franka import COMMAND_PORT

#: The franka-sim venv ``make franka-sim`` creates (next to robots/, in a clone).
SIM_VENV = ROBOTS_DIR.parent / ".venv-franka-sim"
#: The URDF of franka-sim's arm (a copy of the one it ships).
FR3_URDF = ROBOTS_DIR / "fr3.urdf"


def sim_python(venv: Path = SIM_VENV) -> Path:
    """The franka-sim venv's python; a clear error if the venv is missing."""
    python = Path(venv) / "bin" / "python"
    if not (Path(venv) / "bin" / "run-franka-sim-server").is_file():
        raise ConfigurationError(f"No franka-sim venv at {venv}: make franka-sim (it installs franka-sim)")
    return python


def fr3_mjcf(out: Path, urdf: Path = FR3_URDF, venv: Path = SIM_VENV) -> Path:
    """Compile the MJCF of ``urdf`` (and its sidecar's armature) to ``out`` with the sim's MuJoCo."""
    script = Path(__file__).with_name("fr3_mjcf.py")
    subprocess.run([str(sim_python(venv)), str(script), str(urdf), str(out)], check=True, capture_output=True)
    return Path(out)


def port_open(host: str, port: int = COMMAND_PORT, timeout: float = 0.2) -> bool:
    """Whether something accepts TCP connections at host:port."""
    try:
        socket.create_connection((host, port), timeout=timeout).close()
    except OSError:
        return False
    return True


class FrankaSim:
    """A franka-sim server process on 127.0.0.1:1337 (a context manager).

    Args:
        mjcf: The arm's MJCF (``$FR3_MJCF``), e.g. from :func:`fr3_mjcf`.
        options: Extra server options (``--enforce-comm-constraints``, ...).
        log: File the server's output goes to.
        venv: The franka-sim venv.
        startup: Seconds to wait for its port.
        lockstep: Physics one step per state sent (:mod:`~smnn_pin.interfaces.franka_sim_lockstep`);
            False: franka-sim as it ships (physics on the wall clock).
    """

    def __init__(
        self,
        mjcf: Path,
        options: tuple[str, ...] = ("--enforce-comm-constraints", "--enforce-motion-limits"),
        *,
        log: Path,
        venv: Path = SIM_VENV,
        startup: float = 30.0,
        lockstep: bool = True,
    ):
        self.mjcf, self.options, self.log = Path(mjcf), tuple(options), Path(log)
        self.server = Path(venv) / "bin" / "run-franka-sim-server"
        python = sim_python(venv)
        self.command = (
            [str(python), str(Path(__file__).with_name("franka_sim_lockstep.py"))]
            if lockstep
            else [str(self.server)]
        )
        self.startup = startup
        self.process: subprocess.Popen[bytes] | None = None

    def start(self) -> FrankaSim:
        """Start the server and wait until its command port accepts.

        Raises:
            ConfigurationError: Something already listens on the port, or the server exited
                or did not open its port in time (the tail of its log).
        """
        if port_open("127.0.0.1"):
            raise ConfigurationError(
                f"Something already listens on 127.0.0.1:{COMMAND_PORT} (another franka-sim?)"
            )
        env = {**os.environ, "FR3_MJCF": str(self.mjcf)}
        with open(self.log, "wb") as log:
            self.process = subprocess.Popen(
                [*self.command, "--no-gripper", *self.options],
                stdout=log,
                stderr=subprocess.STDOUT,
                env=env,
                start_new_session=True,  # its own process group: ended by its pid, not by name
            )
        deadline = time.monotonic() + self.startup
        while not port_open("127.0.0.1"):
            if self.process.poll() is not None or time.monotonic() > deadline:
                self.stop()
                tail = self.log.read_text(errors="replace")[-2000:]
                raise ConfigurationError(f"franka-sim did not start (log {self.log}):\n{tail}")
            time.sleep(0.05)
        return self

    def stop(self, grace: float = 10.0) -> None:
        """End the server's process group: SIGINT, then SIGKILL after ``grace`` seconds."""
        process, self.process = self.process, None
        if process is None or process.poll() is not None:
            return
        for sig, wait in ((signal.SIGINT, grace), (signal.SIGKILL, grace)):
            try:
                os.killpg(process.pid, sig)
            except ProcessLookupError:
                return
            try:
                process.wait(wait)
                return
            except subprocess.TimeoutExpired:
                continue

    def __enter__(self) -> FrankaSim:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
