"""Analytic stand-in for SurRoL's image point: the centroid of the target's visible pixels.

SurRoL takes the image moments of the target's pixels in its 256² segmentation mask. Here
the cube's silhouette (the convex hull of its 8 projected corners) is clipped to the image
square and its area centroid taken. Occlusion by distractors is not modelled; the render
test (tests/env/test_silhouette_render.py) bounds the difference to the SAPIEN segmentation,
occluded poses included.
"""

from __future__ import annotations

import numpy as np

from env import geometry as geo

IMAGE_SIZE = 256  # SurRoL's render size; its moment centroid sits half a pixel before ours
PIXEL_OFFSET = 1.0 / IMAGE_SIZE
_CORNERS = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
_SQUARE = ((0, 1.0), (0, -1.0), (1, 1.0), (1, -1.0))  # (axis, bound): keep sign*p[axis] <= 1


def _hull(points: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Counter-clockwise convex hull (Andrew's monotone chain)."""
    pts = sorted(set(points))
    if len(pts) < 3:
        return pts

    def cross(o, a, b) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[tuple[float, float]] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list[tuple[float, float]] = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return lower[:-1] + upper[:-1]


def _clip(poly: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Sutherland-Hodgman clipping of a polygon to the square [-1, 1]²."""
    for axis, sign in _SQUARE:
        if not poly:
            break
        out: list[tuple[float, float]] = []
        for k, cur in enumerate(poly):
            prev = poly[k - 1]
            cur_in, prev_in = sign * cur[axis] <= 1.0, sign * prev[axis] <= 1.0
            if cur_in != prev_in:
                t = (sign - prev[axis]) / (cur[axis] - prev[axis])
                out.append((prev[0] + t * (cur[0] - prev[0]), prev[1] + t * (cur[1] - prev[1])))
            if cur_in:
                out.append(cur)
        poly = out
    return poly


def _centroid(poly: list[tuple[float, float]]) -> tuple[float, float, float]:
    """Area and area centroid of a simple polygon."""
    area = cx = cy = 0.0
    for k, (x1, y1) in enumerate(poly):
        x0, y0 = poly[k - 1]
        w = x0 * y1 - x1 * y0
        area += w
        cx += (x0 + x1) * w
        cy += (y0 + y1) * w
    if abs(area) < 1e-12:
        return 0.0, 0.0, 0.0
    return 0.5 * abs(area), cx / (3.0 * area), cy / (3.0 * area)


def visible_centroid(
    centres: np.ndarray, half: float, eye: np.ndarray, rotation: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Image point [B, 2] of axis-aligned cubes (centres [B, 3], half side `half`) and
    whether any part of each lies in the image [B].

    Visible: the centroid of the silhouette clipped to the image (in SurRoL's pixel-index
    convention); otherwise the projected centre, as SurRoL falls back to.
    """
    n = len(centres)
    corners = (centres[:, None, :] + half * _CORNERS[None]).reshape(-1, 3)
    uv_c, depth_c = geo.project(corners, np.repeat(eye, 8, 0), np.repeat(rotation, 8, 0))
    uv_c, depth_c = uv_c.reshape(n, 8, 2), depth_c.reshape(n, 8)
    uv, _ = geo.project(centres, eye, rotation)
    visible = np.zeros(n, dtype=bool)
    inside = (depth_c > 1e-6).all(1) & (uv_c.min(1) < 1.0).all(1) & (uv_c.max(1) > -1.0).all(1)
    for i in np.flatnonzero(inside):
        area, cu, cv = _centroid(_clip(_hull([(float(a), float(b)) for a, b in uv_c[i]])))
        if area > 0.0:
            visible[i] = True
            uv[i] = (cu - PIXEL_OFFSET, cv - PIXEL_OFFSET)
    return uv, visible
