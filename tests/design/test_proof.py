"""The margin proof: affine enclosures against dense sampling, the bound against an
independent dense search plus local minimisation (PPR, 3R and a Panda box),
planted near-singularities.

Independent references: the arms' own numeric ``J`` and ``n_J`` (SVD null space) and
the basis's own gradients, on dense random points of each box; SciPy's bounded
``minimize`` started here from the worst of a fresh random sample.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.optimize import minimize
from scipy.spatial.transform import Rotation

from repik.design.affine import AffineForm, variables
from repik.design.bases import build_basis
from repik.design.enclosure import MarginEnclosure
from repik.design.enclosure_basis import gradient_forms
from repik.design.enclosure_kinematics import jacobian_jets, null_space_rows
from repik.design.enclosure_null import null_vector, preconditioner
from repik.design.engine import design_inverse
from repik.design.proof import prove_margin
from repik.design.span import null_space_basis_for
from repik.experiment.design_store import margin_status
from repik.manipulators import PlanarChain, panda, ppr_arm
from repik.region import Box

PPR_REGION = Box([0, 0, -np.pi / 12], [0, 0, np.pi / 12])
ARM3 = PlanarChain("RRR", [1.0, 0.8, 0.6])
BOX3 = Box([0.1, 0.8, 0.5], [0.9, 1.6, 1.3])


def true_margin(arm, basis, a, region, q):  # type: ignore[no-untyped-def]
    v = basis.gradients(q) @ a
    n = null_space_basis_for(arm, region, q)[..., 0]
    return np.abs(np.sum(n * v, axis=-1)) / np.linalg.norm(v, axis=-1)


def dense_minimum(arm, basis, a, region, seed=0):  # type: ignore[no-untyped-def]
    """Random points plus bounded local minimisation from the worst ten."""
    free = list(region.free)
    q = region.sample(20000, seed=seed)
    values = true_margin(arm, basis, a, region, q)
    best = float(values.min())
    for k in np.argsort(values)[:10]:
        start = q[k].copy()

        def f(x, base=start):  # type: ignore[no-untyped-def]
            base[free] = x
            return float(true_margin(arm, basis, a, region, base[None])[0])

        bounds = list(zip(region.lower[free], region.upper[free], strict=True))
        best = min(best, float(minimize(f, q[k][free], bounds=bounds).fun))
    return best


@pytest.mark.parametrize("arm_name", ["ppr", "rrr", "panda"])
def test_affine_enclosure_contains_the_margin_on_dense_points(arm_name: str) -> None:
    rng = np.random.default_rng(5)
    if arm_name == "ppr":
        arm, region, fam = (
            ppr_arm(),
            PPR_REGION,
            [{"kind": "polynomial", "joints": ["q3"], "degree": 5}, {"kind": "linear"}],
        )
    elif arm_name == "rrr":
        arm, region, fam = ARM3, BOX3, [{"kind": "linear"}, {"kind": "trigonometric", "order": 2}]
    else:
        q0 = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785])
        arm, region, fam = (
            panda(),
            Box(q0 - 0.3, q0 + 0.3),
            [{"kind": "linear"}, {"kind": "polynomial", "degree": 2}],
        )
    basis = build_basis(fam, arm.n, region=region, manipulator=arm)
    a = rng.normal(size=basis.size) * 0.05
    a[: arm.n] += 1.0
    enclosure = MarginEnclosure.build(arm, basis, a, region)
    centre = region.sample(64, seed=1)
    half = 0.01 * (region.upper - region.lower)
    lo, hi = np.maximum(centre - half, region.lower), np.minimum(centre + half, region.upper)
    form = enclosure.over(lo, hi, region.free)
    lower, upper = form.lower(), form.upper()
    positive = lower > 0  # there the margin keeps its sign and |m| ∈ [lower, upper]
    assert positive.mean() > 0.2  # random coefficients: many boxes straddle a sign change
    for _ in range(20):
        q = lo + rng.random(lo.shape) * (hi - lo)
        m = true_margin(arm, basis, a, region, q)[positive]
        assert np.all(m >= lower[positive]) and np.all(m <= upper[positive])
    assert np.median(upper[positive] - lower[positive]) < 0.2  # not vacuous


@pytest.mark.parametrize("arm_name", ["rrr", "panda"])
def test_gradient_forms_hold_the_basis_gradients_at_dense_points(arm_name: str) -> None:
    """``v = Σ_t a_t ∇h_t`` over boxes (constant factors left out of the products)
    against the basis's own gradients at vertices and random points: within ``r`` of
    the linear part at each point."""
    if arm_name == "rrr":
        arm, region = ARM3, BOX3
        fam = [
            {"kind": "linear"},
            {"kind": "trigonometric", "order": 2},
            {"kind": "polynomial", "degree": 3},
        ]
    else:
        q0 = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785])
        arm, region = panda(), Box(q0 - 0.3, q0 + 0.3)
        fam = [{"kind": "linear"}, {"kind": "polynomial", "degree": 3}]
    basis = build_basis(fam, arm.n, region=region, manipulator=arm)
    assert basis.terms is not None
    rng = np.random.default_rng(8)
    a = rng.normal(size=basis.size)
    centre = region.sample(32, seed=4)
    half = 0.05 * (region.upper - region.lower)
    v = gradient_forms(basis.terms, a, centre - half, centre + half, region.free)
    x0 = np.stack([x.x0 for x in v], -1)
    g = np.stack([x.g for x in v], -2)
    r = np.stack([x.r for x in v], -1)
    for k in range(20):
        eps = rng.choice([-1.0, 1.0], centre.shape) if k % 2 else rng.uniform(-1, 1, centre.shape)
        exact = basis.gradients(centre + half * eps) @ a
        linear = x0 + np.einsum("bkd,bd->bk", g, eps[:, list(region.free)])
        assert np.all(np.abs(exact - linear) <= r + 1e-12)
    assert np.median(r) < 0.5 * np.median(np.abs(g).sum(-1))  # not vacuous


def _hat(p: np.ndarray) -> np.ndarray:
    zero = np.zeros(p.shape[:-1])
    x, y, z = p[..., 0], p[..., 1], p[..., 2]
    return np.stack(
        [np.stack([zero, -z, y], -1), np.stack([z, zero, -x], -1), np.stack([-y, x, zero], -1)], -2
    )


def link_frame_jacobian(arm, q):  # type: ignore[no-untyped-def]
    """``J'' = A⁻¹ T⁻¹ J`` from the arm's own geometric Jacobian and pose: the spatial
    twists (``T⁻¹``, reference point from the tip to the origin) seen from the frame
    ``X = base F₁ M₁(q₁)`` (``A⁻¹``), with SciPy's rotation for ``M₁``."""
    J = arm.geometric_jacobian(q)
    p = arm.pose(q)[..., :3, 3]
    eye, zero = np.broadcast_to(np.eye(3), (*q.shape[:-1], 3, 3)), np.zeros((*q.shape[:-1], 3, 3))
    T_inv = np.block([[eye, _hat(p)], [zero, eye]])
    joint = arm.joints[0]
    M = np.zeros((*q.shape[:-1], 4, 4))
    M[..., :3, :3] = Rotation.from_rotvec(q[..., :1] * joint.axis).as_matrix()
    M[..., 3, 3] = 1.0
    X = arm.base @ joint.origin @ M
    Rt = np.swapaxes(X[..., :3, :3], -1, -2)
    A_inv = np.block([[Rt, -Rt @ _hat(X[..., :3, 3])], [zero, Rt]])
    return A_inv @ T_inv @ J


