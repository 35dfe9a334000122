"""Scenes of a scenario, and the replay of a saved run: in the browser or as one HTML page."""

from __future__ import annotations

import contextlib
import math
import os
import sys
import time
import webbrowser
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from ..errors import PinfollowError
from ..files.atomic import check_writable_file, write_text
from ..sim.outputs import CONFIG, open_run
from ..sim.trajectory import Trajectory, coordinate_names
from ._deps import require_meshcat
from .animation import DEFAULT_FPS, build_animation, frame_rows
from .recorder import SceneRecorder
from .scene import RobotScene, describe_scene, frame_positions, nearest_target
from .server import ViewerServer


def visual_model_of(robot: Any) -> pin.GeometryModel:
    """The robot's visual model, built from its URDF when it was loaded without one.

    Raises:
        ModelError: When the URDF's visuals cannot be built (a mesh is missing).
    """
    if robot.visual_model is not None:
        return robot.visual_model
    from ..models.meshes import mesh_roots
    from ..models.robot import load_visual_model

    roots = robot.mesh_roots or mesh_roots(robot.urdf_path, [])
    return load_visual_model(robot.model, robot.urdf_path, robot.package_dirs, roots)


def scenario_scene(vis: Any, scenario: Any, q0: np.ndarray | None = None) -> RobotScene:
    """Draw ``scenario``'s robot (at ``q0``, default its initial state) and targets into ``vis``."""
    model = scenario.robot.model
    visual = visual_model_of(scenario.robot)
    q0 = scenario.q0 if q0 is None else q0
    spec = describe_scene(
        model,
        visual,
        leader=scenario.partition.leader_names,
        follower=scenario.partition.follower_names,
        frame=scenario.task.frame,
        targets=scenario.targets,
        axis_index=scenario.task.axis_index,
        q0=q0,
    )
    scene = RobotScene(vis, model, visual, spec)
    scene.show(q0, target=0)
    return scene


def view_points(model: pin.Model, qs: np.ndarray, extra: np.ndarray) -> np.ndarray:
    """Points the camera must see: every frame of the model at a few of ``qs``, and ``extra``."""
    qs = np.atleast_2d(qs)
    data = model.createData()
    pts = [np.atleast_2d(extra).reshape(-1, 3)]
    for q in qs[np.unique(np.linspace(0, len(qs) - 1, 12).astype(int))]:
        pin.framesForwardKinematics(model, data, q)
        pts.append(np.array([f.translation for f in data.oMf]))
    return np.vstack(pts)


def load_run(run_dir: str | os.PathLike[str]) -> tuple[Any, Trajectory]:
    """The scenario (``config.yaml``, with visuals) and the trajectory of a run directory.

    The folder is opened by :func:`pinfollow.sim.outputs.open_run`.

    Raises:
        IncompleteRunError: The folder holds a failed, killed or unfinished run
            (:func:`pinfollow.files.runfolder.check_complete`).
        PinfollowError: When the directory lacks its files, holds no rows, or they do not
            match.
    """
    from ..config import load_config

    record = open_run(run_dir)
    traj = record.trajectory()
    scenario = load_config(record.config_path, with_visuals=True)
    expected = coordinate_names(scenario.robot.model, "q", tangent=False)
    if list(traj.q_names) != expected:
        missing = [n for n in expected if n not in traj.q_names]
        extra = len([n for n in traj.q_names if n not in expected])
        why = f"missing {', '.join(missing)}" if missing else "in another order"
        if extra:
            why += f"{'; ' if missing else ', and '}{extra} column(s) not of the model"
        raise PinfollowError(
            f"{record.trajectory_path}: its configuration columns do not match the model "
            f"of {CONFIG} (expected {', '.join(expected)}; {why})"
        )
    return scenario, traj


def record_playback(
    vis: Any,
    scenario: Any,
    traj: Trajectory,
    *,
    speed: float = 1.0,
    fps: float = DEFAULT_FPS,
    play: bool = True,
) -> RobotScene:
    """Draw a run into ``vis``: the robot at its final pose, the full trail, the animation.

    The animation plays once (``speed`` run seconds per second) when ``play``, else waits
    for the viewer's play button; when it is not running the scene shows the final state.
    """
    check_speed(speed)
    scene = scenario_scene(vis, scenario, q0=traj.q[0])
    model = scenario.robot.model
    trail = frame_positions(model, scene.spec.frame, traj.q)
    current = nearest_target(traj.x_d, scenario.targets) if len(scenario.targets) else None
    scene.set_trail(trail)
    scene.set_camera(view_points(model, traj.q, np.vstack([trail, scene.spec.targets])))
    scene.show(traj.q[-1], target=None if current is None else int(current[-1]))
    rows = frame_rows(traj.t, fps=fps, speed=speed)
    anim = build_animation(scene, traj.q, rows, current, fps=fps)
    vis.set_animation(anim, play=play, repetitions=1)
    return scene


