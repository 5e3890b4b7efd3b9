"""The safety corridor a flight is watched against: the planned path, a half-width, and the obstacles.

A flown position is unsafe when it is farther than ``bound_m`` from the planned path (the polyline the
vehicle was asked to follow, lead-in included) or inside an obstacle inflated by the mission's safety
margin. Plans made with ``flight.corridor_m`` keep that much clearance beyond the safety margin, so a
vehicle that stays inside the corridor never enters an inflated obstacle; the second test still runs,
so that a plan made without that clearance cannot fly into one unnoticed.

Distances are exact point-to-segment distances to the dense polyline (the trajectory sampled at least
every few centimetres), in the plan's ENU frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..geometry import World

FloatArray = NDArray[np.float64]

_CHUNK = 256  # points per block in the vectorised distance (memory: chunk x segments)


def polyline_distance(points: ArrayLike, polyline: ArrayLike) -> FloatArray:
    """Distance from each of the (M, 3) ``points`` to the (N, 3) polyline (a single point if N == 1)."""
    p = np.atleast_2d(np.asarray(points, dtype=np.float64))
    line = np.atleast_2d(np.asarray(polyline, dtype=np.float64))
    if len(line) == 1:
        return np.linalg.norm(p - line[0], axis=1)
    a, d = line[:-1], np.diff(line, axis=0)
    dd = np.maximum(np.einsum("ij,ij->i", d, d), 1e-18)
    out = np.empty(len(p))
    for lo in range(0, len(p), _CHUNK):
        rel = p[lo:lo + _CHUNK, None, :] - a[None, :, :]
        t = np.clip(np.einsum("mij,ij->mi", rel, d) / dd, 0.0, 1.0)
        gap = rel - t[..., None] * d[None, :, :]
        out[lo:lo + _CHUNK] = np.sqrt(np.einsum("mij,mij->mi", gap, gap).min(axis=1))
    return out


@dataclass(frozen=True)
class Corridor:
    """``path_enu`` (N, 3) the planned path, ``bound_m`` the half-width, ``world`` inflated by the safety margin."""

    path_enu: FloatArray
    bound_m: float
    world: World

    def __post_init__(self) -> None:
        if not (self.bound_m >= 0 and math.isfinite(self.bound_m)):
            raise ValueError(f"corridor bound must be a finite number >= 0, got {self.bound_m}")

    def deviation(self, points_enu: ArrayLike) -> FloatArray:
        """Distance of each point from the planned path."""
        return polyline_distance(points_enu, self.path_enu)

    def violation(self, point_enu: ArrayLike) -> str | None:
        """Why ``point_enu`` is unsafe (one line), or None if it is inside the corridor."""
        p = np.asarray(point_enu, dtype=np.float64).reshape(1, 3)
        where = np.round(p[0], 2).tolist()
        if self.world.inside_inflated(p)[0]:
            return (f"the vehicle entered an obstacle inflated by the {self.world.margin:g} m safety margin "
                    f"at {where}")
        off = float(self.deviation(p)[0])
        if off > self.bound_m:
            return f"the vehicle left the corridor: {off:.2f} m from the planned path at {where} (bound {self.bound_m:g} m)"
        return None
