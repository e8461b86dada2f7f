"""The compiled form of a generalized inverse: :func:`compiled` and :class:`CompiledInverse`.

Supported: :class:`~repik.inverses.Pseudoinverse`, :class:`~repik.inverses.WeightedPseudoinverse`,
:class:`~repik.inverses.DampedPseudoinverse` (``λ²`` added to the diagonal of ``J Jᵀ``),
:class:`~repik.inverses.PostureInverse` (``q̇ = G_d (ẋ − k J e) + k e``,
``e = q_rest − q``, on the factorisation of ``G_d``; :meth:`CompiledInverse.matrix` gives
``G_d`` alone, the velocity methods add the bias) and
:class:`~repik.inverses.AugmentedInverse` with constant gradients,
:class:`~repik.inverses.ExtendedJacobianInverse` for ``r = 1`` (``∇h`` of
:mod:`repik.fast._extended`, ``∇φ`` and ``∇²φ`` from the objective's expression tape),
and any inverse
with a ``gradient_field = (terms: ProductTerms, coefficients (T, r))`` attribute
(designed inverses, ``V(q) = terms.gradients(q) @ coefficients``), on spatial
(:class:`~repik.manipulators.SerialChain`) and planar chains. Everything else gives
``None``, and the caller keeps the NumPy path; :func:`unsupported` says why in one line.

Singular configurations (``inverse.margin(q) < inverse.singularity_tol`` or a non-finite
value; see :mod:`repik.fast._engine` for how the kernels decide it) give NaN rows in
the batched methods and a :class:`~repik.errors.SingularityError` in :meth:`velocity`.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from repik._validation import FloatArray, as_float_array
from repik.errors import InputError, SingularityError
from repik.fast._drivers import explicit_rk as batch_explicit_rk
from repik.fast._drivers import matrices as batch_matrices
from repik.fast._drivers import velocities as batch_velocities
from repik.fast._drivers import velocity as chunk_velocity
from repik.fast._drivers import workspace_floats
from repik.fast._pack import Field, pack
from repik.fast._single import size as single_size
from repik.fast._single import velocity as single_velocity
from repik.fast._tables import product_field
from repik.fast._tape import Tape, expression_tape
from repik.fast.model import ChainModel, chain_model
from repik.fast.model import unsupported as model_unsupported
from repik.inverses.augmented import AugmentedInverse
from repik.inverses.base import GeneralizedInverse
from repik.inverses.damped import DampedPseudoinverse
from repik.inverses.extended import ExtendedJacobianInverse
from repik.inverses.posture import PostureInverse
from repik.inverses.pseudoinverse import Pseudoinverse, WeightedPseudoinverse

F64 = np.dtype(np.float64)
FIRST_COMPILE = "about 55 s on a loaded 2-core machine"  # benchmarks/README.md, first use
LOADING = (
    "loading the compiled kernels: once per process, a second or two; the first use after "
    f"installing or upgrading repik compiles them into numba's cache instead ({FIRST_COMPILE})"
)
BATCH_KERNELS = (
    "loading the compiled batch kernels (Runge–Kutta steps and velocities, about 40 "
    "functions); on the first run after installing or upgrading repik, numba compiles them "
    f"into its cache first ({FIRST_COMPILE})"
)
_loaded = [False]  # whether this process has built a CompiledInverse (its kernels loaded)


def compiled(
    inverse: GeneralizedInverse, *, progress: Callable[[str], None] | None = None
) -> CompiledInverse | None:
    """The compiled form of ``inverse``, or ``None`` when its kind or its arm's is unsupported.

    The first call in a process loads numba's cached kernels, and the first after
    installing or upgrading repik compiles them into that cache first: that call waits,
    later ones do not. ``progress`` (a callable taking one line) hears :data:`LOADING`
    before that first wait, and nothing on later calls.
    """
    model = chain_model(inverse.manipulator)
    if model is None:
        return None
    if progress is not None and not _loaded[0]:
        progress(LOADING)
    made = _compiled(inverse, model)
    _loaded[0] = _loaded[0] or made is not None
    return made


def load_batch_kernels(inverse: GeneralizedInverse) -> float | None:
    """Load into this process the kernel that :meth:`CompiledInverse.explicit_rk` and
    :meth:`CompiledInverse.velocities` run for ``inverse``, compiling it first where
    numba's cache does not hold it (one call of each on no starts); the seconds it took,
    or ``None`` where ``inverse`` has no compiled form. Later calls in the process cost
    nothing. :data:`BATCH_KERNELS` says it in a line."""
    made = compiled(inverse)
    if made is None:
        return None
    clock = time.perf_counter()
    none = np.empty((0, made.n))
    step = np.zeros((1, 1))
    made.explicit_rk(none, np.zeros((1, 1, made.m)), np.ones(1), step, np.ones(1), [0])
    made.velocities(none, np.zeros(made.m))
    return time.perf_counter() - clock


def _compiled(inverse: GeneralizedInverse, model: ChainModel) -> CompiledInverse | None:
    """:func:`compiled` once the arm's ``model`` is known."""
    tol = float(inverse.singularity_tol)
    field = getattr(inverse, "gradient_field", None)
    if field is not None:
        terms, coefficients = field
        gradients = product_field(terms, np.asarray(coefficients, dtype=np.float64))
        return CompiledInverse(inverse, *pack(model, "augmented", tol, gradients=gradients))
    kind = type(inverse)
    if isinstance(inverse, ExtendedJacobianInverse) and kind is ExtendedJacobianInverse:
        return _extended(inverse, model, tol)
    if kind is Pseudoinverse:
        return CompiledInverse(inverse, *pack(model, "pseudoinverse", tol))
    if isinstance(inverse, DampedPseudoinverse) and kind is DampedPseudoinverse:
        return CompiledInverse(
            inverse, *pack(model, "pseudoinverse", tol, damping=inverse.damping)
        )
    if isinstance(inverse, PostureInverse) and kind is PostureInverse:
        W = inverse.weights
        mode = "pseudoinverse" if W is None else "weighted"
        packed = pack(model, mode, tol, W=W, gain=inverse.gain, rest=inverse.rest)
        return CompiledInverse(inverse, *packed)
    if isinstance(inverse, WeightedPseudoinverse) and kind is WeightedPseudoinverse:
        return CompiledInverse(inverse, *pack(model, "weighted", tol, W=inverse.W))
    if (
        isinstance(inverse, AugmentedInverse)
        and kind is AugmentedInverse
        and all(f.is_linear for f in inverse.functions)
    ):
        zero = np.zeros(inverse.n)
        V0 = np.stack([f.gradient(zero) for f in inverse.functions], axis=-1)
        return CompiledInverse(inverse, *pack(model, "augmented", tol, gradients=Field(V0)))
    return None


