"""The reach plane: where 2-D hand positions become 3-D end-effector targets, and the scale.

Two spaces meet here:

* **Hand space** is the monkey's hand in the data's frame (metres, m/s): x to the right, y up
  on the screen in front of it, targets about 0.12 m from the centre, speeds up to ~1 m/s.
  Decoder outputs, encoder inputs and env actions are hand velocities.
* **The reach plane** of an arm is a horizontal square above the table in front of that arm,
  in which its end-effector moves. Plane coordinates ``(x, y)`` are metres from the plane
  origin; plane x points to the arm's right (world -y) and plane y points away from the arm
  (world +x), so a person standing behind the arm (or the ``<arm>_top`` camera) sees the
  plane as the monkey saw its screen.

``HAND_TO_ROBOT`` is the one scale between them: a hand displacement or velocity ``v`` is
``hand_to_robot(v) = HAND_TO_ROBOT * v`` in the reach plane. At 0.5, hand targets at 0.12 m map
to 0.06 m, inside the plane's 0.08 m half-width, leaving 2 cm (4 cm of hand travel) for
overshoot; a 1 m/s hand moves the end-effector at 0.5 m/s.

The plane origin and half-width of each arm come from the ``<arm>_reach_plane`` site in
``assets/koch_v1_1/scene.xml`` (``pos`` and the first ``size``): 0.20 m in front of the arm's
base, 0.05 m above the table, 0.08 m half-width. There every point is reachable with at least
0.3 rad to spare at each of the first four joints (checked by the tests).
"""

from __future__ import annotations

import functools
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np

from jenkins_env.errors import unknown_name
from jenkins_env.resources import asset_path

HAND_TO_ROBOT: float = 0.5
"""Reach-plane metres per hand metre (also m/s per hand m/s)."""

HAND_TARGET_RADIUS_M: float = 0.12
"""Distance of the centre-out targets from the centre in hand space (m)."""

PLANE_X_AXIS: tuple[float, float, float] = (0.0, -1.0, 0.0)
"""World direction of plane x: the arm's right."""

PLANE_Y_AXIS: tuple[float, float, float] = (1.0, 0.0, 0.0)
"""World direction of plane y: away from the arm."""


def hand_to_robot(v) -> np.ndarray:
    """Hand-space displacement or velocity (m, m/s, last axis 2) to reach-plane units."""
    return np.asarray(v, dtype=float) * HAND_TO_ROBOT


def robot_to_hand(v) -> np.ndarray:
    """Reach-plane displacement or velocity (m, m/s, last axis 2) to hand-space units."""
    return np.asarray(v, dtype=float) / HAND_TO_ROBOT


@functools.cache
def _plane_geoms() -> dict[str, tuple[tuple[float, ...], tuple[float, ...]]]:
    """``{arm: (pos, size)}`` of the ``<arm>_reach_plane`` sites in scene.xml."""
    root = ET.parse(asset_path("scene.xml")).getroot()
    planes = {}
    for site in root.iter("site"):
        name = site.get("name", "")
        if name.endswith("_reach_plane"):
            pos = tuple(float(x) for x in site.get("pos").split())
            size = tuple(float(x) for x in site.get("size").split())
            planes[name.removesuffix("_reach_plane")] = (pos, size)
    return planes


@dataclass(frozen=True)
class ReachPlane:
    """An arm's reach plane: origin (world m), in-plane axes, and a square of ``half_width`` m."""

    arm: str
    origin: np.ndarray
    x_axis: np.ndarray
    y_axis: np.ndarray
    half_width: float

    @classmethod
    def for_arm(cls, arm: str) -> ReachPlane:
        """The plane of ``"leader"`` or ``"follower"``, as drawn in scene.xml."""
        planes = _plane_geoms()
        if arm not in planes:
            raise unknown_name("arm", arm, planes)
        pos, size = planes[arm]
        return cls(
            arm=arm,
            origin=np.array(pos),
            x_axis=np.array(PLANE_X_AXIS),
            y_axis=np.array(PLANE_Y_AXIS),
            half_width=float(size[0]),
        )

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper corners of the workspace in plane coordinates (m)."""
        return np.full(2, -self.half_width), np.full(2, self.half_width)

    def to_world(self, xy) -> np.ndarray:
        """Plane coordinates (m, shape (..., 2)) to world points (m, shape (..., 3))."""
        xy = _check_last_axis(xy, 2, "xy")
        return self.origin + xy[..., :1] * self.x_axis + xy[..., 1:] * self.y_axis

    def from_world(self, xyz) -> np.ndarray:
        """World points (m, shape (..., 3)) to plane coordinates (their projection, m)."""
        offset = _check_last_axis(xyz, 3, "xyz") - self.origin
        if offset.ndim == 1:  # one point: the same products, without stack's layers
            return np.array([offset @ self.x_axis, offset @ self.y_axis])
        return np.stack([offset @ self.x_axis, offset @ self.y_axis], axis=-1)

    def contains(self, xy) -> bool | np.ndarray:
        """Whether plane points (m, shape (..., 2)) lie inside the workspace square."""
        inside = np.all(np.abs(_check_last_axis(xy, 2, "xy")) <= self.half_width, axis=-1)
        return bool(inside) if inside.ndim == 0 else inside

    def clip(self, xy) -> np.ndarray:
        """Plane points (m, shape (..., 2)) clipped into the workspace square."""
        return np.clip(_check_last_axis(xy, 2, "xy"), -self.half_width, self.half_width)


def _check_last_axis(values, size: int, what: str) -> np.ndarray:
    array = np.asarray(values, dtype=float)
    if array.ndim == 0 or array.shape[-1] != size:
        raise ValueError(f"{what} must have last axis of size {size} (metres); got {array.shape}")
    if not np.isfinite(array).all():
        raise ValueError(f"{what} must be finite; got {array.tolist()}")
    return array
