"""Design files (``repik.experiment.design_file``): every section parses, every bad input
names its key in one line, the sweep's prefixes, and a tiny PPR design against method 1's
closed form (eq. (28): ``π/24 − 1/8`` per unit area of ``d₁, d₂``)."""

from __future__ import annotations

import copy
import itertools
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from scipy.integrate import quad

from repik.experiment.design_file import (
    DesignRun,
    load_design_spec,
    parse_design_spec,
    run_design,
    sweep_families,
)
from repik.experiment.fields import ExperimentError
from repik.inverses.pseudoinverse import Pseudoinverse
from repik.manipulators.planar import PlanarChain

W = math.pi / 12  # the paper's θ₃ half-width
CLOSED_FORM = math.pi / 24 - 1 / 8  # method 1's optimum over θ₃ ∈ [−π/12, π/12]


def tiny_ppr(**sections: Any) -> dict[str, Any]:
    """The PPR arm with d₁ = d₂ = 0 fixed, θ₃ ∈ ±π/12, linear + Legendre(θ₃) ≤ 3."""
    data: dict[str, Any] = {
        "robot": {"kind": "ppr"},
        "region": {"lower": [0.0, 0.0, -W], "upper": [0.0, 0.0, W]},
        "basis": [{"kind": "linear"}, {"kind": "polynomial", "joints": ["q3"], "degree": 3}],
        "quadrature": {"rule": "gauss-legendre", "points": 10},
        "verify": {"simulate": False},
        "figures": {"sweep": False},
    }
    data.update(sections)
    return data


@pytest.fixture(scope="module")
def swept() -> DesignRun:
    return run_design(parse_design_spec(tiny_ppr(figures={"sweep": True}), "tiny.toml"))


# --- parsing ---------------------------------------------------------------------------


def test_every_section_parses_into_what_it_builds() -> None:
    data = tiny_ppr(
        desired={"inverse": "weighted_pseudoinverse", "weights": [1.0, 2.0, 3.0]},
        margin={
            "epsilon": 0.05,
            "safety_lower": [-0.1, -0.1, -0.3],
            "safety_upper": [0.1, 0.1, 0.3],
        },
        quadrature={"rule": "sobol", "points": 64, "seed": 7},
        optimiser={"starts": 3},
        verify={
            "start": [0.0, 0.0, 0.1],
            "radius": 0.02,
            "cycles": 2,
            "lbc_samples": 16,
            "baselines": False,
            "simulate": False,
        },
        pde={"depends_on": ["q3"]},
        figures={"through": [0.0, 0.0, 0.05], "sweep": False},
    )
    spec = parse_design_spec(data, "all.toml", folder="/somewhere")
    assert spec.manipulator.name == "ppr" and spec.source == "all.toml"
    assert spec.folder == Path("/somewhere")
    np.testing.assert_array_equal(spec.region.lower, [0.0, 0.0, -W])
    np.testing.assert_array_equal(spec.region.upper, [0.0, 0.0, W])
    assert spec.desired.name == "weighted_pseudoinverse"
    assert spec.families == tuple(data["basis"])
    assert spec.epsilon == 0.05
    assert spec.safety_region is not None
    np.testing.assert_array_equal(spec.safety_region.upper, [0.1, 0.1, 0.3])
    assert (spec.rule, spec.points, spec.seed, spec.starts) == ("sobol", 64, 7, 3)
    v = spec.verify
    np.testing.assert_array_equal(v.start, [0.0, 0.0, 0.1])
    assert (v.radius, v.cycles, v.lbc_samples, v.baselines, v.simulate) == (
        0.02,
        2,
        16,
        False,
        False,
    )
    assert spec.depends_on == ("q3",)
    np.testing.assert_array_equal(spec.through, [0.0, 0.0, 0.05])
    assert spec.sweep is False
    assert spec.raw == data and spec.raw is not data


