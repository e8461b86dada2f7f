"""Serial chains from URDF robot descriptions: :func:`load_urdf`.

The file is parsed by yourdfpy (a maintained URDF parser) after it has passed a
hardening step: at most :data:`MAX_BYTES` bytes, well-formed XML, and no document type
declaration at all (so no entity, no billion laughs, no external DTD or entity) as
checked by defusedxml with ``forbid_dtd``; a document that passes has nothing for any
XML parser to expand or fetch. yourdfpy is asked for no scene graph and no meshes, and
its file-name handler is the null one, so no file the URDF names is ever opened.

The chain is the unique path of joints from the ``base`` link (by default the root,
the one link that is no joint's child) down to the ``tip`` link; links and joints off
that path are ignored. Along the path

- ``revolute`` and ``continuous`` joints become ``R`` joints and ``prismatic`` joints
  ``P`` joints, with the URDF's ``<origin>``, ``<axis>`` and ``<limit>`` (continuous
  joints have limits ``±inf``; a missing ``lower``/``upper`` attribute is 0, as in the
  URDF specification; the ``velocity`` attribute, where positive, is the joint's speed
  limit, else it has none);
- ``fixed`` joints are folded into the origin of the next moving joint, or into the
  chain's tip transform after the last one;
- a joint named in ``lock`` is treated as fixed at its locked value: its motion
  ``origin · motion(axis, value)`` is folded in like a fixed joint, so every lock on
  the path lowers ``n`` by one;
- a moving joint with ``<mimic joint="i" multiplier="a" offset="b"/>`` (defaults 1, 0)
  follows ``q = a·q_i + b`` (:mod:`repik.manipulators.coupling`): the chain's
  coordinates are its other moving joints, and the leader ``i``'s limits are
  intersected with the mimic's, mapped through the coupling. The leader must be a
  moving joint on the path that mimics nothing: a leader off the path (the chain cannot
  drive the joint; ``lock`` the mimic to hold it), missing, fixed or itself a mimic is
  an error, and so is a lock on a mimic whose leader is on the path (lock the leader:
  the mimic is then held at ``a·value + b``, which must lie within its limits);
- ``floating`` and ``planar`` joints are errors; a ``fixed`` joint that carries a stray
  ``<mimic>`` is read as fixed, with a :class:`RobotDescriptionWarning`, and mimic
  joints off the path are ignored.

``lock`` may also name moving joints off the path (e.g. the Panda's fingers, which are
not between ``panda_link0`` and ``panda_link8``): they have no effect on the chain, but
the name must exist and the value must lie within the joint's limits, so one lock table
serves every choice of tip and a misspelt name is never silently ignored.

The chain's world frame is the ``base`` link's frame.

Links, for drawing. The chain's :attr:`~repik.manipulators.spatial.SerialChain.links`
are the links on the path (the base and every path joint's child) and the links fixed to
them by ``fixed`` or locked joints off the path (the Panda's hand, its locked fingers),
each with the chain frame it rides on and its offset there
(:class:`~repik.manipulators.links.LinkFrame`), and its ``<visual>`` and ``<collision>``
meshes. A mesh's ``package://PKG/REST`` is the file ``REST`` under the nearest folder
named ``PKG`` above the URDF file (or under ``PKG`` in one of those folders); other names
are relative to the URDF's folder (``file://`` stripped); for URDF text, only absolute
names. The file is not opened here; ``path`` is ``None`` where it does not exist.
"""

from __future__ import annotations

import collections
import io
import logging
import os
import pathlib
import warnings
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import numpy as np

from repik._validation import FloatArray
from repik.errors import InputError
from repik.files import FileReadError, read_input
from repik.limits import MAX_JOINTS
from repik.manipulators.base import JointKind
from repik.manipulators.coupling import Coupling, Mimic
from repik.manipulators.joints import JointSpec
from repik.manipulators.links import LinkFrame, MeshFile
from repik.manipulators.spatial import SerialChain

__all__ = ["MAX_BYTES", "RobotDescriptionError", "load_urdf"]

