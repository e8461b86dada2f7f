"""The compiled kernels against repik's NumPy inverses, a NumPy RK4 and Pinocchio."""

from __future__ import annotations

import importlib
import multiprocessing
import threading
import time

import numpy as np
import pytest
import scipy.special

from repik.design.terms import ProductTerms
from repik.errors import InputError, SingularityError
from repik.fast import compiled
from repik.fast._kinematics import SHIFT_MAX
from repik.fast._tables import product_field
from repik.inverses import AugmentedInverse, Pseudoinverse, WeightedPseudoinverse
from repik.manipulators import dh_chain, iiwa14, panda
from repik.manipulators.planar import PlanarChain, ppr_arm

START = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785])
RK4_A = np.array([[0, 0, 0, 0], [0.5, 0, 0, 0], [0, 0.5, 0, 0], [0, 0, 1.0, 0]])
RK4_B = np.array([1, 2, 2, 1]) / 6.0
# Relative agreement with the NumPy (QR or LU) inverses on configurations of margin > 0.02:
# the kernels solve by an LDLᵀ factorisation of J Jᵀ (J W⁻¹ Jᵀ when weighted), whose
# round-off grows like ε κ(J)².
TOL = 1e-10


class Designed(AugmentedInverse):
    """An augmented inverse whose gradients come from product terms (as designs will)."""

    def __init__(self, arm, terms: ProductTerms, coefficients: np.ndarray) -> None:  # type: ignore[no-untyped-def]
        super().__init__(arm, gradient=np.eye(arm.n)[arm.m :])
        self.terms, self.coefficients = terms, coefficients
        self.gradient_field = (terms, coefficients)

    def gradients(self, q):  # type: ignore[no-untyped-def]
        return self.terms.gradients(q) @ self.coefficients


def product_terms(n: int, count: int, seed: int) -> ProductTerms:
    rng = np.random.default_rng(seed)
    kinds = rng.integers(0, 3, (count, n)).astype(np.int8)
    orders = rng.integers(1, 4, (count, n))
    keep = rng.random((count, n)) < 0.3  # most factors trivial, as in real bases
    kinds[~keep], orders[~keep] = 0, 0
    kinds[0], orders[0] = 0, 0
    orders[0, -1] = 1  # P1 of the last joint dominates: the margin stays positive
    return ProductTerms(kinds, orders, np.full(n, 0.1), np.full(n, 0.7))


def designed(arm, seed: int = 0) -> Designed:  # type: ignore[no-untyped-def]
    terms = product_terms(arm.n, 30, seed)
    coefficients = np.zeros((terms.size, arm.r))
    coefficients[0] = 1.0
    coefficients[1:] = 1e-2 * np.random.default_rng(seed).normal(size=(terms.size - 1, arm.r))
    return Designed(arm, terms, coefficients)


ARMS = {
    "panda": panda(),
    "iiwa14-position": iiwa14("position"),
    "dh-RPRRR": dh_chain(
        [
            [0.1, 0.3, 0.2, 0.0],
            [0.0, -1.2, 0.1, 0.3],
            [0.4, 0.5, 0.0, 0.0],
            [0.2, 1.0, 0.1, 0.0],
            [0.1, 0.0, 0.2, 0.0],
        ],
        joints="RPRRR",
        task=["x", "y", "z", "wz"],
    ),
    "dh-10-joints": dh_chain(  # past GRAM_JOINTS = 8: the general J Jᵀ loop
        [[0.05 * k, 0.3 + 0.1 * k, 0.2, (-1) ** k * 1.2] for k in range(10)],
        joints="RRPRRRRRRR",
    ),
    "planar-RPRR": PlanarChain("RPRR", [1.0, 0.5, 0.3, 0.2], [0.1, 0.2, 0.3, 0.4], task="pose"),
    "ppr": ppr_arm(),
}


def inverses(arm):  # type: ignore[no-untyped-def]
    yield Pseudoinverse(arm)
    yield WeightedPseudoinverse(arm, np.arange(1.0, arm.n + 1))
    W = np.eye(arm.n) + 0.2 * np.ones((arm.n, arm.n))
    yield WeightedPseudoinverse(arm, W)
    yield AugmentedInverse(arm, gradient=np.eye(arm.n)[arm.m :] + 0.1)
    yield designed(arm)