def test_link_frame_rows_hold_the_reference_and_share_the_null_space() -> None:
    """``J''`` of :func:`null_space_rows` against the reference at vertices and random
    points of Panda boxes (within ``r`` of the linear part), and ``J n'' = 0``."""
    arm = panda()
    q0 = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785])
    region = Box(q0 - 0.3, q0 + 0.3)
    half = 0.05
    centre = region.sample(32, seed=3)
    rows = null_space_rows(arm, variables(centre - half, centre + half, region.free))
    x0 = np.array([[x.x0 for x in row] for row in rows]).transpose(2, 0, 1)  # (B, 6, 7)
    g = np.array([[x.g for x in row] for row in rows]).transpose(2, 0, 1, 3)
    r = np.array([[x.r for x in row] for row in rows]).transpose(2, 0, 1)
    rng = np.random.default_rng(6)
    for k in range(20):
        eps = rng.choice([-1.0, 1.0], centre.shape) if k % 2 else rng.uniform(-1, 1, centre.shape)
        q = centre + half * eps
        reference = link_frame_jacobian(arm, q)
        linear = x0 + np.einsum("bijd,bd->bij", g, eps)
        assert np.all(np.abs(reference - linear) <= r + 1e-12)
        null = np.linalg.svd(reference)[2][..., -1, :]
        assert np.max(np.abs(arm.jacobian(q) @ null[..., None])) < 1e-12
    assert np.all(np.abs(g[..., 0]) == 0) and np.all(np.abs(g[..., 6]) == 0)  # no q₁, q₇
    assert np.median(r) < 0.2 * np.median(np.abs(g).sum(-1))  # not vacuous


