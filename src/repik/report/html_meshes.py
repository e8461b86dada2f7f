"""The URDF meshes of the run report's arm: loaded once, posed per frame in the page.

:func:`link_meshes` loads, for each of a chain's
:attr:`~repik.manipulators.spatial.SerialChain.links`, its visual meshes with trimesh,
else its collision meshes, each kind taken only where its meshes load and have at most
:data:`MAX_FACES` faces together (so the page stays small: no decimation, which in
trimesh needs a package repik does not depend on); where both kinds load but are
larger, the convex hull of the smaller, if that is within the budget. A link with no
mesh that loads is left out, and the arm's link sketch is drawn in every case. A file
larger than :data:`MAX_FILE_BYTES` is not read. Each mesh is put in its link frame (the
geometry's ``origin`` and ``scale`` applied).

:func:`mesh_traces` gives one ``Mesh3d`` trace per loaded link, drawn at frame 0, whose
``meta`` carries the mesh's vertices in the link frame (once) and the link's pose at
every frame as the 12 numbers of the top three rows of the 4×4 pose, row-major;
:data:`POSE_SCRIPT` sets each trace's vertices to ``pose · vertex`` whenever the
animation shows a frame (play or slider), with ``Plotly.restyle``.
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from repik._validation import FloatArray

if TYPE_CHECKING:
    from repik.manipulators.links import MeshFile

MAX_FACES = 3000  # per link, its meshes of one kind together
MAX_FILE_BYTES = 32 * 2**20
MESH_COLOUR = "#bbbbbb"
MESH_OPACITY = 0.45  # the link sketch stays visible through the meshes


@dataclass(frozen=True)
class LinkMesh:
    """The mesh of ``arm.links[index]`` (named ``link``) in its link frame: ``vertices``
    ``(V, 3)`` (m), ``faces`` ``(F, 3)`` (vertex indices); ``kind`` says which meshes
    loaded (``"visual"`` or ``"collision"``) and ``hull`` whether it is the convex hull
    of meshes over :data:`MAX_FACES` faces."""

    link: str
    index: int
    vertices: FloatArray
    faces: NDArray[np.int64]
    kind: str
    hull: bool


def link_meshes(arm: Any) -> tuple[LinkMesh, ...]:
    """The meshes that load for ``arm.links`` (none for an arm without links)."""
    found = []
    for index, link in enumerate(getattr(arm, "links", ())):
        large: list[LinkMesh] = []
        for kind, files in (("visual", link.visual), ("collision", link.collision)):
            parts = [m for m in (_load(f) for f in files) if m is not None]
            if parts:
                mesh = _merged(link.link, index, kind, parts)
                if len(mesh.faces) <= MAX_FACES:
                    found.append(mesh)
                    break
                large.append(mesh)
        else:
            hull = _hull(min(large, key=lambda m: len(m.faces))) if large else None
            if hull is not None:
                found.append(hull)
    return tuple(found)


def _load(file: MeshFile) -> tuple[FloatArray, NDArray[np.int64]] | None:
    """The mesh's vertices in the link frame and its faces, or ``None`` where the file
    is missing, too large, or trimesh cannot read it as a triangle mesh."""
    if file.path is None:
        return None
    try:
        if os.path.getsize(file.path) > MAX_FILE_BYTES:
            return None
    except OSError:  # gone since the URDF was read
        return None
    import trimesh

    log = logging.getLogger("trimesh")
    was, log.disabled = log.disabled, True
    try:
        mesh: Any = trimesh.load(file.path, force="mesh")
        vertices = np.asarray(mesh.vertices, dtype=np.float64)
        faces = np.asarray(mesh.faces, dtype=np.int64)
    except Exception:  # any unreadable file is a mesh left out
        return None
    finally:
        log.disabled = was
    if vertices.ndim != 2 or vertices.shape[1:] != (3,) or faces.size == 0:
        return None
    if not np.all(np.isfinite(vertices)):
        return None
    scaled = vertices * file.scale
    placed = scaled @ file.origin[:3, :3].T + file.origin[:3, 3]
    return placed, faces.reshape(-1, 3)


def _merged(
    link: str, index: int, kind: str, parts: list[tuple[FloatArray, NDArray[np.int64]]]
) -> LinkMesh:
    offsets = np.cumsum([0] + [len(v) for v, _ in parts])
    vertices = np.concatenate([v for v, _ in parts])
    faces = np.concatenate([f + o for (_, f), o in zip(parts, offsets, strict=False)])
    return LinkMesh(link, index, vertices, faces, kind, hull=False)


def _hull(mesh: LinkMesh) -> LinkMesh | None:
    """The convex hull of ``mesh``, where within :data:`MAX_FACES` faces."""
    import trimesh

    convex = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False).convex_hull
    faces = np.asarray(convex.faces, dtype=np.int64)
    if len(faces) > MAX_FACES:
        return None
    vertices = np.asarray(convex.vertices, dtype=np.float64)
    return LinkMesh(mesh.link, mesh.index, vertices, faces, mesh.kind, hull=True)


def mesh_traces(meshes: tuple[LinkMesh, ...], poses: FloatArray, name: str) -> list[Any]:
    """One ``Mesh3d`` per mesh, drawn at frame 0; ``poses`` ``(K, L, 4, 4)`` are the
    links' world poses at the ``K`` frames (``link_poses`` of the frames' ``q``)."""
    import plotly.graph_objects as go

    traces = []
    for i, mesh in enumerate(meshes):
        pose = poses[:, mesh.index]  # (K, 4, 4)
        at = mesh.vertices @ pose[0, :3, :3].T + pose[0, :3, 3]
        traces.append(
            go.Mesh3d(
                x=at[:, 0].tolist(),
                y=at[:, 1].tolist(),
                z=at[:, 2].tolist(),
                i=mesh.faces[:, 0].tolist(),
                j=mesh.faces[:, 1].tolist(),
                k=mesh.faces[:, 2].tolist(),
                name=f"{name}: meshes",
                legendgroup=f"{name} meshes",
                showlegend=i == 0,
                color=MESH_COLOUR,
                opacity=MESH_OPACITY,
                flatshading=True,
                hoverinfo="skip",
                meta={
                    "link": mesh.link,
                    "vertices": mesh.vertices.tolist(),
                    "poses": pose[:, :3, :].reshape(len(pose), 12).tolist(),
                },
            )
        )
    return traces


def posed_points(meshes: tuple[LinkMesh, ...], poses: FloatArray) -> FloatArray:
    """Every mesh vertex at every frame, ``(P, 3)``: for the scene's bounds."""
    if not meshes:
        return np.zeros((0, 3))
    return np.concatenate(
        [
            (mesh.vertices @ np.swapaxes(poses[:, mesh.index, :3, :3], -1, -2)
             + poses[:, mesh.index, None, :3, 3]).reshape(-1, 3)
            for mesh in meshes
        ]
    )  # fmt: skip


