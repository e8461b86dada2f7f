"""repik: repeatable inverse kinematics for kinematically redundant robot arms.

The pipeline, one front door per workflow:

- models: :class:`PlanarChain`, :func:`ppr_arm`, :class:`SerialChain` with the built-in
  :func:`panda` and :func:`iiwa14`, :func:`dh_chain` and :func:`load_urdf` (``fk``,
  ``jacobian`` on ``(..., n)``);
- inverses ``G(q)`` with ``J G = I``: :class:`Pseudoinverse`,
  :class:`WeightedPseudoinverse`, :class:`NullSpaceInverse` (eq. (5)),
  :class:`AugmentedInverse` (eqs. (12)–(15), repeatable by construction) and
  :class:`ExtendedJacobianInverse` (Baillieul's, from an objective ``φ``);
  :class:`AugmentedInverse` (eqs. (12)–(15), repeatable by construction); and the
  practitioners' controls :class:`DampedPseudoinverse` (not exact) and
  :class:`PostureInverse` (affine: ``q̇ = G ẋ + b(q)``);
- analysis: :func:`check_lie_bracket` (numeric, eq. (4)) and :func:`check_symbolic`
  (exact brackets, eq. (8) and the general integrability condition);
- design: :func:`design_inverse` (the engine: the repeatable inverse nearest to a desired
  one for any arm and basis, with a :class:`MarginCertificate`; a :class:`DesignResult`
  holding a :class:`DesignedInverse`), :func:`design_method1` (the PDE method for the
  PPR arm, eqs. (20)–(28)) and :func:`design_direct` / :func:`paper_direct_design`
  (eqs. (16), (29)–(34));
- simulation: :func:`simulate` on closed :class:`Polygon` / :class:`Circle` paths and
  :class:`ExpressionPath` and :class:`WaypointPath` task trajectories (orientation
  included), with optional
  task-space feedback, :func:`simulate_fixed` and the batched :func:`integrate_batch`
  at fixed steps, and the effort, excess effort and cycle change of every cycle,
  :func:`cycle_measures`;
- the paper end to end: :func:`reproduce_paper`; experiment files:
  :func:`load_experiment`, :func:`run_experiment`, and drift maps from many starts,
  :func:`drift_map`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from repik._lazy import exports
from repik._version import __version__
from repik.errors import (
    AlgorithmicSingularityError,
    DesignError,
    InputError,
    KinematicSingularityError,
    PathError,
    RepikError,
    SingularityError,
)

if TYPE_CHECKING:
    from repik.design.certificate import MarginCertificate
    from repik.design.designed import DesignedInverse
    from repik.design.direct import DirectResult, design_direct, paper_direct_design, region_cost
    from repik.design.engine import DesignResult, design_inverse
    from repik.design.method1 import Method1Result, design_method1
    from repik.experiment import ExperimentResult, load_experiment, run_experiment
    from repik.experiment.drift import DriftMap, drift_map
    from repik.inverses import (
        AugmentedInverse,
        DampedPseudoinverse,
        ExtendedJacobianInverse,
        GeneralizedInverse,
        NullSpaceInverse,
        PostureInverse,
        Pseudoinverse,
        WeightedPseudoinverse,
        make_inverse,
        null_vector,
    )
    from repik.manipulators import (
        Manipulator,
        PlanarChain,
        SerialChain,
        dh_chain,
        iiwa14,
        panda,
        ppr_arm,
    )
    from repik.manipulators.urdf import load_urdf
    from repik.paper import PaperReproduction, reproduce_paper
    from repik.region import Box
    from repik.repeatability.lie_bracket import LieBracketReport, check_lie_bracket
    from repik.repeatability.symbolic import SymbolicReport, check_symbolic
    from repik.scalar import ScalarFunction
    from repik.simulation import (
        BatchResult,
        Circle,
        CycleMeasures,
        ExpressionPath,
        Polygon,
        SimulationResult,
        WaypointPath,
        cycle_measures,
        integrate_batch,
        paper_square,
        simulate,
        simulate_fixed,
    )

__all__ = [
    "AlgorithmicSingularityError",
    "AugmentedInverse",
    "BatchResult",
    "Box",
    "Circle",
    "CycleMeasures",
    "DampedPseudoinverse",
    "DesignError",
    "DesignResult",
    "DesignedInverse",
    "DirectResult",
    "DriftMap",
    "ExperimentResult",
    "ExpressionPath",
    "ExtendedJacobianInverse",
    "GeneralizedInverse",
    "InputError",
    "KinematicSingularityError",
    "LieBracketReport",
    "Manipulator",
    "MarginCertificate",
    "Method1Result",
    "NullSpaceInverse",
    "PaperReproduction",
    "PathError",
    "PlanarChain",
    "Polygon",
    "PostureInverse",
    "Pseudoinverse",
    "RepikError",
    "ScalarFunction",
    "SerialChain",
    "SimulationResult",
    "SingularityError",
    "SymbolicReport",
    "WaypointPath",
    "WeightedPseudoinverse",
    "__version__",
    "check_lie_bracket",
    "check_symbolic",
    "cycle_measures",
    "design_direct",
    "design_inverse",
    "design_method1",
    "dh_chain",
    "drift_map",
    "iiwa14",
    "integrate_batch",
    "load_experiment",
    "load_urdf",
    "make_inverse",
    "null_vector",
    "panda",
    "paper_direct_design",
    "paper_square",
    "ppr_arm",
    "region_cost",
    "reproduce_paper",
    "run_experiment",
    "simulate",
    "simulate_fixed",
]

# Each public name's module, imported on first use (repik._lazy).
__getattr__, __dir__ = exports(
    __name__,
    {
        "MarginCertificate": "repik.design.certificate",
        "DesignedInverse": "repik.design.designed",
        "DirectResult": "repik.design.direct",
        "design_direct": "repik.design.direct",
        "paper_direct_design": "repik.design.direct",
        "region_cost": "repik.design.direct",
        "DesignResult": "repik.design.engine",
        "design_inverse": "repik.design.engine",
        "Method1Result": "repik.design.method1",
        "design_method1": "repik.design.method1",
        "ExperimentResult": "repik.experiment",
        "load_experiment": "repik.experiment",
        "run_experiment": "repik.experiment",
        "DriftMap": "repik.experiment.drift",
        "drift_map": "repik.experiment.drift",
        "AugmentedInverse": "repik.inverses",
        "DampedPseudoinverse": "repik.inverses",
        "ExtendedJacobianInverse": "repik.inverses",
        "GeneralizedInverse": "repik.inverses",
        "NullSpaceInverse": "repik.inverses",
        "PostureInverse": "repik.inverses",
        "Pseudoinverse": "repik.inverses",
        "WeightedPseudoinverse": "repik.inverses",
        "make_inverse": "repik.inverses",
        "null_vector": "repik.inverses",
        "Manipulator": "repik.manipulators",
        "PlanarChain": "repik.manipulators",
        "SerialChain": "repik.manipulators",
        "dh_chain": "repik.manipulators",
        "iiwa14": "repik.manipulators",
        "panda": "repik.manipulators",
        "ppr_arm": "repik.manipulators",
        "load_urdf": "repik.manipulators.urdf",
        "PaperReproduction": "repik.paper",
        "reproduce_paper": "repik.paper",
        "Box": "repik.region",
        "LieBracketReport": "repik.repeatability.lie_bracket",
        "check_lie_bracket": "repik.repeatability.lie_bracket",
        "SymbolicReport": "repik.repeatability.symbolic",
        "check_symbolic": "repik.repeatability.symbolic",
        "ScalarFunction": "repik.scalar",
        "BatchResult": "repik.simulation",
        "Circle": "repik.simulation",
        "CycleMeasures": "repik.simulation",
        "ExpressionPath": "repik.simulation",
        "Polygon": "repik.simulation",
        "SimulationResult": "repik.simulation",
        "WaypointPath": "repik.simulation",
        "cycle_measures": "repik.simulation",
        "integrate_batch": "repik.simulation",
        "paper_square": "repik.simulation",
        "simulate": "repik.simulation",
        "simulate_fixed": "repik.simulation",
    },
)