def configurations(arm, count: int = 21, seed: int = 1) -> np.ndarray:  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(seed)
    return 0.1 + rng.uniform(-0.5, 0.5, (count, arm.n))


@pytest.mark.parametrize("name", list(ARMS))
def test_matrix_and_velocities_equal_numpy(name: str) -> None:
    arm = ARMS[name]
    q = configurations(arm)
    xdot = np.random.default_rng(2).normal(size=(q.shape[0], arm.m))
    for inverse in inverses(arm):
        c = compiled(inverse)
        assert c is not None
        regular = inverse.margin(q) > 0.02  # LDLᵀ of J Jᵀ: error ~ ε κ(J)²
        if not regular.any():
            continue
        G = inverse._evaluate(q[regular])
        scale = np.abs(G).max()
        np.testing.assert_allclose(c.matrix(q)[regular], G, rtol=0, atol=TOL * scale)
        v = c.velocities(q, xdot)[regular]
        ref = np.einsum("bam,bm->ba", G, xdot[regular])
        np.testing.assert_allclose(v, ref, rtol=0, atol=TOL * np.abs(ref).max())
        i = int(np.argmax(regular))
        np.testing.assert_allclose(c.velocity(q[i], xdot[i]), ref[0], atol=TOL * scale)


def test_product_term_field_equals_terms_gradients() -> None:
    arm = panda()
    inverse = designed(arm, seed=3)
    q = configurations(arm, 40)
    q = q[inverse.margin(q) > 0.02][:16]
    V = inverse.gradients(q)
    # [J; Vᵀ] G = [I; 0] holds with the compiled G only if the compiled V is the same field.
    G = compiled(inverse).matrix(q)  # type: ignore[union-attr]
    np.testing.assert_allclose(np.swapaxes(V, -1, -2) @ G, 0.0, atol=1e-9)
    identity = np.broadcast_to(np.eye(6), (G.shape[0], 6, 6))
    np.testing.assert_allclose(arm.jacobian(q) @ G, identity, atol=1e-10)


def test_singularity_tol_above_the_screen_floor() -> None:
    """A large ``singularity_tol`` is honoured by the cheap screens (batch and single)."""
    inverse = designed(panda())
    inverse.singularity_tol = 0.05
    q = configurations(panda(), 200, seed=4)
    singular = inverse.margin(q) < 0.05
    assert 0 < singular.sum() < q.shape[0]
    c = compiled(inverse)
    assert c is not None
    np.testing.assert_array_equal(np.isnan(c.matrix(q)).any(axis=(1, 2)), singular)
    x = np.ones(6)
    for i in (int(np.argmax(singular)), int(np.argmin(singular))):
        if singular[i]:
            with pytest.raises(SingularityError):
                c.velocity(q[i], x)
        else:
            np.testing.assert_allclose(c.velocity(q[i], x), inverse.apply(q[i], x), atol=1e-10)


def field_values(field, q: np.ndarray) -> np.ndarray:  # type: ignore[no-untyped-def]
    """``V(q)`` from the kernel tables of :func:`product_field`, evaluated in NumPy."""
    t = field.tables
    values = np.zeros((q.shape[0], field.ntab + field.nmon))
    for j in range(q.shape[1]):
        o, K, k_max = t["toff"][j], t["lmax"][j], t["kmax"][j]
        u = (q[:, j] - field.center[j]) / field.scale[j]
        for k in range(K + 1):
            values[:, o + k] = scipy.special.eval_legendre(k, u)
        for k in range(1, k_max + 1):
            values[:, o + K + k] = np.cos(k * q[:, j])
            values[:, o + K + k_max + k] = np.sin(k * q[:, j])
    for k in range(field.nmon):
        slots = t["mslot"][t["mptr"][k] : t["mptr"][k + 1]]
        values[:, field.ntab + k] = np.prod(values[:, slots], axis=1)
    n, r = field.v0.shape
    V = np.broadcast_to(field.v0.T.ravel(), (q.shape[0], r * n)).copy()
    for o in range(r * n):
        e = slice(t["optr"][o], t["optr"][o + 1])
        V[:, o] += values[:, t["oidx"][e]] @ field.coef[e]
    return np.swapaxes(V.reshape(q.shape[0], r, n), 1, 2)


