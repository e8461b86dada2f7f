"""Every size argument of the Python API and every memory estimate of the commands is
checked before any work: a huge value ends in one line within a fraction of a second;
``--max-input-mib`` raises the input caps for one run of the command line."""

from __future__ import annotations

import re
import sys
import time
from collections.abc import Callable
from functools import cache
from pathlib import Path

import numpy as np
import pytest

import repik.limits
from repik.cli import main
from repik.design.direct import design_direct
from repik.design.engine import design_inverse
from repik.design.span import linear_basis
from repik.design.task import design_for_task
from repik.design.verification import VerifyOptions
from repik.errors import InputError
from repik.experiment import Experiment, load_experiment, run_experiment
from repik.experiment.check import load_check, run_check
from repik.experiment.drift import drift_map
from repik.inverses import Pseudoinverse
from repik.manipulators import ppr_arm
from repik.paper import reproduce_paper
from repik.region import Box
from repik.repeatability.lie_bracket import check_lie_bracket
from repik.repeatability.symbolic import check_symbolic
from repik.simulation import integrate_batch, paper_square, sample_box, simulate, simulate_fixed

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
HUGE = 10**12
PPR_REGION = Box([0, 0, -np.pi / 12], [0, 0, np.pi / 12])


@cache
def three_link() -> Experiment:
    return load_experiment(EXAMPLES / "three_link_circle.toml")


def refused_at_once(run: Callable[[], object], pattern: str) -> None:
    """``run`` raises one line matching ``pattern`` within half a second (no work done)."""
    began = time.perf_counter()
    with pytest.raises(InputError, match=pattern) as caught:
        run()
    assert time.perf_counter() - began < 0.5
    assert "\n" not in str(caught.value)


PINV, SQUARE, Q0 = Pseudoinverse(ppr_arm()), paper_square(), np.zeros(3)
ENTRY_POINTS: dict[str, tuple[Callable[[], object], str]] = {
    "simulate cycles": (
        lambda: simulate(PINV, SQUARE, Q0, cycles=HUGE),
        r"cycles must be an integer in 1…10000, got 1000000000000",
    ),
    "simulate samples_per_segment": (
        lambda: simulate(PINV, SQUARE, Q0, samples_per_segment=HUGE),
        r"samples_per_segment must be an integer in 2…1000000",
    ),
    "simulate speed": (
        lambda: simulate(PINV, SQUARE, Q0, speed=1e300),
        r"speed must be in \[1e-06, 1000\] m/s, got 1e\+300",
    ),
    "simulate_fixed speed": (
        lambda: simulate_fixed(PINV, SQUARE, Q0, speed=1e-9),
        r"speed must be in \[1e-06, 1000\] m/s, got 1e-09",
    ),
    "integrate_batch speed": (
        lambda: integrate_batch(PINV, SQUARE, Q0[None], speed=1e4),
        r"speed must be in \[1e-06, 1000\] m/s, got 10000",
    ),
    "simulate_fixed steps_per_cycle": (
        lambda: simulate_fixed(PINV, SQUARE, Q0, steps_per_cycle=HUGE),
        r"steps_per_cycle must be an integer in 4…1000000",
    ),
    "integrate_batch starts": (
        lambda: integrate_batch(PINV, SQUARE, np.broadcast_to(Q0, (10**7 + 1, 3))),
        r"q0s must have shape \(B, 3\) with 1 ≤ B ≤ 10000000, got \(10000001, 3\)",
    ),
    "sample_box count": (
        lambda: sample_box(Q0, 0.1, HUGE),
        r"count must be an integer in 1…10000000",
    ),
    "drift_map count": (
        lambda: drift_map(three_link(), count=HUGE),
        r"count must be an integer in 1…10000000",
    ),
    "Experiment.with_cycles": (
        lambda: three_link().with_cycles(HUGE),
        r"cycles must be an integer in 1…10000",
    ),
    "reproduce_paper cycles": (
        lambda: reproduce_paper(cycles=HUGE),
        r"cycles must be an integer in 1…10000",
    ),
    "design_direct starts": (
        lambda: design_direct(ppr_arm(), linear_basis(3), PPR_REGION, starts=HUGE),
        r"starts must be an integer in 1…1000, got",
    ),
    "design_direct quadrature_points": (
        lambda: design_direct(ppr_arm(), linear_basis(3), PPR_REGION, quadrature_points=100_000),
        r"points_per_joint must be an integer in 1…1024, got 100000",
    ),
    "design_inverse starts": (
        lambda: design_inverse(ppr_arm(), linear_basis(3), PPR_REGION, starts=HUGE),
        r"starts must be an integer in 1…1000",
    ),
    "design_inverse points": (
        lambda: design_inverse(ppr_arm(), linear_basis(3), PPR_REGION, points=100_000),
        r"points_per_joint must be an integer in 1…1024, got 100000",
    ),
    "design_for_task starts": (
        lambda: design_for_task(ppr_arm(), [], [], starts=HUGE),
        r"starts must be an integer in 1…1000",
    ),
    "design_for_task cycles": (
        lambda: design_for_task(ppr_arm(), [], [], cycles=HUGE),
        r"cycles must be an integer in 1…10000",
    ),
    "design_for_task harmonics": (
        lambda: design_for_task(ppr_arm(), [], [], harmonics=HUGE),
        r"harmonics must be an integer in 1…16",
    ),
    "VerifyOptions cycles": (
        lambda: VerifyOptions(cycles=HUGE),
        r"VerifyOptions\.cycles must be an integer in 1…10000",
    ),
    "VerifyOptions lbc_samples": (
        lambda: VerifyOptions(lbc_samples=HUGE),
        r"VerifyOptions\.lbc_samples must be an integer in 1…4194304",
    ),
    "check_lie_bracket samples": (
        lambda: check_lie_bracket(PINV, PPR_REGION, samples=HUGE),
        r"samples must be an integer in 1…4194304",
    ),
    "check_symbolic samples": (
        lambda: check_symbolic(PINV, "bracket", samples=HUGE),
        r"samples must be an integer in 1…4194304",
    ),
    "Box.gauss_legendre": (
        lambda: PPR_REGION.gauss_legendre(100_000),
        r"points_per_joint must be an integer in 1…1024",
    ),
    "Box.sobol": (lambda: PPR_REGION.sobol(HUGE), r"points must be an integer in 1…4194304"),
}