def test_defaults_of_the_optional_sections() -> None:
    data = tiny_ppr()
    for key in ("quadrature", "verify", "figures"):
        del data[key]
    spec = parse_design_spec(data)
    assert isinstance(spec.desired, Pseudoinverse)
    assert spec.epsilon == 0.0 and spec.safety_region is None
    assert (spec.rule, spec.points, spec.seed, spec.starts) == ("auto", None, 0, 2)
    assert spec.verify.start is None and spec.verify.simulate and spec.verify.baselines
    assert spec.depends_on is None and spec.sweep is True
    # Without [figures].through or [verify].start the surface goes through the centre.
    np.testing.assert_array_equal(spec.through, [0.0, 0.0, 0.0])
    assert spec.source == "<dict>" and spec.folder is None


def test_through_defaults_to_the_verification_start() -> None:
    spec = parse_design_spec(tiny_ppr(verify={"start": [0.0, 0.0, 0.2]}))
    np.testing.assert_array_equal(spec.through, [0.0, 0.0, 0.2])


def test_the_examples_parse() -> None:
    root = Path(__file__).resolve().parents[2] / "examples"
    ppr = load_design_spec(root / "ppr_design.toml")
    assert ppr.manipulator.name == "ppr" and ppr.depends_on == ("q3",) and ppr.epsilon == 0.05
    panda = load_design_spec(root / "panda_design.toml")
    assert (panda.manipulator.n, panda.manipulator.m) == (7, 6) and panda.rule == "sobol"


RRRR = {"kind": "planar", "joints": "RRRR", "lengths": [1.0, 1.0, 1.0, 1.0]}


def _tensor_too_large(data: dict[str, Any]) -> None:
    """Two free joints at 3000 Gauss–Legendre points each: 9·10⁶ nodes, counted first."""
    data["region"] = {"lower": [0.0, 0.0, -W], "upper": [0.0, 0.1, W]}
    data["quadrature"] = {"rule": "gauss-legendre", "points": 3000}


def _set(path: str, value: Any) -> Any:
    """An edit of the tiny file: ``section.key = value`` (``section`` alone replaces it)."""

    def edit(data: dict[str, Any]) -> None:
        section, _, key = path.partition(".")
        if key:
            data.setdefault(section, {})[key] = value
        elif value is None:
            del data[section]
        else:
            data[section] = value

    return edit


def _append_basis(family: dict[str, Any]) -> Any:
    return lambda data: data["basis"].append(family)


def _r2_pde(data: dict[str, Any]) -> None:
    data.update(
        robot=RRRR,
        region={"lower": [0.0] * 4, "upper": [0.1] * 4},
        basis=[{"kind": "linear"}],
        pde={"depends_on": ["q3"]},
    )


