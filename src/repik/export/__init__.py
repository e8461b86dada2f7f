"""Any compiled control as dependency-free C99: ``repik export``.

:func:`export_c` turns a generalized inverse into the text of ``P.h`` and ``P.c``
(:class:`ExportedC`): C99 on libm alone, with no allocation, no mutable globals, no
recursion and loops of fixed bounds, generated from the model arrays and gradient
tables that :mod:`repik.fast` compiles. :func:`refusal` says in one line why an
inverse cannot be exported. Modules: :mod:`~repik.export.cexpr` (folded C
expressions), :mod:`~repik.export.kinematics`, :mod:`~repik.export.field`,
:mod:`~repik.export.linalg`, :mod:`~repik.export.inverse` (the C),
:mod:`~repik.export.region` (a design's box or tube test),
:mod:`~repik.export.plan` (which C), :mod:`~repik.export.header`,
:mod:`~repik.export.source` (the two files), :mod:`~repik.export.command` (the CLI's
loading).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from repik.errors import InputError
from repik.export.header import Provenance, header_text
from repik.export.plan import plan, refusal
from repik.export.source import c_source
from repik.inverses.base import GeneralizedInverse

PREFIX = re.compile(r"[A-Za-z][A-Za-z0-9_]{0,31}")


@dataclass(frozen=True)
class ExportedC:
    """The two files of an export: ``header`` (``P.h``) and ``source`` (``P.c``)."""

    prefix: str
    header: str
    source: str


def export_c(
    inverse: GeneralizedInverse, prefix: str, origin: Provenance | None = None
) -> ExportedC:
    """``P.h`` and ``P.c`` of ``inverse`` with names ``{prefix}_…``; :class:`InputError`
    for a bad prefix or an inverse that cannot be exported (:func:`refusal`)."""
    if not isinstance(prefix, str) or not PREFIX.fullmatch(prefix):
        raise InputError(
            f"--prefix {prefix!r}: must be a C identifier (a letter, then letters, digits "
            "or _; at most 32 characters)"
        )
    why = refusal(inverse)
    if why is not None:
        raise InputError(why)
    chosen = plan(inverse)
    origin = origin or Provenance("<python>")
    header = header_text(inverse, chosen, prefix, origin)
    return ExportedC(prefix, header, c_source(chosen, inverse.manipulator, prefix))


__all__ = ["ExportedC", "Provenance", "export_c", "refusal"]
