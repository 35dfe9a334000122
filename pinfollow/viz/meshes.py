"""Triangle meshes of the robot for display: read from Pinocchio's geometry, decimated.

The viewer draws a mesh from the triangles Pinocchio (through coal and assimp) loaded for
the model, not from the mesh file: the vertices are then in the frame of the geometry
object with the URDF's ``scale`` applied, whatever the file's format (``.stl``, ``.obj``,
``.dae``: a Collada file's node matrices, ``<unit>`` and ``<up_axis>`` are resolved the
way Pinocchio resolves them), and the viewer paints them with one material (the role's
colour) instead of the file's own.

Heavy meshes are decimated by vertex clustering (:func:`decimate`): space is cut in cubes
of edge ``tolerance / √3``, all vertices of a cube merge into the one of them nearest to
their mean, and the triangles that collapse are dropped. Every displayed vertex is then an
original vertex at most ``tolerance`` [m] from each vertex it stands for, so every point
of the displayed surface is within ``tolerance`` of the original surface (a point
``Σ λ_i v'_i`` of a kept triangle lies within ``max |v'_i − v_i| ≤ tolerance`` of the
original point ``Σ λ_i v_i``). The other way round (original to displayed) is not bounded
by construction: a part thinner than a cube collapses and vanishes (a 5 mm cap of the
UR5's shoulder did). So :func:`display_mesh` measures it: the decimated mesh is kept only
when its bounding box is within ``tolerance`` of the original's on every axis and
:data:`SAMPLES` points drawn on the original surface all lie within ``tolerance`` of it
(:func:`surface_deviation`); otherwise decimation is tried again with half the tolerance,
and after :data:`ATTEMPTS` tries the original mesh is drawn.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

#: Default decimation tolerance [m]: the largest distance of a displayed vertex from each
#: original vertex it replaces (see the module docstring).
DISPLAY_TOLERANCE = 1e-3
#: Meshes with more triangles than this are decimated for display.
DECIMATE_ABOVE = 2000
#: Points sampled on the original surface to check a decimated mesh.
SAMPLES = 400
#: Decimations tried (halving the tolerance each time) before a mesh is drawn as it is.
ATTEMPTS = 3


@dataclass(frozen=True)
class DisplayMesh:
    """A triangle mesh in its geometry object's frame.

    Attributes:
        vertices: (V, 3) vertex positions [m], float32.
        faces: (F, 3) vertex indices of each triangle (counter-clockwise seen from outside).
    """

    vertices: np.ndarray
    faces: np.ndarray

    @property
    def key(self) -> str:
        """A digest of the mesh's content: equal meshes (a mesh used twice) share it."""
        h = hashlib.sha1(np.ascontiguousarray(self.vertices, dtype=np.float32).tobytes())
        h.update(np.ascontiguousarray(self.faces, dtype=np.int64).tobytes())
        return h.hexdigest()


def is_mesh(geom: pin.GeometryObject) -> bool:
    """Whether ``geom`` is a triangle mesh loaded from a file (not a box, a cylinder...)."""
    geometry = geom.geometry
    return bool(geom.meshPath) and hasattr(geometry, "tri_indices") and geometry.num_tris > 0


def mesh_of(geom: pin.GeometryObject) -> DisplayMesh:
    """The triangles Pinocchio loaded for ``geom`` (scale applied, geometry frame) [m]."""
    geometry = geom.geometry
    vertices = np.asarray(geometry.vertices(), dtype=float).reshape(-1, 3)
    faces = np.empty((geometry.num_tris, 3), dtype=np.int64)
    for k in range(geometry.num_tris):
        tri = geometry.tri_indices(k)
        faces[k] = (tri[0], tri[1], tri[2])
    return DisplayMesh(vertices.astype(np.float32), faces)


def decimate(mesh: DisplayMesh, tolerance: float) -> DisplayMesh:
    """Merge vertices closer than a cube of edge ``tolerance / √3`` (module docstring).

    Args:
        mesh: The mesh.
        tolerance: Largest distance [m] of a kept vertex from a vertex it replaces; > 0.

    Returns:
        A mesh whose vertices are a subset of ``mesh``'s, without collapsed or repeated
        triangles, unused vertices removed.
    """
    if not tolerance > 0:
        raise ValueError(f"tolerance must be a positive length [m], got {tolerance!r}")
    V = np.asarray(mesh.vertices, dtype=float)
    F = np.asarray(mesh.faces, dtype=np.int64)
    if len(V) == 0 or len(F) == 0:
        return mesh
    cell = tolerance / np.sqrt(3.0)
    cells = np.floor((V - V.min(axis=0)) / cell).astype(np.int64)
    _, cluster = np.unique(cells, axis=0, return_inverse=True)
    cluster = cluster.reshape(-1)
    n = int(cluster.max()) + 1
    counts = np.bincount(cluster, minlength=n).astype(float)
    sums = np.stack([np.bincount(cluster, V[:, i], minlength=n) for i in range(3)], 1)
    mean = sums / counts[:, None]
    dist = np.linalg.norm(V - mean[cluster], axis=1)
    # the vertex nearest to its cluster's mean: sort by (cluster, distance), first of each
    order = np.lexsort((dist, cluster))
    first = np.ones(len(order), dtype=bool)
    first[1:] = cluster[order][1:] != cluster[order][:-1]
    representative = np.empty(n, dtype=np.int64)
    representative[cluster[order][first]] = order[first]
    G = representative[cluster[F]]
    keep = (G[:, 0] != G[:, 1]) & (G[:, 1] != G[:, 2]) & (G[:, 0] != G[:, 2])
    G = G[keep]
    # a triangle met twice with the same orientation (its vertices rotated) is drawn once
    rolled = np.argmin(G, axis=1)
    canon = np.stack([G[np.arange(len(G)), (rolled + i) % 3] for i in range(3)], 1)
    _, unique_rows = np.unique(canon, axis=0, return_index=True)
    G = G[np.sort(unique_rows)]
    used, faces = np.unique(G, return_inverse=True)
    return DisplayMesh(V[used].astype(np.float32), faces.reshape(-1, 3).astype(np.int64))


