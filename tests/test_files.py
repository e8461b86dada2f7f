"""Writing output files: atomic, never through a symbolic link, one-line errors."""

from __future__ import annotations

import errno
import os
from pathlib import Path

import pytest

from repik.cli import main
from repik.errors import InputError
from repik.files import UMASK, write_file

ROOT = Path(__file__).resolve().parents[1]


def test_writes_text_and_bytes_with_the_usual_mode(tmp_path: Path) -> None:
    assert write_file(tmp_path / "a.txt", "π = 3.14\n").read_text(encoding="utf-8") == "π = 3.14\n"
    assert write_file(tmp_path / "b.bin", b"\x00\x01").read_bytes() == b"\x00\x01"
    assert (tmp_path / "a.txt").stat().st_mode & 0o777 == 0o666 & ~UMASK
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