@pytest.mark.parametrize("r", [1, 2])
def test_field_tables_equal_terms_gradients(r: int) -> None:
    """The merged monomials (derivatives of Legendre and trigonometric factors rewritten as
    values) reproduce ``terms.gradients @ C``: an independent check of the identities."""
    terms = product_terms(5, 40, seed=r)
    rng = np.random.default_rng(r)
    C = rng.normal(size=(terms.size, r))
    field = product_field(terms, C)
    q = rng.uniform(-1.0, 1.0, (30, 5))
    expected = terms.gradients(q) @ C
    np.testing.assert_allclose(field_values(field, q), expected, rtol=0, atol=1e-12)
    assert field.nmon < int((np.asarray(terms.orders) > 0).sum())  # equal monomials merged


def numpy_rk(inverse, q0, xdot, h):  # type: ignore[no-untyped-def]
    q = q0.copy()
    out = []
    for k in range(h.shape[0]):
        K = []
        for i in range(4):
            y = q + h[k] * sum(RK4_A[i, j] * K[j] for j in range(i))
            K.append(inverse.apply(y, xdot[k, i]))
        q = q + h[k] * sum(RK4_B[i] * K[i] for i in range(4))
        out.append(q)
    return np.stack(out, axis=1)


def schedule(steps: int = 20) -> tuple[np.ndarray, np.ndarray]:
    t = (np.arange(steps)[:, None] + np.array([0, 0.5, 0.5, 1.0])) * 0.05
    xdot = np.zeros((steps, 4, 6))
    xdot[..., 0], xdot[..., 1] = -0.1 * np.sin(t), 0.1 * np.cos(t)
    return xdot, np.full(steps, 0.05)


@pytest.mark.parametrize("kind", ["pinv", "designed"])
def test_explicit_rk_equals_numpy_rk4(kind: str) -> None:
    arm = panda()
    inverse = Pseudoinverse(arm) if kind == "pinv" else designed(arm)
    q0 = START + np.random.default_rng(4).uniform(-0.2, 0.2, (3, 7))
    xdot, h = schedule()
    save = np.array([0, 9, 19])
    states, singular = compiled(inverse).explicit_rk(q0, xdot, h, RK4_A, RK4_B, save)  # type: ignore[union-attr]
    reference = numpy_rk(inverse, q0, xdot, h)[:, save]
    np.testing.assert_allclose(states, reference, rtol=0, atol=1e-12)
    assert np.all(singular == -1)


@pytest.mark.parametrize("kind", ["pinv", "augmented", "designed"])
def test_explicit_rk_records_the_first_stages_bit_for_bit(kind: str) -> None:
    """``first_stage[:, k]`` is ``velocities(q_k, ẋ_k,0)`` to the bit at every step's start
    state (37 starts: several chunks and a padded one; a singular start's rows from its
    singular step on are not compared), and the inverse's own ``G ẋ`` to round-off; the
    states are those of a run that records nothing."""
    arm = panda()
    inverse = {
        "pinv": Pseudoinverse(arm),
        "augmented": AugmentedInverse(arm, gradient=np.eye(7)[6:] + 0.1),
        "designed": designed(arm),
    }[kind]
    c = compiled(inverse)
    assert c is not None
    q0 = START + np.random.default_rng(8).uniform(-0.2, 0.2, (37, 7))
    q0[5] = 0.0  # the stretched arm: singular at its first step
    xdot, h = schedule(12)
    save = np.arange(12)
    first = np.full((37, 12, 7), -1.0)
    states, singular = c.explicit_rk(q0, xdot, h, RK4_A, RK4_B, save, first_stage=first)
    plain, _ = c.explicit_rk(q0, xdot, h, RK4_A, RK4_B, save)
    np.testing.assert_array_equal(states, plain)
    assert singular[5] == 0 and np.all(np.delete(singular, 5) == -1)
    q_k = np.concatenate([q0[:, None], states[:, :-1]], axis=1)  # the state before step k
    regular = np.delete(np.arange(37), 5)
    for k in range(12):
        again = c.velocities(q_k[regular, k], xdot[k, 0])
        assert np.array_equal(first[regular, k], again)  # bits, not a tolerance
        reference = inverse.apply(q_k[regular, k], xdot[k, 0])
        np.testing.assert_allclose(first[regular, k], reference, rtol=TOL, atol=1e-12)
    assert np.all(np.isnan(first[5, 0]))  # G does not exist there, as velocities says
    with pytest.raises(InputError, match="first_stage"):
        c.explicit_rk(q0, xdot, h, RK4_A, RK4_B, save, first_stage=np.zeros((37, 11, 7)))


