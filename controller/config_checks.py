"""Field checks shared by the controller's configurations and parts: each field of the type it
declares (the fallbacks' configurations, the standing gains), a task's weight and gains, a frame id.

A range check written ``x < 0`` lets NaN through and one on a string raises a bare ``TypeError``:
:func:`check_field_types` first refuses, naming the field, a float that is not a finite real
number (booleans included), an int that is not an integer, a bool that is not True or False;
the configurations' own range checks then compare numbers only.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from robots.errors import InvalidConfigError
from robots.numbers import finite_float, is_integer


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
            if not isinstance(value, bool | np.bool_):
                raise InvalidConfigError(f"{f.name} must be True or False, got {value!r}", f.name)
        elif kind == "int":
            if not is_integer(value):
                raise InvalidConfigError(f"{f.name} must be an integer, got {value!r}", f.name)
        elif kind == "float" and finite_float(value) is None:  # 10**400 too: math.isfinite raised
            raise InvalidConfigError(f"{f.name} must be a finite number, got {value!r:.40}", f.name)


def check_non_negative(config: object, names: tuple[str, ...]) -> None:
    for name in names:
        if getattr(config, name) < 0:
            raise InvalidConfigError(f"{name} must be non-negative", name)


def check_weight(name: str, weight: object) -> float:
    """A task's weight: a finite non-negative number, refused naming the task otherwise."""
    check_gains(f"task {name!r}", weight=weight)
    return float(weight)  # type: ignore[arg-type]


def check_gains(owner: str, **gains: object) -> None:
    """The gains, weights or forces of ``owner`` (a part, "task 'com'"): finite non-negative
    numbers, each refused by its name."""
    for field, value in gains.items():
        number = finite_float(value)
        if number is None or number < 0:
            raise InvalidConfigError(f"{owner}: {field} must be a finite non-negative number, got {value!r:.40}", field)


def check_positive(owner: str, **values: object) -> None:
    """Numbers of ``owner`` that must be finite and positive (a sole's size, a friction
    coefficient, a period), each refused by its name: booleans, strings and 10**400 too."""
    for field, value in values.items():
        number = finite_float(value)
        if number is None or not number > 0:
            raise InvalidConfigError(f"{owner}: {field} must be a finite positive number, got {value!r:.40}", field)


def check_name(kind: str, name: object) -> str:
    """A part's name: a non-empty string (None read as a name and collided nowhere)."""
    if not isinstance(name, str) or not name:
        raise InvalidConfigError(f"a {kind}'s name must be a non-empty string, got {name!r:.40}", "name")
    return name


def check_frame_id(name: str, frame_id: object) -> int:
    """A frame id (an integer; ``model.getFrameId(name)`` gives it) of task or contact ``name``; its
    range is checked by the formulation that takes the part, against its model."""
    if not is_integer(frame_id):
        raise InvalidConfigError(
            f"{name!r}: frame_id must be a frame's index (model.getFrameId(name)), got {frame_id!r}", "frame_id"
        )
    return int(frame_id)