MAX_BYTES = 8 * 2**20  # far above any arm's URDF (the Panda's is 13 kB)
MOVING: dict[str, JointKind] = {"revolute": "R", "continuous": "R", "prismatic": "P"}
SUPPORTED = ("revolute", "continuous", "prismatic", "fixed")
SHOWN = 8  # names listed in an error message


class RobotDescriptionError(InputError):
    """A robot description is unreadable, unsafe, malformed or not a usable chain.

    ``argument`` names the argument of :func:`load_urdf` to fix: ``"source"`` (the file
    itself), ``"base"``, ``"tip"`` or ``"lock"``.
    """

    def __init__(self, message: str, argument: str = "source") -> None:
        self.argument = argument
        super().__init__(message)


class RobotDescriptionWarning(UserWarning):
    """A robot description has something repik reads in a documented way, such as a
    stray ``<mimic>`` on a fixed joint."""


@dataclass(frozen=True)
class _Joint:
    """The parts of a URDF joint that the chain needs."""

    name: str
    type: str
    parent: str
    child: str
    origin: FloatArray  # (4, 4)
    axis: FloatArray  # (3,)
    lower: float
    upper: float
    velocity: float
    mimic: str | None
    multiplier: float = 1.0
    offset: float = 0.0


def load_urdf(
    source: str | bytes | os.PathLike[str],
    *,
    base: str | None = None,
    tip: str,
    lock: Mapping[str, float] | None = None,
    task: str | Sequence[str] = "pose",
    name: str | None = None,
) -> SerialChain:
    """The :class:`SerialChain` from link ``base`` (default: the root link, the one link
    that is no joint's child) to link ``tip`` of a URDF.

    ``source`` is a path (``str`` or path-like) or the URDF text itself (``bytes``, or a
    ``str`` whose first non-blank character is ``<``). ``lock`` maps joint names to the
    values (rad or m) they are held at; ``task`` is passed to :class:`SerialChain`;
    ``name`` defaults to the ``<robot name>``. See the module docstring for the rules.
    Raises :class:`RobotDescriptionError` with one line for every bad description.
    """
    data, label = _read(source)
    robot, joints = _parse(data, label)
    links = _link_names(robot)
    base = _root(joints, links, label) if base is None else base
    path = _chain(joints, links, base, tip, label)
    if len(path) > MAX_JOINTS:
        raise RobotDescriptionError(
            f"{label}: the chain from {base!r} to {tip!r} has {len(path)} joints; at most "
            f"{MAX_JOINTS} are supported"
        )
    by_name = {j.name: j for j in joints}
    locks = _check_locks(lock or {}, by_name, label)
    mimics = _mimics(path, by_name, locks, label)
    locks |= _held(path, locks, label)
    specs, tip_transform = _fold(path, locks, label)
    with _context(label):
        Coupling.build(specs, mimics)  # the file's limits: its error, not the task's
    carried = _links(robot, joints, path, locks, base, label)
    return SerialChain(
        specs, tip=tip_transform, task=task, name=name or robot.name, mimics=mimics, links=carried
    )


# --- reading and parsing -------------------------------------------------------------------------


def _read(source: str | bytes | os.PathLike[str]) -> tuple[bytes, str]:
    """The document's bytes, and a label for messages (the path or ``<urdf text>``)."""
    if isinstance(source, bytes):
        data, label = source, "<urdf text>"
    elif isinstance(source, str) and source.lstrip().startswith("<"):
        data, label = source.encode("utf-8"), "<urdf text>"
    elif isinstance(source, str | os.PathLike):
        label = os.fspath(source)
        try:
            data = read_input(label, "URDF")
        except FileReadError as exc:
            reason = exc.reason.removeprefix("cannot read the file: ")
            raise RobotDescriptionError(f"{label}: cannot read the URDF file: {reason}") from None
    else:
        raise RobotDescriptionError(
            f"source must be a path or URDF text, got {type(source).__name__}"
        )
    if len(data) > MAX_BYTES:
        raise RobotDescriptionError(f"{label}: larger than {MAX_BYTES} bytes; refused")
    return data, label


