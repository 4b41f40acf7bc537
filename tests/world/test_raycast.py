"""Ray casting and footprint overlap against axis-aligned boxes."""

from __future__ import annotations

import math

import numpy as np

from world.raycast import (bounds_overlap, box_rows, boxes_near, cast_rays, footprint_corners, footprint_floats, ray_distance,
                           rect_overlaps, yaw_cos_sin)

BOX = np.array([[1.0, -0.5, 2.0, 0.5]])


def test_ray_hits_miss_inside_and_range() -> None:
    origins = np.array([[0.0, 0.0], [0.0, 0.0], [1.5, 0.0], [0.0, 0.0], [0.0, 0.5], [0.0, 1.0]])
    angles = np.array([0.0, math.pi, 0.3, math.atan2(0.5, 1.0), 0.0, -math.pi / 4])
    d = cast_rays(BOX, origins, angles, 5.0)
    assert d[0] == 1.0  # straight on (the ray is exactly parallel to y slabs)
    assert d[1] == np.inf  # facing away
    assert d[2] == 0.0  # starting inside
    assert math.isclose(d[3], math.hypot(1.0, 0.5))  # exactly through the corner
    assert d[4] == 1.0  # grazing the top face counts
    assert math.isclose(d[5], math.sqrt(2))  # diagonal, enters the west face at (1, 0)
    assert cast_rays(BOX, [[0.0, 0.0]], [0.0], 0.99)[0] == np.inf


def test_nearest_of_many_boxes_matches_marching() -> None:
    rng = np.random.default_rng(4)
    lo = rng.uniform(-2, 2, size=(20, 2))
    boxes = np.hstack((lo, lo + rng.uniform(0.05, 0.5, size=(20, 2))))
    origins = rng.uniform(-2.5, 2.5, size=(200, 2))
    angles = rng.uniform(-math.pi, math.pi, size=200)
    d = cast_rays(boxes, origins, angles, 3.0)
    t = np.arange(0.0, 3.0, 5e-4)
    for k in range(200):
        px = origins[k, 0] + t * math.cos(angles[k])
        py = origins[k, 1] + t * math.sin(angles[k])
        inside = ((px[:, None] >= boxes[:, 0]) & (px[:, None] <= boxes[:, 2])
                  & (py[:, None] >= boxes[:, 1]) & (py[:, None] <= boxes[:, 3])).any(axis=1)
        if inside.any():
            assert abs(d[k] - t[np.argmax(inside)]) <= 5e-4 + 1e-12
        else:
            assert d[k] == np.inf or d[k] > 3.0 - 5e-4


def test_rect_overlap_axis_aligned_touching_and_rotated() -> None:
    assert rect_overlaps(BOX, footprint_corners(0.9, 0.0, 0.0, 0.25, 0.15))[0]
    assert not rect_overlaps(BOX, footprint_corners(0.875, 0.0, 0.0, 0.25, 0.15))[0]  # touching
    # rotated 45 deg near the box's corner: bounding boxes overlap, the rectangle does not
    diamond = footprint_corners(0.9, 0.6, math.pi / 4, 0.2, 0.2)
    assert not rect_overlaps(BOX, diamond)[0]
    assert rect_overlaps(BOX, footprint_corners(0.95, 0.55, math.pi / 4, 0.2, 0.2))[0]
    many = np.array([[0, 0, 1, 1], [5, 5, 6, 6], [0.9, 0.9, 3, 3]], dtype=float)
    assert rect_overlaps(many, footprint_corners(1.0, 1.0, 0.3, 0.1, 0.1)).tolist() == [True, False, True]


def test_boxes_near_keeps_only_the_neighbourhood() -> None:
    boxes = np.array([[0, 0, 1, 1], [3, 0, 4, 1], [1.5, 2.0, 1.6, 2.1]], dtype=float)
    near = boxes_near(boxes, 1.5, 0.5, 0.6)
    assert near.tolist() == [[0, 0, 1, 1]]
    assert len(boxes_near(boxes, 1.5, 0.5, 1.5)) == 3


def test_plain_float_forms_give_the_numpy_results_bit_for_bit() -> None:
    rng = np.random.default_rng(7)
    for trial in range(400):
        n = int(rng.integers(0, 10))
        lo = rng.uniform(-1.0, 1.0, size=(n, 2))
        boxes = np.hstack((lo, lo + rng.uniform(0.0, 0.5, size=(n, 2))))
        origins = rng.uniform(-1.2, 1.2, size=(3, 2))
        if trial % 4 == 0:  # on box edges, and rays along the axes
            boxes, origins = np.round(boxes, 1), np.round(origins, 1)
        angles = rng.uniform(-4.0, 4.0, size=3)
        angles[trial % 3] = (0.0, math.pi / 2, -math.pi / 2, math.pi, angles[0])[trial % 5]
        rows = box_rows(boxes)
        plain = [ray_distance(rows, x, y, c, s, 0.7)
                 for (x, y), c, s in zip(origins.tolist(), np.cos(angles).tolist(), np.sin(angles).tolist())]
        assert plain == cast_rays(boxes, origins, angles, 0.7).tolist()
        x, y, yaw = float(origins[0, 0]), float(origins[0, 1]), float(angles[1])
        corners = footprint_corners(x, y, yaw, 0.25, 0.15)
        assert [list(c) for c in footprint_floats(x, y, *yaw_cos_sin(yaw), 0.25, 0.15)] == corners.tolist()
        if rect_overlaps(boxes, corners).any():
            assert bounds_overlap(rows, footprint_floats(x, y, *yaw_cos_sin(yaw), 0.25, 0.15))


def test_box_rows_are_the_boxes_as_the_same_floats() -> None:
    boxes = np.array([[0.0, 0.1, 0.57, 0.2], [1.0 / 3.0, -0.25, 0.5, 2.0]])
    assert box_rows(boxes) == [tuple(row) for row in boxes.tolist()]
    assert box_rows(boxes[1]) == [tuple(boxes[1].tolist())]
