"""Animate a run in meshcat: the robot, a ghost at the reference, end-effector traces, the payload.

Pinocchio's ``MeshcatVisualizer`` draws the robot from the URDF's visual
geometry (no collision meshes) at the measured q, and a second one draws a
translucent "ghost" at the reference q_m (its meshes sent as compact triangle
buffers rather than a second copy of the mesh files). Two lines trace the end
effector's actual and reference paths; a sphere at the payload's frame appears
when the payload event happens. For the user's own motion: a Cartesian path is
drawn as a blue line with its current target as a small frame (triad), and
waypoints as pale ghosts of the robot at each waypoint.

* Recorded: :func:`export_html` writes one self-contained HTML file (meshcat's
  viewer, the meshes and a meshcat animation of the run) that plays in a
  browser with no Python and no network.
* Live: :func:`play_live` starts a :class:`~smnn_pin.meshcat_server.MeshcatServer`
  on 127.0.0.1, prints its URL and plays the run at real time.
"""

from __future__ import annotations

import html
import json
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pinocchio as pin

from .exceptions import ShapeError, ViewerError
from .loop import SimulationResult
from .meshcat_server import MeshcatServer, import_meshcat
from .robot import Robot, load_robot, rebuild_robot
from .scenario import default_locked_joints
from .trajectory_file import clock_indices

ROBOT_NODE = "robot"
GHOST_NODE = "reference"
PAYLOAD_NODE = "payload"
TARGET_NODE = "target"
WAYPOINT_NODE = "waypoints"
#: Cartesian path colour (0xRRGGBB), waypoint ghosts RGBA, size of the target frame [m].
TARGET_COLOR = 0x1F77B4
WAYPOINT_RGBA = (0.35, 0.45, 0.95, 0.18)
TARGET_FRAME_SCALE = 0.05
#: At most this many waypoint ghosts are drawn.
MAX_WAYPOINT_GHOSTS = 12
TRACE_NODE = "traces"
#: Colours: ghost RGBA, traces as 0xRRGGBB, payload RGBA.
GHOST_RGBA = (0.25, 0.8, 0.35, 0.3)
ACTUAL_COLOR = 0xD62728
REFERENCE_COLOR = 0x2CA02C
PAYLOAD_RGBA = (0.55, 0.2, 0.8, 1.0)
#: Background gradient (top, bottom), RGB in [0, 1].
BACKGROUND = ([0.98, 0.98, 0.98], [0.84, 0.86, 0.89])
CAMERA_FOV = 75.0  # vertical field of view of meshcat's default camera [deg]
#: With a report under it, the viewer's height (CSS), so the report shows below it.
REPORT_PANE_HEIGHT = "85vh"


def robot_for(result: SimulationResult) -> Robot:
    """Load the robot a result was simulated with, from its ``config``.

    Uses ``config["scenario"]`` (robot, locked joints, package dirs) when the run
    came from a scenario, else ``config["robot"]``.

    Raises:
        ViewerError: The configuration names no robot.
        ShapeError: The robot's configuration size does not match the result's q.
    """
    model = result.config.get("model")
    named = (result.config.get("scenario") or {}).get("robot") or result.config.get("robot")
    if isinstance(model, dict) and str(model.get("source")) in (str(named), f"example-robot-data:{named}"):
        robot = rebuild_robot(result.config["model"])
        if result.q.shape[1] != robot.nq:
            raise ShapeError(f"q of a run on {robot.name}", (len(result.t), robot.nq), result.q.shape)
        return robot
    scenario = result.config.get("scenario") or {}
    spec = scenario.get("robot") or result.config.get("robot")
    if not spec:
        raise ViewerError(f"The result's config names no robot; its keys are {sorted(result.config)}")
    spec = str(spec).removeprefix("example-robot-data:")
    locked = tuple(scenario.get("locked_joints") or ()) or default_locked_joints(spec)
    robot = load_robot(
        spec,
        locked_joints=locked,
        package_dirs=scenario.get("package_dirs") or (),
        balance_inertia=bool(scenario.get("balance_inertia", False)),
    )
    if result.q.shape[1] != robot.nq:
        raise ShapeError(f"q of a run on {robot.name}", (len(result.t), robot.nq), result.q.shape)
    return robot


