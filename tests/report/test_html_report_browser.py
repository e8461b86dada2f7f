"""The reports in a real browser: headless Chromium loads each ``report.html`` from disk.

One Chromium for the module and each page loaded once, every check run on it (parsing the
inlined plotly.js is most of a page's cost); tiny inputs, written by the commands. On
every page: no console errors, every plot drawn, a screenshot that is not blank. The
drift page's map holds ``drift.npz``'s starts, drifts and ends of cycles, and clicking a
start draws its stored ``q_end(k)``; the design page's tables and sweep are
``design.json``'s, its margin map the inverse rebuilt from that file; the check page's
residuals and drift are ``results.json``'s. The run report of a URDF Panda
(one short cycle): play advances the animation, pause stops it, the slider seeks, and the
arm drawn at each frame reached is Pinocchio's joint origins of the ``q`` it carries (a
recorded sample), and each link's mesh drawn there (the page's own Mesh3d vertices, posed
by its script) is the mesh's link-frame vertices moved by Pinocchio's placement of that
link at the same ``q``. The planar arm's frames are checked without a browser
(``test_html_report.py``).
"""

from __future__ import annotations

import functools
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from tests.manipulators.test_pinocchio_reference import FINGERS, panda_urdf
from tests.report.browser import chromium, errors, open_page, pixel_spread, require_browser

from repik.experiment import parse_experiment, run_experiment
from repik.report.html_report import run_report

PANDA_Q0 = [0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785, 0.0, 0.0]  # fingers locked below
FAST = {"method": "DOP853", "rtol": 1e-8, "atol": 1e-8}
CONTROLS = [
    {"name": "pinv", "inverse": "pseudoinverse"},
    {"name": "hold", "inverse": "augmented", "h": "q3"},
]


def panda_experiment() -> dict[str, Any]:
    return {
        "robot": {"kind": "urdf", "file": str(panda_urdf()), "tip": "panda_link8",
                  "lock": dict.fromkeys(FINGERS, 0.0), "task": "pose"},
        "start": {"q": PANDA_Q0[:7]},
        "path": {"kind": "circle", "center_offset": [-0.1, 0.0, 0.0], "normal": [0, 0, 1],
                 "speed": 0.6, "cycles": 1},
        "integrator": FAST,
        "control": CONTROLS,
    }  # fmt: skip


@functools.cache
def pinocchio_panda() -> Any:
    """The URDF Panda with its fingers locked closed, by Pinocchio."""
    import pinocchio as pin

    full = pin.buildModelFromUrdf(str(panda_urdf()))
    locked = [full.getJointId(name) for name in FINGERS]
    return pin.buildReducedModel(full, locked, pin.neutral(full))


def pinocchio_data(q: np.ndarray) -> Any:
    import pinocchio as pin

    model = pinocchio_panda()
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    return data


def pinocchio_points(q: np.ndarray) -> np.ndarray:
    """Base, joint origins and flange of the URDF Panda at ``q`` (7,), by Pinocchio."""
    model, data = pinocchio_panda(), pinocchio_data(q)
    origins = [data.oMi[j].translation for j in range(1, model.njoints)]
    flange = data.oMf[model.getFrameId("panda_link8")].translation
    return np.array([np.zeros(3), *origins, flange])


def pinocchio_link(q: np.ndarray, link: str) -> np.ndarray:
    """The world pose (4×4) of the Panda's ``link`` at ``q`` (7,), by Pinocchio."""
    import pinocchio as pin

    model = pinocchio_panda()
    frame = model.getFrameId(link, pin.BODY)
    return np.asarray(pinocchio_data(q).oMf[frame].homogeneous)


@pytest.fixture(scope="module")
def driver() -> Any:
    """One Chromium for the module: every page is loaded once, in it."""
    require_browser()
    with chromium(900, 700) as session:
        yield session


def load(driver: Any, page: Path, empty: tuple[str, ...] = ()) -> list[list[Any]]:
    """Open ``page`` (the console emptied first) and return, per plot, its id and what
    was drawn: SVG layers, canvases (WebGL), traces; no console error on the way. Every
    plot but those named in ``empty`` (axes only until clicked) holds a trace."""
    errors(driver)  # empty the log of an earlier page
    open_page(driver, page)
    assert errors(driver) == []
    drawn: list[list[Any]] = driver.execute_script(DRAWN)
    for gd_id, svgs, canvases, traces in drawn:
        assert svgs >= 1 and (canvases >= 1 or traces >= 1 or gd_id in empty), gd_id
    return drawn