def export_html(
    run_dir: str | os.PathLike[str],
    html: str | os.PathLike[str],
    *,
    speed: float = 1.0,
    fps: float = DEFAULT_FPS,
    play: bool = True,
) -> Path:
    """Write a run as one self-contained HTML page (works offline, no server).

    Args:
        run_dir: A directory written by ``pinfollow run --out``.
        html: The file to write.
        speed: Run seconds per played second.
        fps: Animation frame rate [1/s].
        play: Start the animation when the page opens.

    Returns:
        The path written.

    Raises:
        OutputError: ``html`` is a folder or cannot be written (checked before anything).
        IncompleteRunError: ``run_dir`` does not hold a complete run.
    """
    meshcat = require_meshcat()
    check_writable_file(html, "--html")
    check_speed(speed)
    scenario, traj = load_run(run_dir)
    recorder = SceneRecorder()
    vis = meshcat.Visualizer(window=recorder)
    record_playback(vis, scenario, traj, speed=speed, fps=fps, play=play)
    path = Path(html)
    write_text(path, recorder.get_scene(title=f"pinfollow: {Path(run_dir).resolve().name}"))
    return path


def check_speed(speed: float) -> float:
    """``speed`` must be a positive finite number of run seconds per second.

    Raises:
        PinfollowError: NaN, zero, negative or infinite.
    """
    if not (isinstance(speed, (int, float)) and 0 < speed < math.inf):
        raise PinfollowError(f"--speed: expected a positive finite number, got {speed!r}")
    return float(speed)


def announce(url: str, open_browser: bool) -> None:
    """Print the viewer's URL and open it in a browser when asked (and possible)."""
    print(f"MeshCat viewer: {url}", file=sys.stderr, flush=True)
    if not open_browser:
        return
    if sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    ):
        print("no display: open the URL above in a browser", file=sys.stderr, flush=True)
        return
    webbrowser.open(url, new=2)


@contextlib.contextmanager
def serve_playback(
    run_dir: str | os.PathLike[str], *, speed: float = 1.0, open_browser: bool = False
) -> Iterator[ViewerServer]:
    """A running server showing the replay of ``run_dir``; stopped when the block exits."""
    check_speed(speed)
    scenario, traj = load_run(run_dir)
    with ViewerServer() as server:
        record_playback(server.visualizer(), scenario, traj, speed=speed)
        announce(server.web_url, open_browser)
        yield server


def wait_until_interrupted(server: ViewerServer, poll: float = 0.25) -> None:
    """Serve until Ctrl-C (or until the server process ends)."""
    print("Press Ctrl-C to stop the viewer.", file=sys.stderr, flush=True)
    with contextlib.suppress(KeyboardInterrupt):
        while server.running:
            time.sleep(poll)


def view_run(
    run_dir: str | os.PathLike[str],
    *,
    html: str | os.PathLike[str] | None = None,
    speed: float = 1.0,
    open_browser: bool = False,
    block: bool = True,
) -> Path | None:
    """Replay a saved run (``pinfollow view RUN_DIR [--html FILE]``).

    Args:
        run_dir: A directory written by ``pinfollow run --out``.
        html: Write a self-contained HTML page there instead of serving.
        speed: Run seconds per played second.
        open_browser: Open the page (served URL or written file) in a browser.
        block: When serving, keep serving until Ctrl-C (else return at once and stop).

    Returns:
        The HTML file written, or ``None`` when served.
    """
    if html is not None:
        path = export_html(run_dir, html, speed=speed)
        print(f"wrote {path}", file=sys.stderr, flush=True)
        if open_browser:
            announce(path.resolve().as_uri(), True)
        return path
    with serve_playback(run_dir, speed=speed, open_browser=open_browser) as server:
        if block:
            wait_until_interrupted(server)
    return None
