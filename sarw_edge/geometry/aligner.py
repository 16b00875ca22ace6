"""Many humans, many headsets, many robots: match anonymous head sightings to
headsets and estimate each headset's ``T_map_holo`` (paper III-A; docs/architecture.md, one VPT update).

Per robot frame (:meth:`Aligner.observe`):

1. *Gate and assign.* Every aligned human's head is predicted in ``map`` at
   the frame's stamp (``T_map_holo @ T_holo_head(t + offset)``); sightings
   within ``gate_m`` of a prediction are assigned optimally
   (``scipy.optimize.linear_sum_assignment`` on distances), at most one
   sighting per human and one human per sighting.
2. *Refit.* Each human's sightings over the last ``window_s`` are refitted
   (:func:`~sarw_edge.geometry.yaw_fit.fit_yaw_translation`) at every
   candidate time offset in ``[-max_time_offset_s, max_time_offset_s]``; the
   offset of least cost wins (headset clock minus robot clock), so the
   offset is *estimated* when the human moves and *bounded* by that interval
   always. One robust pass drops sightings far off the fit.
3. *Bootstrap.* Unassigned sightings wait in a pool. A human with no
   alignment yet is hypothesised from pool sightings (one sighting and its
   face yaw, or two sightings far apart and their displacement), the
   hypothesis with most inliers is refitted, and taken when it has
   ``min_sightings`` inliers that either spread over ``min_spread_m`` (a
   moving human's path is a fingerprint no other human shares) or belong to
   the only unaligned headset. Two humans standing still are never told apart
   by guessing: they wait until one moves.

An aligned human that no sighting has matched for ``rebootstrap_after_s``
takes part in the bootstrap again, under the same rules (a headset that
relocalised its world); until a new hypothesis wins, the old alignment stays.

While no robot sees a human, the last alignment is kept and the headset's own
odometry carries on (:meth:`Aligner.head_in_map`); the confidence decays with
the time since the last sighting.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import linear_sum_assignment

from sarw_edge.geometry.transforms import matrix_from_yaw
from sarw_edge.geometry.yaw_fit import HeadsetTrack, YawFit, fit_yaw_translation, rot_z, wrap_angle

Array = NDArray[np.float64]


@dataclass(frozen=True)
class AlignerParams:
    window_s: float = 10.0
    max_sightings: int = 600
    gate_m: float = 0.35
    init_gate_m: float = 0.12
    min_sightings: int = 10
    min_spread_m: float = 0.5
    position_sigma_m: float = 0.015
    max_time_offset_s: float = 0.05
    time_offset_step_s: float = 0.005
    confidence_tau_s: float = 30.0
    track_keep_s: float = 15.0
    bootstrap_period_s: float = 0.25
    offset_search_period_s: float = 1.0  # full offset grid this often; else the neighbours of the last
    #: an aligned human unmatched this long may be bootstrapped again (a headset
    #: that relocalised its world no longer meets its predictions)
    rebootstrap_after_s: float = 3.0


@dataclass(frozen=True)
class HeadSighting:
    """One robot's estimate of an anonymous head: position (3,) and facing yaw in ``map``."""

    stamp: float
    robot_id: str
    position: Array
    yaw: float
    yaw_sigma: float = 0.4


@dataclass(frozen=True)
class AlignmentEstimate:
    """``T_map_holo`` (4, 4) of one headset, with its quality."""

    human_id: str
    T_map_holo: Array
    yaw: float
    translation: Array
    time_offset: float
    sightings: int
    rms: float
    last_seen: float
    fit_confidence: float

    def confidence(self, now: float, tau: float) -> float:
        """``fit_confidence`` decayed by the time since the last sighting."""
        age = max(0.0, now - self.last_seen)
        return float(self.fit_confidence * np.exp(-age / tau))


@dataclass
class _Human:
    track: HeadsetTrack
    sightings: list[HeadSighting] = field(default_factory=list)
    estimate: AlignmentEstimate | None = None
    last_search: float = float("-inf")