DRAWN = """
return [...document.querySelectorAll('.plot .plotly-graph-div')].map(gd =>
  [gd.id, gd.querySelectorAll('.main-svg').length, gd.querySelectorAll('canvas').length,
   gd.querySelectorAll('.scatterlayer .trace, .barlayer .trace, .table .table-control-view,'
                       + ' .heatmaplayer image, .heatmaplayer .hm').length]);
"""


def assert_not_blank(driver: Any) -> None:
    assert errors(driver) == []
    assert pixel_spread(driver.get_screenshot_as_png()) > 0.05


@pytest.fixture(scope="module")
def panda_page(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Any]:
    result = run_experiment(parse_experiment(panda_experiment(), "<panda>"))
    page = tmp_path_factory.mktemp("run") / "report.html"
    page.write_text(run_report(result), encoding="utf-8")
    return page, result


ARM_STATE = """
const gd = document.getElementById('plot-arm');
const arms = gd._fullData.map((t, i) => [t, i]).filter(([t, i]) => t.name.endsWith(': arm'));
return {active: gd.layout.sliders[0].active, frames: gd._transitionData._frames.length,
        arms: arms.map(([t, i]) => ({name: t.name, x: Array.from(t.x), y: Array.from(t.y),
                                     z: Array.from(t.z), q: Array.from(t.customdata[0])}))};
"""
# Once play has moved the animation on, press pause in the same call: a click sent by the
# driver waits behind every software-rendered frame still queued (seconds each, loaded).
PAUSE_ONCE_MOVED = """
const gd = document.getElementById('plot-arm');
const active = gd.layout.sliders[0].active;
if (active > 0) {
  for (const b of gd.querySelectorAll('.updatemenu-button'))
    if (b.textContent.includes('pause')) b.dispatchEvent(new MouseEvent('click', {bubbles: true}));
}
return active;
"""


def click_button(driver: Any, label: str) -> None:
    for button in driver.find_elements("css selector", "#plot-arm .updatemenu-button"):
        if label in button.text:
            button.click()
            return
    raise AssertionError(f"no {label!r} button")


def assert_arms_match(state: dict[str, Any], result: Any) -> None:
    for arm in state["arms"]:
        key = arm["name"].removesuffix(": arm")
        q = np.array(arm["q"])
        sim = result.simulations[key]
        assert np.any(np.all(sim.q == q, axis=1)), "the drawn q is a recorded sample"
        drawn = np.c_[arm["x"], arm["y"], arm["z"]]
        np.testing.assert_allclose(drawn, pinocchio_points(q), rtol=0, atol=1e-9)


def assert_meshes_match(driver: Any, state: dict[str, Any]) -> None:
    """The page's meshes are posed at the first control's ``q`` of the frame shown."""
    q = np.array(state["arms"][0]["q"])  # the first control's arm carries the meshes
    meshes = [t for t in plot_data(driver, "arm") if t["type"] == "mesh3d"]
    assert len(meshes) >= 9, "the Panda's links 0-7 and hand have meshes that load"
    for mesh in meshes:
        T = pinocchio_link(q, mesh["meta"]["link"])
        expected = np.array(mesh["meta"]["vertices"]) @ T[:3, :3].T + T[:3, 3]
        drawn = np.c_[mesh["x"], mesh["y"], mesh["z"]]
        np.testing.assert_allclose(drawn, expected, rtol=0, atol=1e-9)


def test_the_run_report_loads_plays_seeks(driver: Any, panda_page: Any) -> None:
    page, result = panda_page
    drawn = load(driver, page)
    assert {"plot-arm", "plot-joints", "plot-drift", "plot-tracking"} <= {d[0] for d in drawn}
    assert next(d for d in drawn if d[0] == "plot-arm")[2] >= 1, "the 3-D scene is WebGL"
    start = driver.execute_script(ARM_STATE)
    assert start["active"] == 0 and start["frames"] > 10
    assert_arms_match(start, result)
    driver.execute_script("document.getElementById('plot-arm').scrollIntoView()")
    click_button(driver, "play")
    begin = time.perf_counter()
    while driver.execute_script(PAUSE_ONCE_MOVED) == 0:
        assert time.perf_counter() - begin < 30, "play does not advance the animation"
        time.sleep(0.05)
    paused = driver.execute_script(ARM_STATE)["active"]
    time.sleep(0.3)
    played = driver.execute_script(ARM_STATE)
    assert played["active"] == paused > 0, "pause stops the animation"
    assert played["arms"][0]["q"] != start["arms"][0]["q"]
    assert_arms_match(played, result)
    assert_meshes_match(driver, played)
    from selenium.webdriver.common.action_chains import ActionChains

    rail = driver.find_element("css selector", "#plot-arm .slider-rail-rect")
    width = rail.size["width"]
    ActionChains(driver).move_to_element_with_offset(rail, int(width * 0.3), 0).click().perform()
    time.sleep(0.3)
    sought = driver.execute_script(ARM_STATE)
    target = round(0.8 * (start["frames"] - 1))  # the offset is from the rail's centre
    assert abs(sought["active"] - target) <= max(1, 0.05 * start["frames"])
    assert_arms_match(sought, result)
    assert_meshes_match(driver, sought)
    assert_not_blank(driver)


