"""Cases shared by the tests of bad input: config errors, hostile YAML, URDF and mesh builders."""

from __future__ import annotations

import os
from pathlib import Path

from conftest import DELETE

#: A string that must never appear in a message (it stands for a file's private content).
SECRET = "TOPSECRET-7f3a"

#: (id, dotted key to change, new value, key the error must name, text it must contain)
ERROR_CASES = [
    ("unknown-follower-joint", "partition.follower", ["elbw"], "partition.follower", "'elbow'"),
    (
        "unknown-leader-joint",
        "partition.leader",
        ["hip", "shouldr"],
        "partition.leader",
        "'shoulder'",
    ),
    (
        "joint-in-both",
        "partition.follower",
        ["shoulder"],
        "partition.follower",
        "'shoulder' is in both lists: it is also a leader joint",
    ),
    (
        "empty-follower",
        "partition.follower",
        [],
        "partition.follower",
        "the follower has no joints",
    ),
    ("empty-leader", "partition.leader", [], "partition.leader", "the leader has no joints"),
    (
        "leader-listed-twice",
        "partition.leader",
        ["hip", "hip", "shoulder"],
        "partition.leader",
        "hip listed twice for the leader",
    ),
    (
        "follower-listed-twice",
        "partition.follower",
        ["elbow", "elbow"],
        "partition.follower",
        "elbow listed twice for the follower",
    ),
    ("unknown-frame", "task.frame", "hnd", "task.frame", "'hand'"),
    ("bad-axis", "task.axes", ["x", "w"], "task.axes", "axes"),
    ("repeated-axis", "task.axes", ["x", "x"], "task.axes", "axes"),
    ("axes-not-a-list", "task.axes", 3, "task.axes", "list"),
    ("target-wrong-dim", "task.targets", [[0.5, 0.5, 0.5]], "task.targets[0]", "2 numbers"),
    (
        "second-target-wrong-dim",
        "task.targets",
        [[0.5, 0.5], [0.1]],
        "task.targets[1]",
        "2 numbers",
    ),
    ("target-not-number", "task.targets", [[0.5, "a"]], "task.targets[0]", "number"),
    ("negative-alpha", "follower.alpha", -3.0, "follower.alpha", "positive"),
    ("zero-alpha", "follower.alpha", 0, "follower.alpha", "positive"),
    ("alpha-string", "follower.alpha", "fast", "follower.alpha", "number"),
    ("negative-weight", "weights.elbow", -0.5, "weights.elbow", ">= 0"),
    (
        "negative-follower-weight",
        "follower.weights",
        {"elbow": -1},
        "follower.weights.elbow",
        ">= 0",
    ),
    ("negative-leader-weight", "leader.weights", {"hip": -1}, "leader.weights.hip", ">= 0"),
    ("weight-unknown-joint", "weights.elbo", 1.0, "weights.elbo", "'elbow'"),
    ("zero-dt", "simulation.dt", 0.0, "simulation.dt", "positive"),
    ("negative-dt", "simulation.dt", -0.01, "simulation.dt", "positive"),
    ("negative-gain", "task.gain", -0.1, "task.gain", "positive"),
    ("negative-posture-gain", "posture.gains", {"hip": -2.0}, "posture.gains.hip", ">= 0"),
    ("posture-unknown-joint", "posture.reference", {"hipp": 0.0}, "posture", "'hip'"),
    (
        "initial-unknown-joint",
        "simulation.initial",
        {"elbw": 0.0},
        "simulation.initial.elbw",
        "'elbow'",
    ),
    ("unknown-section", "simulaton", {"dt": 0.01}, "simulaton", "'simulation'"),
    ("unknown-key", "follower.alpah", 3.0, "follower.alpah", "'alpha'"),
    ("unknown-follower-type", "follower.type", "intent-filtr", "follower.type", "'intent-filter'"),
    ("unknown-assumption", "leader.assumes", "awar", "leader.assumes", "'aware'"),
    ("missing-section", "task", DELETE, "task", "missing"),
    ("missing-key", "task.frame", DELETE, "task.frame", "missing"),
    ("missing-urdf", "model.urdf", "nothing_here.urdf", "model.urdf", "nothing_here.urdf"),
    ("urdf-not-a-string", "model.urdf", 3, "model.urdf", "string"),
    ("locked-unknown-joint", "model.locked", {"hipp": 0.0}, "model.locked", "'hip'"),
    ("duration-below-dt", "simulation.duration", 0.001, "simulation.duration", "step"),
    (
        "damping-unknown-key",
        "simulation.damping",
        {"thresh": 1.0},
        "simulation.damping.thresh",
        "'threshold'",
    ),
    ("synergy-missing", "follower.type", "linear-synergy", "follower.synergy", "synergy"),
    (
        "initial-estimate-size",
        "follower.initial_estimate",
        [0.0],
        "follower.initial_estimate",
        "2 numbers",
    ),
]


def alias_bomb(key: str, levels: int = 9) -> str:
    """A few hundred bytes of nested anchors and aliases under ``key`` (10**levels values)."""
    lines = [f"{key}:", '  l0: &l0 "lol"']
    for i in range(1, levels):
        lines.append(f"  l{i}: &l{i} [" + ", ".join([f"*l{i - 1}"] * 10) + "]")
    lines.append("  top: [" + ", ".join([f"*l{levels - 1}"] * 10) + "]")
    return "\n".join(lines) + "\n"


JOINT = '<joint name="j" type="revolute"><parent link="a"/><child link="{child}"/>'


LIMIT = '<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/>'


def joints(*edges: tuple[str, str, str]) -> str:
    """Links and revolute joints ``(name, parent, child)`` of a URDF body."""
    links = sorted({link for _, p, c in edges for link in (p, c)})
    body = "".join(f'<link name="{n}"/>' for n in links)
    for name, parent, child in edges:
        body += (
            f'<joint name="{name}" type="revolute"><parent link="{parent}"/>'
            f'<child link="{child}"/>{LIMIT}</joint>'
        )
    return f'<robot name="r">{body}</robot>'


BODY = '<link name="a"/><link name="b"/>' + JOINT.format(child="b") + LIMIT + "</joint>"


MESH = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"


def mesh_model(tmp_path: Path, filename: str) -> Path:
    """``pkg/urdf/r.urdf`` whose link ``a`` shows ``filename``; ``pkg/meshes/m.obj``, a
    symbolic link ``pkg/meshes/link.obj`` and a pipe ``pkg/meshes/fifo.obj``;
    ``outside/secret.obj`` beside ``pkg``."""
    for folder in ("pkg/urdf", "pkg/meshes", "outside"):
        (tmp_path / folder).mkdir(parents=True, exist_ok=True)
    (tmp_path / "pkg/meshes/m.obj").write_text(MESH)
    (tmp_path / "outside/secret.obj").write_text(MESH + f"# {SECRET}\n")
    if not (tmp_path / "pkg/meshes/link.obj").is_symlink():
        (tmp_path / "pkg/meshes/link.obj").symlink_to(tmp_path / "outside/secret.obj")
        os.mkfifo(tmp_path / "pkg/meshes/fifo.obj")
    path = tmp_path / "pkg/urdf/r.urdf"
    path.write_text(
        f'<robot name="r"><link name="a"><visual><geometry><mesh filename="{filename}"/>'
        "</geometry></visual></link>" + BODY[len('<link name="a"/>') :] + "</robot>"
    )
    return path