def _check_xml(data: bytes, label: str) -> None:
    """Well-formed XML without DTD, entities or external references, rooted at ``<robot>``."""
    import defusedxml
    import defusedxml.ElementTree as SafeET

    try:
        root = SafeET.fromstring(data, forbid_dtd=True, forbid_entities=True, forbid_external=True)
    except defusedxml.DefusedXmlException as exc:
        raise RobotDescriptionError(
            f"{label}: refused: the document declares a DTD, entities or external references "
            f"({type(exc).__name__}); URDF needs none"
        ) from None
    except SafeET.ParseError as exc:
        raise RobotDescriptionError(f"{label}: malformed XML: {exc}") from None
    if root.tag != "robot":
        raise RobotDescriptionError(
            f"{label}: not a URDF: the root element is <{root.tag}>, expected <robot>"
        )
    _check_structure(root, label)


def _check_structure(root: Any, label: str) -> None:
    """The attributes that yourdfpy reads without checking: names, types, parent, child."""
    if not root.get("name"):
        raise RobotDescriptionError(f"{label}: malformed URDF: <robot> has no name")
    for index, link in enumerate(root.findall("link"), 1):
        if not link.get("name"):
            raise RobotDescriptionError(f"{label}: malformed URDF: <link> {index} has no name")
    for index, joint in enumerate(root.findall("joint"), 1):
        name = joint.get("name")
        what = f"joint {name!r}" if name else f"<joint> {index}"
        missing = [] if name else ["a name"]
        missing += [] if joint.get("type") else ["a type"]
        missing += [
            f"<{tag} link=...>"
            for tag in ("parent", "child")
            if joint.find(tag) is None or not joint.find(tag).get("link")
        ]
        if missing:
            raise RobotDescriptionError(
                f"{label}: malformed URDF: {what} lacks {', '.join(missing)}"
            )


def _parse(data: bytes, label: str) -> tuple[Any, list[_Joint]]:
    """yourdfpy's robot model of the (checked) document, and its joints (yourdfpy's log
    lines are silenced: its problems come back as one error line, or not at all)."""
    _check_xml(data, label)
    import yourdfpy

    parser_log = logging.getLogger("yourdfpy")
    was_disabled, parser_log.disabled = parser_log.disabled, True  # its lines are not ours
    try:
        urdf = yourdfpy.URDF.load(
            io.BytesIO(data),
            build_scene_graph=False,
            build_collision_scene_graph=False,
            load_meshes=False,
            load_collision_meshes=False,
            filename_handler=yourdfpy.filename_handler_null,
        )
        robot, joints = urdf.robot, [_joint(j) for j in urdf.robot.joints]
    except (AttributeError, KeyError, TypeError, ValueError, IndexError) as exc:
        # what _check_structure leaves to the parser: numbers, e.g. xyz="0 0 one"
        raise RobotDescriptionError(f"{label}: malformed URDF: {exc}") from None
    finally:
        parser_log.disabled = was_disabled
    for what, names in (("links", _link_names(robot)), ("joints", [j.name for j in joints])):
        twice = sorted(n for n, k in collections.Counter(names).items() if k > 1)  # linear
        if twice:
            raise RobotDescriptionError(f"{label}: malformed URDF: two {what} named {twice[0]!r}")
    return robot, joints


def _joint(joint: Any) -> _Joint:
    limit = joint.limit
    lower = 0.0 if limit is None or limit.lower is None else float(limit.lower)
    upper = 0.0 if limit is None or limit.upper is None else float(limit.upper)
    if joint.type == "continuous":
        lower, upper = -np.inf, np.inf
    speed = None if limit is None else limit.velocity
    velocity = float(speed) if speed is not None and float(speed) > 0 else np.inf
    origin = np.eye(4) if joint.origin is None else np.asarray(joint.origin, dtype=np.float64)
    return _Joint(
        name=str(joint.name),
        type=str(joint.type),
        parent=str(joint.parent),
        child=str(joint.child),
        origin=origin,
        axis=np.asarray(joint.axis, dtype=np.float64),
        lower=lower,
        upper=upper,
        velocity=velocity,
        mimic=_leader(joint),
        multiplier=1.0 if joint.mimic is None else float(joint.mimic.multiplier),
        offset=0.0 if joint.mimic is None else float(joint.mimic.offset),
    )


