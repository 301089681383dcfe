"""What counts as a number in an argument or a field: a real int or float, Python's or NumPy's,
never a bool (True would read as 1). One definition for every check that refuses the rest."""

from __future__ import annotations

import math
from typing import TypeGuard

import numpy as np


def is_number(value: object) -> TypeGuard[int | float | np.integer | np.floating]:
    """Whether ``value`` is a real number (finite or not): int, float, or a NumPy integer or
    floating scalar, and not a bool."""
    return isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool)


def is_integer(value: object) -> TypeGuard[int | np.integer]:
    """Whether ``value`` is a whole number: an int or a NumPy integer scalar, not a bool."""
    return isinstance(value, int | np.integer) and not isinstance(value, bool)


def finite_float(value: object) -> float | None:
    """``value`` as a finite float, or None when it is no number (:func:`is_number`), not finite,
    or an integer past a float's range (``math.isfinite(10**400)`` raises ``OverflowError``)."""
    if not is_number(value):
        return None
    try:
        number = float(value)
    except OverflowError:
        return None
    return number if math.isfinite(number) else None
