"""The report's builders without a browser: the figure data against values computed
here, the page self-contained (no script fetched from the network) and small, the
colours the figures' own, and ``repik report DIR`` refusing what it cannot rebuild."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from repik.cli import main
from repik.experiment import parse_experiment, run_experiment
from repik.report._style import EXTRA_STYLES, PAPER_STYLES
from repik.report.html_arm import arm_animation, frame_times
from repik.report.html_plots import line_styles
from repik.report.html_report import run_report
from repik.report.html_run import run_plots
from repik.report.output import MARKER

EXPERIMENT = {
    "robot": {"kind": "planar", "joints": "RRR", "lengths": [1.0, 1.0, 1.0]},
    "start": {"q": [0.2, 1.0, 0.8]},
    "path": {"kind": "circle", "center": [0.6, 1.7], "speed": 2.0, "cycles": 2},
    "integrator": {"method": "DOP853", "rtol": 1e-8, "atol": 1e-8},
    "control": [
        {"name": "pinv", "inverse": "pseudoinverse"},
        {"name": "hold", "inverse": "augmented", "h": "q1 + q2 + q3"},
    ],
}


@pytest.fixture(scope="module")
def result():  # type: ignore[no-untyped-def]
    return run_experiment(parse_experiment(EXPERIMENT))


def test_the_page_is_self_contained_and_small(result) -> None:  # type: ignore[no-untyped-def]
    page = run_report(result)
    assert not re.search(r"<script[^>]+src=", page), "no script is fetched"
    assert not re.search(r"<link[^>]+href=[\"']https?://", page)
    assert len(page.encode()) < 10 * 2**20
    assert "plotly" in page[:10_000].lower() and 'id="headline"' in page
    assert "the file as read" in page and '"lengths"' in page


def test_the_animation_draws_recorded_samples_at_their_joints(result) -> None:  # type: ignore[no-untyped-def]
    fig = arm_animation(result.simulations, "t")
    times = frame_times(result.simulations)
    assert len(fig.frames) == len(times) == 36 * 2 + 1
    np.testing.assert_allclose(
        times[[0, -1]], [0.0, max(s.t[-1] for s in result.simulations.values())]
    )
    for frame in fig.frames[:: len(fig.frames) // 5]:
        for trace in frame.data:
            if not trace.name.endswith(": arm"):
                continue
            sim = result.simulations[trace.name.removesuffix(": arm")]
            q = np.asarray(trace.customdata)[0]
            assert np.any(np.all(sim.q == q, axis=1))
            heading = np.cumsum(q)  # the planar chain's frames, written out
            joints = np.cumsum(np.c_[np.cos(heading), np.sin(heading)], axis=0)
            expected = np.vstack([[0, 0], [0, 0], joints])
            drawn = np.c_[trace.x, trace.y]
            np.testing.assert_allclose(drawn, expected, rtol=0, atol=1e-12)
            np.testing.assert_array_equal(trace.z, 0.0)


def test_the_drift_plot_is_the_drift_per_cycle(result) -> None:  # type: ignore[no-untyped-def]
    plots = dict(run_plots(result))
    assert list(plots)[:4] == ["arm", "joints", "drift", "tracking"]
    for trace in plots["drift"].data:
        sim = result.simulations[trace.name]
        ends = sim.end_of_cycle
        expected = np.maximum(np.linalg.norm(ends - sim.q0, axis=1), 1e-16)
        np.testing.assert_allclose(np.asarray(trace.y, float), expected, rtol=1e-12)
    assert plots["drift"].layout.yaxis.type == "log"


def test_controls_keep_the_figures_colours() -> None:
    styles = line_styles(["pseudoinverse", "mine", "direct", "other"])
    assert styles["pseudoinverse"]["color"] == PAPER_STYLES["pseudoinverse"].color
    assert styles["direct"]["color"] == PAPER_STYLES["direct"].color
    assert [styles["mine"]["color"], styles["other"]["color"]] == [
        EXTRA_STYLES[0].color,
        EXTRA_STYLES[1].color,
    ]


def test_report_refuses_a_folder_without_results(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    (tmp_path / "notes.txt").write_text("a user's folder")
    assert main(["report", str(tmp_path)]) == 2  # checked before any work
    err = capsys.readouterr().err
    assert "not an output folder of repik" in err and err.count("\n") == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]
    (tmp_path / MARKER).write_text("")
    assert main(["report", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "no results.json" in err and err.count("\n") == 1
    assert not (tmp_path / "report.html").exists()
    (tmp_path / "design.json").write_text("{}")
    assert main(["report", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "no 'design' key" in err and "repik design FILE --report" in err
    assert err.count("\n") == 1 and not (tmp_path / "report.html").exists()


DESIGN_TOML = """
[robot]
kind = "ppr"
[region]
lower = [0.0, 0.0, -0.25]
upper = [1.0, 1.0,  0.25]
[[basis]]
kind = "linear"
[[basis]]
kind = "polynomial"
joints = ["q3"]
degree = 2
[quadrature]
rule = "gauss-legendre"
points = 6
[verify]
start = [0.5, 0.5, 0.0]
cycles = 2
"""


def test_report_designs_a_design_folder_again(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    import json
    import tomllib

    source, out = tmp_path / "d.toml", tmp_path / "out"
    source.write_text(DESIGN_TOML, encoding="utf-8")
    assert main(["design", str(source), "--out", str(out), "--no-figures", "--quiet"]) == 0
    document = json.loads((out / "design.json").read_text(encoding="utf-8"))
    assert document["design"] == tomllib.loads(DESIGN_TOML), "the design file as read"
    assert main(["report", str(out), "--quiet"]) == 0
    page = (out / "report.html").read_text(encoding="utf-8")
    for name in ("cost", "baselines", "certificate", "margin_map"):
        assert f'id="plot-{name}"' in page
    assert f"{document['cost']:.6g}" in page and '"polynomial"' in page
    # A design file as read that is no longer valid: one line naming it, nothing written.
    (out / "report.html").unlink()
    document["design"]["quadrature"]["rule"] = "simpson"
    (out / "design.json").write_text(json.dumps(document), encoding="utf-8")
    capsys.readouterr()
    assert main(["report", str(out)]) == 2
    err = capsys.readouterr().err
    assert str(out / "design.json") in err and "rule" in err and err.count("\n") == 1
    assert not (out / "report.html").exists()


def test_the_scene_holds_every_frame_at_one_scale(result) -> None:  # type: ignore[no-untyped-def]
    fig = arm_animation(result.simulations, "t")
    scene = fig.layout.scene
    ranges = np.array([scene.xaxis.range, scene.yaxis.range, scene.zaxis.range])  # (3, 2)
    drawn = [t for frame in fig.frames for t in frame.data] + list(fig.data)
    points = np.concatenate([np.c_[t.x, t.y, t.z] for t in drawn]).astype(float)
    points = points[np.all(np.isfinite(points), axis=1)]
    assert np.all(points >= ranges[:, 0]) and np.all(points <= ranges[:, 1]), "all in view"
    spans = ranges[:, 1] - ranges[:, 0]
    aspect = [scene.aspectratio.x, scene.aspectratio.y, scene.aspectratio.z]
    np.testing.assert_allclose(aspect, spans / spans.max(), rtol=1e-12)  # one metre everywhere
    assert scene.aspectmode == "manual" and spans.min() >= 0.3 * spans.max() - 1e-12


def test_a_drift_folder_is_checked_before_it_is_run_again(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import json

    example = Path(__file__).resolve().parents[2] / "examples" / "three_link_circle.toml"
    out = tmp_path / "drift"
    args = ["drift", str(example), "--starts", "4", "--cycles", "1", "--out", str(out)]
    assert main([*args, "--no-figures", "--quiet"]) == 0
    capsys.readouterr()
    results, arrays = out / "results.json", out / "drift.npz"
    good_results, good_arrays = results.read_text(), arrays.read_bytes()
    data = json.loads(good_results)

    def refused(match: str) -> None:
        assert main(["report", str(out), "--quiet"]) == 2
        err = capsys.readouterr().err
        assert match in err and err.count("\n") == 1, err
        assert not (out / "report.html").exists()
        results.write_text(good_results)
        arrays.write_bytes(good_arrays)

    results.write_text(json.dumps({**data, "drift_map": 5}))
    refused("drift_map.mode: must be one of project, relative")
    with np.load(arrays) as npz:
        stored = dict(npz)
    np.savez(arrays, **{**stored, "samples": stored["samples"][:, :2]})
    refused(f"{arrays}: samples must have shape (N, 3), got (4, 2)")
    np.savez(arrays, **{**stored, "controls": np.array(["pinv", "nosuch"])})
    refused("controls ['nosuch'] are not controls of the experiment; valid choices: pinv")
    # 200 starts × 10⁴ cycles × 1000 steps: beyond repik drift's bound, refused at once
    data["experiment"]["path"]["cycles"] = 10_000
    results.write_text(json.dumps(data))
    np.savez(arrays, **{**stored, "samples": np.repeat(stored["samples"], 50, axis=0)})
    assert main(["report", str(out), "--quiet"]) == 2
    assert "pass --force-large" in capsys.readouterr().err
