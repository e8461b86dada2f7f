"""Joint-space regions: boxes of joint bounds, with sampling and quadrature.

A :class:`Box` bounds every joint; a joint whose lower and upper bounds coincide is
*fixed* and does not count in the measure (the paper's region is a box in ``θ₃``
alone: the PPR arm's ``d₁, d₂`` leave ``J`` unchanged and integrate to a constant
factor). Integrals over the box are ``∫ f dq_free``: tensor Gauss–Legendre over the
free joints (:meth:`Box.gauss_legendre`) for few free joints, scrambled Sobol points
(:meth:`Box.sobol`, equal weights ``|Ω|/P``) for many; :meth:`Box.quadrature` picks by
name and returns a :class:`Quadrature`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from repik._validation import FloatArray, as_vector, count
from repik.errors import InputError, UnknownNameError
from repik.limits import MAX_GAUSS_POINTS, MAX_POINTS

RULES = ("gauss-legendre", "sobol")
# Free joints up to which rule = "auto" uses the tensor Gauss–Legendre product.
TENSOR_MAX_DIM = 3


@dataclass(frozen=True, eq=False)
class Quadrature:
    """Nodes ``(P, n)`` and weights ``(P,)`` of a rule over a :class:`Box`.

    ``rule`` is ``"gauss-legendre"`` (``points`` per free joint) or ``"sobol"``
    (``points`` in all, a power of two, scrambled with ``seed``).
    """

    nodes: FloatArray
    weights: FloatArray
    rule: str
    points: int
    seed: int | None = None

    @property
    def size(self) -> int:
        """``P``, the number of nodes."""
        return int(self.weights.shape[0])

    def integrate(self, values: FloatArray) -> float:
        """``Σ_p w_p f(q_p)`` for ``values = f(nodes)`` of shape ``(P,)``."""
        return float(self.weights @ values)


@dataclass(frozen=True)
class Box:
    """``lower ≤ q ≤ upper`` componentwise; shapes ``(n,)``."""

    lower: FloatArray
    upper: FloatArray

    def __post_init__(self) -> None:
        lower = as_vector(self.lower, "lower")
        upper = as_vector(self.upper, "upper", lower.shape[0])
        if np.any(upper < lower):
            raise InputError(
                f"region: upper bounds {upper} must not be below lower bounds {lower}"
            )
        object.__setattr__(self, "lower", lower)
        object.__setattr__(self, "upper", upper)

    @classmethod
    def around(cls, nominal: ArrayLike, intervals: Mapping[int, tuple[float, float]]) -> Box:
        """Joints fixed at ``nominal`` except ``intervals[i] = (a, b)`` for joint index ``i``."""
        q0 = as_vector(nominal, "nominal")
        lower, upper = q0.copy(), q0.copy()
        for index, interval in intervals.items():
            a, b = as_vector(interval, f"interval of joint {index}", 2)
            if isinstance(index, bool) or not isinstance(index, int | np.integer):
                raise InputError(f"region: joint index {index!r} must be an integer")
            if not 0 <= index < q0.shape[0]:
                raise InputError(f"region: joint index {index} outside 0..{q0.shape[0] - 1}")
            lower[index], upper[index] = float(a), float(b)
        return cls(lower, upper)

    @property
    def n(self) -> int:
        return int(self.lower.shape[0])

    @property
    def free(self) -> tuple[int, ...]:
        """Indices of the joints that vary in the box."""
        return tuple(int(i) for i in np.flatnonzero(self.upper > self.lower))

    @property
    def measure(self) -> float:
        """Volume over the free joints (1 for a point)."""
        return float(np.prod((self.upper - self.lower)[list(self.free)]))

    @property
    def center(self) -> FloatArray:
        return (self.lower + self.upper) / 2

    def first_exit(self, q: ArrayLike, rtol: float = 1e-9) -> tuple[int, int] | None:
        """The first row of ``q: (k, n)`` outside the box and the first joint out there,
        or ``None``; bounds are widened by ``rtol`` times each joint's width (at least 1)."""
        q = np.atleast_2d(np.asarray(q, dtype=np.float64))
        tol = rtol * np.maximum(self.upper - self.lower, 1.0)
        out = (q < self.lower - tol) | (q > self.upper + tol)
        rows = np.flatnonzero(np.any(out, axis=1))
        if rows.size == 0:
            return None
        row = int(rows[0])
        return row, int(np.flatnonzero(out[row])[0])

    def sample(self, size: int, seed: int | None = 0) -> FloatArray:
        """``size`` uniform random configurations in the box: ``(size, n)``."""
        size = count(size, "size", maximum=MAX_POINTS)
        rng = np.random.default_rng(seed)
        return self.lower + rng.random((size, self.n)) * (self.upper - self.lower)

    def grid(self, points_per_joint: int) -> FloatArray:
        """A tensor grid including the bounds, over the free joints: ``(k, n)``."""
        points_per_joint = count(points_per_joint, "points_per_joint", 2)
        self.check_tensor(points_per_joint)
        axes = [np.linspace(self.lower[i], self.upper[i], points_per_joint) for i in self.free]
        return self._tensor(axes)

    def gauss_legendre(self, points_per_joint: int) -> tuple[FloatArray, FloatArray]:
        """Nodes ``(k, n)`` and weights ``(k,)`` of tensor Gauss–Legendre over the free joints.

        Exact for polynomials of degree ``2·points_per_joint − 1`` in each free joint;
        ``points_per_joint`` ≤ :data:`~repik.limits.MAX_GAUSS_POINTS`.
        """
        points_per_joint = count(points_per_joint, "points_per_joint", 1, MAX_GAUSS_POINTS)
        self.check_tensor(points_per_joint)
        x, w = np.polynomial.legendre.leggauss(points_per_joint)
        axes, weights = [], []
        for i in self.free:
            half = (self.upper[i] - self.lower[i]) / 2
            axes.append(self.center[i] + half * x)
            weights.append(half * w)
        nodes = self._tensor(axes)
        if not weights:
            return nodes, np.ones(1)
        tensor = np.ones(1)
        for w_axis in weights:
            tensor = np.multiply.outer(tensor, w_axis).ravel()
        return nodes, tensor

    def sobol(self, points: int, seed: int = 0) -> tuple[FloatArray, FloatArray]:
        """``points`` (rounded up to a power of two) scrambled Sobol nodes, weights ``|Ω|/P``.

        Quasi-Monte Carlo (SciPy ``qmc.Sobol``) over the free joints; the error falls
        like ``O(P⁻¹ (log P)^d)`` for smooth integrands, against ``O(P^{-1/2})`` for
        random points.
        """
        points = count(points, "points", maximum=MAX_POINTS)  # before SciPy's import
        from scipy.stats import qmc

        free = list(self.free)
        exponent = max(int(np.ceil(np.log2(points))), 0)
        size = 2**exponent
        if not free:
            return self.lower[None, :].copy(), np.ones(1)
        unit = qmc.Sobol(len(free), scramble=True, seed=seed).random_base2(exponent)
        nodes = np.tile(self.lower, (size, 1))
        nodes[:, free] = self.lower[free] + unit * (self.upper - self.lower)[free]
        return nodes, np.full(size, self.measure / size)

    def quadrature(
        self, rule: str = "auto", points: int | None = None, seed: int = 0
    ) -> Quadrature:
        """The rule ``"gauss-legendre"``, ``"sobol"`` or ``"auto"`` (Gauss–Legendre for up to
        ``TENSOR_MAX_DIM`` free joints, Sobol beyond). ``points``: per free joint for
        Gauss–Legendre (default 32), in all for Sobol (default 4096).
        """
        rule = self.rule_for(rule)
        if rule == "gauss-legendre":
            points = 32 if points is None else count(points, "points")
            nodes, weights = self.gauss_legendre(points)
            return Quadrature(nodes, weights, rule, points)
        points = 4096 if points is None else count(points, "points")
        nodes, weights = self.sobol(points, seed)
        return Quadrature(nodes, weights, rule, int(weights.shape[0]), seed)

    def rule_for(self, rule: str) -> str:
        """The rule :meth:`quadrature` uses for ``rule``: ``"auto"`` resolved to
        Gauss–Legendre up to ``TENSOR_MAX_DIM`` free joints and Sobol beyond."""
        if rule == "auto":
            return "gauss-legendre" if len(self.free) <= TENSOR_MAX_DIM else "sobol"
        if rule not in RULES:
            raise UnknownNameError("quadrature rule", rule, ("auto", *RULES))
        return rule

    def check_tensor(self, points_per_joint: int) -> None:
        """Refuse a tensor rule of more than ``MAX_POINTS`` nodes over the free joints,
        by counting them, before any is built."""
        free = len(self.free)
        if points_per_joint**free > MAX_POINTS:
            raise InputError(
                f"{points_per_joint} points per joint over {free} free joints make "
                f"{points_per_joint}^{free} nodes, more than {MAX_POINTS}; use fewer points "
                "or the Sobol rule"
            )

    def _tensor(self, axes: list[FloatArray]) -> FloatArray:
        free = self.free
        if not free:
            return self.lower[None, :].copy()
        mesh = np.meshgrid(*axes, indexing="ij")
        points = np.tile(self.lower, (mesh[0].size, 1))
        for index, values in zip(free, mesh, strict=True):
            points[:, index] = values.ravel()
        return points
