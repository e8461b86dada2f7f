"""The reports in a real browser: headless Chromium loads each ``report.html`` from disk.

One Chromium for the module and each page loaded once, every check run on it (parsing the
inlined plotly.js is most of a page's cost); tiny inputs. On every page: no console
errors, every plot drawn, a screenshot that is not blank. The run report of a URDF Panda
(one short cycle): play advances the animation, pause stops it, the slider seeks, and the
arm drawn at each frame reached is Pinocchio's joint origins of the ``q`` it carries (a
recorded sample). The planar arm's frames are checked without a browser
(``test_html_report.py``).
"""

from __future__ import annotations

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


def pinocchio_points(q: np.ndarray) -> np.ndarray:
    """Base, joint origins and flange of the URDF Panda at ``q`` (7,), by Pinocchio."""
    import pinocchio as pin

    full = pin.buildModelFromUrdf(str(panda_urdf()))
    locked = [full.getJointId(name) for name in FINGERS]
    model = pin.buildReducedModel(full, locked, pin.neutral(full))
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    origins = [data.oMi[j].translation for j in range(1, model.njoints)]
    flange = data.oMf[model.getFrameId("panda_link8")].translation
    return np.array([np.zeros(3), *origins, flange])


@pytest.fixture(scope="module")
def driver() -> Any:
    """One Chromium for the module: every page is loaded once, in it."""
    require_browser()
    with chromium(900, 700) as session:
        yield session


def load(driver: Any, page: Path) -> list[list[Any]]:
    """Open ``page`` (the console emptied first) and return, per plot, its id and what
    was drawn: SVG layers, canvases (WebGL), traces; no console error on the way."""
    errors(driver)  # empty the log of an earlier page
    open_page(driver, page)
    assert errors(driver) == []
    drawn: list[list[Any]] = driver.execute_script(DRAWN)
    for gd_id, svgs, canvases, traces in drawn:
        assert svgs >= 1 and (canvases >= 1 or traces >= 1), gd_id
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
    from selenium.webdriver.common.action_chains import ActionChains

    rail = driver.find_element("css selector", "#plot-arm .slider-rail-rect")
    width = rail.size["width"]
    ActionChains(driver).move_to_element_with_offset(rail, int(width * 0.3), 0).click().perform()
    time.sleep(0.3)
    sought = driver.execute_script(ARM_STATE)
    target = round(0.8 * (start["frames"] - 1))  # the offset is from the rail's centre
    assert abs(sought["active"] - target) <= max(1, 0.05 * start["frames"])
    assert_arms_match(sought, result)
    assert_not_blank(driver)
