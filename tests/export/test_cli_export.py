"""``repik export``: the files it writes, the README's C example, and its refusals."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

from c_build import FLAGS, compiler, cplusplus
from repik.cli import main
from repik.experiment import load_experiment

ROOT = Path(__file__).parents[2]
CIRCLE = ROOT / "examples" / "three_link_circle.toml"


def readme_block(language: str) -> str:
    """The one ``language`` code block of the README's C export section."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text.split("## Into your controller: C export\n", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(rf"```{language}\n(.*?)```", section, flags=re.S)
    assert len(blocks) == 1
    return blocks[0]


def readme_c() -> str:
    return readme_block("c")


# Stand-ins for the few ros2_control and rclcpp names the README's update() uses (no ROS
# here): enough to compile the snippet as it is written and to call it.
ROS_STANDIN = """\
#include <cstdio>
#include <cstdlib>
#include <vector>
#include "pinv.h"
namespace rclcpp { struct Time {}; struct Duration {}; }
namespace controller_interface { enum class return_type { OK, ERROR }; }
struct Handle {
    double value;
    double get_value() const { return value; }
    void set_value(double v) { value = v; }
};
static double task[pinv_M];
static void task_velocity(double *xdot) { for (int i = 0; i < pinv_M; ++i) xdot[i] = task[i]; }
struct ArmController {
    std::vector<Handle> state_interfaces_, command_interfaces_;
    controller_interface::return_type update(const rclcpp::Time &, const rclcpp::Duration &);
};
"""
ROS_MAIN = """
int main(int argc, char **argv)
{
    ArmController arm;
    (void)argc;
    for (int j = 0; j < pinv_N; ++j) {
        arm.state_interfaces_.push_back(Handle{std::atof(argv[1 + j])});
        arm.command_interfaces_.push_back(Handle{0.0});
    }
    for (int i = 0; i < pinv_M; ++i) task[i] = std::atof(argv[1 + pinv_N + i]);
    const bool ok = arm.update(rclcpp::Time{}, rclcpp::Duration{}) ==
                    controller_interface::return_type::OK;
    std::printf("%d", ok ? 1 : 0);
    for (int j = 0; j < pinv_N; ++j) std::printf(" %.17g", arm.command_interfaces_[j].get_value());
    std::printf("\\n");
    return 0;
}
"""


def test_the_readme_example_compiles_and_prints_the_python_velocity(tmp_path: Path) -> None:
    out = tmp_path / "arm"
    assert (
        main(["export", str(CIRCLE), "--control", "pinv", "--prefix", "arm", "--out", str(out)])
        == 0
    )
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == [
        "arm.c",
        "arm.h",
    ]
    (tmp_path / "main.c").write_text(readme_c(), encoding="utf-8")
    build = [compiler(), *FLAGS, "main.c", "arm/arm.c", "-Iarm", "-o", "main", "-lm"]
    done = subprocess.run(build, cwd=tmp_path, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    printed = subprocess.run(["./main"], cwd=tmp_path, capture_output=True, text=True, check=True)
    values = np.array([float(v) for v in printed.stdout.split()])
    inverse = load_experiment(CIRCLE).control("pinv").inverse
    q = np.array([0.2, 1.0, 0.8])
    np.testing.assert_allclose(values[:3], inverse.apply(q, [0.1, 0.0]), rtol=1e-12)
    np.testing.assert_allclose(values[3], inverse.margin(q), rtol=1e-12)


def test_the_readme_update_snippet_compiles_and_commands_the_python_velocity(
    tmp_path: Path,
) -> None:
    """The README's ``update()`` as written, as C++17 under the C flags, between stand-ins
    for the ros2_control types: it commands ``G(q) ẋ`` at a regular configuration and
    returns ERROR with the commands untouched at a singular one."""
    out = tmp_path / "pinv"
    args = ["export", str(CIRCLE), "--control", "pinv", "--prefix", "pinv", "--out", str(out)]
    assert main(args) == 0
    (tmp_path / "main.cpp").write_text(ROS_STANDIN + readme_block("cpp") + ROS_MAIN, "utf-8")
    flags = ["-std=c++17", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic"]
    objects = [compiler(), *FLAGS, "-c", "pinv/pinv.c", "-o", "pinv.o"]
    subprocess.run(objects, cwd=tmp_path, check=True, capture_output=True)
    link = [cplusplus(), *flags, "-Ipinv", "main.cpp", "pinv.o", "-o", "main", "-lm"]
    done = subprocess.run(link, cwd=tmp_path, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    inverse = load_experiment(CIRCLE).control("pinv").inverse
    for q, ok in (([0.2, 1.0, 0.8], True), ([0.2, 0.0, 0.0], False)):  # straight: singular
        xdot = [0.1, -0.05]
        run = ["./main", *map(repr, q), *map(repr, xdot)]
        printed = subprocess.run(run, cwd=tmp_path, capture_output=True, text=True, check=True)
        flag, *values = printed.stdout.split()
        assert flag == ("1" if ok else "0")
        expected = inverse.apply(np.array(q), xdot) if ok else np.zeros(3)
        np.testing.assert_allclose([float(v) for v in values], expected, rtol=1e-12, atol=0)


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        ([str(CIRCLE), "--control", "nope"], "valid choices: pinv, wpinv, keep-orientation"),
        ([str(CIRCLE)], "choose one with --control (pinv, wpinv, keep-orientation)"),
        ([str(CIRCLE), "--control", "pinv", "--prefix", "9x"], "C identifier"),
    ],
)
def test_bad_input_is_one_line_and_writes_nothing(
    args: list[str], needle: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    prefix = [] if "--prefix" in args else ["--prefix", "arm"]
    assert main(["export", *args, *prefix, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and needle in err
    assert not out.exists()


def test_a_users_files_are_never_replaced(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "mine"
    out.mkdir()
    (out / "arm.h").write_text("my header", encoding="utf-8")
    args = ["export", str(CIRCLE), "--control", "pinv", "--prefix", "arm", "--out", str(out)]
    assert main(args) == 2
    assert "--force" in capsys.readouterr().err
    assert main([*args, "--force"]) == 2  # --force writes beside, never over, a user's file
    assert (out / "arm.h").read_text(encoding="utf-8") == "my header"
    assert not (out / "arm.c").exists()
    again = tmp_path / "ours"
    assert main([*args[:-1], str(again)]) == 0
    assert main([*args[:-1], str(again)]) == 0  # repik's own folder: written again


def test_an_experiments_nonlinear_augmented_control_exports_and_compiles(tmp_path: Path) -> None:
    text = CIRCLE.read_text(encoding="utf-8")
    text += '\n[[control]]\nname = "bilinear"\ninverse = "augmented"\nh = "q1 + q2*q3"\n'
    experiment = tmp_path / "circle.toml"
    experiment.write_text(text, encoding="utf-8")
    out = tmp_path / "bl"
    args = ["export", str(experiment), "--control", "bilinear", "--prefix", "bl"]
    assert main([*args, "--out", str(out)]) == 0
    source = (out / "bl.c").read_text(encoding="utf-8")
    assert "V[0] = 1.0;" in source and "V[1] = q[2];" in source and "V[2] = q[1];" in source
    assert "h = (q1 + q2*q3)" in (out / "bl.h").read_text(encoding="utf-8")
    build = [compiler(), *FLAGS, "-c", "bl.c", "-o", "bl.o"]
    done = subprocess.run(build, cwd=out, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