def unsupported(inverse: GeneralizedInverse) -> str | None:
    """Why :func:`compiled` gives ``None`` for ``inverse``, in one line; else ``None``."""
    arm = inverse.manipulator.name
    if chain_model(inverse.manipulator) is None:
        return model_unsupported(inverse.manipulator) or f"repik.fast has no model of {arm}"
    if isinstance(inverse, ExtendedJacobianInverse):
        if inverse.manipulator.r != 1:
            return (
                f"repik.fast compiles the extended Jacobian for r = 1 only "
                f"({arm} has r = {inverse.manipulator.r})"
            )
        if _objective_tape(inverse) is None:
            phi = inverse.objective
            return f"repik.fast cannot compile the objective {phi}: an unsupported function"
    if compiled(inverse) is None:
        return f"repik.fast does not support {inverse!r}"
    return None


def _objective_tape(inverse: ExtendedJacobianInverse) -> Tape | None:
    phi = inverse.objective
    return expression_tape([*phi.gradient_expr, *phi.hessian_expr], inverse.n)


def _extended(
    inverse: ExtendedJacobianInverse, model: ChainModel, tol: float
) -> CompiledInverse | None:
    """The extended Jacobian (``r = 1``): mode ``"extended"`` with the tape of ``∇φ, ∇²φ``."""
    if inverse.manipulator.r != 1:
        return None
    tape = _objective_tape(inverse)
    if tape is None:
        return None
    field = Field(np.zeros((inverse.n, 1)))
    return CompiledInverse(inverse, *pack(model, "extended", tol, gradients=field, tape=tape))


