"""Product terms ``h_t(q) = Π_j φ_tj(q_j)``: the scalar functions of the gradient bases.

Every family of the design engine (linear, polynomial, trigonometric; see
:mod:`repik.design.bases`) is a set of products of one-joint factors

- ``kind 0``: the Legendre polynomial ``P_k(u_j)`` of the scaled joint
  ``u_j = (q_j − c_j)/s_j`` (``c``, ``s``: the region's centre and half-widths, so
  ``u ∈ [−1, 1]`` on the region and the basis stays well conditioned at any degree;
  ``P_0 = 1``);
- ``kind 1``: ``cos(k q_j)``; ``kind 2``: ``sin(k q_j)`` (``k ≥ 1``, revolute joints),

evaluated with their exact first and second derivatives by the three-term recurrences
``(k+1)P_{k+1} = (2k+1)uP_k − kP_{k−1}``, ``P'_{k+1} = P'_{k−1} + (2k+1)P_k`` (and the
same for ``P''`` from ``P'``). Gradients and Hessians of the products use prefix and
suffix products, so no factor is ever divided out. The same arrays
(``kinds``, ``orders``, ``center``, ``scale``) drive the compiled kernels of
:mod:`repik.fast` and the design file.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
import sympy as sp
from numpy.typing import ArrayLike, NDArray

from repik._symbolic import joint_symbols, nice_constant
from repik._validation import FloatArray, as_batch, as_float_array
from repik.errors import InputError

LEGENDRE, COS, SIN = 0, 1, 2
KIND_NAMES = ("P", "cos", "sin")


@dataclass(frozen=True, eq=False)
class ProductTerms:
    """``T`` product terms in ``n`` joints; see the module docstring.

    ``kinds (T, n)`` int8 in {0, 1, 2}, ``orders (T, n)`` ≥ 0 (a Legendre factor of
    order 0 is 1; trigonometric factors need order ≥ 1), ``center (n,)``, ``scale (n,)`` > 0.
    """

    kinds: NDArray[np.int8]
    orders: NDArray[np.intp]
    center: FloatArray
    scale: FloatArray

    def __post_init__(self) -> None:
        kinds = np.asarray(self.kinds)
        orders = np.asarray(self.orders)
        if kinds.ndim != 2 or kinds.shape != orders.shape or kinds.shape[0] == 0:
            raise InputError(
                f"product terms: kinds and orders must be equal (T, n) arrays with T ≥ 1, "
                f"got {kinds.shape} and {orders.shape}"
            )
        n = kinds.shape[1]
        center = as_float_array(self.center, "center")
        scale = as_float_array(self.scale, "scale")
        if center.shape != (n,) or scale.shape != (n,) or not np.all(scale > 0):
            raise InputError(f"product terms: center and scale must be ({n},), scale > 0")
        if not np.all(np.isin(kinds, (LEGENDRE, COS, SIN))) or np.any(orders < 0):
            raise InputError("product terms: kinds must be 0 (P), 1 (cos), 2 (sin), orders ≥ 0")
        if np.any((kinds != LEGENDRE) & (orders < 1)):
            raise InputError("product terms: cos/sin factors need order ≥ 1")
        for name, value, dtype in (("kinds", kinds, np.int8), ("orders", orders, np.intp)):
            array = np.array(value, dtype=dtype)
            array.setflags(write=False)
            object.__setattr__(self, name, array)
        for name, vector in (("center", center), ("scale", scale)):
            floats = np.array(vector, dtype=np.float64)
            floats.setflags(write=False)
            object.__setattr__(self, name, floats)

    @property
    def size(self) -> int:
        """``T``, the number of terms."""
        return int(self.kinds.shape[0])

    @property
    def n(self) -> int:
        return int(self.kinds.shape[1])

    @cached_property
    def degrees(self) -> NDArray[np.intp]:
        """Total order of each term (Legendre degree plus trigonometric order): ``(T,)``."""
        return np.asarray(self.orders.sum(axis=1), dtype=np.intp)

    def labels(self, joint_names: Sequence[str] | None = None) -> tuple[str, ...]:
        """Readable names such as ``P2(u3)·P1(u1)`` or ``cos(2 q3)``."""
        names = (
            list(joint_names) if joint_names is not None else [f"q{j + 1}" for j in range(self.n)]
        )
        out = []
        for kinds, orders in zip(self.kinds, self.orders, strict=True):
            factors = []
            for j, (kind, k) in enumerate(zip(kinds, orders, strict=True)):
                if kind == LEGENDRE and k > 0:
                    factors.append(f"P{k}(u{j + 1})" if k > 1 or self._scaled(j) else names[j])
                elif kind != LEGENDRE:
                    arg = names[j] if k == 1 else f"{k} {names[j]}"
                    factors.append(f"{KIND_NAMES[kind]}({arg})")
            out.append("·".join(factors) or "1")
        return tuple(out)

    def values(self, q: ArrayLike) -> FloatArray:
        """``h_t(q)``: ``(..., n) → (..., T)``."""
        F, _, _ = self._factors(self._check(q), order=0)
        return np.asarray(np.prod(F, axis=-1))

    def gradients(self, q: ArrayLike) -> FloatArray:
        """``∇h_t(q)`` as columns: ``(..., n) → (..., n, T)``."""
        F, D, _ = self._factors(self._check(q), order=1)
        others = _products_without_one(F)  # (..., T, n): Π_{i≠j} F_i
        return np.swapaxes(D * others, -1, -2)

    def hessians(self, q: ArrayLike) -> FloatArray:
        """``∇²h_t(q)``: ``(..., n) → (..., n, n, T)``."""
        F, D, DD = self._factors(self._check(q), order=2)
        n = self.n
        H = np.empty((*F.shape[:-2], n, n, self.size))
        others = _products_without_one(F)
        for j in range(n):
            H[..., j, j, :] = DD[..., j] * others[..., j]
            for k in range(j + 1, n):
                rest = np.ones(F.shape[:-1])
                for i in range(n):
                    if i not in (j, k):
                        rest = rest * F[..., i]
                H[..., j, k, :] = H[..., k, j, :] = D[..., j] * D[..., k] * rest
        return H

    def expressions(self) -> tuple[sp.Expr, ...]:
        """The terms as SymPy expressions in ``q1 … qn`` (exact: rational centre and scale)."""
        q = joint_symbols(self.n)
        u = [
            (q[j] - nice_constant(float(self.center[j]))) / nice_constant(float(self.scale[j]))
            for j in range(self.n)
        ]
        out = []
        for kinds, orders in zip(self.kinds, self.orders, strict=True):
            expr: sp.Expr = sp.Integer(1)
            for j, (kind, k) in enumerate(zip(kinds, orders, strict=True)):
                if kind == LEGENDRE and k > 0:
                    expr *= sp.expand(sp.legendre(int(k), u[j]))
                elif kind == COS:
                    expr *= sp.cos(int(k) * q[j])
                elif kind == SIN:
                    expr *= sp.sin(int(k) * q[j])
            out.append(expr)
        return tuple(out)

    def spec(self) -> dict[str, Any]:
        """JSON-ready arrays: ``kinds``, ``orders``, ``center``, ``scale``."""
        return {
            "kinds": self.kinds.tolist(),
            "orders": self.orders.tolist(),
            "center": self.center.tolist(),
            "scale": self.scale.tolist(),
        }

    @classmethod
    def from_spec(cls, spec: Any) -> ProductTerms:
        """Inverse of :meth:`spec`; raises :class:`InputError` on malformed data."""
        if not isinstance(spec, dict) or set(spec) != {"kinds", "orders", "center", "scale"}:
            raise InputError("product terms: expected keys kinds, orders, center, scale")
        try:
            return cls(
                np.asarray(spec["kinds"], dtype=np.int8),
                np.asarray(spec["orders"], dtype=np.intp),
                np.asarray(spec["center"], dtype=np.float64),
                np.asarray(spec["scale"], dtype=np.float64),
            )
        except (TypeError, ValueError) as exc:
            raise InputError(f"product terms: malformed arrays ({exc})") from None

    def _scaled(self, j: int) -> bool:
        return bool(self.center[j] != 0.0 or self.scale[j] != 1.0)

    def _check(self, q: ArrayLike) -> FloatArray:
        return as_batch(q, "q", (self.n,))

    def _factors(self, q: FloatArray, order: int) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Factor values, first and second derivatives in ``q_j``: each ``(..., T, n)``."""
        shape = (*q.shape[:-1], self.size, self.n)
        F, D, DD = np.empty(shape), np.zeros(shape), np.zeros(shape)
        for j in range(self.n):
            kinds, orders = self.kinds[:, j], self.orders[:, j]
            qj = q[..., j]
            legendre = kinds == LEGENDRE
            if np.any(legendre):
                u = (qj - self.center[j]) / self.scale[j]
                P = _legendre(u, int(orders[legendre].max()))  # 3 × (K+1) × (...)
                idx = orders[legendre]
                F[..., legendre, j] = np.moveaxis(P[0][idx], 0, -1)
                if order >= 1:
                    D[..., legendre, j] = np.moveaxis(P[1][idx], 0, -1) / self.scale[j]
                if order >= 2:
                    DD[..., legendre, j] = np.moveaxis(P[2][idx], 0, -1) / self.scale[j] ** 2
            for kind in (COS, SIN):
                mask = kinds == kind
                if not np.any(mask):
                    continue
                k = orders[mask].astype(np.float64)
                angle = qj[..., None] * k
                c, s = np.cos(angle), np.sin(angle)
                F[..., mask, j] = c if kind == COS else s
                D[..., mask, j] = -k * s if kind == COS else k * c
                DD[..., mask, j] = -(k**2) * (c if kind == COS else s)
        return F, D, DD


