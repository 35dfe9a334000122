"""What the viewer shows: link colours by agent, targets, the end-effector trail.

The decisions (which geometry is the leader's, where the targets are in the world) are
pure functions of the model and the task and are tested without a browser;
:class:`RobotScene` then draws them into any ``meshcat.Visualizer`` with Pinocchio's
``MeshcatVisualizer``.

Scene tree (below meshcat's ``/meshcat`` root):

- ``pinfollow/robot/visuals/<geometry>``: the robot's visual model;
- ``pinfollow/targets/<i>``: one sphere per target, ``pinfollow/targets/current``: a
  larger translucent sphere on the target being reached;
- ``pinfollow/trail``: the end-effector path as a line.
"""

from __future__ import annotations

import enum
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from ..errors import UnknownFrameError
from ..models.coupling import source_of
from .meshes import DISPLAY_TOLERANCE, DisplayMesh, display_mesh, is_mesh

ROOT = "pinfollow"
ROBOT_NODE = f"{ROOT}/robot"
TARGETS_NODE = f"{ROOT}/targets"
CURRENT_TARGET_NODE = f"{TARGETS_NODE}/current"
TRAIL_NODE = f"{ROOT}/trail"

RGBA = tuple[float, float, float, float]
#: From where the camera looks at the scene: the side (-y), a little right and above.
CAMERA_DIRECTION = np.array([0.25, -1.0, 0.3]) / np.linalg.norm([0.25, -1.0, 0.3])


class Role(enum.Enum):
    """Which agent moves a link."""

    LEADER = "leader"
    FOLLOWER = "follower"
    FIXED = "fixed"


@dataclass(frozen=True)
class Palette:
    """Colours of the scene (RGBA in [0, 1])."""

    leader: RGBA = (0.95, 0.50, 0.10, 1.0)
    follower: RGBA = (0.10, 0.45, 0.95, 1.0)
    fixed: RGBA = (0.45, 0.45, 0.48, 1.0)
    target: RGBA = (0.15, 0.70, 0.30, 0.6)
    current_target: RGBA = (0.90, 0.10, 0.60, 0.45)
    trail: RGBA = (0.10, 0.10, 0.10, 1.0)

    def of(self, role: Role) -> RGBA:
        """The link colour of ``role``."""
        colors = {Role.LEADER: self.leader, Role.FOLLOWER: self.follower, Role.FIXED: self.fixed}
        return colors[role]


def joint_roles(model: pin.Model, leader: Iterable[str], follower: Iterable[str]) -> list[Role]:
    """Role of the bodies of every joint (index = joint id, 0 = universe).

    A body is moved by the nearest joint on its way to the root that belongs to an
    agent (a coupled joint belongs to the agent of the coordinate it follows): below a
    follower joint it is the follower's (a hand after a prosthetic elbow), below a leader
    joint the leader's; bodies of the universe (and of joints of neither agent up to the
    root) are fixed.
    """
    leader, follower = set(leader), set(follower)
    roles = [Role.FIXED] * model.njoints
    for jid in range(1, model.njoints):  # parents come before children in Pinocchio
        name = str(model.names[source_of(model, jid)])  # a coupled joint: its source's
        if name in follower:
            roles[jid] = Role.FOLLOWER
        elif name in leader:
            roles[jid] = Role.LEADER
        else:
            roles[jid] = roles[model.parents[jid]]
    return roles


def geometry_roles(
    model: pin.Model,
    visual_model: pin.GeometryModel,
    leader: Iterable[str],
    follower: Iterable[str],
) -> dict[str, Role]:
    """Role of every geometry object of ``visual_model``, by geometry name."""
    roles = joint_roles(model, leader, follower)
    return {str(g.name): roles[g.parentJoint] for g in visual_model.geometryObjects}


