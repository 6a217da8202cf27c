r"""Which operational coordinates an arm is controlled in: the choice for ``n != m`` arms.

A URDF arm's operational coordinates are a choice (issue 15): the whole pose, or a
subset of its components when the arm has fewer joints than six, or when only part of
the pose matters (a position-only teleoperation). A choice is a list of components of
the pose ``(x, y, z, yaw, pitch, roll)`` of :mod:`armsync.models.pose` (ZYX Euler angles
about the reference rotation), in that order; the arm's ``x``, ``J`` and ``dJ`` are the
rows of the pose's. Named choices:

===================  =====================================  ===
``coordinates``      components                             m
===================  =====================================  ===
``"pose-zyx"``       x, y, z, yaw, pitch, roll              6
``"position"``       x, y, z                                3
``"position-yaw"``   x, y, z, yaw                           4
``"planar-xy"``      x, y (joints about the base z axis)    2
``"planar-xyphi"``   x, y, rotation about z                 3
===================  =====================================  ===

An arm needs at least as many joints as coordinates (``n >= m``); ``n > m`` makes it
redundant (:mod:`armsync.models.opspace`). Fewer joints than coordinates is refused by
:func:`check_joint_count`, with the components to drop.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

#: The components of the pose coordinates, in their order in ``x``.
POSE_COMPONENTS = ("x", "y", "z", "yaw", "pitch", "roll")
#: Named choices of :mod:`armsync.models.pinocchio_arm` and their pose components
#: (``None``: the planar coordinates, not rows of the pose).
NAMED = {"pose-zyx": POSE_COMPONENTS, "position": POSE_COMPONENTS[:3],
         "position-yaw": POSE_COMPONENTS[:4], "planar-xy": None, "planar-xyphi": None}
#: Number of coordinates of the planar choices.
PLANAR_DIMS = {"planar-xy": 2, "planar-xyphi": 3}


def pose_rows(coordinates: Any) -> tuple[int, ...] | None:
    """Rows of the pose vector an arm's coordinates are (``None``: a planar choice).

    ``coordinates`` is a name of :data:`NAMED` or a list of :data:`POSE_COMPONENTS`.

    Raises
    ------
    ValueError
        Unknown name or component, a repeated one, or components out of the pose's order.
    """
    if isinstance(coordinates, str):
        if coordinates not in NAMED:
            raise ValueError(f"coordinates: expected one of {', '.join(NAMED)} or a list of "
                             f"{', '.join(POSE_COMPONENTS)}, got {coordinates!r}")
        names = NAMED[coordinates]
        return None if names is None else tuple(range(len(names)))
    if not isinstance(coordinates, Sequence) or not coordinates:
        raise ValueError("coordinates: expected a name or a non-empty list of components")
    rows = []
    for c in coordinates:
        if c not in POSE_COMPONENTS:
            raise ValueError(f"coordinates: unknown component {c!r}; expected some of "
                             f"{', '.join(POSE_COMPONENTS)}")
        rows.append(POSE_COMPONENTS.index(c))
    if rows != sorted(set(rows)):
        raise ValueError(f"coordinates: components must be distinct and in the order "
                         f"{', '.join(POSE_COMPONENTS)}, got {list(coordinates)}")
    return tuple(rows)


def normalized(coordinates: Any) -> Any:
    """A choice as its name if it has one (a list of components otherwise, as a tuple)."""
    rows = pose_rows(coordinates)
    if isinstance(coordinates, str):
        return coordinates
    for name, names in NAMED.items():
        if names is not None and rows == tuple(range(len(names))):
            return name
    return tuple(coordinates)


def coordinate_dim(coordinates: Any) -> int:
    """``m``, the number of coordinates of a choice."""
    rows = pose_rows(coordinates)
    return PLANAR_DIMS[coordinates] if rows is None else len(rows)


def components(coordinates: Any) -> tuple[str, ...]:
    """Names of the components of a choice (planar: ``x, y`` and ``phi``)."""
    rows = pose_rows(coordinates)
    if rows is None:
        return ("x", "y", "phi")[:PLANAR_DIMS[coordinates]]
    return tuple(POSE_COMPONENTS[r] for r in rows)


def check_joint_count(n: int, coordinates: Any, names: Sequence[str], where: str) -> None:
    """Refuse an arm with fewer joints than coordinates, naming what to drop.

    Raises
    ------
    ValueError
        ``n < m``: the message lists the joints and suggests the choices with ``n``
        coordinates or fewer.
    """
    m = coordinate_dim(coordinates)
    if n >= m:
        return
    comps = components(coordinates)
    pose = comps[:3] == POSE_COMPONENTS[:3]
    hint = f"e.g. coordinates = {list(comps[:n])}" + (" or 'position'" if pose and n >= 3
                                                     else "")
    raise ValueError(f"coordinates: {where} has {n} joints {list(names)} but {m} "
                     f"coordinates {list(comps)}; drop {m - n} of them (keep components the "
                     f"arm moves independently): {hint}")
