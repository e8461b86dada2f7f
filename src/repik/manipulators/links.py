"""The links a chain carries for drawing: where each URDF link with a mesh rides.

A :class:`LinkFrame` names a link, the chain frame it rides on (an index into
:meth:`SerialChain.frames <repik.manipulators.spatial.SerialChain.frames>`: 0 is the
base, ``i`` the frame after moving joint ``i``) and its fixed offset in that frame, so
the link's world pose is ``frames(q)[..., frame] @ offset``. Its meshes are
:class:`MeshFile` entries: a file (resolved where it could be, else ``None``), the
geometry's origin in the link frame and its scale. Nothing here opens a file.
"""

from __future__ import annotations

from dataclasses import dataclass

from repik._validation import FloatArray


@dataclass(frozen=True)
class MeshFile:
    """One ``<mesh>`` of a link: ``path`` (``None`` where it names no file that
    exists), ``origin`` (4×4, the geometry in the link frame) and ``scale`` (3,)."""

    filename: str
    path: str | None
    origin: FloatArray
    scale: FloatArray


@dataclass(frozen=True)
class LinkFrame:
    """A link on (or rigidly fixed to) the chain, with its ``visual`` and ``collision``
    meshes; its world pose is ``frames(q)[..., frame] @ offset``."""

    link: str
    frame: int
    offset: FloatArray
    visual: tuple[MeshFile, ...]
    collision: tuple[MeshFile, ...]
