"""The contact point: where the robot pivots on the ground, from its loaded soles' corners.

While every loaded sole is flat on the ground it is the ZMP; once a loaded sole tilts (rolls
onto an edge or a corner) it is the normal-force-weighted mean over the loaded soles of each
one's pivot: its CoP while it is flat, else the centroid of its corners on the ground. A corner is
on the ground when it lies within ``tolerance_m`` of its own sole's lowest corner (the ground
height need not be known, and a sole flat on a step is flat), so a loaded sole always touches
with at least its lowest corner.

One function for :class:`models.whole_body.WholeBodyModel` (NumPy arrays) and
:class:`models.feature_extractor.FeatureExtractor` (plain floats, in the monitor's tick): it
uses only element access and scalar arithmetic, whose results are the same for both.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

Point = Sequence[float]


class ContactPoint(NamedTuple):
    """The contact point (x, y, z) [m] in the world frame, and per sole which of its corners
    touch (None for an unloaded sole)."""

    point: tuple[float, float, float]
    on_ground: tuple[tuple[bool, ...] | None, tuple[bool, ...] | None]


def contact_point(
    loaded: Sequence[bool] | np.ndarray,
    normal_n: Sequence[float] | np.ndarray,
    corners: Sequence[Sequence[Point]] | Sequence[np.ndarray],
    cops: Sequence[Point | None] | np.ndarray,
    zmp: Point | np.ndarray,
    tolerance_m: float,
) -> ContactPoint:
    """The contact point of two soles (see the module docstring).

    ``loaded``: whether each sole carries load; ``normal_n``: their normal forces [N];
    ``corners``: each sole's corners in the world frame [m]; ``cops``: each loaded sole's CoP in
    the world frame [m] (None if unloaded); ``zmp``: the overall ZMP [m].
    """
    if not (loaded[0] or loaded[1]):
        return ContactPoint((zmp[0], zmp[1], zmp[2]), (None, None))
    all_flat = True
    on_ground: list[tuple[bool, ...] | None] = [None, None]
    pivots: list[tuple[float, float, float, float]] = []  # (normal force, x, y, z)
    for k in range(2):
        if not loaded[k]:
            continue
        floor = min(p[2] for p in corners[k])
        touching = tuple(p[2] - floor < tolerance_m for p in corners[k])
        on_ground[k] = touching
        flat = all(touching)
        all_flat = all_flat and flat
        cop = cops[k]
        if flat and cop is not None:
            pivots.append((normal_n[k], cop[0], cop[1], cop[2]))
        else:
            down = [p for p, t in zip(corners[k], touching, strict=True) if t]
            x, y, z = _mean([p[0] for p in down]), _mean([p[1] for p in down]), _mean([p[2] for p in down])
            pivots.append((normal_n[k], x, y, z))
    if all_flat:
        point = (zmp[0], zmp[1], zmp[2])
    else:
        weight = _sum([n for n, *_ in pivots])
        point = (
            _sum([n * x for n, x, _, _ in pivots]) / weight,
            _sum([n * y for n, _, y, _ in pivots]) / weight,
            _sum([n * z for n, _, _, z in pivots]) / weight,
        )
    return ContactPoint(point, (on_ground[0], on_ground[1]))


def _sum(values: Sequence[float]) -> float:
    """Left to right from the first term, as NumPy reduces a few values (no 0.0 start: -0.0 stays)."""
    total = values[0]
    for v in values[1:]:
        total = total + v
    return total


def _mean(values: Sequence[float]) -> float:
    return _sum(values) / len(values)