@pytest.mark.parametrize("half", [0.003, 0.02])
def test_preconditioned_null_vector_encloses_the_null_vector_on_dense_points(
    half: float,
) -> None:
    """``n(q) = n₀ + N₀ y`` is the null vector of ``J(q)`` (SVD) scaled so that it lies
    in ``n₀ + range N₀``; at dense points ``q = c + δ ⊙ ε`` of each box it must lie
    within ``r`` of the linear part ``x₀ + g·ε`` (the affine promise, not just the hull)."""
    arm = panda()
    q0 = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785])
    region = Box(q0 - 0.3, q0 + 0.3)
    centre = region.sample(32, seed=2)
    lo, hi = centre - half, centre + half
    J = jacobian_jets(arm, variables(lo, hi, region.free))
    n = null_vector(J).components()
    x0 = np.stack([x.x0 for x in n], axis=-1)
    g = np.stack([x.g for x in n], axis=-2)  # (B, n, d)
    r = np.stack([x.r for x in n], axis=-1)
    assert np.all(np.isfinite(r))
    J0 = np.stack([np.stack([x.x0 for x in row], axis=-1) for row in J], axis=-2)
    n0, N0, _ = preconditioner(J0)
    frame = np.concatenate([n0[..., None], N0], axis=-1)  # [n₀ N₀], (B, n, n)
    rng = np.random.default_rng(4)
    for _ in range(20):
        eps = rng.uniform(-1, 1, lo.shape)
        eps[: len(eps) // 2] = np.sign(eps[: len(eps) // 2])  # vertices, where it is worst
        q = centre + half * eps
        u = np.linalg.svd(arm.jacobian(q))[2][..., -1, :]  # unit null vector
        beta = np.linalg.solve(frame, u[..., None])[..., 0, 0]
        exact = u / beta[..., None]
        linear = x0 + np.einsum("bkd,bd->bk", g, eps)
        assert np.all(np.abs(exact - linear) <= r + 1e-12)
    assert np.median(r) < 2 * half  # not vacuous (the components are of order 0.1 to 1)


@pytest.mark.parametrize("scale", [0.01, 0.05])
def test_null_vector_of_an_exactly_affine_J_holds_the_second_order_term(scale: float) -> None:
    """``J(ε) = J₀ + Σ_k J_k ε_k`` exactly (no remainder), so only the Neumann bound of
    ``y + b`` covers the null vector's curvature: at vertices it must still hold, and so
    must ``n·v`` (``v`` exactly affine too) and ``‖n‖²`` in their rearranged forms."""
    rng = np.random.default_rng(7)
    B, m, d = 16, 4, 3
    J0 = rng.normal(size=(B, m, m + 1))
    Jk = scale * rng.normal(size=(B, m, m + 1, d))
    rows = [
        [AffineForm(J0[:, a, b], Jk[:, a, b], np.zeros(B)) for b in range(m + 1)] for a in range(m)
    ]
    null = null_vector(rows)
    n = null.components()
    x0 = np.stack([x.x0 for x in n], axis=-1)
    g = np.stack([x.g for x in n], axis=-2)
    r = np.stack([x.r for x in n], axis=-1)
    v0, Vk = rng.normal(size=(B, m + 1)), scale * rng.normal(size=(B, m + 1, d))
    dot = null.dot([AffineForm(v0[:, k], Vk[:, k], np.zeros(B)) for k in range(m + 1)])
    norm2 = null.norm2()
    n0, N0, _ = preconditioner(J0)
    frame = np.concatenate([n0[..., None], N0], axis=-1)
    finite = np.all(np.isfinite(r), axis=-1)
    assert finite.mean() > 0.5
    gap = 0.0
    for eps in itertools.product([-1.0, 1.0], repeat=d):
        e = np.array(eps)
        u = np.linalg.svd(J0 + Jk @ e)[2][..., -1, :]
        beta = np.linalg.solve(frame, u[..., None])[..., 0, 0]
        exact = u / beta[..., None]
        miss = np.abs(exact - (x0 + g @ e)) - r
        assert np.all(miss[finite] <= 1e-12)
        gap = max(gap, float(np.max((np.abs(exact - (x0 + g @ e)) / r)[finite])))
        for form, value in [
            (dot, np.sum(exact * (v0 + Vk @ e), -1)),
            (norm2, np.sum(exact**2, -1)),
        ]:
            assert np.all((np.abs(value - (form.x0 + form.g @ e)) <= form.r + 1e-12)[finite])
    assert gap > 0.01  # the second-order term is really there to be covered


def test_affine_forms_enclose_products_and_functions_of_a_box() -> None:
    lo, hi = np.array([[0.2, -0.4]]), np.array([[0.5, 0.3]])
    x, y = variables(lo, hi, (0, 1))
    f = ((x * y).cos() + (x * x + 1.0).sqrt()) / (y.sin() + 2.0)
    grid = np.stack(np.meshgrid(np.linspace(0.2, 0.5, 201), np.linspace(-0.4, 0.3, 201)), -1)
    X, Y = grid[..., 0], grid[..., 1]
    exact = (np.cos(X * Y) + np.sqrt(X * X + 1)) / (np.sin(Y) + 2)
    assert f.lower()[0] <= exact.min() and exact.max() <= f.upper()[0]
    assert f.upper()[0] - f.lower()[0] < 3 * (exact.max() - exact.min())  # not vacuous


@pytest.mark.parametrize("which", ["ppr", "rrr", "panda"])
def test_proven_bound_never_exceeds_dense_search_and_observed_min(which: str) -> None:
    if which == "ppr":
        fam = [{"kind": "linear"}, {"kind": "polynomial", "joints": ["q3"], "degree": 7}]
        result = design_inverse(ppr_arm(), fam, PPR_REGION, points=32, epsilon=0.05, verify=None)
    elif which == "panda":  # seven free joints, the null vector from link-frame twists
        q0 = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785])
        fam = [{"kind": "linear"}, {"kind": "polynomial", "degree": 2}]
        box = Box(q0 - 0.2, q0 + 0.2)
        result = design_inverse(panda(), fam, box, points=64, epsilon=0.05, verify=None)
    else:
        fam = [{"kind": "linear"}, {"kind": "polynomial", "degree": 2}]
        result = design_inverse(ARM3, fam, BOX3, points=8, epsilon=0.05, verify=None)
    margin = result.margin
    assert margin.proof is not None and margin.proof.proven and margin.certified is not None
    assert margin.certified >= 0.05
    reference = dense_minimum(
        result.manipulator, result.basis, result.coefficients[:, 0], result.region
    )
    assert margin.certified <= reference
    assert margin.certified <= margin.observed_min <= margin.sample_min
    assert margin.observed_min == pytest.approx(reference, abs=1e-6)