def test_explicit_rk_with_coarse_steps_equals_numpy_rk4() -> None:
    """Steps so long that the stages move the joints past ``SHIFT_MAX`` (the angle-shift
    series gives way to sin/cos for those lanes)."""
    arm = panda()
    inverse = Pseudoinverse(arm)
    q0 = START + np.random.default_rng(6).uniform(-0.2, 0.2, (3, 7))
    t = (np.arange(4)[:, None] + np.array([0, 0.5, 0.5, 1.0])) * 1.5
    xdot = np.zeros((4, 4, 6))
    xdot[..., 0], xdot[..., 1] = -0.1 * np.sin(t), 0.1 * np.cos(t)
    h = np.full(4, 1.5)
    states, _ = compiled(inverse).explicit_rk(q0, xdot, h, RK4_A, RK4_B, np.arange(4))  # type: ignore[union-attr]
    reference = numpy_rk(inverse, q0, xdot, h)
    assert np.abs(np.diff(reference, axis=1)).max() > 4 * SHIFT_MAX  # past the series
    np.testing.assert_allclose(states, reference, rtol=0, atol=1e-12)


def test_shifted_angles_against_numpy() -> None:
    """``shifted_angles``: sin/cos of ``q + δ`` from those of ``q`` to ~1 ulp, for ``δ``
    inside and outside ``SHIFT_MAX``; a lane's result does not depend on its neighbours."""
    from repik.fast._kinematics import angles, shifted_angles
    from repik.fast._lanes import LANES

    rng = np.random.default_rng(7)
    q = rng.uniform(-3.0, 3.0, 2 * LANES)
    delta = np.concatenate(
        [
            rng.uniform(-SHIFT_MAX, SHIFT_MAX, LANES - 2),
            [0.3, np.nan],
            rng.uniform(-1e-6, 1e-6, LANES),
        ]
    )
    Y = q + delta
    SCq, SC = np.empty(4 * LANES), np.empty(4 * LANES)
    angles(q, SCq, 2)
    shifted_angles(Y, q, SCq, SC, 2)
    s, c = SC.reshape(2, 2, LANES)[:, 0].ravel(), SC.reshape(2, 2, LANES)[:, 1].ravel()
    finite = np.isfinite(Y)
    np.testing.assert_allclose(s[finite], np.sin(Y[finite]), rtol=0, atol=4e-16)
    np.testing.assert_allclose(c[finite], np.cos(Y[finite]), rtol=0, atol=4e-16)
    assert np.isnan(s[~finite]).all() and np.isnan(c[~finite]).all()
    Y2 = Y.copy()
    Y2[LANES - 2] = q[LANES - 2]  # no lane of joint 0 is far now
    SC2 = np.empty(4 * LANES)
    shifted_angles(Y2, q, SCq, SC2, 2)
    one, two = SC.reshape(2, 2, LANES), SC2.reshape(2, 2, LANES)  # (joint, sin/cos, lane)
    np.testing.assert_array_equal(two[0, :, : LANES - 2], one[0, :, : LANES - 2])
    np.testing.assert_array_equal(two[1], one[1])