# Tiny inputs, written by the commands themselves (their files are what is checked).
ARM_TOML = """
[robot]
kind = "planar"
joints = "RRR"
lengths = [1.0, 1.0, 1.0]
[start]
q = [0.2, 1.0, 0.8]
[path]
kind = "circle"
center = [0.6, 1.7]
speed = 2.0
cycles = 2
[integrator]
method = "DOP853"
rtol = 1e-8
atol = 1e-8
[[control]]
name = "pinv"
inverse = "pseudoinverse"
[[control]]
name = "hold"
inverse = "augmented"
h = "q1 + q2 + q3"
"""
PPR = """
[robot]
kind = "ppr"
[region]
lower = [0.0, 0.0, -0.2617993877991494]
upper = [1.0, 1.0,  0.2617993877991494]
"""
DESIGN_TOML = (
    PPR
    + """
[desired]
inverse = "pseudoinverse"
[[basis]]
kind = "linear"
[[basis]]
kind = "polynomial"
joints = ["q3"]
degree = 3
[margin]
epsilon = 0.05
[quadrature]
rule = "gauss-legendre"
points = 8
[verify]
start = [0.5, 0.5, 0.0]
radius = 0.05
cycles = 2
"""
)
CHECK_TOML = (
    PPR
    + """
[inverse]
name = "pinv"
inverse = "pseudoinverse"
[check]
samples = 32
cycles = 2
"""
)


def command_page(tmp: Path, argv: list[str], text: str) -> Path:
    """Write ``text`` as the input file, run ``repik ARGV FILE --report`` into ``tmp/out``
    and return that folder."""
    from repik.cli import main

    source, out = tmp / "input.toml", tmp / "out"
    source.write_text(text, encoding="utf-8")
    flags = ["--report", "--no-figures", "--quiet", "--out", str(out)]
    code = main([argv[0], str(source), *argv[1:], *flags])
    assert code == 0
    return out


def plot_data(driver: Any, name: str) -> list[dict[str, Any]]:
    """The traces Plotly holds for the plot ``plot-<name>`` (``gd.data``), as JSON: typed
    arrays (and Plotly's base64 ``bdata`` arrays, decoded) as lists."""
    return driver.execute_script(
        f"const gd = document.getElementById('plot-{name}');"
        "return JSON.parse(JSON.stringify(gd.data, (key, value) =>"
        " ArrayBuffer.isView(value) ? Array.from(value)"
        " : (value && value._inputArray) ? Array.from(value._inputArray) : value));"
    )


def test_the_drift_report_shows_the_stored_starts(driver: Any, tmp_path: Path) -> None:
    out = command_page(tmp_path, ["drift", "--starts", "5"], ARM_TOML)
    drawn = load(driver, out / "report.html", empty=("plot-start",))
    assert [d[0] for d in drawn] == ["plot-histogram", "plot-map", "plot-start", "plot-per_cycle"]
    with np.load(out / "drift.npz") as npz:
        stored = {key: npz[key] for key in ("controls", "starts", "end_of_cycle", "drift")}
    traces = plot_data(driver, "map")
    assert [t["name"] for t in traces] == list(stored["controls"])
    for c, trace in enumerate(traces):
        np.testing.assert_array_equal(np.c_[trace["x"], trace["y"]], stored["starts"][:, :2])
        np.testing.assert_allclose(
            trace["marker"]["color"], np.log10(stored["drift"][c, :, 0]), rtol=1e-12
        )
        for k, custom in enumerate(trace["customdata"]):
            assert custom[0] == k
            np.testing.assert_array_equal(np.array(custom[1:]).T, stored["end_of_cycle"][c, k])
    per_cycle = {t["name"]: t["y"] for t in plot_data(driver, "per_cycle")}
    np.testing.assert_allclose(
        per_cycle["pinv (50 %)"], np.median(stored["drift"][0], axis=0), rtol=1e-12
    )
    # Click the second control's third start: the detail shows its stored q_end(k).
    from selenium.webdriver.common.action_chains import ActionChains

    driver.execute_script("document.getElementById('plot-map').scrollIntoView()")
    point = driver.find_elements("css selector", "#plot-map .scatterlayer .trace")[1]
    marker = point.find_elements("css selector", "path.point")[2]
    ActionChains(driver).move_to_element(marker).pause(0.3).click().perform()
    begin = time.perf_counter()
    while not (detail := plot_data(driver, "start")):
        assert time.perf_counter() - begin < 10, "clicking a start shows nothing"
        time.sleep(0.1)
    assert [t["name"] for t in detail] == ["joint 1", "joint 2", "joint 3"]
    ends = np.array([t["y"] for t in detail]).T
    np.testing.assert_array_equal(ends, stored["end_of_cycle"][1, 2])
    assert [t["x"] for t in detail] == [[1, 2]] * 3
    assert_not_blank(driver)