def planted(depth: float) -> tuple[PlanarChain, object, np.ndarray, Box]:
    """The PPR arm with ``v = ∇(θ₃ − β d₂ … )`` tuned so that the margin dips to
    ``depth`` only near the corner θ₃ = 0 of the box."""
    arm, region = ppr_arm(), Box([0, 0, 0.0], [0, 0, np.pi / 12])
    basis = build_basis([{"kind": "linear"}], 3, region=region, manipulator=arm)
    # v = (0, β, 1): n_J·v/‖v‖ = (1 − β cos θ₃)/(√2 √(1+β²)), smallest at θ₃ = 0.
    t = 0.0  # the margin is smallest where cos θ₃ is largest: the corner θ₃ = 0
    target = depth * np.sqrt(2)
    # solve (1 − β c)/√(1+β²) = target for β > 0 (decreasing in β near this root)
    from scipy.optimize import brentq

    beta = brentq(lambda b: (1 - b * np.cos(t)) / np.sqrt(1 + b * b) - target, 0.0, 1 / np.cos(t))
    # the linear family's θ₃ term is the Legendre P₁ of θ₃ scaled to the box: ∇ = 1/s
    s = np.pi / 24
    return arm, basis, np.array([0.0, beta, s]), region


def test_planted_near_singularity_is_proven_only_after_subdividing() -> None:
    arm, basis, a, region = planted(0.0502)
    proof = prove_margin(arm, basis, a, region, 0.05, seconds=60)
    reference = dense_minimum(arm, basis, a, region)
    assert reference == pytest.approx(0.0502, abs=1e-6)
    assert proof.proven and proof.bound is not None and 0.05 <= proof.bound <= reference
    easy = prove_margin(*planted(0.3), 0.05, seconds=60)
    assert easy.proven and easy.boxes == 1  # far above ε: one box
    assert proof.boxes > 4  # just above ε: the corner was subdivided


