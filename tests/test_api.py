"""The curated public API: every exported name resolves, and the README's example runs."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

import repik


def test_every_exported_name_resolves() -> None:
    for name in repik.__all__:
        assert getattr(repik, name) is not None, name
    assert sorted(repik.__all__) == sorted(set(repik.__all__))


def test_readme_python_example_runs(capsys) -> None:  # type: ignore[no-untyped-def]
    """The README's Python block, executed as written: it must stay true."""
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
    block = re.search(r"```python\n(.*?)```", readme, re.S)
    assert block is not None
    exec(compile(block.group(1), "README.md", "exec"), {})
    printed = capsys.readouterr().out
    assert "NOT repeatable" in printed and "identically zero" in printed
    k_star, cost = (float(x) for x in printed.strip().splitlines()[-1].split())
    assert k_star == 0.0  # eq. (28) for [−π/12, π/12]: −tan(0)
    assert abs(cost - (np.pi / 24 - 1 / 8)) < 1e-15  # C(0) = ½∫ sin² over the region


def test_readme_design_example_runs(capsys) -> None:  # type: ignore[no-untyped-def]
    """The README's second Python block (the design engine), executed as written."""
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```python\n(.*?)```", readme, re.S)
    assert len(blocks) >= 2
    exec(compile(blocks[1], "README.md", "exec"), {})
    cost, margin, residual = (float(x) for x in capsys.readouterr().out.splitlines()[0].split())
    assert abs(cost - (np.pi / 24 - 1 / 8)) < 1e-9 * cost  # method 1's closed form
    assert margin > 0.98 and residual < 1e-12


def test_readme_api_example() -> None:
    arm = repik.PlanarChain("RRR", [1.0, 1.0, 1.0])
    q0 = np.array([0.2, 1.0, 0.8])
    pinv = repik.Pseudoinverse(arm)
    keep = repik.AugmentedInverse(arm, "q1 + q2 + q3")
    box = repik.Box(q0 - 0.1, q0 + 0.1)
    assert repik.check_lie_bracket(pinv, box).repeatable is False
    assert repik.check_lie_bracket(keep, box).repeatable is True
    p0 = arm.fk(q0)
    circle = repik.Circle(center=p0 - [0.3, 0.3], start=p0)
    drift = {g.name: repik.simulate(g, circle, q0, cycles=2).drift for g in (pinv, keep)}
    assert drift["pseudoinverse"][-1] > 1e-3 and drift["augmented"][-1] < 1e-9


def test_the_batched_engine_is_exported() -> None:
    for name in ("BatchResult", "DriftMap", "drift_map", "integrate_batch", "simulate_fixed"):
        assert name in repik.__all__, name
    assert repik.integrate_batch is repik.simulation.integrate_batch


def test_the_top_level_api_covers_arms_and_the_design_engine() -> None:
    import types

    import repik.design.engine

    assert isinstance(repik.design, types.ModuleType)  # the package is not shadowed
    assert repik.design_inverse is repik.design.engine.design_inverse
    assert repik.design.design_inverse is repik.design_inverse
    assert not hasattr(repik.design, "design")  # no entry point named like its package
    for name in (
        "panda",
        "iiwa14",
        "dh_chain",
        "load_urdf",
        "SerialChain",
        "DesignResult",
        "MarginCertificate",
        "DesignedInverse",
        "design_inverse",
    ):
        doc = repik.__doc__ or ""
        assert name in repik.__all__, name
        assert f":func:`{name}`" in doc or f":class:`{name}`" in doc, name
    assert sorted(set(repik.__all__) - set(dir(repik))) == []
