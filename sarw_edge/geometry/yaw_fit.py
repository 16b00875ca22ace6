"""Headset <-> map alignment pieces: the yaw-plus-translation fit and the
headset's own head track.

Both the map and a headset's world are gravity-aligned, so ``T_map_holo`` is a
rotation ``theta`` about z plus a translation ``t`` (docs/architecture.md, one VPT update, step 3). Given
sightings ``i`` of a human's head by robots — positions ``a_i`` and facing
yaws ``phi_i`` in ``map`` — and the headset's own head at the same instants —
positions ``b_i`` and yaws ``psi_i`` in ``holo`` — the weighted least-squares
fit maximises

    sum_i w_i / s_p^2 * a'_i . R(theta) b'_i  +  sum_i kappa_i cos(phi_i - psi_i - theta)

(``a'``, ``b'`` centred; ``kappa_i = 1 / sigma_yaw_i^2``), which has the closed
form ``theta = atan2(C + sum kappa sin d, D + sum kappa cos d)``: positions
fix the yaw when the human moves, the faces' yaws when they stand still, each
by its information. Then ``t = mean(a) - R(theta) mean(b)``.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sarw_edge.errors import GeometryError
from sarw_edge.geometry.quaternions import quat_slerp
from sarw_edge.geometry.transforms import matrix_from_pose, matrix_from_yaw, pose_from_matrix

Array = NDArray[np.float64]


def wrap_angle(a: ArrayLike) -> Array:
    """Angles wrapped to [-pi, pi)."""
    out: Array = (np.asarray(a, dtype=np.float64) + np.pi) % (2.0 * np.pi) - np.pi
    return out


def rot_z(theta: float) -> Array:
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class YawFit:
    """``T_map_holo`` as ``yaw`` and ``translation`` (3,); position residuals (n,) in metres."""

    yaw: float
    translation: Array
    residuals: Array
    cost: float

    @property
    def T_map_holo(self) -> Array:
        return matrix_from_yaw(self.yaw, self.translation)

    @property
    def rms(self) -> float:
        return float(np.sqrt(np.mean(self.residuals**2))) if self.residuals.size else 0.0


def fit_yaw_translation(
    p_map: ArrayLike,
    p_holo: ArrayLike,
    yaw_diff: ArrayLike | None = None,
    yaw_sigma: ArrayLike | None = None,
    weights: ArrayLike | None = None,
    position_sigma: float = 0.015,
) -> YawFit:
    """Fit ``p_map ~ R(yaw) p_holo + t`` (both ``(n, 3)``), with optional yaw
    measurements ``yaw_diff`` (``phi - psi``, (n,)) of standard deviations
    ``yaw_sigma`` (n,). ``cost`` is the weighted squared error per sighting."""
    a = np.asarray(p_map, dtype=np.float64).reshape(-1, 3)
    b = np.asarray(p_holo, dtype=np.float64).reshape(-1, 3)
    n = a.shape[0]
    if n == 0 or b.shape[0] != n:
        raise GeometryError(f"alignment fit: expected n > 0 matching points, got {n} and {b.shape[0]}", field="p_holo")
    w = np.ones(n) if weights is None else np.asarray(weights, dtype=np.float64)
    wsum = float(w.sum())
    a_mean = (w[:, None] * a).sum(axis=0) / wsum
    b_mean = (w[:, None] * b).sum(axis=0) / wsum
    ac = a - a_mean
    bc = b - b_mean
    inv_s2 = 1.0 / position_sigma**2
    C = float(np.sum(w * (bc[:, 0] * ac[:, 1] - bc[:, 1] * ac[:, 0]))) * inv_s2
    D = float(np.sum(w * (bc[:, 0] * ac[:, 0] + bc[:, 1] * ac[:, 1]))) * inv_s2
    if yaw_diff is not None:
        d = np.asarray(yaw_diff, dtype=np.float64)
        sig = np.full(n, 0.4) if yaw_sigma is None else np.asarray(yaw_sigma, dtype=np.float64)
        kappa = w / np.maximum(sig, 1e-3) ** 2
        C += float(np.sum(kappa * np.sin(d)))
        D += float(np.sum(kappa * np.cos(d)))
    else:
        d = np.zeros(n)
        kappa = np.zeros(n)
    theta = float(np.arctan2(C, D)) if (C != 0.0 or D != 0.0) else 0.0
    R = rot_z(theta)
    t = a_mean - R @ b_mean
    r = np.linalg.norm(a - (b @ R.T + t), axis=1)
    cost = float((np.sum(w * r**2) * inv_s2 + np.sum(kappa * 2.0 * (1.0 - np.cos(d - theta)))) / wsum)
    return YawFit(theta, t, r, cost)


class HeadsetTrack:
    """A headset's own head poses ``T_holo_head`` over the last ``keep_s``
    seconds (its visual odometry), with interpolation. Stamps are the
    headset's. ``tolerance``: how far past either end a query holds the end
    value; further is NaN (positions) or ``None`` (poses)."""

    def __init__(self, keep_s: float = 15.0, tolerance: float = 0.25) -> None:
        self.keep_s = keep_s
        self.tolerance = tolerance
        self._t: list[float] = []
        self._p: list[Array] = []
        self._q: list[Array] = []
        self._yaw: list[float] = []
        self._cache: tuple[Array, Array, Array] | None = None

    def __len__(self) -> int:
        return len(self._t)

    @property
    def last_stamp(self) -> float:
        return self._t[-1] if self._t else float("-inf")

    def add(self, stamp: float, T_holo_head: ArrayLike) -> None:
        T = np.asarray(T_holo_head, dtype=np.float64)
        p, q = pose_from_matrix(T)
        yaw = float(np.arctan2(T[1, 0], T[0, 0]))
        i = bisect.bisect_right(self._t, stamp)
        if i > 0 and self._t[i - 1] == stamp:
            self._p[i - 1], self._q[i - 1], self._yaw[i - 1] = p, q, yaw
        else:
            self._t.insert(i, float(stamp))
            self._p.insert(i, p)
            self._q.insert(i, q)
            self._yaw.insert(i, yaw)
        cut = bisect.bisect_left(self._t, self._t[-1] - self.keep_s)
        if cut > 0:
            del self._t[:cut], self._p[:cut], self._q[:cut], self._yaw[:cut]
        self._cache = None

    def _arrays(self) -> tuple[Array, Array, Array]:
        if self._cache is None:
            t = np.asarray(self._t)
            p = np.asarray(self._p).reshape(-1, 3)
            yaw = np.unwrap(np.asarray(self._yaw, dtype=np.float64))
            self._cache = (t, p, yaw)
        return self._cache

    def _valid(self, ts: Array) -> NDArray[np.bool_]:
        t = self._arrays()[0]
        if t.size == 0:
            return np.zeros(ts.shape, dtype=bool)
        out: NDArray[np.bool_] = (ts >= t[0] - self.tolerance) & (ts <= t[-1] + self.tolerance)
        return out

    def positions_at(self, ts: ArrayLike) -> Array:
        """Head positions ``(n, 3)`` in ``holo`` at headset times ``ts`` (n,); NaN rows out of range."""
        tq = np.asarray(ts, dtype=np.float64).reshape(-1)
        t, p, _ = self._arrays()
        out = np.full((tq.size, 3), np.nan)
        ok = self._valid(tq)
        if t.size and ok.any():
            for k in range(3):  # three axes, each vectorised over all queries
                out[ok, k] = np.interp(tq[ok], t, p[:, k])
        return out

    def yaws_at(self, ts: ArrayLike) -> Array:
        """Head yaws (n,) in ``holo``; NaN out of range."""
        tq = np.asarray(ts, dtype=np.float64).reshape(-1)
        t, _, yaw = self._arrays()
        out = np.full(tq.size, np.nan)
        ok = self._valid(tq)
        if t.size and ok.any():
            out[ok] = wrap_angle(np.interp(tq[ok], t, yaw))
        return out

    def pose_at(self, stamp: float) -> Array | None:
        """``T_holo_head`` (4, 4) at ``stamp`` (slerp), or ``None`` out of range."""
        if not self._t or not (self._t[0] - self.tolerance <= stamp <= self._t[-1] + self.tolerance):
            return None
        i = bisect.bisect_right(self._t, stamp)
        if i == 0:
            return matrix_from_pose(self._p[0], self._q[0])
        if i >= len(self._t):
            return matrix_from_pose(self._p[-1], self._q[-1])
        t0, t1 = self._t[i - 1], self._t[i]
        s = (stamp - t0) / (t1 - t0)
        return matrix_from_pose(
            self._p[i - 1] + (self._p[i] - self._p[i - 1]) * s, quat_slerp(self._q[i - 1], self._q[i], s)
        )
