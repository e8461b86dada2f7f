"""The run report's 3-D animation of the arm: every control overlaid in one scene.

:func:`arm_animation` draws, for each control, the arm as links between its
``skeleton(q)`` points (base, joint origins, tip; :meth:`PlanarChain.skeleton
<repik.manipulators.planar.PlanarChain.skeleton>` in the plane ``z = 0``,
:meth:`SerialChain.skeleton <repik.manipulators.spatial.SerialChain.skeleton>` in space),
the tool frame (the axes of ``pose(q)``, where the arm has one), and the tool path of
the current cycle traced up to the frame, over the desired path.

The frames lie evenly in time over the whole run, :data:`FRAMES_PER_CYCLE` per cycle
and at most :data:`MAX_FRAMES`; at each, every control is drawn at its recorded sample
nearest in time (no interpolation: the drawn points are ``skeleton`` of a recorded
``q``), and that ``q`` is each arm point's ``customdata``, so the page can be checked
against an independent forward kinematics. Frame ``k`` is named ``str(k)``; its title
carries the cycle counter. A slider seeks and play/pause buttons run the animation
(:data:`SCRIPT`, which the page must carry).

URDF meshes: where the first control's arm carries links whose meshes load
(:mod:`repik.report.html_meshes`), that arm is also drawn with them, one ``Mesh3d``
trace per link after every other trace, posed at each frame by :data:`SCRIPT` from the
links' poses ``link_poses(q)`` at that frame's ``q``; the link sketch stays.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from repik.report.html_meshes import POSE_SCRIPT, link_meshes, mesh_traces, posed_points
from repik.report.html_plots import PATH_COLOUR, line_styles, new_plot
from repik.simulation.simulate import SimulationResult

if TYPE_CHECKING:
    import plotly.graph_objects as go

FRAMES_PER_CYCLE = 36
TOOL_FRAME = 0.12  # length of the tool frame's axes, a fraction of the arm's reach
EYE = (1.2, 1.2, 0.95)  # the camera: a little nearer than Plotly's default, the box in view
THINNEST = 0.3  # the scene's thinnest axis spans at least this fraction of its widest
MAX_FRAMES = 240
FRAME_MS = 80
TRACES_PER_CONTROL = 3  # arm, tool frame, tool path


def has_skeleton(result: SimulationResult) -> bool:
    """Whether the simulated arm can draw itself (a ``skeleton`` method)."""
    return callable(getattr(result.inverse.manipulator, "skeleton", None))


def frame_times(controls: Mapping[str, SimulationResult]) -> NDArray[np.float64]:
    """The times (s) of the frames: evenly over the longest run, ``FRAMES_PER_CYCLE`` per
    cycle, at most ``MAX_FRAMES``."""
    end = max(float(sim.t[-1]) for sim in controls.values())
    cycles = max(max(int(sim.cycle_index[-1]) + 1, 1) for sim in controls.values())
    count = min(MAX_FRAMES, FRAMES_PER_CYCLE * cycles + 1)
    return np.linspace(0.0, end, count)


def frame_samples(sim: SimulationResult, times: NDArray[np.float64]) -> NDArray[np.intp]:
    """Each frame's recorded sample of ``sim``: the one nearest in time (the last one
    after a run that stopped early)."""
    right = np.clip(np.searchsorted(sim.t, times), 1, len(sim.t) - 1)
    left = right - 1
    nearer = np.abs(sim.t[left] - times) <= np.abs(sim.t[right] - times)
    return np.where(nearer, left, right).astype(np.intp)


def arm_animation(controls: Mapping[str, SimulationResult], title: str) -> go.Figure:
    """The animation of the module for ``controls`` (``{name: simulation}``, one arm)."""
    import plotly.graph_objects as go

    keys = list(controls)
    styles = line_styles(keys)
    times = frame_times(controls)
    picks = {key: frame_samples(sim, times) for key, sim in controls.items()}
    bones = {key: _skeleton(sim, picks[key]) for key, sim in controls.items()}
    reach = max(float(np.ptp(b.reshape(-1, 3), axis=0).max()) for b in bones.values())
    fig = new_plot(title, height=620)
    first = next(iter(controls.values()))
    path = first.path.position(np.linspace(0.0, first.path.length, 400))
    desired = np.zeros((len(path), 3))
    desired[:, : min(3, path.shape[1])] = path[:, :3]
    fig.add_trace(
        go.Scatter3d(
            x=desired[:, 0],
            y=desired[:, 1],
            z=desired[:, 2],
            mode="lines",
            name="desired path",
            line={"color": PATH_COLOUR, "width": 8},
            hoverinfo="skip",
        )
    )
    meshes = link_meshes(first.inverse.manipulator)
    poses = _link_poses(first, picks[keys[0]]) if meshes else np.zeros((0, 0, 4, 4))
    drawn = np.concatenate(
        [desired, *(b.reshape(-1, 3) for b in bones.values()), posed_points(meshes, poses)]
    )
    ranges, aspect = scene_box(drawn, TOOL_FRAME * reach)  # the tool frames fit in the pad
    for key in keys:
        for trace in _control_traces(key, controls[key], picks[key], bones[key], 0, styles, reach):
            fig.add_trace(trace)
    for trace in mesh_traces(meshes, poses, keys[0]):
        fig.add_trace(trace)
    moving = list(range(1, 1 + TRACES_PER_CONTROL * len(keys)))
    frames = []
    for k, t in enumerate(times):
        data = []
        for key in keys:
            data += _control_traces(key, controls[key], picks[key], bones[key], k, styles, reach)
        frames.append(
            go.Frame(
                name=str(k), data=data, traces=moving, layout={"title": _counter(title, first, t)}
            )
        )
    fig.frames = frames
    fig.update_layout(
        title=_counter(title, first, 0.0),
        scene={
            "aspectmode": "manual",
            "aspectratio": dict(zip("xyz", aspect, strict=True)),
            "camera": {"eye": dict(zip("xyz", EYE, strict=True))},
            **{
                f"{axis}axis": {"title": {"text": f"{axis} (m)"}, "range": list(span)}
                for axis, span in zip("xyz", ranges.T, strict=True)
            },
        },
        margin={"l": 0, "r": 0, "t": 60, "b": 0},
        updatemenus=[_buttons()],
        sliders=[_slider(times)],
    )
    return fig


def scene_box(
    points: NDArray[np.float64], pad: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The scene's fixed ranges ``(2, 3)`` (lower, upper per axis) and aspect ratio
    ``(3,)``: the bounding box of ``points`` ``(P, 3)`` grown by ``pad`` on every side,
    each axis widened about its middle to at least :data:`THINNEST` of the widest, and
    the aspect ratio the spans over the widest (one metre as long on every axis), so the
    whole arm stays in view from the camera at :data:`EYE` in every frame."""
    finite = points[np.all(np.isfinite(points), axis=1)]
    lower, upper = finite.min(axis=0) - pad, finite.max(axis=0) + pad
    widest = max(float((upper - lower).max()), 1e-9)
    grow = np.maximum(THINNEST * widest - (upper - lower), 0.0) / 2
    lower, upper = lower - grow, upper + grow
    return np.stack([lower, upper]), (upper - lower) / widest