class Aligner:
    """State of every headset's alignment. Pure: time comes in as stamps."""

    def __init__(self, params: AlignerParams | None = None) -> None:
        self.params = params or AlignerParams()
        self._humans: dict[str, _Human] = {}
        self._pool: list[HeadSighting] = []
        self._last_bootstrap = float("-inf")
        p = self.params
        n = max(0, round(p.max_time_offset_s / p.time_offset_step_s)) if p.time_offset_step_s > 0 else 0
        self._offsets: Array = np.arange(-n, n + 1, dtype=np.float64) * p.time_offset_step_s
        self._offsets = self._offsets[np.argsort(np.abs(self._offsets), kind="stable")]  # 0 first on ties

    # ------------------------------------------------------------------ inputs

    @property
    def humans(self) -> list[str]:
        return sorted(self._humans)

    def _human(self, human_id: str) -> _Human:
        h = self._humans.get(human_id)
        if h is None:
            h = _Human(HeadsetTrack(self.params.track_keep_s))
            self._humans[human_id] = h
        return h

    def add_headset(self, human_id: str, stamp: float, T_holo_head: ArrayLike) -> None:
        """The headset's own head pose (its world, its clock)."""
        self._human(human_id).track.add(stamp, T_holo_head)

    def alignment(self, human_id: str) -> AlignmentEstimate | None:
        h = self._humans.get(human_id)
        return None if h is None else h.estimate

    def head_in_map(self, human_id: str, stamp_holo: float) -> Array | None:
        """``T_map_head`` at headset time ``stamp_holo``: the last alignment
        times the headset's odometry, or ``None`` (no alignment or no pose)."""
        h = self._humans.get(human_id)
        if h is None or h.estimate is None:
            return None
        T_holo_head = h.track.pose_at(stamp_holo)
        if T_holo_head is None:
            return None
        out: Array = h.estimate.T_map_holo @ T_holo_head
        return out

    def predicted(self, stamp: float) -> dict[str, Array]:
        """Each aligned human's head position (3,) in ``map`` at robot time ``stamp``."""
        out: dict[str, Array] = {}
        for hid, h in self._humans.items():
            e = h.estimate
            if e is None:
                continue
            b = h.track.positions_at([stamp + e.time_offset])[0]
            if np.all(np.isfinite(b)):
                out[hid] = e.T_map_holo[:3, :3] @ b + e.T_map_holo[:3, 3]
        return out

    # ------------------------------------------------------------------ one robot frame

    def observe(self, sightings: list[HeadSighting]) -> list[str | None]:
        """Take one robot frame's head sightings (one stamp); returns, per
        sighting, the human it was matched to (``None``: unmatched, pooled)."""
        out: list[str | None] = [None] * len(sightings)
        if not sightings:
            return out
        stamp = max(s.stamp for s in sightings)
        pred = self.predicted(stamp)
        ids = sorted(pred)
        if ids:
            P = np.stack([pred[i] for i in ids])
            S = np.stack([s.position for s in sightings])
            cost = np.linalg.norm(S[:, None, :] - P[None, :, :], axis=2)
            big = 1e6
            gated = np.where(cost <= self.params.gate_m, cost, big)
            rows, cols = linear_sum_assignment(gated)
            for r, c in zip(rows, cols, strict=True):
                if gated[r, c] < big:
                    out[r] = ids[c]
        touched = set()
        for s, hid in zip(sightings, out, strict=True):
            if hid is None:
                self._pool.append(s)
            else:
                self._humans[hid].sightings.append(s)
                touched.add(hid)
        self._trim(stamp)
        for hid in sorted(touched):
            self._refit(hid, stamp)
        if stamp - self._last_bootstrap >= self.params.bootstrap_period_s:
            self._last_bootstrap = stamp
            self._bootstrap(stamp)
        return out

    def _trim(self, now: float) -> None:
        lo = now - self.params.window_s
        self._pool = [s for s in self._pool if s.stamp >= lo][-self.params.max_sightings :]
        for h in self._humans.values():
            if (h.sightings and h.sightings[0].stamp < lo) or len(h.sightings) > self.params.max_sightings:
                h.sightings = [s for s in h.sightings if s.stamp >= lo][-self.params.max_sightings :]

    # ------------------------------------------------------------------ fitting

    def _fit(
        self, track: HeadsetTrack, sights: list[HeadSighting], offsets: Array
    ) -> tuple[YawFit, float, NDArray[np.bool_]] | None:
        """Best fit over candidate offsets: ``(fit, offset, used mask)``."""
        st = np.array([s.stamp for s in sights])
        A = np.stack([s.position for s in sights])
        phi = np.array([s.yaw for s in sights])
        sig = np.array([s.yaw_sigma for s in sights])
        best: tuple[YawFit, float, NDArray[np.bool_]] | None = None
        for off in offsets:
            B = track.positions_at(st + off)
            psi = track.yaws_at(st + off)
            ok = np.all(np.isfinite(B), axis=1) & np.isfinite(psi)
            if ok.sum() < 2:
                continue
            f = fit_yaw_translation(
                A[ok], B[ok], wrap_angle(phi[ok] - psi[ok]), sig[ok], position_sigma=self.params.position_sigma_m
            )
            if best is None or f.cost < best[0].cost - 1e-9:
                best = (f, float(off), ok)
        return best

    def _refit(self, hid: str, now: float) -> None:
        h = self._humans[hid]
        if len(h.sightings) < 2:
            return
        step = self.params.time_offset_step_s
        if h.estimate is None or now - h.last_search >= self.params.offset_search_period_s or step <= 0:
            offsets = self._offsets
            h.last_search = now
        else:
            bound = self.params.max_time_offset_s + 1e-12
            off0 = h.estimate.time_offset
            offsets = np.array([x for x in (off0, off0 - step, off0 + step) if abs(x) <= bound], dtype=np.float64)
        got = self._fit(h.track, h.sightings, offsets)
        if got is None:
            return
        fit, off, ok = got
        # one robust pass: drop sightings far off the fit, refit at that offset
        used = [s for s, m in zip(h.sightings, ok, strict=True) if m]
        r = fit.residuals
        limit = max(4.0 * 1.4826 * float(np.median(r)), 3.0 * self.params.position_sigma_m)
        keep = r <= limit
        if not keep.all() and keep.sum() >= 2:
            used = [s for s, k in zip(used, keep, strict=True) if k]
            again = self._fit(h.track, used, np.array([off], dtype=np.float64))
            if again is not None:
                fit = again[0]
        n = len(used)
        fit_conf = float((1.0 - np.exp(-n / self.params.min_sightings)) * np.exp(-((fit.rms / 0.05) ** 2)))
        h.estimate = AlignmentEstimate(
            human_id=hid,
            T_map_holo=fit.T_map_holo,
            yaw=fit.yaw,
            translation=fit.translation,
            time_offset=off,
            sightings=n,
            rms=fit.rms,
            last_seen=max(s.stamp for s in h.sightings),
            fit_confidence=fit_conf,
        )

    # ------------------------------------------------------------------ bootstrap

    def _bootstrap(self, now: float) -> None:
        p = self.params
        waiting = [hid for hid in sorted(self._humans) if self._may_bootstrap(hid, now)]
        if not waiting or len(self._pool) < p.min_sightings:
            return
        for hid in waiting:
            if len(self._pool) < p.min_sightings:
                return
            got = self._hypothesis(hid, sole=len(waiting) == 1)
            if got is None:
                continue
            inliers = got
            h = self._humans[hid]
            h.sightings = [self._pool[i] for i in inliers]
            taken = set(inliers)
            self._pool = [s for i, s in enumerate(self._pool) if i not in taken]
            h.last_search = float("-inf")  # search every offset again
            self._refit(hid, now)

    def _may_bootstrap(self, hid: str, now: float) -> bool:
        h = self._humans[hid]
        if not len(h.track):
            return False
        return h.estimate is None or now - h.estimate.last_seen > self.params.rebootstrap_after_s

    def _hypothesis(self, hid: str, sole: bool) -> list[int] | None:
        p = self.params
        track = self._humans[hid].track
        st = np.array([s.stamp for s in self._pool])
        A = np.stack([s.position for s in self._pool])
        phi = np.array([s.yaw for s in self._pool])
        B = track.positions_at(st)
        psi = track.yaws_at(st)
        valid = np.flatnonzero(np.all(np.isfinite(B), axis=1) & np.isfinite(psi))
        if valid.size < p.min_sightings:
            return None
        # hypotheses: single sightings (face yaw) and pairs far apart (displacement)
        singles = valid[np.linspace(0, valid.size - 1, min(valid.size, 40)).astype(int)]
        th = list(wrap_angle(phi[singles] - psi[singles]))
        tr = [A[i] - rot_z(t) @ B[i] for i, t in zip(singles, th, strict=True)]
        picks = valid[np.linspace(0, valid.size - 1, min(valid.size, 24)).astype(int)]
        ii, jj = np.meshgrid(picks, picks, indexing="ij")
        ii, jj = ii.ravel(), jj.ravel()
        la = np.linalg.norm((A[jj] - A[ii])[:, :2], axis=1)
        lb = np.linalg.norm((B[jj] - B[ii])[:, :2], axis=1)
        good = (ii < jj) & (la > 0.3) & (lb > 0.3) & (np.abs(la - lb) < 0.1)
        for i, j in zip(ii[good], jj[good], strict=True):
            da, db = A[j] - A[i], B[j] - B[i]
            t = float(np.arctan2(da[1], da[0]) - np.arctan2(db[1], db[0]))
            th.append(t)
            tr.append(0.5 * (A[i] + A[j]) - rot_z(t) @ (0.5 * (B[i] + B[j])))
        thetas = np.asarray(th)
        trans = np.stack(tr)
        c, s = np.cos(thetas), np.sin(thetas)
        Bv = B[valid]
        px = c[:, None] * Bv[None, :, 0] - s[:, None] * Bv[None, :, 1] + trans[:, None, 0]
        py = s[:, None] * Bv[None, :, 0] + c[:, None] * Bv[None, :, 1] + trans[:, None, 1]
        pz = Bv[None, :, 2] + trans[:, None, 2]
        Av = A[valid]
        d = np.sqrt((px - Av[None, :, 0]) ** 2 + (py - Av[None, :, 1]) ** 2 + (pz - Av[None, :, 2]) ** 2)
        counts = (d <= p.init_gate_m).sum(axis=1)
        k = int(np.argmax(counts))
        if counts[k] < p.min_sightings:
            return None
        inl = valid[d[k] <= p.init_gate_m]
        fit = fit_yaw_translation(
            A[inl],
            B[inl],
            wrap_angle(phi[inl] - psi[inl]),
            np.array([self._pool[i].yaw_sigma for i in inl]),
            position_sigma=p.position_sigma_m,
        )
        T = matrix_from_yaw(fit.yaw, fit.translation)
        pred = Bv @ T[:3, :3].T + T[:3, 3]
        inl = valid[np.linalg.norm(pred - Av, axis=1) <= p.init_gate_m]
        if inl.size < p.min_sightings:
            return None
        spread = float(np.max(np.linalg.norm(A[inl, :2] - A[inl, :2].mean(axis=0), axis=1))) * 2.0
        if spread < p.min_spread_m and not (sole and inl.size >= 0.8 * valid.size):
            return None
        return [int(i) for i in inl]
