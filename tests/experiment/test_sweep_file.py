"""Sweep files: dotted keys into the base document, and one-line refusals before any task."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from repik.cli import main
from repik.errors import InputError
from repik.experiment.spec import parse_experiment
from repik.experiment.sweep_file import apply_overrides, load_sweep, point_id
from sweep_files import write_sweep

LOWER = [0.0, 0.0, -0.2617993877991494]
UPPER = [1.0, 1.0, 0.2617993877991494]


def test_a_grid_is_the_product_last_key_fastest(tmp_path: Path) -> None:
    spec = load_sweep(
        write_sweep(
            tmp_path, '[grid]\n"basis[2].degree" = [3, 5]\n"margin.epsilon" = [0.05, 0.1, 0.2]\n'
        )
    )
    assert spec.kind == "design" and spec.keys == ("basis[2].degree", "margin.epsilon")
    got = [(p.overrides["basis[2].degree"], p.overrides["margin.epsilon"]) for p in spec.points]
    assert got == [(3, 0.05), (3, 0.1), (3, 0.2), (5, 0.05), (5, 0.1), (5, 0.2)]
    second = spec.points[4]
    assert second.raw["basis"][1]["degree"] == 5 and second.raw["margin"]["epsilon"] == 0.1
    assert second.raw["basis"][0] == {"kind": "linear"}  # the other items as in the base
    assert len({p.id for p in spec.points}) == 6


def test_point_tables_and_ids_that_ignore_key_order(tmp_path: Path) -> None:
    body = (
        '[[point]]\n"margin.epsilon" = 0.1\n"quadrature.points" = 6\n'
        '[[point]]\n"quadrature.points" = 10\n'
    )
    spec = load_sweep(write_sweep(tmp_path, body))
    assert [p.overrides for p in spec.points] == [
        {"margin.epsilon": 0.1, "quadrature.points": 6},
        {"quadrature.points": 10},
    ]
    assert point_id({"a": 1, "b": [2]}) == point_id({"b": [2], "a": 1}) != point_id({"a": 2})


def test_half_width_is_the_box_about_its_centre() -> None:
    raw = {"region": {"lower": LOWER, "upper": UPPER}}
    one = apply_overrides(raw, {"region.half_width": 0.1})["region"]
    assert np.allclose(one["lower"], [0.4, 0.4, -0.1]) and np.allclose(
        one["upper"], [0.6, 0.6, 0.1]
    )
    each = apply_overrides(raw, {"region.half_width": [0.5, 0.25, 0.3]})["region"]
    assert np.allclose(each["lower"], [0.0, 0.25, -0.3]) and np.allclose(
        each["upper"], [1.0, 0.75, 0.3]
    )
    assert raw["region"]["lower"] == LOWER  # the base document is not changed


def test_a_missing_table_is_created_and_list_items_count_from_one() -> None:
    raw = {"basis": [{"kind": "linear"}, {"kind": "polynomial", "degree": 3}]}
    doc = apply_overrides(raw, {"basis[1].kind": "linear", "margin.epsilon": 0.2})
    assert doc["margin"] == {"epsilon": 0.2} and doc["basis"][0] == {"kind": "linear"}
    with pytest.raises(InputError, match=r"basis\[3\]: basis has items 1…2"):
        apply_overrides(raw, {"basis[3].degree": 4})
    with pytest.raises(InputError, match=r"basis\[0\]"):
        apply_overrides(raw, {"basis[0].degree": 4})


@pytest.mark.parametrize(
    ("body", "named"),
    [
        ('[grid]\n"margin.epsilonn" = [0.1]\n', '"margin.epsilonn"'),
        ('[grid]\n"margin.epsilon" = ["wide"]\n', '"margin.epsilon"'),
        ('[grid]\n"basis[4].degree" = [3]\n', '"basis[4].degree"'),
        ('[grid]\n"nosuch.key" = [1]\n', '"nosuch.key"'),
        ('[grid]\n"region.half_width" = [-0.1]\n', '"region.half_width"'),
        ('[grid]\n"region.half_width" = [[0.1, 0.2]]\n', '"region.half_width"'),
        ("[grid]\n", "grid: is empty"),
        ('[grid]\n"margin.epsilon" = []\n', '"margin.epsilon": must be a non-empty list'),
        ('[[point]]\n"margin.epsilon" = 0.1\n[[point]]\n"margin.epsilon" = 0.1\n', "repeats"),
        ('[grid]\n"margin.epsilon" = [0.1]\n[[point]]\n"margin.epsilon" = 0.1\n', "not both"),
        ('colour = "red"\n[grid]\n"margin.epsilon" = [0.1]\n', "unknown key 'colour'"),
    ],
)
def test_a_bad_sweep_exits_2_in_one_line_naming_the_key_and_writes_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], body: str, named: str
) -> None:
    sweep = write_sweep(tmp_path, body)
    out = tmp_path / "out"
    assert main(["sweep", str(sweep), "--out", str(out), "--workers", "1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert named in err and "sweep.toml" in err, err
    assert not out.exists()


def test_the_base_must_be_a_known_kind(tmp_path: Path) -> None:
    (tmp_path / "base.toml").write_text('[robot]\nkind = "ppr"\n')
    sweep = tmp_path / "s.toml"
    sweep.write_text('base = "base.toml"\n[grid]\n"robot.kind" = ["ppr"]\n')
    with pytest.raises(InputError, match="not a design"):
        load_sweep(sweep)


def test_a_sweep_over_the_circle_radius(tmp_path: Path) -> None:
    example = Path(__file__).resolve().parents[2] / "examples" / "three_link_circle.toml"
    (tmp_path / "run.toml").write_text(example.read_text(encoding="utf-8"))
    sweep = tmp_path / "sweep.toml"
    sweep.write_text('base = "run.toml"\n[grid]\n"path.radius" = [0.1, 0.25]\n')
    spec = load_sweep(sweep)
    assert spec.kind == "experiment"
    for point, radius in zip(spec.points, (0.1, 0.25), strict=True):
        circle = parse_experiment(point.raw).path
        assert circle.radius == pytest.approx(radius, rel=1e-14)
    sweep.write_text('base = "run.toml"\n[grid]\n"path.radius" = [0.1, -1.0]\n')
    with pytest.raises(InputError, match=r"path\.radius.*positive"):
        load_sweep(sweep)
