"""A meshcat window that keeps the scene in memory and writes it as one HTML page.

:class:`SceneRecorder` stands where a server connection would: a ``meshcat.Visualizer``
built on it records every command into a scene tree (the same replace/append/delete rules
the meshcat server applies), so the scene can be inspected without a browser and exported
with ``Visualizer.static_html()`` as a self-contained page: meshcat's bundled viewer
(three.js included) and the commands, no server and no network needed to open it.

A mesh drawn more than once (the two hands of a human, the two fingers of a gripper) is
stored in the page once: the later ``set_object`` commands carry an empty geometry, and
the page's script gives those objects the geometry of the first one.
"""

from __future__ import annotations

import base64
import copy
import hashlib
import html
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import umsgpack
from meshcat.servers import zmqserver


@dataclass
class SceneNode:
    """What one path of the scene holds (lowered meshcat commands, as dicts)."""

    object: dict[str, Any] | None = None
    transform: dict[str, Any] | None = None
    properties: list[dict[str, Any]] = field(default_factory=list)
    animation: dict[str, Any] | None = None
    children: dict[str, SceneNode] = field(default_factory=dict)


def _split(path: str) -> tuple[str, ...]:
    return tuple(p for p in path.split("/") if p)


class SceneRecorder:
    """An in-memory meshcat window (``meshcat.Visualizer(window=SceneRecorder())``).

    Attributes:
        root: The scene tree.
        commands: Every lowered command received, in order.
        web_url: Always ``None``: nothing is served.
    """

    web_url = None

    def __init__(self) -> None:
        self.root = SceneNode()
        self.commands: list[dict[str, Any]] = []
        #: Where the page's orbit controls aim, in world coordinates (z up) [m].
        self.camera_target: Any = None

    def node(self, path: str, create: bool = False) -> SceneNode | None:
        """The node at ``path`` (``"/meshcat/robot"``), or ``None`` when absent."""
        node = self.root
        for name in _split(path):
            if name not in node.children:
                if not create:
                    return None
                node.children[name] = SceneNode()
            node = node.children[name]
        return node

    def paths(self) -> list[str]:
        """Every path holding an object, in scene order."""
        return [p for p, n in self.walk() if n.object is not None]

    def walk(self) -> list[tuple[str, SceneNode]]:
        """``(path, node)`` pairs, parents before children, in insertion order."""
        out: list[tuple[str, SceneNode]] = []

        def visit(prefix: str, node: SceneNode) -> None:
            out.append((prefix or "/", node))
            for name, child in node.children.items():
                visit(f"{prefix}/{name}", child)

        visit("", self.root)
        return out

    def send(self, command: Any) -> None:
        """Apply one meshcat command (``SetObject``, ``SetTransform``, ...)."""
        data = command.lower()
        self.commands.append(data)
        kind, path = data["type"], data.get("path", "")
        if kind == "delete":
            parts = _split(path)
            if not parts:
                self.root = SceneNode()
                return
            parent = self.node("/".join(parts[:-1]))
            if parent is not None:
                parent.children.pop(parts[-1], None)
            return
        node = self.node(path, create=True)
        assert node is not None
        if kind == "set_object":
            node.object, node.properties = data, []
        elif kind == "set_transform":
            node.transform = data
        elif kind == "set_property":
            node.properties.append(data)
        elif kind == "set_animation":
            node.animation = data
        else:
            raise ValueError(f"unsupported meshcat command {kind!r}")

    def scene_commands(self) -> list[dict[str, Any]]:
        """The commands that rebuild the current scene, in order."""
        out: list[dict[str, Any]] = []
        for _, node in self.walk():
            if node.object is not None:
                out.append(node.object)
            out.extend(node.properties)
            if node.transform is not None:
                out.append(node.transform)
            if node.animation is not None:
                out.append(node.animation)
        return out

    def page_commands(self) -> tuple[list[dict[str, Any]], list[tuple[str, str]]]:
        """The scene's commands with each mesh stored once.

        Returns:
            The commands (a repeated geometry emptied), and ``(path, source)`` pairs: the
            object at ``path`` takes the geometry of the object at ``source``.
        """
        seen: dict[str, str] = {}
        shared: list[tuple[str, str]] = []
        out = []
        for command in self.scene_commands():
            digest = _geometry_digest(command)
            if digest is None:
                out.append(command)
            elif digest in seen:
                command = copy.deepcopy(command)
                command["object"]["geometries"][0]["data"] = {"attributes": {}}
                shared.append((command["path"], seen[digest]))
                out.append(command)
            else:
                seen[digest] = command["path"]
                out.append(command)
        return out, shared

    def get_scene(self, title: str = "pinfollow") -> str:
        """The scene as one self-contained HTML page (what ``static_html()`` returns)."""
        viewer_js = (Path(zmqserver.VIEWER_ROOT) / "main.min.js").read_text(encoding="utf-8")
        viewer_js = viewer_js.replace("</script", "<\\/script")
        commands, shared = self.page_commands()
        blobs = [base64.b64encode(umsgpack.packb(c)).decode("ascii") for c in commands]
        aim = ""
        if self.camera_target is not None:
            x, y, z = (float(v) for v in self.camera_target)
            # three.js axes are (x, z, -y) of the world.
            aim = f"viewer.controls.target.set({x!r}, {z!r}, {-y!r}); viewer.controls.update();"
        return _PAGE.format(
            title=html.escape(title),
            viewer_js=viewer_js,
            commands=json.dumps(blobs),
            shared=json.dumps(shared),
            aim=aim,
        )

    def wait(self) -> None:
        """Nothing to wait for: there is no browser connection."""

    def close(self) -> None:
        """Nothing to close."""


