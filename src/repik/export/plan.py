"""Which C a control becomes: the numbers of one inverse, as :mod:`repik.fast` compiles it.

:func:`plan` reads an inverse the way :func:`repik.fast.compiled.compiled` does and
keeps what the generated code needs: the chain model, ``W⁻¹`` and ``λ_min(W)`` of a
weighted inverse, the damping ``λ``, the posture gain ``k`` and ``q_rest``, and for an
augmented or designed inverse the gradient field ``V(q)``: the value tables of
:func:`repik.fast.tables.product_field` for a design or a constant ``V₀`` for linear
``h``, and for nonlinear ``h`` the SymPy gradients ``∇h₁ … ∇h_r`` themselves, which
:func:`repik.export.field.expression_body` prints as C (an augmented inverse whose
gradients SymPy's C printer cannot print is refused); for the extended Jacobian
(``r = 1``) the SymPy ``[∇φ  ∇²φ]`` of its objective, from which
:func:`repik.export.field.stationarity_body` writes ``∇h`` (refused for ``r > 1`` and
for an objective the printer cannot print). :func:`refusal` says in one line why an
inverse has no plan.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp

from repik._validation import FloatArray
from repik.design.designed import DesignedInverse
from repik.design.tube import Tube
from repik.export.field import Unprintable, expression_body, stationarity_body
from repik.fast.model import ChainModel, chain_model
from repik.fast.model import unsupported as model_unsupported
from repik.fast.tables import Field, product_field
from repik.inverses.augmented import AugmentedInverse
from repik.inverses.base import GeneralizedInverse
from repik.inverses.damped import DampedPseudoinverse
from repik.inverses.extended import ExtendedJacobianInverse
from repik.inverses.posture import PostureInverse
from repik.inverses.pseudoinverse import Pseudoinverse, WeightedPseudoinverse
from repik.region import Box

KINDS = (
    "pseudoinverse",
    "weighted",
    "damped",
    "posture",
    "augmented",
    "extended_jacobian",
    "design",
)


@dataclass(frozen=True)
class Plan:
    """``kind`` one of :data:`KINDS`; ``winv (n, n)`` or ``None`` (``W = I``); ``lam_w``
    ``λ_min(W)``; ``damping`` ``λ``; ``gain`` ``k`` (1/s) and ``rest (n,)``; ``field`` the
    gradient field of a design or of linear ``h``; ``gradients (n, r)`` the SymPy
    ``[∇h₁ … ∇h_r]`` of nonlinear ``h`` (in ``q1 … qn``); ``objective (n, n + 1)`` the
    SymPy ``[∇φ  ∇²φ]`` of an extended Jacobian's ``φ`` (``r = 1``); ``region`` a design's
    box or tube."""

    kind: str
    model: ChainModel
    tol: float
    winv: FloatArray | None = None
    lam_w: float = 1.0
    damping: float = 0.0
    gain: float = 0.0
    rest: FloatArray | None = None
    field: Field | None = None
    gradients: sp.ImmutableMatrix | None = None
    objective: sp.ImmutableMatrix | None = None
    region: Box | Tube | None = None

    @property
    def twists(self) -> bool:
        """Whether the C needs the six-row twist columns (the extended Jacobian's ``∇h``)."""
        return self.objective is not None

    @property
    def r(self) -> int:
        if self.objective is not None:
            return 1
        if self.gradients is not None:
            return int(self.gradients.shape[1])
        return 0 if self.field is None else int(self.field.v0.shape[1])


def refusal(inverse: GeneralizedInverse) -> str | None:
    """Why :func:`plan` refuses ``inverse`` (one line), or ``None``."""
    try:
        plan(inverse)
    except _Refused as exc:
        return str(exc)
    return None


class _Refused(Exception):
    pass


def plan(inverse: GeneralizedInverse) -> Plan:
    """The :class:`Plan` of ``inverse``; raises ``_Refused`` (see :func:`refusal`)."""
    model = chain_model(inverse.manipulator)
    if model is None:
        reason = model_unsupported(inverse.manipulator) or "no compiled model"
        raise _Refused(f"C export needs the compiled chain model: {reason}")
    tol = float(inverse.singularity_tol)
    kind = type(inverse)
    if isinstance(inverse, DesignedInverse) and kind is DesignedInverse:
        return _design(inverse, model, tol)
    if kind is Pseudoinverse:
        return Plan("pseudoinverse", model, tol)
    if isinstance(inverse, WeightedPseudoinverse) and kind is WeightedPseudoinverse:
        return Plan("weighted", model, tol, *_weights(inverse.W))
    if isinstance(inverse, DampedPseudoinverse) and kind is DampedPseudoinverse:
        return Plan("damped", model, tol, damping=float(inverse.damping))
    if isinstance(inverse, PostureInverse) and kind is PostureInverse:
        winv, lam_w = (None, 1.0) if inverse.weights is None else _weights(inverse.weights)
        rest = np.asarray(inverse.rest, dtype=np.float64)
        return Plan("posture", model, tol, winv, lam_w, gain=float(inverse.gain), rest=rest)
    if isinstance(inverse, AugmentedInverse) and kind is AugmentedInverse:
        if not all(f.is_linear for f in inverse.functions):
            return _nonlinear(inverse, model, tol)
        zero = np.zeros(inverse.n)
        V0 = np.stack([f.gradient(zero) for f in inverse.functions], axis=-1)
        return Plan("augmented", model, tol, field=Field(np.asarray(V0, dtype=np.float64)))
    if isinstance(inverse, ExtendedJacobianInverse) and kind is ExtendedJacobianInverse:
        return _extended(inverse, model, tol)
    raise _Refused(
        f"C export does not support the {getattr(inverse, 'name', kind.__name__)} inverse "
        f"(supported: {', '.join(KINDS)})"
    )


def _weights(W: FloatArray) -> tuple[FloatArray, float]:
    W = np.asarray(W, dtype=np.float64)
    return np.asarray(np.linalg.inv(W), dtype=np.float64), float(np.linalg.eigvalsh(W)[0])


def _nonlinear(inverse: AugmentedInverse, model: ChainModel, tol: float) -> Plan:
    V = sp.ImmutableMatrix.hstack(*(f.gradient_expr for f in inverse.functions))
    try:
        expression_body(V)
    except Unprintable as exc:
        raise _Refused(f"C export of the augmented inverse h = {_hs(inverse)}: {exc}") from None
    return Plan("augmented", model, tol, gradients=sp.ImmutableMatrix(V))


def _extended(inverse: ExtendedJacobianInverse, model: ChainModel, tol: float) -> Plan:
    arm, r = inverse.manipulator.name, inverse.manipulator.r
    if r != 1:
        raise _Refused(
            f"C export supports the extended Jacobian for r = 1 only ({arm} has r = {r})"
        )
    phi = inverse.objective
    derivatives = sp.ImmutableMatrix.hstack(phi.gradient_expr, phi.hessian_expr)
    try:
        stationarity_body(model, derivatives)
    except Unprintable as exc:
        raise _Refused(
            f"C export of the extended Jacobian with the objective {phi}: {exc}"
        ) from None
    return Plan("extended_jacobian", model, tol, objective=sp.ImmutableMatrix(derivatives))


def _hs(inverse: AugmentedInverse) -> str:
    return ", ".join(str(f) for f in inverse.functions)


def _design(inverse: DesignedInverse, model: ChainModel, tol: float) -> Plan:
    if inverse.gradient_field is None:
        raise _Refused(
            "C export of a design needs a basis of product terms only "
            "(polynomial and trigonometric families), not expressions"
        )
    terms, coefficients = inverse.gradient_field
    field = product_field(terms, np.asarray(coefficients, dtype=np.float64))
    return Plan("design", model, tol, field=field, region=inverse.region)