class CompiledInverse:
    """``G(q)`` of one inverse as compiled kernels; build it with :func:`compiled`.

    Results agree with the NumPy inverse to round-off (``~1e-12`` relative on
    well-conditioned configurations). A start's results do not depend on the batch it
    is in. The methods coerce their arguments to float64 and check shapes.
    """

    def __init__(self, inverse: GeneralizedInverse, F: FloatArray, I: NDArray[np.int64]) -> None:
        self.inverse = inverse
        self.n, self.m = inverse.n, inverse.m
        self._F, self._I = F, I
        self._buf: FloatArray | None = None  # the chunk workspace, made on first need
        self._one = np.empty(int(single_size(F, I)))

    def velocity(self, q: ArrayLike, xdot: ArrayLike) -> FloatArray:
        """``q̇ = G(q) ẋ + b(q)`` for one configuration: ``(n,), (m,) → (n,)`` (control rate).

        Raises :class:`~repik.errors.SingularityError` where ``G`` does not exist.
        Not thread-safe (one preallocated workspace per object).
        """
        if type(q) is not np.ndarray or q.dtype is not F64:  # cheap checks that spare the
            q = _real(q, "q")  # common misses numba's slow TypeError
        if type(xdot) is not np.ndarray or xdot.dtype is not F64:
            xdot = _real(xdot, "xdot")
        out = np.empty(self.n)
        try:  # any 1-D float64 array goes straight in; the kernel checks the lengths
            status = self._kernel(q, xdot, out, self._F, self._I, self._one)
        except TypeError:  # not 1-D, or unaligned: numba's dispatch found no matching type
            status = -1
        if status == -1:
            q, xdot = _vector(q, "q"), _vector(xdot, "xdot")
            status = self._kernel(q, xdot, out, self._F, self._I, self._one)
        if status == 0:
            return out
        if status == 2:
            raise InputError(
                f"velocity needs q ({self.n},) and xdot ({self.m},), "
                f"got {q.shape} and {xdot.shape}"
            )
        if self._buf is None:  # near-singular or not finite: the chunk kernel decides exactly
            self._buf = np.zeros(workspace_floats(self._F, self._I))  # JF padding: 0
        q, xdot = _vector(q, "q"), _vector(xdot, "xdot")  # one layout: no kernel variants
        for value, name in ((q, "q"), (xdot, "xdot")):
            as_float_array(value, name)  # the fast path's NaN test also sends NaN input here
        if chunk_velocity(q, xdot, out, self._F, self._I, self._buf) == 1.0:
            raise SingularityError(f"G does not exist at q = {q.tolist()}", q=q)
        return out

    @functools.cached_property
    def packed(self) -> bytes:
        """The packed model arrays (floats, then integers, with their lengths) as bytes:
        every method is a function of these and its input alone."""
        sizes = np.array([self._F.size, self._I.size], dtype=np.int64)
        return sizes.tobytes() + self._F.tobytes() + self._I.tobytes()

    def same_kernel(self, other: CompiledInverse) -> bool:
        """Whether ``other`` runs the same kernels on the same packed model arrays, so
        that every method gives the same bits for the same input."""
        return self.packed == other.packed

    @functools.cached_property
    def _kernel(self) -> Any:
        return single_velocity()

    def matrix(self, q: ArrayLike) -> FloatArray:
        """``G(q)``: ``(..., n) → (..., n, m)``; NaN where singular (the contract for
        batches: singular rows are NaN, never an error). NaN, inf or complex ``q`` is an
        :class:`~repik.errors.InputError`."""
        Q = self._batch(q, "q", self.n)
        out = np.empty((Q.shape[0], self.n, self.m))
        batch_matrices(_input(Q), out, self._F, self._I)
        return out.reshape((*np.shape(q)[:-1], self.n, self.m))

    def velocities(self, q: ArrayLike, xdot: ArrayLike) -> FloatArray:
        """``q̇_b = G(q_b) ẋ_b + b(q_b)``: ``(B, n), (B, m) or (m,) → (B, n)``; NaN rows where
        singular (never an error); NaN, inf or complex input is an
        :class:`~repik.errors.InputError`."""
        Q = self._batch(q, "q", self.n, ndim=2)
        X = as_float_array(xdot, "xdot")
        if X.shape == (self.m,):
            X = np.broadcast_to(X, (Q.shape[0], self.m))
        if X.shape != (Q.shape[0], self.m):
            raise InputError(f"xdot must have shape ({self.m},) or ({Q.shape[0]}, {self.m})")
        out = np.empty((Q.shape[0], self.n))
        batch_velocities(_input(Q), _input(X), out, self._F, self._I)
        return out

    def explicit_rk(
        self,
        q0: ArrayLike,
        xdot: ArrayLike,
        h: ArrayLike,
        a: ArrayLike,
        b: ArrayLike,
        save: ArrayLike,
        *,
        bounds: ArrayLike | None = None,
        crossed: NDArray[np.int64] | None = None,
        first_stage: FloatArray | None = None,
    ) -> tuple[FloatArray, NDArray[np.int64]]:
        """Integrate ``q̇ = G(q) ẋ(t) + b(q)`` by an explicit Runge–Kutta tableau from every start.

        ``q0 (B, n)``; ``xdot (S, s, m)``: ``ẋ`` at stage ``i`` of step ``k``, the same for
        all starts; ``h (S,)`` step sizes; ``a (s, s)`` (strictly lower), ``b (s,)``;
        ``save (K,)`` ascending step indices. Returns ``states (B, K, n)``, the state
        after each saved step, and ``singular_step (B,)``: the first step with a singular
        stage (−1 if none); that start's states from that step on are NaN. With position
        ``bounds (n, 2)`` and ``crossed (B,)`` (int64, ``−1`` where not yet crossed), every
        step is checked, and a live start first beyond a bound after step ``k`` gets
        ``crossed = k``, as the NumPy kernel does. With ``first_stage`` (a C-contiguous
        float64 ``(B, S, n)`` array), ``first_stage[:, k]`` receives each start's first
        stage of step ``k``, ``G(q_k) xdot[k, 0] + b(q_k)`` at its state before the step:
        bit for bit what :meth:`velocities` gives for those ``q_k`` and ``ẋ`` (NaN rows
        where singular; a start's rows after its singular step are left as they are).
        """
        Q0 = self._batch(q0, "q0", self.n, ndim=2)
        XD = _array(xdot, "xdot", 3)
        S, s = XD.shape[:2]
        if XD.shape[2] != self.m:
            raise InputError(f"xdot must have shape (S, s, {self.m}), got {XD.shape}")
        H = _array(h, "h", 1)
        A, B_ = _array(a, "a", 2), _array(b, "b", 1)
        if H.shape != (S,) or A.shape != (s, s) or B_.shape != (s,):
            raise InputError(f"h, a, b must have shapes ({S},), ({s}, {s}), ({s},)")
        if np.any(np.triu(A) != 0.0):
            raise InputError("a must be strictly lower triangular (an explicit method)")
        K = np.asarray(save)
        if K.ndim != 1 or not np.issubdtype(K.dtype, np.integer):
            raise InputError("save must be a 1-D array of step indices")
        K = K.astype(np.int64)
        if K.size and (np.any(np.diff(K) < 0) or K[0] < 0 or K[-1] >= S):
            raise InputError(f"save must be ascending step indices in [0, {S})")
        states = np.full((Q0.shape[0], K.size, self.n), np.nan)
        singular = np.empty(Q0.shape[0], dtype=np.int64)
        if bounds is None:
            lower, upper = np.full(self.n, -np.inf), np.full(self.n, np.inf)
        else:
            limits = _array(bounds, "bounds", 2)
            if limits.shape != (self.n, 2):
                raise InputError(f"bounds must have shape ({self.n}, 2), got {limits.shape}")
            lower, upper = np.ascontiguousarray(limits[:, 0]), np.ascontiguousarray(limits[:, 1])
        if crossed is None:
            crossed = np.full(Q0.shape[0], -1, dtype=np.int64)
        elif crossed.shape != (Q0.shape[0],) or crossed.dtype != np.int64:
            raise InputError(f"crossed must be an int64 array of shape ({Q0.shape[0]},)")
        if first_stage is None:
            first_stage = np.empty((0, 0, self.n))  # records nothing (the same kernel)
        elif (
            first_stage.shape != (Q0.shape[0], S, self.n)
            or first_stage.dtype != np.float64
            or not first_stage.flags.c_contiguous
            or not first_stage.flags.writeable
        ):
            raise InputError(
                f"first_stage must be a writeable C-contiguous float64 array of shape "
                f"({Q0.shape[0]}, {S}, {self.n})"
            )
        Q0, XD, H, A, B_, K, lower, upper = map(_input, (Q0, XD, H, A, B_, K, lower, upper))
        batch_explicit_rk(
            Q0,
            XD,
            H,
            A,
            B_,
            K,
            states,
            singular,
            self._F,
            self._I,
            lower,
            upper,
            crossed,
            first_stage,
        )
        return states, singular

    def _batch(
        self, value: ArrayLike, name: str, size: int, ndim: int | None = None
    ) -> FloatArray:
        array = as_float_array(value, name)
        if array.ndim < 1 or array.shape[-1] != size or (ndim is not None and array.ndim != ndim):
            shape = f"(B, {size})" if ndim == 2 else f"(..., {size})"
            raise InputError(f"{name} must have shape {shape}, got {array.shape}")
        return np.ascontiguousarray(array.reshape(-1, size))

    def __repr__(self) -> str:
        return f"<CompiledInverse of {self.inverse!r}>"