def display_mesh(
    geom: pin.GeometryObject,
    tolerance: float = DISPLAY_TOLERANCE,
    cache: dict[tuple[Any, ...], DisplayMesh] | None = None,
) -> DisplayMesh:
    """The mesh of ``geom`` as the viewer draws it: decimated when heavy.

    Args:
        geom: A geometry object for which :func:`is_mesh` holds.
        tolerance: Decimation tolerance [m] (module docstring).
        cache: Meshes already built, by file, scale and tolerance (a file used twice is
            read once).
    """
    key = (geom.meshPath, tuple(np.round(np.asarray(geom.meshScale, dtype=float), 12)), tolerance)
    if cache is not None and key in cache:
        return cache[key]
    mesh = mesh_of(geom)
    if len(mesh.faces) > DECIMATE_ABOVE:
        mesh = faithful_decimation(mesh, tolerance)
    if cache is not None:
        cache[key] = mesh
    return mesh


def faithful_decimation(mesh: DisplayMesh, tolerance: float) -> DisplayMesh:
    """:func:`decimate` whose result passes the checks of the module docstring, or ``mesh``."""
    points = sample_surface(mesh, SAMPLES)
    lo, hi = mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)
    cell = tolerance
    for _ in range(ATTEMPTS):
        out = decimate(mesh, cell)
        box = max(
            float(np.max(np.abs(out.vertices.min(axis=0) - lo))),
            float(np.max(np.abs(out.vertices.max(axis=0) - hi))),
        )
        if box <= tolerance and float(surface_deviation(points, out, tolerance).max()) <= tolerance:
            return out
        cell /= 2.0
    return mesh


def point_triangles_distance(p: np.ndarray, T: np.ndarray) -> np.ndarray:
    """Distance [m] of the point ``p`` (3,) to each triangle of ``T`` (K, 3, 3), (K,)."""
    a, b, c = T[:, 0], T[:, 1], T[:, 2]
    ab, ac, ap = b - a, c - a, p - a
    n = np.cross(ab, ac)
    area2 = np.einsum("ij,ij->i", n, n)
    ok = area2 > 0
    safe = np.where(ok, area2, 1.0)
    # barycentric coordinates of p's projection on each triangle's plane
    v = np.einsum("ij,ij->i", np.cross(ap, ac), n) / safe
    w = np.einsum("ij,ij->i", np.cross(ab, ap), n) / safe
    inside = ok & (v >= 0) & (w >= 0) & (v + w <= 1)
    plane = np.abs(np.einsum("ij,ij->i", ap, n)) / np.sqrt(safe)
    edges = np.min(
        [_segment_distance(p, a, b), _segment_distance(p, b, c), _segment_distance(p, a, c)], axis=0
    )
    return np.where(inside, plane, edges)


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance of ``p`` (3,) to each segment ``a[k]``–``b[k]`` (K, 3)."""
    d = b - a
    dd = np.einsum("ij,ij->i", d, d)
    t = np.clip(np.einsum("ij,ij->i", p - a, d) / np.where(dd > 0, dd, 1.0), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[:, None] * d), axis=1)


def sample_surface(mesh: DisplayMesh, n: int, seed: int = 0) -> np.ndarray:
    """``n`` points [m] drawn uniformly (by area) on the surface of ``mesh``, (n, 3)."""
    V = np.asarray(mesh.vertices, dtype=float)
    T = V[np.asarray(mesh.faces)]
    area = 0.5 * np.linalg.norm(np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0]), axis=1)
    rng = np.random.default_rng(seed)
    k = rng.choice(len(T), size=n, p=area / area.sum())
    r1, r2 = rng.random(n), rng.random(n)
    s = np.sqrt(r1)
    u, v = 1 - s, s * (1 - r2)
    w = s * r2
    return u[:, None] * T[k, 0] + v[:, None] * T[k, 1] + w[:, None] * T[k, 2]


def surface_deviation(points: np.ndarray, mesh: DisplayMesh, radius: float) -> np.ndarray:
    """Distance [m] of each of ``points`` to the surface of ``mesh``.

    Only triangles with a vertex within ``radius`` [m] (plus their size) of a point are
    searched, so ``radius`` must exceed the largest distance expected; a point with no
    triangle near it gets ``inf``.
    """
    V = np.asarray(mesh.vertices, dtype=float)
    F = np.asarray(mesh.faces)
    T = V[F]
    centre = T.mean(axis=1)
    reach = np.max(np.linalg.norm(T - centre[:, None, :], axis=2), axis=1) + radius
    out = np.full(len(points), np.inf)
    for i, p in enumerate(np.asarray(points, dtype=float)):
        near = np.linalg.norm(centre - p, axis=1) <= reach
        if near.any():
            out[i] = float(point_triangles_distance(p, T[near]).min())
    return out
