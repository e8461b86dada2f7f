"""``design.json`` (``repik.experiment.design_store``): the sealed document, the round
trip to a :class:`DesignedInverse`, the checks that refuse a corrupt file or another
robot, and the robot table that outlives the working directory."""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from repik import __version__
from repik.design.designed import DesignedInverse
from repik.experiment.design_document import design_document
from repik.experiment.design_file import DesignRun, parse_design_spec, run_design
from repik.experiment.design_store import (
    FORMAT,
    VERSION,
    DesignFileError,
    check_same_robot,
    load_design,
    robot_table,
    save_design,
    seal,
)
from repik.manipulators.planar import PlanarChain, ppr_arm

W = math.pi / 12


def ppr_like(link: float) -> PlanarChain:
    """The PPR arm as a planar chain (planar.py's docstring), with link length ``link``."""
    return PlanarChain("PPR", [0.0, 0.0, link], offsets=[0.0, math.pi / 2, -math.pi / 2])


@pytest.fixture(scope="module")
def run() -> DesignRun:
    data = {
        "robot": {"kind": "ppr"},
        "region": {"lower": [0.0, 0.0, -W], "upper": [0.0, 0.0, W]},
        "basis": [{"kind": "linear"}, {"kind": "polynomial", "joints": ["q3"], "degree": 3}],
        "quadrature": {"rule": "gauss-legendre", "points": 10},
        "verify": {"cycles": 1, "radius": 0.05},
        "figures": {"sweep": False},
    }
    return run_design(parse_design_spec(data, "tiny.toml"))


@pytest.fixture(scope="module")
def document(run: DesignRun) -> dict[str, Any]:
    return design_document(run)


@pytest.fixture
def saved(tmp_path: Path, document: dict[str, Any]) -> Path:
    return save_design(document, tmp_path / "design.json")


def _rewrite(path: Path, document: dict[str, Any]) -> None:
    """Write ``document`` as is: no new seal, as a hand edit would."""
    path.write_text(json.dumps(document, indent=2), encoding="utf-8")


def _refused(path: Path, *words: str, manipulator: Any = None) -> str:
    with pytest.raises(DesignFileError) as info:
        load_design(path, manipulator)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"{path}: "), message
    for word in words:
        assert word in message, (word, message)
    return message


# --- the document ----------------------------------------------------------------------


def test_the_document_holds_the_documented_keys(run: DesignRun, document: dict[str, Any]) -> None:
    for key in (
        "format",
        "version",
        "repik_version",
        "robot",
        "region",
        "desired",
        "basis",
        "coefficients",
        "cost",
        "margin",
        "baselines",
        "lbc_residual",
        "drift",
        "sha256",
    ):
        assert key in document, key
    assert (document["format"], document["version"]) == (FORMAT, VERSION) == ("repik-design", 1)
    assert document["repik_version"] == __version__
    assert document["robot"] == {"kind": "ppr"}
    assert document["region"] == {"lower": [0.0, 0.0, -W], "upper": [0.0, 0.0, W]}
    assert document["desired"] == {"inverse": "pseudoinverse"}
    assert document["basis"] == list(run.spec.families)
    assert document["cost"] == run.result.cost
    assert document["margin"] == run.result.margin.certified == document["margins"]["certified"]
    assert document["margins"]["observed_min"] == run.result.margin.observed_min
    coefficients = np.array(document["coefficients"])
    assert coefficients.shape == (5, 1)
    np.testing.assert_array_equal(coefficients, run.result.coefficients)
    verification = run.result.verification
    assert verification is not None and verification.drift is not None
    assert document["lbc_residual"] == verification.lbc_residual
    assert document["drift"] == verification.drift.tolist() and len(document["drift"]) == 1
    assert max(document["drift"]) < 1e-9


def test_baselines_map_names_to_costs_or_null(document: dict[str, Any], saved: Path) -> None:
    baselines = json.loads(saved.read_text(encoding="utf-8"))["baselines"]
    assert baselines == document["baselines"] and baselines
    assert all(v is None or (isinstance(v, float) and v > 0) for v in baselines.values())
    # Locking d₁ leaves no way to move along x at θ₃ = 0: singular in the region.
    assert baselines["lock d1"] is None
    best = baselines["best constant gradient"]
    assert best is not None and document["cost"] <= best


def test_the_seal_is_the_sha256_of_the_canonical_document(document: dict[str, Any]) -> None:
    body = {k: v for k, v in document.items() if k != "sha256"}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=False)
    assert document["sha256"] == hashlib.sha256(text.encode("utf-8")).hexdigest()
    resealed = seal({k: v for k, v in body.items() if k not in ("format", "version")})
    assert resealed == document