def test_a_watched_proof_reports_its_boxes_and_proves_the_same(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import repik.design.proof

    monkeypatch.setattr(repik.design.proof, "EVERY_S", 0.0)  # report at every step
    said: list[str] = []
    watched = prove_margin(*planted(0.0502), 0.05, seconds=60, progress=said.append)
    quiet = prove_margin(*planted(0.0502), 0.05, seconds=60)
    assert (watched.status, watched.bound, watched.boxes) == (
        quiet.status,
        quiet.bound,
        quiet.boxes,
    )
    assert len(said) >= 2 and all(line.startswith("proving the margin: ") for line in said)
    assert "0 boxes examined, 1 open" in said[0]


def test_planted_singularity_below_epsilon_is_refused_with_the_configuration() -> None:
    arm, basis, a, region = planted(0.049)
    proof = prove_margin(arm, basis, a, region, 0.05, seconds=60)
    assert proof.status == "refuted" and proof.counterexample is not None
    assert true_margin(arm, basis, a, region, proof.counterexample[None])[0] < 0.05
    assert "q = [" in proof.reason


def test_unsupported_designs_say_so_plainly() -> None:
    basis = build_basis(
        [
            {"kind": "expressions", "h": ["q3**2"]},
        ],
        3,
    )
    proof = prove_margin(ppr_arm(), basis, np.array([1.0]), PPR_REGION, 0.05)
    assert proof.status == "unsupported" and "expression" in proof.reason


def test_old_design_files_read_as_sampled_not_proven() -> None:
    old = {"margin": 0.98, "margins": {"epsilon": 0.05, "certified": 0.98}}
    assert margin_status(old) == "margin 0.98: sampled, not proven"


def test_the_split_reach_names_a_joint_that_moves_only_v() -> None:
    """The Panda's null space does not depend on q₁ (J is a rotation of the rest about
    the base axis), so on a box wide in q₁ and narrow elsewhere only ``v = B(q)a``
    moves with q₁: the reach must still name q₁, at least ``Σ_i |∂v_i/∂q₁| δ₁ / ‖v‖``
    (central differences of the basis gradients, written here), and pick it to split."""
    q0 = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785])
    arm, region = panda(), Box(q0 - 0.3, q0 + 0.3)
    basis = build_basis(
        [{"kind": "linear"}, {"kind": "polynomial", "degree": 3}],
        arm.n,
        region=region,
        manipulator=arm,
    )
    a = np.random.default_rng(3).normal(size=basis.size)
    half = np.full(7, 1e-4)
    half[0] = 0.05
    lower, upper = (q0 - half)[None], (q0 + half)[None]
    _, reach = MarginEnclosure.build(arm, basis, a, region).lower_bounds(lower, upper)
    h = 1e-6
    step = np.zeros(7)
    step[0] = h
    dv = (basis.gradients(q0 + step) - basis.gradients(q0 - step)) @ a / (2 * h)
    moves = np.sum(np.abs(dv)) * half[0] / np.linalg.norm(basis.gradients(q0) @ a)
    assert reach[0, 0] >= 0.99 * moves > 0
    assert int(np.argmax(reach[0])) == 0


