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


def body_gap(p: list[tuple[float, float]], q: list[tuple[float, float]]) -> float:
    """Distance between two car bodies [m]; 0 when they overlap: the least distance from a
    corner of one to an edge of the other (written out: the emergency brake and the safety
    monitor measure every pair of nearby cars with it, many thousand times a second)."""
    if _overlap(p, q):
        return 0.0
    best2 = math.inf
    for poly, other in ((p, q), (q, p)):
        for i in range(4):
            ax, ay = poly[i]
            bx, by = poly[(i + 1) % 4]
            dx, dy = bx - ax, by - ay
            inv = 1.0 / (dx * dx + dy * dy)
            for px, py in other:
                t = ((px - ax) * dx + (py - ay) * dy) * inv
                t = 0.0 if t < 0.0 else 1.0 if t > 1.0 else t
                ex, ey = ax + t * dx - px, ay + t * dy - py
                d2 = ex * ex + ey * ey
                if d2 < best2:
                    best2 = d2
    return math.sqrt(best2)
