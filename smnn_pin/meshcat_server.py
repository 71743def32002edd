"""A meshcat server that listens on 127.0.0.1 only, run as a subprocess we own.

meshcat's own ``meshcat.Visualizer()`` binds its ZeroMQ socket to 127.0.0.1
but its web server (tornado's ``Application.listen(port)``) to every
interface, so anyone on the network could watch. :class:`MeshcatServer` runs
meshcat's ``ZMQWebSocketBridge`` with the web server bound to ``host`` too
(``python -m smnn_pin.meshcat_server``), lets meshcat pick free ports (a
second server takes the next ones), and kills the subprocess on
:meth:`~MeshcatServer.close` (``with`` block, Ctrl-C included).

The bridge also answers ``clients`` (number of connected browsers), so we can
wait for a browser without meshcat's ``Visualizer.wait()``, which can hang.
"""

from __future__ import annotations

import argparse
import atexit
import contextlib
import io
import os
import selectors
import subprocess
import sys
import tempfile
import time
import warnings
from typing import Any

from .exceptions import OptionalDependencyError, ViewerError

#: The only host we serve on by default.
LOCALHOST = "127.0.0.1"


def import_meshcat() -> Any:
    """The ``meshcat`` package.

    Raises:
        OptionalDependencyError: meshcat is not installed.
    """
    try:
        with warnings.catch_warnings():  # meshcat 0.3.2 imports pyzmq's deprecated zmq.eventloop.ioloop
            warnings.simplefilter("ignore", DeprecationWarning)
            import meshcat
            import meshcat.animation  # noqa: F401
            import meshcat.geometry  # noqa: F401
    except ImportError as err:
        raise OptionalDependencyError("meshcat", "Animation", "viz") from err
    return meshcat


class MeshcatServer:
    """A meshcat server subprocess on ``host`` and a ``meshcat.Visualizer`` connected to it.

    Args:
        host: Address the web server and ZeroMQ listen on.
        timeout: How long to wait for the server to start, in [s].

    Attributes:
        web_url: Address of the viewer page, e.g. ``http://127.0.0.1:7000/static/``.
        zmq_url: Address of the command socket.
        visualizer: A ``meshcat.Visualizer`` talking to this server.
        process: The server subprocess.

    Raises:
        OptionalDependencyError: meshcat is not installed.
        ViewerError: The server did not start (its error output is in the message).
    """

    def __init__(self, host: str = LOCALHOST, timeout: float = 30.0):
        meshcat = import_meshcat()
        self.host = host
        self._stderr = tempfile.TemporaryFile()
        self.process = subprocess.Popen(
            [sys.executable, "-u", "-m", "smnn_pin.meshcat_server", "--host", host],
            stdout=subprocess.PIPE,
            stderr=self._stderr,
            stdin=subprocess.DEVNULL,
            bufsize=0,  # unbuffered: readline must not swallow lines the selector waits for
            start_new_session=True,  # Ctrl-C reaches us only; we stop it ourselves
        )
        atexit.register(self.close)
        try:
            urls = self._read_urls(timeout)
            self.zmq_url, self.web_url = urls["zmq_url"], urls["web_url"]
            with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints the URL itself
                self.visualizer = meshcat.Visualizer(zmq_url=self.zmq_url)
        except BaseException:
            self.close()
            raise

    def _read_urls(self, timeout: float) -> dict[str, str]:
        assert self.process.stdout is not None
        urls: dict[str, str] = {}
        deadline = time.monotonic() + timeout
        with selectors.DefaultSelector() as sel:
            sel.register(self.process.stdout, selectors.EVENT_READ)
            while len(urls) < 2:
                left = deadline - time.monotonic()
                if left <= 0 or not sel.select(left):
                    raise ViewerError(f"the meshcat server did not start within {timeout:g} s")
                line = self.process.stdout.readline().decode().strip()
                if not line:
                    self._stderr.seek(0)
                    err = self._stderr.read().decode(errors="replace").strip()
                    raise ViewerError(f"the meshcat server exited: {err[-2000:] or 'no output'}")
                key, _, value = line.partition("=")
                if key in ("zmq_url", "web_url"):
                    urls[key] = value
        return urls

    @property
    def port(self) -> int:
        """TCP port of the web server."""
        return int(self.web_url.split(":")[2].split("/")[0])

    def clients(self) -> int:
        """Number of browsers connected to the server."""
        socket = self.visualizer.window.zmq_socket
        socket.send(b"clients")
        return int(socket.recv().decode())

    def wait_for_client(self, timeout: float | None = None, poll: float = 0.2) -> bool:
        """Wait until a browser is connected; True if one is, False after ``timeout`` [s]."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while self.clients() == 0:
            if deadline is not None and time.monotonic() >= deadline:
                return False
            time.sleep(poll)
        return True

    def close(self) -> None:
        """Stop the server subprocess (idempotent)."""
        window = getattr(getattr(self, "visualizer", None), "window", None)
        if window is not None:
            window.zmq_socket.close(linger=0)
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        if self.process.stdout is not None:
            self.process.stdout.close()
        self._stderr.close()
        atexit.unregister(self.close)

    def __enter__(self) -> MeshcatServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"MeshcatServer({self.web_url!r}, pid={self.process.pid})"


def _bridge_class() -> Any:
    from meshcat.servers.zmqserver import ZMQWebSocketBridge

    class LocalBridge(ZMQWebSocketBridge):  # type: ignore[misc]
        """meshcat's bridge with the web server bound to ``self.host`` and a ``clients`` query."""

        def make_app(self) -> Any:
            app = super().make_app()
            listen = app.listen

            def listen_on_host(port: int, **kwargs: Any) -> Any:
                return listen(port, address=self.host, **kwargs)

            app.listen = listen_on_host
            return app

        def handle_zmq(self, frames: list[bytes]) -> None:
            if frames[0] == b"clients":
                self.zmq_socket.send(str(len(self.websocket_pool)).encode())
            else:
                super().handle_zmq(frames)

    return LocalBridge


def main(argv: list[str] | None = None) -> None:
    """Serve until terminated: print ``zmq_url=...`` and ``web_url=...``, then listen."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--host", default=LOCALHOST)
    args = parser.parse_args(argv)
    bridge = _bridge_class()(host=args.host)
    print(f"zmq_url={bridge.zmq_url}")
    print(f"web_url={bridge.web_url}", flush=True)
    sys.stdout = open(os.devnull, "w")  # nobody reads our stdout from now on
    try:
        bridge.run()
    except KeyboardInterrupt:
        pass


if __name__ == "__main__":
    main()