def frame_indices(t: np.ndarray, fps: float) -> np.ndarray:
    """Indices of the samples nearest to a ``fps`` frame clock over ``t`` (first and last included)."""
    if not fps > 0:
        raise ViewerError(f"fps must be > 0, got {fps}")
    return clock_indices(t, fps)


def payload_schedule(result: SimulationResult) -> list[tuple[float, dict[str, Any] | None]]:
    """(time [s], payload dict or None) of the plant's payload events, in time order."""
    events = (result.config.get("plant") or {}).get("payload_events") or []
    return sorted(((float(e["t"]), e["payload"]) for e in events), key=lambda e: e[0])


class RunScene:
    """The meshcat scene of one run, and how to pose it at any sample.

    Args:
        viewer: A ``meshcat.Visualizer``.
        result: The run.
        robot: Its robot (default: :func:`robot_for`).

    Raises:
        ShapeError: ``result.q`` does not fit the robot.
        ViewerError: The result has no finite sample.
    """

    def __init__(self, viewer: Any, result: SimulationResult, robot: Robot | None = None):
        from pinocchio.visualize import MeshcatVisualizer

        robot = robot if robot is not None else robot_for(result)
        if result.q.ndim != 2 or result.q.shape[1] != robot.nq:
            raise ShapeError("result.q", (len(result.t), robot.nq), result.q.shape)
        finite = np.isfinite(result.q).all(axis=1) & np.isfinite(result.qm).all(axis=1)
        if not finite.any():
            raise ViewerError("The result has no finite sample to animate")
        self.viewer = viewer
        self.result = result
        self.robot = robot
        self.t = result.t[finite]
        self.q = result.q[finite]
        self.qm = np.array([robot.coords_to_config(th) for th in result.qm[finite]])
        self.data = robot.model.createData()

        visuals = robot.visual_model()
        self.robot_viz = MeshcatVisualizer(robot.model, None, visuals)
        self.robot_viz.initViewer(viewer=viewer)
        self.robot_viz.loadViewerModel(ROBOT_NODE)
        self.ghost_viz = MeshcatVisualizer(robot.model, None, _compact(visuals))
        self.ghost_viz.initViewer(viewer=viewer)
        self.ghost_viz.loadViewerModel(GHOST_NODE, visual_color=list(GHOST_RGBA))

        dense = frame_indices(self.t, 200.0)
        actual = self._frame_path(self.q[dense], robot.end_effector)
        reference = self._frame_path(self.qm[dense], robot.end_effector)
        self._add_trace("actual", actual, ACTUAL_COLOR)
        self._add_trace("reference", reference, REFERENCE_COLOR)
        self.ee_target = self._add_motion_markers(result, finite, dense)
        if self.ee_target is not None:
            reference = np.vstack([reference, self.ee_target[dense]])
        reach = max(float(np.linalg.norm(np.vstack([actual, reference]), axis=1).max()), 0.1)
        self._payloads = payload_schedule(result)
        self._payload_shown: bool | None = None
        self._add_payload(0.08 * reach)
        self._set_view(np.vstack([actual, reference, self._joint_points(dense)]))
        self.show(0)

    # ------------------------------------------------------------------ scene
    def _frame_path(self, configs: np.ndarray, frame: str) -> np.ndarray:
        fid = self.robot.frame_id(frame)
        path = np.empty((len(configs), 3))
        for i, q in enumerate(configs):
            pin.framesForwardKinematics(self.robot.model, self.data, q)
            path[i] = self.data.oMf[fid].translation
        return path

    def _add_motion_markers(self, result: SimulationResult, finite: np.ndarray, dense: np.ndarray) -> Any:
        """The Cartesian path and its target frame, and waypoint ghosts; returns the targets or None."""
        mg = import_meshcat().geometry
        source = result.config.get("reference") or {}
        points = source.get("points") if isinstance(source, dict) else None
        if source.get("kind") == "waypoints" and points:
            from pinocchio.visualize import MeshcatVisualizer

            visuals = _compact(self.robot.visual_model())
            for i, theta in enumerate(points[:MAX_WAYPOINT_GHOSTS]):
                ghost = MeshcatVisualizer(self.robot.model, None, visuals)
                ghost.initViewer(viewer=self.viewer)
                ghost.loadViewerModel(f"{WAYPOINT_NODE}/{i}", visual_color=list(WAYPOINT_RGBA))
                ghost.display(self.robot.coords_to_config(np.asarray(theta, dtype=float)))
        target = result.logs.get("ee_target")
        if target is None:
            return None
        target = np.asarray(target)[finite]
        self._add_trace("target", target[dense], TARGET_COLOR)
        self.viewer[TARGET_NODE].set_object(mg.triad(TARGET_FRAME_SCALE))
        return target

    def _joint_points(self, indices: np.ndarray) -> np.ndarray:
        points = [np.zeros(3)]
        for q in self.q[indices[:: max(1, len(indices) // 50)]]:
            pin.forwardKinematics(self.robot.model, self.data, q)
            points += [np.array(m.translation) for m in self.data.oMi]
        return np.array(points)

    def _add_trace(self, name: str, path: np.ndarray, color: int) -> None:
        mg = import_meshcat().geometry
        line = mg.Line(mg.PointsGeometry(path.T.astype(np.float32)), mg.LineBasicMaterial(color=color))
        self.viewer[f"{TRACE_NODE}/{name}"].set_object(line)

    def _add_payload(self, radius: float) -> None:
        mg = import_meshcat().geometry
        r, g, b, _ = PAYLOAD_RGBA
        material = mg.MeshPhongMaterial(color=int(r * 255) << 16 | int(g * 255) << 8 | int(b * 255))
        self.viewer[PAYLOAD_NODE].set_object(mg.Sphere(radius), material)

    def _set_view(self, points: np.ndarray) -> None:
        """Background, no grid, the run centred at the origin (where the camera looks), all points in view."""
        self.viewer["/Background"].set_property("top_color", BACKGROUND[0])
        self.viewer["/Background"].set_property("bottom_color", BACKGROUND[1])
        # The grid (z = 0) cuts through arms that move below their base, and headless
        # Chromium drops its lines that pass behind the camera. It stays in the viewer's controls.
        self.viewer["/Grid"].set_property("visible", False)
        center = (points.min(axis=0) + points.max(axis=0)) / 2
        shift = np.eye(4)
        shift[:3, 3] = -center
        self.viewer.set_transform(shift)  # everything we draw lives under the viewer's root
        self.viewer["/Axes"].set_transform(shift)  # the world axes stay at the robot's base
        _, s, vt = np.linalg.svd(points - points.mean(axis=0), full_matrices=False)
        normal = vt[-1]
        if s[-1] < 0.05 * s[0] and abs(normal[2]) < 0.3:  # the arm moves in a vertical plane: face it
            d = np.array([normal[0], normal[1], 0.0]) * (-1.0 if normal[1] > 0 else 1.0)
        else:
            d = np.array([1.0, -1.3, 0.0])
        d = d / np.linalg.norm(d) + np.array([0.0, 0.0, 0.35])
        d = d / np.linalg.norm(d)
        radius = np.linalg.norm(points - center, axis=1).max()
        w = 1.1 * radius / np.sin(np.radians(CAMERA_FOV / 2)) * d  # the bounding sphere fits the view
        # The camera node is y-up: world (x, y, z) is (x, z, -y) there.
        self.viewer["/Cameras/default/rotated/<object>"].set_property("position", [w[0], w[2], -w[1]])

    # ---------------------------------------------------------------- posing
    def payload_at(self, t: float) -> dict[str, Any] | None:
        """The payload carried at time ``t`` [s] (None: none)."""
        current = None
        for t_event, payload in self._payloads:
            if t_event <= t + 1e-9:
                current = payload
        return current

    def _pose(self, target: Any, k: int, property_type: str | None) -> None:
        """Pose sample ``k`` on ``target`` (the viewer, or an animation frame when ``property_type``)."""
        for viz, q in ((self.robot_viz, self.q[k]), (self.ghost_viz, self.qm[k])):
            viz.viewer = target
            viz.display(q)
        if self.ee_target is not None:
            frame = np.eye(4)
            frame[:3, 3] = self.ee_target[k]
            target[TARGET_NODE].set_transform(frame)
        payload = self.payload_at(float(self.t[k]))
        node = target[PAYLOAD_NODE]
        if payload is not None:
            pin.framesForwardKinematics(self.robot.model, self.data, self.q[k])
            placement = self.data.oMf[self.robot.frame_id(payload["frame"])]
            transform = np.eye(4)
            transform[:3, 3] = placement.act(np.asarray(payload.get("offset", (0, 0, 0)), dtype=float))
            node.set_transform(transform)
        shown = payload is not None
        if property_type is not None:
            node.set_property("visible", property_type, shown)
        elif shown != self._payload_shown:
            node.set_property("visible", shown)
        self._payload_shown = shown

    def show(self, k: int) -> None:
        """Pose the live viewer at sample ``k``."""
        self._pose(self.viewer, k, None)

    def animation(self, fps: float = 40.0) -> Any:
        """A ``meshcat.animation.Animation`` of the whole run at about ``fps`` frames per second."""
        meshcat = import_meshcat()
        anim = meshcat.animation.Animation(default_framerate=fps)
        t0 = float(self.t[0])
        for k in frame_indices(self.t, fps):
            with anim.at_frame(self.viewer, (float(self.t[k]) - t0) * fps) as frame:
                self._pose(frame, int(k), "boolean")
        for viz in (self.robot_viz, self.ghost_viz):
            viz.viewer = self.viewer
        return anim

    def play(
        self,
        fps: float = 30.0,
        *,
        loop: bool = False,
        speed: float = 1.0,
        on_event: Callable[[float, str], None] | None = None,
    ) -> None:
        """Play the run on the live viewer at ``speed`` times real time (``loop``: until Ctrl-C)."""
        if not speed > 0:
            raise ViewerError(f"speed must be > 0, got {speed}")
        indices = frame_indices(self.t, fps)
        while True:
            start = time.monotonic()
            events = list(self.result.events)
            for k in indices:
                t = float(self.t[k])
                delay = start + (t - self.t[0]) / speed - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
                self.show(int(k))
                while events and events[0][0] <= t + 1e-9 and on_event is not None:
                    on_event(*events.pop(0))
            if not loop:
                return


def _compact(visuals: pin.GeometryModel) -> pin.GeometryModel:
    """A copy whose unscaled meshes are sent as their triangles (binary) instead of the mesh file."""
    compact = visuals.copy()
    for obj in compact.geometryObjects:
        if obj.meshPath and isinstance(obj.geometry, _bvh_types()) and np.allclose(obj.meshScale, 1.0):
            obj.meshPath = ""
    return compact


def _bvh_types() -> tuple[type, ...]:
    try:
        import coal
    except ImportError:
        return ()
    return (coal.BVHModelBase,)


def export_html(
    result: SimulationResult,
    path: str | Path,
    robot: Robot | None = None,
    *,
    fps: float = 40.0,
    loop: bool = True,
    report: str = "",
) -> Path:
    """Write one self-contained HTML file that plays the run (meshcat's viewer and animation controls).

    Args:
        result: The run.
        path: Output file.
        robot: The run's robot (default: rebuilt from ``result.config``).
        fps: Animation frame rate [1/s]; the run's samples are decimated to it.
        loop: Replay the animation forever (else once).
        report: HTML to show under the animation (e.g.
            :func:`smnn_pin.figures.report.report_html`: the figures and the metrics);
            the viewer then takes :data:`REPORT_PANE_HEIGHT` of the window, so the page scrolls.

    Returns:
        The path written.

    Raises:
        OptionalDependencyError: meshcat is missing.
        ViewerError: The meshcat server could not start.
    """
    path = Path(path)
    with MeshcatServer() as server:
        scene = RunScene(server.visualizer, result, robot)
        server.visualizer.set_animation(scene.animation(fps), play=True, repetitions=np.inf if loop else 1)
        page = server.visualizer.static_html()
    path.parent.mkdir(parents=True, exist_ok=True)
    pane = f"<style>#meshcat-pane {{height: {REPORT_PANE_HEIGHT} !important; position: relative}}</style>"
    inserts = [("</head>", pane if report else ""), ("</body>", _caption(result, scene.robot) + report)]
    _write_with(path, page, inserts)
    return path


def _write_with(path: Path, page: str, inserts: list[tuple[str, str]], block: int = 1 << 20) -> None:
    """Write ``page`` to ``path``, each (tag, text)'s text put before the tag's first occurrence.

    The tags are looked for in order, each after the previous one (a missing tag or an
    empty text inserts nothing). The page (the scene's megabytes of base64) is written from
    the one string meshcat gave, ``block`` characters at a time, never copied whole.
    """
    with open(path, "w", encoding="utf-8") as out:
        start = 0
        for tag, text in inserts:
            cut = page.find(tag, start)
            if cut < 0 or not text:
                continue
            for k in range(start, cut, block):
                out.write(page[k : min(k + block, cut)])
            out.write(text)
            start = cut
        for k in range(start, len(page), block):
            out.write(page[k : k + block])


def _caption(result: SimulationResult, robot: Robot) -> str:
    """A legend and a line that shows the animation time and the events so far."""
    cfg = result.config
    controller = (cfg.get("controller") or {}).get("name", "?")
    case = (cfg.get("scenario") or {}).get("case")
    title = f"{robot.name} · {controller}" + (f" · case {case}" if case else "")
    events = json.dumps([[float(t), str(label)] for t, label in result.events]).replace("</", "<\\/")
    legend = (
        f'<span style="color:#{ACTUAL_COLOR:06x}">&#9473;</span> actual end-effector path &nbsp; '
        f'<span style="color:#{REFERENCE_COLOR:06x}">&#9473;</span> reference path &nbsp; '
        "translucent green: the reference q<sub>m</sub> &nbsp; violet sphere: payload"
    )
    return f"""
<div id="smnn-caption" style="position:absolute;left:10px;top:10px;max-width:calc(100% - 290px);
 padding:6px 10px;font:13px sans-serif;color:#222;background:rgba(255,255,255,0.85);border-radius:4px;
 pointer-events:none">
<b>{html.escape(title)}</b><br>{legend}<br><span id="smnn-time"></span></div>
<script>
(function () {{
  const events = {events};
  const line = document.getElementById("smnn-time");
  function tick() {{
    const t = viewer.animator.time;
    const on = events.filter(e => e[0] <= t + 1e-9).map(e => e[1]);
    line.textContent = "t = " + t.toFixed(2) + " s" + (on.length ? "  |  " + on.join("  |  ") : "");
    requestAnimationFrame(tick);
  }}
  tick();
}})();
</script>
"""


def play_live(
    result: SimulationResult,
    robot: Robot | None = None,
    *,
    fps: float = 30.0,
    loop: bool = False,
    speed: float = 1.0,
    wait_for_browser: float | None = None,
    open_browser: bool = False,
    log: Callable[[str], None] = print,
) -> None:
    """Serve the run on 127.0.0.1, print the URL and play it at real time; the server stops on return.

    Args:
        result: The run.
        robot: Its robot (default: rebuilt from ``result.config``).
        fps: Frames sent per second of simulated time.
        loop: Replay until interrupted (Ctrl-C).
        speed: Playback speed (1 = real time).
        wait_for_browser: Seconds to wait for a browser before playing (None: until one connects).
        open_browser: Open the URL in the default web browser.
        log: Where messages go.

    Raises:
        OptionalDependencyError: meshcat is missing.
        ViewerError: The server could not start.
    """
    with MeshcatServer() as server:
        scene = RunScene(server.visualizer, result, robot)
        scene.show(0)
        log(f"meshcat viewer: {server.web_url}")
        if open_browser:
            import webbrowser

            webbrowser.open(server.web_url, new=2)
        if wait_for_browser is None or wait_for_browser > 0:
            log("waiting for a browser to open it (Ctrl-C to quit) ...")
            server.wait_for_client(wait_for_browser)
        scene.play(fps, loop=loop, speed=speed, on_event=lambda t, label: log(f"  t = {t:g} s: {label}"))