def test_batch_size_invariance_and_singular_start() -> None:
    arm = panda()
    c = compiled(Pseudoinverse(arm))
    assert c is not None
    q0 = START + np.random.default_rng(5).uniform(-0.2, 0.2, (37, 7))
    q0[5] = 0.0  # the stretched arm: J loses rank
    xdot, h = schedule(10)
    save = np.array([9])
    many, flags = c.explicit_rk(q0, xdot, h, RK4_A, RK4_B, save)
    assert flags[5] == 0 and np.all(np.isnan(many[5]))
    assert np.all(np.delete(flags, 5) == -1)
    for i in (0, 5, 20, 36):
        one, flag = c.explicit_rk(q0[i : i + 1], xdot, h, RK4_A, RK4_B, save)
        np.testing.assert_array_equal(one[0], many[i])
        assert flag[0] == flags[i]
    others = np.delete(np.arange(37), 5)
    alone, _ = c.explicit_rk(q0[others], xdot, h, RK4_A, RK4_B, save)
    np.testing.assert_array_equal(alone, many[others])
    with pytest.raises(SingularityError):
        c.velocity(np.zeros(7), np.ones(6))
    assert np.all(np.isnan(c.velocities(np.zeros((2, 7)), np.ones(6))))


def chunks_of(start: int, stop: int, batch: int) -> list[int]:
    """The chunk starts a ``spread`` kernel called with ``start, stop`` runs."""
    from repik.fast._lanes import LANES

    return list(range(start * LANES, min(stop * LANES, batch), LANES))


