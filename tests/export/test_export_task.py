"""``repik export --task``: the experiment's start and circle as C macros, read back."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from repik.cli import main
from repik.errors import InputError
from repik.experiment import load_experiment
from repik.export.task import task_header

ROOT = Path(__file__).parents[2]
CIRCLE = ROOT / "examples" / "panda_circle.toml"


def macros(text: str, prefix: str) -> dict[str, np.ndarray]:
    found = re.findall(rf"^#define {prefix}_TASK_(\w+)\s+(\{{[^}}]*\}}|\S+)", text, flags=re.M)
    return {k: np.array([float(v) for v in value.strip("{}").split(",")]) for k, value in found}


def test_the_macros_are_the_experiments_numbers_exactly() -> None:
    experiment = load_experiment(CIRCLE)
    got = macros(task_header(experiment, "arm"), "arm")
    path = experiment.path
    p0 = experiment.manipulator.fk(experiment.q0)[:3]
    assert got["N"] == 7 and got["M"] == 6 and got["D"] == 3 and got["CYCLES"] == 5
    assert np.array_equal(got["Q0"], experiment.q0)
    # the circle of the file: centre, radius 0.1 m through f(q0), ccw about +z
    np.testing.assert_allclose(got["CENTER"], [0.373724040111762, 0.0, 0.515513206152051])
    np.testing.assert_allclose(got["RADIUS"], 0.1, rtol=1e-12)
    np.testing.assert_allclose(got["CENTER"] + got["RADIUS"] * got["U"], p0, atol=1e-12)
    np.testing.assert_allclose(np.cross(got["U"], got["V"]), [0, 0, 1], atol=1e-12)
    assert got["SPEED"] == 0.1
    np.testing.assert_allclose(got["PERIOD"], 2 * np.pi * 0.1 / 0.1, rtol=1e-12)
    # round-trip: the numbers are Python's own doubles
    assert np.array_equal(got["U"], path.u) and got["RADIUS"][0] == path.radius


def test_other_paths_and_design_files_are_refused_in_one_line(
    tmp_path: Path, small_design: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    figure8 = load_experiment(ROOT / "examples" / "panda_figure8.toml")
    with pytest.raises(InputError, match="circle paths only"):
        task_header(figure8, "arm")
    out = tmp_path / "out"
    args = ["export", str(small_design), "--task", "--prefix", "arm", "--out", str(out)]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "holds no task" in err
    assert not out.exists()


def test_a_file_name_that_would_end_a_c_comment_still_compiles(tmp_path: Path) -> None:
    import subprocess

    from c_build import FLAGS, compiler

    odd = tmp_path / "x*" / "arm*/ #error.toml"  # a comment end and a directive in the name
    odd.parent.mkdir(parents=True)
    odd.write_text(CIRCLE.read_text(encoding="utf-8"), encoding="utf-8")
    out = tmp_path / "out"
    args = ["export", str(odd), "--control", "pinv", "--task", "--prefix", "arm"]
    assert main([*args, "--out", str(out), "--quiet"]) == 0
    header = (out / "arm.h").read_text(encoding="utf-8")
    assert "arm* / #error.toml" in header and "*/ #error" not in header
    (out / "use.c").write_text(
        '#include "arm.h"\n#include "arm_task.h"\nint main(void) { return 0; }\n'
    )
    done = subprocess.run(
        [compiler(), *FLAGS, "use.c", "arm.c", "-o", "use", "-lm"],
        cwd=out,
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr


def test_a_refused_path_is_named_by_its_kind() -> None:
    figure8 = load_experiment(ROOT / "examples" / "panda_figure8.toml")
    with pytest.raises(InputError, match=r"\[path\] kind = 'expression'"):
        task_header(figure8, "arm")
