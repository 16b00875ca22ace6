"""A 2D occupancy grid of the floor, in ``map``.

Cell ``(i, j)`` covers ``[i r, (i + 1) r) x [j r, (j + 1) r)`` in the grid's
own frame, whose origin is ``origin = (x0, y0)`` in ``map`` and whose axes are
``map``'s turned by ``yaw`` (radians, counter-clockwise; 0 for every grid
built here, and what a ROS map_server map's ``origin`` says for one read
from a file: the pose of its lower-left cell's corner). ``r = resolution``;
``occupied`` has shape ``(nx, ny)``, indexed ``[i, j]`` (x first). Cells
outside the grid count as occupied.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage

from sarw_edge.errors import PlanningError


@dataclass(frozen=True, eq=False)
class OccupancyGrid:
    """Occupied floor cells. ``occupied``: (nx, ny) bool."""

    origin: tuple[float, float]
    resolution: float
    occupied: NDArray[np.bool_]
    yaw: float = 0.0

    def __post_init__(self) -> None:
        if not self.resolution > 0:
            raise PlanningError(f"grid resolution: expected > 0, got {self.resolution}", field="resolution")
        if self.occupied.ndim != 2:
            raise PlanningError(
                f"grid occupied: expected a 2D array, got shape {self.occupied.shape}", field="occupied"
            )
        if not np.isfinite(self.yaw):
            raise PlanningError(f"grid yaw: expected a finite angle, got {self.yaw}", field="yaw")

    # ------------------------------------------------------------------ construction

    @classmethod
    def empty(cls, bounds: tuple[float, float, float, float], resolution: float) -> OccupancyGrid:
        """An all-free grid over ``bounds = (xmin, ymin, xmax, ymax)``."""
        xmin, ymin, xmax, ymax = bounds
        nx = max(1, int(np.ceil((xmax - xmin) / resolution - 1e-9)))
        ny = max(1, int(np.ceil((ymax - ymin) / resolution - 1e-9)))
        return cls((float(xmin), float(ymin)), float(resolution), np.zeros((nx, ny), dtype=bool))

    @classmethod
    def from_boxes(
        cls, bounds: tuple[float, float, float, float], resolution: float, boxes: ArrayLike
    ) -> OccupancyGrid:
        """Cells whose centre lies in any of ``boxes`` ((n, 4): xmin, ymin, xmax, ymax)
        are occupied."""
        grid = cls.empty(bounds, resolution)
        b = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
        cx, cy = grid.centres()
        occ = np.zeros(grid.occupied.shape, dtype=bool)
        for xmin, ymin, xmax, ymax in b:  # few boxes; each test is vectorised over cells
            occ |= (cx >= xmin) & (cx <= xmax) & (cy >= ymin) & (cy <= ymax)
        return cls(grid.origin, grid.resolution, occ)

    @classmethod
    def from_points(
        cls, bounds: tuple[float, float, float, float], resolution: float, points: ArrayLike
    ) -> OccupancyGrid:
        """Cells holding any of ``points`` ((n, 2) or (n, 3), x and y used) are occupied."""
        grid = cls.empty(bounds, resolution)
        p = np.asarray(points, dtype=np.float64)
        if p.size == 0:
            return grid
        ij = grid.cells_of(p[:, :2])
        ok = grid.inside(ij)
        occ = grid.occupied.copy()
        occ[ij[ok, 0], ij[ok, 1]] = True
        return cls(grid.origin, grid.resolution, occ)

    @classmethod
    def from_mesh(
        cls,
        bounds: tuple[float, float, float, float],
        resolution: float,
        vertices: ArrayLike,
        faces: ArrayLike,
        z_band: tuple[float, float],
    ) -> OccupancyGrid:
        """Cells crossed by any triangle part whose height lies in ``z_band``
        (the robot's body: above the floor, below its top). Triangles are
        sampled on a lattice of barycentric points fine enough for the grid.

        ``vertices``: (n, 3) float; ``faces``: (m, 3) int.
        """
        v = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
        f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
        if len(f) == 0:
            return cls.empty(bounds, resolution)
        tri = v[f]  # (m, 3, 3)
        lo, hi = z_band
        # a triangle wholly below or above the band (the floor, a ceiling) marks nothing
        tri = tri[(tri[:, :, 2].max(axis=1) >= lo) & (tri[:, :, 2].min(axis=1) <= hi)]
        if len(tri) == 0:
            return cls.empty(bounds, resolution)
        edge = np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2).max(axis=1)
        # subdivide long triangles into a barycentric lattice of step <= resolution / 2
        k = np.clip(np.ceil(edge / (0.5 * resolution)).astype(np.int64), 1, 512)
        points = []
        for kk in np.unique(k):  # one vectorised pass per subdivision level
            sel = tri[k == kk]
            a, b = np.meshgrid(np.arange(kk + 1), np.arange(kk + 1), indexing="ij")
            keep = (a + b) <= kk
            w1 = a[keep] / kk
            w2 = b[keep] / kk
            w0 = 1.0 - w1 - w2
            pts = (
                w0[None, :, None] * sel[:, None, 0]
                + w1[None, :, None] * sel[:, None, 1]
                + w2[None, :, None] * sel[:, None, 2]
            ).reshape(-1, 3)
            points.append(pts)
        p = np.concatenate(points)
        p = p[(p[:, 2] >= lo) & (p[:, 2] <= hi)]
        return cls.from_points(bounds, resolution, p)

    @classmethod
    def from_occupancy(
        cls,
        origin: tuple[float, float],
        resolution: float,
        cells: ArrayLike,
        occupied_at: int = 65,
        unknown_occupied: bool = True,
        yaw: float = 0.0,
    ) -> OccupancyGrid:
        """From a ``nav_msgs/OccupancyGrid``'s cells ((height, width), row ``j``
        along y; -1 unknown, 0..100) as map_server thresholds them: a cell at or
        above ``occupied_at`` is occupied, and so is an unknown one unless
        ``unknown_occupied`` is false (Nav2's ``allow_unknown``). ``origin`` and
        ``yaw``: the pose of cell (0, 0)'s corner."""
        c = np.asarray(cells, dtype=np.int16)
        if c.ndim != 2:
            raise PlanningError(f"map cells: expected (height, width), got shape {c.shape}", field="cells")
        occ = (c >= occupied_at) | ((c < 0) & unknown_occupied)
        return cls((float(origin[0]), float(origin[1])), float(resolution), np.ascontiguousarray(occ.T), float(yaw))

    # ------------------------------------------------------------------ geometry

    @property
    def shape(self) -> tuple[int, int]:
        return (int(self.occupied.shape[0]), int(self.occupied.shape[1]))

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """``(xmin, ymin, xmax, ymax)`` in ``map`` of the grid's area (of its
        turned rectangle's corners when ``yaw`` is not 0)."""
        nx, ny = self.shape
        x0, y0 = self.origin
        if self.yaw == 0.0:
            return (x0, y0, x0 + nx * self.resolution, y0 + ny * self.resolution)
        corners = self._to_map(np.array([[0.0, 0.0], [nx, 0.0], [0.0, ny], [nx, ny]]) * self.resolution)
        lo, hi = corners.min(axis=0), corners.max(axis=0)
        return (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))

    def _rotation(self) -> NDArray[np.float64]:
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        return np.array([[c, -s], [s, c]])

    def _to_map(self, local: NDArray[np.float64]) -> NDArray[np.float64]:
        """(..., 2) grid-frame metres -> ``map``."""
        if self.yaw != 0.0:
            local = local @ self._rotation().T
        out: NDArray[np.float64] = local + np.asarray(self.origin)
        return out

    def centres(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Cell centres in ``map`` as two (nx, ny) arrays (x, y)."""
        nx, ny = self.shape
        x = (np.arange(nx) + 0.5) * self.resolution
        y = (np.arange(ny) + 0.5) * self.resolution
        cx, cy = np.meshgrid(x, y, indexing="ij")
        if self.yaw == 0.0:
            return cx + self.origin[0], cy + self.origin[1]
        c = self._to_map(np.stack([cx, cy], axis=-1))
        return c[..., 0], c[..., 1]

    def cells_of(self, xy: ArrayLike) -> NDArray[np.int64]:
        """(n, 2) metres -> (n, 2) cell indices (may lie outside the grid)."""
        p = np.asarray(xy, dtype=np.float64).reshape(-1, 2) - np.asarray(self.origin)
        if self.yaw != 0.0:
            p = p @ self._rotation()  # into the grid's frame: R^T p, row-wise
        out: NDArray[np.int64] = np.floor(p / self.resolution).astype(np.int64)
        return out

    def cell_of(self, x: float, y: float) -> tuple[int, int]:
        ij = self.cells_of([[x, y]])[0]
        return (int(ij[0]), int(ij[1]))

    def centre_of(self, ij: ArrayLike) -> NDArray[np.float64]:
        """(n, 2) cell indices -> (n, 2) cell centres in metres."""
        c = np.asarray(ij, dtype=np.float64).reshape(-1, 2)
        return self._to_map((c + 0.5) * self.resolution)

    def inside(self, ij: ArrayLike) -> NDArray[np.bool_]:
        c = np.asarray(ij, dtype=np.int64).reshape(-1, 2)
        nx, ny = self.shape
        return (c[:, 0] >= 0) & (c[:, 0] < nx) & (c[:, 1] >= 0) & (c[:, 1] < ny)

    def free(self, ij: ArrayLike) -> NDArray[np.bool_]:
        """(n, 2) cells -> (n,) whether each is inside and not occupied."""
        c = np.asarray(ij, dtype=np.int64).reshape(-1, 2)
        ok = self.inside(c)
        out = np.zeros(len(c), dtype=bool)
        out[ok] = ~self.occupied[c[ok, 0], c[ok, 1]]
        return out

    def is_free_xy(self, x: float, y: float) -> bool:
        return bool(self.free(self.cells_of([[x, y]]))[0])

    # ------------------------------------------------------------------ operations

    def inflate(self, radius: float) -> OccupancyGrid:
        """Occupied cells grown by ``radius`` metres (Euclidean, by distance
        transform): a robot of that radius whose centre is in a free cell of the
        result does not touch an obstacle. The border counts as occupied."""
        if radius <= 0:
            return self
        padded = np.pad(~self.occupied, 1, constant_values=False)
        dist = ndimage.distance_transform_edt(padded)[1:-1, 1:-1] * self.resolution
        return OccupancyGrid(self.origin, self.resolution, dist <= radius, self.yaw)

    def union(self, other: OccupancyGrid) -> OccupancyGrid:
        if (other.shape, other.origin, other.resolution, other.yaw) != (
            self.shape,
            self.origin,
            self.resolution,
            self.yaw,
        ):
            raise PlanningError("grid union: grids differ in shape, origin, resolution or yaw", field="other")
        return OccupancyGrid(self.origin, self.resolution, self.occupied | other.occupied, self.yaw)

    def with_discs(self, discs: ArrayLike) -> OccupancyGrid:
        """This grid with the cells whose centre lies in any of ``discs`` ((n, 3):
        x, y, radius) occupied too: other agents' bodies, already inflated by
        the planning agent's own radius."""
        d = np.asarray(discs, dtype=np.float64).reshape(-1, 3)
        if len(d) == 0:
            return self
        cx, cy = self.centres()
        occ = self.occupied.copy()
        for x, y, r in d:  # few bodies; each test is vectorised over cells
            occ |= (cx - x) ** 2 + (cy - y) ** 2 <= r * r
        return OccupancyGrid(self.origin, self.resolution, occ)

    def nearest_free(self, x: float, y: float, max_radius: float = 2.0) -> tuple[float, float]:
        """The centre of the free cell nearest to ``(x, y)`` within ``max_radius``."""
        cx, cy = self.centres()
        d2 = (cx - x) ** 2 + (cy - y) ** 2
        d2 = np.where(self.occupied, np.inf, d2)
        k = int(np.argmin(d2))
        if not np.isfinite(d2.flat[k]) or d2.flat[k] > max_radius**2:
            raise PlanningError(
                f"no free cell within {max_radius} m of ({x:.2f}, {y:.2f})", field="goal", cause="no_free_cell"
            )
        return (float(cx.flat[k]), float(cy.flat[k]))

    def free_cells_within(self, x: float, y: float, radius: float) -> NDArray[np.float64]:
        """Centres ((n, 2) metres) of free cells within ``radius`` of ``(x, y)``,
        nearest first."""
        cx, cy = self.centres()
        d2 = (cx - x) ** 2 + (cy - y) ** 2
        m = (~self.occupied) & (d2 <= radius**2)
        order = np.argsort(d2[m], kind="stable")
        return np.stack([cx[m], cy[m]], axis=1)[order]

    def segment_free(self, a: ArrayLike, b: ArrayLike) -> bool:
        """Whether the straight segment from ``a`` to ``b`` (metres) crosses only
        free cells (sampled at a quarter cell)."""
        pa = np.asarray(a, dtype=np.float64)[:2]
        pb = np.asarray(b, dtype=np.float64)[:2]
        n = max(2, int(np.ceil(np.linalg.norm(pb - pa) / (0.25 * self.resolution))) + 1)
        t = np.linspace(0.0, 1.0, n)[:, None]
        return bool(self.free(self.cells_of(pa + t * (pb - pa))).all())