BAD = [
    # (edit, key named, further words the line must hold)
    (_set("colour", {}), "[colour]", ("unknown section", "region", "verify", "figures")),
    (_set("region.middle", [0, 0, 0]), "[region].middle", ("valid keys: kind, lower, upper",)),
    (_set("region", None), "[region]", ("missing",)),
    (_set("region.lower", [0.0, 0.0]), "[region].lower", ("3 numbers", "got 2")),
    (_set("region.upper", [[0.0], [0.0], [W]]), "[region].upper", ("shape (3, 1)",)),
    (_set("region.upper", [0.0, 0.0, "pi"]), "[region].upper", ("numbers",)),
    (_set("region.upper", [0.0, -1.0, W]), "[region].upper", ("below lower", "d2")),
    (_set("margin.epsilon", 1.0), "[margin].epsilon", ("[0, 1)",)),
    (_set("margin.epsilon", -0.01), "[margin].epsilon", ("[0, 1)",)),
    (_set("margin.epsilon", "small"), "[margin].epsilon", ("number",)),
    (_set("margin.eps", 0.1), "[margin].eps", ("epsilon", "safety_lower", "safety_upper")),
    (_set("margin.safety_lower", [0.0, 0.0, -0.3]), "[margin].safety_upper", ("missing",)),
    (
        _set("margin", {"safety_lower": [0.0, 0.0, -0.1], "safety_upper": [0.0, 0.0, 0.3]}),
        "[margin].safety_lower",
        ("must contain [region]",),
    ),
    (
        _set("margin", {"safety_lower": [0.0, 0.0, -0.3], "safety_upper": [0.0, 0.0, 0.2]}),
        "[margin]",
        ("must contain [region]",),
    ),
    (
        _set("margin", {"safety_lower": [0.0, 0.0, 0.3], "safety_upper": [0.0, 0.0, -0.3]}),
        "[margin].safety_upper",
        ("below safety_lower",),
    ),
    (_append_basis({"kind": "spline"}), "[[basis]]", ("'spline'", "linear", "polynomial")),
    (_append_basis({"joints": ["q3"]}), "[[basis]]", ("kind",)),
    (
        _append_basis({"kind": "polynomial", "joints": ["q9"], "degree": 2}),
        "[[basis]]",
        ("'q9'", "q1, q2, q3"),
    ),
    (
        _append_basis({"kind": "polynomial", "joints": "q3", "degree": 2}),
        "[[basis]]",
        ("joints",),
    ),
    (
        _set("basis", [{"kind": "polynomial", "joints": ["q3"], "degree": 0}]),
        "[[basis]]",
        ("degree", "≥ 1"),
    ),
    (
        _append_basis({"kind": "polynomial", "joints": ["q3"], "degree": 4, "order": 2}),
        "[[basis]]",
        ("order", "min_degree"),
    ),
    (
        _append_basis({"kind": "trigonometric", "joints": ["q1"], "order": 1}),
        "[[basis]]",
        ("revolute", "d1", "prismatic"),
    ),
    (
        _append_basis({"kind": "trigonometric", "joints": ["q2"], "order": 1}),
        "[[basis]]",
        ("revolute", "d2", "prismatic"),
    ),
    (
        _append_basis({"kind": "trigonometric", "joints": ["q3"], "order": 0}),
        "[[basis]]",
        ("order",),
    ),
    (_set("basis", {"kind": "linear"}), "[[basis]]", ("array of tables",)),
    (_set("basis", []), "[[basis]]", ("at least one",)),
    (_set("verify.start", [0.0, 0.0, 0.5]), "[verify].start", ("must lie in [region]",)),
    (_set("verify.start", [0.1, 0.0, 0.0]), "[verify].start", ("must lie in [region]",)),
    (_set("verify.start", [0.0, 0.0]), "[verify].start", ("3 numbers",)),
    (_set("verify.cycle", 1), "[verify].cycle", ("cycles", "simulate")),
    (_set("verify.simulate", "no"), "[verify].simulate", ("true or false",)),
    (_set("verify.cycles", 0), "[verify].cycles", ("≥ 1",)),
    (_set("verify.radius", 0.0), "[verify].radius", ("positive",)),
    (_r2_pde, "[pde]", ("r = 1", "r = 2")),
    (_set("pde", {"depends_on": "q3"}), "[pde].depends_on", ("list of joint names",)),
    (_set("pde", {"variables": ["q3"]}), "[pde].variables", ("depends_on",)),
    (_set("quadrature.rule", "simpson"), "[quadrature].rule", ("gauss-legendre", "sobol")),
    (_set("quadrature.points", 0), "[quadrature].points", ("≥ 1",)),
    (_tensor_too_large, "[quadrature].points", ("3000^2 nodes", "Sobol")),
    (_set("optimiser.starts", 0), "[optimiser].starts", ("≥ 1",)),
    (_set("optimiser.start", 1), "[optimiser].start", ("starts",)),
    (_set("desired", {"inverse": "magic"}), "[desired].inverse", ("pseudoinverse",)),
    (_set("desired", {"inverse": "design", "file": "d.json"}), "[desired].inverse", ("'design'",)),
    (
        _set("desired", {"inverse": "weighted_pseudoinverse", "weights": [1.0, 2.0]}),
        "[desired].weights",
        ("(3,)",),
    ),
    (
        _set("desired", {"inverse": "pseudoinverse", "weights": [1.0, 2.0, 3.0]}),
        "[desired].weights",
        ("valid keys: inverse",),
    ),
    (_set("figures.sweep", 1), "[figures].sweep", ("true or false",)),
    (_set("figures.through", [0.0]), "[figures].through", ("3 numbers",)),
    (_set("figures.colour", "red"), "[figures].colour", ("sweep", "through")),
    (_set("robot", {"kind": "scara"}), "[robot].kind", ("ppr", "planar")),
]