def test_the_design_report_shows_design_json(driver: Any, tmp_path: Path) -> None:
    import json

    from repik.experiment.design_store import load_design

    out = command_page(tmp_path, ["design"], DESIGN_TOML)
    drawn = load(driver, out / "report.html")
    names = [d[0] for d in drawn]
    assert names == ["plot-cost", "plot-baselines", "plot-certificate", "plot-margin_map",
                     "plot-stable_surface"]  # fmt: skip
    document = json.loads((out / "design.json").read_text(encoding="utf-8"))
    cost = plot_data(driver, "cost")[0]
    sweep = [p for p in document["sweep"] if p["cost"] is not None]
    assert cost["x"] == [p["size"] for p in sweep] and cost["y"] == [p["cost"] for p in sweep]
    rows = dict(zip(*plot_data(driver, "baselines")[0]["cells"]["values"], strict=True))
    assert float(rows.pop("the design")) == pytest.approx(document["cost"], rel=1e-5)
    assert rows.keys() == document["baselines"].keys()
    for key, value in rows.items():
        expected = document["baselines"][key]
        assert (
            value == "singular"
            if expected is None
            else float(value) == pytest.approx(expected, rel=1e-5)
        )
    margins = document["margins"]
    cert = dict(zip(*plot_data(driver, "certificate")[0]["cells"]["values"], strict=True))
    assert float(cert["required ε"]) == margins["epsilon"]
    assert float(cert["observed minimum"]) == pytest.approx(margins["observed_min"], rel=1e-5)
    assert cert["meets ε"] == str(margins["meets_epsilon"])
    proven = margins["certified"]
    assert (
        cert["proven lower bound"] == "none"
        if proven is None
        else float(cert["proven lower bound"]) == pytest.approx(proven, rel=1e-5)
    )
    # The margin map against the inverse rebuilt from design.json's coefficients.
    heat = plot_data(driver, "margin_map")[0]
    loaded = load_design(out / "design.json")
    a, b, at = np.array(heat["x"]), np.array(heat["y"]), np.array(margins["observed_at"])
    for i, j in ((0, 0), (7, 31), (59, 12)):
        q = at.copy()
        q[1], q[2] = a[i], b[j]
        expected = loaded.inverse.algorithmic_margin(q[None])[0]
        assert heat["z"][j][i] == pytest.approx(expected, rel=1e-9, abs=1e-12)
    assert next(d for d in drawn if d[0] == "plot-stable_surface")[2] >= 1, "WebGL surface"
    assert_not_blank(driver)


def test_the_check_report_shows_results_json(driver: Any, tmp_path: Path) -> None:
    import json

    out = command_page(tmp_path, ["check"], CHECK_TOML)
    drawn = load(driver, out / "report.html")
    assert [d[0] for d in drawn] == ["plot-residuals", "plot-residual_map", "plot-drift"]
    results = json.loads((out / "results.json").read_text(encoding="utf-8"))
    bracket = results["lie_bracket"]
    residuals = 10.0 ** np.array(plot_data(driver, "residuals")[0]["x"])
    assert len(residuals) == bracket["evaluated"]
    for key, level in (("median", 0.5), ("q90", 0.9), ("max", 1.0)):
        assert np.quantile(residuals, level) == pytest.approx(bracket[key], rel=1e-12)
    for worst in bracket["worst"]:
        assert np.min(np.abs(residuals / worst["residual"] - 1)) < 1e-12
    drift = plot_data(driver, "drift")[0]
    np.testing.assert_allclose(drift["y"], results["drift"]["drift"], rtol=1e-15)
    assert drift["x"] == [1, 2]
    assert_not_blank(driver)
