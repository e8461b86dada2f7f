"""The two designed inverses of the head-to-head, cached in ``benchmarks/`` like
:func:`benchmarks.drift_map.designed_inverse`.

- :func:`box_design`: the design of ``examples/panda_design.toml`` (nearest to ``J⁺`` on
  average over its ±0.3 rad box; the file's basis, ε, quadrature and seed), without its
  verification and with a one-second proof budget: the certificate of that file is made
  by ``repik design examples/panda_design.toml``.
- :func:`task_design`: :func:`repik.design.task.design_for_task` for one experiment's
  task from its start (linear + cubic basis, a tube of radius :data:`TUBE_RADIUS`,
  ε = :data:`EPSILON`, a proof budget of :data:`PROOF_SECONDS`).

Each cache file ``designed-<kind>-<hash>.npz`` holds the coefficients, the box the basis
was scaled on and, for the task design, a JSON line of what its design reported (the
floor ``X*``, the observed and proven margin, the seconds it took). The hash covers the
input files, the options and the repik version.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from repik.design.bases import build_basis
from repik.design.designed import DesignedInverse
from repik.experiment.spec import Experiment
from repik.region import Box

FAMILIES: list[dict[str, object]] = [{"kind": "linear"}, {"kind": "polynomial", "degree": 3}]
BOX_FILE = Path(__file__).parents[1] / "examples" / "panda_design.toml"
TUBE_RADIUS, EPSILON, PROOF_SECONDS = 0.02, 0.05, 1.0


def _cache(kind: str, *inputs: object) -> Path:
    text = json.dumps([kind, *inputs, importlib.metadata.version("repik")], default=str)
    key = hashlib.sha256(text.encode()).hexdigest()[:16]
    return Path(__file__).with_name(f"designed-{kind}-{key}.npz")


def _rebuild(experiment: Experiment, cache: Path) -> tuple[DesignedInverse, dict[str, Any]]:
    data = np.load(cache)
    arm = experiment.manipulator
    region = Box(data["lower"], data["upper"])
    basis = build_basis(FAMILIES, arm.n, region=region, manipulator=arm)
    info: dict[str, Any] = json.loads(str(data["info"]))
    return DesignedInverse(arm, basis, data["coefficients"], region), info


def box_design(
    experiment: Experiment, say: Callable[[str], None]
) -> tuple[DesignedInverse, dict[str, Any]]:
    """The design of ``examples/panda_design.toml`` for ``experiment``'s arm, and
    ``{"seconds": …}`` (the time of the design that filled the cache)."""
    from repik.design import design_inverse
    from repik.experiment.design_file import load_design_spec

    cache = _cache("box", BOX_FILE.read_text(), PROOF_SECONDS)
    if not cache.exists():
        spec = load_design_spec(BOX_FILE)
        say(f"designing {BOX_FILE.name} (about a minute, cached afterwards)")
        began = time.perf_counter()
        result = design_inverse(
            spec.manipulator,
            list(spec.families),
            spec.region,
            desired=spec.desired,
            epsilon=spec.epsilon,
            rule=spec.rule,
            points=spec.points,
            seed=spec.seed,
            starts=spec.starts,
            verify=None,
            proof_seconds=PROOF_SECONDS,
        )
        info = {"seconds": time.perf_counter() - began}
        region = spec.region
        np.savez(
            cache,
            coefficients=result.coefficients,
            lower=region.lower,
            upper=region.upper,
            info=json.dumps(info),
        )
    return _rebuild(experiment, cache)


def task_design(
    experiment: Experiment, file: Path, say: Callable[[str], None]
) -> tuple[DesignedInverse, dict[str, Any]]:
    """The task-aware design for ``experiment`` (read from ``file``) from its start, and
    what it reported: ``floor``, ``observed_margin``, ``certified`` (the proven bound or
    ``None``), ``proofs``/``proven`` (boxes of the tube's cover), ``seconds``."""
    from repik.design.task import Task, design_for_task

    options = [FAMILIES, TUBE_RADIUS, EPSILON, PROOF_SECONDS]
    cache = _cache(f"task-{file.stem}", file.read_text(), options)
    if not cache.exists():
        say(f"task-aware design for {file.name} (about a minute or two, cached afterwards)")
        began = time.perf_counter()
        task = Task(experiment.path, np.array(experiment.q0), experiment.speed, name=file.stem)
        result = design_for_task(
            experiment.manipulator,
            FAMILIES,
            [task],
            radius=TUBE_RADIUS,
            epsilon=EPSILON,
            proof_seconds=PROOF_SECONDS,
            progress=lambda message: say(f"  {message}"),
        )
        margin = result.margin
        info = {
            "floor": result.lifts[0].excess,
            "observed_margin": margin.observed_min,
            "certified": margin.certified,
            "proofs": len(margin.proofs),
            "proven": sum(bool(p.proven) for p in margin.proofs),
            "seconds": time.perf_counter() - began,
        }
        box = result.tube.bounding_box()
        np.savez(
            cache,
            coefficients=result.coefficients,
            lower=box.lower,
            upper=box.upper,
            info=json.dumps(info),
        )
    return _rebuild(experiment, cache)
