"""The minimal circumscribed (enclosing) sphere of a point set.

Exact, by the pivoting method (Gaertner's "miniball" idea, the iterative form
of Welzl's algorithm): keep a support set of at most four points whose
smallest enclosing ball is the current ball; add the point farthest outside
(found vectorised over all points), recompute the smallest ball of the at most
five support points by trying their subsets, and repeat until no point lies
outside. The radius grows strictly at each step, so it terminates; each step
is one vectorised pass over the points. Callers pass hull vertices when they
have them (fewer points, same ball).

Hand-written although ``trimesh.nsphere.minimum_nsphere`` gives the same ball
(to about 1e-13 of the radius; it is this module's test oracle): trimesh's
furthest-site Voronoi diagram is 2 times slower on the game models' hulls
and over 100 times slower on a hull of 20,000 points, which a model within
the size limits can have, and a node loads models on its own thread
(``tools/bench/geometry.py``).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sarw_edge.errors import GeometryError

Array = NDArray[np.float64]

_REL = 1e-9


@dataclass(frozen=True)
class Sphere:
    """A ball: ``center`` (3,) and ``radius`` in the frame of the points."""

    center: tuple[float, float, float]
    radius: float

    def contains(self, pts: ArrayLike, slack: float = 1e-9) -> NDArray[np.bool_]:
        p = np.asarray(pts, dtype=np.float64).reshape(-1, 3)
        d = np.linalg.norm(p - np.asarray(self.center), axis=1)
        out: NDArray[np.bool_] = d <= self.radius * (1.0 + slack) + slack
        return out

    def scaled(self, factor: float) -> Sphere:
        """The same centre, radius times ``factor`` (the paper enlarges by 20%: 1.2)."""
        return Sphere(self.center, self.radius * factor)


def _circum(pts: Array) -> tuple[Array, float] | None:
    """Smallest ball with every point of ``pts`` (1 to 4) on its boundary;
    ``None`` when they are degenerate (collinear triple, coplanar quadruple)."""
    k = pts.shape[0]
    a = pts[0]
    if k == 1:
        return a.copy(), 0.0
    if k == 2:
        c = 0.5 * (pts[0] + pts[1])
        return c, float(np.linalg.norm(pts[1] - c))
    if k == 3:
        ab, ac = pts[1] - a, pts[2] - a
        n = np.cross(ab, ac)
        nn = float(n @ n)
        scale = max(float(ab @ ab), float(ac @ ac))
        if nn <= 1e-18 * scale * scale or scale == 0.0:
            return None
        c = a + (float(ac @ ac) * np.cross(n, ab) + float(ab @ ab) * np.cross(ac, n)) / (2.0 * nn)
        return c, float(np.linalg.norm(a - c))
    m = pts[1:] - a
    rhs = 0.5 * np.sum(m * m, axis=1)
    det = float(np.linalg.det(m))
    scale = float(np.max(np.abs(m))) ** 3
    if scale == 0.0 or abs(det) <= 1e-12 * scale:
        return None
    x = np.linalg.solve(m, rhs)
    return a + x, float(np.linalg.norm(x))


def _ball_of_few(support: Array) -> tuple[Array, float, Array]:
    """Smallest ball of at most five points: ``(center, radius, defining points)``."""
    best: tuple[Array, float, Array] | None = None
    n = support.shape[0]
    for k in range(1, min(n, 4) + 1):
        for idx in itertools.combinations(range(n), k):
            sub = support[list(idx)]
            ball = _circum(sub)
            if ball is None:
                continue
            c, r = ball
            if best is not None and r >= best[1]:
                continue
            d = np.linalg.norm(support - c, axis=1)
            if np.all(d <= r * (1.0 + _REL) + 1e-12):
                best = (c, r, sub)
    assert best is not None  # the two farthest points always give a candidate
    return best


def minimal_sphere(points: ArrayLike, max_iter: int = 10_000) -> Sphere:
    """Minimal enclosing sphere of ``points`` ``(n, 3)`` (n >= 1)."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if pts.shape[0] == 0:
        raise GeometryError("points: expected at least one point for a sphere", field="points")
    if not np.all(np.isfinite(pts)):
        raise GeometryError("points: expected finite values", field="points")
    p0 = pts[0]
    p1 = pts[int(np.argmax(np.sum((pts - p0) ** 2, axis=1)))]
    support = np.stack([p0, p1])
    c, r, support = _ball_of_few(support)
    for _ in range(max_iter):
        d = np.linalg.norm(pts - c, axis=1)
        i = int(np.argmax(d))
        if d[i] <= r * (1.0 + _REL) + 1e-12:
            break
        c, r, support = _ball_of_few(np.vstack([support, pts[i]]))
    return Sphere((float(c[0]), float(c[1]), float(c[2])), float(r))
