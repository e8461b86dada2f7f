"""A per-call kinematics bundle: ``J(q)`` and ``∂J/∂q`` of one arm at one batch ``q``.

One evaluation of a generalized inverse (``apply``, ``G(q)``, ``margin``) needs ``J(q)``
in several places: the rank margin, the algorithmic margin, ``G`` itself and the bias.
A :class:`Kinematics` computes each of ``J`` and ``∂J/∂q`` on first use and keeps it, so
the pieces of one call share one evaluation of the arm. With ``pair = True`` the first
use of either computes both from one pass over the chain
(:meth:`~repik.manipulators.base.Manipulator._jacobian_pair`).

``memo`` holds further quantities of that ``q`` that the inverse derives and reuses
within the call (e.g. the gradients ``V`` of an augmented inverse). A bundle lives for
one call: it is built from a ``q`` already validated, and neither it nor its arrays are
modified after they are computed.
"""

from __future__ import annotations

from repik._validation import FloatArray
from repik.manipulators.base import Manipulator


class Kinematics:
    """``J`` and ``∂J/∂q`` of ``manipulator`` at the validated ``q: (..., n)``, each
    computed once on first use (``(..., m, n)`` and ``(..., m, n, n)``)."""

    __slots__ = ("_J", "_dJ", "manipulator", "memo", "pair", "q")

    def __init__(self, manipulator: Manipulator, q: FloatArray, *, pair: bool = False) -> None:
        self.manipulator = manipulator
        self.q = q
        self.pair = pair
        self.memo: dict[str, FloatArray] = {}
        self._J: FloatArray | None = None
        self._dJ: FloatArray | None = None

    @property
    def J(self) -> FloatArray:
        """``J(q)``: ``(..., m, n)``."""
        if self._J is None:
            if self.pair:
                self._J, self._dJ = self.manipulator._jacobian_pair(self.q)
            else:
                self._J = self.manipulator._jacobian(self.q)
        return self._J

    @property
    def dJ(self) -> FloatArray:
        """``∂J_ij/∂q_k`` at ``[..., i, j, k]``: ``(..., m, n, n)``."""
        if self._dJ is None:
            if self.pair and self._J is None:
                self._J, self._dJ = self.manipulator._jacobian_pair(self.q)
            else:
                self._dJ = self.manipulator._jacobian_derivative(self.q)
        return self._dJ
