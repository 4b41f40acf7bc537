"""Geometry against axis-aligned boxes: ray casting and footprint overlap.

``cast_rays`` and ``rect_overlaps`` are numpy over all boxes at once (linear in the number of
boxes); :func:`boxes_near` lets a caller keep a small neighbourhood of boxes. For a handful of
boxes and rays, numpy's per-call cost dwarfs the arithmetic: ``ray_distance`` and
``overlaps_any`` do the same float operations on Python floats, giving the same results bit
for bit, for the kinematic body's hot path. Boxes are rows [xmin, ymin, xmax, ymax].
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

Box = tuple[float, float, float, float]
"""One box as Python floats: (xmin, ymin, xmax, ymax)."""
Point = tuple[float, float]


def cast_rays(
    boxes: np.ndarray, origins: np.ndarray, angles_rad: np.ndarray, max_range_m: float
) -> np.ndarray:
    """Distance along each ray to the nearest box (slab method); np.inf beyond max_range_m.

    origins (M, 2), angles_rad (M,) -> (M,). A ray starting inside (or on) a box returns 0.0.
    """
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    origins = np.asarray(origins, dtype=np.float64).reshape(-1, 2)
    angles = np.asarray(angles_rad, dtype=np.float64).reshape(-1)
    if len(boxes) == 0:
        return np.full(len(angles), np.inf)
    x_near, x_far = _slab(boxes[:, 0], boxes[:, 2], origins[:, :1], np.cos(angles)[:, None])
    y_near, y_far = _slab(boxes[:, 1], boxes[:, 3], origins[:, 1:], np.sin(angles)[:, None])
    t_near = np.maximum(x_near, y_near)
    t_far = np.minimum(x_far, y_far)
    hit = (t_near <= t_far) & (t_far >= 0.0)
    dist: np.ndarray = np.where(hit, np.maximum(t_near, 0.0), np.inf).min(axis=1)
    dist[dist > max_range_m] = np.inf
    return dist


def _slab(
    lo: np.ndarray, hi: np.ndarray, o: np.ndarray, d: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Entry and exit ray parameters for one axis' slabs; (M, N) each. A ray parallel to the
    axis' slabs is inside for all t (-inf, inf) or never (inf, -inf)."""
    parallel = d == 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / np.where(parallel, 1.0, d)
        t1 = (lo - o) * inv
        t2 = (hi - o) * inv
    near, far = np.minimum(t1, t2), np.maximum(t1, t2)
    if parallel.any():
        inside = (o >= lo) & (o <= hi)
        near = np.where(parallel, np.where(inside, -np.inf, np.inf), near)
        far = np.where(parallel, np.where(inside, np.inf, -np.inf), far)
    return near, far


def rect_overlaps(boxes: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """Per box, whether it overlaps the oriented rectangle with these 4 corners (in order
    around it), by the separating axis test. Touching edges do not count as overlap."""
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    corners = np.asarray(corners, dtype=np.float64).reshape(4, 2)
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    overlap = (lo[0] < boxes[:, 2]) & (hi[0] > boxes[:, 0])
    overlap &= (lo[1] < boxes[:, 3]) & (hi[1] > boxes[:, 1])
    if not overlap.any():
        return np.asarray(overlap)
    centre = (boxes[:, :2] + boxes[:, 2:]) * 0.5
    half = (boxes[:, 2:] - boxes[:, :2]) * 0.5
    for axis in (corners[1] - corners[0], corners[3] - corners[0]):
        proj = corners @ axis
        c = centre @ axis
        r = half @ np.abs(axis)
        overlap &= (c - r < proj.max()) & (c + r > proj.min())
    return np.asarray(overlap)


def boxes_near(boxes: np.ndarray, x_m: float, y_m: float, radius_m: float) -> np.ndarray:
    """The boxes whose closest point is within radius_m of (x_m, y_m)."""
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    dx = np.maximum(np.maximum(boxes[:, 0] - x_m, x_m - boxes[:, 2]), 0.0)
    dy = np.maximum(np.maximum(boxes[:, 1] - y_m, y_m - boxes[:, 3]), 0.0)
    near: np.ndarray = boxes[dx * dx + dy * dy <= radius_m * radius_m]
    return near


def footprint_corners(
    x_m: float, y_m: float, yaw_rad: float, length_m: float, width_m: float
) -> np.ndarray:
    """The 4 corners (in order around it) of a length x width rectangle centred at the pose."""
    return np.array(footprint_points(x_m, y_m, yaw_rad, length_m, width_m))


def footprint_points(
    x_m: float, y_m: float, yaw_rad: float, length_m: float, width_m: float
) -> list[Point]:
    """``footprint_corners`` as Python floats."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    a, b = length_m / 2.0, width_m / 2.0
    return [(x_m + u * c - v * s, y_m + u * s + v * c) for u, v in ((a, b), (-a, b), (-a, -b), (a, -b))]


def box_rows(boxes: np.ndarray) -> list[Box]:
    """The boxes as Python floats, for ``ray_distance`` and ``overlaps_any``."""
    return [(x0, y0, x1, y1) for x0, y0, x1, y1 in np.asarray(boxes, dtype=np.float64).reshape(-1, 4).tolist()]


def ray_distance(rows: Sequence[Box], x_m: float, y_m: float, angle_rad: float, max_range_m: float) -> float:
    """``cast_rays`` of one ray from (x_m, y_m), by the same operations on Python floats."""
    dx, dy = math.cos(angle_rad), math.sin(angle_rad)
    inf = math.inf
    inv_x = 1.0 / dx if dx != 0.0 else 1.0
    inv_y = 1.0 / dy if dy != 0.0 else 1.0
    best = inf
    for x0, y0, x1, y1 in rows:
        # The slabs of each axis (``_slab``): a ray parallel to them is inside for all t or never.
        if dx != 0.0:
            t1, t2 = (x0 - x_m) * inv_x, (x1 - x_m) * inv_x
            t_near, t_far = (t1, t2) if t1 <= t2 else (t2, t1)
        elif x0 <= x_m <= x1:
            t_near, t_far = -inf, inf
        else:
            continue
        if dy != 0.0:
            t1, t2 = (y0 - y_m) * inv_y, (y1 - y_m) * inv_y
            if t1 > t2:
                t1, t2 = t2, t1
        elif y0 <= y_m <= y1:
            t1, t2 = -inf, inf
        else:
            continue
        if t1 > t_near:
            t_near = t1
        if t2 < t_far:
            t_far = t2
        if t_near <= t_far and t_far >= 0.0:
            t = t_near if t_near >= 0.0 else 0.0
            if t < best:
                best = t
    return inf if best > max_range_m else best


def overlaps_any(rows: Sequence[Box], boxes: np.ndarray, corners: Sequence[Point]) -> bool:
    """``rect_overlaps(boxes, corners).any()``: rows are the boxes as Python floats. The
    bounding-box test runs on floats; the separating axis test, if a box passes it, is numpy's."""
    xs = [p[0] for p in corners]
    ys = [p[1] for p in corners]
    lo_x, hi_x, lo_y, hi_y = min(xs), max(xs), min(ys), max(ys)
    for x0, y0, x1, y1 in rows:
        if lo_x < x1 and hi_x > x0 and lo_y < y1 and hi_y > y0:
            return bool(rect_overlaps(boxes, np.array(corners)).any())
    return False