def _leader(joint: Any) -> str | None:
    if joint.mimic is None:
        return None
    if not joint.mimic.joint:
        raise ValueError(f"joint {joint.name!r}: <mimic> has no joint attribute")
    return str(joint.mimic.joint)


def _link_names(robot: Any) -> tuple[str, ...]:
    return tuple(str(link.name) for link in robot.links)


# --- the chain -----------------------------------------------------------------------------------


def _root(joints: Sequence[_Joint], links: Sequence[str], label: str) -> str:
    """The one link that is no joint's child (the default base)."""
    children = {joint.child for joint in joints}
    roots = [link for link in links if link not in children]
    if len(roots) != 1:
        found = _listing(roots) if roots else "none (every link is a child: a loop)"
        raise RobotDescriptionError(
            f"{label}: no single root link to use as the base; roots: {found}; name the base",
            "base",
        )
    return roots[0]


def _chain(
    joints: Sequence[_Joint], links: Sequence[str], base: str, tip: str, label: str
) -> list[_Joint]:
    """The joints from ``base`` down to ``tip``, in that order."""
    for role, link in (("base", base), ("tip", tip)):
        if link not in links:
            raise RobotDescriptionError(
                f"{label}: no {role} link {link!r}; links: {_listing(links)}", role
            )
    if base == tip:
        raise RobotDescriptionError(f"{label}: base and tip are the same link {base!r}", "tip")
    parent_joint: dict[str, _Joint] = {}
    for joint in joints:
        if joint.child in parent_joint:
            other = parent_joint[joint.child].name
            raise RobotDescriptionError(
                f"{label}: link {joint.child!r} is the child of two joints "
                f"({other!r}, {joint.name!r}): not a tree"
            )
        parent_joint[joint.child] = joint
    path: list[_Joint] = []
    link = tip
    while link != base:
        above = parent_joint.get(link)
        if above is None or len(path) > len(joints):  # a root, or a loop
            raise RobotDescriptionError(
                f"{label}: tip {tip!r} is not below base {base!r}: not a chain from base to tip",
                "tip",
            )
        path.append(above)
        link = above.parent
    return path[::-1]


def _check_locks(
    lock: Mapping[str, float], joints: Mapping[str, _Joint], label: str
) -> dict[str, float]:
    if not isinstance(lock, Mapping):
        raise RobotDescriptionError(
            f"lock must be a mapping {{joint: value}}, got {type(lock).__name__}", "lock"
        )
    checked = {}
    for joint_name, value in lock.items():
        joint = joints.get(joint_name)
        if joint is None:
            raise RobotDescriptionError(
                f"{label}: lock: no joint {joint_name!r}; joints: {_listing(list(joints))}",
                "lock",
            )
        if joint.type not in MOVING:
            raise RobotDescriptionError(
                f"{label}: lock: joint {joint_name!r} is {joint.type}; only revolute, "
                "continuous and prismatic joints can be locked",
                "lock",
            )
        number = _lock_value(value, joint, label)
        checked[joint_name] = number
    return checked


def _lock_value(value: object, joint: _Joint, label: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.floating | np.integer):
        raise RobotDescriptionError(
            f"{label}: lock: the value for joint {joint.name!r} must be a number, got {value!r}",
            "lock",
        )
    number = float(value)
    if not (np.isfinite(number) and joint.lower <= number <= joint.upper):
        raise RobotDescriptionError(
            f"{label}: lock: value {number:g} for joint {joint.name!r} is outside its limits "
            f"[{joint.lower:g}, {joint.upper:g}]",
            "lock",
        )
    return number