def colored_visual_model(
    visual_model: pin.GeometryModel, colors: dict[str, RGBA]
) -> pin.GeometryModel:
    """A copy of ``visual_model`` whose geometries have the given colours (by name)."""
    out = visual_model.copy()
    for geom in out.geometryObjects:
        if geom.name in colors:
            geom.meshColor = np.asarray(colors[geom.name], dtype=float)
            geom.overrideMaterial = True  # also recolours meshes that carry their own
    return out


def frame_id(model: pin.Model, frame: str) -> int:
    """Index of ``frame``; :class:`UnknownFrameError` when the model has none."""
    if not model.existFrame(frame):
        raise UnknownFrameError(frame, [str(f.name) for f in model.frames])
    return int(model.getFrameId(frame))


def frame_positions(model: pin.Model, frame: str, qs: np.ndarray) -> np.ndarray:
    """World positions [m] of ``frame`` for each configuration row of ``qs``, (K, 3)."""
    fid = frame_id(model, frame)
    data = model.createData()
    qs = np.atleast_2d(np.asarray(qs, dtype=float))
    out = np.empty((qs.shape[0], 3))
    for k, q in enumerate(qs):
        pin.framesForwardKinematics(model, data, q)
        out[k] = data.oMf[fid].translation
    return out


def targets_world(
    targets: np.ndarray, axis_index: Sequence[int], reference: np.ndarray
) -> np.ndarray:
    """Targets given on some world axes as 3-D points, (G, 3).

    Args:
        targets: (G, m) target positions on the task axes [m].
        axis_index: The world axis (0, 1, 2) of each of the m task coordinates.
        reference: A world point [m] whose coordinates fill the axes the task leaves
            free (the end-effector at the start, so planar targets lie in its plane).
    """
    targets = np.atleast_2d(np.asarray(targets, dtype=float))
    axes = np.asarray(axis_index, dtype=int)
    if targets.shape[1] != axes.size:
        raise ValueError(f"targets have {targets.shape[1]} coordinates for {axes.size} axes")
    out = np.tile(np.asarray(reference, dtype=float), (targets.shape[0], 1))
    out[:, axes] = targets
    return out


