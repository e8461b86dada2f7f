"""Gradient bases: families of scalar functions ``h_i`` whose gradients span ``v``.

The direct method (eqs. (12)–(16)) searches ``v = Σ a_i ∇h_i``. The families are

- ``linear``: ``h = q_j`` for the chosen joints (constant gradients ``e_j``, eq. (29));
- ``polynomial``: products of Legendre polynomials ``Π_j P_{k_j}(u_j)`` of total degree
  ``min_degree … degree`` in the chosen joints, ``u_j = (q_j − c_j)/s_j`` the joint
  scaled to ``[−1, 1]`` on the region. Together with ``linear`` they span every
  polynomial of total degree ``≤ degree`` (constants have no gradient);
- ``trigonometric``: ``cos(k q_j)``, ``sin(k q_j)``, ``k = 1 … order``, revolute joints;
- ``expressions``: user functions in the safe grammar of :mod:`repik.expressions`;

and a :class:`GradientBasis` is the union of any of them, in order. All gradients are
exact (:class:`~repik.design.terms.ProductTerms` or SymPy) and batched.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy as sp
from numpy.typing import ArrayLike

from repik._validation import FloatArray, as_batch
from repik.design.terms import COS, LEGENDRE, SIN, ProductTerms
from repik.errors import InputError, UnknownNameError
from repik.expressions import parse_expression
from repik.manipulators.base import Manipulator
from repik.region import Box
from repik.scalar import ScalarFunction

FAMILIES = ("linear", "polynomial", "trigonometric", "expressions")
MAX_TERMS = 5000
# Relative singular-value floor below which a combination of gradients counts as lying in
# the row space of J at every node (round-off level; polynomial approximations of the
# task coordinates stay above it at the degrees one uses).
COMBINATION_TOL = 1e-12
RANK_NODES = 2048


@dataclass(frozen=True, eq=False)
class GradientBasis:
    """``N`` functions: ``terms`` (product terms) followed by ``functions`` (expressions).

    ``spec`` is the list of family tables it was built from (for the design file);
    ``blocks`` the number of functions each family contributed, in order.
    """

    n: int
    terms: ProductTerms | None
    functions: tuple[ScalarFunction, ...]
    labels: tuple[str, ...]
    spec: tuple[dict[str, Any], ...]
    blocks: tuple[int, ...]

    @property
    def size(self) -> int:
        """``N``."""
        return len(self.labels)

    @property
    def is_linear(self) -> bool:
        """Whether every gradient is constant."""
        if self.functions and not all(f.is_linear for f in self.functions):
            return False
        t = self.terms
        return t is None or bool(np.all(t.kinds == LEGENDRE) and np.all(t.degrees <= 1))

    def gradients(self, q: ArrayLike) -> FloatArray:
        """``B(q) = [∇h_1 … ∇h_N]``: ``(..., n) → (..., n, N)``."""
        q = as_batch(q, "q", (self.n,))
        parts = [] if self.terms is None else [self.terms.gradients(q)]
        parts += [f.gradient(q)[..., None] for f in self.functions]
        return np.concatenate(parts, axis=-1)

    def hessians(self, q: ArrayLike) -> FloatArray:
        """``∇²h_i(q)``: ``(..., n) → (..., n, n, N)``."""
        q = as_batch(q, "q", (self.n,))
        parts = [] if self.terms is None else [self.terms.hessians(q)]
        parts += [f.hessian(q)[..., None] for f in self.functions]
        return np.concatenate(parts, axis=-1)

    def expressions(self) -> tuple[sp.Expr, ...]:
        """Every ``h_i`` as a SymPy expression in ``q1 … qn``."""
        head = () if self.terms is None else self.terms.expressions()
        return (*head, *(f.expr for f in self.functions))


def build_basis(
    families: Sequence[dict[str, Any]],
    n: int,
    *,
    region: Box | None = None,
    manipulator: Manipulator | None = None,
) -> GradientBasis:
    """The union of ``families``: tables like ``{"kind": "polynomial", "joints": ["q3"],
    "degree": 7}`` (see the module docstring; joints by name ``q1 … qn``, by the arm's
    joint names, or by 1-based index). ``region`` sets the Legendre scaling (its centre
    and half-widths; 1 for fixed joints); ``manipulator`` checks that trigonometric
    joints are revolute and names joints.
    """
    if isinstance(families, dict) or not families:
        raise InputError(f"basis: give a non-empty list of families ({', '.join(FAMILIES)})")
    if region is not None:
        if region.n != n:
            raise InputError(f"basis: the region bounds {region.n} joints, the arm has {n}")
        half = (region.upper - region.lower) / 2
        center, scale = region.center, np.where(half > 0, half, 1.0)
    else:
        center, scale = np.zeros(n), np.ones(n)
    kinds: list[list[int]] = []
    orders: list[list[int]] = []
    functions: list[ScalarFunction] = []
    blocks: list[int] = []
    spec: list[dict[str, Any]] = []
    seen: dict[tuple[tuple[int, ...], tuple[int, ...]], str] = {}
    for index, family in enumerate(families):
        where = f"basis[{index + 1}]"  # counted from 1, as [[basis]] tables are
        if not isinstance(family, dict) or "kind" not in family:
            raise InputError(f"{where}: a table with a kind ({', '.join(FAMILIES)})")
        kind = family["kind"]
        if kind not in FAMILIES:
            raise UnknownNameError(f"{where}.kind", kind, FAMILIES)
        if kind == "expressions":
            new = _expressions(family, n, where)
            functions += new
            blocks.append(len(new))
        else:
            if functions:
                # Product terms come first in the basis, so the order stays the user's.
                raise InputError(f"{where}: put expression families after the others")
            rows = _family_rows(kind, family, n, where, manipulator)
            for row in rows:
                if row in seen:
                    raise InputError(
                        f"{where}: repeats a function of {seen[row]}; drop one of them"
                    )
                seen[row] = where
            kinds += [list(r[0]) for r in rows]
            orders += [list(r[1]) for r in rows]
            blocks.append(len(rows))
        spec.append(dict(family))
    if len(kinds) + len(functions) > MAX_TERMS:
        raise InputError(
            f"basis: {len(kinds) + len(functions)} functions, more than the limit {MAX_TERMS}"
        )
    terms = (
        ProductTerms(
            np.array(kinds, dtype=np.int8), np.array(orders, dtype=np.intp), center, scale
        )
        if kinds
        else None
    )
    names = None if manipulator is None else manipulator.joint_names
    labels = (*(terms.labels(names) if terms else ()), *(str(f) for f in functions))
    return GradientBasis(n, terms, tuple(functions), labels, tuple(spec), tuple(blocks))


def from_functions(functions: Sequence[ScalarFunction | sp.Expr | str], n: int) -> GradientBasis:
    """A basis of user functions (the ``expressions`` family) from Python objects."""
    if isinstance(functions, str) or not functions:
        raise InputError("basis must be a non-empty sequence of scalar functions h_i(q)")
    items = []
    for i, item in enumerate(functions):
        f = (
            item
            if isinstance(item, ScalarFunction)
            else ScalarFunction(parse_expression(item, n) if isinstance(item, str) else item, n)
        )
        if f.n != n:
            raise InputError(f"basis[{i}] is a function of {f.n} joints, the arm has {n}")
        items.append(f)
    spec = ({"kind": "expressions", "h": [str(f.expr) for f in items]},)
    return GradientBasis(n, None, tuple(items), tuple(str(f) for f in items), spec, (len(items),))


def _family_rows(
    kind: str, family: dict[str, Any], n: int, where: str, manipulator: Manipulator | None
) -> list[tuple[tuple[int, ...], tuple[int, ...]]]:
    if kind == "linear":
        _only(family, ("kind", "joints"), where)
        joints = _joints(family.get("joints"), n, where, manipulator)
        return [((0,) * n, tuple(int(j == i) for i in range(n))) for j in joints]
    if kind == "polynomial":
        _only(family, ("kind", "joints", "degree", "min_degree"), where)
        joints = _joints(family.get("joints"), n, where, manipulator)
        degree = _integer(family.get("degree"), f"{where}.degree", 1)
        low = _integer(family.get("min_degree", 2), f"{where}.min_degree", 1)
        if low > degree:
            raise InputError(f"{where}: min_degree = {low} exceeds degree = {degree}")
        k = len(joints)  # products of total degree low … degree in k joints, counted first
        size = math.comb(degree + k, k) - math.comb(low - 1 + k, k)
        _check_size(size, f"{where}.degree", f"degree {degree} in {k} joint(s)")
        rows = []
        for total in range(low, degree + 1):
            for combo in itertools.combinations_with_replacement(joints, total):
                order = [0] * n
                for j in combo:
                    order[j] += 1
                rows.append(((0,) * n, tuple(order)))
        return rows
    _only(family, ("kind", "joints", "order"), where)
    joints = _joints(family.get("joints"), n, where, manipulator)
    if manipulator is not None:
        prismatic = [manipulator.joint_names[j] for j in joints if not _revolute(manipulator, j)]
        if prismatic:
            raise InputError(
                f"{where}: trigonometric terms need revolute joints; {', '.join(prismatic)} "
                "is prismatic (use a polynomial family for it)"
            )
    top = _integer(family.get("order"), f"{where}.order", 1)
    _check_size(2 * top * len(joints), f"{where}.order", f"order {top} in {len(joints)} joint(s)")
    rows = []
    for j in joints:
        for k in range(1, top + 1):
            for trig in (COS, SIN):
                kinds = tuple(trig if i == j else LEGENDRE for i in range(n))
                rows.append((kinds, tuple(k if i == j else 0 for i in range(n))))
    return rows


def _expressions(family: dict[str, Any], n: int, where: str) -> list[ScalarFunction]:
    _only(family, ("kind", "h"), where)
    h = family.get("h")
    if isinstance(h, str):
        h = [h]
    if not isinstance(h, list) or not h or not all(isinstance(e, str) for e in h):
        raise InputError(f"{where}.h: a non-empty list of expressions in q1..q{n}")
    return [ScalarFunction(parse_expression(e, n), n) for e in h]


def _joints(value: Any, n: int, where: str, manipulator: Manipulator | None) -> list[int]:
    """Joint indices (0-based, sorted, unique) from names or 1-based integers; all by default."""
    if value is None:
        return list(range(n))
    if isinstance(value, str | int) or not isinstance(value, list) or not value:
        raise InputError(f"{where}.joints: a non-empty list of joints (q1..q{n} or 1..{n})")
    names = [f"q{i + 1}" for i in range(n)]
    arm_names = list(manipulator.joint_names) if manipulator is not None else []
    out = set()
    for item in value:
        if isinstance(item, bool):
            item = None
        if isinstance(item, int) and 1 <= item <= n:
            out.add(item - 1)
        elif isinstance(item, str) and item in names:
            out.add(names.index(item))
        elif isinstance(item, str) and item in arm_names:
            out.add(arm_names.index(item))
        else:
            valid = ", ".join(names + [a for a in arm_names if a not in names])
            raise InputError(f"{where}.joints: unknown joint {item!r}; valid: {valid} or 1..{n}")
    return sorted(out)


def _check_size(size: int, key: str, what: str) -> None:
    if size > MAX_TERMS:
        raise InputError(
            f"{key}: {what} gives {size} functions, more than the {MAX_TERMS} a basis may have"
        )


def _integer(value: Any, key: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise InputError(f"{key}: an integer ≥ {minimum}, got {value!r}")
    return value


def _only(family: dict[str, Any], allowed: Sequence[str], where: str) -> None:
    unknown = sorted(set(family) - set(allowed))
    if unknown:
        raise InputError(
            f"{where}: unknown key(s) {', '.join(unknown)} for kind = {family['kind']!r}; "
            f"valid: {', '.join(allowed)}"
        )


def _revolute(manipulator: Manipulator, j: int) -> bool:
    return str(manipulator.joint_kinds[j]).upper().startswith("R")


def check_span(
    B: FloatArray,
    b: FloatArray,
    labels: Sequence[str],
    tol: float = 1e-10,
    *,
    between: tuple[FloatArray, FloatArray, FloatArray] | None = None,
) -> None:
    """Refuse bases that cannot augment ``J``: ``B (P, n, N)``, ``b = N_Jᵀ B`` as ``(P, r, N)``
    at the nodes; ``between = (points (Q, n), B (Q, n, N), b (Q, r, N))`` at an
    independent sample.

    A function whose gradient (or a combination of gradients) lies in the row space of
    ``J`` everywhere (``N_Jᵀ∇h ≡ 0``) makes ``[J; vᵀ]`` singular along that direction;
    linearly dependent gradients make the coefficients non-unique. A function or
    combination that is degenerate at every node but not at a point of ``between`` is
    invisible to the quadrature (the cost would not see it): refused too, naming the
    point, since only more or other nodes can resolve it.
    """
    everywhere = B if between is None else np.concatenate([B, between[1]])
    scale = np.linalg.norm(everywhere, axis=1).max(axis=0)  # (N,)
    N = B.shape[-1]
    for i in range(N):
        if scale[i] > 0 and np.abs(b[..., i]).max() > tol * scale[i]:
            continue
        if between is not None and scale[i] > 0:
            seen = np.abs(between[2][..., i]).max(axis=-1)
            if seen.max() > tol * scale[i]:
                where = np.array2string(between[0][int(np.argmax(seen))], precision=4)
                raise InputError(
                    f"basis function {i + 1} ({labels[i]}): N_Jᵀ∇h vanishes at every "
                    f"quadrature node but not at q = {where}, so the quadrature cannot see "
                    "it; raise the quadrature points or change the rule"
                )
        raise InputError(
            f"basis function {i + 1} ({labels[i]}): its gradient lies in the row space of "
            "J at every node (N_Jᵀ∇h ≡ 0), so it cannot augment J; drop it from the basis"
        )
    _check_rank(B, scale, tol, "the gradients are linearly dependent", between, 1)
    _check_rank(
        b,
        scale,
        COMBINATION_TOL,
        "combination(s) of the gradients lie in the row space of J",
        between,
        2,
    )


def _check_rank(
    M: FloatArray,
    scale: FloatArray,
    tol: float,
    what: str,
    between: tuple[FloatArray, FloatArray, FloatArray] | None,
    part: int,
) -> None:
    """Refuse if ``M (P, ·, N)`` has rank below ``N`` at the nodes: as aliasing if the
    ``part`` of ``between`` has full rank, as a degenerate basis otherwise."""
    N = M.shape[-1]
    missing = N - _rank(_subsample(M).reshape(-1, N) / scale, tol)
    if missing == 0:
        return
    if (
        between is not None
        and _rank(_subsample(np.concatenate([M, between[part]])).reshape(-1, N) / scale, tol) == N
    ):
        raise InputError(
            f"basis: {missing} {what} at every quadrature node but not on an independent "
            f"sample of {between[0].shape[0]} points, so the quadrature cannot tell them "
            "apart; raise the quadrature points or change the rule"
        )
    if part == 1:
        raise InputError(f"basis: {what} on the region")
    raise InputError(
        f"basis: {missing} {what} at every node (functions of the task coordinates alone); "
        "drop such functions"
    )


def _subsample(M: FloatArray) -> FloatArray:
    """At most ``RANK_NODES`` rows drawn at random (a stride would alias a tensor grid): a
    dependence that holds there but not on the whole set would be a coincidence of
    measure zero."""
    if M.shape[0] <= RANK_NODES:
        return M
    return M[np.random.default_rng(0).choice(M.shape[0], RANK_NODES, replace=False)]


def _rank(M: FloatArray, tol: float) -> int:
    """Numerical rank: singular values above ``tol`` times the largest."""
    sigma = np.linalg.svd(M, compute_uv=False)
    return int(np.sum(sigma > tol * sigma[0])) if sigma.size and sigma[0] > 0 else 0
