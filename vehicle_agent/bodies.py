"""Car bodies as footprints on the floor: their corners and the gap between two of them. Pure;
the results, the safety monitor, the stations and each car's emergency brake measure with it."""

from __future__ import annotations

import math

from vehicle_agent.car import LAB_CAR

FRONT_OFFSET = LAB_CAR.length - LAB_CAR.rear_overhang  # [m] rear axle → front bumper


def corners(x: float, y: float, yaw: float) -> list[tuple[float, float]]:
    """The four corners of a car body whose rear axle is at (x, y)."""
    c, s = math.cos(yaw), math.sin(yaw)
    back, front = -LAB_CAR.rear_overhang, FRONT_OFFSET
    w = LAB_CAR.width / 2
    return [(x + c * a - s * b, y + s * a + c * b) for a, b in
            ((back, -w), (front, -w), (front, w), (back, w))]


def _overlap(p: list[tuple[float, float]], q: list[tuple[float, float]]) -> bool:
    """Separating-axis test for two convex quadrilaterals."""
    for poly in (p, q):
        for i in range(4):
            (x1, y1), (x2, y2) = poly[i], poly[(i + 1) % 4]
            nx, ny = y1 - y2, x2 - x1
            a = [nx * x + ny * y for x, y in p]
            b = [nx * x + ny * y for x, y in q]
            if max(a) < min(b) or max(b) < min(a):
                return False
    return True


def _seg_dist(a: tuple[float, float], b: tuple[float, float], p: tuple[float, float]) -> float:
    dx, dy = b[0] - a[0], b[1] - a[1]
    t = ((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / (dx * dx + dy * dy)
    t = min(1.0, max(0.0, t))
    return math.hypot(a[0] + t * dx - p[0], a[1] + t * dy - p[1])


def body_gap(p: list[tuple[float, float]], q: list[tuple[float, float]]) -> float:
    """Distance between two car bodies [m]; 0 when they overlap."""
    if _overlap(p, q):
        return 0.0
    best = math.inf
    for poly, other in ((p, q), (q, p)):
        for i in range(4):
            for pt in other:
                best = min(best, _seg_dist(poly[i], poly[(i + 1) % 4], pt))
    return best