def _mimics(
    path: Sequence[_Joint], joints: Mapping[str, _Joint], locks: Mapping[str, float], label: str
) -> list[Mimic]:
    """The couplings of the moving mimic joints on the path that are not held (by a lock
    on them or on their leader); the module docstring's rules."""
    on_path = {joint.name for joint in path}
    found = []
    for joint in path:
        if joint.mimic is None or joint.type not in MOVING:
            continue  # a stray <mimic> on a fixed joint: _fold warns
        leader = joints.get(joint.mimic)
        what = f"{label}: joint {joint.name!r} on the chain mimics {joint.mimic!r}"
        if leader is None:
            raise RobotDescriptionError(f"{what}, which is no joint of the file")
        if leader.type not in MOVING:
            raise RobotDescriptionError(f"{what}, a {leader.type} joint: a leader must move")
        if leader.mimic is not None:
            raise RobotDescriptionError(
                f"{what}, itself a mimic joint (of {leader.mimic!r}): a leader must be free"
            )
        if joint.name in locks and leader.name in on_path:
            raise RobotDescriptionError(
                f"{label}: lock: joint {joint.name!r} mimics {leader.name!r} on the chain; "
                f"lock {leader.name!r} instead",
                "lock",
            )
        if joint.name in locks or leader.name in locks:
            continue  # held: by its own lock (leader off the path) or its leader's
        if leader.name not in on_path:
            raise RobotDescriptionError(
                f"{what}, which is not on the chain from the base to the tip: the chain "
                f"cannot drive it; lock {joint.name!r} to hold it",
                "lock",
            )
        with _context(label):
            found.append(Mimic(joint.name, leader.name, joint.multiplier, joint.offset))
    return found


def _held(path: Sequence[_Joint], locks: Mapping[str, float], label: str) -> dict[str, float]:
    """The mimic joints on the path whose leader is locked, at ``a·value + b``."""
    held = {}
    for joint in path:
        if joint.type not in MOVING or joint.mimic is None or joint.name in locks:
            continue
        if joint.mimic not in locks:
            continue
        leader = locks[joint.mimic]
        value = joint.multiplier * leader + joint.offset
        if not joint.lower <= value <= joint.upper:
            raise RobotDescriptionError(
                f"{label}: lock: {joint.mimic!r} at {leader:g} holds its mimic joint "
                f"{joint.name!r} at {value:g}, outside its limits "
                f"[{joint.lower:g}, {joint.upper:g}]",
                "lock",
            )
        held[joint.name] = value
    return held


def _fold(
    path: Sequence[_Joint], locks: Mapping[str, float], label: str
) -> tuple[list[JointSpec], FloatArray]:
    """Moving joints with the fixed (and locked) transforms before them; the tip transform."""
    specs: list[JointSpec] = []
    pending = np.eye(4)
    for joint in path:
        if joint.type not in SUPPORTED:
            raise RobotDescriptionError(
                f"{label}: joint {joint.name!r} has unsupported joint type {joint.type!r}; "
                f"supported: {', '.join(SUPPORTED)}"
            )
        if joint.mimic is not None and joint.type == "fixed":
            # a stray <mimic> on a fixed joint (Talos's grippers) couples nothing
            warnings.warn(
                f"{label}: fixed joint {joint.name!r} carries a <mimic> of {joint.mimic!r}; "
                "read as fixed",
                RobotDescriptionWarning,
                stacklevel=3,
            )
        if joint.type == "fixed" or joint.name in locks:
            motion = _motion(joint, locks.get(joint.name, 0.0), label)
            pending = pending @ joint.origin @ motion
            continue
        with _context(label):
            specs.append(
                JointSpec(
                    joint.name,
                    MOVING[joint.type],
                    pending @ joint.origin,
                    joint.axis,
                    joint.lower,
                    joint.upper,
                    joint.velocity,
                )
            )
        pending = np.eye(4)
    return specs, pending