def test_save_writes_json_at_full_precision(document: dict[str, Any], saved: Path) -> None:
    text = saved.read_text(encoding="utf-8")
    assert text.endswith("}\n")
    assert json.loads(text) == document


# --- the round trip --------------------------------------------------------------------


def test_round_trip_gives_the_same_inverse(run: DesignRun, saved: Path) -> None:
    loaded = load_design(saved)
    assert isinstance(loaded.inverse, DesignedInverse)
    assert loaded.source == str(saved) and loaded.manipulator.name == "ppr"
    np.testing.assert_array_equal(loaded.region.lower, run.spec.region.lower)
    np.testing.assert_array_equal(loaded.inverse.coefficients, run.result.coefficients)
    rng = np.random.default_rng(11)
    q = rng.uniform([-1.0, -1.0, -0.4], [1.0, 1.0, 0.4], size=(64, 3))
    G_saved, G_memory = loaded.inverse(q), run.result.inverse(q)
    assert G_saved.shape == (64, 3, 2)
    np.testing.assert_allclose(G_saved, G_memory, rtol=0, atol=1e-14)
    # And it is a generalized inverse: J G = I.
    J = loaded.manipulator.jacobian(q)
    np.testing.assert_allclose(J @ G_saved, np.broadcast_to(np.eye(2), (64, 2, 2)), atol=1e-12)


def test_loading_for_the_same_robot_uses_that_robot(saved: Path) -> None:
    same = ppr_like(1.0)  # the PPR arm, another object
    loaded = load_design(saved, same)
    assert loaded.manipulator is same and loaded.inverse.manipulator is same


# --- corrupt and foreign files ---------------------------------------------------------


def test_a_changed_coefficient_breaks_the_seal(document: dict[str, Any], saved: Path) -> None:
    edited = json.loads(saved.read_text(encoding="utf-8"))
    edited["coefficients"][2][0] *= 1 + 1e-12
    _rewrite(saved, edited)
    _refused(saved, "sha256 does not match")


def test_a_changed_cost_breaks_the_seal(saved: Path) -> None:
    edited = json.loads(saved.read_text(encoding="utf-8"))
    edited["cost"] = 0.0
    _rewrite(saved, edited)
    _refused(saved, "sha256")