@pytest.mark.parametrize(("lo", "hi"), [(0.5, 10.0), (1e-3, 2e-3), (-8.0, -0.25), (3.0, 3.0)])
def test_reciprocal_and_sqrt_are_their_chebyshev_lines(lo: float, hi: float) -> None:
    """On a range ``[a, b]`` away from 0 the enclosure holds ``1/x`` (and ``√x`` for
    ``a > 0``) at dense points and is as tight as the best line can be: its remainder
    is the half-range of ``f(x) − αx`` for the secant slope ``α``, worked out by hand:
    ``(1/√|a| − 1/√|b|)²/2`` for ``1/x`` and ``(√b − √a)²/(8(√a + √b))`` for ``√x``."""
    (x,) = variables(np.array([[lo]]), np.array([[hi]]), (0,))
    t = np.linspace(lo, hi, 100001)
    ra, rb = np.sqrt(abs(lo)), np.sqrt(abs(hi))
    cases = [(x.reciprocal(), 1.0 / t, (1 / ra - 1 / rb) ** 2 / 2)]
    if lo > 0:
        cases.append((x.sqrt(), np.sqrt(t), (rb - ra) ** 2 / (8 * (ra + rb))))
    for form, exact, best in cases:
        eps = (t - x.x0[0]) / max(float(x.g[0, 0]), 1e-300)
        linear = form.x0[0] + form.g[0, 0] * eps
        assert np.all(np.abs(exact - linear) <= form.r[0])
        assert form.r[0] <= best * (1 + 1e-9) + 1e-13 * np.abs(exact).max()


def test_the_ranges_quotient_is_a_lower_bound_of_the_margin() -> None:
    """By hand on known ranges (``|n·v| ≥ 0.5``, ``‖n‖² ≤ 1.2``, ``‖v‖² ≤ 4``: 0.5/√4.8;
    a ``n·v`` whose range holds 0 gives 0), and below the margin at dense points of
    Panda boxes, whose margin is computed here from SVD null vectors."""
    from repik.design.enclosure import ranges_quotient

    (x,) = variables(np.array([[-1.0]]), np.array([[1.0]]), (0,))
    dot, n2, v2 = x * 0.5 + 1.0, x * 0.1 + 1.1, x + 3.0
    assert ranges_quotient(dot, n2, v2)[0] == pytest.approx(0.5 / np.sqrt(4.8), rel=1e-14)
    assert ranges_quotient(dot, n2, v2)[0] <= 0.5 / np.sqrt(4.8)
    assert ranges_quotient(x * 2.0 + 1.0, n2, v2)[0] == 0.0
    q0 = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785])
    arm, region = panda(), Box(q0 - 0.3, q0 + 0.3)
    fam = [{"kind": "linear"}, {"kind": "polynomial", "degree": 3}]
    basis = build_basis(fam, arm.n, region=region, manipulator=arm)
    a = np.random.default_rng(5).normal(size=basis.size)
    enclosure = MarginEnclosure.build(arm, basis, a, region)
    rng = np.random.default_rng(6)
    centre = region.sample(16, seed=7)
    half = 0.02 * (region.upper - region.lower)
    bound, _ = enclosure.lower_bounds(centre - half, centre + half)
    for k in range(16):
        q = centre[k] + half * rng.uniform(-1, 1, (200, 7))
        _, _, vt = np.linalg.svd(arm.jacobian(q))
        n = vt[:, -1, :]  # the null vector of each J (6 × 7)
        v = basis.gradients(q) @ a
        margin = np.abs(np.sum(n * v, axis=-1)) / np.linalg.norm(v, axis=-1)
        assert bound[k] <= margin.min()
    assert np.median(bound) > 0  # not vacuous
