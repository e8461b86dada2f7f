"""The generalized-inverse contract.

A :class:`GeneralizedInverse` of a manipulator gives ``G(q)`` (n×m) for the control
``q̇ = G(q) ẋ + b(q)`` (eq. (3), plus an affine bias ``b`` that is zero for every
inverse of the paper). Subclasses promise:

1. ``J(q) G(q) = I_m`` to round-off wherever ``G`` is defined, for *exact* inverses
   (``exact = True``, the default; tested for every class). An inexact one
   (``exact = False``: damped least squares) tracks ``ẋ`` only approximately, so its
   simulations report a tracking error that does not vanish with the step size.
2. ``__call__(q)`` accepts ``q: (..., n)`` and returns ``(..., n, m)``; where ``G`` does
   not exist (a kinematic or algorithmic singularity, i.e. ``margin(q)`` below
   ``singularity_tol``) it raises a :class:`~repik.errors.SingularityError` naming the
   configuration, never returning NaN.
3. ``margin(q) → (...)`` is a continuous, scale-free measure, zero exactly where ``G``
   fails: the :meth:`~GeneralizedInverse.rank_margin` ``σ_min(J)/σ_max(J)`` for
   kinematic singularities and, for augmented inverses, the smaller of that and the
   algorithmic margin ``|n_J·v|/‖v‖``. An inverse that exists where ``J`` loses rank
   (damped least squares) measures the matrix it does invert instead, and its margin
   stays positive there.
4. ``derivative(q) → (..., n, m, n)`` is ``∂G_ai/∂q_k`` at ``[..., a, i, k]``. The base
   class uses fourth-order central differences with step ``h = 1e-3`` (truncation
   error ``h⁴/30`` times the fifth derivative, round-off about ``1e-13`` of ``G``);
   subclasses override it with analytic forms.
5. ``symbolic()`` gives ``G`` as a SymPy matrix in ``q1 … qn`` where a closed form
   exists; ``symbolic_distribution()`` and ``symbolic_null_vector()`` give the
   cheapest exact forms for the symbolic tests.
6. ``bias(q) → (..., n)`` is the affine term ``b(q)`` of the control, zero unless the
   class sets ``affine = True`` (the posture task's ``k(I − G J)(q_rest − q)``). For an
   exact inverse ``J(q) b(q) = 0``: the bias moves the joints in the null space only,
   so the task still follows ``ẋ``. The Lie bracket test and the designs read ``G``
   alone, which says nothing about the repeatability of an affine control: they
   refuse one.

Kernel interface
    ``_evaluate(q)`` is the unchecked kernel that ``__call__`` wraps: it takes ``q``
    already validated (float64, ``(..., n)``) and returns ``G(q)`` as ``(..., n, m)``
    without the singularity check (NaN or inf where ``G`` does not exist). Subclasses
    implement it; repik's integrators, experiments and design code call it directly,
    where solver events or an explicit margin check watch ``margin`` instead. It is
    protected: other code calls ``__call__``.

    ``_bias(q)`` is the unchecked kernel of :meth:`GeneralizedInverse.bias`: for ``q``
    validated as for ``_evaluate`` it returns ``b(q)`` as ``(..., n)``, or ``None`` (the
    default) where the control is linear, ``q̇ = G(q) ẋ``.

    ``_velocity(q, xdot)`` is ``q̇ = G(q) ẋ + b(q)`` from the two kernels, for ``q: (..., n)``
    and ``xdot: (..., m)`` validated and broadcastable: ``(..., n)``. Repik's integrators
    and measures call it; a subclass may override it where the sum shares work (the
    posture task evaluates ``J`` and ``G_d`` once for both terms).

    Shared kinematics. One call (``apply``, ``G(q)``, ``margin``, ``_velocity``)
    evaluates the arm once: it builds a :class:`~repik.manipulators.kinematics.Kinematics`
    ``k`` at ``q`` (``_kinematics(q)``) and hands it to the at-variants of the hooks
    above, ``_evaluate_at(k)``, ``_rank_margin_at(k)``, ``_algorithmic_margin_at(k)``,
    ``_bias_at(k, G)`` and ``_velocity_at(k, G, xdot)``, which read ``J`` from ``k``
    instead of evaluating it again. Each at-variant returns what its ``q`` variant
    does at ``k.q``; by default it calls it, and repik's inverses implement the at-variant
    with the ``q`` variant built on it. A subclass may override either: the at-variant
    is used only where a class defines it at or below the class that defines the ``q``
    variant, so overriding ``_evaluate`` (or ``algorithmic_margin``, ``check_regular``,
    …) alone keeps its effect everywhere. ``_G(k)`` is ``G`` at the bundle by that rule,
    for an inverse built on another one (the posture task's desired inverse).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from functools import reduce
from typing import ClassVar

import numpy as np
import sympy as sp
from numpy.typing import ArrayLike

from repik._symbolic import generalized_cross
from repik._validation import FloatArray, as_batch
from repik.errors import (
    AlgorithmicSingularityError,
    InputError,
    KinematicSingularityError,
    SingularityError,
    SymbolicError,
)
from repik.manipulators.base import Manipulator
from repik.manipulators.kinematics import Kinematics
from repik.scalar import ScalarFunction

FD_STEP = 1e-3
SINGULARITY_TOL = 1e-9


def kinematic_margin(J: FloatArray) -> FloatArray:
    """``σ_min(J)/σ_max(J)``: zero exactly at kinematic singularities. ``(..., m, n) → (...)``."""
    sigma = np.linalg.svd(J, compute_uv=False)
    top = sigma[..., 0]
    ratio = np.divide(sigma[..., -1], top, out=np.zeros_like(top), where=top > 0)
    return np.asarray(ratio, dtype=np.float64)


def _raise_below(
    margin: FloatArray,
    tol: float,
    q: FloatArray,
    error: type[SingularityError],
    what: str,
    measure: str,
    reason: str,
) -> None:
    """Raise ``error`` at the worst configuration if a margin is below ``tol`` or NaN."""
    if np.all(margin >= tol):
        return
    bad = np.unravel_index(int(np.argmin(np.nan_to_num(margin, nan=-1.0))), margin.shape)
    where = q[bad]
    raise error(
        f"{what} at q = {np.array2string(where, precision=6)} ({measure} = {margin[bad]:.2e}): "
        f"{reason}",
        q=where,
    )


HOOKS = ("check_regular", "_evaluate", "rank_margin", "algorithmic_margin", "_bias", "_velocity")
"""The hooks with an ``_at(k, …)`` variant (module docstring, shared kinematics)."""


def _depth(cls: type, name: str) -> int:
    """Position in ``cls``'s MRO of the first class that defines ``name``."""
    return next(i for i, c in enumerate(cls.__mro__) if name in c.__dict__)


