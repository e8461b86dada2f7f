"""Hypothesis strategies shared by the property suites: random planar arms and configurations."""

from __future__ import annotations

import numpy as np
from hypothesis import strategies as st

from repik.manipulators import PlanarChain


@st.composite
def planar_arms(draw: st.DrawFn, min_joints: int = 3, max_joints: int = 5) -> PlanarChain:
    """A random planar chain with at least one revolute joint, position or pose task."""
    task = draw(st.sampled_from(["position", "pose"]))
    low = max(min_joints, 4 if task == "pose" else 3)
    n = draw(st.integers(low, max(low, max_joints)))
    joints = draw(st.text(alphabet="RP", min_size=n, max_size=n).filter(lambda s: "R" in s))
    lengths = draw(st.lists(st.floats(0.2, 1.5), min_size=n, max_size=n))
    offsets = draw(st.lists(st.floats(-np.pi, np.pi), min_size=n, max_size=n))
    return PlanarChain(joints, lengths, offsets, task)


def configurations(n: int, size: int | tuple[int, ...] = ()) -> st.SearchStrategy[np.ndarray]:
    """Random configurations ``(*size, n)`` with entries in [−π, π]."""
    shape = (size,) if isinstance(size, int) else size
    count = int(np.prod(shape)) * n if shape else n
    return st.lists(st.floats(-np.pi, np.pi), min_size=count, max_size=count).map(
        lambda v: np.array(v).reshape(*shape, n)
    )