def _legendre(u: FloatArray, degree: int) -> FloatArray:
    """``P_k(u)``, ``P'_k(u)``, ``P''_k(u)`` for ``k = 0 … degree``: ``(3, degree+1, ...)``."""
    out = np.zeros((3, degree + 1, *np.shape(u)))
    out[0, 0] = 1.0
    if degree >= 1:
        out[0, 1] = u
        out[1, 1] = 1.0
    for k in range(1, degree):
        out[0, k + 1] = ((2 * k + 1) * u * out[0, k] - k * out[0, k - 1]) / (k + 1)
        out[1, k + 1] = out[1, k - 1] + (2 * k + 1) * out[0, k]
        out[2, k + 1] = out[2, k - 1] + (2 * k + 1) * out[1, k]
    return out


def _products_without_one(F: FloatArray) -> FloatArray:
    """``Π_{i≠j} F[..., i]`` for every ``j`` by prefix/suffix products: same shape as ``F``."""
    n = F.shape[-1]
    prefix = np.ones_like(F)
    suffix = np.ones_like(F)
    for j in range(1, n):
        prefix[..., j] = prefix[..., j - 1] * F[..., j - 1]
        suffix[..., n - 1 - j] = suffix[..., n - j] * F[..., n - j]
    return prefix * suffix