class GeneralizedInverse(ABC):
    """A generalized inverse ``G(q)`` of a manipulator; see the module docstring."""

    name: ClassVar[str]
    exact: ClassVar[bool] = True  # J G = I (contract item 1)
    affine: ClassVar[bool] = False  # whether _bias may return a bias (contract item 6)
    singularity_tol: float = SINGULARITY_TOL
    # The hooks with an ``_at(k, …)`` variant (module docstring, shared kinematics), and
    # those whose ``_at`` variant this class uses (set per subclass).
    _HOOKS: ClassVar[tuple[str, ...]] = HOOKS
    _uses_at: ClassVar[frozenset[str]] = frozenset(_HOOKS)

    def __init_subclass__(cls, **kwargs: object) -> None:
        super().__init_subclass__(**kwargs)
        cls._uses_at = frozenset(
            hook
            for hook in cls._HOOKS
            if _depth(cls, "_" + hook.lstrip("_") + "_at") <= _depth(cls, hook)
        )

    def __init__(self, manipulator: Manipulator) -> None:
        self.manipulator = manipulator

    @property
    def n(self) -> int:
        return self.manipulator.n

    @property
    def m(self) -> int:
        return self.manipulator.m

    def __call__(self, q: ArrayLike) -> FloatArray:
        """``G(q)``: ``(..., n) → (..., n, m)``, raising at singular configurations."""
        k = self._kinematics(self.manipulator.check_q(q))
        self._regular(k)
        return self._G(k)

    def apply(self, q: ArrayLike, xdot: ArrayLike) -> FloatArray:
        """Joint velocity ``q̇ = G(q) ẋ + b(q)``: ``(..., n), (..., m) → (..., n)``."""
        k = self._kinematics(self.manipulator.check_q(q))
        self._regular(k)
        G = self._G(k)
        xdot = as_batch(xdot, "xdot", (self.m,))
        try:
            np.broadcast_shapes(G.shape[:-2], xdot.shape[:-1])
        except ValueError:
            raise InputError(
                f"q batch {G.shape[:-2]} and xdot batch {xdot.shape[:-1]} do not broadcast"
            ) from None
        if "_velocity" not in self._uses_at:
            return self._velocity(k.q, xdot)
        return self._velocity_at(k, G, xdot)

    def bias(self, q: ArrayLike) -> FloatArray:
        """The affine term ``b(q)`` of ``q̇ = G(q) ẋ + b(q)`` (contract item 6):
        ``(..., n) → (..., n)``, zero for a linear control; raises where ``G`` does not
        exist."""
        k = self._kinematics(self.manipulator.check_q(q))
        self._regular(k)
        b = self._b(k, None)
        return np.zeros(k.q.shape) if b is None else b

    def _bias(self, q: FloatArray) -> FloatArray | None:
        return None

    def _bias_at(self, k: Kinematics, G: FloatArray | None) -> FloatArray | None:
        """``_bias(k.q)``; ``G``, when given, is ``G(k.q)``, for subclasses that use it."""
        return self._bias(k.q)

    def _velocity(self, q: FloatArray, xdot: FloatArray) -> FloatArray:
        k = self._kinematics(q)
        return self._velocity_at(k, self._G(k), xdot)

    def _velocity_at(self, k: Kinematics, G: FloatArray, xdot: FloatArray) -> FloatArray:
        """``_velocity(k.q, xdot)`` given ``G = G(k.q)``."""
        qdot = np.einsum("...am,...m->...a", G, xdot)
        b = self._b(k, G)
        return np.asarray(qdot if b is None else qdot + b)

    # --- dispatch to the ``_at`` variants (module docstring, shared kinematics) -------

    def _kinematics(self, q: FloatArray) -> Kinematics:
        """The bundle one call shares, at a checked ``q`` (``J`` on first use)."""
        return Kinematics(self.manipulator, q)

    def _G(self, k: Kinematics) -> FloatArray:
        """``_evaluate(k.q)``, from ``k``'s kinematics where the class allows it."""
        return self._evaluate_at(k) if "_evaluate" in self._uses_at else self._evaluate(k.q)

    def _b(self, k: Kinematics, G: FloatArray | None) -> FloatArray | None:
        """``_bias(k.q)``, from ``k``'s kinematics where the class allows it."""
        return self._bias_at(k, G) if "_bias" in self._uses_at else self._bias(k.q)

    def _rank(self, k: Kinematics) -> FloatArray:
        """``rank_margin(k.q)``, from ``k``'s kinematics where the class allows it."""
        return self._rank_margin_at(k) if "rank_margin" in self._uses_at else self.rank_margin(k.q)

    def _algorithmic(self, k: Kinematics) -> FloatArray | None:
        """``algorithmic_margin(k.q)``, from ``k``'s kinematics where the class allows it."""
        if "algorithmic_margin" in self._uses_at:
            return self._algorithmic_margin_at(k)
        return self.algorithmic_margin(k.q)

    def _regular(self, k: Kinematics) -> None:
        """:meth:`check_regular` at ``k.q``, from ``k``'s kinematics where the class allows
        it (a subclass that overrides ``check_regular`` alone keeps its check)."""
        if "check_regular" in self._uses_at:
            self._check_regular_at(k)
        else:
            self.check_regular(k.q)

    def _check_regular_at(self, k: Kinematics) -> None:
        """:meth:`check_regular` at ``k.q``: the kinematic margin first, then the other."""
        _raise_below(
            self._rank(k),
            self.singularity_tol,
            k.q,
            KinematicSingularityError,
            "kinematic singularity",
            "σ_min/σ_max",
            "J loses rank",
        )
        alg = self._algorithmic(k)
        if alg is not None:
            _raise_below(
                alg,
                self.singularity_tol,
                k.q,
                AlgorithmicSingularityError,
                "algorithmic singularity",
                "|n_J·v|/‖v‖",
                "the augmented Jacobian is singular",
            )

    def _evaluate_at(self, k: Kinematics) -> FloatArray:
        """``_evaluate(k.q)``, reading ``J`` from ``k`` (module docstring)."""
        return self._evaluate(k.q)

    def _rank_margin_at(self, k: Kinematics) -> FloatArray:
        """``rank_margin(k.q)``, reading ``J`` from ``k``."""
        return kinematic_margin(k.J)

    def _algorithmic_margin_at(self, k: Kinematics) -> FloatArray | None:
        """``algorithmic_margin(k.q)``, reading ``J`` from ``k``."""
        return None

    # --- margins ------------------------------------------------------------------------

    def check_regular(self, q: FloatArray) -> None:
        """Raise a :class:`SingularityError` if any configuration of the batch is singular."""
        self._check_regular_at(self._kinematics(q))

    def margin(self, q: ArrayLike) -> FloatArray:
        """Distance-to-failure measure, see contract item 3: ``(..., n) → (...)``."""
        k = self._kinematics(self.manipulator.check_q(q))
        kin, alg = self._rank(k), self._algorithmic(k)
        return kin if alg is None else np.minimum(kin, alg)

    def rank_margin(self, q: FloatArray) -> FloatArray:
        """``σ_min/σ_max`` of the matrix whose rank ``G`` needs, at a checked ``q``:
        ``J(q)`` unless overridden (contract item 3): ``(..., n) → (...)``."""
        return self._rank_margin_at(self._kinematics(q))

    def algorithmic_margin(self, q: FloatArray) -> FloatArray | None:
        """``|n_J·v|/‖v‖`` style margin for inverses that have one; ``None`` otherwise."""
        return self._algorithmic_margin_at(self._kinematics(q))

    def stable_surface_functions(self) -> tuple[ScalarFunction, ...] | None:
        """Functions ``h`` whose level sets are the stable surfaces, where known."""
        return None

    def derivative(self, q: ArrayLike) -> FloatArray:
        """``∂G/∂q_k`` as ``(..., n, m, n)``; :meth:`finite_difference` at ``FD_STEP``
        unless overridden."""
        return self.finite_difference(q, FD_STEP)

    def finite_difference(self, q: ArrayLike, step: float) -> FloatArray:
        """``∂G/∂q_k`` as ``(..., n, m, n)`` by
        ``(G(q − 2h) − 8 G(q − h) + 8 G(q + h) − G(q + 2h)) / 12h`` along each joint, with
        ``h = step`` (NaN where a stencil point leaves ``G``'s domain)."""
        q = self.manipulator.check_q(q)
        G = self._evaluate
        with np.errstate(all="ignore"):
            columns = [
                (G(q - 2 * e) - G(q + 2 * e) + 8 * (G(q + e) - G(q - e))) / (12 * step)
                for e in step * np.eye(self.n)
            ]
        return np.stack(columns, axis=-1)

    @abstractmethod
    def _evaluate(self, q: FloatArray) -> FloatArray: ...

    # --- symbolic forms -------------------------------------------------------------

    def symbolic(self) -> sp.Matrix:
        """``G`` as an n×m SymPy matrix in ``q1 … qn``."""
        raise SymbolicError(f"{self.name}: no symbolic form is available")

    def symbolic_distribution(self) -> sp.Matrix:
        """An n×m SymPy matrix whose columns span ``span(G)`` (default: ``G``)."""
        return self.symbolic()

    def symbolic_null_vector(self) -> sp.Matrix:
        """For ``r = 1``: a nonzero n×1 vector orthogonal to ``span(G)`` (a multiple of ``n_G``).

        Only its direction matters for integrability (``ω ∧ dω`` scales by ``f²``), so
        the default is the numerator of the generalized cross product of the columns.
        """
        if self.manipulator.r != 1:
            raise SymbolicError(f"{self.name}: a single null vector exists only for r = 1")
        c = generalized_cross(self.symbolic_distribution()).applyfunc(sp.together)
        common = reduce(sp.lcm, [sp.fraction(e)[1] for e in c])
        return (c * common).applyfunc(sp.cancel)

    def __repr__(self) -> str:
        return f"<{type(self).__name__} of {self.manipulator.name}>"
