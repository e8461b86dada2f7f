"""Input files read within bounds, output files written whole and never through a link,
and every failure of the CLI in one line."""

from __future__ import annotations

import errno
import json
import os
import re
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest

from repik.cli import main
from repik.errors import InputError
from repik.files import (
    CAP_VARIABLE,
    INPUT_CAPS,
    MIB,
    FileReadError,
    read_input,
    write_file,
)

ROOT = Path(__file__).resolve().parents[1]


def test_writes_text_and_bytes_with_the_usual_mode(tmp_path: Path) -> None:
    assert write_file(tmp_path / "a.txt", "π = 3.14\n").read_text(encoding="utf-8") == "π = 3.14\n"
    assert write_file(tmp_path / "b.bin", b"\x00\x01").read_bytes() == b"\x00\x01"
    mask = os.umask(0o022)  # read here, independently of repik.files
    os.umask(mask)
    assert (tmp_path / "a.txt").stat().st_mode & 0o777 == 0o666 & ~mask
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt", "b.bin"]


def test_a_symlink_at_the_name_is_replaced_not_followed(tmp_path: Path) -> None:
    outside = tmp_path / "precious.txt"
    outside.write_text("the user's data\n")
    link = tmp_path / "out" / "results.json"
    link.parent.mkdir()
    link.symlink_to(outside)
    write_file(link, "{}\n")
    assert outside.read_text() == "the user's data\n"
    assert not link.is_symlink() and link.read_text() == "{}\n"


def test_a_failed_write_keeps_the_old_file_and_leaves_nothing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    target = tmp_path / "results.json"
    target.write_text("old\n")

    def full(*args: object) -> None:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(os, "replace", full)
    with pytest.raises(InputError, match=r"results\.json: cannot write there \(No space left"):
        write_file(target, "new\n")
    assert target.read_text() == "old\n" and [p.name for p in tmp_path.iterdir()] == [target.name]


def test_an_interrupted_write_leaves_nothing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def interrupt(*args: object) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "replace", interrupt)
    with pytest.raises(KeyboardInterrupt):
        write_file(tmp_path / "results.json", "new\n")
    assert list(tmp_path.iterdir()) == []


def test_a_missing_folder_is_one_line(tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r"nowhere/x\.json: cannot write there"):
        write_file(tmp_path / "nowhere" / "x.json", "{}")


def test_repik_run_does_not_write_through_a_planted_link(tmp_path: Path) -> None:
    """The issue's case: a repik-marked folder whose results.json links to a user's file."""
    out = tmp_path / "out"
    args = ["run", str(ROOT / "examples" / "ppr_square.toml"), "--out", str(out), "--quiet"]
    assert main([*args, "--no-figures"]) == 0
    precious = tmp_path / "precious.txt"
    precious.write_text("the user's data\n")
    (out / "results.json").unlink()
    (out / "results.json").symlink_to(precious)
    assert main([*args, "--no-figures"]) == 0
    assert precious.read_text() == "the user's data\n"
    assert not (out / "results.json").is_symlink()


# --- reading ----------------------------------------------------------------------------


def test_reads_a_regular_file(tmp_path: Path) -> None:
    path = tmp_path / "a.toml"
    path.write_bytes(b"x = 1\n")
    assert read_input(path, "TOML") == b"x = 1\n"


@pytest.mark.parametrize("kind", ["fifo", "device", "folder"])
def test_strange_files_are_refused_before_they_are_read(tmp_path: Path, kind: str) -> None:
    if kind == "fifo":
        path, what = tmp_path / "pipe.toml", "a named pipe"
        os.mkfifo(path)  # opening it for reading would wait for a writer forever
    elif kind == "device":
        path, what = Path("/dev/zero"), "a character device"  # endless
    else:
        path, what = tmp_path, "a folder"
    with pytest.raises(FileReadError, match=f"cannot read the file: it is {what}"):
        read_input(path, "design")