def _skeleton(sim: SimulationResult, picks: NDArray[np.intp]) -> NDArray[np.float64]:
    arm: Any = sim.inverse.manipulator
    return np.asarray(arm.skeleton(sim.q[picks]), dtype=np.float64)  # (F, N + 2, 3)


def _link_poses(sim: SimulationResult, picks: NDArray[np.intp]) -> NDArray[np.float64]:
    arm: Any = sim.inverse.manipulator
    return np.asarray(arm.link_poses(sim.q[picks]), dtype=np.float64)  # (F, L, 4, 4)


def _control_traces(
    key: str,
    sim: SimulationResult,
    picks: NDArray[np.intp],
    bones: NDArray[np.float64],
    k: int,
    styles: Mapping[str, dict[str, Any]],
    reach: float,
) -> list[Any]:
    """The arm, its tool frame and its tool path at frame ``k``."""
    import plotly.graph_objects as go

    colour = styles[key]["color"]
    q = sim.q[picks[k]]
    points = bones[k]
    arm = go.Scatter3d(
        x=points[:, 0],
        y=points[:, 1],
        z=points[:, 2],
        mode="lines+markers",
        name=f"{key}: arm",
        legendgroup=key,
        line={"color": colour, "width": 7},
        marker={"size": 4, "color": colour},
        customdata=np.tile(q, (len(points), 1)),
        hovertemplate=f"{key}<br>x %{{x:.4f}} m<br>y %{{y:.4f}} m<br>z %{{z:.4f}} m"
        + "<extra></extra>",
    )
    frame = _tool_frame(sim, q, TOOL_FRAME * reach)
    axes = go.Scatter3d(
        x=frame[:, 0],
        y=frame[:, 1],
        z=frame[:, 2],
        mode="lines",
        name=f"{key}: tool frame",
        legendgroup=key,
        showlegend=False,
        line={"color": colour, "width": 4},
        hoverinfo="skip",
    )
    cycle = sim.cycle_index[picks]
    begin = int(np.flatnonzero(cycle == cycle[k])[0])
    tips = bones[begin : k + 1, -1]
    trace = go.Scatter3d(
        x=tips[:, 0],
        y=tips[:, 1],
        z=tips[:, 2],
        mode="lines",
        name=f"{key}: tool path",
        legendgroup=key,
        line={"color": colour, "width": 3, "dash": styles[key]["dash"]},
        hoverinfo="skip",
    )
    return [arm, axes, trace]


