"""The pictures of docs/mocap.md: where the bundled marker sets sit on their models.

    python scripts/mocap_markers.py                  # writes docs/mocap_markers_*.png
    python scripts/mocap_markers.py --out DIR

The MyoSuite configs' pictures need the biomech extra (pip install 'pinfollow[biomech]').

Each picture shows the model at its config's ``simulation.initial`` posture in two views
(from the side: world x, z; from the front: world y, z) [m]: the segments (a line from
each joint to its parent joint, and from its joint to each frame a marker is on) and each
marker of the config's ``markers.set`` where ``pinfollow ik`` expects it (its
frame's placement times ``at``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402

import pinfollow as pf  # noqa: E402
from pinfollow.mocap import MarkerSet  # noqa: E402
from pinfollow.mocap.kinematics import MarkerKinematics  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
#: picture name → the config whose marker set it shows
PICTURES = {
    "arm": ROOT / "configs" / "experiment_3link.yaml",
    "human": ROOT / "configs" / "human_prosthetic_elbow.yaml",
    "myo": ROOT / "configs" / "myo_prosthetic_elbow.yaml",
    "myo_supernumerary": ROOT / "configs" / "myo_supernumerary_arm.yaml",
}
#: (horizontal, vertical) world axes of each view, and its name
VIEWS = (
    ((0, 2), "from the side: x forward, z up [m]"),
    ((1, 2), "from the front: y left, z up [m]"),
)


def scene(config: Path) -> tuple[list[tuple[np.ndarray, np.ndarray]], dict[str, np.ndarray]]:
    """The segments (pairs of world points) and the markers' world positions [m]."""
    scenario = pf.load_config(config)
    model = scenario.robot.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, scenario.q0)
    markers = MarkerSet.from_config(scenario.config, file=str(config))
    segments = []
    for j in range(1, model.njoints):  # each joint to its parent joint
        if model.parents[j] > 0:
            segments.append((data.oMi[model.parents[j]].translation, data.oMi[j].translation))
    for name in {m.frame for m in markers.markers}:  # each marker's frame to its joint
        frame = model.frames[model.getFrameId(name)]
        segments.append(
            (data.oMi[frame.parentJoint].translation, data.oMf[model.getFrameId(name)].translation)
        )
    segments = [(a.copy(), b.copy()) for a, b in segments if np.linalg.norm(b - a) > 1e-9]
    positions = MarkerKinematics(model, markers).positions(scenario.q0)
    return segments, dict(zip(markers.names, positions, strict=True))


def draw(config: Path, path: Path, title: str) -> dict[str, np.ndarray]:
    """Write the picture of ``config``'s marker set; the marker positions drawn [m]."""
    segments, markers = scene(config)
    fig, axes = plt.subplots(1, 2, figsize=(10, 6), constrained_layout=True)
    for ax, ((h, v), label) in zip(axes, VIEWS, strict=True):
        for a, b in segments:
            ax.plot([a[h], b[h]], [a[v], b[v]], color="0.35", lw=3, solid_capstyle="round")
        for name, x in markers.items():
            ax.plot(x[h], x[v], "o", color="tab:red", ms=6)
            ax.annotate(name, (x[h], x[v]), xytext=(4, 3), textcoords="offset points", fontsize=8)
        ax.set_aspect("equal")
        ax.set_xlabel(label)
        ax.grid(alpha=0.3)
    fig.suptitle(title)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return markers


def main() -> int:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--out", default=str(ROOT / "docs"), help="folder (default docs/)")
    args = p.parse_args()
    for name, config in PICTURES.items():
        path = Path(args.out) / f"mocap_markers_{name}.png"
        draw(config, path, f"{config.name}: markers.set at simulation.initial")
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