def _links(
    robot: Any,
    joints: Sequence[_Joint],
    path: Sequence[_Joint],
    locks: Mapping[str, float],
    base: str,
    label: str,
) -> list[LinkFrame]:
    """The links that ride on the chain (the module docstring), in the file's order."""
    placed: dict[str, tuple[int, FloatArray]] = {base: (0, np.eye(4))}
    frame, pending = 0, np.eye(4)
    for joint in path:  # the same folding as _fold
        if joint.type == "fixed" or joint.name in locks:
            pending = pending @ joint.origin @ _motion(joint, locks.get(joint.name, 0.0), label)
        else:
            frame, pending = frame + 1, np.eye(4)
        placed[joint.child] = (frame, pending)
    grown = True
    while grown:  # links rigidly fixed to placed ones, off the path
        grown = False
        for joint in joints:
            rigid = joint.type == "fixed" or joint.name in locks
            if rigid and joint.parent in placed and joint.child not in placed:
                at, offset = placed[joint.parent]
                motion = _motion(joint, locks.get(joint.name, 0.0), label)
                placed[joint.child] = (at, offset @ joint.origin @ motion)
                grown = True
    folder = None if label == "<urdf text>" else pathlib.Path(label).parent
    links = []
    for link in robot.links:
        if link.name not in placed:
            continue
        at, offset = placed[link.name]
        visual = _meshes(link.visuals, folder)
        collision = _meshes(link.collisions, folder)
        if visual or collision:
            links.append(LinkFrame(str(link.name), at, offset, visual, collision))
    return links


def _meshes(elements: Sequence[Any], folder: pathlib.Path | None) -> tuple[MeshFile, ...]:
    found = []
    for element in elements:
        mesh = None if element.geometry is None else element.geometry.mesh
        if mesh is None or not mesh.filename:
            continue
        try:  # a mesh is for drawing only: a malformed one is left out, never an error
            origin = np.eye(4) if element.origin is None else np.asarray(element.origin, float)
            scale = np.ones(3) if mesh.scale is None else np.asarray(mesh.scale, float)
            scale = np.array(np.broadcast_to(scale, 3))
        except (TypeError, ValueError):
            continue
        usable = origin.shape == (4, 4) and np.all(np.isfinite(origin))
        if not (usable and np.all(np.isfinite(scale)) and np.all(scale > 0)):
            continue
        name = str(mesh.filename)
        found.append(MeshFile(name, _mesh_path(name, folder), origin, scale))
    return tuple(found)


def _mesh_path(name: str, folder: pathlib.Path | None) -> str | None:
    """The existing file a mesh names (module docstring), else ``None``."""
    candidates: list[pathlib.Path] = []
    if name.startswith("package://"):
        package, _, rest = name.removeprefix("package://").partition("/")
        for above in () if folder is None else (folder.resolve(), *folder.resolve().parents):
            if above.name == package:
                candidates.append(above / rest)
            candidates.append(above / package / rest)
    else:
        plain = pathlib.Path(name.removeprefix("file://"))
        if plain.is_absolute():
            candidates.append(plain)
        elif folder is not None:
            candidates.append(folder / plain)
    return next((str(c) for c in candidates if c.is_file()), None)


def _motion(joint: _Joint, value: float, label: str) -> FloatArray:
    """The joint's own motion at ``value``: a rotation about, or a shift along, its axis."""
    T = np.eye(4)
    if joint.type == "fixed" or value == 0.0:
        return T
    norm = float(np.linalg.norm(joint.axis))
    if not norm > 0.0:
        raise RobotDescriptionError(f"{label}: joint {joint.name!r}: axis must be nonzero")
    u = joint.axis / norm
    if joint.type == "prismatic":
        T[:3, 3] = value * u
        return T
    K = np.array([[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]])
    T[:3, :3] = np.eye(3) + np.sin(value) * K + (1.0 - np.cos(value)) * (K @ K)
    return T


@contextmanager
def _context(label: str) -> Iterator[None]:
    """Re-raise an :class:`InputError` of :class:`JointSpec` with the source in front."""
    try:
        yield
    except RobotDescriptionError:
        raise
    except InputError as exc:
        raise RobotDescriptionError(f"{label}: {exc}") from exc


def _listing(names: Sequence[str]) -> str:
    shown = ", ".join(list(names)[:SHOWN])
    return shown + (f", … ({len(names)} in all)" if len(names) > SHOWN else "")