def _geometry_digest(command: dict[str, Any]) -> str | None:
    """A digest of the buffer geometry a ``set_object`` command carries, else ``None``."""
    if command.get("type") != "set_object":
        return None
    geometries = command.get("object", {}).get("geometries", [])
    if len(geometries) != 1 or geometries[0].get("type") != "BufferGeometry":
        return None
    data = geometries[0]["data"]
    h = hashlib.sha1()
    for key, attr in sorted(data.get("attributes", {}).items()):
        h.update(key.encode())
        h.update(_ext_bytes(attr["array"]))
    if "index" in data:
        h.update(b"index")
        h.update(_ext_bytes(data["index"]["array"]))
    return h.hexdigest()


def _ext_bytes(array: Any) -> bytes:
    if isinstance(array, umsgpack.Ext):
        return bytes([array.type]) + array.data
    return json.dumps(array).encode()


_PAGE = """<!DOCTYPE html>
<html>
<head>
<meta charset="utf-8">
<title>{title}</title>
<style>
  body {{ margin: 0; }}
  #viewer {{ width: 100vw; height: 100vh; overflow: hidden; }}
</style>
</head>
<body>
<div id="viewer"></div>
<script>
{viewer_js}
</script>
<script>
(function () {{
  var viewer = new MeshCat.Viewer(document.getElementById("viewer"));
  var commands = {commands};
  commands.forEach(function (b64) {{
    var raw = atob(b64);
    var bytes = new Uint8Array(raw.length);
    for (var i = 0; i < raw.length; i++) bytes[i] = raw.charCodeAt(i);
    viewer.handle_command_bytearray(bytes);
  }});
  // a mesh drawn more than once is stored once: the copies take its geometry
  var split = function (p) {{ return p.split("/").filter(function (x) {{ return x.length; }}); }};
  {shared}.forEach(function (pair) {{
    var copy = viewer.scene_tree.find(split(pair[0]).concat(["<object>"])).object;
    var source = viewer.scene_tree.find(split(pair[1]).concat(["<object>"])).object;
    copy.geometry.dispose();
    copy.geometry = source.geometry;
  }});
  {aim}
  viewer.set_dirty();
  window.viewer = viewer;
  // when the scene was built [ms after the page started loading] (scripts/bench_pages.py)
  document.body.setAttribute("data-scene-ms", performance.now().toFixed(1));
}})();
</script>
</body>
</html>
"""
