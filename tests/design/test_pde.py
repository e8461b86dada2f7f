"""The integrability PDE (7)/(8) for w under an ansatz, and what SymPy solves of it."""

from __future__ import annotations

import mpmath
import numpy as np
import pytest
import sympy as sp
from sympy.core.function import AppliedUndef

from repik._trig import trig_reduce
from repik.design.method1 import derive_class
from repik.design.pde import integrability_pde, satisfies, solve_pde
from repik.errors import InputError, SymbolicError, UnknownNameError
from repik.inverses import AugmentedInverse, NullSpaceInverse, Pseudoinverse
from repik.inverses.family import symbolic_unit_null_vector, w_of
from repik.manipulators import PlanarChain, ppr_arm

PPR = ppr_arm()
Q = PPR.symbols
S, C = sp.sin(Q[2]), sp.cos(Q[2])
R2 = sp.sqrt(2)
K = sp.Symbol("k", real=True)
RRR = PlanarChain("RRR", [1.0, 1.0, 1.0])


def reduce_with_jets(expr: sp.Expr) -> sp.Expr:
    """``trig_reduce`` with the unknown functions and derivatives as plain symbols."""
    jets = {a: sp.Dummy() for a in expr.atoms(sp.Derivative, AppliedUndef)}
    plain = expr.xreplace(jets)
    others = tuple(plain.free_symbols - set(Q))
    reduced = trig_reduce(sp.fraction(sp.together(plain))[0], (*Q, *others))
    assert reduced is not None
    return reduced


# --- the paper's PPR arm, w = w(θ₃): eq. (8) and the class (20) ---------------------------


def test_ppr_equation_is_method1_condition_up_to_a_factor():
    result = integrability_pde(PPR, ["q3"])
    (eq,) = result.equations
    condition = derive_class().condition  # n_G·curl n_G in the same w1(q3), w2(q3)
    zero = dict.fromkeys(derive_class().w, 0)
    factor = sp.trigsimp(eq.subs(zero).doit() / condition.subs(zero).doit())
    assert factor == -R2
    assert reduce_with_jets(eq - factor * condition) == 0
    assert result.separated and result.variables == (Q[2],)
    assert result.n_G == sp.Matrix(
        [result.w[0] - S / R2, result.w[1] + C / R2, -result.w[0] * S + result.w[1] * C - 1 / R2]
    )
    assert "= 0" in result.text and result.text.count("\n") == 0


def test_ppr_solver_recovers_class_20():
    result = integrability_pde(PPR, ["q3"])
    solution = solve_pde(result)
    assert solution.status == "solved"
    assert solution.method.startswith("substitution")
    (eq,) = solution.solutions
    w1, w2 = result.unknowns
    (constant,) = eq.rhs.free_symbols - {Q[2]}
    assert eq.lhs == w1
    assert sp.expand(eq.rhs.subs(constant, K) - (K * w2 + (S + K * C) / R2)) == 0  # eq. (20)
    assert "1 equation for 2 unknown functions" in solution.message


def test_class_20_and_the_optimum_satisfy_the_equation():
    result = integrability_pde(PPR, ["q3"])
    (eq,) = result.equations
    w1, w2 = result.unknowns
    f = sp.Function("f")(Q[2])  # w₂ free
    member = {w1: K * f + (S + K * C) / R2, w2: f}
    assert reduce_with_jets(eq.subs(member).doit()) == 0
    assert satisfies(result, [K * f + (S + K * C) / R2, f])
    assert satisfies(result, derive_class().w_optimal)  # eqs. (22)–(23), any k
    assert not satisfies(result, [0, 0])  # the pseudoinverse is not repeatable


def test_augmented_inverse_is_an_independent_solution():
    """``w = G_rᵀn_J`` for ``h = q1 + q2 + q3`` (eq. (15)) is repeatable, so it solves (8)."""
    G_r = AugmentedInverse(PPR, "q1 + q2 + q3")
    w = (G_r.symbolic().T * symbolic_unit_null_vector(PPR)).applyfunc(sp.simplify)
    assert w.free_symbols <= {Q[2]}
    result = integrability_pde(PPR, ["q3"])
    assert satisfies(result, w)
    assert satisfies(integrability_pde(PPR, ["q1", "q2", "q3"]), w)
    # relative to G_d = G_r, w = 0 is the repeatable member
    relative = integrability_pde(PPR, ["q3"], desired=G_r)
    assert satisfies(relative, [0, 0])
    assert not satisfies(relative, -w)  # G = J⁺


def test_constant_w_is_never_repeatable_for_ppr():
    result = integrability_pde(PPR, [])
    assert result.unknowns == (sp.Symbol("w1", real=True), sp.Symbol("w2", real=True))
    solution = solve_pde(result)
    assert solution.status == "inconsistent"
    assert "no constant w" in solution.message


def test_quadrature_when_substitution_does_not_linearise():
    result = integrability_pde(PPR, ["q3"], fixed={"w2": 0})
    solution = solve_pde(result)
    assert solution.status == "solved" and solution.method == "dsolve (quadrature)"
    assert solution.solutions[0].has(sp.Integral)
    assert "unevaluated" in solution.message
    assert satisfies(result, [(S + K * C) / R2, 0])  # eq. (20) with w₂ = 0


