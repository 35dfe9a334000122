"""A run as a meshcat animation: keyframes of the robot and of the current target."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from .scene import CURRENT_TARGET_NODE, RobotScene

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


@dataclass
class CompactAnimation:
    """Keyframes as float32 arrays: what ``Visualizer.set_animation`` sends.

    meshcat's own ``Animation`` lowers every keyframe to a msgpack map of float64 values;
    this one lowers each track to two float32 arrays (frame numbers, values), which the
    viewer's three.js ``AnimationClip.parse`` takes as they are, and leaves out the tracks
    of nodes that do not move (they keep the transform they were given).

    Attributes:
        fps: Frame rate [1/s]; keyframe ``i`` plays at ``i / fps`` s.
        tracks: Per scene path (as meshcat lowers it), per track name (``position``,
            ``quaternion``): the values, (n_frames, 3) or (n_frames, 4) [m, -].
    """

    fps: float
    tracks: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)

    def lower(self) -> list[dict[str, Any]]:
        """The ``animations`` list of meshcat's ``set_animation`` command."""
        import meshcat.geometry as mg

        out = []
        for path, tracks in self.tracks.items():
            lowered = []
            for name, values in tracks.items():
                frames = np.arange(len(values), dtype=np.float32)
                lowered.append(
                    {
                        "name": f".{name}",
                        "type": "vector3" if name == "position" else "quaternion",
                        "times": mg.pack_numpy_array(frames)["array"],
                        "values": mg.pack_numpy_array(
                            np.ascontiguousarray(values, dtype=np.float32).reshape(-1)
                        )["array"],
                    }
                )
            out.append(
                {"path": path, "clip": {"fps": self.fps, "name": "default", "tracks": lowered}}
            )
        return out


def quaternions_xyzw(R: np.ndarray) -> np.ndarray:
    """Unit quaternions (x, y, z, w) of rotation matrices ``R`` (K, 3, 3), sign-continuous."""
    out = np.empty((len(R), 4))
    for k, r in enumerate(R):
        out[k] = pin.Quaternion(r).coeffs()  # Pinocchio's coeffs() is (x, y, z, w)
    # q and -q are the same rotation: keep consecutive keys on one side (no spin on lerp)
    for k in range(1, len(out)):
        if out[k] @ out[k - 1] < 0:
            out[k] = -out[k]
    return out


def _moving(values: np.ndarray) -> bool:
    v = np.asarray(values, dtype=np.float32)
    return bool(np.any(v != v[:1]))


def build_animation(
    scene: RobotScene,
    q: np.ndarray,
    rows: np.ndarray,
    targets: np.ndarray | None = None,
    fps: float = DEFAULT_FPS,
) -> CompactAnimation:
    """Keyframes of ``scene`` for the configurations ``q[rows]``.

    Args:
        scene: The scene whose nodes are animated.
        q: Recorded configurations, (K, nq).
        rows: The step shown by each frame (see :func:`frame_rows`).
        targets: Index of the current target at each step, (K,), or ``None``.
        fps: Frame rate [1/s].

    Returns:
        A :class:`CompactAnimation` (give it to ``Visualizer.set_animation``); a node
        whose position (or orientation) is the same in every frame (in float32) has no
        position (orientation) track.
    """
    rows = np.asarray(rows, dtype=int)
    placements = [scene.placements(q[k]) for k in rows]
    anim = CompactAnimation(fps=float(fps))
    if not placements:
        return anim
    for j, (node, _) in enumerate(placements[0]):
        T = np.array([p[j][1] for p in placements])
        tracks = {}
        if _moving(T[:, :3, 3]):
            tracks["position"] = T[:, :3, 3]
        R = T[:, :3, :3]
        if _moving(R):
            R = R / np.linalg.norm(R, axis=1)[:, None, :]  # drop a primitive's scale
            tracks["quaternion"] = quaternions_xyzw(R)
        if tracks:
            anim.tracks[scene.vis[node].path.lower()] = tracks
    spec_targets = scene.spec.targets
    if targets is not None and len(spec_targets):
        marker = spec_targets[np.asarray(targets, dtype=int)[rows]]
        if _moving(marker):
            anim.tracks[scene.vis[CURRENT_TARGET_NODE].path.lower()] = {"position": marker}
    return anim