@pytest.mark.parametrize("grain", [1, 4])
@pytest.mark.parametrize("threads", [1, 2, 3])
@pytest.mark.parametrize("batch", [0, 1, 128, 129, 700, 3000])
def test_spread_runs_every_chunk_once(threads: int, batch: int, grain: int, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    from repik.fast import _drivers
    from repik.fast._lanes import LANES

    monkeypatch.setattr(_drivers.numba, "get_num_threads", lambda: threads)
    seen: list[int] = []
    calls: list[tuple[int, int]] = []

    def kernel(tag: str, start: int, stop: int) -> None:
        assert tag == "x"
        calls.append((start, stop))
        seen.extend(chunks_of(start, stop, batch))

    _drivers.spread(kernel, batch, "x", grain=grain)
    assert sorted(seen) == list(range(0, batch, LANES))
    chunks = -(-batch // LANES)
    blocks = -(-chunks // grain)
    assert calls[0] == (0, 0)  # the first call runs no chunk
    if min(threads, blocks) > 1:
        expected = [(b * grain, min((b + 1) * grain, chunks)) for b in range(blocks)]
        assert sorted(calls[1:]) == expected
    else:
        assert calls[1:] == [(0, chunks)]


def test_a_kernels_first_call_runs_in_the_calling_thread(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    from repik.fast import _drivers

    monkeypatch.setattr(_drivers.numba, "get_num_threads", lambda: 2)
    threads: dict[tuple[int, int], str] = {}

    def kernel(start: int, stop: int) -> None:
        time.sleep(0.01)
        threads[start, stop] = threading.current_thread().name

    _drivers.spread(kernel, 128 * 8)
    here = threading.current_thread().name
    assert threads.pop((0, 0)) == here  # the no-chunk (compiling) call
    assert sorted(threads) == [(k, k + 1) for k in range(8)]
    assert here in threads.values()
    assert any(name.startswith(_drivers.POOL_NAME) for name in threads.values())
    threads.clear()
    _drivers.spread(kernel, 128 * 8)  # later calls go straight to the blocks
    assert sorted(threads) == [(k, k + 1) for k in range(8)]


def test_a_worker_error_stops_the_others_and_reaches_the_caller(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    from repik.fast import _drivers

    monkeypatch.setattr(_drivers.numba, "get_num_threads", lambda: 2)
    done: list[int] = []

    def kernel(start: int, stop: int) -> None:
        if start == 2:
            raise ValueError("chunk 2")
        time.sleep(0.02)
        done.append(start)

    with pytest.raises(ValueError, match="chunk 2"):
        _drivers.spread(kernel, 128 * 8)
    finished = len(done)
    time.sleep(0.05)
    assert len(done) == finished  # no thread still at work
    assert 2 not in done and finished < 1 + 7  # the others stopped early


def test_spread_inside_a_chunk_thread_runs_there(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    from repik.fast import _drivers

    monkeypatch.setattr(_drivers.numba, "get_num_threads", lambda: 2)
    inner: list[int] = []

    def leaf(start: int, stop: int) -> None:
        inner.extend(chunks_of(start, stop, 128 * 4))

    def outer(start: int, stop: int) -> None:
        for _ in chunks_of(start, stop, 128 * 4):
            _drivers.spread(leaf, 128 * 4)

    runner = threading.Thread(target=_drivers.spread, args=(outer, 128 * 4), daemon=True)
    runner.start()
    runner.join(timeout=30)
    assert not runner.is_alive()  # no deadlock on the pool
    assert len(inner) == 16


@pytest.mark.skipif(
    "fork" not in multiprocessing.get_all_start_methods(), reason="no fork on this platform"
)
def test_a_forked_child_spreads_on_its_own_threads(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    from repik.fast import _drivers

    monkeypatch.setattr(_drivers.numba, "get_num_threads", lambda: 2)  # the child inherits it
    _drivers.spread(lambda start, stop: None, 512)  # the parent's pool exists before the fork
    assert _drivers._pools
    c = compiled(Pseudoinverse(panda()))
    assert c is not None
    q = START + np.random.default_rng(3).uniform(-0.1, 0.1, (2600, 7))  # ≥ 16 chunks: 2 threads
    expected = c.velocities(q, np.ones(6))
    context = multiprocessing.get_context("fork")
    with context.Pool(1) as pool:
        got = pool.apply_async(_child_velocities, (q,)).get(timeout=120)
    np.testing.assert_array_equal(got, expected)


def _child_velocities(q: np.ndarray) -> np.ndarray:
    return compiled(Pseudoinverse(panda())).velocities(q, np.ones(6))  # type: ignore[union-attr]


def test_threads_do_not_change_the_bits(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    from repik.fast import _drivers

    c = compiled(designed(panda()))
    assert c is not None
    q0 = START + np.random.default_rng(9).uniform(-0.2, 0.2, (2600, 7))
    xdot, h = schedule(6)
    results = []
    for threads in (1, 2):
        monkeypatch.setattr(_drivers.numba, "get_num_threads", lambda threads=threads: threads)
        results.append(
            (
                c.explicit_rk(q0, xdot, h, RK4_A, RK4_B, np.array([5]))[0],
                c.velocities(q0, np.ones(6)),
                c.matrix(q0),
            )
        )
    for one, two in zip(*results, strict=True):
        np.testing.assert_array_equal(one, two)


def test_pinocchio_panda_rk_agrees() -> None:
    import pinocchio as pin
    from tests.manipulators.test_pinocchio_reference import FINGERS, panda_urdf

    full = pin.buildModelFromUrdf(str(panda_urdf()))
    model = pin.buildReducedModel(full, [full.getJointId(n) for n in FINGERS], pin.neutral(full))
    data, frame = model.createData(), model.getFrameId("panda_link8")
    q = configurations(panda(), 8)
    x = np.random.default_rng(6).normal(size=6)
    v = compiled(Pseudoinverse(panda())).velocities(q, x)  # type: ignore[union-attr]
    for b in range(q.shape[0]):
        pin.computeJointJacobians(model, data, q[b])
        pin.updateFramePlacements(model, data)
        J = pin.getFrameJacobian(model, data, frame, pin.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(v[b], J.T @ np.linalg.solve(J @ J.T, x), atol=1e-11)


@pytest.mark.parametrize("name", list(ARMS))
def test_single_configuration_kernel_equals_the_chunk_kernel(name: str) -> None:
    """The scalar kernel decides the regular configurations itself, with the chunk
    kernel's values; ``velocity`` raises where the chunk kernel finds ``G`` singular."""
    from repik.fast import _single

    kernel = _single.velocity()
    arm = ARMS[name]
    q = configurations(arm, 60, seed=7)
    q[0] = 0.0  # singular for the spatial arms (stretched), regular for some others
    xdot = np.random.default_rng(8).normal(size=(q.shape[0], arm.m))
    for inverse in inverses(arm):
        c = compiled(inverse)
        assert c is not None
        batch = c.velocities(q, xdot)
        decided = 0
        for i in range(q.shape[0]):
            if np.isnan(batch[i]).any():
                with pytest.raises(SingularityError):
                    c.velocity(q[i], xdot[i])
                continue
            scale = np.abs(batch[i]).max()
            np.testing.assert_allclose(c.velocity(q[i], xdot[i]), batch[i], atol=1e-9 * scale)
            out = np.empty(arm.n)
            if kernel(q[i], xdot[i], out, c._F, c._I, c._one) == 0:
                decided += 1
                np.testing.assert_allclose(out, batch[i], atol=1e-9 * scale)
        regular = int((~np.isnan(batch).any(axis=1)).sum())
        assert decided >= 0.9 * regular  # the chunk kernel is only for near-singular ones


def test_velocity_takes_any_float_vector_and_converts_other_input() -> None:
    from repik.fast import _single

    c = compiled(designed(panda()))
    assert c is not None
    q, x = START + 0.05, np.arange(1.0, 7.0)
    expected = c.velocity(q, x)
    readonly = q.copy()
    readonly.flags.writeable = False
    strided = np.repeat(q, 2)[::2]
    swapped = q.astype(">f8")  # non-native byte order
    for qq, xx in [
        (q.tolist(), x),
        (q, tuple(x)),
        (q, x.astype(np.int64)),  # x holds integers: the same values
        (readonly, x),
        (strided, x[::-1][::-1]),
        (swapped, x),
        (np.asfortranarray(q), x.tolist()),
    ]:
        np.testing.assert_array_equal(c.velocity(qq, xx), expected)
    single = q.astype(np.float32)
    np.testing.assert_array_equal(c.velocity(single, x), c.velocity(single.astype(np.float64), x))
    # strided and read-only float64 vectors reach the kernel as they are (no TypeError path)
    out = np.empty(7)
    assert _single.velocity()(strided, readonly[:6] * 0 + x, out, c._F, c._I, c._one) == 0
    assert _single.velocity()(readonly, x, out, c._F, c._I, c._one) == 0
    np.testing.assert_array_equal(out, expected)
    for qq, xx in [(q[:6], x), (q, x[:5]), (q[None], x), (1.0, x), (q, np.zeros((6, 1)))]:
        with pytest.raises(InputError, match=r"velocity needs|must be a 1-D array"):
            c.velocity(qq, xx)


def test_unsupported_and_bad_shapes() -> None:
    arm = panda()
    assert compiled(AugmentedInverse(arm, h="q3**2")) is None
    c = compiled(Pseudoinverse(arm))
    assert c is not None
    with pytest.raises(InputError):
        c.velocity(np.zeros(6), np.zeros(6))
    with pytest.raises(InputError):
        c.velocities(np.zeros((3, 7)), np.zeros((2, 6)))
    with pytest.raises(InputError):
        c.explicit_rk(np.zeros((1, 7)), np.zeros((2, 4, 6)), np.ones(2), RK4_A.T, RK4_B, [1])


def test_unrolled_kernels_are_generated_from_codegen() -> None:
    """The committed straight-line kernels are what ``python -m repik.fast._codegen`` writes."""
    from repik.fast import _codegen

    assert _codegen.TARGET.read_text(encoding="utf-8") == _codegen.module_source()


def test_unrolled_ldlt_and_solve_against_numpy() -> None:
    """``ldlt6``/``solve6`` (the pose task's straight-line kernels): ``D = 1/d``, ``U⁻¹``
    and the bound ``trace(A⁻¹) = ‖L⁻¹‖_F²`` against NumPy's Cholesky factor and inverse;
    a matrix that is not positive definite gives NaN."""
    from repik.fast._lanes import LANES
    from repik.fast._unrolled import ldlt6, solve6

    rng = np.random.default_rng(5)
    J = rng.standard_normal((LANES, 6, 7))
    A = J @ J.transpose(0, 2, 1)
    A[-1] = -np.eye(6)  # not positive definite
    X = rng.standard_normal((LANES, 6))
    slots = lambda M: np.ascontiguousarray(M.reshape(LANES, -1).T).ravel()  # noqa: E731
    D, LI, LB, Z = (np.zeros(k * LANES) for k in (6, 36, 2, 6))
    ldlt6(slots(A), D, LI, LB, 1)
    solve6(LI, D, slots(X), Z)
    D, LI = D.reshape(6, LANES).T, LI.reshape(6, 6, LANES).transpose(2, 0, 1)
    C = np.linalg.cholesky(A[:-1])
    d = np.diagonal(C, axis1=1, axis2=2) ** 2
    U = C / np.sqrt(d)[:, None, :]
    np.testing.assert_allclose(D[:-1], 1 / d, rtol=1e-12)
    np.testing.assert_allclose(np.tril(LI[:-1]), np.linalg.inv(U), rtol=1e-10, atol=1e-12)
    inv = np.linalg.inv(A[:-1])
    trace = np.trace(inv, axis1=1, axis2=2)
    np.testing.assert_allclose(LB[LANES : 2 * LANES - 1], trace, rtol=1e-10)
    z = Z.reshape(6, LANES).T
    ref = np.linalg.solve(A[:-1], X[:-1][..., None])[..., 0]
    np.testing.assert_allclose(z[:-1], ref, rtol=1e-9)
    assert np.isnan(D[-1, 0]) and np.isnan(LB[2 * LANES - 1]) and np.isnan(z[-1]).all()


def test_the_first_compiled_inverse_of_a_process_announces_the_wait_once(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    module = importlib.import_module("repik.fast.compiled")
    monkeypatch.setattr(module, "_loaded", [False])  # as in a fresh process
    said: list[str] = []
    arm = PlanarChain("RRR", [1.0, 0.8, 0.6])
    assert compiled(Pseudoinverse(arm), progress=said.append) is not None
    assert said == [module.LOADING] and "once" in said[0]
    assert compiled(Pseudoinverse(arm), progress=said.append) is not None
    assert said == [module.LOADING]  # loaded: no second announcement


def test_same_kernel_only_for_the_same_map() -> None:
    """Two pseudoinverses of one arm share a kernel (and give the same bits); another
    inverse, weights, or tolerance does not."""
    arm = panda()
    a, b = compiled(Pseudoinverse(arm)), compiled(Pseudoinverse(arm))
    strict = Pseudoinverse(arm)
    strict.singularity_tol = 1e-3
    others = [
        compiled(WeightedPseudoinverse(arm, np.arange(1.0, arm.n + 1))),
        compiled(AugmentedInverse(arm, gradient=np.eye(arm.n)[arm.m :])),
        compiled(strict),
    ]
    assert a is not None and b is not None and all(c is not None for c in others)
    assert a.same_kernel(b)
    assert not any(a.same_kernel(c) for c in others if c is not None)
    q = START + np.random.default_rng(5).uniform(-0.2, 0.2, (9, arm.n))
    xdot = np.random.default_rng(6).standard_normal((9, arm.m))
    assert a.velocities(q, xdot).tobytes() == b.velocities(q, xdot).tobytes()


def test_load_batch_kernels_leaves_the_batch_methods_nothing_to_compile() -> None:
    """``load_batch_kernels`` loads (or compiles) what ``explicit_rk`` and ``velocities``
    run, on no starts: afterwards neither call compiles anything (numba reports no
    compile event), bounds or not; an inverse without a compiled form gives ``None``."""
    from numba.core import event

    from repik.fast import load_batch_kernels

    arm = PlanarChain("RRR", [1.0, 0.8, 0.6])
    seconds = load_batch_kernels(Pseudoinverse(arm))
    assert seconds is not None and seconds >= 0.0
    c = compiled(AugmentedInverse(arm, gradient=np.eye(3)[2:] + 0.1))
    assert c is not None
    q = np.array([[0.3, 0.5, -0.4], [0.1, -0.2, 0.7]])
    xdot, h = np.zeros((2, 4, 2)), np.full(2, 1e-3)
    xdot[..., 0] = 0.1
    with event.install_recorder("numba:compile") as recorder:
        c.explicit_rk(q, xdot, h, RK4_A, RK4_B, np.array([1]), bounds=np.array([[-3.0, 3.0]] * 3))
        c.explicit_rk(q, xdot, h, RK4_A, RK4_B, np.array([0, 1]))
        assert np.isfinite(c.velocities(q, np.ones(2))).all()
    assert recorder.buffer == []
    assert load_batch_kernels(AugmentedInverse(arm, h="q3**2")) is None