def test_wrong_pdsolve_answer_is_reported_as_cannot():
    """``pdsolve`` returns a non-solution of ``c ∂₃w₁ + sc ∂₁w₁ + s w₁ = 1/√2``; we say so."""
    result = integrability_pde(PPR, ["q1", "q3"], fixed={"w2": 0})
    assert len(result.equations) == 1 and result.unknowns[0].args == (Q[0], Q[2])
    solution = solve_pde(result)
    assert solution.status == "cannot"
    assert "does not satisfy" in solution.message and "pdsolve" in solution.method
    xi = Q[0] + C  # characteristic variable; F(ξ) = ξ² + 3ξ stands for any function
    true = (S + C * (xi**2 + 3 * xi)) / R2  # a solution by characteristics, checked here
    assert reduce_with_jets(result.equations[0].subs(result.unknowns[0], true).doit()) == 0


# --- a 3R planar arm, position task (m = 2) ------------------------------------------------


def test_3r_w_of_q1_is_inconsistent():
    """J rotates with q1 but n_J and det(JJᵀ) do not: split over q2, q3, a coefficient
    free of w remains nonzero, so no w(q1) gives a repeatable inverse."""
    result = integrability_pde(RRR, ["q1"])
    assert result.separated
    assert sp.Integer(1) in result.equations
    solution = solve_pde(result)
    assert solution.status == "inconsistent"
    assert "no w(q1)" in solution.message


def test_3r_cannot_cases_say_why():
    mixed = solve_pde(integrability_pde(RRR, ["q3"]))
    assert mixed.status == "cannot" and "separate" in mixed.message
    pde = solve_pde(integrability_pde(RRR, ["q2", "q3"]))
    assert pde.status == "cannot" and "2 unknown functions" in pde.message


def test_3r_keep_orientation_inverse_satisfies_the_pde():
    """Independent reference: ``w = −J⁺ᵀv/(n_J·v)``, ``v = ∇(q1 + q2 + q3)`` (eq. (15)),
    with ``J⁺`` and ``n_J = r₁ × r₂/‖r₁ × r₂‖`` written out here; checked against the
    numeric augmented inverse, then put into the PDE at 50 digits."""
    q = RRR.symbols
    J = RRR.symbolic().J
    r1, r2 = J[0, :], J[1, :]
    cross = r1.cross(r2).T
    n_J = cross / sp.sqrt((cross.T * cross)[0, 0])
    v = sp.Matrix([1, 1, 1])
    (a, b), (c, d) = (J * J.T).tolist()
    pinv = J.T * sp.Matrix([[d, -b], [-c, a]]) / (a * d - b * c)  # J⁺ = Jᵀ(JJᵀ)⁻¹, 2×2
    w_ref = -pinv.T * v / (n_J.T * v)[0, 0]
    point = np.array([0.3, 0.9, -0.7])
    at = dict(zip(q, point, strict=True))
    numeric = w_of(AugmentedInverse(RRR, "q1 + q2 + q3"), point)
    assert np.allclose([float(e.evalf(subs=at)) for e in w_ref], numeric, atol=1e-12)
    result = integrability_pde(RRR, ["q1", "q2", "q3"])
    (eq,) = result.equations
    jets = [d for u in result.unknowns for d in (u, *(u.diff(x) for x in q))]
    symbols = sp.symbols(f"j0:{len(jets)}")
    plain = eq.xreplace(dict(zip(jets[::-1], symbols[::-1], strict=True)))  # derivatives first
    residual = sp.lambdify([*q, *symbols], plain, "mpmath")
    values = sp.lambdify(q, [d for e in w_ref for d in (e, *(e.diff(x) for x in q))], "mpmath")
    with mpmath.workdps(50):
        for sample in ([0.3, 0.9, -0.7], [1.2, -0.4, 2.1], [-2.0, 0.5, 0.8]):
            x = [mpmath.mpf(v) for v in sample]
            assert abs(residual(*x, *values(*x))) < 1e-40
            assert abs(residual(*x, *[0] * len(jets))) > 1e-3  # w = 0: J⁺ is not repeatable


# --- input validation ------------------------------------------------------------------------


def test_depends_on_accepts_names_joint_names_and_indices():
    by_symbol = integrability_pde(PPR, ["q3"])
    assert integrability_pde(PPR, ["theta3"]).equations == by_symbol.equations
    assert integrability_pde(PPR, [2]).equations == by_symbol.equations
    assert integrability_pde(PPR, "q3").variables == (Q[2],)


def test_errors():
    with pytest.raises(InputError, match="r = 2"):
        integrability_pde(PlanarChain("RRRR", [1, 1, 1, 1]), ["q1"])
    with pytest.raises(UnknownNameError, match="q1, q2, q3") as error:
        integrability_pde(PPR, ["q9"])
    assert "theta3" in str(error.value)
    with pytest.raises(InputError, match="twice"):
        integrability_pde(PPR, ["q3", 2])
    with pytest.raises(InputError, match="out of range"):
        integrability_pde(PPR, [3])
    with pytest.raises(UnknownNameError, match="w1, w2"):
        integrability_pde(PPR, ["q3"], fixed={"w3": 0})
    with pytest.raises(InputError, match="may depend on"):
        integrability_pde(PPR, ["q3"], fixed={"w2": "q1"})
    with pytest.raises(InputError, match="all 2 entries"):
        integrability_pde(PPR, ["q3"], fixed={"w1": 0, "w2": 0})
    numeric_only = NullSpaceInverse(PPR, lambda q: np.zeros((*q.shape[:-1], 2)))
    with pytest.raises(SymbolicError, match=r"desired: .* no symbolic form"):
        integrability_pde(PPR, ["q3"], desired=numeric_only)
    with pytest.raises(InputError, match="another arm"):
        integrability_pde(PPR, ["q3"], desired=Pseudoinverse(RRR))
    with pytest.raises(InputError, match="may depend on"):
        satisfies(integrability_pde(PPR, ["q3"]), [Q[0], 0])
