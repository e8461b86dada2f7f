"""The integrability condition of method 1 as derived: :class:`PdeResult`.

:func:`~repik.design.pde.integrability_pde` builds it, :func:`~repik.design.pde.satisfies`
checks a candidate ``w`` against it and :func:`~repik.design.pde_solve.solve_pde` hands
its equations to SymPy's solvers; all three read it, none is imported here.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import sympy as sp

from repik.design._jets import JetRing
from repik.manipulators.base import Manipulator


@dataclass(frozen=True)
class PdeResult:
    """The integrability condition (7)/(8) for ``w(t)``, ``t = variables``.

    ``unknowns`` are the free ``w_i(t)`` (SymPy applied functions; symbols when
    ``t`` is empty); ``w`` (m×1) is ``w`` with the ``fixed`` entries put in; ``n_G``
    (n×1) is eq. (6) with ``n_J = c/√N``. ``equations`` (each ``= 0``) are the distinct
    nonzero reduced coefficients (:mod:`repik.design.pde`); ``separated`` says whether
    the split over the other joints was made. ``text`` shows one equation per line.
    ``manipulator`` and ``desired`` name the arm and ``G_d``; ``arm`` is the arm itself,
    ``ring`` the :class:`~repik.design._jets.JetRing` of the derivation and
    ``polynomials`` the equations as reduced polynomials of ``ring``, the form in which
    a candidate ``w`` is checked exactly (none of the three is compared or shown).
    """

    manipulator: str
    desired: str
    variables: tuple[sp.Symbol, ...]
    unknowns: tuple[sp.Expr, ...]
    w: sp.Matrix
    n_G: sp.Matrix
    equations: tuple[sp.Expr, ...]
    separated: bool
    text: str
    arm: Manipulator = field(repr=False, compare=False)
    ring: JetRing = field(repr=False, compare=False)
    polynomials: tuple[Any, ...] = field(repr=False, compare=False)