def test_the_cap_and_the_variable_that_raises_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "big.toml"
    path.write_bytes(b"#" * (INPUT_CAPS["TOML"] * MIB + 1))
    with pytest.raises(FileReadError, match=r"larger than the 4 MiB cap for TOML files"):
        read_input(path, "TOML")
    monkeypatch.setenv(CAP_VARIABLE, "5")
    assert len(read_input(path, "TOML")) == INPUT_CAPS["TOML"] * MIB + 1
    monkeypatch.setenv(CAP_VARIABLE, "lots")
    with pytest.raises(InputError, match="REPIK_MAX_INPUT_MIB='lots': must be a whole number"):
        read_input(path, "TOML")


def one_line_exit_2(capsys: pytest.CaptureFixture[str], argv: list[str], pattern: str) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    assert re.search(pattern, err), err


def test_cli_strange_inputs_are_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    os.mkfifo(tmp_path / "pipe.toml")
    out = tmp_path / "out"
    one_line_exit_2(
        capsys,
        ["run", str(tmp_path / "pipe.toml"), "--out", str(out)],
        "pipe.toml: cannot read the file: it is a named pipe",
    )
    one_line_exit_2(capsys, ["check", "/dev/urandom"], "a character device")
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100_000 + "]" * 100_000)
    experiment = (ROOT / "examples" / "ppr_square.toml").read_text(encoding="utf-8")
    experiment += f'\n[[control]]\nname = "d"\ninverse = "design"\nfile = "{deep}"\n'
    (tmp_path / "e.toml").write_text(experiment, encoding="utf-8")
    one_line_exit_2(
        capsys,
        ["run", str(tmp_path / "e.toml"), "--out", str(out)],
        "deep.json: not a design file \\(JSON nested too deeply\\)",
    )
    nested = tmp_path / "nested.toml"
    nested.write_text("x = " + "[" * 5000 + "]" * 5000 + "\n")
    one_line_exit_2(capsys, ["run", str(nested), "--out", str(out)], "nested")
    assert not out.exists()


