"""Field checks shared by the fallbacks' configurations: each field of the type it declares.

A range check written ``x < 0`` lets NaN through and one on a string raises a bare ``TypeError``:
:func:`check_field_types` first refuses, naming the field, a float that is not a finite real
number (booleans included), an int that is not an integer, a bool that is not True or False;
the configurations' own range checks then compare numbers only.
"""

from __future__ import annotations

import dataclasses
import math

from robots.errors import InvalidConfigError


def check_field_types(config: object) -> None:
    """Refuse any field of the dataclass ``config`` whose value is not of its declared type
    (``float``, ``int``, ``bool``, optionally ``| None``), naming it."""
    for f in dataclasses.fields(config):  # type: ignore[arg-type]
        declared = str(f.type).replace(" ", "")
        value = getattr(config, f.name)
        optional = declared.endswith("|None")
        kind = declared.removesuffix("|None")
        if value is None and optional:
            continue
        if kind == "bool":
            if not isinstance(value, bool):
                raise InvalidConfigError(f"{f.name} must be True or False, got {value!r}", f.name)
        elif kind == "int":
            if isinstance(value, bool) or not isinstance(value, int):
                raise InvalidConfigError(f"{f.name} must be an integer, got {value!r}", f.name)
        elif kind == "float":
            number = isinstance(value, int | float) and not isinstance(value, bool)
            if not (number and math.isfinite(value)):
                raise InvalidConfigError(f"{f.name} must be a finite number, got {value!r}", f.name)


def check_non_negative(config: object, names: tuple[str, ...]) -> None:
    for name in names:
        if getattr(config, name) < 0:
            raise InvalidConfigError(f"{name} must be non-negative", name)