def _tool_frame(sim: SimulationResult, q: NDArray[np.float64], size: float) -> NDArray[Any]:
    """The tool frame's three axes as segments from the tip (``None`` rows between them),
    from ``pose(q)``; an empty polyline for an arm without ``pose``."""
    pose = getattr(sim.inverse.manipulator, "pose", None)
    if not callable(pose):
        return np.zeros((0, 3))
    T = np.asarray(pose(q), dtype=np.float64)
    tip, rows = T[:3, 3], []
    for axis in range(3):
        rows += [tip, tip + size * T[:3, axis], np.full(3, np.nan)]
    return np.asarray(rows)


def _counter(title: str, sim: SimulationResult, t: float) -> dict[str, Any]:
    """The title with the cycle counter at time ``t``."""
    period = sim.path.length / sim.speed
    cycle = min(int(t // period) + 1, max(sim.cycles, 1) + 1) if period > 0 else 1
    text = f"{title} · cycle {cycle} · t = {t:.2f} s"
    return {"text": text, "x": 0.01, "xanchor": "left"}


PLAY = {
    "frame": {"duration": FRAME_MS, "redraw": True},
    "fromcurrent": True,
    "transition": {"duration": 0},
    "mode": "immediate",
}
PAUSE = {
    "frame": {"duration": 0, "redraw": False},
    "mode": "immediate",
    "transition": {"duration": 0},
}
# The buttons are run by this script rather than by Plotly's own "animate" method, so that
# the promise of an animation that pause (or the slider) interrupts is caught: Plotly
# rejects it, and an unhandled rejection would be an error in the console.
SCRIPT = (
    f"""
(function () {{
  const gd = document.getElementById('plot-arm');
  if (!gd) return;
  gd.on('plotly_buttonclicked', function (event) {{
    const play = event.button.label.indexOf('play') >= 0;
    const run = play ? Plotly.animate(gd, null, {json.dumps(PLAY)})
                     : Plotly.animate(gd, [null], {json.dumps(PAUSE)});
    run.catch(function () {{}});  // interrupted: not an error
  }});
}})();
"""
    + POSE_SCRIPT
)


def _buttons() -> dict[str, Any]:
    return {
        "type": "buttons",
        "direction": "left",
        "x": 0.0,
        "y": 0.0,
        "xanchor": "left",
        "yanchor": "top",
        "pad": {"t": 10, "r": 10},
        "buttons": [
            {"label": "▶ play", "method": "skip", "args": [None]},
            {"label": "❚❚ pause", "method": "skip", "args": [None]},
        ],
    }


def _slider(times: NDArray[np.float64]) -> dict[str, Any]:
    seek = {
        "mode": "immediate",
        "frame": {"duration": 0, "redraw": True},
        "transition": {"duration": 0},
    }
    return {
        "active": 0,
        "x": 0.2,
        "len": 0.8,
        "y": 0.0,
        "yanchor": "top",
        "pad": {"t": 10},
        "currentvalue": {"prefix": "t = ", "suffix": " s"},
        "steps": [
            {"label": f"{t:.2f}", "method": "animate", "args": [[str(k)], seek]}
            for k, t in enumerate(times)
        ],
    }