# Each frame the animation shows (play, or the slider's steps, which animate to a frame)
# fires plotly_animatingframe with the frame's name, str(k): the meshes are posed there.
POSE_SCRIPT = """
(function () {
  const gd = document.getElementById('plot-arm');
  if (!gd) return;
  function pose(k) {
    const x = [], y = [], z = [], which = [];
    gd.data.forEach(function (trace, index) {
      const meta = trace.meta;
      if (!meta || !meta.poses || !meta.poses[k]) return;
      const P = meta.poses[k], V = meta.vertices;
      const tx = new Array(V.length), ty = new Array(V.length), tz = new Array(V.length);
      for (let v = 0; v < V.length; v++) {
        const a = V[v][0], b = V[v][1], c = V[v][2];
        tx[v] = P[0] * a + P[1] * b + P[2] * c + P[3];
        ty[v] = P[4] * a + P[5] * b + P[6] * c + P[7];
        tz[v] = P[8] * a + P[9] * b + P[10] * c + P[11];
      }
      x.push(tx); y.push(ty); z.push(tz); which.push(index);
    });
    if (which.length) Plotly.restyle(gd, {x: x, y: y, z: z}, which);
  }
  gd.on('plotly_animatingframe', function (event) {
    const k = Number(event.name);
    if (Number.isInteger(k)) pose(k);
  });
})();
"""