def test_a_truncated_file_is_refused(saved: Path) -> None:
    text = saved.read_text(encoding="utf-8")
    saved.write_text(text[: len(text) // 2], encoding="utf-8")
    _refused(saved, "not a design file", "invalid JSON")


def test_a_shortened_coefficient_list_breaks_the_seal(saved: Path) -> None:
    edited = json.loads(saved.read_text(encoding="utf-8"))
    edited["coefficients"] = edited["coefficients"][:-1]
    _rewrite(saved, edited)
    _refused(saved, "sha256")


def test_a_removed_key_is_refused(saved: Path) -> None:
    edited = json.loads(saved.read_text(encoding="utf-8"))
    del edited["coefficients"]
    _rewrite(saved, edited)
    _refused(saved, "missing coefficients")


def test_a_removed_optional_key_breaks_the_seal(saved: Path) -> None:
    edited = json.loads(saved.read_text(encoding="utf-8"))
    del edited["labels"]
    _rewrite(saved, edited)
    _refused(saved, "sha256")


def test_a_resealed_document_with_wrong_shapes_is_refused(
    document: dict[str, Any], tmp_path: Path
) -> None:
    body = {k: v for k, v in document.items() if k not in ("format", "version", "sha256")}
    body["coefficients"] = body["coefficients"][:-1]
    path = save_design(seal(body), tmp_path / "short.json")
    _refused(path, "corrupt design file", "(5, 1)")


def test_a_resealed_document_whose_terms_differ_is_refused(
    document: dict[str, Any], tmp_path: Path
) -> None:
    body = {k: v for k, v in document.items() if k not in ("format", "version", "sha256")}
    body["basis"] = [{"kind": "linear"}, {"kind": "polynomial", "joints": ["q3"], "degree": 2}]
    body["coefficients"] = body["coefficients"][:4]
    path = save_design(seal(body), tmp_path / "terms.json")
    _refused(path, "expands differently")


@pytest.mark.parametrize(
    ("content", "words"),
    [
        (b'{"format": "repik-results", "version": 1}', ('no "format": "repik-design"',)),
        (b"[1, 2, 3]", ("not a design file",)),
        (b'{"format": "repik-design", "version": 2}', ("version 2", "version 1")),
        (b'{"format": "repik-design"}', ("version None",)),
        (b'{"format": "repik-design", "version": 1}', ("missing", "coefficients", "sha256")),
        (b"cost = 1.0\n", ("invalid JSON",)),
        (b"", ("invalid JSON",)),
        (b'{"format": "repik-d\xe9sign"}', ("not UTF-8",)),
        (b"\xff\xfe{\x00}\x00", ("not UTF-8",)),
    ],
)
def test_files_that_are_not_designs(tmp_path: Path, content: bytes, words: tuple[str]) -> None:
    path = tmp_path / "d.json"
    path.write_bytes(content)
    _refused(path, *words)


def test_reformatting_keeps_the_seal(saved: Path) -> None:
    """The seal is over the content, not the bytes: key order and layout are free."""
    document = json.loads(saved.read_text(encoding="utf-8"))
    saved.write_text(json.dumps(dict(reversed(document.items()))), encoding="utf-8")
    assert load_design(saved).document == document


@pytest.mark.parametrize("number", ["NaN", "Infinity", "-Infinity", "1e999"])
def test_a_non_finite_number_is_refused_in_one_line(saved: Path, number: str) -> None:
    """Python's json reads NaN, Infinity and overflowing literals; the checksum (JSON
    without them) must not turn such a hand edit into a ValueError and a traceback."""
    edited = json.loads(saved.read_text(encoding="utf-8"))
    text = json.dumps({**edited, "cost": "@"}).replace('"@"', number)
    saved.write_text(text, encoding="utf-8")
    _refused(saved)


def test_a_missing_file(tmp_path: Path) -> None:
    _refused(tmp_path / "absent.json", "cannot read the file")


def test_a_folder_is_not_a_file(tmp_path: Path) -> None:
    _refused(tmp_path, "cannot read the file")


# --- the same robot --------------------------------------------------------------------


def test_a_ppr_design_is_refused_for_a_three_link_arm(saved: Path) -> None:
    rrr = PlanarChain("RRR", [1.0, 1.0, 1.0])
    message = _refused(saved, "different robot", "ppr", "planar-RRR", manipulator=rrr)
    assert "f(q)" in message


def test_a_ppr_design_is_refused_for_other_link_lengths(saved: Path) -> None:
    longer = ppr_like(1.5)
    _refused(saved, "different robot", manipulator=longer)


def test_a_ppr_design_is_refused_for_another_number_of_joints(saved: Path) -> None:
    rrrr = PlanarChain("RRRR", [1.0, 1.0, 1.0, 1.0])
    _refused(saved, "n = 3", "n = 4", manipulator=rrrr)


def test_check_same_robot_directly(run: DesignRun) -> None:
    region = run.spec.region
    same = ppr_like(1.0)
    check_same_robot(ppr_arm(), same, region, "x.json")  # passes: the same map
    pose = PlanarChain("RRRR", [1.0, 1.0, 1.0, 1.0], task="pose")
    with pytest.raises(DesignFileError, match=r"^x\.json: designed for ppr \(n = 3, m = 2\)"):
        check_same_robot(ppr_arm(), pose, region, "x.json")
    # The same joints and lengths with the link pointing the other way.
    mirrored = PlanarChain("PPR", [0.0, 0.0, 1.0], offsets=[0.0, math.pi / 2, math.pi / 2])
    with pytest.raises(DesignFileError, match="different robot"):
        check_same_robot(ppr_arm(), mirrored, region, "x.json")


# --- the robot table -------------------------------------------------------------------


def test_robot_table_makes_a_urdf_file_absolute(tmp_path: Path) -> None:
    raw = {"kind": "urdf", "file": "arms/panda.urdf", "base": "b", "tip": "t"}
    table = robot_table(raw, tmp_path)
    assert table == {**raw, "file": str((tmp_path / "arms" / "panda.urdf").resolve())}
    assert Path(table["file"]).is_absolute()
    assert raw["file"] == "arms/panda.urdf"  # the input is left alone


def test_robot_table_is_relative_to_the_working_directory_without_a_folder(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    table = robot_table({"kind": "urdf", "file": "../x/arm.urdf"}, None)
    assert table["file"] == str((tmp_path.parent / "x" / "arm.urdf").resolve())


def test_robot_table_leaves_absolute_files_and_other_robots_alone(tmp_path: Path) -> None:
    absolute = str(tmp_path / "arm.urdf")
    assert robot_table({"kind": "urdf", "file": absolute}, Path("/elsewhere"))["file"] == absolute
    planar = {"kind": "planar", "joints": "RRR", "lengths": [1.0, 1.0, 1.0]}
    assert robot_table(planar, tmp_path) == planar
    assert robot_table({"kind": "ppr"}, None) == {"kind": "ppr"}