@pytest.mark.parametrize("entry", list(ENTRY_POINTS))
def test_every_size_argument_is_bounded_before_any_work(entry: str) -> None:
    three_link()  # read the example outside the timing
    refused_at_once(*ENTRY_POINTS[entry])


def test_a_run_beyond_the_free_memory_is_refused_before_the_first_control(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr(repik.limits, "free_memory", lambda: 2**20)  # 1 MiB free
    said: list[str] = []
    # 3 controls × 3 cycles × 1 piece × 200 samples × 8 B × (8 + 12 + 8 + 1 + 30) = 850 kB
    big = three_link().with_cycles(30)  # 8.5 MB
    refused_at_once(
        lambda: run_experiment(big, progress=said.append),
        r"3 control\(s\) × 30 cycle\(s\) of 1 piece\(s\) would need about 8 MiB of memory, "
        r"more than the 1 MiB free",
    )
    assert said == []  # nothing simulated


def test_a_check_beyond_the_free_memory_is_refused_before_any_point(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr(repik.limits, "free_memory", lambda: 2**20)  # 1 MiB free
    spec = load_check(EXAMPLES / "ppr_check.toml")
    # 8 B × (Sobol 512 × 4 + (512 + 3600 map points) × (2·3 + 3 + 2 pairs·1) + the chunk
    # 4 · 4096 · 3² · 2) + 3 cycles × 200 samples × 472 B = 3.0 MB (without the map 2.7 MB)
    refused_at_once(lambda: run_check(spec), r"the check at 512 points and 3 cycle\(s\) would")
    refused_at_once(lambda: run_check(spec, residual_map=False), r"would need about 3 MiB")


def test_reproduce_beyond_the_free_memory_is_refused_before_the_designs(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr(repik.limits, "free_memory", lambda: 2**20)  # 1 MiB free
    # 3 simulations × 5 cycles × 4 pieces × 200 samples × 8 B × 59 = 5.7 MB
    refused_at_once(
        lambda: reproduce_paper(), r"3 simulations of 5 cycle\(s\) would need about 5 MiB"
    )


# --- the command line ---------------------------------------------------------------------


def one_line_exit_2(capsys: pytest.CaptureFixture[str], argv: list[str], pattern: str) -> None:
    assert main(argv) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("repik: error: "), captured.err
    assert re.search(pattern, lines[0]), lines[0]


@pytest.mark.parametrize(
    ("command", "file"),
    [
        ("run", "three_link_circle.toml"),
        ("check", "ppr_check.toml"),
        ("reproduce", None),
    ],
)
def test_commands_beyond_the_free_memory_are_one_line_and_write_nothing(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    command: str,
    file: str | None,
) -> None:
    monkeypatch.setattr(repik.limits, "free_memory", lambda: 2**10)  # 1 KiB free
    out = tmp_path / "out"
    argv = [command, *([str(EXAMPLES / file)] if file else []), "--out", str(out)]
    one_line_exit_2(capsys, argv, r"would need about .* free; pass --force-large")
    assert list(tmp_path.iterdir()) == []
    if command == "check":  # and --force-large runs it
        assert main([*argv, "--force-large", "--quiet", "--no-figures"]) == 0
        assert (out / "results.json").is_file()


def test_force_large_is_documented_on_every_command_that_estimates(
    capsys: pytest.CaptureFixture[str],
) -> None:
    for command in ("reproduce", "run", "drift", "design", "check"):
        with pytest.raises(SystemExit):
            main([command, "--help"])
        assert "--force-large" in capsys.readouterr().out, command


def big_toml(tmp_path: Path) -> Path:
    """The three-link experiment with a comment that takes it past the 4 MiB TOML cap."""
    text = (EXAMPLES / "three_link_circle.toml").read_text(encoding="utf-8")
    path = tmp_path / "big.toml"
    path.write_text(text + "# " + "x" * (4 * 2**20) + "\n", encoding="utf-8")
    return path


def test_max_input_mib_raises_the_caps_for_one_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv("REPIK_MAX_INPUT_MIB", raising=False)
    big = str(big_toml(tmp_path))
    one_line_exit_2(
        capsys,
        ["inspect", big],
        r"big\.toml: larger than the 4 MiB cap for TOML files; refused \(pass "
        r"--max-input-mib N or set REPIK_MAX_INPUT_MIB=N to raise it\)",
    )
    assert main(["--max-input-mib", "5", "inspect", big]) == 0
    assert "q0" in capsys.readouterr().out
    one_line_exit_2(capsys, ["inspect", big], r"larger than the 4 MiB cap")  # for one run only
    monkeypatch.setenv("REPIK_MAX_INPUT_MIB", "5")
    assert main(["inspect", big]) == 0
    capsys.readouterr()
    one_line_exit_2(capsys, ["--max-input-mib", "4", "inspect", big], r"the 4 MiB cap")


@pytest.mark.parametrize("value", ["-1", "0", "nan", "1e3", "lots", "2000000", "9" * 5000])
def test_bad_max_input_mib_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], value: str
) -> None:
    argv = ["--max-input-mib", value, "run", str(EXAMPLES / "ppr_square.toml")]
    one_line_exit_2(
        capsys,
        [*argv, "--out", str(tmp_path / "o")],
        r"--max-input-mib='.*': must be a whole number of MiB in 1…1048576",
    )
    assert list(tmp_path.iterdir()) == []


def test_max_input_mib_is_in_the_help(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "--max-input-mib N" in text and "REPIK_MAX_INPUT_MIB=N" in text
    assert "TOML files 4 MiB" in text and "starts files 256 MiB" in text


# --- the sizes of the hostile-input report, through files --------------------------------


def replaced(tmp_path: Path, example: str, edits: list[tuple[str, str]]) -> str:
    text = (EXAMPLES / example).read_text(encoding="utf-8")
    for old, new in edits:
        assert old in text
        text = text.replace(old, new, 1)
    path = tmp_path / f"big-{example}"
    path.write_text(text, encoding="utf-8")
    return str(path)


SIZES = {  # the hostile-input report's sizes, each in a copy of an example
    "degree": (
        "design",
        "ppr_design.toml",
        [("degree = 7", "degree = 1000000")],  # 10⁶ functions: counted, never listed
        r"basis\[2\]\.degree: degree 1000000 in 1 joint\(s\) gives 999999 functions, more "
        r"than the 5000 a basis may have",
    ),
    "order": (
        "design",
        "ppr_design.toml",
        [('kind = "linear" ', 'kind = "trigonometric"\njoints = ["q3"]\norder = 100000000\n#')],
        r"basis\[1\]\.order: .* gives \d+ functions, more than the 5000 a basis may have",
    ),
    "Gauss-Legendre points": (  # one free joint (θ₃): the node count alone would pass
        "design",
        "ppr_design.toml",
        [
            ("upper = [1.0, 1.0,", "upper = [0.0, 0.0,"),
            ("points = 24", "points = 100000"),
        ],
        r"\[quadrature\]\.points: at most 1024 Gauss–Legendre nodes per joint",
    ),
    "joints": (
        "run",
        "three_link_circle.toml",
        [('joints = "RRR"', 'joints = "' + "R" * 300_000 + '"')],
        r"\[robot\]\.joints: at most 64 joints, got 300000",
    ),
    "check radius": (
        "check",
        "ppr_check.toml",
        [("radius = 0.05", "radius = 1e6")],
        r"\[check\]\.radius: .*100",
    ),
}


@pytest.mark.parametrize("size", list(SIZES))
def test_the_reported_sizes_are_one_line_at_once(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], size: str
) -> None:
    command, example, edits, pattern = SIZES[size]
    out = tmp_path / "out"
    file = replaced(tmp_path, example, edits)
    began = time.perf_counter()
    one_line_exit_2(capsys, [command, file, "--out", str(out)], pattern)
    assert time.perf_counter() - began < 2.0 and not out.exists()


def test_a_urdf_of_many_links_is_read_in_linear_time() -> None:
    """20 000 links beside a 3-joint chain: pairwise name checks would take minutes."""
    from repik.manipulators.urdf import load_urdf

    def joint(name: str, parent: str, child: str) -> str:
        return (
            f'<joint name="{name}" type="revolute"><parent link="{parent}"/>'
            f'<child link="{child}"/><origin xyz="0 0 1" rpy="0 0 0"/><axis xyz="0 0 1"/>'
            '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
        )

    links = "".join(f'<link name="l{i}"/>' for i in range(20_000))
    chain = joint("j1", "l0", "l1") + joint("j2", "l1", "l2") + joint("j3", "l2", "l3")
    began = time.perf_counter()
    text = f'<robot name="wide">{links}{chain}</robot>'
    arm = load_urdf(text, base="l0", tip="l3", task=["x", "y"])
    assert arm.n == 3 and time.perf_counter() - began < 5.0


def test_memory_error_is_one_line(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import repik.experiment

    def exhausted(*args: object) -> None:
        raise MemoryError

    monkeypatch.setattr(repik.experiment, "load_experiment", exhausted)
    one_line_exit_2(
        capsys, ["inspect", str(EXAMPLES / "ppr_square.toml")], "out of memory: the job is too"
    )


def test_library_warnings_stay_off_stderr_unless_debug(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import warnings

    import repik.experiment

    def noisy(*args: object) -> None:
        warnings.warn("overflow encountered in exp", RuntimeWarning, stacklevel=1)
        raise InputError("bad.toml: [path].speed: must be in [1e-06, 1000]")

    def show(message: object, category: type, *args: object, **kwargs: object) -> None:
        print(f"{category.__name__}: {message}", file=sys.stderr)  # as Python would

    monkeypatch.setattr(repik.experiment, "load_experiment", noisy)
    monkeypatch.setattr(warnings, "showwarning", show)
    argv = ["inspect", str(EXAMPLES / "ppr_square.toml")]
    with warnings.catch_warnings():
        warnings.simplefilter("always")  # what a user's Python does (pytest records them)
        one_line_exit_2(capsys, argv, r"^repik: error: bad\.toml: \[path\]\.speed")
        assert main(["--debug", *argv]) == 2
    assert "RuntimeWarning: overflow encountered in exp" in capsys.readouterr().err