def test_deep_expressions_are_refused_naming_the_key(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text = (ROOT / "examples" / "three_link_circle.toml").read_text(encoding="utf-8")
    for expression in ("q1*" * 600 + "q1", "-" * 1990 + "q1"):
        path = tmp_path / "deep.toml"
        path.write_text(text.replace('h = "q1 + q2 + q3"', f'h = "{expression}"'))
        argv = ["run", str(path), "--out", str(tmp_path / "o")]
        one_line_exit_2(capsys, argv, r"control\[3\]\.h: expression .*deeper than 100 levels")


def test_an_internal_error_is_one_line_with_a_hint(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import repik.experiment

    def broken(*args: object) -> None:
        raise ZeroDivisionError("x" * 10_000)

    monkeypatch.setattr(repik.experiment, "load_experiment", broken)
    assert main(["run", str(ROOT / "examples" / "ppr_square.toml")]) == 1
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert err.startswith("repik: internal error: ZeroDivisionError: xxx")
    assert "more characters" in err and len(err) < 600
    assert main(["--debug", "run", str(ROOT / "examples" / "ppr_square.toml")]) == 1
    assert "Traceback" in capsys.readouterr().err


def test_sizes_are_bounded_before_any_work(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text = (ROOT / "examples" / "three_link_circle.toml").read_text(encoding="utf-8")
    cases = [
        ("cycles = 3", "cycles = 1000000000", r"\[path\]\.cycles: must be at most 10000"),
        ("speed = 1.0", "speed = 1e300", r"speed: must be in \[1e-06, 1000\]"),
        (
            'method = "DOP853"\nrtol = 1e-12\natol = 1e-12',
            'method = "rk4"\nsteps_per_cycle = 100000000000',
            "steps_per_cycle: must be at most 1000000",
        ),
    ]
    for old, new, pattern in cases:
        assert old in text
        (tmp_path / "big.toml").write_text(text.replace(old, new), encoding="utf-8")
        one_line_exit_2(
            capsys, ["run", str(tmp_path / "big.toml"), "--out", str(tmp_path / "o")], pattern
        )
    example = str(ROOT / "examples" / "three_link_circle.toml")
    for argv, pattern in [
        (["--starts", "1000000000"], r"--starts must be in 1…10000000"),
        (["--starts", "10", "--seed", "-1"], r"--seed must be in 0…"),
        (["--starts", "10", "--cycles", "0"], r"--cycles must be in 1…10000"),
        (["--starts", "10000000"], r"= 3e\+10 steps per control.*--force-large"),
    ]:
        one_line_exit_2(capsys, ["drift", example, *argv, "--out", str(tmp_path / "d")], pattern)
    assert not (tmp_path / "o").exists() and not (tmp_path / "d").exists()


def test_box_with_one_number_as_the_readme_writes_it(tmp_path: Path) -> None:
    example = str(ROOT / "examples" / "three_link_circle.toml")
    argv = ["drift", example, "--starts", "8", "--cycles", "1", "--box", "0.05", "--quiet"]
    assert main([*argv, "--no-figures", "--out", str(tmp_path / "d")]) == 0
    starts = np.load(tmp_path / "d" / "drift.npz")["starts"]
    q0 = np.array([0.2, 1.0, 0.8])
    assert np.all(np.abs(starts - q0) <= 0.05)


@pytest.fixture(scope="module")
def one_cycle_square(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """ppr_square.toml over one cycle: what is written, not how long it runs, is tested."""
    text = (ROOT / "examples" / "ppr_square.toml").read_text(encoding="utf-8")
    assert "cycles = 5" in text
    file = tmp_path_factory.mktemp("square") / "ppr_square.toml"
    file.write_text(text.replace("cycles = 5", "cycles = 1"), encoding="utf-8")
    return file


@pytest.mark.parametrize("failure", [KeyboardInterrupt, OSError, ZeroDivisionError])
def test_a_command_that_fails_while_writing_leaves_the_old_output(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    failure: type[BaseException],
    one_cycle_square: Path,
) -> None:
    import repik.report.figures_run

    example = str(one_cycle_square)
    out = tmp_path / "out"
    assert main(["run", example, "--out", str(out), "--quiet", "--no-figures"]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}

    def broken(*args: object, **kwargs: object) -> None:
        raise failure(28, "No space left on device") if failure is OSError else failure()

    monkeypatch.setattr(repik.report.figures_run, "run_figures", broken)
    status = main(["run", example, "--out", str(out), "--quiet"])
    assert status == {KeyboardInterrupt: 130, OSError: 2, ZeroDivisionError: 1}[failure]
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # no staging folder left
    fresh = tmp_path / "fresh"
    assert main(["run", example, "--out", str(fresh), "--quiet"]) != 0
    assert not fresh.exists()


def test_ctrl_c_ends_a_run_with_one_line_and_nothing_written(tmp_path: Path) -> None:
    """SIGINT to a running ``repik run`` (the Panda's five adaptive cycles take seconds):
    exit 130, "repik: interrupted", no output folder and no staging folder."""
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "out"
    command = [
        sys.executable,
        "-m",
        "repik.cli",
        "run",
        str(ROOT / "examples" / "panda_circle.toml"),
        "--out",
        str(out),
    ]
    process = subprocess.Popen(
        command, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True
    )
    try:
        assert process.stderr is not None
        for line in process.stderr:  # wait until it is simulating
            if "simulating" in line:
                break
        time.sleep(0.5)
        process.send_signal(signal.SIGINT)
        _, err = process.communicate(timeout=60)
    finally:
        process.kill()
    assert process.returncode == 130, err
    assert err.strip().splitlines()[-1] == "repik: interrupted" and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


def test_a_drift_map_larger_than_free_memory_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import repik.limits

    monkeypatch.setattr(repik.limits, "free_memory", lambda: 2**20)  # 1 MiB free
    example = str(ROOT / "examples" / "three_link_circle.toml")
    argv = ["drift", example, "--starts", "10000", "--out", str(tmp_path / "d")]
    # 32 B × 10⁴ starts × ((3 + 3) cycles × 3 joints + 5 measures × 3 cycles) × 3 controls
    # = 32 MB, and a chunk's recorded states 2 × 256 starts × 8 B × 3 × 3001 = 37 MB
    one_line_exit_2(capsys, argv, r"10000 starts would need about 65 MiB of memory, more than")
    assert not (tmp_path / "d").exists()


def test_a_design_larger_than_free_memory_is_refused_before_any_work(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import repik.limits

    monkeypatch.setattr(repik.limits, "free_memory", lambda: 2**20)  # 1 MiB free
    example = str(ROOT / "examples" / "panda_design.toml")
    argv = ["design", example, "--out", str(tmp_path / "d")]
    # 3 × 8 B × 16384 nodes × 119 functions × (7 + 6 + 1) = 655 MB
    one_line_exit_2(capsys, argv, r"at 16384 nodes would need about 625 MiB .*--force-large")
    assert not (tmp_path / "d").exists()


def test_out_as_a_link_to_another_file_system(tmp_path: Path) -> None:
    """The staging folder goes where the link points, so the moves are renames there."""
    elsewhere = Path("/dev/shm") if Path("/dev/shm").is_dir() else tmp_path / "elsewhere"
    real = Path(tempfile.mkdtemp(dir=elsewhere)) / "out"
    try:
        link = tmp_path / "link"
        link.symlink_to(real)
        example = str(ROOT / "examples" / "ppr_check.toml")
        assert main(["check", example, "--out", str(link), "--quiet", "--no-figures"]) == 0
        assert sorted(p.name for p in real.iterdir()) == [".repik-output", "results.json"]
    finally:
        shutil.rmtree(real.parent, ignore_errors=True)


def test_nothing_moves_when_a_name_is_taken(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    example = str(ROOT / "examples" / "ppr_check.toml")
    ours = tmp_path / "ours"
    assert main(["check", example, "--out", str(ours), "--quiet"]) == 0
    (ours / "results.json").unlink()
    (ours / "results.json").mkdir()  # a folder where a file goes
    before = sorted(p.name for p in ours.iterdir())
    argv = ["check", example, "--out", str(ours), "--quiet"]
    one_line_exit_2(capsys, argv, "results.json there is a folder")
    assert sorted(p.name for p in ours.iterdir()) == before
    users = tmp_path / "users"
    users.mkdir()
    (users / "results.json").write_text("my precious notes\n")
    argv = ["check", example, "--out", str(users), "--force", "--no-figures", "--quiet"]
    one_line_exit_2(capsys, argv, "results.json already exists in this folder")
    assert (users / "results.json").read_text() == "my precious notes\n"
    assert sorted(p.name for p in users.iterdir()) == ["results.json"]


def test_every_control_failing_still_writes_the_results(tmp_path: Path) -> None:
    text = (ROOT / "examples" / "three_link_circle.toml").read_text(encoding="utf-8")
    head = text.split("[[control]]")[0]
    control = (
        '[[control]]\nname = "bad"\ninverse = "augmented"\nh = "q1 + q2 + q3 + sqrt(0.33 - q1)"\n'
    )
    (tmp_path / "e.toml").write_text(head + control, encoding="utf-8")
    out = tmp_path / "out"
    assert main(["run", str(tmp_path / "e.toml"), "--out", str(out), "--quiet"]) == 3
    controls = json.loads((out / "results.json").read_text())["controls"]
    assert controls["bad"]["error"].startswith("control 'bad': algorithmic singularity")
