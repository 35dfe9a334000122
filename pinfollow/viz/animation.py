"""A run as a meshcat animation: keyframes of the robot and of the current target."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .scene import CURRENT_TARGET_NODE, RobotScene

if TYPE_CHECKING:
    from meshcat.animation import Animation

#: Frame rate of exported animations [frames/s].
DEFAULT_FPS = 30


def frame_rows(t: np.ndarray, fps: float = DEFAULT_FPS, speed: float = 1.0) -> np.ndarray:
    """Which recorded step each animation frame shows.

    Frame ``i`` plays at ``i / fps`` seconds and shows the last step at or before the run
    time ``speed * i / fps``; the last frame is the last step.

    Args:
        t: Times of the recorded steps [s], increasing, (K,).
        fps: Animation frame rate [1/s].
        speed: Run seconds per played second (2 plays twice as fast).

    Returns:
        Row indices into ``t``, non-decreasing, ending with ``K - 1``.
    """
    if fps <= 0 or speed <= 0:
        raise ValueError(f"fps and speed must be positive, got fps={fps}, speed={speed}")
    t = np.asarray(t, dtype=float)
    if t.size == 0:
        return np.zeros(0, dtype=int)
    duration = float(t[-1] - t[0])
    n = int(np.floor(duration / speed * fps + 1e-9)) + 1
    times = t[0] + speed * np.arange(n) / fps
    rows = np.searchsorted(t, times + 1e-12, side="right") - 1
    rows = np.clip(rows, 0, t.size - 1)
    if rows[-1] != t.size - 1:
        rows = np.append(rows, t.size - 1)
    return rows


def build_animation(
    scene: RobotScene,
    q: np.ndarray,
    rows: np.ndarray,
    targets: np.ndarray | None = None,
    fps: float = DEFAULT_FPS,
) -> Animation:
    """Keyframes of ``scene`` for the configurations ``q[rows]``.

    Args:
        scene: The scene whose nodes are animated.
        q: Recorded configurations, (K, nq).
        rows: The step shown by each frame (see :func:`frame_rows`).
        targets: Index of the current target at each step, (K,), or ``None``.
        fps: Frame rate [1/s].

    Returns:
        A ``meshcat.animation.Animation`` (give it to ``Visualizer.set_animation``).
    """
    from meshcat.animation import Animation

    anim = Animation(default_framerate=fps)
    spec_targets = scene.spec.targets
    for i, k in enumerate(rows):
        with anim.at_frame(scene.vis, i) as frame:
            for node, T in scene.placements(q[k]):
                frame[node].set_transform(T)
            if targets is not None and len(spec_targets):
                T = np.eye(4)
                T[:3, 3] = spec_targets[int(targets[k])]
                frame[CURRENT_TARGET_NODE].set_transform(T)
    return anim