def _input(array: NDArray[Any]) -> NDArray[Any]:
    """A read-only C-contiguous view of a kernel's input (the kernels only read it): numba
    types a read-only array apart from a writeable one, so inputs of both kinds (a frozen
    result's starts, a caller's own array) would otherwise compile each kernel twice."""
    view = np.ascontiguousarray(array).view()
    view.flags.writeable = False
    return view


def _real(value: Any, name: str) -> FloatArray:
    """``value`` as float64, refusing complex values (NumPy would drop their imaginary part)
    and text; finiteness is left to the kernel, whose slow path refuses NaN and inf."""
    array = np.asarray(value)
    if array.dtype.kind not in "biuf":
        return as_float_array(array, name)  # raises, or converts an object array of numbers
    return np.asarray(array, dtype=np.float64)


def _vector(value: Any, name: str) -> FloatArray:
    """An aligned, writeable C-contiguous float64 copy of ``value``; :class:`InputError`
    unless 1-D."""
    return _array(np.array(value, dtype=np.float64), name, 1)


def _array(value: Any, name: str, ndim: int) -> FloatArray:
    array = np.ascontiguousarray(np.asarray(value, dtype=np.float64))
    if array.ndim != ndim:
        raise InputError(f"{name} must be a {ndim}-D array, got shape {array.shape}")
    return array
