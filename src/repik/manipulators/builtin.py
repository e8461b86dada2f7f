"""Built-in 7-joint arms from published DH parameters, so that examples need no files.

``MODELS`` maps the names that experiment files and the CLI accept to the builders;
each builder takes ``task=`` (``"pose"`` by default, see
:mod:`repik.manipulators.tasks`) and returns a :class:`SerialChain` with joint position and speed
limits.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from repik.manipulators.dh import dh_chain, dh_transform
from repik.manipulators.spatial import SerialChain

Task = str | Sequence[str]

HALF_PI = np.pi / 2

# Franka's modified-DH table, rows (a, alpha, d, theta), and the flange row.
PANDA_TABLE = (
    (0.0, 0.0, 0.333, 0.0),
    (0.0, -HALF_PI, 0.0, 0.0),
    (0.0, HALF_PI, 0.316, 0.0),
    (0.0825, HALF_PI, 0.0, 0.0),
    (-0.0825, -HALF_PI, 0.384, 0.0),
    (0.0, HALF_PI, 0.0, 0.0),
    (0.088, HALF_PI, 0.0, 0.0),
)
PANDA_FLANGE = (0.0, 0.0, 0.107, 0.0)
PANDA_LIMITS = (
    (-2.8973, 2.8973),
    (-1.7628, 1.7628),
    (-2.8973, 2.8973),
    (-3.0718, -0.0698),
    (-2.8973, 2.8973),
    (-0.0175, 3.7525),
    (-2.8973, 2.8973),
)
# Franka's joint speed limits q̇_max, rad/s.
PANDA_VELOCITY_LIMITS = (2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61)

# LBR iiwa 14 R820, standard DH, rows (a, alpha, d, theta); the last row ends at the flange.
IIWA14_TABLE = (
    (0.0, -HALF_PI, 0.36, 0.0),
    (0.0, HALF_PI, 0.0, 0.0),
    (0.0, HALF_PI, 0.42, 0.0),
    (0.0, -HALF_PI, 0.0, 0.0),
    (0.0, -HALF_PI, 0.4, 0.0),
    (0.0, HALF_PI, 0.0, 0.0),
    (0.0, 0.0, 0.126, 0.0),
)
IIWA14_LIMITS_DEG = (170.0, 120.0, 170.0, 120.0, 170.0, 120.0, 175.0)
IIWA14_VELOCITY_LIMITS_DEG = (85.0, 85.0, 100.0, 75.0, 130.0, 135.0, 135.0)  # deg/s


def panda(task: Task = "pose") -> SerialChain:
    """Franka Emika Panda, base ``panda_link0``, tip the flange (``panda_link8``), no hand.

    Source: Franka Control Interface documentation, "Robot and interface
    specifications" (frankaemika.github.io/docs/control_parameters.html): the
    modified (Craig) DH parameters ``a, d, α`` of joints 1–7 and the flange
    (``d = 0.107`` m), the joint position limits in rad and the joint speed limits
    ``q̇_max = 2.175`` rad/s (joints 1–4) and ``2.61`` rad/s (joints 5–7). The same numbers appear
    in ``franka_description``'s URDF; the tests check that the chain agrees with the
    ``panda.urdf`` of example-robot-data through Pinocchio.
    """
    return dh_chain(
        PANDA_TABLE,
        convention="modified",
        tip=dh_transform(*PANDA_FLANGE, convention="modified"),
        limits=PANDA_LIMITS,
        velocity_limits=PANDA_VELOCITY_LIMITS,
        task=task,
        name="panda",
    )


def iiwa14(task: Task = "pose") -> SerialChain:
    """KUKA LBR iiwa 14 R820, base the mounting face, tip the media flange (no tool).

    Sources: KUKA's LBR iiwa specification (Spez LBR iiwa, the R820 variant): link
    offsets base–shoulder 0.36 m, shoulder–elbow 0.42 m, elbow–wrist 0.40 m,
    wrist–flange 0.126 m, and axis ranges A1–A7 ±170°, ±120°, ±170°, ±120°, ±170°,
    ±120°, ±175°, and maximum axis speeds 85, 85, 100, 75, 130, 135, 135 °/s. The standard DH
    table with ``a = 0`` and twists
    ``α = −π/2, π/2, π/2, −π/2, −π/2, π/2, 0`` is the one used in the literature on this
    arm (e.g. Faria et al., *Mechanism and Machine Theory* 121, 2018). At ``q = 0`` the
    arm stands straight up with the flange at ``z = 1.306`` m. The positive joint
    directions are those of this table.
    """
    limits = np.deg2rad([(-d, d) for d in IIWA14_LIMITS_DEG])
    speeds = np.deg2rad(IIWA14_VELOCITY_LIMITS_DEG)
    return dh_chain(
        IIWA14_TABLE,
        convention="standard",
        limits=limits,
        velocity_limits=speeds,
        task=task,
        name="iiwa14",
    )


MODELS: dict[str, Callable[..., SerialChain]] = {"panda": panda, "iiwa14": iiwa14}
