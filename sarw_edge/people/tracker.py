"""Several people across frames, each with a track id that stays with them.

Per frame (:meth:`PersonTracker.step`):

1. *Follow.* Every tracked person's landmarks are looked for in the region
   predicted for this frame; a pose the model does not believe in
   (``min_presence``) loses its track, which then *waits* (below).
2. *Detect* when nobody is tracked, when a track waits, and at least every
   ``redetect_s`` otherwise (newcomers): a detection on a followed person
   re-anchors that person's region; any other is landmarked and either
   revives a waiting track whose predicted place and size it meets (the
   nearest, one each) or starts a new track.
3. *One person, one track.* Two tracks whose bodies overlap by more than
   ``duplicate_iou`` have locked onto one person (the one in front, when two
   cross): the one that moved least from its prediction keeps it, the other
   waits; once the hidden person shows again, a detection revives its track.
4. *Predict* each region for the next frame: the region found by the
   detector, carried along by the similarity (shift, scale, turn) that takes
   the landmarks seen then to the landmarks seen now, so a region never
   drifts by feeding on itself (BlazePose's own loop, the auxiliary
   landmarks' region scaled 1.25 fed back frame after frame, wanders by a
   few percent and the eyes by up to 9 px on a still photograph); it moves
   on with the head and shoulders' velocity.

A waiting track is forgotten after ``wait_s`` or as soon as its predicted
place leaves the image: people who walk out and come back get a new id. A
followed track that no detection has claimed for ``confirm_s`` waits too:
the landmark model, asked about a region, often "sees" a person in the
background one left.

Pure: images and their stamps in, tracked poses out; the model is any
object with BlazePose's ``detect`` and ``landmarks``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from sarw_edge.people.blazepose import INDEX, BodyPose, PoseDetection, body_box
from sarw_edge.people.roi import Roi, iou

U8 = NDArray[np.uint8]
F64 = NDArray[np.float64]

#: landmarks that anchor a region from frame to frame: the head and the
#: shoulders, which close-up views keep and the model places best
ANCHORS = np.array(
    [
        INDEX[n]
        for n in (
            "nose",
            "left_eye",
            "right_eye",
            "left_ear",
            "right_ear",
            "mouth_left",
            "mouth_right",
            "left_shoulder",
            "right_shoulder",
        )
    ]
)


class PoseModel(Protocol):
    def detect(self, image: U8, bgr: bool = False) -> list[PoseDetection]: ...

    def landmarks(self, image: U8, roi: Roi, bgr: bool = False) -> BodyPose: ...


@dataclass(frozen=True)
class TrackerParams:
    min_presence: float = 0.5
    redetect_s: float = 0.5
    max_people: int = 4
    wait_s: float = 2.0
    #: a followed person the detector has not found for this long waits (its
    #: region may hold background); turned sideways, people are missed so
    confirm_s: float = 1.5
    #: a detection overlapping a followed person's region this much may be that person
    same_person_iou: float = 0.5
    duplicate_iou: float = 0.5
    #: a detection revives a waiting track whose head and shoulders it finds within this
    #: fraction of the region's size of where they were heading
    revive_gate: float = 0.5
    anchor_visibility: float = 0.5
    #: how far a re-detection pulls a followed person's region towards the detector's
    reanchor_weight: float = 0.3
    velocity_smoothing: float = 0.5


@dataclass(frozen=True)
class TrackedPerson:
    track: int
    pose: BodyPose


@dataclass
class _Track:
    id: int
    pose: BodyPose
    ref_roi: Roi
    ref_pts: F64
    ref_seen: NDArray[np.bool_]
    roi: Roi  # where to look next (before the velocity shift)
    stamp: float
    confirmed: float  # when the detector last saw this person
    velocity: F64 = field(default_factory=lambda: np.zeros(2))
    lost_at: float | None = None

    def predicted(self, stamp: float) -> Roi:
        dt = max(0.0, stamp - self.stamp)
        return self.roi.shifted(float(self.velocity[0] * dt), float(self.velocity[1] * dt))


def _anchors(pose: BodyPose, min_vis: float) -> tuple[F64, NDArray[np.bool_]]:
    return pose.points[ANCHORS, :2].astype(np.float64), pose.visibility[ANCHORS] >= min_vis


def _believed(pose: BodyPose, min_presence: float) -> bool:
    return pose.score >= min_presence and bool(np.all(np.isfinite(pose.points[:, :2])))


def similarity(src: F64, dst: F64) -> tuple[float, float, F64] | None:
    """The least-squares 2D similarity ``dst ~ s R(theta) src + t`` (Umeyama)
    of ``(n, 2)`` points: ``(s, theta, t)``, or ``None`` with fewer than 2 points
    or coincident ones."""
    if src.shape[0] < 2:
        return None
    ms, md = src.mean(axis=0), dst.mean(axis=0)
    a, b = src - ms, dst - md
    var = float((a * a).sum())
    if var < 1e-6:
        return None
    # complex form: b ~ z a with z = s e^{i theta}
    za = a[:, 0] + 1j * a[:, 1]
    zb = b[:, 0] + 1j * b[:, 1]
    z = complex((np.conj(za) * zb).sum() / var)
    s, theta = abs(z), math.atan2(z.imag, z.real)
    rot = np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])
    t = md - s * rot @ ms
    return s, theta, t


def carry(roi: Roi, s: float, theta: float, t: F64) -> Roi:
    """``roi`` moved by the similarity ``(s, theta, t)``."""
    c = (
        s
        * np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])
        @ np.array([roi.cx, roi.cy])
    )
    return Roi(float(c[0] + t[0]), float(c[1] + t[1]), roi.size * s, roi.angle + theta)


def blend(a: Roi, b: Roi, w: float) -> Roi:
    """``a`` moved the fraction ``w`` of the way to ``b`` (centre, size, angle)."""
    da = math.atan2(math.sin(b.angle - a.angle), math.cos(b.angle - a.angle))
    return Roi(a.cx + w * (b.cx - a.cx), a.cy + w * (b.cy - a.cy), a.size + w * (b.size - a.size), a.angle + w * da)


def _box_iou(a: tuple[float, float, float, float], b: tuple[float, float, float, float]) -> float:
    w = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    h = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = w * h
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return inter / union if union > 0 else 0.0


class PersonTracker:
    """Tracks of people in one camera's images. ``counters`` holds figures for
    a node's health (detector runs, landmark runs, tracks started and lost)."""

    def __init__(self, model: PoseModel, params: TrackerParams | None = None) -> None:
        self.model = model
        self.params = params or TrackerParams()
        self.tracks: list[_Track] = []
        self._next_id = 1
        self._last_detect = -math.inf
        self.counters: dict[str, float] = {}

    def _count(self, name: str, n: float = 1.0) -> None:
        self.counters[name] = self.counters.get(name, 0.0) + n

    def reset(self) -> None:
        """Forget everyone (ids are never reused)."""
        self.tracks = []
        self._last_detect = -math.inf

    @property
    def active(self) -> list[_Track]:
        return [t for t in self.tracks if t.lost_at is None]

    def step(self, image: U8, stamp: float, bgr: bool = False, detect: bool | None = None) -> list[TrackedPerson]:
        """One image at ``stamp`` (seconds): the people seen in it, by track.
        ``detect`` forces (``True``) or skips (``False``) the detector this frame."""
        p = self.params
        h, w = image.shape[:2]
        if self.tracks and stamp < max(t.stamp for t in self.tracks):
            self.reset()  # time went back (a replayed recording): nothing predicted holds
        for t in self.active:
            if stamp - t.stamp > p.wait_s:  # no frame for a while: where it was says nothing
                t.lost_at = t.stamp
        found: list[tuple[float, _Track, BodyPose, Roi]] = []
        for t in self.active:
            pred = t.predicted(stamp)
            pose = self.model.landmarks(image, pred, bgr)
            self._count("landmark_runs")
            if not _believed(pose, p.min_presence):
                t.lost_at = stamp
                self._count("tracks_waiting")
                continue
            moved = float(np.linalg.norm(self._centroid(pose) - self._expected(t, stamp))) / max(pred.size, 1.0)
            found.append((moved, t, pose, self._next_roi(t, pose)))
        kept: list[BodyPose] = []
        for _moved, t, pose, nxt in sorted(found, key=lambda f: f[0]):
            box = body_box(pose)
            if any(_box_iou(box, body_box(q)) > p.duplicate_iou for q in kept):
                # two tracks on one person: the one that moved least from its
                # prediction keeps it; this one waits with what it had before
                t.lost_at = stamp
                self._count("tracks_merged")
                continue
            kept.append(pose)
            self._update(t, pose, nxt, stamp)
        waiting = [t for t in self.tracks if t.lost_at is not None]
        if detect is None:
            detect = not self.active or bool(waiting) or stamp - self._last_detect >= p.redetect_s
        if detect:
            self._detect(image, stamp, bgr)
        for t in self.active:
            if stamp - t.confirmed > p.confirm_s:
                # followed but no longer found by the detector: the landmark model
                # alone also "follows" a region of background a person left
                t.lost_at = stamp
                self._count("tracks_unconfirmed")
        self._forget(stamp, w, h)
        return [TrackedPerson(t.id, t.pose) for t in sorted(self.active, key=lambda t: t.id)]

    # ------------------------------------------------------------------ steps

    def _next_roi(self, t: _Track, pose: BodyPose) -> Roi:
        """Where to look for ``t`` next, given its pose now: the anchored region carried along."""
        pts, seen = _anchors(pose, self.params.anchor_visibility)
        both = seen & t.ref_seen
        fit = similarity(t.ref_pts[both], pts[both]) if int(both.sum()) >= 3 else None
        if fit is not None:
            return carry(t.ref_roi, *fit)
        # too little seen to carry the region: the model's own, no bigger or smaller than the anchored one
        nxt, lim = pose.next_roi, t.ref_roi.size
        return Roi(nxt.cx, nxt.cy, min(max(nxt.size, 0.7 * lim), 1.3 * lim), nxt.angle)

    def _update(self, t: _Track, pose: BodyPose, nxt: Roi, stamp: float) -> None:
        dt = stamp - t.stamp
        if dt > 0:
            # the head and shoulders' motion, not the region's: the region's centre
            # (the hips, often far out of the image) swings with every change of scale
            v = (self._centroid(pose) - self._centroid(t.pose)) / dt
            a = self.params.velocity_smoothing
            t.velocity = a * t.velocity + (1.0 - a) * v
        t.pose, t.roi, t.stamp, t.lost_at = pose, nxt, stamp, None

    def _centroid(self, pose: BodyPose) -> F64:
        pts, seen = _anchors(pose, self.params.anchor_visibility)
        out: F64 = pts[seen].mean(axis=0) if bool(seen.any()) else pts.mean(axis=0)
        return out

    def _expected(self, t: _Track, stamp: float) -> F64:
        """Where ``t``'s head and shoulders should be at ``stamp``, at its velocity."""
        out: F64 = self._centroid(t.pose) + t.velocity * max(0.0, stamp - t.stamp)
        return out

    def _new_track(self, det: PoseDetection, pose: BodyPose, stamp: float) -> _Track:
        pts, seen = _anchors(pose, self.params.anchor_visibility)
        t = _Track(self._next_id, pose, det.roi, pts, seen, det.roi, stamp, stamp)
        self._next_id += 1
        return t

    def _detect(self, image: U8, stamp: float, bgr: bool) -> None:
        p = self.params
        self._last_detect = stamp
        self._count("detector_runs")
        dets = self.model.detect(image, bgr)
        # each followed person claims the detection overlapping its region most
        # (one each, best overlaps first): the others are someone else
        active = self.active
        overlaps = sorted(
            ((iou(t.roi, d.roi), k, j) for k, t in enumerate(active) for j, d in enumerate(dets)), reverse=True
        )
        claimed: set[int] = set()
        owners: set[int] = set()
        for o, k, j in overlaps:
            if o < p.same_person_iou:
                break
            if k in owners or j in claimed:
                continue
            owners.add(k)
            claimed.add(j)
            # re-anchor on the landmarks seen now, the region drawn towards the
            # detector's (whose size alone wanders by a fifth between frames)
            mine = active[k]
            mine.confirmed = stamp
            mine.ref_roi = blend(mine.roi, dets[j].roi, p.reanchor_weight)
            mine.roi = mine.ref_roi
            mine.ref_pts, mine.ref_seen = _anchors(mine.pose, p.anchor_visibility)
        fresh: list[tuple[PoseDetection, BodyPose]] = []
        for j, det in enumerate(dets):
            if j in claimed:
                continue
            pose = self.model.landmarks(image, det.roi, bgr)
            self._count("landmark_runs")
            if not _believed(pose, p.min_presence):
                continue
            box = body_box(pose)
            if any(_box_iou(box, body_box(t.pose)) > p.duplicate_iou for t in self.active):
                continue  # a followed person after all, whose region the detector placed otherwise
            fresh.append((det, pose))
        waiting = [t for t in self.tracks if t.lost_at is not None]
        pairs = []
        for i, (det, pose) in enumerate(fresh):
            for t in waiting:
                pred = t.predicted(stamp)
                d = float(np.linalg.norm(self._centroid(pose) - self._expected(t, stamp))) / max(pred.size, 1.0)
                ratio = det.roi.size / max(pred.size, 1.0)
                if d <= p.revive_gate and 2.0 / 3.0 <= ratio <= 1.5:
                    pairs.append((d, i, t))
        used: set[int] = set()
        revived: set[int] = set()
        for _d, i, t in sorted(pairs, key=lambda x: x[0]):
            if i in used or t.id in revived:
                continue
            det, pose = fresh[i]
            t.ref_roi, t.roi = det.roi, det.roi
            t.ref_pts, t.ref_seen = _anchors(pose, p.anchor_visibility)
            t.pose, t.stamp, t.lost_at, t.confirmed = pose, stamp, None, stamp
            used.add(i)
            revived.add(t.id)
            self._count("tracks_revived")
        for i, (det, pose) in enumerate(fresh):
            if i in used:
                continue
            if len(self.active) >= p.max_people:
                self._count("people_over_max")
                continue
            self.tracks.append(self._new_track(det, pose, stamp))
            self._count("tracks_started")

    def _forget(self, stamp: float, w: int, h: int) -> None:
        keep = []
        for t in self.tracks:
            if t.lost_at is not None:
                pred = t.predicted(stamp)
                centre = np.array([pred.cx, pred.cy])
                head = self._head_at(t, pred)
                gone = not (0 <= head[0] < w and 0 <= head[1] < h)
                if stamp - t.lost_at > self.params.wait_s or gone or not np.all(np.isfinite(centre)):
                    self._count("tracks_ended")
                    continue
            keep.append(t)
        self.tracks = keep

    @staticmethod
    def _head_at(t: _Track, pred: Roi) -> F64:
        """Where the track's head would be in the predicted region (its last
        nose, carried by the region's shift): what must stay in the image."""
        nose = t.pose.points[INDEX["nose"], :2].astype(np.float64)
        out: F64 = nose + np.array([pred.cx - t.roi.cx, pred.cy - t.roi.cy])
        return out