@pytest.mark.parametrize(("edit", "key", "also"), BAD)
def test_bad_design_files_name_the_key_in_one_line(
    edit: Any, key: str, also: tuple[str, ...]
) -> None:
    data = copy.deepcopy(tiny_ppr())
    edit(data)
    with pytest.raises(ExperimentError) as info:
        parse_design_spec(data, "bad.toml")
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"bad.toml: {key}"), message
    for word in also:
        assert word in message, (word, message)


def test_a_bad_basis_family_message_names_the_table_as_written() -> None:
    """Tables are counted from 1 (``basis[1]`` is the first ``[[basis]]``, as
    ``control[1]`` is the first control); the third table must be ``basis[3]``."""
    data = tiny_ppr()
    data["basis"].append({"kind": "spline"})
    with pytest.raises(ExperimentError) as info:
        parse_design_spec(data, "bad.toml")
    assert "basis[3]" in str(info.value), str(info.value)


def test_unreadable_design_files(tmp_path: Path) -> None:
    missing = tmp_path / "nope.toml"
    with pytest.raises(ExperimentError, match=r"nope\.toml: cannot read the file"):
        load_design_spec(missing)
    broken = tmp_path / "broken.toml"
    broken.write_text("[robot\nkind = 'ppr'\n")
    with pytest.raises(ExperimentError, match=r"broken\.toml: invalid TOML"):
        load_design_spec(broken)
    binary = tmp_path / "binary.toml"
    binary.write_bytes(b"\xff\xfe\x00kind")
    with pytest.raises(ExperimentError, match=r"binary\.toml: invalid TOML"):
        load_design_spec(binary)


# --- the sweep's prefixes --------------------------------------------------------------


def test_sweep_families_are_nested_prefixes_one_degree_at_a_time() -> None:
    linear = {"kind": "linear"}
    poly = {"kind": "polynomial", "joints": ["q3"], "degree": 4, "min_degree": 3}
    trig = {"kind": "trigonometric", "joints": ["q3"], "order": 2}
    expr = {"kind": "expressions", "h": ["q1*q2"]}
    prefixes = sweep_families((linear, poly, trig, expr))
    assert [label for label, _ in prefixes] == [
        "+ linear",
        "+ polynomial ≤ 3",
        "+ polynomial ≤ 4",
        "+ trigonometric ≤ 1",
        "+ trigonometric ≤ 2",
        "+ expressions",
    ]
    expected = [
        [linear],
        [linear, {**poly, "degree": 3}],
        [linear, poly],
        [linear, poly, {**trig, "order": 1}],
        [linear, poly, trig],
        [linear, poly, trig, expr],
    ]
    assert [families for _, families in prefixes] == expected
    assert poly["degree"] == 4 and trig["order"] == 2  # the inputs are left alone


def test_sweep_of_a_polynomial_starts_at_degree_two_by_default() -> None:
    poly = {"kind": "polynomial", "degree": 3}
    assert [label for label, _ in sweep_families((poly,))] == [
        "+ polynomial ≤ 2",
        "+ polynomial ≤ 3",
    ]


# --- the tiny PPR design against method 1 ----------------------------------------------


def _method1_cost_by_quadrature() -> float:
    """∫‖G_r − J⁺‖²_F dθ₃ for n_G ∝ (0, cos θ₃, −(1 + sin² θ₃)) (k* = 0), by SciPy."""

    def integrand(t: float) -> float:
        s, c = math.sin(t), math.cos(t)
        J = np.array([[1.0, 0.0, -s], [0.0, 1.0, c]])
        v = np.array([0.0, c, -(1.0 + s * s)])
        G = np.linalg.inv(np.vstack([J, v]))[:, :2]
        return float(np.sum((G - np.linalg.pinv(J)) ** 2))

    value, _ = quad(integrand, -W, W, epsabs=1e-16, epsrel=1e-13)
    return float(value)


