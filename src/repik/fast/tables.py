"""The gradient field as value tables (:func:`product_field`, :class:`Field`), public.

The tables the kernels read (:mod:`repik.fast._tables`, :mod:`repik.fast._pack`),
for code outside this package that generates from the same numbers: the C export
(:mod:`repik.export`).
"""

from repik.fast._pack import Field
from repik.fast._tables import COS, LEGENDRE, SIN, product_field

__all__ = ["COS", "LEGENDRE", "SIN", "Field", "product_field"]
