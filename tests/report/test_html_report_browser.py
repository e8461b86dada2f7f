"""The run report in a real browser: headless Chromium loads ``report.html`` from disk.

Checked for a URDF Panda (its drawn joint origins against Pinocchio's ``oMi``) and a
planar 3R arm (against the planar chain's frames written out here): no console errors,
every plot drawn, play advances the animation and the arm drawn at the frame reached is
the forward kinematics of the ``q`` it carries (a recorded sample), the slider seeks,
and the screenshot is not blank. One browser for the module; short runs.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from selenium.webdriver.common.action_chains import ActionChains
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
                 "speed": 0.6, "cycles": 2},
        "integrator": FAST,
        "control": CONTROLS,
    }  # fmt: skip


def planar_experiment() -> dict[str, Any]:
    return {
        "robot": {"kind": "planar", "joints": "RRR", "lengths": [1.0, 1.0, 1.0]},
        "start": {"q": [0.2, 1.0, 0.8]},
        "path": {"kind": "circle", "center": [0.6, 1.7], "speed": 2.0, "cycles": 2},
        "integrator": FAST,
        "control": [CONTROLS[0], {"name": "hold", "inverse": "augmented", "h": "q1 + q2 + q3"}],
    }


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


def planar_points(q: np.ndarray) -> np.ndarray:
    """Base, joint origins and tip of the planar 3R arm of unit links, in z = 0."""
    heading = np.cumsum(q)
    joints = np.vstack([[0.0, 0.0], np.cumsum(np.c_[np.cos(heading), np.sin(heading)], 0)])
    return np.c_[np.vstack([[0.0, 0.0], joints]), np.zeros(len(joints) + 1)]


ARMS = {
    "panda": (panda_experiment, pinocchio_points),
    "planar": (planar_experiment, planar_points),
}


@pytest.fixture(scope="module")
def driver() -> Any:
    require_browser()
    with chromium() as session:
        yield session


@pytest.fixture(scope="module")
def pages(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[Path, Any]]:
    out = {}
    for name, (experiment, _) in ARMS.items():
        result = run_experiment(parse_experiment(experiment(), f"<{name}>"))
        page = tmp_path_factory.mktemp(name) / "report.html"
        page.write_text(run_report(result), encoding="utf-8")
        out[name] = (page, result)
    return out


ARM_STATE = """
const gd = document.getElementById('plot-arm');
const arms = gd._fullData.map((t, i) => [t, i]).filter(([t, i]) => t.name.endsWith(': arm'));
return {active: gd.layout.sliders[0].active, frames: gd._transitionData._frames.length,
        arms: arms.map(([t, i]) => ({name: t.name, x: Array.from(t.x), y: Array.from(t.y),
                                     z: Array.from(t.z), q: Array.from(t.customdata[0])}))};
"""


def click_button(driver: Any, label: str) -> None:
    for button in driver.find_elements("css selector", "#plot-arm .updatemenu-button"):
        if label in button.text:
            button.click()
            return
    raise AssertionError(f"no {label!r} button")


def assert_arms_match(state: dict[str, Any], result: Any, reference: Any) -> None:
    for arm in state["arms"]:
        key = arm["name"].removesuffix(": arm")
        q = np.array(arm["q"])
        sim = result.simulations[key]
        assert np.any(np.all(sim.q == q, axis=1)), "the drawn q is a recorded sample"
        drawn = np.c_[arm["x"], arm["y"], arm["z"]]
        np.testing.assert_allclose(drawn, reference(q), rtol=0, atol=1e-9)


@pytest.mark.parametrize("name", list(ARMS))
def test_the_run_report_loads_plays_seeks(driver: Any, pages: Any, name: str) -> None:
    page, result = pages[name]
    reference = ARMS[name][1]
    errors(driver)  # empty the log of an earlier page
    open_page(driver, page)
    assert errors(driver) == []
    drawn = driver.execute_script(
        "return [...document.querySelectorAll('.plot .plotly-graph-div')].map(gd =>"
        " [gd.id, gd.querySelectorAll('.main-svg').length,"
        "  gd.querySelectorAll('canvas').length,"
        "  gd.querySelectorAll('.scatterlayer .trace, .barlayer .trace').length])"
    )
    names = {d[0] for d in drawn}
    assert {"plot-arm", "plot-joints", "plot-drift", "plot-tracking"} <= names
    for gd_id, svgs, canvases, traces in drawn:
        assert svgs >= 1, gd_id
        assert (canvases >= 1) if gd_id == "plot-arm" else (traces >= 1), gd_id
    start = driver.execute_script(ARM_STATE)
    assert start["active"] == 0 and start["frames"] > 10
    assert_arms_match(start, result, reference)
    driver.execute_script("document.getElementById('plot-arm').scrollIntoView()")
    click_button(driver, "play")
    time.sleep(1.0)
    click_button(driver, "pause")
    time.sleep(0.3)
    played = driver.execute_script(ARM_STATE)
    assert played["active"] > 0, "play advances the animation"
    assert played["arms"][0]["q"] != start["arms"][0]["q"]
    assert_arms_match(played, result, reference)
    rail = driver.find_element("css selector", "#plot-arm .slider-rail-rect")
    width = rail.size["width"]
    ActionChains(driver).move_to_element_with_offset(rail, int(width * 0.3), 0).click().perform()
    time.sleep(0.5)
    sought = driver.execute_script(ARM_STATE)
    target = round(0.8 * (start["frames"] - 1))  # the offset is from the rail's centre
    assert abs(sought["active"] - target) <= 0.05 * start["frames"]
    assert_arms_match(sought, result, reference)
    assert errors(driver) == []
    assert pixel_spread(driver.get_screenshot_as_png()) > 0.05
