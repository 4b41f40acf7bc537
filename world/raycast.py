"""Geometry against axis-aligned boxes: ray casting and footprint overlap.

The numpy functions work over all boxes at once (linear in the number of boxes);
:func:`boxes_near` lets a caller keep a small neighbourhood of boxes. Over such a handful,
numpy's cost per call outweighs the arithmetic, so the kinematic body's hot path uses the plain
float forms (:func:`ray_distance`, :func:`footprint_floats`, :func:`bounds_overlap`): the same
operations in the same order, hence the same results bit for bit.
Boxes are rows [xmin, ymin, xmax, ymax].
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

Box = tuple[float, float, float, float]
"""One box as plain floats: (xmin, ymin, xmax, ymax)."""
Corners = tuple[tuple[float, float], tuple[float, float], tuple[float, float], tuple[float, float]]
"""The 4 corners of a footprint, in order around it, as plain floats."""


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
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    a, b = length_m / 2.0, width_m / 2.0
    local = np.array(((a, b), (-a, b), (-a, -b), (a, -b)))
    return np.column_stack(
        (x_m + local[:, 0] * c - local[:, 1] * s, y_m + local[:, 0] * s + local[:, 1] * c)
    )


def box_rows(boxes: np.ndarray) -> list[Box]:
    """Boxes (an array of rows, or one box) as plain floats, for the plain-float functions below."""
    return [(x0, y0, x1, y1) for x0, y0, x1, y1 in np.asarray(boxes, dtype=np.float64).reshape(-1, 4).tolist()]


def ray_distance(boxes: Sequence[Box], x_m: float, y_m: float, cos_a: float, sin_a: float,
                 max_range_m: float) -> float:
    """:func:`cast_rays` for one ray (origin, direction cosines) over a few boxes, in plain floats.

    The same result bit for bit: the slab parameters are the same products, and the nearest hit
    is a minimum (exact in any order); a box wholly behind the origin is passed over (each row
    has min <= max, as everywhere here). math.inf beyond max_range_m; 0.0 from inside a box.
    """
    inf = math.inf
    inv_x = 1.0 / cos_a if cos_a != 0.0 else 0.0
    inv_y = 1.0 / sin_a if sin_a != 0.0 else 0.0
    best = inf
    for x0, y0, x1, y1 in boxes:
        # per axis: a box wholly behind the origin leaves the ray (its exit before 0) at once
        if cos_a > 0.0:
            if x1 < x_m:
                continue
            x_near, x_far = (x0 - x_m) * inv_x, (x1 - x_m) * inv_x
        elif cos_a < 0.0:
            if x0 > x_m:
                continue
            x_near, x_far = (x1 - x_m) * inv_x, (x0 - x_m) * inv_x
        elif x0 <= x_m <= x1:
            x_near, x_far = -inf, inf
        else:
            continue
        if sin_a > 0.0:
            if y1 < y_m:
                continue
            y_near, y_far = (y0 - y_m) * inv_y, (y1 - y_m) * inv_y
        elif sin_a < 0.0:
            if y0 > y_m:
                continue
            y_near, y_far = (y1 - y_m) * inv_y, (y0 - y_m) * inv_y
        elif y0 <= y_m <= y1:
            y_near, y_far = -inf, inf
        else:
            continue
        t_near = x_near if x_near > y_near else y_near
        t_far = x_far if x_far < y_far else y_far
        if t_near <= t_far and t_far >= 0.0:
            if t_near < 0.0:
                t_near = 0.0
            if t_near < best:
                best = t_near
    return inf if best > max_range_m else best


def footprint_floats(x_m: float, y_m: float, cos_yaw: float, sin_yaw: float, length_m: float,
                     width_m: float) -> Corners:
    """:func:`footprint_corners` as plain floats, bit for bit given numpy's cosine and sine of the
    yaw (:func:`yaw_cos_sin`)."""
    c, s = cos_yaw, sin_yaw
    a, b = length_m / 2.0, width_m / 2.0
    return ((x_m + a * c - b * s, y_m + a * s + b * c), (x_m + -a * c - b * s, y_m + -a * s + b * c),
            (x_m + -a * c - -b * s, y_m + -a * s + -b * c), (x_m + a * c - -b * s, y_m + a * s + -b * c))


def yaw_cos_sin(yaw_rad: float) -> tuple[float, float]:
    """numpy's cosine and sine of yaw_rad (those :func:`footprint_corners` uses), as floats."""
    return float(np.cos(yaw_rad)), float(np.sin(yaw_rad))


def bounds_overlap(boxes: Sequence[Box], corners: Corners) -> bool:
    """Whether any box overlaps the corners' bounding box: the first test of :func:`rect_overlaps`,
    so where this is False no box overlaps the footprint."""
    (ax, ay), (bx, by), (cx, cy), (dx, dy) = corners
    lo_x, lo_y, hi_x, hi_y = min(ax, bx, cx, dx), min(ay, by, cy, dy), max(ax, bx, cx, dx), max(ay, by, cy, dy)
    for x0, y0, x1, y1 in boxes:
        if lo_x < x1 and hi_x > x0 and lo_y < y1 and hi_y > y0:
            return True
    return False