def nearest_target(points: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Index of the target nearest to each row of ``points`` (same axes), (K,)."""
    points, targets = np.atleast_2d(points), np.atleast_2d(targets)
    dist = np.linalg.norm(points[:, None, :] - targets[None, :, :], axis=2)
    return np.argmin(dist, axis=1)


@dataclass(frozen=True)
class SceneSpec:
    """Everything the viewer draws besides the robot's motion.

    Attributes:
        roles: Role of each visual geometry, by name.
        colors: Colour of each visual geometry, by name.
        frame: The end-effector frame whose path is the trail.
        targets: Target positions in the world [m], (G, 3).
        target_radius: Radius of the target spheres [m].
        palette: The colours.
    """

    roles: dict[str, Role]
    colors: dict[str, RGBA]
    frame: str
    targets: np.ndarray
    target_radius: float = 0.03
    palette: Palette = field(default_factory=Palette)

    def geometries_of(self, role: Role) -> list[str]:
        """Names of the geometries of ``role``."""
        return [name for name, r in self.roles.items() if r is role]


def describe_scene(
    model: pin.Model,
    visual_model: pin.GeometryModel,
    *,
    leader: Iterable[str],
    follower: Iterable[str],
    frame: str,
    targets: np.ndarray,
    axis_index: Sequence[int],
    q0: np.ndarray,
    palette: Palette | None = None,
    target_radius: float = 0.03,
) -> SceneSpec:
    """Decide colours and target positions of a scene.

    Args:
        model: The kinematic model.
        visual_model: Its visual geometry.
        leader: Names of the leader's joints.
        follower: Names of the follower's joints.
        frame: The task frame (end effector).
        targets: (G, m) targets on the task axes [m].
        axis_index: World axis of each task coordinate.
        q0: The initial configuration (fills the axes the task leaves free).
        palette: Colours (default :class:`Palette`).
        target_radius: Radius of the target spheres [m].
    """
    palette = palette or Palette()
    roles = geometry_roles(model, visual_model, leader, follower)
    reference = frame_positions(model, frame, q0)[0]
    return SceneSpec(
        roles=roles,
        colors={name: palette.of(role) for name, role in roles.items()},
        frame=frame,
        targets=targets_world(targets, axis_index, reference),
        target_radius=target_radius,
        palette=palette,
    )


def _hex(rgba: RGBA) -> int:
    # Truncated like Pinocchio's MeshcatVisualizer does for the robot's own materials.
    r, g, b = (int(255 * float(c)) for c in rgba[:3])
    return (r << 16) | (g << 8) | b


def _material(rgba: RGBA, **properties: Any) -> Any:
    import meshcat.geometry as mg

    mat = mg.MeshLambertMaterial(color=_hex(rgba), **properties)
    if rgba[3] < 1.0:
        mat.transparent = True
        mat.opacity = float(rgba[3])
    return mat


def _translation(p: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = p
    return T


def _mesh_geometry(mesh: DisplayMesh) -> Any:
    """A meshcat geometry of ``mesh``: float32 vertices, 16-bit indices when they fit."""
    import meshcat.geometry as mg
    import umsgpack

    class _Mesh(mg.Geometry):
        def lower(self, object_data: Any) -> dict[str, Any]:
            # msgpack extension codes of meshcat's viewer: 0x14 Uint16Array, 0x16 Uint32Array
            small = len(mesh.vertices) <= 0xFFFF
            index = np.asarray(mesh.faces, dtype=np.uint16 if small else np.uint32)
            return {
                "uuid": self.uuid,
                "type": "BufferGeometry",
                "data": {
                    "attributes": {
                        "position": mg.pack_numpy_array(
                            np.asarray(mesh.vertices, dtype=np.float32).T
                        )
                    },
                    "index": {
                        "itemSize": 1,
                        "type": "Uint16Array" if small else "Uint32Array",
                        "array": umsgpack.Ext(0x14 if small else 0x16, index.tobytes()),
                        "normalized": False,
                    },
                },
            }

    return _Mesh()


class RobotScene:
    """The robot, its targets and its trail, drawn into a ``meshcat.Visualizer``.

    Meshes are drawn from the triangles Pinocchio loaded (:mod:`pinfollow.viz.meshes`),
    decimated within ``tolerance``, in the colour of their role whatever the file's own
    materials; primitives (boxes, cylinders, spheres) by Pinocchio's ``MeshcatVisualizer``.

    Args:
        vis: The visualizer (connected to a server or to a :class:`SceneRecorder`).
        model: The kinematic model.
        visual_model: Its visual geometry (uncoloured; ``spec.colors`` are applied).
        spec: What to draw.
        tolerance: Decimation tolerance of heavy meshes [m].
    """

    def __init__(
        self,
        vis: Any,
        model: pin.Model,
        visual_model: pin.GeometryModel,
        spec: SceneSpec,
        tolerance: float = DISPLAY_TOLERANCE,
    ) -> None:
        from pinocchio.visualize import MeshcatVisualizer

        self.vis = vis
        self.model = model
        self.spec = spec
        self._fid = frame_id(model, spec.frame)
        self.visual_model = colored_visual_model(visual_model, spec.colors)
        self.visual_data = self.visual_model.createData()
        self.data = model.createData()
        primitives = pin.GeometryModel()
        for geom in self.visual_model.geometryObjects:
            if not is_mesh(geom):
                primitives.addGeometryObject(geom)
        self.viz = MeshcatVisualizer(model, visual_model=primitives)
        self.viz.initViewer(viewer=vis)
        self.viz.loadViewerModel(rootNodeName=ROBOT_NODE)
        self.viz.setBackgroundColor("gray")
        #: The mesh drawn for each mesh geometry, by geometry name.
        self.meshes: dict[str, DisplayMesh] = {}
        cache: dict[tuple[Any, ...], DisplayMesh] = {}
        for geom, node in zip(self.visual_model.geometryObjects, self.visual_nodes, strict=True):
            if is_mesh(geom):
                import meshcat.geometry as mg

                mesh = display_mesh(geom, tolerance, cache)
                self.meshes[str(geom.name)] = mesh
                rgba = spec.colors.get(str(geom.name), spec.palette.fixed)
                self.vis[node].set_object(
                    mg.Mesh(_mesh_geometry(mesh), _material(rgba, flatShading=True))
                )
        self._nodes = self.visual_nodes
        self._current: int | None = None
        self._draw_targets()

    @property
    def visual_nodes(self) -> list[str]:
        """Scene paths of the robot's geometries (relative to the visualizer)."""
        return [f"{ROBOT_NODE}/visuals/{g.name}" for g in self.visual_model.geometryObjects]

    def _draw_targets(self) -> None:
        import meshcat.geometry as mg

        r = self.spec.target_radius
        for i, p in enumerate(self.spec.targets):
            node = self.vis[f"{TARGETS_NODE}/{i}"]
            node.set_object(mg.Sphere(r), _material(self.spec.palette.target))
            node.set_transform(_translation(p))
        if len(self.spec.targets):
            node = self.vis[CURRENT_TARGET_NODE]
            node.set_object(mg.Sphere(2.0 * r), _material(self.spec.palette.current_target))
            node.set_property("visible", False)

    def placements(self, q: np.ndarray) -> list[tuple[str, np.ndarray]]:
        """Scene path and 4×4 world transform of every robot geometry at ``q``."""
        pin.forwardKinematics(self.model, self.data, q)
        pin.updateGeometryPlacements(self.model, self.data, self.visual_model, self.visual_data)
        out = []
        for gid, geom in enumerate(self.visual_model.geometryObjects):
            T = self.visual_data.oMg[gid].homogeneous.copy()
            if not is_mesh(geom):  # a mesh's vertices carry its scale already
                T[:3, :3] = T[:3, :3] * np.asarray(geom.meshScale)[None, :]
            out.append((self._nodes[gid], T))
        return out

    def show(self, q: np.ndarray, target: int | None = None) -> None:
        """Place the robot at ``q`` and highlight target ``target`` (when it changed)."""
        for node, T in self.placements(q):
            self.vis[node].set_transform(T)
        if target is not None and target != self._current and len(self.spec.targets):
            node = self.vis[CURRENT_TARGET_NODE]
            node.set_transform(_translation(self.spec.targets[target]))
            if self._current is None:
                node.set_property("visible", True)
            self._current = target

    def set_trail(self, points: np.ndarray) -> None:
        """Draw the end-effector path through ``points`` (N, 3) [m]."""
        import meshcat.geometry as mg

        points = np.asarray(points, dtype=np.float32)
        if points.shape[0] < 2:
            return
        line = mg.Line(
            mg.PointsGeometry(points.T),
            mg.LineBasicMaterial(color=_hex(self.spec.palette.trail), linewidth=2),
        )
        self.vis[TRAIL_NODE].set_object(line)

    def set_camera(self, points: np.ndarray) -> None:
        """Look at the scene from the side (world -y) so that all ``points`` (N, 3) fit.

        meshcat's orbit controls aim at the world origin, so a live view places the
        camera to see the points from there; a recorded page (:class:`SceneRecorder`)
        can aim its controls, so it aims at the centre of the points.
        """
        points = np.atleast_2d(np.asarray(points, dtype=float))
        aims = hasattr(self.vis.window, "camera_target")
        center = 0.5 * (points.min(axis=0) + points.max(axis=0)) if aims else np.zeros(3)
        radius = max(float(np.max(np.linalg.norm(points - center, axis=1))), 0.2)
        # A sphere of `radius` fits a 75° field of view from radius / sin(37.5°) ≈ 1.64 r.
        eye = center + 2.0 * radius * CAMERA_DIRECTION
        if aims:
            self.vis.window.camera_target = center
        # The camera node uses three.js axes: (x, z, -y) of the world.
        self.vis["/Cameras/default/rotated/<object>"].set_property(
            "position", [float(eye[0]), float(eye[2]), float(-eye[1])]
        )
