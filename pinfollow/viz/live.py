"""Watch a run as it computes: a ``simulate`` callback that paces and displays it.

The control loop only copies ``q`` and, to keep to ``speed`` × real time, sleeps when it
is ahead of the wall clock. Drawing happens in a separate thread at most ``fps`` times a
second with the newest state, so a slow display never slows the loop down; it just
shows fewer frames.
"""

from __future__ import annotations

import contextlib
import math
import sys
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import pinocchio as pin

from ..errors import PinfollowError, ViewerError
from .playback import announce, scenario_scene, view_points, wait_until_interrupted
from .scene import RobotScene
from .server import ViewerServer

#: Highest display rate [frames/s].
MAX_FPS = 30.0
#: Trail points closer than this to the previous one are dropped [m].
TRAIL_STEP = 1e-3


def target_index(t: float, n_targets: int, target_duration: float) -> int:
    """Index of the target held at time ``t`` [s] (the last one after the schedule ends)."""
    if n_targets == 0:
        return 0
    k = int(math.floor(t / target_duration + 1e-9)) if target_duration > 0 else 0
    return min(max(k, 0), n_targets - 1)


class LiveViewer:
    """``on_step(k, t, q)`` callback of ``simulate`` showing the run in a scene.

    Args:
        scene: Where to draw.
        n_targets: Number of targets of the schedule.
        target_duration: How long each target is held [s].
        speed: Run seconds per wall-clock second; ``math.inf`` runs unpaced.
        fps: Highest display rate [1/s] (at most :data:`MAX_FPS`).
        clock: Wall clock [s] (for tests).
        sleep: Sleep function (for tests).

    Attributes:
        frames: Number of frames drawn so far.
        steps: Number of steps received so far.
    """

    def __init__(
        self,
        scene: RobotScene,
        *,
        n_targets: int,
        target_duration: float,
        speed: float = 1.0,
        fps: float = MAX_FPS,
        clock: Callable[[], float] = time.perf_counter,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        if not speed > 0:
            raise PinfollowError(f"speed must be positive, got {speed}")
        if not fps > 0:
            raise PinfollowError(f"fps must be positive, got {fps}")
        self.scene = scene
        self.n_targets = n_targets
        self.target_duration = target_duration
        self.speed = float(speed)
        self.period = 1.0 / min(float(fps), MAX_FPS)
        self.clock, self.sleep = clock, sleep
        self.frames = 0
        self.steps = 0
        self._wall0: float | None = None
        self._lock = threading.Lock()
        self._latest: tuple[float, np.ndarray] | None = None
        self._pending: list[np.ndarray] = []
        self._trail: list[np.ndarray] = []
        self._error: BaseException | None = None
        self._stop = threading.Event()
        self._wake = threading.Event()
        self._data = scene.model.createData()
        self._fid = scene.model.getFrameId(scene.spec.frame)
        self._thread = threading.Thread(target=self._run, name="pinfollow-viewer", daemon=True)
        self._thread.start()

    def __call__(self, k: int, t: float, q: np.ndarray) -> None:
        """Record step ``k`` at run time ``t`` [s]; wait if ahead of ``speed`` × real time."""
        if self._error is not None:
            raise ViewerError(f"the live viewer stopped: {self._error}") from self._error
        if math.isfinite(self.speed):
            now = self.clock()
            if self._wall0 is None:
                self._wall0 = now - t / self.speed
            ahead = self._wall0 + t / self.speed - now
            if ahead > 0:
                self.sleep(ahead)
        q = np.array(q, dtype=float)
        with self._lock:
            self._latest = (float(t), q)
            self._pending.append(q)
        self.steps += 1

    def _take(self) -> tuple[tuple[float, np.ndarray] | None, list[np.ndarray]]:
        with self._lock:
            latest, pending = self._latest, self._pending
            self._latest, self._pending = None, []
        return latest, pending

    def _extend_trail(self, qs: list[np.ndarray]) -> None:
        for q in qs:
            pin.framesForwardKinematics(self.scene.model, self._data, q)
            p = self._data.oMf[self._fid].translation.copy()
            if not self._trail or np.linalg.norm(p - self._trail[-1]) >= TRAIL_STEP:
                self._trail.append(p)

    def _draw(self) -> bool:
        latest, pending = self._take()
        if latest is None:
            return False
        self._extend_trail(pending)
        t, q = latest
        self.scene.show(q, target_index(t, self.n_targets, self.target_duration))
        if len(self._trail) >= 2:
            self.scene.set_trail(np.array(self._trail))
        self.frames += 1
        return True

    def _run(self) -> None:
        next_frame = time.perf_counter()
        try:
            while not self._stop.is_set():
                self._stop.wait(max(0.0, next_frame - time.perf_counter()))
                next_frame = time.perf_counter() + self.period
                self._draw()
        except BaseException as exc:  # reported to the loop at its next step
            self._error = exc

    def close(self) -> None:
        """Stop the display thread, then draw the last state and the whole trail."""
        self._stop.set()
        self._thread.join()
        if self._error is None:
            self._draw()

    def __enter__(self) -> LiveViewer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@contextlib.contextmanager
def live_viewer(
    scenario: Any,
    speed: float = 1.0,
    open_browser: bool = False,
    *,
    fps: float = MAX_FPS,
    hold: bool = False,
    server: ViewerServer | None = None,
) -> Iterator[LiveViewer]:
    """Serve a live view of ``scenario`` and give the ``on_step`` callback for ``simulate``.

    Example:
        >>> with live_viewer(scenario, speed=2.0) as on_step:   # doctest: +SKIP
        ...     traj = pf.simulate(scenario, on_step=on_step)

    Args:
        scenario: The scenario to be simulated.
        speed: Run seconds per wall-clock second (``math.inf``: as fast as it computes).
        open_browser: Open the viewer page in a browser.
        fps: Highest display rate [1/s].
        hold: After the run, keep serving until Ctrl-C so the final state can be explored.
        server: A running server to use (it is left running); default: a new one, stopped
            when the block exits.
    """
    with contextlib.ExitStack() as stack:
        if server is None:
            server = stack.enter_context(ViewerServer())
        scene = scenario_scene(server.visualizer(), scenario)
        model, q0 = scenario.robot.model, scenario.q0
        scene.set_camera(view_points(model, np.atleast_2d(q0), scene.spec.targets))
        announce(server.web_url, open_browser)
        viewer = LiveViewer(
            scene,
            n_targets=len(scenario.targets),
            target_duration=scenario.target_duration,
            speed=speed,
            fps=fps,
        )
        with viewer:
            yield viewer
        if hold:
            print(
                f"run finished after {viewer.steps} steps ({viewer.frames} frames shown)",
                file=sys.stderr,
                flush=True,
            )
            wait_until_interrupted(server)