def test_the_reference_is_the_papers_closed_form() -> None:
    assert _method1_cost_by_quadrature() == pytest.approx(CLOSED_FORM, rel=1e-12)


def test_tiny_ppr_design_reaches_method_1(swept: DesignRun) -> None:
    result = swept.result
    # d₁ and d₂ are fixed: the cost is the integral over θ₃ alone (measure π/6).
    assert swept.spec.region.lower[:2].tolist() == swept.spec.region.upper[:2].tolist()
    assert result.cost == pytest.approx(CLOSED_FORM, rel=1e-6)
    assert result.cost >= CLOSED_FORM * (1 - 1e-10)
    assert result.basis.size == 5 and result.coefficients.shape == (5, 1)
    assert set(swept.timings_s) == {"design", "sweep"}
    assert swept.pde is None


def test_tiny_ppr_sweep_never_increases_and_never_beats_method_1(swept: DesignRun) -> None:
    sizes = [p.size for p in swept.sweep]
    costs = [p.cost for p in swept.sweep]
    assert [p.label for p in swept.sweep] == ["+ linear", "+ polynomial ≤ 2", "+ polynomial ≤ 3"]
    assert sizes == [3, 4, 5]
    assert all(c is not None for c in costs)
    finite = [float(c) for c in costs if c is not None]
    for before, after in itertools.pairwise(finite):
        assert after <= before * (1 + 1e-12)
    assert min(finite) >= CLOSED_FORM * (1 - 1e-10)
    assert finite[-1] == swept.result.cost
    # The linear prefix is the best constant gradient, which stays away from the optimum.
    assert finite[0] > CLOSED_FORM * (1 + 1e-3)


def test_the_design_is_repeatable_and_clear_of_singularities(swept: DesignRun) -> None:
    result = swept.result
    verification = result.verification
    assert verification is not None and verification.drift is None  # simulate = false
    assert verification.lbc_residual < 1e-12
    # The direct design's margin on this region (README): 0.9825.
    assert 0.98 < result.margin.observed_min <= 1.0


def test_a_design_on_a_few_nodes_per_joint() -> None:
    """8 Gauss–Legendre points in θ₃ determine 5 coefficients; the half-resolution
    error estimate (4 nodes) must not make the design fail."""
    spec = parse_design_spec(tiny_ppr(quadrature={"rule": "gauss-legendre", "points": 8}))
    result = run_design(spec).result
    assert result.cost == pytest.approx(CLOSED_FORM, rel=1e-5)


def test_run_design_reports_progress_and_derives_the_pde() -> None:
    messages: list[str] = []
    spec = parse_design_spec(tiny_ppr(pde={"depends_on": ["q3"]}, verify={"simulate": False}))
    run = run_design(spec, progress=messages.append)
    assert run.pde is not None and "pde" in run.timings_s
    assert any("PDE" in m for m in messages) and any("optimising" in m for m in messages)


def test_a_second_robot_designs_too() -> None:
    data = {
        "robot": {"kind": "planar", "joints": "RRR", "lengths": [1.0, 1.0, 1.0]},
        "region": {"lower": [0.1, 0.9, 0.7], "upper": [0.3, 1.1, 0.9]},
        "basis": [{"kind": "linear"}, {"kind": "polynomial", "degree": 2}],
        "quadrature": {"rule": "gauss-legendre", "points": 6},
        "verify": {"simulate": False, "baselines": True},
        "figures": {"sweep": False},
    }
    run = run_design(parse_design_spec(data, "rrr.toml"))
    assert isinstance(run.spec.manipulator, PlanarChain)
    result = run.result
    assert result.verification is not None
    best_constant = result.verification.baselines["best constant gradient"]
    assert best_constant is not None
    # The linear family is in the basis: the optimum is at most the best constant gradient.
    assert result.cost <= best_constant * (1 + 1e-9)
    assert result.verification.lbc_residual < 1e-10
